# Tracker test scene: a group of three walking side by side, 0.5 m apart,
# across the scanner's view and back; the middle one is often hidden behind
# the nearest one. A fourth person stands apart.
duration: 45.0
persons:
  - id: 1
    loop: true
    shirt_rgba: [0.80, 0.15, 0.15, 1.0]
    path:
      - {xy: [-1.8, -1.2]}
      - {xy: [3.8, -1.2], speed: 0.8, pause: 3.0}
      - {xy: [-1.8, -1.2], speed: 0.8, pause: 3.0}
  - id: 2
    loop: true
    gait_frequency: 0.85
    shirt_rgba: [0.15, 0.55, 0.20, 1.0]
    path:
      - {xy: [-1.8, -1.7]}
      - {xy: [3.8, -1.7], speed: 0.8, pause: 3.0}
      - {xy: [-1.8, -1.7], speed: 0.8, pause: 3.0}
  - id: 3
    loop: true
    gait_frequency: 0.95
    shirt_rgba: [0.20, 0.30, 0.80, 1.0]
    path:
      - {xy: [-1.8, -2.2]}
      - {xy: [3.8, -2.2], speed: 0.8, pause: 3.0}
      - {xy: [-1.8, -2.2], speed: 0.8, pause: 3.0}
  - id: 4
    heading: 3.1416
    shirt_rgba: [0.85, 0.75, 0.10, 1.0]
    path:
      - {xy: [4.3, -0.9]}
