"""The paper's task: contour following among people (docs/reference_task.md).

Four loops, written with the task API of :mod:`itasc_core.model`:

* **a** contour following. ``o1a`` = the real workpiece frame (the modelled
  ``workpiece`` frame of robot 1 followed by loop d's plane uncertainty
  ``(h_u, alpha_u, beta_u)``: ``Tz Rx Ry``); ``o2a`` = ``probe`` rotated pi
  about its y axis, so its z points out of the plate like ``o1a``'s and the
  desired ``y4 = y5 = y6 = 0`` is the natural pose. ``chi_fI = (s, z)``: the
  unknown contour has no position coordinate, so the modelled contact frame
  ``f1a'`` is a stored pose (the accumulated contour) followed by an
  :class:`~itasc_core.model.chains.Arc` of the current curvature estimate
  (``s`` lives only at velocity level and is folded into the stored pose every
  step, :class:`ContourModel`) and a translation ``-z`` (depth below the front
  plane). ``chi_uII = (y_u, theta_u)``: ``Ty Rz`` from the modelled to the real
  contour frame ``f1a`` (x = tangent, y = into the material: the contour runs
  counter-clockwise seen from the workpiece's +z). ``chi_fII = (y, theta, phi,
  psi)``: ``Ty(y - 2R)`` then ZXY Euler angles to ``f2a = o2a``.
  **Sign of y (chosen):** the probe axis is at distance ``d`` from the real
  contour on the -y side, and ``y = 2R - d``, so ``y3 = y - R = R - d`` is the
  penetration depth and ``z1 = K (y - R)`` the contact force magnitude.
* **b** minimum distance. ``o1b = o1a``; ``chi_fI = (alpha, beta, gamma, z_b)``:
  ``o1b`` w.r.t. the floor frame ``f1b`` below it is ``Tz(z_b) Rz Rx Rz`` (ZXZ),
  entered inverted because ``chi_fI`` runs from ``o1`` to ``f1``; ``chi_fII =
  (psi_b, x_b)``: ``Rz(psi_b) Tx(x_b) Rz(pi)`` reaches ``f2b`` (at the person,
  z up, x pointing back to ``f1b``) and ``Rz(-psi_b) Rz(-pi)`` turns it to
  ``o2b``, which is oriented as the world (so ``f1b`` comes out world-aligned
  and ``psi_b`` is the person's direction in it); ``o2b`` = world +
  ``Tx(x_p) Ty(y_p)`` (the person on the floor). ``o1b``'s z is horizontal,
  so ``beta = pi/2``, far from the ZXZ singularity.
* **c** camera pointing. ``o1c = o1a``, then the (modelled) fixed pose of
  ``camera1_optical_frame`` relative to the workpiece (the plane uncertainty
  enters and leaves again: it cancels, as it physically must);
  ``chi_fII = (x_c, y_c, z_c, phi_c, theta_c, psi_c)``: the head position in
  the camera frame, then the XYZ Euler angles about the camera's fixed axes,
  i.e. the moving-axes chain ``Rz(psi_c) Ry(theta_c) Rx(phi_c)``: ``psi_c`` is
  the roll about the optical axis (the person upright in the image at
  ``psi_c = 0``); the singular ``theta_c = +-pi/2`` would need the camera's
  x axis vertical. ``f2c`` = head = ``o2c Tz(head_height) Ry(pi)``: the paper's
  "rotated pi about x" is for a camera looking along +y of the world; camera
  1 of this cell looks along -y (config/cell.yaml), where a rotation pi about
  y gives the same frame relative to the camera (``phi_c = -pi/2``,
  ``theta_c = psi_c = 0`` for an upright person in the image centre), while
  pi about x would put the upright person at the wrap-around ``psi_c = pi``.
* **d** laser distance. ``o1d`` = the modelled workpiece frame + the plane
  uncertainty; ``chi_fI = (x_d, y_d)`` spot in the plane; ``chi_fII =
  (gamma_d, alpha_d, beta_d, d)``: ``Rz Rx Ry`` then ``Tz(d)`` (distance along
  the beam) and a fixed ``Rx(pi)`` to ``o2d = f2d = laser_distance`` (beam +z).

Totals: 10 primary constraints (1 inequality), 7 uncertainty coordinates,
6 measurements, 12 secondary constraints, 12 joints, 4 loops.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from itasc_core.description import cell
from itasc_core.estimation.measurements import Measurement
from itasc_core.model import chains as ch
from itasc_core.model.chains import Arc, Fixed
from itasc_core.model.constraints import Constraint, Output
from itasc_core.model.loop import Attachment, Loop
from itasc_core.model.robots import RobotScene
from itasc_core.model.task import Task
from itasc_core.tasks.config import NUMBER, NUMBER_OR_NUMBERS, joint_rows, load_task_config
from itasc_core.tasks.config import per_joint as _per_joint

UNCERTAINTY = ["y_u", "theta_u", "x_p", "y_p", "h_u", "alpha_u", "beta_u"]
PLANE = ["h_u", "alpha_u", "beta_u"]
LOOP_A = (("s", "z"), ("y", "theta", "phi", "psi"), ())
LOOP_B = (("alpha", "beta", "gamma", "z_b"), ("psi_b", "x_b"), ())
LOOP_C = ((), ("x_c", "y_c", "z_c", "phi_c", "theta_c", "psi_c"), ())
LOOP_D = (("x_d", "y_d"), ("gamma_d", "alpha_d", "beta_d", "d"), ())
PRIMARY = [f"y{i}" for i in range(1, 11)]
#: constraints that need a person estimate (loops b and c)
PERSON_CONSTRAINTS = ["y7", "y8", "y9", "y10"]
CAMERA_ROWS = ("y8", "y9", "y10")
# Priority levels: the paper's ten primary constraints at 0 and the posture rows at 2; level 1 is free for
# camera pointing to drop to while the primary level does not fit the joint box (the solver node does that)
CAMERA_DEMOTED_LEVEL = 1
SECONDARY_LEVEL = 2


_ROWS = {f"y{i}?": NUMBER for i in range(1, 11)}
#: what config/task_contour_following.yaml holds (:func:`itasc_core.tasks.config.check`)
SCHEMA = {
    "speed": NUMBER, "force": NUMBER, "stiffness": NUMBER, "friction?": NUMBER,
    "friction_estimate?": {"prior_std": NUMBER, "drift": NUMBER}, "depth": NUMBER,
    "min_distance": NUMBER, "head_height": NUMBER, "contour_smoothing?": NUMBER,
    "gains": {**_ROWS, "secondary": NUMBER}, "max_feedback?": _ROWS, "max_rate?": _ROWS, "deceleration?": _ROWS,
    "weights": {**{f"y{i}": NUMBER for i in range(1, 11)}, "secondary": NUMBER_OR_NUMBERS},
    "joint_weights?": NUMBER_OR_NUMBERS,
    "noise": {"force": NUMBER, "theta_force": NUMBER, "theta_camera": NUMBER, "laser": NUMBER},
    "ekf": {"accel_noise": (7,), "P0_pos": (7,), "P0_vel": (7,), "gate": NUMBER, "rotation_drift?": (7,)},
    "approach": {"speed": NUMBER, "contact_force": NUMBER, "lost_contact_time?": NUMBER,
                 "return_speed?": NUMBER, "return_margin?": NUMBER},
    "person_timeout": NUMBER, "laser_timeout": NUMBER,
}


def load_config(path: str | Path | None = None) -> dict[str, Any]:
    """``config/task_contour_following.yaml`` (the ``contour_following`` section), checked against
    :data:`SCHEMA`; ValueError naming the file, the key and what is expected."""
    return load_task_config(path, "task_contour_following.yaml", "contour_following", SCHEMA)


def _trans(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def _rot(axis: str, angle: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler(axis, angle).as_matrix()
    return T


def plane_uncertainty() -> list:
    """Loop d's uncertainty from the modelled to the real workpiece frame: ``Tz(h_u) Rx(alpha_u) Ry(beta_u)``."""
    return [ch.T("z", "h_u"), ch.R("x", "alpha_u"), ch.R("y", "beta_u")]


