# Scenario card: right knee encoder 4 control steps late from 3 s
name: encoder_delay_knee
description: right knee encoder 4 control steps late from 3 s
duration: 10.0
faults:
  - channel: sensor
    type: delay
    joint: knee_r
    onset: 3.0
    profile: abrupt
    end: null
    params: {samples: 4}
noise: {torque: 0.0, encoder_std: 0.0}
uncertainty: {mass: 0.0, inertia: 0.0, com: 0.0, friction: 0.0}
human: {stride_time_cv: 0.0, amplitude_cv: 0.0}
