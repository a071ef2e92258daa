# Experiment 1 of the paper (docs/reference_task.md, the two experiments): three people (one
# standing, two walking), all constraints on. `itasc-experiment experiment1`.
duration: 160.0          # sim s: the whole contour (about 1.5 m at 0.01 m/s) after the approach
ready_timeout: 90.0      # wall s for every node to show up
sim_node: sim_bridge
ready_topics: [/clock, /joint_states, /scan, /camera2/image_raw, /people/poses, /contour/tangent,
               /joint_velocity_controller/commands]
record:
  args: [--all]
nodes:
  sim_bridge:
    executable: itasc-sim-bridge
    params_files: [sim.yaml]
    # time 0 waits for the tracker and the contour estimator too: their first readings at a fixed sim time
    parameters: {people_scenario: experiment1,
                 wait_for_topics: [/joint_states, /ft_sensor/wrench, /laser_distance/range, /scan,
                                   /camera2/image_raw]}
  people_tracker:
    executable: itasc-people-tracker
    params_files: [tracker.yaml]
    parameters: {use_sim_time: true}
  contour_estimator:
    executable: itasc-contour-estimator
    params_files: [vision.yaml]
    parameters: {use_sim_time: true}
  solver:
    executable: itasc-solver
    params_files: [solver.yaml]
    parameters: {use_sim_time: true}
