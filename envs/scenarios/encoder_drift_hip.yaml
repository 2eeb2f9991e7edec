# Scenario card: right hip encoder drifting at 0.02 rad/s from 3 s
name: encoder_drift_hip
description: right hip encoder drifting at 0.02 rad/s from 3 s
duration: 10.0
faults:
  - channel: sensor
    type: drift
    joint: hip_r
    onset: 3.0
    profile: abrupt
    end: null
    params: {rate: 0.02}
noise: {torque: 0.0, encoder_std: 0.0}
uncertainty: {mass: 0.0, inertia: 0.0, com: 0.0, friction: 0.0}
human: {stride_time_cv: 0.0, amplitude_cv: 0.0}
