# Suite card: every shipped leaderboard scenario (each fault type at least once), more seeds.
name: full
description: every leaderboard scenario, covering every actuator, sensor and process effect
scenarios:
  - nominal
  - noise_only
  - paper
  - knee_loe50
  - hip_bias
  - knee_sine_bias
  - ankle_stuck
  - incipient_knee
  - waist_outage
  - knee_torque_limit
  - hip_intermittent
  - multi_fault
  - encoder_bias_knee
  - encoder_drift_hip
  - encoder_noise_ankle
  - encoder_freeze_knee
  - encoder_dropout_hip
  - encoder_quantization
  - encoder_delay_knee
  - disturbance_band
seeds: {start: 0, count: 10}
