# Scenario card: tuning variant, abrupt 40 % loss of effectiveness of the left hip at 2 s
name: tune_loe
description: tuning variant, abrupt 40 % loss of effectiveness of the left hip at 2 s
duration: 10.0
faults:
  - channel: actuator
    type: loss_of_effectiveness
    joint: hip_l
    onset: 2.0
    profile: abrupt
    end: null
    params: {rho: 0.4}
noise: {torque: 0.0, encoder_std: 0.0}
uncertainty: {mass: 0.0, inertia: 0.0, com: 0.0, friction: 0.0}
human: {stride_time_cv: 0.0, amplitude_cv: 0.0}
