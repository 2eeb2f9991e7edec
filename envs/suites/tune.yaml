# Suite card: scenarios and seeds for tuning and RL training, disjoint from the leaderboard's.
# Its scenarios are variants (other joints, onsets and magnitudes) and its seeds come
# from a range the leaderboard suites never use.
name: tune
description: tuning and training suite - variants of the leaderboard scenarios on disjoint seeds
scenarios:
  - tune_noise_only
  - tune_paper
  - tune_loe
  - tune_bias
  - tune_stuck
  - tune_incipient
  - tune_outage
  - tune_encoder_bias
  - tune_multi
seeds: {start: 100000, count: 20}
