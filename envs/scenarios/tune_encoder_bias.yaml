# Scenario card: tuning variant, left hip encoder bias of -0.04 rad at 2.5 s
name: tune_encoder_bias
description: tuning variant, left hip encoder bias of -0.04 rad at 2.5 s
duration: 10.0
faults:
  - channel: sensor
    type: bias
    joint: hip_l
    onset: 2.5
    profile: abrupt
    end: null
    params: {bias: -0.04}
noise: {torque: 0.0, encoder_std: 0.0}
uncertainty: {mass: 0.0, inertia: 0.0, com: 0.0, friction: 0.0}
human: {stride_time_cv: 0.0, amplitude_cv: 0.0}
