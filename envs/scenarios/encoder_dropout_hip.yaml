# Scenario card: left hip encoder drops 20 % of its samples (previous value repeated) from 3 s
name: encoder_dropout_hip
description: left hip encoder drops 20 % of its samples (previous value repeated) from 3 s
duration: 10.0
faults:
  - channel: sensor
    type: dropout
    joint: hip_l
    onset: 3.0
    profile: abrupt
    end: null
    params: {probability: 0.2}
noise: {torque: 0.0, encoder_std: 0.0}
uncertainty: {mass: 0.0, inertia: 0.0, com: 0.0, friction: 0.0}
human: {stride_time_cv: 0.0, amplitude_cv: 0.0}
