# Scenario card: abrupt +20 N m torque bias on the right hip at 3 s
name: hip_bias
description: abrupt +20 N m torque bias on the right hip at 3 s
duration: 10.0
faults:
  - channel: actuator
    type: bias
    joint: hip_r
    onset: 3.0
    profile: abrupt
    end: null
    params: {bias: 20.0}
noise: {torque: 0.0, encoder_std: 0.0}
uncertainty: {mass: 0.0, inertia: 0.0, com: 0.0, friction: 0.0}
human: {stride_time_cv: 0.0, amplitude_cv: 0.0}
