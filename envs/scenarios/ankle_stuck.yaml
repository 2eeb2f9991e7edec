# Scenario card: right ankle actuator stuck at its 3 s torque
name: ankle_stuck
description: right ankle actuator stuck at its 3 s torque
duration: 10.0
faults:
  - channel: actuator
    type: stuck
    joint: ankle_r
    onset: 3.0
    profile: abrupt
    end: null
    params: {}
noise: {torque: 0.0, encoder_std: 0.0}
uncertainty: {mass: 0.0, inertia: 0.0, com: 0.0, friction: 0.0}
human: {stride_time_cv: 0.0, amplitude_cv: 0.0}
