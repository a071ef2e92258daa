# Tracker test scene: people entering and leaving the scanner's field of view.
# The scanner at (1.0, -3.5) sees the half-plane y > -3.5; people appear behind
# it (y = -4.3) or at the room's left edge and walk in, and leave the same way.
duration: 45.0
persons:
  - id: 1
    # stands near the robots at the start, then walks out behind the scanner
    shirt_rgba: [0.80, 0.15, 0.15, 1.0]
    leave: end
    path:
      - {xy: [1.8, -1.6], pause: 10.0}
      - {xy: [-0.2, -4.3], speed: 1.0}
  - id: 2
    appear: 2.0
    leave: end
    shirt_rgba: [0.15, 0.55, 0.20, 1.0]
    path:
      - {xy: [-0.5, -4.3]}
      - {xy: [0.0, -1.5], speed: 0.9, pause: 4.0}
      - {xy: [2.5, -4.3], speed: 1.0}
  - id: 3
    appear: 8.0
    leave: end
    shirt_rgba: [0.20, 0.30, 0.80, 1.0]
    path:
      - {xy: [-2.8, -2.0]}
      - {xy: [4.8, -1.4], speed: 1.1}
  - id: 4
    appear: 15.0
    leave: end
    gait_frequency: 0.8
    shirt_rgba: [0.85, 0.75, 0.10, 1.0]
    path:
      - {xy: [4.3, -4.3]}
      - {xy: [3.0, -1.8], speed: 0.7, pause: 5.0}
      - {xy: [3.8, -4.3], speed: 0.9}
  - id: 5
    appear: 28.0
    leave: 41.0
    shirt_rgba: [0.60, 0.20, 0.70, 1.0]
    path:
      - {xy: [-2.8, -1.0]}
      - {xy: [2.8, -1.0], speed: 0.6}
      - {xy: [2.8, -4.3], speed: 0.6}
