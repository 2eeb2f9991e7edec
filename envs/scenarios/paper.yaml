# Scenario card: the paper's test, 20 % torque noise, 20 % uncertainty, state-dependent faults on the right knee and left hip from 3 s
name: paper
description: the paper's test, 20 % torque noise, 20 % uncertainty, state-dependent faults on the right knee and left hip from 3 s
duration: 10.0
faults:
  - channel: actuator
    type: state_dependent
    joint: knee_r
    onset: 3.0
    profile: abrupt
    end: null
    params:
      coefficients: {sin_q: 15.0, dq: 2.0}     # up to about 14 + 14 N m in gait
  - channel: actuator
    type: state_dependent
    joint: hip_l
    onset: 3.0
    profile: abrupt
    end: null
    params:
      coefficients: {sin_q: 30.0, dq: 4.0}     # up to about 15 + 12 N m in gait
noise: {torque: 0.2, encoder_std: 0.0}
uncertainty: {mass: 0.2, inertia: 0.2, com: 0.2, friction: 0.2}
human: {stride_time_cv: 0.0, amplitude_cv: 0.0}
