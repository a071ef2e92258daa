# The robot cell of docs/reference_task.md (the cell): one source of truth for the
# simulated cell (itasc_sim_bridge) and the solver's model (itasc_core).
# itasc_core.description.cell builds the cell URDF from this file:
#   world -> robotN_base_link -> robotN_link_1..6 -> robotN_flange -> robotN_tool0
#   -> the tool frames below (workpiece, camera1_optical_frame, ft_sensor, probe,
#      camera2_optical_frame, laser_distance).
# Poses are [x, y, z] in metres and URDF [roll, pitch, yaw] in radians,
# relative to the parent frame.
#
# Geometry of the nominal set-up (world z up):
#  * robot 1's flange points along +x_world; its workpiece's front plane faces
#    robot 2 (normal = workpiece z = +x_world, vertical plane);
#    workpiece x is horizontal (+y_world) and workpiece y points up.
#  * robot 2 stands opposite (base yaw = pi); its probe axis points along
#    -x_world into the plate. In robot2_tool0 the workpiece material lies on
#    the +y side of the probe at the contact point: the laser distance beam
#    (+y offset) lands on the plate; camera 2 sits on the same side, so the
#    contact point (on the probe's +y side) is not hidden behind the probe. The contour is followed counter-clockwise seen from
#    +z of the workpiece (material on the left of the direction of motion).
#  * the people walk on the -y_world side, where the fixed laser scanner
#    looks towards the robots; camera 1 looks along -y_world.

robots:
  robot1:
    urdf: kuka_ir160.urdf
    prefix: robot1_
    base: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
  robot2:
    urdf: kuka_ir361.urdf
    prefix: robot2_
    base: {xyz: [2.3, 0.0, 0.0], rpy: [0.0, 0.0, 3.141592653589793]}

# Fixed frames carried by the robots. `geometry` (optional) is a visual and
# collision shape in that frame, so PyBullet renders it (camera 2 sees the probe).
tools:
  workpiece:
    # front plane of the workpiece, 0.12 m in front of the flange (holder + 30 mm plate)
    parent: robot1_tool0
    xyz: [0.0, 0.0, 0.12]
    rpy: [0.0, 0.0, 1.5707963267948966]
  workpiece_holder:
    parent: robot1_tool0
    xyz: [0.0, 0.0, 0.045]
    rpy: [0.0, 0.0, 0.0]
    geometry: {cylinder: {radius: 0.06, length: 0.09}, rgba: [0.3, 0.3, 0.3, 1.0]}
  camera1_optical_frame:
    # z forward along -y of the flange (towards the people), y down (flange x)
    parent: robot1_tool0
    xyz: [-0.10, -0.10, 0.0]
    rpy: [1.5707963267948966, 1.5707963267948966, 0.0]
    geometry: {box: {size: [0.05, 0.05, 0.08]}, rgba: [0.1, 0.1, 0.1, 1.0]}
  ft_sensor:
    parent: robot2_tool0
    xyz: [0.0, 0.0, 0.045]
    rpy: [0.0, 0.0, 0.0]
    geometry: {cylinder: {radius: 0.045, length: 0.045}, rgba: [0.6, 0.6, 0.65, 1.0], xyz: [0.0, 0.0, -0.0225]}
  probe:
    # on the probe axis at its tip, z along the axis away from the flange
    parent: ft_sensor
    xyz: [0.0, 0.0, 0.20]
    rpy: [0.0, 0.0, 0.0]
    geometry: {cylinder: {radius: 0.01, length: 0.20}, rgba: [0.85, 0.85, 0.85, 1.0], xyz: [0.0, 0.0, -0.10]}
  camera2_optical_frame:
    # optical axis parallel to the probe axis, 55 mm beside it: a fronto-parallel
    # view of the front plane (working distance 0.175 m) with the contact point
    # 45 mm off the optical axis, towards -v (up in the image)
    parent: robot2_tool0
    xyz: [0.0, 0.055, 0.06]
    rpy: [0.0, 0.0, 0.0]
    geometry: {box: {size: [0.03, 0.03, 0.05]}, rgba: [0.1, 0.1, 0.1, 1.0], xyz: [0.0, 0.0, -0.03]}
  laser_distance:
    # beam along +z, parallel to the probe axis at a 30 mm lateral offset,
    # landing 20 mm inside the contour at the contact point
    parent: robot2_tool0
    xyz: [0.0, 0.03, 0.06]
    rpy: [0.0, 0.0, 0.0]
    geometry: {box: {size: [0.02, 0.02, 0.04]}, rgba: [0.8, 0.1, 0.1, 1.0], xyz: [0.0, 0.0, -0.02]}

# Fixed in the world.
fixed_frames:
  laser_scanner:
    parent: world
    xyz: [1.0, -3.5, 0.30]
    rpy: [0.0, 0.0, 1.5707963267948966]

probe:
  radius: 0.01     # R, m
  mass: 0.45       # kg below the F/T sensor's measuring frame (gravity compensation)
  com: [0.0, 0.0, 0.10]   # in ft_sensor

# Nominal working posture (rad): the 12 secondary constraints y_si = q_i pull
# the joints here, and the simulated cell starts here. The probe is then
# about 30 mm off the contour's start point (the guarded approach closes it).
nominal_posture:
  robot1_joint_1: 0.0
  robot1_joint_2: 0.0
  robot1_joint_3: 0.5
  robot1_joint_4: 0.0
  robot1_joint_5: -0.5
  robot1_joint_6: 0.0
  robot2_joint_1: -0.3044
  robot2_joint_2: 0.056
  robot2_joint_3: 0.7958
  robot2_joint_4: -0.3956
  robot2_joint_5: -0.8913
  robot2_joint_6: 0.2566
