# The people tracker in the camera cell (config/cells/camera_cell.yaml, simulated with
# config/sim_camera_cell.yaml):
#   itasc-people-tracker --ros-args --params-file config/tracker_camera_cell.yaml
# config/tracker.yaml's scanner pose and ignore regions are the paper's cell's; the rest as there
# (see its comments) except process_noise.
people_tracker:
  ros__parameters:
    # the cell's laser_scanner frame in world [x, y, z, yaw]: in front of the arm's pedestal, looking along -y
    scanner_pose: [0.0, -0.30, 0.30, -1.5707963267948966]
    # the closest person is measured from the arm's base (the pedestal at the origin)
    closest_to: [0.0, 0.0]
    reference_timeout: 2.0
    method: jpdaf
    n_particles: 200
    background_threshold: 0.5
    startup_scans: 25
    adaptation_time: 120.0
    # white-acceleration density [m^2/s^3] of the constant-velocity model: higher than the paper's cell's
    # 0.5, so a walker's turn shows in the estimate sooner; this cell expects one person, so the wider
    # gates it gives cost nothing in association
    process_noise: 2.0
    measurement_std: 0.08
    detection_probability: 0.9
    clutter_density: 0.02
    max_coast: 3.0
    # a track missed while visible may have stopped walking: its motion is kept with probability
    # exp(-dt / stop_time) per scan [s] (0: always)
    stop_time: 0.3
    person_std: 0.12
    # no circles: the pedestal stands behind the scanner, outside its 180 deg field of view, and at the
    # task's postures the arm stays far above the scan plane
    ignore_regions: []
