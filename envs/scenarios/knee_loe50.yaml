# Scenario card: abrupt 50 % loss of effectiveness of the right knee at 3 s
name: knee_loe50
description: abrupt 50 % loss of effectiveness of the right knee at 3 s
duration: 10.0
faults:
  - channel: actuator
    type: loss_of_effectiveness
    joint: knee_r
    onset: 3.0
    profile: abrupt
    end: null
    params: {rho: 0.5}
noise: {torque: 0.0, encoder_std: 0.0}
uncertainty: {mass: 0.0, inertia: 0.0, com: 0.0, friction: 0.0}
human: {stride_time_cv: 0.0, amplitude_cv: 0.0}
