# A leader and two followers about a still target, their track shared in a custom message.
# Needs the package installed (pip install examples/leader-follower): leader and follower
# are its entry points.
version: 1
name: leader-follower
description: >-
  auv1 tracks the target with its pinger and shares the track every 2 s in a target_track
  message (58 bits, 8 bytes); auv2 and auv3 steer to their slots about it.
seed: 7
duration: 60
agents:
  list:
    - {id: auv1, start: [20, 0, -10], behaviour: {kind: leader, bearing_deg: 0}}
    - {id: auv2, start: [0, 10, -10], behaviour: {kind: follower, bearing_deg: 120}}
    - {id: auv3, start: [0, -10, -10], behaviour: {kind: follower, bearing_deg: 240}}
target: {start: [12.34, -5.67, -10]}
sensing: {pinger_noise_m: 0.0, nav_error_m: 0.0}
messages:
  - name: target_track
    from: auv1
    on_demand: true
    priority: 1
    replace: newest
    fields:
      - {name: x, min: -500, max: 500, resolution: 0.1}
      - {name: y, min: -500, max: 500, resolution: 0.1}
      - {name: z, min: -100, max: 0, resolution: 0.1}
      - {name: vx, min: -3, max: 3, resolution: 0.01}
      - {name: vy, min: -3, max: 3, resolution: 0.01}
comms: {header_bytes: 4, broadcast_phase: random}
