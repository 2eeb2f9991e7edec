# Scenario card: tuning variant, 15 % plant uncertainty, no torque noise, no fault
name: tune_uncertainty
description: tuning variant, 15 % plant uncertainty (drawn per seed), no torque noise, no fault
duration: 10.0
faults: []
noise: {torque: 0.0, encoder_std: 0.0}
uncertainty: {mass: 0.15, inertia: 0.15, com: 0.15, friction: 0.15}
human: {stride_time_cv: 0.0, amplitude_cv: 0.0}
