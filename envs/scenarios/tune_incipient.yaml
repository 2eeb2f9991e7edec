# Scenario card: tuning variant, incipient +20 N m bias on the right hip from 2 s, kappa 0.8 1/s
name: tune_incipient
description: tuning variant, incipient +20 N m bias on the right hip from 2 s, kappa 0.8 1/s
duration: 10.0
faults:
  - channel: actuator
    type: bias
    joint: hip_r
    onset: 2.0
    profile: incipient
    kappa: 0.8
    end: null
    params: {bias: 20.0}
noise: {torque: 0.0, encoder_std: 0.0}
uncertainty: {mass: 0.0, inertia: 0.0, com: 0.0, friction: 0.0}
human: {stride_time_cv: 0.0, amplitude_cv: 0.0}
