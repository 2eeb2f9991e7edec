# Scenario card: tuning variant, left ankle actuator stuck at its 2.5 s torque
name: tune_stuck
description: tuning variant, left ankle actuator stuck at its 2.5 s torque
duration: 10.0
faults:
  - channel: actuator
    type: stuck
    joint: ankle_l
    onset: 2.5
    profile: abrupt
    end: null
    params: {}
noise: {torque: 0.0, encoder_std: 0.0}
uncertainty: {mass: 0.0, inertia: 0.0, com: 0.0, friction: 0.0}
human: {stride_time_cv: 0.0, amplitude_cv: 0.0}
