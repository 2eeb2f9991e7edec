# Scenario card: two faults with staggered onsets, 40 % loss at the right knee at 3 s, -15 N m bias at the left hip at 5 s
name: multi_fault
description: two faults with staggered onsets, 40 % loss at the right knee at 3 s, -15 N m bias at the left hip at 5 s
duration: 10.0
faults:
  - channel: actuator
    type: loss_of_effectiveness
    joint: knee_r
    onset: 3.0
    profile: abrupt
    end: null
    params: {rho: 0.4}
  - channel: actuator
    type: bias
    joint: hip_l
    onset: 5.0
    profile: abrupt
    end: null
    params: {bias: -15.0}
noise: {torque: 0.0, encoder_std: 0.0}
uncertainty: {mass: 0.0, inertia: 0.0, com: 0.0, friction: 0.0}
human: {stride_time_cv: 0.0, amplitude_cv: 0.0}
