# The workpiece of docs/reference_task.md (itasc_sim_bridge.workpiece): a
# 30 mm plate held by robot 1; front plane z = 0 of the `workpiece` frame,
# material at z in [-thickness, 0]. Its outline is the polar curve
#   r(phi) = r0 (1 + sum_k cos[k-1] cos(k phi) + sin[k-1] sin(k phi))
# scaled to `perimeter`, shifted so that s = 0 lies at `start_xy` with tangent +y
# (followed counter-clockwise seen from +z). These coefficients give a curvature
# between about -1.1 1/m (a shallow concave stretch, radius ~0.95 m, far above the
# probe's 0.01 m) and 11 1/m along 1.6 m of arc, like the paper's Fig. 6b.
# `generator: random` with a `seed` (and optional harmonics, max_curvature,
# min_concave_radius) draws a different outline instead.
contour:
  generator: fourier
  r0: 0.2374
  perimeter: 1.6
  cos: [0.0, -0.0118, 0.1787, 0.0046, -0.0077, 0.024]
  sin: [0.0, 0.0071, -0.0184, -0.0042, -0.0011, -0.006]
  start_xy: [0.25, 0.0]
thickness: 0.03
# a saturated blue: stands out from the grey room, the orange robots and skin tones
rgba: [0.05, 0.25, 0.95, 1.0]
# outline vertex spacing of the rendered/collision mesh (m): chord error < 0.03 mm
mesh_spacing: 0.002
