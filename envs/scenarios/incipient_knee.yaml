# Scenario card: incipient 50 % loss of effectiveness of the right knee from 3 s, kappa 0.5 1/s
name: incipient_knee
description: incipient 50 % loss of effectiveness of the right knee from 3 s, kappa 0.5 1/s
duration: 10.0
faults:
  - channel: actuator
    type: loss_of_effectiveness
    joint: knee_r
    onset: 3.0
    profile: incipient
    kappa: 0.5
    end: null
    params: {rho: 0.5}
noise: {torque: 0.0, encoder_std: 0.0}
uncertainty: {mass: 0.0, inertia: 0.0, com: 0.0, friction: 0.0}
human: {stride_time_cv: 0.0, amplitude_cv: 0.0}
