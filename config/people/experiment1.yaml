# Experiment 1 of docs/reference_task.md: three people around the cell while
# the robots follow the contour. World frame of config/cell.yaml; the scanner
# is at (1.0, -3.5) looking along +y, robot 1's flange at about (0.87, 0, 1.0).
#  * person 1 stands (the whole run) to the right of the walking area;
#  * person 2 walks back and forth along y = -2.0; at t = 4.5 s it is on the
#    scanner's ray x = 1 in front of person 3 (occlusion), it passes behind
#    post_a (config/environment.yaml) around x = 3.1 and, between x = 2.4 and
#    3.3, in front of person 1;
#  * person 3 walks a loop that crosses person 2's line twice, comes to
#    0.47 m (horizontally) from robot 1's flange, so that the 0.7 m
#    minimum-distance constraint (y7) must act, waits there and leaves again.
# Both loops have different periods (20.2 s and 19.8 s), so the walkers'
# encounters change from lap to lap over the 240 s run.
duration: 240.0
persons:
  - id: 1
    heading: 1.5708          # facing the robots
    shirt_rgba: [0.80, 0.15, 0.15, 1.0]
    path:
      - {xy: [3.3, -1.1]}
  - id: 2
    loop: true
    gait_frequency: 0.95
    shirt_rgba: [0.15, 0.55, 0.20, 1.0]
    path:
      - {xy: [-1.8, -2.0], pause: 1.7}
      - {xy: [3.8, -2.0], speed: 1.0, pause: 3.4}
      - {xy: [-1.8, -2.0], speed: 0.8, pause: 2.5}
  - id: 3
    loop: true
    gait_frequency: 0.85
    hip_height: 0.95
    torso: [0.42, 0.25, 0.58]
    shirt_rgba: [0.20, 0.30, 0.80, 1.0]
    path:
      - {xy: [3.6, -3.0]}
      - {xy: [1.0, -1.2], speed: 0.7}
      - {xy: [0.87, -0.47], speed: 0.5, pause: 3.2}
      - {xy: [-1.0, -1.0], speed: 0.9}
      - {xy: [-1.2, -2.8], speed: 1.1, pause: 1.4}
      - {xy: [0.6, -2.9], speed: 1.0}
      - {xy: [2.0, -3.3], speed: 1.0}
      - {xy: [3.6, -3.0], speed: 1.2, pause: 0.8}
