# The static room around the robot cell (itasc_sim_bridge.environment).
# World frame of config/cell.yaml: z up, robot 1's base at (0, 0), robot 2's
# at (2.3, 0); the laser scanner stands at (1.0, -3.5, 0.30) looking along +y.
# People walk in x -2..4, y -3.2..-0.6 (config/people/*.yaml).
#
# Everything here is static (mass 0). The scanner's horizontal plane (0.30 m)
# cuts the walls, the table's and cabinet's legs/sides, the posts, the robot
# bases and the people's legs: the table legs and the posts are the leg-like
# clutter the people tracker must learn as background.
#
# Boxes: centre [x, y, z] and full size [sx, sy, sz] in metres, optional yaw
# (rad). Colours are RGBA 0..1.

floor:
  # a large thin box rather than a plane, so its extent is visible to camera 1
  centre: [1.0, -1.25, -0.025]
  size: [8.0, 6.5, 0.05]
  rgba: [0.55, 0.55, 0.52, 1.0]

walls:
  # the wall behind the robots (y = +2)
  - {name: wall_back, centre: [1.0, 2.05, 1.25], size: [8.2, 0.1, 2.5], rgba: [0.80, 0.80, 0.76, 1.0]}
  # x = -3 and x = 5
  - {name: wall_left, centre: [-3.05, -1.25, 1.25], size: [0.1, 6.7, 2.5], rgba: [0.78, 0.80, 0.82, 1.0]}
  - {name: wall_right, centre: [5.05, -1.25, 1.25], size: [0.1, 6.7, 2.5], rgba: [0.78, 0.80, 0.82, 1.0]}
  # behind the scanner (y = -4.5): the background camera 1 sees behind the people
  - {name: wall_front, centre: [1.0, -4.55, 1.25], size: [8.2, 0.1, 2.5], rgba: [0.70, 0.74, 0.78, 1.0]}

tables:
  # a work table in the scanner's view beside the walking area: four legs at scanner height
  - name: table
    centre: [-2.1, 0.6]          # x, y of the top's centre
    top_size: [1.2, 0.7, 0.04]   # the top's full size
    height: 0.75                 # floor to the top's upper face
    leg_size: 0.05               # square legs, side length
    leg_inset: 0.04              # from the top's edges to the legs' outer faces
    yaw: 0.0
    rgba: [0.55, 0.40, 0.25, 1.0]

cabinets:
  - {name: cabinet, centre: [4.45, 1.35, 0.95], size: [0.9, 0.5, 1.9], rgba: [0.35, 0.40, 0.45, 1.0]}

posts:
  # thin vertical poles about a leg's width: clutter the tracker must treat as background.
  # post_a stands in the walking area: from the scanner it hides walkers on y = -2.0
  # around x = 3.1 (config/people/occlusion.yaml, experiment1.yaml).
  - {name: post_a, xy: [2.0, -2.8], radius: 0.05, height: 1.4, rgba: [0.25, 0.25, 0.25, 1.0]}
  - {name: post_b, xy: [-2.2, -2.9], radius: 0.04, height: 1.1, rgba: [0.25, 0.25, 0.25, 1.0]}
