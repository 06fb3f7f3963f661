version: 1
name: tdma-ring
description: >-
  Comms only: the aloha-ring nodes under TDMA. Each node owns a 0.245 s slot (airtime 0.23 s +
  the 20 m ring's 13.3 ms delay, rounded up) and a 5 ms guard, so a cycle takes 2 s: the
  broadcast period is 2 s to match, and no reception collides.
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
  broadcast_period: 2.0
  broadcast_phase: 0.0
  traffic: periodic
  mac: {kind: tdma, slot_s: 0.245, guard_s: 0.005}
  collisions: true
  half_duplex: true
  loss: {kind: none}
