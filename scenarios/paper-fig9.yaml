version: 1
name: paper-fig9
description: >-
  Five AUVs with up to three silent at a time (the paper's Fig. 9): auv1 silent from 50 s to
  300 s, auv2 from 100 s, auv3 from 200 s, and at 300 s the flip: auv1 back online while auv4
  goes silent.
seed: 1
duration: 400
target:
  start: [0, 0, -10]
  motion:
    kind: segments
    segments:
      - {duration: 100, speed: 0.5, heading_deg: 0}
      - {duration: 60, speed: 0.5, turn_rate_deg_s: 1.5}
      - {duration: 80, speed: 0.5}
      - {duration: 60, speed: 0.5, turn_rate_deg_s: -1.5}
      - {duration: 100, speed: 0.5}
agents: {count: 5}
formation: {radius: 10, strategy: paper_score}
comms:
  byte_rate: 100
  header_bytes: 6               # 17 bytes on air: 0.17 s, so five 0.2 s slots fit a second
  broadcast_period: 1.0
  broadcast_phase: random
  mac: {kind: tdma, slot_s: 0.2}
  dropouts:
    - {node: auv1, start: 50, end: 300}
    - {node: auv2, start: 100}
    - {node: auv3, start: 200}
    - {node: auv4, start: 300}
