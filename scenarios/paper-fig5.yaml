version: 1
name: paper-fig5
description: >-
  As paper-fig4, with two instances of communication loss (the paper's Fig. 5): auv1 stops
  transmitting at 50 s and auv2 at 200 s; the others keep estimating them with their EKFs.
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
  dropouts:
    - {node: auv1, start: 50}
    - {node: auv2, start: 200}
