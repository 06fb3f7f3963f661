version: 1
name: paper-fig4
description: >-
  Three AUVs hold a 10 m circle around a target cruising at a constant 0.5 m/s that changes
  direction, with no communication loss (the paper's Fig. 4). The paper's shark cruised at
  0.75-2 m/s; our vehicle model tops out at about 1.1 m/s in surge, so speeds are scaled by
  one half (see docs/paper-figures.md).
seed: 1
duration: 400
target:
  start: [0, 0, -10]
  motion:
    kind: segments
    segments:
      - {duration: 100, speed: 0.5, heading_deg: 0}
      - {duration: 60, speed: 0.5, turn_rate_deg_s: 1.5}     # a right turn to east
      - {duration: 80, speed: 0.5}
      - {duration: 60, speed: 0.5, turn_rate_deg_s: -1.5}    # back to north
      - {duration: 100, speed: 0.5}
agents: {count: 3}
formation: {radius: 10, strategy: paper_score}
comms:
  byte_rate: 100
  header_bytes: 12
  broadcast_period: 1.0
  broadcast_phase: random
  mac: {kind: tdma, slot_s: 0.3}
