# Scenario card: sinusoidal torque bias on the left knee from 3 s to 7 s, 5 + 10 sin(2 pi 1 Hz (t - 3 s)) N m
name: knee_sine_bias
description: sinusoidal torque bias on the left knee from 3 s to 7 s, 5 + 10 sin(2 pi 1 Hz (t - 3 s)) N m
duration: 10.0
faults:
  - channel: actuator
    type: bias
    joint: knee_l
    onset: 3.0
    profile: abrupt
    end: 7.0
    params: {bias: 5.0, amplitude: 10.0, frequency_hz: 1.0}
noise: {torque: 0.0, encoder_std: 0.0}
uncertainty: {mass: 0.0, inertia: 0.0, com: 0.0, friction: 0.0}
human: {stride_time_cv: 0.0, amplitude_cv: 0.0}
