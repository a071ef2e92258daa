# The second task: a 7-DOF arm keeps its camera on the closest person's head at a
# minimum distance, in the camera cell (config/cells/camera_cell.yaml). Read by
# itasc_core.tasks.camera_pointing.build(). Units: m, rad, s.
camera_pointing:
  cell: cells/camera_cell.yaml         # the cell description, relative to config/ (the sim bridge's cell_config)
  camera_frame: camera_optical_frame   # o1: z along the optical axis
  head_height: 1.60      # the head's centre above the floor [m] (config/people/camera_walk.yaml's walker)
  min_distance: 1.0      # z >= 1.0 m: the head's depth in the camera frame
  # Feedback gains K_p [1/s] of eq. (21), per constraint; one for all the posture rows.
  # centre_x, centre_y tuned in the closed loop of config/people/camera_tune.yaml (the tracker's
  # estimate jumps a little at each scan, 25 Hz; higher gains follow it, and its noise, faster).
  gains:
    centre_x: 8.0
    centre_y: 8.0
    min_distance: 2.0
    posture: 0.5
  # Bounds on the feedback term K_p (y_d - y_hat) [m/s at the head]: a person far off the optical axis
  # (the first estimate) is brought in at a bounded rate instead of a jump to the joint limits. Above a
  # walker's speed: the feedback must catch up with the lag a turn leaves.
  max_feedback:
    centre_x: 1.0
    centre_y: 1.0
  # The minimum distance is approached no faster than the arm can still stop [m/s^2] (Constraint.deceleration).
  deceleration:
    min_distance: 1.0
  # W_y diagonal, per constraint; one number or one per joint for the posture rows.
  weights:
    centre_x: 1.0
    centre_y: 1.0
    min_distance: 1.0
    posture: 1.0
  # W_q of the weighted pseudo-inverse: one number or one per joint (arm_joint_1 .. arm_joint_7).
  joint_weights: 1.0
  # Constant-velocity model of the person on the floor between the tracker's estimates (x_t, y_t).
  ekf:
    accel_noise: [1.0, 1.0]   # [m/s^2] spectral std
    P0_pos: [4.0, 4.0]        # [m^2] before the first estimate
    P0_vel: [1.0, 1.0]        # [m^2/s^2]
    gate: 0.999               # innovation gate (the task has no filtered measurement; kept for the controller)
  person_timeout: 0.5    # s without a tracker estimate: loop t's rows are switched off
