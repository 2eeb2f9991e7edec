# Suite card: tuning on the contact ground. The tune suite's noise, fault and
# uncertainty variants, led by a fault-free, noise-free variant with plant uncertainty:
# on a real floor a set must first walk, and under the tune suite's 25 % torque noise no
# PFTC or AFTC candidate does (so the tune suite alone gives the search no gradient
# towards walking). Seeds from the tune range, disjoint from the leaderboard's.
name: tune_contact
description: contact-ground tuning suite - walking under plant uncertainty, then the tune suite's noise and fault variants, on disjoint seeds
scenarios:
  - tune_uncertainty
  - tune_noise_only
  - tune_loe
  - tune_bias
seeds: {start: 100000, count: 20}