def fused_path(xy: np.ndarray, heading: np.ndarray, scale: float, spacing: float | None = None) -> np.ndarray:
    """The contact points ``xy`` (N x 2) [m] with their shape below the arc length ``scale`` [m] taken from
    their tangent ``heading`` (N,) [rad] instead: a complementary filter along the arc.

    ``q`` integrates the tangent along the points' own arc length (``q_0 = xy_0``, ``q_i = q_{i-1} + ds_i
    t(h_i)`` with the mean heading of the segment) and the result is ``q + G * (xy - q)``, where ``G *``
    is a Gaussian average of standard deviation ``scale`` over the arc (over the points' index, ``scale``
    in ``spacing`` [m], by default the mean spacing: the contour model records them evenly; normalised
    where the path ends). The
    points' slow drift from the integrated tangent is kept; their fast sideways steps, which come from
    folding the contour error ``y_u`` in at every step without turning the tangent, are not. ``scale``
    0 returns the points as they are.
    """
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    if scale <= 0.0 or len(xy) < 3:
        return xy.copy()
    h = np.unwrap(np.asarray(heading, dtype=float))
    ds = np.hypot(*np.diff(xy, axis=0).T)
    hm = 0.5 * (h[1:] + h[:-1])
    q = xy[0] + np.vstack([[0.0, 0.0], np.cumsum(ds[:, None] * np.column_stack([np.cos(hm), np.sin(hm)]), axis=0)])
    e = xy - q
    sigma, half = _kernel(scale, float(ds.mean()) if spacing is None else spacing)
    k = min(half, (len(xy) - 1) // 2)  # a kernel no longer than the path
    g = np.exp(-0.5 * (np.arange(-k, k + 1) / sigma) ** 2)
    norm = np.convolve(np.ones(len(xy)), g, mode="same")
    low = np.column_stack([np.convolve(e[:, i], g, mode="same") for i in range(2)]) / norm[:, None]
    return q + low


def _kernel(scale: float, spacing: float) -> tuple[float, int]:
    """:func:`fused_path`'s Gaussian over points ``spacing`` [m] apart: its standard deviation and its half
    width (4 of them), in points; :func:`fused_path` shortens it to a path shorter than the kernel."""
    sigma = scale / max(spacing, 1e-6)
    return sigma, int(math.ceil(4.0 * sigma))


@dataclass
class ContourModel:
    """Loop a's estimated contour (unknown shape): the stored pose of ``f1a'`` in the real workpiece frame.

    Every step (:meth:`model_update`) the arc length travelled (``s``, found
    by the loop closure from ``sdot``) is folded into the stored pose with the
    current curvature, and so is the estimated contour error
    ``(y_u, theta_u)``, which the estimator then continues from 0. The
    contact points form :attr:`path` (s, x, y in the estimated front plane and the tangent's angle
    there; Fig. 6a; :meth:`estimated_contour` gives them in the modelled workpiece frame). The
    reported ``y2`` is the arc length travelled, :attr:`s_total`.
    """

    radius: float
    base: Fixed = field(default_factory=lambda: Fixed(mutable=True))
    arc: Arc = field(default_factory=lambda: Arc("s"))
    s_total: float = 0.0
    path: list[tuple[float, float, float, float]] = field(default_factory=list)  # (s, x, y, tangent angle)
    curvature: list[tuple[float, float]] = field(default_factory=list)  # (s, kappa)
    path_spacing: float = 0.001
    smoothing: float = 0.0  # [m] the arc length below which the published shape follows the tangent
    published_spacing: float = 0.005  # [m] between the published points (every n-th of path_spacing)
    _iu: np.ndarray | None = None
    _is: int = 0
    _iy2: int = 0
    _published: list[tuple[float, float, float]] = field(default_factory=list)  # the last published_path()
    _published_of: tuple | None = None  # the path's first point and the smoothing it was computed for

    def set_curvature(self, kappa: float) -> None:
        if math.isfinite(kappa):
            self.arc.kappa = float(kappa)

    def _record(self) -> None:
        x, y = float(self.base.T[0, 3]), float(self.base.T[1, 3])
        if not self.path or math.hypot(x - self.path[-1][1], y - self.path[-1][2]) >= self.path_spacing:
            self.path.append((self.s_total, x, y, math.atan2(self.base.T[1, 0], self.base.T[0, 0])))
            self.curvature.append((self.s_total, self.arc.kappa))

    def published_path(self) -> list[tuple[float, float, float]]:
        """:attr:`path`'s ``(x, y, tangent angle)``, the points fused with their tangent over
        :attr:`smoothing` (:func:`fused_path`, at :attr:`path_spacing`), every
        :attr:`published_spacing` and the last: ``/itasc/contour_estimate``.

        The path only grows, and a point's fused value depends on the points within the Gaussian's half
        width ``k`` of it: those more than ``k`` before the last call's end are kept as they were (the
        same tuples), and the rest is computed again from ``k + 1`` points before them on, where the
        integrated tangent differs from the whole path's by a constant that the average takes out. So a
        call costs the points added since the last one, not the path's length."""
        path = self.path
        if not path:
            self._published, self._published_of = [], None
            return []
        key = (path[0], self.smoothing)
        done = self._published if key == self._published_of and len(self._published) <= len(path) else []
        # kept: the last call's points beyond the kernel's reach, once its path did not shorten the kernel
        k = _kernel(self.smoothing, self.path_spacing)[1] if self.smoothing > 0.0 else 0
        keep = len(done) - k if len(done) >= 2 * k + 1 else 0
        start = max(0, keep - k - 1)
        tail = np.array(path[start:])
        xy = fused_path(tail[:, 1:3], tail[:, 3], self.smoothing, self.path_spacing)
        fresh = [(float(x), float(y), float(a)) for (x, y), a in zip(xy[keep - start:], tail[keep - start:, 3],
                                                                     strict=True)]
        self._published, self._published_of = done[:keep] + fresh, key
        every = max(1, round(self.published_spacing / self.path_spacing))
        out = self._published[::every]
        if (len(self._published) - 1) % every:
            out.append(self._published[-1])
        return out

    def estimated_contour(self, chi_u: np.ndarray) -> np.ndarray:
        """The contact points (N x 3) in the modelled ``workpiece`` frame (``/itasc/contour_estimate``).

        :attr:`path` is in the estimated (real) front plane, which the plane
        uncertainty ``(h_u, alpha_u, beta_u)`` places relative to the model.
        """
        if not self.path:
            return np.zeros((0, 3))
        u = dict(zip(UNCERTAINTY, chi_u, strict=True))
        U = ch.chain_pose(plane_uncertainty(), u)
        pts = np.array([(x, y, 0.0) for _, x, y, _ in self.path])
        return pts @ U[:3, :3].T + U[:3, 3]

    def initialise(self, scene: RobotScene, chi_u: np.ndarray, y: float | None = None, theta: float = 0.0,
                   reset_path: bool = True) -> np.ndarray:
        """Place ``f1a'`` so that the loop closes with ``s = 0``, ``y`` (default ``R``: just touching), ``theta``,
        the probe's present depth and tilts; returns loop a's ``chi_f``.

        Used at start (the model contour touches the probe) and again when
        contact is established (``y = R + F/K``, ``theta`` from the force).
        """
        y = self.radius if y is None else y
        u = dict(zip(UNCERTAINTY, chi_u, strict=True))
        T_o1 = scene.pose("workpiece") @ ch.chain_pose(plane_uncertainty(), u)
        T_o2 = scene.pose("probe") @ _rot("y", math.pi)
        rel = ch.invert(T_o1) @ T_o2  # o2a in the real workpiece frame
        R_rel = rel[:3, :3]
        # tilts of the probe relative to the plane: f2 = f1 Rz(theta) Rx(phi) Ry(psi) with f1's z = plane normal
        _, phi, psi = Rotation.from_matrix(R_rel).as_euler("ZXY")
        yaw_f2 = Rotation.from_matrix(R_rel).as_euler("ZXY")[0]
        yaw_f1 = yaw_f2 - theta
        # f1 frame: z = plane normal, rotated by yaw_f1; probe axis is at f1 y = y - 2R
        Rf1 = Rotation.from_euler("z", yaw_f1).as_matrix()
        tip = rel[:3, 3]
        z_depth = -tip[2]
        foot = np.array([tip[0], tip[1], 0.0]) - Rf1[:, 1] * (y - 2.0 * self.radius)
        f1 = np.eye(4)
        f1[:3, :3] = Rf1
        f1[:3, 3] = foot
        # f1 (real) = base Tz(-z) Ty(y_u) Rz(theta_u): the uncertainty is folded in, so base = f1 Tz(z) U_a^-1
        Ua = ch.chain_pose([ch.T("y", "y_u"), ch.R("z", "theta_u")], u)
        self.base.T = f1 @ _trans(z=z_depth) @ ch.invert(Ua)
        self.base.T[2, 3] = 0.0
        if reset_path:
            self.path.clear()
            self.curvature.clear()
            self.s_total = 0.0
        self._record()
        return np.array([0.0, z_depth, y, theta, phi, psi])

    def model_update(self, task: Task, shift_uncertainty) -> None:
        """Fold ``s`` and ``(y_u, theta_u)`` into the stored contour pose (controller hook, after correction).

        ``shift_uncertainty(indices, delta)`` subtracts the folded part from
        the estimator's state (the estimate itself, not its covariance).
        """
        if self._iu is None:
            self._iu = np.array([task.uncertainty.index("y_u"), task.uncertainty.index("theta_u")])
            self._is = 6 * task.loop_index["a"] + task.loops[task.loop_index["a"]].feature_coordinates.index("s")
            self._iy2 = task.output_index["y2"]
        iu = self._iu
        s = float(task.chi_f[self._is])
        yu, thu = float(task.chi_u[iu[0]]), float(task.chi_u[iu[1]])
        # the arc then Ty(y_u) Rz(theta_u), as one planar motion (Tz(-z) commutes with both, so the
        # contour error folds in right after the arc); built from scalars in one array (a control step)
        x, y, ca, sa = ch.arc_planar(s, self.arc.kappa)
        c, sn = math.cos(thu), math.sin(thu)
        A = np.array(((ca * c - sa * sn, -(ca * sn + sa * c), 0.0, x - sa * yu),
                      (sa * c + ca * sn, ca * c - sa * sn, 0.0, y + ca * yu),
                      (0.0, 0.0, 1.0, 0.0), (0.0, 0.0, 0.0, 1.0)))
        self.base.T = self.base.T @ A
        self.s_total += s
        task.chi_f[self._is] = 0.0  # the loop models' chi_f are views of this array
        # y2 = s has no position reference (velocity only, never fed back): report the arc length travelled
        task.y[self._iy2] = self.s_total
        if yu != 0.0 or thu != 0.0:
            shift_uncertainty(iu, -np.array([yu, thu]))
            chi_u = task.chi_u.copy()
            chi_u[iu] = 0.0
            # chi_f relative to the (unchanged) real f1 stays valid
            task.chi_u = chi_u
        self._record()


def _guess_b(scene: RobotScene, chi_u: np.ndarray) -> np.ndarray:
    u = dict(zip(UNCERTAINTY, chi_u, strict=True))
    P = scene.pose("workpiece") @ ch.chain_pose(plane_uncertainty(), u)
    alpha, beta, gamma = Rotation.from_matrix(P[:3, :3]).as_euler("ZXZ")
    dx, dy = u["x_p"] - P[0, 3], u["y_p"] - P[1, 3]
    return np.array([alpha, beta, gamma, P[2, 3], math.atan2(dy, dx), math.hypot(dx, dy)])


def _guess_c(head_height: float):
    def guess(scene: RobotScene, chi_u: np.ndarray) -> np.ndarray:
        u = dict(zip(UNCERTAINTY, chi_u, strict=True))
        head = _trans(u["x_p"], u["y_p"], head_height) @ _rot("y", math.pi)
        rel = ch.invert(scene.pose("camera1_optical_frame")) @ head
        psi, theta, phi = Rotation.from_matrix(rel[:3, :3]).as_euler("ZYX")
        return np.array([*rel[:3, 3], phi, theta, psi])
    return guess


def _guess_d(scene: RobotScene, chi_u: np.ndarray) -> np.ndarray:
    u = dict(zip(UNCERTAINTY, chi_u, strict=True))
    plane = scene.pose("workpiece") @ ch.chain_pose(plane_uncertainty(), u)
    rel = ch.invert(plane) @ scene.pose("laser_distance") @ ch.invert(_rot("x", math.pi))
    gamma, alpha, beta = Rotation.from_matrix(rel[:3, :3]).as_euler("ZXY")
    Rr, p = rel[:3, :3], rel[:3, 3]
    d = p[2] / Rr[2, 2]
    return np.array([p[0] - d * Rr[0, 2], p[1] - d * Rr[1, 2], gamma, alpha, beta, d])


class ContourFollowingTask(Task):
    """:class:`~itasc_core.model.task.Task` plus loop a's :class:`ContourModel` and the task's parameters."""

    contour: ContourModel
    params: dict


def build(cfg: Mapping[str, Any] | None = None, cell_cfg: Mapping[str, Any] | None = None,
          scene: RobotScene | None = None) -> ContourFollowingTask:
    """The paper's task on the nominal cell model (``config/cell.yaml`` + ``config/task_contour_following.yaml``)."""
    cfg = dict(load_config() if cfg is None else cfg)
    cell_cfg = cell.load_cell_config() if cell_cfg is None else cell_cfg
    scene = RobotScene.from_cell(cell_cfg) if scene is None else scene
    Rp = float(cell_cfg["probe"]["radius"])
    K = float(cfg["stiffness"])
    head = float(cfg["head_height"])
    contour = ContourModel(radius=Rp, smoothing=float(cfg.get("contour_smoothing", 0.0)))

    loop_a = Loop(
        "a", Attachment("workpiece"), Attachment("probe", _rot("y", math.pi)), LOOP_A,
        path=[*plane_uncertainty(), contour.base, contour.arc, ch.T("z", "z", -1.0),
              ch.T("y", "y_u"), ch.R("z", "theta_u"),
              Fixed(_trans(y=-2.0 * Rp)), ch.T("y", "y"), *ch.euler("ZXY", ("theta", "phi", "psi"))],
        initial_guess=lambda sc, u: contour.initialise(sc, u), reinitialise_on_jump=False,
        description="contour following: workpiece (+ plane uncertainty) -> contact point -> probe")
    loop_b = Loop(
        "b", Attachment("workpiece"), Attachment(None), LOOP_B,
        path=[*plane_uncertainty(),
              *ch.inverse([ch.T("z", "z_b"), *ch.euler("ZXZ", ("alpha", "beta", "gamma"))]),
              ch.R("z", "psi_b"), ch.T("x", "x_b"), Fixed(_rot("z", math.pi)),
              ch.R("z", "psi_b", -1.0), Fixed(_rot("z", -math.pi))],
        o2_path=[ch.T("x", "x_p"), ch.T("y", "y_p")],
        initial_guess=_guess_b,
        description="minimum distance: end effector of robot 1 -> floor -> closest person")
    scene.update(cell.nominal_posture(cell_cfg))
    wp_cam = ch.invert(scene.pose("workpiece")) @ scene.pose("camera1_optical_frame")
    loop_c = Loop(
        "c", Attachment("workpiece"), Attachment(None), LOOP_C,
        path=[*plane_uncertainty(), *ch.inverse(plane_uncertainty()), Fixed(wp_cam),
              ch.T("x", "x_c"), ch.T("y", "y_c"), ch.T("z", "z_c"),
              *ch.euler("ZYX", ("psi_c", "theta_c", "phi_c")),
              Fixed(ch.invert(_trans(z=head) @ _rot("y", math.pi)))],
        o2_path=[ch.T("x", "x_p"), ch.T("y", "y_p")],
        initial_guess=_guess_c(head),
        description="camera 1 pointing: camera 1 -> head of the closest person")
    loop_d = Loop(
        "d", Attachment("workpiece"), Attachment("laser_distance"), LOOP_D,
        path=[*plane_uncertainty(), ch.T("x", "x_d"), ch.T("y", "y_d"),
              *ch.euler("ZXY", ("gamma_d", "alpha_d", "beta_d")), ch.T("z", "d"), Fixed(_rot("x", math.pi))],
        initial_guess=_guess_d,
        description="laser distance: front plane -> laser spot -> laser sensor")

    outputs = [
        Output("y1", "a", "z", unit="m"), Output("y2", "a", "s", unit="m"),
        Output("y3", "a", "y", offset=-Rp, unit="m"), Output("y4", "a", "theta", unit="rad"),
        Output("y5", "a", "phi", unit="rad"), Output("y6", "a", "psi", unit="rad"),
        Output("y7", "b", "x_b", unit="m"), Output("y8", "c", "x_c", unit="m"),
        Output("y9", "c", "y_c", unit="m"), Output("y10", "c", "psi_c", unit="rad"),
    ]
    g, w = cfg["gains"], cfg["weights"]
    desired = {"y1": float(cfg["depth"]), "y2": float(cfg["speed"]), "y3": float(cfg["force"]) / K,
               "y7": float(cfg["min_distance"])}
    kinds = {"y2": "vel", "y7": "ge"}
    # camera pointing: max_feedback brings a person far off the optical axis in at a bounded rate; max_rate
    # bounds feedback and the person's motion together, so a person walking past close to camera 1 does
    # not have robot 1 pan, and turn the workpiece under the probe, faster than robot 2 can follow
    clip, rate = cfg.get("max_feedback") or {}, cfg.get("max_rate") or {}
    # the minimum distance approached no faster than robot 1 can still retreat from it (Constraint.deceleration)
    decel = cfg.get("deceleration") or {}
    constraints = [Constraint(n, n, kinds.get(n, "eq"), desired.get(n, 0.0), float(g.get(n, 0.0)),
                              float(w[n]), 0, clip.get(n), rate.get(n),
                              None if decel.get(n) is None else float(decel[n])) for n in PRIMARY]
    secondary = joint_rows(scene.joint_names, cell.nominal_posture(cell_cfg), g["secondary"],
                           _per_joint(w["secondary"], scene.n, "weights.secondary"), SECONDARY_LEVEL, "ys", "ys")
    outputs += secondary[0]
    constraints += secondary[1]
    noise = cfg["noise"]
    measurements = [
        Measurement("z1", "feature", "y", "a", gain=K, offset=-K * Rp, variance=noise["force"] ** 2, unit="N"),
        Measurement("z2", "feature", "theta", "a", variance=noise["theta_force"] ** 2, unit="rad"),
        Measurement("z3", "feature", "theta", "a", variance=noise["theta_camera"] ** 2, unit="rad"),
        Measurement("z4", "uncertainty", "x_p", unit="m", external=True),
        Measurement("z5", "uncertainty", "y_p", unit="m", external=True),
        Measurement("z6", "feature", "d", "d", variance=noise["laser"] ** 2, unit="m"),
    ]
    task = ContourFollowingTask(
        name="contour_following", scene=scene, loops=[loop_a, loop_b, loop_c, loop_d],
        uncertainty=list(UNCERTAINTY), outputs=outputs, constraints=constraints, measurements=measurements,
        description="contour following among people (docs/reference_task.md)")
    task.contour = contour
    task.params = {**cfg, "radius": Rp}
    task.model_updates.append(contour.model_update)
    return task
