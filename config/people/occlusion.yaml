# Tracker test scene: occlusions. Seen from the scanner at (1.0, -3.5),
#  * person 1 walks along y = -2.0 and passes behind post_a (at (2.0, -2.8),
#    config/environment.yaml), whose shadow crosses that line at x = 3.1;
#  * person 2 stands at (1.2, -1.0), hidden whenever person 1 passes x = 1.1.
duration: 40.0
persons:
  - id: 1
    loop: true
    shirt_rgba: [0.15, 0.55, 0.20, 1.0]
    path:
      - {xy: [-0.5, -2.0]}
      - {xy: [4.5, -2.0], speed: 0.8, pause: 2.0}
      - {xy: [-0.5, -2.0], speed: 1.0, pause: 2.0}
  - id: 2
    heading: -1.5708
    shirt_rgba: [0.80, 0.15, 0.15, 1.0]
    path:
      - {xy: [1.2, -1.0]}
