version: 1
name: snr-line
description: >-
  Comms only, range-limited by the sonar equation: five static nodes 1 km apart on a line at
  20 m depth, a 150 dB source at 25 kHz over 5 kHz of band in Wenz noise (shipping 0.5, wind
  5 m/s): SNR = SL - TL - NL, lost below 8 dB, so neighbours up to 2 km apart hear each other
  and 3 km is out of reach.
seed: 1
duration: 600
agents:
  list:
    - {id: n0, start: [0, 0, -20], vehicle: static}
    - {id: n1, start: [1000, 0, -20], vehicle: static}
    - {id: n2, start: [2000, 0, -20], vehicle: static}
    - {id: n3, start: [3000, 0, -20], vehicle: static}
    - {id: n4, start: [4000, 0, -20], vehicle: static}
comms:
  byte_rate: 100
  header_bytes: 12
  broadcast_period: 10.0
  broadcast_phase: random
  jitter: 2.0
  mac: {kind: aloha}
  loss: {kind: snr, threshold_db: 8}
  phy: {source_level_db: 150, frequency_khz: 25, bandwidth_khz: 5, shipping: 0.5, wind_mps: 5}
