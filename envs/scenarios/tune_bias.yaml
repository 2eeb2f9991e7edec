# Scenario card: tuning variant, abrupt -18 N m bias on the left knee at 4 s
name: tune_bias
description: tuning variant, abrupt -18 N m bias on the left knee at 4 s
duration: 10.0
faults:
  - channel: actuator
    type: bias
    joint: knee_l
    onset: 4.0
    profile: abrupt
    end: null
    params: {bias: -18.0}
noise: {torque: 0.0, encoder_std: 0.0}
uncertainty: {mass: 0.0, inertia: 0.0, com: 0.0, friction: 0.0}
human: {stride_time_cv: 0.0, amplitude_cv: 0.0}
