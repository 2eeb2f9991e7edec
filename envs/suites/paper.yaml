# Suite card: the scenarios and seeds the leaderboard reports.
name: paper
description: leaderboard suite - the paper's test conditions, the main single and combined actuator faults, an encoder fault
scenarios: [nominal, noise_only, paper, knee_loe50, incipient_knee, hip_bias, multi_fault,
            encoder_bias_knee]
seeds: {start: 0, count: 5}
