# Tracker test scene: people who pass close to a standing person. One stands 1.8 m in front of the
# scanner; a walker passes just behind them, 0.46 m from their centre, at 1.1 m/s, and comes back; another
# walks up and stands 0.46 m beside them for a while, then leaves, and a third walks past in front,
# 0.47 m from them (torsos are 0.4 m wide). Two tracks closer than the tracker's merge distance on two
# separate clusters are two people. Scanner at (1.0, -3.5) looking along +y.
duration: 40.0
persons:
  - id: 1
    heading: -1.5708
    shirt_rgba: [0.85, 0.75, 0.10, 1.0]
    path:
      - {xy: [0.8, -1.7]}
  - id: 2
    loop: true
    gait_frequency: 0.95
    shirt_rgba: [0.80, 0.15, 0.15, 1.0]
    path:
      - {xy: [-1.6, -1.24], pause: 1.0}
      - {xy: [3.2, -1.24], speed: 1.1, pause: 2.5}
      - {xy: [-1.6, -1.24], speed: 1.1, pause: 2.5}
  - id: 3
    appear: 3.0
    shirt_rgba: [0.20, 0.30, 0.80, 1.0]
    path:
      - {xy: [2.8, -2.6]}
      - {xy: [1.26, -1.7], speed: 0.8, pause: 9.0}
      - {xy: [3.2, -2.6], speed: 0.9}
  - id: 4
    appear: 20.0
    gait_frequency: 0.85
    shirt_rgba: [0.15, 0.55, 0.20, 1.0]
    path:
      - {xy: [-1.4, -2.17]}
      - {xy: [3.0, -2.17], speed: 0.9, pause: 1.0}
      - {xy: [-1.4, -2.17], speed: 0.9}
