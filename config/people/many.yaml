# Tracker test scene: eight people. Four walk back and forth on lanes
# y = -0.9, -1.5, -2.1, -2.7 (0.6 m apart, so they hide each other from the
# scanner at (1.0, -3.5)), two walk up and down beside the lanes, two stand.
# Nobody comes closer than 0.5 m to anybody else (crossing.yaml is the scene
# for people who cross).
duration: 60.0
persons:
  - id: 1
    loop: true
    shirt_rgba: [0.80, 0.15, 0.15, 1.0]
    path:
      - {xy: [-1.8, -0.9]}
      - {xy: [3.8, -0.9], speed: 1.2, pause: 1.0}
      - {xy: [-1.8, -0.9], speed: 1.0, pause: 1.0}
  - id: 2
    loop: true
    gait_frequency: 0.8
    shirt_rgba: [0.15, 0.55, 0.20, 1.0]
    path:
      - {xy: [3.8, -1.5]}
      - {xy: [-1.8, -1.5], speed: 0.6, pause: 2.0}
      - {xy: [3.8, -1.5], speed: 0.7, pause: 1.0}
  - id: 3
    loop: true
    gait_frequency: 1.0
    shirt_rgba: [0.20, 0.30, 0.80, 1.0]
    path:
      - {xy: [0.5, -2.1]}
      - {xy: [3.8, -2.1], speed: 0.9, pause: 1.5}
      - {xy: [-1.8, -2.1], speed: 0.9, pause: 1.5}
      - {xy: [0.5, -2.1], speed: 0.9}
  - id: 4
    loop: true
    shirt_rgba: [0.85, 0.75, 0.10, 1.0]
    path:
      - {xy: [-1.0, -2.7]}
      - {xy: [1.4, -2.7], speed: 0.5, pause: 3.0}
      - {xy: [-1.0, -2.7], speed: 0.8, pause: 2.0}
  - id: 5
    loop: true
    gait_frequency: 0.85
    shirt_rgba: [0.60, 0.20, 0.70, 1.0]
    path:
      - {xy: [4.4, -0.8], pause: 2.0}
      - {xy: [4.4, -2.4], speed: 0.7, pause: 2.0}
      - {xy: [4.4, -0.8], speed: 0.7}
  - id: 6
    loop: true
    gait_frequency: 0.95
    shirt_rgba: [0.10, 0.60, 0.65, 1.0]
    path:
      - {xy: [-2.4, -2.4]}
      - {xy: [-2.4, -1.4], speed: 0.5, pause: 3.0}
      - {xy: [-2.4, -2.4], speed: 0.6, pause: 1.0}
  - id: 7
    heading: 0.0
    shirt_rgba: [0.95, 0.55, 0.10, 1.0]
    path:
      - {xy: [-2.4, -0.8]}
  - id: 8
    heading: 3.1416
    shirt_rgba: [0.45, 0.45, 0.45, 1.0]
    path:
      - {xy: [4.3, -3.0]}
