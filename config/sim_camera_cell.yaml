# The simulated camera cell (config/cells/camera_cell.yaml: one LBR 7-DOF arm with a
# camera, a fixed laser scanner, one walking person), loaded with
#   itasc-sim-bridge --ros-args --params-file config/sim_camera_cell.yaml
# or itasc_sim_bridge.config.load_sim_config() for a Scene without ROS. The parameters
# not set here have their defaults (itasc_sim_bridge/config.py DEFAULTS). The cell has no
# workpiece, probe, F/T or laser distance sensor: those topics are not published.
sim_bridge:
  ros__parameters:
    physics_rate: 1000.0
    real_time_factor: 1.0
    lockstep: false
    lockstep_timeout: 1.0
    wait_for_subscribers: 0     # counts /joint_states only here (the cell's one controller input)
    duration: 0.0
    seed: 0
    lazy_cameras: true
    async_cameras: true
    command_timeout: 0.1
    joint_names: [""]           # the contract names arm_joint_1 .. arm_joint_7
    command_topics: ["/joint_velocity_controller/commands"]   # 7 values
    # rad/s^2 per joint, base to flange (a light arm's drives); velocity and position limits from lbr7.urdf
    acceleration_limits: [4.0, 4.0, 5.0, 5.0, 8.0, 8.0, 10.0]
    initial_posture: [0.0]      # the cell's nominal_posture
    cell_config: cells/camera_cell.yaml
    environment_config: ""      # the room of config/environment.yaml
    people_scenario: camera_walk
    calibration:
      # no robot 2 and no workpiece in this cell: the nominal model is the true one
      robot2_base: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      workpiece: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    rates:
      joint_states: 250.0       # also the control period
      clock: 250.0
      scan: 25.0
      # the arm's camera (/camera/image_raw, /camera/camera_info): off, since camera_pointing takes
      # the person from the laser scanner's tracker and no node needs the images; > 0 to watch it
      camera: 0.0
      tf: 50.0
      ground_truth_people: 25.0
      diagnostics: 1.0
    scan:
      n_beams: 361
      fov_deg: 180.0
      range_min: 0.05
      range_max: 8.0
      noise_std: 0.01
    camera:
      width: 320
      height: 240
      fov_y_deg: 50.0
      near: 0.02
      far: 10.0
      noise_std: 2.0
