# Scenario card: 20 % torque noise and 20 % plant parameter uncertainty, no fault
name: noise_only
description: 20 % torque noise and 20 % plant parameter uncertainty, no fault
duration: 10.0
faults: []
noise: {torque: 0.2, encoder_std: 0.0}
uncertainty: {mass: 0.2, inertia: 0.2, com: 0.2, friction: 0.2}
human: {stride_time_cv: 0.0, amplitude_cv: 0.0}
