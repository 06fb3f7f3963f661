version: 1
name: aloha-ring
description: >-
  Comms only: 8 static nodes on a 10 m circle broadcast 23-byte position packets (12-byte
  header + 11-byte compact message) once a second at 100 bytes/s under pure ALOHA. Offered
  load 8 x 0.23 s/s = 1.84: most receptions collide.
seed: 1
duration: 1000
agents:
  count: 8
  vehicle: static
formation:
  radius: 10
comms:
  byte_rate: 100
  header_bytes: 12
  message_encoding: compact
  broadcast_period: 1.0
  broadcast_phase: random
  traffic: periodic
  mac: {kind: aloha}
  collisions: true
  half_duplex: true
  loss: {kind: none}
