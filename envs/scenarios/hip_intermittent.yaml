# Scenario card: right hip loses all torque 30 % of every 0.5 s from 3 s (intermittent connector)
name: hip_intermittent
description: right hip loses all torque 30 % of every 0.5 s from 3 s (intermittent connector)
duration: 10.0
faults:
  - channel: actuator
    type: intermittent
    joint: hip_r
    onset: 3.0
    profile: abrupt
    end: null
    params: {period_s: 0.5, duty: 0.3, rho: 1.0}
noise: {torque: 0.0, encoder_std: 0.0}
uncertainty: {mass: 0.0, inertia: 0.0, com: 0.0, friction: 0.0}
human: {stride_time_cv: 0.0, amplitude_cv: 0.0}
