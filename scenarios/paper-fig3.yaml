version: 1
name: paper-fig3
description: >-
  The LQR step of the paper's Fig. 3: one vehicle from rest at the origin to x = 2 m, y = 1 m.
  The set-point comes from the formation layer: a still target placed so that the nearest point
  of its 10 m circle is (2, 1, -10); sensing noise is off so the step is clean.
seed: 1
duration: 40
target:
  start: [6.472135955, 3.236067977, -10]   # (2, 1) + 10 m along (2, 1)/sqrt(5)
  motion: {kind: still}
agents:
  list:
    - {id: auv1, start: [0, 0, -10]}
formation: {radius: 10}
sensing: {pinger_noise_m: 0.0, nav_error_m: 0.0}
output: {state_rate: 20}
