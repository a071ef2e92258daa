# A second robot cell, for the camera_pointing task: one 7-DOF LBR arm on a
# pedestal keeps a camera on a person walking in front of it. Same format as
# config/cell.yaml (itasc_core.description.cell builds the URDF from it; the sim
# bridge runs it with config/sim_camera_cell.yaml):
#   world -> arm_base_link -> arm_link_1..7 -> arm_flange -> arm_tool0 -> camera_optical_frame
# Poses are [x, y, z] in metres and URDF [roll, pitch, yaw] in radians,
# relative to the parent frame.
#
# Geometry (world z up; the room of config/environment.yaml):
#  * the arm's base stands on a 0.8 m pedestal at the world origin, turned so
#    that its +x (where joint 1 = 0 reaches) points along -y_world, towards the
#    people. At the nominal posture the camera is at about (0, -0.73, 1.44),
#    its optical axis along -y_world, 5 deg above the horizontal (a head at
#    1.6 m, 2 m away, is near the image centre).
#  * the people walk in x -1.4..1.4, y -2.3..-3.2 (config/people/camera_walk.yaml),
#    1.5-3 m from the camera, between the room's two posts.
#  * the laser scanner stands at shin height in front of the pedestal, looking
#    along -y_world like the camera: the walkers cross its view sideways, so
#    both legs show, and its range error lies along the optical axis, where it
#    moves the head least in the image. The pedestal is behind it, out of its
#    180 deg field of view.

robots:
  arm:
    urdf: lbr7.urdf
    prefix: arm_
    base: {xyz: [0.0, 0.0, 0.8], rpy: [0.0, 0.0, -1.5707963267948966]}

# Fixed frames carried by the arm. `geometry` (optional) is a visual and collision shape in that frame.
tools:
  camera_optical_frame:
    # z along the flange axis (forward), x right and y down in the image (x = -y of the flange, y = its
    # x, which points down at the nominal posture); 6 cm above the flange axis, 4 cm in front of the flange
    parent: arm_tool0
    xyz: [-0.06, 0.0, 0.04]
    rpy: [0.0, 0.0, -1.5707963267948966]
    geometry: {box: {size: [0.05, 0.05, 0.08]}, rgba: [0.1, 0.1, 0.1, 1.0], xyz: [0.0, 0.0, -0.04]}

# Fixed in the world.
fixed_frames:
  pedestal:
    # a column under the arm's base (its top at the base, 0.8 m)
    parent: world
    xyz: [0.0, 0.0, 0.4]
    rpy: [0.0, 0.0, 0.0]
    geometry: {cylinder: {radius: 0.15, length: 0.8}, rgba: [0.4, 0.4, 0.42, 1.0]}
  laser_scanner:
    # x (the middle beam) along -y_world, 0.15 m in front of the pedestal
    parent: world
    xyz: [0.0, -0.30, 0.30]
    rpy: [0.0, 0.0, -1.5707963267948966]

# Nominal posture (rad): the task's posture rows pull the joints here and the
# simulated cell starts here. Elbow (joint 4) and wrist (joint 6) bent, away
# from the stretched-arm singularities; joint 1 pans the camera.
nominal_posture:
  arm_joint_1: 0.0
  arm_joint_2: 0.5
  arm_joint_3: 0.0
  arm_joint_4: -1.4
  arm_joint_5: 0.0
  arm_joint_6: -0.42
  arm_joint_7: 0.0
