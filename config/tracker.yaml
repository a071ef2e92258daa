# Parameters of the people tracker node (itasc_people_tracker; docs/design.md): every one it declares
# (units and defaults: itasc-people-tracker --help), loaded with
#   itasc-people-tracker --ros-args --params-file config/tracker.yaml
#   ros2 run itasc_people_tracker people_tracker --ros-args --params-file config/tracker.yaml
people_tracker:
  ros__parameters:
    # pose of the laser_scanner frame in world: [x, y, z, yaw] (config/cell.yaml fixed_frames)
    scanner_pose: [1.0, -3.5, 0.30, 1.5707963267948966]
    # the scans' frame_id: a scan in another frame is refused ("" = whatever the first scan has)
    scanner_frame: laser_scanner
    # the closest person is measured from here until /people/reference_point arrives (robot 1's base)
    closest_to: [0.0, 0.0]
    # seconds (of scan time) a /people/reference_point stays valid
    reference_timeout: 2.0
    # "jpdaf": one Kalman filter per person; "sjpdaf": one particle filter per person (n_particles each)
    method: jpdaf
    n_particles: 200
    # background: foreground when P(beam from environment) < threshold; start-up phase in scans;
    # time constant [s] of the slow adaptation afterwards
    background_threshold: 0.5
    startup_scans: 25
    adaptation_time: 120.0
    # constant-velocity model: white-acceleration density [m^2/s^3]; cluster centre noise [m]
    process_noise: 0.5
    measurement_std: 0.08
    # P_D of a visible person; clutter clusters per m^2 per scan
    detection_probability: 0.9
    clutter_density: 0.02
    # a confirmed track coasts this long [s] without detection while occluded
    max_coast: 3.0
    # a track missed while visible may have stopped walking: its motion is kept with probability
    # exp(-dt / stop_time) per scan [s] (0: always)
    stop_time: 0.3
    # expected spread of one person's leg points [m] (VBC Wishart prior)
    person_std: 0.12
    # a foreground return with no other within this [m] is a spurious one (dust, mixed pixel,
    # reflection), not a leg: a person's two legs are always closer together
    isolation_radius: 0.4
    # the robots' URDF ("" = the latched /robot_description topic); with /joint_states it places each
    # link's collision geometry, and scan points within robot_mask_margin [m] of a link's surface are
    # not persons (range noise, joint-state latency of a moving arm, calibration error)
    robot_description: ""
    robot_mask_margin: 0.1
    # extra world circles [x, y, r, x, y, r, ...] whose scan points are never persons (fixed objects
    # the background cannot learn); the robots need none. [] for none.
    ignore_regions: []
    # a scan stamped more than this [s] ahead of the node's clock is refused (a wrong clock or stamp)
    max_stamp_ahead: 0.5
