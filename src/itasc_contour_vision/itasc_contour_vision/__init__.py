"""Vision contour estimator (camera 2).

Cue integration, flood fill with an automatic threshold, natural cubic spline,
knot tracking with an ISEF edge detector; tangent and curvature of the contour
at the contact point (docs/reference_task.md, the external estimators).
"""
