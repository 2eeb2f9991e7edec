# Scenario card: tuning variant, left knee actuator outage at 4 s
name: tune_outage
description: tuning variant, left knee actuator outage at 4 s
duration: 10.0
faults:
  - channel: actuator
    type: outage
    joint: knee_l
    onset: 4.0
    profile: abrupt
    end: null
    params: {}
noise: {torque: 0.0, encoder_std: 0.0}
uncertainty: {mass: 0.0, inertia: 0.0, com: 0.0, friction: 0.0}
human: {stride_time_cv: 0.0, amplitude_cv: 0.0}
