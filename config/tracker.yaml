# Parameters of the people tracker node (itasc_people_tracker, shared/TASK.md section 4).
#   itasc-people-tracker --ros-args --params-file config/tracker.yaml
#   ros2 run itasc_people_tracker people_tracker --ros-args --params-file config/tracker.yaml
people_tracker:
  ros__parameters:
    # pose of the laser_scanner frame in world: [x, y, z, yaw] (config/cell.yaml fixed_frames)
    scanner_pose: [1.0, -3.5, 0.30, 1.5707963267948966]
    # the closest person is measured from here until /people/reference_point arrives (robot 1's base)
    closest_to: [0.0, 0.0]
    # seconds (of scan time) a /people/reference_point stays valid
    reference_timeout: 2.0
    # "jpdaf": one Kalman filter per person; "sjpdaf": one particle filter per person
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
    # expected spread of one person's leg points [m] (VBC Wishart prior)
    person_std: 0.12
    # world circles [x, y, r, x, y, r, ...] whose scan points are never persons: robot 1's base
    # (0, 0) and robot 2's (2.3, 0) (config/cell.yaml). A moving arm is foreground the background
    # never absorbs; folded (joint 3 near its limit) robot 1's wrist and workpiece come down to the
    # scanner's 0.3 m height about 0.3 m from its base and made a phantom person there.
    # The full reach of the links at 0.3 m height (sampled over the joint limits: 1.57 m for
    # robot 1, 2.25 m for robot 2) is where people work, and a person must never be masked, so each
    # radius is the largest that keeps 0.05 m between it and the nearest scripted leg surface
    # (config/people, checked by tests/tracker/test_tracker_evaluation.py): robot 1 0.45 m
    # (experiment1.yaml person 3 passes 0.69 m from its base, legs 0.11 m beside the centre,
    # radius 0.06 m) covers its column (0.144 m) and the folded arm's phantom about 0.3 m out;
    # robot 2 0.65 m (many.yaml person 1 along y = -0.9) its column (0.192 m) and lower links.
    # Links reaching down to 0.3 m outside these circles can still look like a person: in two
    # earlier experiment-1 runs whose contact failed, the arms' non-person scan points lay 0.2 m to
    # 1.6 m from the bases (median 0.9 m), so these circles removed only part of those phantoms;
    # in a run that keeps contact the scanner sees no robot part outside them. A mask from the
    # robots' current link poses would be the complete answer. [] for none.
    ignore_regions: [0.0, 0.0, 0.45, 2.3, 0.0, 0.65]
