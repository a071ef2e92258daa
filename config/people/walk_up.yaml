# Solver test scene (tests/experiment/test_tracker_fallback.py): one person walks up to about 1 m from
# robot 1's flange (at about (0.87, 0)) while the robots follow the contour and stands there, steps back
# and walks up again, slower. World frame of config/cell.yaml; the scanner at (1.0, -3.5) looks along +y.
# Nobody else.
duration: 36.0
persons:
  - id: 1
    heading: 1.5708          # facing the robots
    shirt_rgba: [0.20, 0.30, 0.80, 1.0]
    path:
      - {xy: [1.1, -3.1], pause: 6.0}
      - {xy: [0.9, -1.0], speed: 0.6, pause: 9.0}    # there at 9.5 s
      - {xy: [1.2, -2.8], speed: 1.0, pause: 0.2}
      - {xy: [0.9, -1.0], speed: 0.5}                # from 20.5 s, there again at 24.2 s
