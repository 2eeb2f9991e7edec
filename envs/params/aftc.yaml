params:
  fdi_threshold:
  - 2.6588
  - 3.0581
  - 4.6646
  - 5.8652
  - 3.5475
  - 6.6726
  - 10.2796
  fdi_threshold_noisy:
  - 12.3013
  - 11.8846
  - 23.6012
  - 21.2446
  - 16.1421
  - 27.9268
  - 19.1109
fdi_threshold_provenance:
  procedure: 'calibrate_thresholds: margin x max fault-free |residual| after warm-up'
  scenario: nominal
  seeds:
  - 10
  - 11
  - 12
  - 13
  - 14
  - 15
  - 16
  - 17
  margin: 2.0
  warmup_s: 0.5
  duration_s: null
  aftc_params: {}
fdi_threshold_noisy_provenance:
  procedure: 'calibrate_thresholds: margin x max fault-free |residual| after warm-up'
  scenario: noise_only
  seeds:
  - 10
  - 11
  - 12
  - 13
  - 14
  - 15
  - 16
  - 17
  margin: 2.0
  warmup_s: 0.5
  duration_s: null
  aftc_params: {}
