# Scenario card: tuning variant, 50 % loss at the right ankle at 2 s, then +12 N m bias at the waist at 4.5 s
name: tune_multi
description: tuning variant, 50 % loss at the right ankle at 2 s, then +12 N m bias at the waist at 4.5 s
duration: 10.0
faults:
  - channel: actuator
    type: loss_of_effectiveness
    joint: ankle_r
    onset: 2.0
    profile: abrupt
    end: null
    params: {rho: 0.5}
  - channel: actuator
    type: bias
    joint: waist
    onset: 4.5
    profile: abrupt
    end: null
    params: {bias: 12.0}
noise: {torque: 0.0, encoder_std: 0.0}
uncertainty: {mass: 0.0, inertia: 0.0, com: 0.0, friction: 0.0}
human: {stride_time_cv: 0.0, amplitude_cv: 0.0}
