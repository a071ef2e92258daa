# Parameters of the simulated robot cell (itasc_sim_bridge), loaded with
#   itasc-sim-bridge --ros-args --params-file config/sim.yaml
# and read by itasc_sim_bridge.config.load_sim_config() for a Scene built
# without ROS (tests, benchmarks). Every name with its unit and default:
# itasc-sim-bridge --help (itasc_sim_bridge/config.py DEFAULTS). Rates are Hz of
# sim time and must divide physics_rate; 0 switches a topic off. A cell with
# further cameras adds rates.<camera> (10 Hz) for each.
sim_bridge:
  ros__parameters:
    physics_rate: 1000.0        # joint integration steps per sim second
    real_time_factor: 1.0       # sim seconds per wall second; 0 = as fast as possible
    # wall seconds the sim may fall behind that pace and catch up; further behind (a loaded machine) it runs
    # on slower than real time instead of sprinting through control periods with stale commands
    max_lag: 0.02
    lockstep: false             # true: after each /joint_states wait for the next command
    lockstep_timeout: 1.0       # wall seconds to wait for it before stepping on
    # hold sim time 0 until each of wait_for_topics has this many matched subscribers (e.g. 2: the solver
    # and a recorder) and, in lockstep, each command topic a publisher; at most the timeout (wall s).
    # itasc-experiment sets it to its nodes and recorder
    wait_for_subscribers: 0
    wait_for_topics: [/joint_states, /ft_sensor/wrench, /laser_distance/range]
    wait_for_subscribers_timeout: 30.0
    wait_for_subscribers_settle: 0.5   # wall s after they matched, for the readers' side to match too
    duration: 0.0               # stop after this many sim seconds (0 = until Ctrl-C); CLI --duration
    seed: 0                     # one seed for every noise stream (F/T, laser, scanner, cameras, gait)
    lazy_cameras: true          # render a camera only while its image or camera_info has a subscriber
                                # (rendering is most of the cost, as with a lazy camera driver)
    async_cameras: true         # each camera renders in a process of its own, so the physics keeps its
                                # pace (out of lockstep a frame due while the last renders is dropped)
    lockstep_camera_latency: 0.02   # lockstep: a frame is published this many sim s after its own time
    command_timeout: 0.1        # watchdog: sim seconds without a command before the arms brake to rest
    # command order and JointState names; [""] = the contract names robot1_joint_1 .. robot2_joint_6.
    # Other names (e.g. joint_a1 ..) rename the joints in that order, as a foreign cell would.
    joint_names: [""]
    # one topic with 12 values, or one topic per robot (6 values each, in joint_names order)
    command_topics: ["/joint_velocity_controller/commands"]
    # rad/s^2 per joint (robot 1 then robot 2); velocity and position limits come from the URDFs
    acceleration_limits: [4.0, 4.0, 4.0, 8.0, 8.0, 10.0, 3.0, 3.0, 3.0, 6.0, 6.0, 8.0]
    initial_posture: [0.0]      # [0.0] = cell.yaml nominal_posture; else 12 values (rad)
    cell_config: ""             # "" = config/cell.yaml
    workpiece_config: ""        # "" = config/workpiece.yaml
    environment_config: ""      # "" = config/environment.yaml, "none" = empty room
    people_scenario: experiment1   # a scenario in config/people/, a path, or "none"
    # sensor outages, each "<sensor>:<start s>:<duration s>" in sim time: the sensor publishes nothing from
    # start for duration; sensors by their rates.* names (ft_sensor, laser_distance, scan, camera1, camera2),
    # e.g. ["ft_sensor:12.5:1.0", "laser_distance:20.5:1.0"]; [""] = none
    outages: [""]
    calibration:
      # the true cell differs from its nominal model (cell.yaml) by these errors,
      # [dx, dy, dz, droll, dpitch, dyaw] (m, rad): true = nominal * error
      robot2_base: [0.004, -0.012, 0.006, 0.0, 0.0, 0.008]   # the poorly calibrated relative pose (mostly in the front plane)
      workpiece: [0.0, 0.0, 0.002, 0.005, -0.005, 0.0]    # loop d: front-plane height and tilts
    rates:
      joint_states: 250.0       # also the control period (lockstep granularity)
      clock: 250.0
      ft_sensor: 250.0
      laser_distance: 50.0
      scan: 25.0
      camera1: 10.0
      camera2: 10.0
      tf: 50.0
      ground_truth_people: 25.0
      diagnostics: 1.0
    ft:
      stiffness: 5000.0         # N/m, contact spring on the probe's penetration (the task's K, docs/reference_task.md)
      friction: 0.02            # Coulomb coefficient along the sliding direction
      bias: [0.8, -0.5, 1.2, 0.02, -0.01, 0.005]   # N, N m: a constant offset, as a real sensor's
      noise_force_std: 0.2      # N
      noise_torque_std: 0.005   # N m
    laser_distance:
      range_min: 0.03           # m
      range_max: 0.6            # m
      noise_std: 0.0005         # m
      field_of_view: 0.002      # rad (a laser spot)
    scan:
      n_beams: 361
      fov_deg: 180.0
      range_min: 0.05
      range_max: 8.0
      noise_std: 0.01           # m (SICK LMS class)
      # isolated spurious returns per scan (dust, mixed pixels, reflections; uniform over the field,
      # in front of the beam's surface) and the probability per beam of no echo, both on their own
      # seeded stream; 0 and 0 = an ideal scanner. A SICK LMS1xx-class scanner indoors: about 2 lone
      # false echoes a scan (0.5 % of 361 beams) and 0.5 % of beams without echo (dark or glancing
      # surfaces), the order a real indoor recording of such a scanner shows.
      spurious_rate: 2.0
      dropout_probability: 0.005
    camera:                     # both cameras
      width: 320
      height: 240
      fov_y_deg: 50.0
      near: 0.02
      far: 10.0
      noise_std: 2.0            # grey levels
