"""Parametric natural cubic spline of the contour in the image (docs/reference_task.md, step 2-4).

The contour is ``r(t) = (u(t), v(t))``, each coordinate a natural cubic spline
(zero second derivative at both ends) through the knots ``r_k`` at parameters
``t_k`` (cumulative chord length, so ``t`` is close to arc length in pixels).

Because a natural spline is linear in its knot values, ``r(t) = sum_k B_k(t) r_k``
with cardinal basis functions ``B_k``, fitting the knots to many edge points is
a linear least-squares problem (:func:`fit_natural_spline`); a small penalty on
second differences of the knots bridges gaps without edge points (the probe).

Geometry at parameter ``t``:

* tangent angle of the *line* ``atan2(v', u')`` wrapped to [-pi/2, pi/2)
  (the contract's convention: from the image's +u axis towards +v),
* curvature ``kappa = (u' v'' - v' u'') / |r'|^3`` in 1/px; its sign is made
  "positive where the material is convex" by :meth:`NaturalSpline.signed_curvature`.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline


def wrap_line_angle(angle: np.ndarray | float) -> np.ndarray | float:
    """Angle of an undirected line in [-pi/2, pi/2)."""
    return np.mod(np.asarray(angle) + np.pi / 2.0, np.pi) - np.pi / 2.0


def chord_parameters(points: np.ndarray) -> np.ndarray:
    d = np.linalg.norm(np.diff(points, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(d)])


class NaturalSpline:
    """Natural cubic spline through ``knots`` (K x 2, pixels), K >= 2."""

    def __init__(self, knots: np.ndarray, params: np.ndarray | None = None):
        knots = np.asarray(knots, dtype=np.float64)
        if knots.ndim != 2 or knots.shape[1] != 2 or len(knots) < 2:
            raise ValueError(f"need at least 2 knots as a K x 2 array, got {knots.shape}")
        if not np.all(np.isfinite(knots)):
            raise ValueError("knots must be finite")
        t = chord_parameters(knots) if params is None else np.asarray(params, dtype=np.float64)
        if np.any(np.diff(t) <= 0):
            raise ValueError("knot parameters must be strictly increasing (duplicate knots?)")
        self.knots = knots
        self.t = t
        self._cs = CubicSpline(t, knots, bc_type="natural", axis=0)

    @property
    def length(self) -> float:
        return float(self.t[-1] - self.t[0])

    def __call__(self, t: np.ndarray | float, der: int = 0) -> np.ndarray:
        return self._cs(t, der)

    def tangent(self, t: np.ndarray | float) -> np.ndarray:
        d = np.atleast_2d(self._cs(t, 1))
        return d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)

    def normal(self, t: np.ndarray | float) -> np.ndarray:
        """Unit normal ``(-v', u')/|r'|``: the tangent turned by +90 deg (from +u towards +v)."""
        tg = self.tangent(t)
        return np.stack([-tg[:, 1], tg[:, 0]], axis=1)

    def line_angle(self, t: float) -> float:
        d = self._cs(t, 1)
        return float(wrap_line_angle(np.arctan2(d[1], d[0])))

    def curvature(self, t: np.ndarray | float) -> np.ndarray:
        """Curvature (1/px), positive when the curve turns towards :meth:`normal`."""
        d1 = np.atleast_2d(self._cs(t, 1))
        d2 = np.atleast_2d(self._cs(t, 2))
        cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
        return cross / np.maximum(np.linalg.norm(d1, axis=1) ** 3, 1e-12)

    def signed_curvature(self, t: np.ndarray | float, material_side: int) -> np.ndarray:
        """Curvature (1/px), positive where the material is locally convex.

        ``material_side`` = +1 if the material lies on the :meth:`normal` side.
        The curve bends towards the centre of curvature; the material is convex
        there when that centre lies inside the material, i.e. when the curve
        turns towards the material side.
        """
        return self.curvature(t) * float(material_side)

    def closest_parameter(self, point: np.ndarray, samples_per_px: float = 0.5) -> float:
        """Parameter of the curve point closest to ``point`` (coarse sampling + Newton refinement)."""
        p = np.asarray(point, dtype=np.float64)
        n = max(16, int(self.length * samples_per_px))
        ts = np.linspace(self.t[0], self.t[-1], n)
        d2 = np.sum((self._cs(ts) - p) ** 2, axis=1)
        t = float(ts[int(np.argmin(d2))])
        for _ in range(6):
            r = self._cs(t) - p
            d1 = self._cs(t, 1)
            dd = self._cs(t, 2)
            g = float(r @ d1)
            hss = float(d1 @ d1 + r @ dd)
            if hss <= 1e-9:
                break
            t = float(np.clip(t - g / hss, self.t[0], self.t[-1]))
        return t

    def sample(self, spacing: float) -> tuple[np.ndarray, np.ndarray]:
        """Points every ~``spacing`` px: ``(params, points)``."""
        n = max(2, int(np.ceil(self.length / spacing)) + 1)
        ts = np.linspace(self.t[0], self.t[-1], n)
        return ts, self._cs(ts)

    def resampled(self, spacing: float) -> NaturalSpline:
        """The same curve with knots evenly spaced by arc length (keeps the tracking well posed)."""
        ts = np.linspace(self.t[0], self.t[-1], max(200, int(self.length * 2)))
        pts = self._cs(ts)
        s = chord_parameters(pts)
        n = max(2, int(round(s[-1] / spacing)) + 1)
        targets = np.linspace(0.0, s[-1], n)
        knots = np.stack([np.interp(targets, s, pts[:, 0]), np.interp(targets, s, pts[:, 1])], axis=1)
        return NaturalSpline(knots)


def basis_matrix(knot_params: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``B[i, k] = B_k(t_i)``: the natural cubic spline through unit knot vectors, evaluated at ``t``."""
    k = len(knot_params)
    return CubicSpline(knot_params, np.eye(k), bc_type="natural", axis=0)(t)


def fit_natural_spline(points: np.ndarray, params: np.ndarray, knot_params: np.ndarray,
                       weights: np.ndarray | None = None, smoothing: float = 1e-2) -> NaturalSpline:
    """Least-squares natural cubic spline with knots at ``knot_params`` through ``points`` at ``params``.

    Minimises ``sum_i w_i |r(t_i) - p_i|^2 + smoothing * n_eff * sum_k |r_{k-1} - 2 r_k + r_{k+1}|^2``:
    the (small) second-difference penalty fixes knots whose span holds no
    point and barely biases well-covered ones.
    """
    pts = np.asarray(points, dtype=np.float64)
    t = np.asarray(params, dtype=np.float64)
    tk = np.asarray(knot_params, dtype=np.float64)
    if len(pts) < 2 or len(tk) < 2:
        raise ValueError("need at least 2 points and 2 knots")
    w = np.ones(len(pts)) if weights is None else np.asarray(weights, dtype=np.float64)
    b = basis_matrix(tk, t)
    sw = np.sqrt(w)[:, None]
    a = b * sw
    y = pts * sw
    k = len(tk)
    if k >= 3 and smoothing > 0:
        d2 = np.zeros((k - 2, k))
        idx = np.arange(k - 2)
        d2[idx, idx] = 1.0
        d2[idx, idx + 1] = -2.0
        d2[idx, idx + 2] = 1.0
        lam = np.sqrt(smoothing * max(float(w.sum()) / k, 1e-6))
        a = np.vstack([a, lam * d2])
        y = np.vstack([y, np.zeros((k - 2, 2))])
    knots, *_ = np.linalg.lstsq(a, y, rcond=None)
    return NaturalSpline(knots, tk)
