# Scenario card: all encoders quantised to 2048 counts per revolution (3.1 mrad) from the start
name: encoder_quantization
description: all encoders quantised to 2048 counts per revolution (3.1 mrad) from the start
duration: 10.0
faults:
  - channel: sensor
    type: quantization
    joints: [waist, hip_r, knee_r, ankle_r, hip_l, knee_l, ankle_l]
    onset: 0.0
    profile: abrupt
    end: null
    params: {counts_per_rev: 2048}
noise: {torque: 0.0, encoder_std: 0.0}
uncertainty: {mass: 0.0, inertia: 0.0, com: 0.0, friction: 0.0}
human: {stride_time_cv: 0.0, amplitude_cv: 0.0}
