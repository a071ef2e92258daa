# Experiment 2 of the paper (docs/reference_task.md, the two experiments): contour following only;
# the weights of loops b and c are 0, and robot 1 holds the workpiece still (below). `itasc-experiment experiment2`.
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
    # loops b (minimum distance) and c (camera pointing) off; robot 1's posture rows (ys1-ys6) and robot 2's
    # wrist row (ys11) weigh 10x so robot 2 alone follows the contour (docs/reference_task.md says why)
    parameters: {use_sim_time: true, weights.loop_b: 0.0, weights.loop_c: 0.0,
                 weights.ys1: 10.0, weights.ys2: 10.0, weights.ys3: 10.0, weights.ys4: 10.0,
                 weights.ys5: 10.0, weights.ys6: 10.0, weights.ys11: 10.0}
