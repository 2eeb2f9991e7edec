# Scenario card: tuning variant, paper-like conditions, state-dependent faults on the left knee and right hip from 2.5 s
name: tune_paper
description: tuning variant, paper-like conditions, state-dependent faults on the left knee and right hip from 2.5 s
duration: 10.0
faults:
  - channel: actuator
    type: state_dependent
    joint: knee_l
    onset: 2.5
    profile: abrupt
    end: null
    params:
      coefficients: {sin_q: 12.0, dq: 2.5}
  - channel: actuator
    type: state_dependent
    joint: hip_r
    onset: 2.5
    profile: abrupt
    end: null
    params:
      coefficients: {sin_q: 25.0, q: 5.0, dq: 3.0}
noise: {torque: 0.2, encoder_std: 0.0}
uncertainty: {mass: 0.2, inertia: 0.2, com: 0.2, friction: 0.2}
human: {stride_time_cv: 0.0, amplitude_cv: 0.0}
