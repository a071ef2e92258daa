"""Vision contour estimator: cue integration, flood fill with an automatic threshold, natural cubic spline, knot tracking with an ISEF edge detector; tangent and curvature at the contact point."""
