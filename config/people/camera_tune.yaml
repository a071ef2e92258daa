# A second scene for the camera cell (config/cells/camera_cell.yaml), other than
# camera_walk.yaml: the camera_pointing task's gains are tuned here and judged
# on camera_walk. One person walks a zig-zag loop in front of the arm with a
# sharp turn (about 150 deg) at its left end and a pause at its right end,
# 1.7-2.3 m from the camera, at 0.5-0.8 m/s. Head centre at 1.60 m above the
# floor, as in camera_walk.yaml. Lap 9.1 s.
duration: 40.0
persons:
  - id: 1
    loop: true
    gait_frequency: 0.85
    hip_height: 0.90
    torso: [0.40, 0.24, 0.55]
    head_radius: 0.11
    shirt_rgba: [0.20, 0.30, 0.80, 1.0]
    path:
      - {xy: [1.2, -2.5], pause: 1.0}
      - {xy: [-0.2, -3.0], speed: 0.8}
      - {xy: [-1.3, -2.4], speed: 0.6}
      - {xy: [0.2, -2.4], speed: 0.7}
      - {xy: [1.2, -2.5], speed: 0.5}
