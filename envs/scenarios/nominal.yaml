# Scenario card: healthy exoskeleton, no noise, exact plant model
name: nominal
description: healthy exoskeleton, no noise, exact plant model
duration: 10.0
faults: []
noise: {torque: 0.0, encoder_std: 0.0}
uncertainty: {mass: 0.0, inertia: 0.0, com: 0.0, friction: 0.0}
human: {stride_time_cv: 0.0, amplitude_cv: 0.0}
