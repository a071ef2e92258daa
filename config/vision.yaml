# Parameters of the vision contour estimator (itasc_contour_vision): every one it declares (units and
# defaults: itasc-contour-estimator --help), loaded with
#   itasc-contour-estimator --ros-args --params-file config/vision.yaml
# Values for the simulated cell: camera 2 of config/sim.yaml (320 x 240,
# 50 deg vertical field of view: fx = fy = 120 / tan(25 deg) = 257.34 px,
# cx = 159.5, cy = 119.5) mounted as in config/cell.yaml.
contour_estimator:
  ros__parameters:
    # The contact point seen by camera 2: on the probe's +y side (tool (0, 0.01))
    # in the front plane, i.e. (0, -0.045, 0.175) in camera2_optical_frame: u = cx, v = cy - fy * 0.045 / 0.175 = 119.5 - 66.17.
    # Recompute both pixels when the camera's resolution or field of view changes.
    contact_pixel: [159.5, 53.33]   # px; node default [-1, -1] = the image centre
    # a point on the workpiece (the material is on the +v side of the contact point)
    seed_pixel: [159.5, 110.0]      # px; node default [-1, -1] = below the contact pixel
    working_distance: 0.175     # m, camera 2 to the front plane (metric scale of the curvature)
    # The probe hides part of the image near the contact point: its axis crosses
    # the front plane at (0, -0.055) in camera2_optical_frame (the camera sits
    # 55 mm beside it), radius 0.01 m, seen from 0.02 m to 0.175 m deep.
    # probe_radius 0 switches the probe mask off.
    probe_axis: [0.0, -0.055]
    probe_radius: 0.01
    probe_depth_range: [0.02, 0.175]
    knot_spacing_fraction: 0.1      # tracking knots every 0.1 x image width
    curvature_knot_fraction: 0.2    # curvature spline knots every 0.2 x image width
    min_quality: 0.35               # tracking quality that counts as lost (3 frames -> re-initialise)
    publish_debug_image: true       # only drawn while someone subscribes
    process_period: 0.01            # s, how often the newest image is looked at (older ones are dropped)
    retry_frames: 10                # in contact but no contour (segmentation failed): retry this often
    image_timeout: 1.0              # s without an image before /diagnostics warns
    max_stamp_ahead: 0.5            # s: an image stamped further ahead of the node's clock is refused
