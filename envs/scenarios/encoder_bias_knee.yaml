# Scenario card: right knee encoder bias of 0.05 rad (2.9 deg) at 3 s
name: encoder_bias_knee
description: right knee encoder bias of 0.05 rad (2.9 deg) at 3 s
duration: 10.0
faults:
  - channel: sensor
    type: bias
    joint: knee_r
    onset: 3.0
    profile: abrupt
    end: null
    params: {bias: 0.05}
noise: {torque: 0.0, encoder_std: 0.0}
uncertainty: {mass: 0.0, inertia: 0.0, com: 0.0, friction: 0.0}
human: {stride_time_cv: 0.0, amplitude_cv: 0.0}
