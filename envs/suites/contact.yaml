# Suite card: the contact ground (run with --env-id ExoFaultContact-v0 --duration 20, harness off).
name: contact
description: ExoFaultContact-v0 - real foot contact and real falls; nominal walking and the main actuator faults, 20 s episodes
scenarios: [nominal, knee_loe50, paper, hip_bias]
seeds: {start: 0, count: 5}
