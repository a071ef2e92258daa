# The camera cell's scene (config/cells/camera_cell.yaml: the arm on its pedestal
# at the origin, its camera at about (0, -0.73, 1.44) looking along -y, the
# scanner at (0, -0.3, 0.3) looking the same way). One person walks a loop in
# front of the arm: across it along y = -2.3 (0.7 m/s), a turn away from it
# (0.5 m/s), back across along y = -3.0 (0.8 m/s) and a turn towards it
# (0.6 m/s), 1.6-2.6 m from the camera, between the room's posts. Head centre
# at 1.60 m above the floor (hip 0.90 + torso 0.55 + neck 0.04 + head radius
# 0.11), the camera_pointing task's head_height. Lap 10.1 s.
duration: 40.0
persons:
  - id: 1
    loop: true
    gait_frequency: 0.9
    hip_height: 0.90
    torso: [0.40, 0.24, 0.55]
    head_radius: 0.11
    shirt_rgba: [0.80, 0.15, 0.15, 1.0]
    path:
      - {xy: [-1.3, -2.3], pause: 0.8}
      - {xy: [1.3, -2.3], speed: 0.7}
      - {xy: [1.2, -2.95], speed: 0.5}
      - {xy: [-1.2, -3.05], speed: 0.8}
      - {xy: [-1.3, -2.3], speed: 0.6}
