# The solver node in the camera cell (config/cells/camera_cell.yaml), running the camera_pointing task:
#   itasc-solver --ros-args --params-file config/solver_camera_cell.yaml
# The parameters not set here have the node's defaults (config/solver.yaml lists them all); the joint
# names and the model come from the task's cell.
solver:
  ros__parameters:
    task: camera_pointing
    task_config: ""              # "" = config/task_camera_pointing.yaml
    rate: 250.0                  # Hz
    # rad/s^2 per joint, base to flange: the arm's drives (config/sim_camera_cell.yaml simulates them)
    acceleration_limits: [4.0, 4.0, 5.0, 5.0, 8.0, 8.0, 10.0]
    acceleration_share: 0.7
