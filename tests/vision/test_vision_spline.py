"""Parametric natural cubic spline: geometry, conventions, least-squares fit, even knots."""

from __future__ import annotations

import numpy as np
import pytest

from itasc_contour_vision.spline import NaturalSpline, fit_natural_spline, wrap_line_angle


def _arc(radius: float, centre=(0.0, 0.0), a0=0.2, a1=1.4, n=9):
    a = np.linspace(a0, a1, n)
    return np.stack([centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a)], axis=1)


def test_line_angle_convention():
    assert wrap_line_angle(np.pi) == pytest.approx(0.0)
    assert wrap_line_angle(np.pi / 2) == pytest.approx(-np.pi / 2)
    assert wrap_line_angle(-np.pi / 2) == pytest.approx(-np.pi / 2)
    s = NaturalSpline(np.array([[0.0, 0.0], [10.0, 10.0], [20.0, 20.0]]))
    assert s.line_angle(5.0) == pytest.approx(np.pi / 4)  # from +u towards +v (down in the image)
    back = NaturalSpline(np.array([[20.0, 20.0], [10.0, 10.0], [0.0, 0.0]]))
    assert back.line_angle(5.0) == pytest.approx(np.pi / 4)  # a line has no direction


def test_curvature_of_an_arc_and_its_sign():
    r = 50.0
    s = NaturalSpline(_arc(r, n=25))  # counter-clockwise in (u, v): turns towards +normal
    t = 0.5 * s.length
    assert s.curvature(t)[0] == pytest.approx(1.0 / r, rel=0.02)
    # the centre (0, 0) is on the normal side: material inside the arc = convex = positive
    p, n = s(t), s.normal(t)[0]
    assert np.dot(-p, n) > 0
    assert s.signed_curvature(t, material_side=+1)[0] > 0
    assert s.signed_curvature(t, material_side=-1)[0] < 0


def test_closest_parameter_and_even_resampling():
    s = NaturalSpline(_arc(80.0, n=12))
    q = s(30.0) + 3.0 * s.normal(30.0)[0]
    assert s.closest_parameter(q) == pytest.approx(30.0, abs=0.05)
    even = s.resampled(10.0)
    gaps = np.linalg.norm(np.diff(even.knots, axis=0), axis=1)
    assert np.ptp(gaps) < 0.05 * gaps.mean()
    assert even.length == pytest.approx(s.length, rel=1e-3)


def test_least_squares_fit_bridges_a_gap_and_recovers_the_curvature():
    r = 120.0
    a = np.linspace(0.3, 1.5, 400)
    pts = np.stack([r * np.cos(a), r * np.sin(a)], axis=1)
    rng = np.random.default_rng(0)
    pts += rng.normal(0.0, 0.2, pts.shape)
    t = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    keep = (a < 0.8) | (a > 1.0)  # a gap of 24 px, as the probe makes
    fit = fit_natural_spline(pts[keep], t[keep], np.linspace(0.0, t[-1], 6))
    tm = fit.closest_parameter(np.array([r * np.cos(0.9), r * np.sin(0.9)]))
    assert np.linalg.norm(fit(tm) - [r * np.cos(0.9), r * np.sin(0.9)]) < 0.5
    assert fit.curvature(tm)[0] == pytest.approx(1.0 / r, rel=0.1)


def test_bad_knots_are_rejected():
    with pytest.raises(ValueError):
        NaturalSpline(np.array([[0.0, 0.0]]))
    with pytest.raises(ValueError):
        NaturalSpline(np.array([[0.0, 0.0], [np.nan, 1.0], [2.0, 2.0]]))
    with pytest.raises(ValueError):
        NaturalSpline(np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 1.0]]))
