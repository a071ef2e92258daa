"""Figures of a run measured against ground truth, on plain arrays.

Everything here compares what really happened in the simulated cell (its
``/tf`` and ``/sim/ground_truth/*``) with what the task asked for; nothing
uses the solver's own estimates except where the estimate itself is judged
(the estimated contour and its curvature).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree


@dataclass
class Polyline:
    """A closed or open 2D curve sampled densely, with arc length."""

    points: np.ndarray  # (N, 2)
    closed: bool = True

    def __post_init__(self) -> None:
        p = np.asarray(self.points, dtype=float)
        if self.closed and np.linalg.norm(p[0] - p[-1]) > 1e-12:
            p = np.vstack([p, p[:1]])
        self.points = p
        seg = np.diff(p, axis=0)
        self._seg = seg
        self._seg_len = np.linalg.norm(seg, axis=1)
        self.s = np.concatenate([[0.0], np.cumsum(self._seg_len)])
        self._tree = cKDTree(p)

    def at(self, s: np.ndarray) -> np.ndarray:
        """Points at arc lengths ``s``."""
        return np.column_stack([np.interp(s, self.s, self.points[:, 0]), np.interp(s, self.s, self.points[:, 1])])

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def closest(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For points ``q`` (M, 2): arc length, distance and unit tangent of the closest curve point."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        _, idx = self._tree.query(q)
        best_s = np.empty(len(q))
        best_d = np.full(len(q), np.inf)
        best_t = np.zeros((len(q), 2))
        n_seg = len(self._seg)
        for shift in (-1, 0):  # the two segments around the nearest vertex
            k = np.clip(idx + shift, 0, n_seg - 1)
            a = self.points[k]
            v = self._seg[k]
            L2 = np.maximum(np.einsum("ij,ij->i", v, v), 1e-30)
            u = np.clip(np.einsum("ij,ij->i", q - a, v) / L2, 0.0, 1.0)
            foot = a + u[:, None] * v
            d = np.linalg.norm(q - foot, axis=1)
            better = d < best_d
            best_d[better] = d[better]
            best_s[better] = (self.s[k] + u * self._seg_len[k])[better]
            best_t[better] = (v / np.sqrt(L2)[:, None])[better]
        return best_s, best_d, best_t


def rms(x: np.ndarray) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x**2))) if x.size else float("nan")


def unwrap_arc(s: np.ndarray, length: float) -> np.ndarray:
    """Arc length along a closed curve made continuous across the start point."""
    return np.unwrap(np.asarray(s) * (2 * np.pi / length)) * (length / (2 * np.pi))


def window_speeds(t: np.ndarray, s: np.ndarray, window: float = 1.0) -> np.ndarray:
    """Mean speed over consecutive windows of ``window`` seconds."""
    if len(t) < 2:
        return np.array([])
    edges = np.arange(t[0], t[-1] + 1e-9, window)
    si = np.interp(edges, t, s)
    return np.diff(si) / window


def slewed_axis_offsets(t: np.ndarray, eye: np.ndarray, target: np.ndarray, omega: float) -> np.ndarray:
    """Distance of each ``target`` (N, 3) from the optical axis of an ideal camera at ``eye`` (N, 3) whose
    axis turns straight towards the target at up to ``omega`` rad/s, starting on the first one.

    A camera without lag or acceleration limit, only a slew rate: what following the closest person costs
    in a scenario whatever the robot (camera 1's goal). When the closest person changes, the axis
    needs the angle between them over ``omega`` to arrive; meanwhile the head is off it by its distance
    times the sine of the angle still to turn (measured like ``hypot(x_c, y_c)`` in the camera's frame).
    """
    t = np.asarray(t, dtype=float)
    ray = np.asarray(target, dtype=float) - np.asarray(eye, dtype=float)
    dist = np.linalg.norm(ray, axis=1)
    u = ray / np.maximum(dist, 1e-12)[:, None]
    out = np.zeros(len(t))
    if not len(t):
        return out
    axis = u[0].copy()
    for k in range(1, len(t)):
        angle = float(np.arccos(np.clip(axis @ u[k], -1.0, 1.0)))
        step = omega * (t[k] - t[k - 1])
        if angle <= step:
            axis = u[k].copy()
        else:
            w = u[k] - (axis @ u[k]) * axis
            n = float(np.linalg.norm(w))
            if n < 1e-12:  # straight behind: any way round
                w = np.cross(axis, [0.0, 0.0, 1.0] if abs(axis[2]) < 0.9 else [1.0, 0.0, 0.0])
                n = float(np.linalg.norm(w))
            axis = np.cos(step) * axis + np.sin(step) * (w / n)
        out[k] = float(np.linalg.norm(ray[k] - (ray[k] @ axis) * axis))  # as hypot(x_c, y_c) in its frame
    return out


def time_since_change(t: np.ndarray, label: np.ndarray | list) -> np.ndarray:
    """At each sample, the time since ``label`` (e.g. which person is the closest; one value or a row per
    sample) last changed; since the first sample where it never did."""
    t = np.asarray(t, dtype=float)
    if not len(t):
        return np.zeros(0)
    label = np.asarray(label).reshape(len(t), -1)
    change = np.concatenate([[True], (label[1:] != label[:-1]).any(axis=1)])
    since = t[np.maximum.accumulate(np.where(change, np.arange(len(t)), 0))]
    return t - since


def rigid_align_2d(src: np.ndarray, curve: Polyline, iterations: int = 50) -> tuple[np.ndarray, np.ndarray, float]:
    """Rigid transform (R 2x2, t 2) that best lays ``src`` points onto ``curve``.

    Point-to-line ICP (Gauss-Newton on the angle and the translation): it does
    not stall when points slide along the curve, as point-to-point ICP does.
    Returns (R, t, angle). The robots' calibration error shifts the whole
    estimated contour; its shape is judged after this alignment (paper Fig. 6a).
    """
    src = np.asarray(src, dtype=float)
    x = np.zeros(3)  # angle, tx, ty
    for _ in range(iterations):
        c, s_ = np.cos(x[0]), np.sin(x[0])
        R = np.array([[c, -s_], [s_, c]])
        moved = src @ R.T + x[1:]
        arc, _, tangent = curve.closest(moved)
        foot = curve.at(arc)
        normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
        r = np.einsum("ij,ij->i", moved - foot, normal)
        d_moved_d_angle = src @ np.array([[-s_, c], [-c, -s_]])  # rows of dR/d angle @ p
        J = np.column_stack([np.einsum("ij,ij->i", d_moved_d_angle, normal), normal])
        step = np.linalg.lstsq(J, -r, rcond=None)[0]
        x += step
        if np.abs(step).max() < 1e-12:
            break
    c, s_ = np.cos(x[0]), np.sin(x[0])
    return np.array([[c, -s_], [s_, c]]), x[1:].copy(), float(x[0])


#: the arc length [m] over which the curvature is taken (:func:`path_curvature`, :func:`heading_curvature`)
CURVATURE_WINDOW = 0.02


def path_curvature(points: np.ndarray, window: float = CURVATURE_WINDOW) -> tuple[np.ndarray, np.ndarray]:
    """Arc length and curvature of a sampled 2D path, by a least-squares fit of the tangent angle.

    The tangent angle is differentiated over a moving ``window`` of arc
    length (m) so that sampling noise does not dominate.
    """
    p = np.asarray(points, dtype=float)
    seg = np.diff(p, axis=0)
    keep = np.linalg.norm(seg, axis=1) > 1e-9
    seg = seg[keep]
    ds = np.linalg.norm(seg, axis=1)
    s_mid = np.concatenate([[0.0], np.cumsum(ds)])[:-1] + ds / 2
    return s_mid, windowed_slope(s_mid, np.arctan2(seg[:, 1], seg[:, 0]), window)


def heading_curvature(points: np.ndarray, heading: np.ndarray,
                      window: float = CURVATURE_WINDOW) -> tuple[np.ndarray, np.ndarray]:
    """Arc length and curvature of a sampled 2D path whose tangent angle ``heading`` (rad) is given at each
    point (an estimate that carries its tangent, like ``/itasc/contour_estimate``): ``d heading / ds`` over
    the same moving ``window`` as :func:`path_curvature`, without differentiating the points twice."""
    s = arc_length(points)
    return s, windowed_slope(s, np.asarray(heading, dtype=float), window)


def arc_length(points: np.ndarray) -> np.ndarray:
    """Arc length along a sampled path (N, d) at each of its points, from 0 at the first."""
    p = np.asarray(points, dtype=float)
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])


def windowed_slope(s: np.ndarray, angle: np.ndarray, window: float) -> np.ndarray:
    """Least-squares slope of the (unwrapped) ``angle`` over arc length ``s`` within ``window`` around each
    sample; NaN where the window holds fewer than three samples."""
    ang = np.unwrap(angle)
    kappa = np.full(len(ang), np.nan)
    half = window / 2
    lo = np.searchsorted(s, s - half)
    hi = np.searchsorted(s, s + half)
    for i in range(len(ang)):
        a, b = lo[i], hi[i]
        if b - a >= 3:
            x = s[a:b] - s[a:b].mean()
            kappa[i] = float(np.dot(x, ang[a:b] - ang[a:b].mean()) / max(np.dot(x, x), 1e-30))
    return kappa
