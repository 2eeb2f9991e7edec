# Scenario card: band-limited (0.5-4 Hz) disturbance torque of 8 N m RMS on both hips, 20 % torque noise
name: disturbance_band
description: band-limited (0.5-4 Hz) disturbance torque of 8 N m RMS on both hips, 20 % torque noise
duration: 10.0
faults: []
noise: {torque: 0.2, encoder_std: 0.0}
uncertainty: {mass: 0.0, inertia: 0.0, com: 0.0, friction: 0.0}
human: {stride_time_cv: 0.0, amplitude_cv: 0.0}
disturbance:
  type: band_limited
  joints: [hip_r, hip_l]
  amplitude: 8.0
  band_hz: [0.5, 4.0]
  components: 16
  onset: 0.0
  end: null
