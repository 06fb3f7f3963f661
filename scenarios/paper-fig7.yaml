version: 1
name: paper-fig7
description: >-
  A target that rapidly changes speed (0.2-0.8 m/s) and direction (turns of up to 6 deg/s every
  20 s), with auv1 silent from 50 s and auv2 from 200 s (the paper's Fig. 7; speeds scaled by
  one half to the vehicle model's reach).
seed: 1
duration: 400
target:
  start: [0, 0, -10]
  motion:
    kind: segments
    segments:
      - {duration: 20, speed: 0.5, heading_deg: 0}
      - {duration: 20, speed: 0.8, turn_rate_deg_s: 4}
      - {duration: 20, speed: 0.3, turn_rate_deg_s: -6}
      - {duration: 20, speed: 0.7}
      - {duration: 20, speed: 0.2, turn_rate_deg_s: 6}
      - {duration: 20, speed: 0.8, turn_rate_deg_s: -3}
      - {duration: 20, speed: 0.5, turn_rate_deg_s: -5}
      - {duration: 20, speed: 0.3}
      - {duration: 20, speed: 0.8, turn_rate_deg_s: 5}
      - {duration: 20, speed: 0.4, turn_rate_deg_s: 2}
      - {duration: 20, speed: 0.7, turn_rate_deg_s: -6}
      - {duration: 20, speed: 0.2}
      - {duration: 20, speed: 0.8, turn_rate_deg_s: 3}
      - {duration: 20, speed: 0.5, turn_rate_deg_s: -4}
      - {duration: 20, speed: 0.3, turn_rate_deg_s: 6}
      - {duration: 20, speed: 0.7}
      - {duration: 20, speed: 0.6, turn_rate_deg_s: -6}
      - {duration: 20, speed: 0.2, turn_rate_deg_s: 4}
      - {duration: 20, speed: 0.8}
      - {duration: 20, speed: 0.4, turn_rate_deg_s: -2}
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
