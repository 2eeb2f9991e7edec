# Scenario card: extra white noise of 0.01 rad on the right ankle encoder from 3 s
name: encoder_noise_ankle
description: extra white noise of 0.01 rad on the right ankle encoder from 3 s
duration: 10.0
faults:
  - channel: sensor
    type: noise
    joint: ankle_r
    onset: 3.0
    profile: abrupt
    end: null
    params: {std: 0.01}
noise: {torque: 0.0, encoder_std: 0.0}
uncertainty: {mass: 0.0, inertia: 0.0, com: 0.0, friction: 0.0}
human: {stride_time_cv: 0.0, amplitude_cv: 0.0}
