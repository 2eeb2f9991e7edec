# Scenario card: left knee encoder frozen at its 3 s reading
name: encoder_freeze_knee
description: left knee encoder frozen at its 3 s reading
duration: 10.0
faults:
  - channel: sensor
    type: freeze
    joint: knee_l
    onset: 3.0
    profile: abrupt
    end: null
    params: {}
noise: {torque: 0.0, encoder_std: 0.0}
uncertainty: {mass: 0.0, inertia: 0.0, com: 0.0, friction: 0.0}
human: {stride_time_cv: 0.0, amplitude_cv: 0.0}
