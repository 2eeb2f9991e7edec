# Scenario card: right knee saturation reduced to 30 % of its limit at 3 s
name: knee_torque_limit
description: right knee saturation reduced to 30 % of its limit at 3 s
duration: 10.0
faults:
  - channel: actuator
    type: torque_limit
    joint: knee_r
    onset: 3.0
    profile: abrupt
    end: null
    params: {fraction: 0.3}
noise: {torque: 0.0, encoder_std: 0.0}
uncertainty: {mass: 0.0, inertia: 0.0, com: 0.0, friction: 0.0}
human: {stride_time_cv: 0.0, amplitude_cv: 0.0}
