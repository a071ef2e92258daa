# The paper's task (docs/reference_task.md): contour following among people.
# Read by itasc_core.tasks.contour_following.build(); the solver node passes
# the same values as ROS parameters (weights, gains, desired values may change
# while running). Units: m, rad, s, N.
contour_following:
  speed: 0.01            # y2 = s: desired sdot along the contour [m/s] (chosen: docs/readings.md)
  force: 30.0            # desired contact force [N] (chosen: docs/readings.md)
  stiffness: 5000.0      # K, contact stiffness [N/m]: y3 = force / K = 0.006 m
  friction: 0.02         # Coulomb coefficient probe/workpiece (materials, like K): turns the force direction z2 by atan(mu)
  # The friction angle atan(mu) is estimated while sliding, from z2 against camera 2's z3 at the same stamps,
  # starting from `friction`: a random walk (drift) from a prior (prior_std), both on the angle.
  friction_estimate:
    prior_std: 0.1       # [rad] about mu 0.1: the coefficient of the materials is rarely known better
    drift: 0.001         # [rad/sqrt(s)] the coefficient changes slowly along one workpiece
  depth: 0.01            # y1 = z: contact point below the front plane [m] (chosen)
  min_distance: 0.7      # y7 = x_b >= 0.7 m (horizontal, end effector of robot 1 to the closest person)
  head_height: 1.7       # o2c -> f2c: head height above the floor [m]
  # The published contour estimate (/itasc/contour_estimate) takes its shape below this arc length [m] from
  # the estimated tangent, above it from the contact points (docs/readings.md); 0: the points as recorded
  contour_smoothing: 0.05
  # Feedback gains K_p [1/s] of eq. (21); y2 is velocity-only (no feedback).
  gains:
    y1: 2.0
    y3: 2.0
    y4: 2.0
    y5: 2.0
    y6: 2.0
    y7: 2.0
    y8: 1.0
    y9: 1.0
    y10: 1.0
    secondary: 0.5
  # Bounds on the feedback term K_p (y_d - y_hat) [unit/s]: a person far off the
  # optical axis is brought in at a bounded rate instead of a joint-limit jump.
  max_feedback:
    y8: 0.2
    y9: 0.2
    y10: 0.3
  # Bounds on the whole rate an equality asks for, feedback + the uncertainty's motion (-B chidot_u)
  # [unit/s]: camera 1 lags a person walking past close by instead of panning robot 1, and the workpiece
  # under the probe, faster than robot 2 can follow (x_c, y_c in m/s at the person: ~rad/s at 1 m).
  max_rate:
    y8: 0.3
    y9: 0.3
    y10: 0.5
  # Inequalities: the deceleration [unit/s^2] the robots can keep the bound with. y7 >= 0.7 m is then
  # approached no faster than sqrt(2 a (y7 - 0.7)) as well as K_p (y7 - 0.7). A person walking up at v
  # makes robot 1 retreat from v^2 / 2a beyond the bound: with a well below what the drives reach (robot
  # 2's joints, about 2 m/s^2 at the flange) every walk-up started a retreat metres away, and nothing
  # brings robot 1 back, so it ratcheted away from its place until robot 2 lost the contour. At 3 m/s^2
  # the damper binds only for approaches faster than about 3 m/s and K_p's v / K_p sets the retreat's
  # start (chosen on tuning seeds 201-204, docs/results.md).
  deceleration:
    y7: 3.0
  # W_y diagonal. Experiment 2 sets y7..y10 (loops b and c) to 0.
  weights:
    y1: 1.0
    y2: 1.0
    y3: 1.0
    y4: 1.0
    y5: 1.0
    y6: 1.0
    y7: 1.0
    y8: 1.0
    y9: 1.0
    y10: 1.0
    secondary: 1.0
  # W_q of the weighted pseudo-inverse (docs/method.md), one per joint in the scene's order (robot 1, then
  # robot 2) or one number: the cost of moving a joint. Robot 1 holds the workpiece and camera 1, so its
  # joints cost more: the contour's motion relative to the workpiece (its in-plane rotation a full round)
  # goes to robot 2, and robot 1 moves where camera pointing and the minimum distance need it
  # (docs/results.md, notes).
  joint_weights: [10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
  # Measurement noise (standard deviations) per reading.
  noise:
    force: 1.0           # z1 [N]
    theta_force: 0.05    # z2 [rad]
    theta_camera: 0.03   # z3 [rad] at confidence 1
    # z6 [m]: the sensor's noise is 0.5 mm, but the one laser on the poorly calibrated robot 2 sees the plane
    # relative to robot 1's flange through robot 2's base error, which shifts by millimetres as robot 1
    # moves: read at 0.5 mm, that drift becomes a plane tilt; 2 mm converges too slowly on a still plane
    laser: 0.001
  # Constant-velocity motion model of the uncertainty coordinates:
  # order y_u, theta_u, x_p, y_p, h_u, alpha_u, beta_u.
  ekf:
    accel_noise: [0.002, 0.05, 1.0, 1.0, 1.0e-6, 1.0e-6, 1.0e-6]   # [unit/s^2] spectral std
    # Prior of loop d's plane (h_u, alpha_u, beta_u): the poorly calibrated robots' relative pose shows
    # mostly as an offset (2 cm std), a clamped workpiece tilts little (0.01 rad std), so a height error
    # is not explained as a tilt.
    P0_pos: [1.0e-4, 0.01, 4.0, 4.0, 4.0e-4, 1.0e-4, 1.0e-4]
    P0_vel: [1.0e-6, 1.0e-4, 1.0, 1.0, 1.0e-8, 1.0e-8, 1.0e-8]
    gate: 0.999          # innovation gate: chi-square acceptance probability
    # The coordinates live in robot 1's flange frame, but the robots' relative calibration error is fixed
    # in the world: as robot 1 turns the workpiece (experiment 1: camera pointing, keeping clear of people)
    # that error turns in the flange frame and the plane and the contour seem to move. Variance std^2 per
    # radian robot 1 turns [unit/sqrt(rad)], about the size of the calibration error (cm, 0.01 rad); 0 for
    # a cell calibrated to a fraction of a millimetre. Robot 1 still (experiment 2) adds nothing.
    rotation_drift: [0.01, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0]
  approach:
    speed: 0.005         # guarded approach: penetration rate until contact [m/s]
    contact_force: 5.0   # contact established above this force [N]
    lost_contact_time: 0.2   # below half that force this long [s]: contact lost, approach again
    # Back to a contour the model has followed (a lost contact): the model's gap less return_margin [m]
    # (about the calibration error robot 1's turns carry into the model) closes at up to return_speed [m/s].
    return_speed: 0.05
    return_margin: 0.01
  person_timeout: 0.5    # s without a tracker estimate: loops b and c are switched off
  laser_timeout: 0.2     # s without a laser reading: loop d's coordinates are held (at 0 before the first)
