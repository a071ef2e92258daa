# Tracker test scene: a standing person hidden behind another. One stands 3.2 m in front of the scanner;
# a second walks into the line between them, 1.7 m from the scanner, stands there for 6 s, walks off to
# the side and comes back for another 5 s. While hidden, the far person's legs give no return, though
# beams pass beside him. A third walks across behind them both. Scanner at (1.0, -3.5) looking along +y.
duration: 40.0
persons:
  - id: 1
    heading: -1.5708
    shirt_rgba: [0.85, 0.75, 0.10, 1.0]
    path:
      - {xy: [1.3, -0.3]}
  - id: 2
    gait_frequency: 0.9
    shirt_rgba: [0.20, 0.30, 0.80, 1.0]
    path:
      - {xy: [2.9, -2.2], pause: 2.0}
      - {xy: [1.16, -1.8], speed: 0.8, pause: 6.0}
      - {xy: [2.6, -2.4], speed: 0.8, pause: 4.0}
      - {xy: [1.17, -1.8], speed: 0.8, pause: 5.0}
      - {xy: [-0.8, -2.4], speed: 0.9}
  - id: 3
    appear: 6.0
    shirt_rgba: [0.80, 0.15, 0.15, 1.0]
    path:
      - {xy: [3.5, 0.4]}
      - {xy: [-1.5, 0.4], speed: 1.0}
