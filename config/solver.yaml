# Parameters of the solver node (itasc_core `solver`), loaded with
#   --ros-args --params-file config/solver.yaml
# Task values (desired values, gains, weights, noise) come from
# config/task_contour_following.yaml and may be overridden here or at run time
# as weights.<y>, gains.<y>, desired.<y>; weights.loop_b / weights.loop_c scale
# whole loops (0 turns experiment 1 into experiment 2).
solver:
  ros__parameters:
    # The task: a registered name (itasc-task-info --list) or package.module:function, and its
    # configuration file ("" = the task's own, here config/task_contour_following.yaml)
    task: contour_following
    task_config: ""
    # Model: the cell URDF (robot_description string or urdf_path; empty = the
    # project's config/cell.yaml). joint_names: the 12 joints in command order.
    robot_description: ""
    urdf_path: ""
    joint_names: [robot1_joint_1, robot1_joint_2, robot1_joint_3, robot1_joint_4, robot1_joint_5, robot1_joint_6,
                  robot2_joint_1, robot2_joint_2, robot2_joint_3, robot2_joint_4, robot2_joint_5, robot2_joint_6]
    # [""] = one 12-joint JointGroupVelocityController on /joint_velocity_controller/commands;
    # or one topic per robot, e.g. [/robot1_controller/commands, /robot2_controller/commands]
    command_topics: [""]
    rate: 250.0                  # Hz, on the latest inputs
    step_on_joint_states: false  # true: one step per /joint_states message (lockstep, deterministic replay)
    enabled: true
    start_phase: approach        # approach -> contour (at contact) -> stop (end of contour)
    stop_arc_length: 1.5         # m of contour, then a clean stop
    # Safety: joint states older than this many control periods zero the commands
    joint_state_timeout_periods: 3.0
    ft_timeout: 0.1              # s
    force_limit: 120.0           # N
    person_predict: 1.0          # s
    fallback_speed: 0.1          # m/s the kept distance grows at once person_predict has run out
    max_inflation: 1.0           # m it grows by at most (robot 2 follows robot 1 that far)
    # the frame kept at the minimum distance from the person as well as o1b (robot 1's flange): loop b's
    # o1b is the workpiece frame in front of it, so y7's bound grows as the person's direction needs ("" = o1b only)
    distance_frame: robot1_tool0
    joint_limit_margin: 0.02     # rad
    joint_limit_horizon: 0.2     # s
    # rad/s^2 per joint in command order: the drives' acceleration limits (the URDF has none);
    # commands stay within what the joints reach in one control period. Set them to the real cell's.
    acceleration_limits: [4.0, 4.0, 4.0, 8.0, 8.0, 10.0, 3.0, 3.0, 3.0, 6.0, 6.0, 8.0]
    # share of those limits a command may change by from one period to the next (each drive ramps to its
    # new command at its own limit; the figures behind the value: docs/results_notes.md)
    acceleration_share: 0.7
    # share of one period's reach the levels below the top may take each joint away from the top level's
    # own motion (0: no such bound); it removes the commands' two-period cycle (docs/solver.md)
    lower_level_reach: 0.0
    # where the solve within that box starts: rest (the free directions and a scaled top level slow
    # down) or present (they keep the joints' present velocity: the least acceleration; docs/solver.md)
    solve_from: rest
    acceleration_box: true       # the solver's joint box also holds what the drives reach in one period
    retreat_speed: 0.005         # m/s: above force_limit the probe backs off at this rate
    use_vision: true             # false: ignore /contour/tangent (a cell without camera 2)
    vision_min_confidence: 0.3   # tangents below this confidence are not used
    # The paper's task's own (itasc-task-info contour_following lists them all)
    camera_demote_hold: 1.0      # s the primary level must fit before camera pointing returns to it
    person_sigma_margin: 2.0     # standard deviations of the person estimate added to the minimum distance (<= 0.2 m)
    probe_mass: 0.45             # kg below the F/T sensor's measuring frame (config/cell.yaml's probe)
    tare_on_start: true          # zero the F/T bias from the first reading, if it shows no load
    tare_max_force: 5.0          # N beyond the probe's weight and the kept bias: a load, not a bias (no tare)
    ft_bias_file: ""             # the bias kept across restarts ("" = $ROS_HOME/itasc/ft_bias.yaml)
    # An estimate whose sensor the innovation gate rejects this many times in a row starts over from its
    # prior covariance (the sensor is right, the estimate locked off); only for these measurements
    max_rejections: 15
    recover_measurements: [z6]
