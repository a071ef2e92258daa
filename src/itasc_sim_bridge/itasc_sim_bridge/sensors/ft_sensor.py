"""The 6-axis force/torque sensor between robot 2's flange and the probe.

Contact model (docs/reference_task.md, loop a): the probe is a cylinder of
radius ``R`` whose axis is the ``probe`` frame's z (tip at its origin). Where
the probe tip is below the workpiece's front plane, the plate pushes it out
with a linear spring along the true contour's outward normal ``n``::

    penetration = R - d          (d: distance from the probe axis to the true contour,
                                  signed, negative once the axis is inside the material)
    f_normal    = K * penetration * n          if penetration > 0

which is the paper's measurement ``z1 = K (y - R)`` with ``y - R`` the
penetration depth. Coulomb friction opposes the probe's sliding velocity ``v``
in the contact plane, ``f_friction = -mu |f_normal| v / sqrt(|v|^2 + v_eps^2)``
(``v_eps`` smooths the reversal at rest, so a static probe feels no friction).
The axis point used is at the middle of the immersed part of the probe,
projected onto the workpiece plane: exact for an axis perpendicular to the
front plane, as the task keeps it.

Sign convention of the reading: the sensor reports the wrench **acting on the
probe** (everything beyond the measuring frame) from the outside, expressed in
the ``ft_sensor`` frame, torques about its origin: the contact force (pointing
out of the material) plus the probe's weight ``m g`` (pointing down in the
world), plus a constant bias and seeded white noise. In contact the force
therefore points from the contour towards the probe axis.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from itasc_sim_bridge.workpiece import Contour

GRAVITY = np.array([0.0, 0.0, -9.81])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # np.cross costs ~20 us of argument handling for two 3-vectors; this runs at 250 Hz
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


@dataclass(frozen=True)
class Contact:
    """A probe/contour contact in the (true) workpiece frame."""

    s: float                      # arc length of the closest contour point [m]
    penetration: float            # R - d [m], > 0 in contact
    normal: np.ndarray            # outward contour normal (3,)
    point: np.ndarray             # contact point on the probe's surface (3,)
    axis_point: np.ndarray        # point of the probe axis where the contact is evaluated (3,)
    force: np.ndarray             # total contact force on the probe (3,) [N]


def probe_contact(
    T_wp_probe: np.ndarray,
    contour: Contour,
    thickness: float,
    radius: float,
    stiffness: float,
    friction: float = 0.0,
    velocity: np.ndarray | None = None,
    v_eps: float = 1e-4,
) -> Contact | None:
    """The contact of the probe (pose ``T_wp_probe`` in the true workpiece frame), or ``None``.

    ``velocity``: sliding velocity of the probe axis w.r.t. the workpiece
    [m/s], in the workpiece frame (``None`` = at rest).
    """
    tip = T_wp_probe[:3, 3]
    axis = T_wp_probe[:3, 2]
    if tip[2] >= 0.0:
        return None
    z_c = 0.5 * max(tip[2], -thickness)  # middle of the immersed length
    if axis[2] < -0.1:
        axis_point = tip + axis * (z_c - tip[2]) / axis[2]
    else:
        axis_point = tip.copy()  # probe lying in the plane: not a pose this task produces
    s, d = contour.closest(axis_point[:2])
    penetration = radius - d
    if penetration <= 0.0:
        return None
    n = np.array([*contour.normal(s), 0.0])
    f_n = stiffness * penetration * n
    f = f_n.copy()
    if friction > 0.0 and velocity is not None:
        v = np.asarray(velocity, dtype=float)
        v_t = v - (v @ n) * n
        f -= friction * np.linalg.norm(f_n) * v_t / np.sqrt(v_t @ v_t + v_eps * v_eps)
    point = axis_point - radius * n
    return Contact(s, float(penetration), n, point, axis_point, f)


class FTSensor:
    """The F/T reading at ``ft_sensor``: contact + probe weight + bias + noise (see module doc)."""

    def __init__(
        self,
        contour: Contour,
        thickness: float,
        radius: float,
        probe_mass: float,
        probe_com: Sequence[float],
        stiffness: float = 5000.0,
        friction: float = 0.02,
        bias: Sequence[float] = (0.0,) * 6,
        noise_force_std: float = 0.0,
        noise_torque_std: float = 0.0,
        seed: int = 0,
    ):
        self.contour = contour
        self.thickness = float(thickness)
        self.radius = float(radius)
        self.probe_mass = float(probe_mass)
        self.probe_com = np.asarray(probe_com, dtype=float)
        self.stiffness = float(stiffness)
        self.friction = float(friction)
        self.bias = np.asarray(bias, dtype=float)
        if self.bias.shape != (6,):
            raise ValueError("F/T bias needs 6 values [fx, fy, fz, tx, ty, tz]")
        self.noise_std = np.array([noise_force_std] * 3 + [noise_torque_std] * 3, dtype=float)
        self._rng = np.random.default_rng(seed)
        self._last: tuple[float, np.ndarray] | None = None
        self.contact: Contact | None = None

    def forget_motion(self) -> None:
        """Drop the previous tip position (after a jump of the pose, which is no sliding)."""
        self._last = None

    def measure(self, t: float, T_world_ft: np.ndarray, T_world_probe: np.ndarray,
                T_world_wp: np.ndarray) -> np.ndarray:
        """The wrench ``[fx, fy, fz, tx, ty, tz]`` [N, N m] in ``ft_sensor`` at sim time ``t``.

        The sliding velocity for friction is the finite difference of the
        probe tip in the workpiece frame since the previous call.
        """
        T_wp_world = np.linalg.inv(T_world_wp)
        T_wp_probe = T_wp_world @ T_world_probe
        tip = T_wp_probe[:3, 3]
        velocity = None
        if self._last is not None and 0.0 < t - self._last[0] < 0.05:
            velocity = (tip - self._last[1]) / (t - self._last[0])
        self._last = (t, tip.copy())
        self.contact = probe_contact(
            T_wp_probe, self.contour, self.thickness, self.radius, self.stiffness, self.friction, velocity
        )
        R_ft_world = T_world_ft[:3, :3].T
        o_ft = T_world_ft[:3, 3]
        f_g = R_ft_world @ (self.probe_mass * GRAVITY)
        wrench = np.concatenate([f_g, _cross(self.probe_com, f_g)])
        if self.contact is not None:
            R_world_wp = T_world_wp[:3, :3]
            f = R_ft_world @ (R_world_wp @ self.contact.force)
            r = R_ft_world @ (T_world_wp[:3, :3] @ self.contact.point + T_world_wp[:3, 3] - o_ft)
            wrench += np.concatenate([f, _cross(r, f)])
        return wrench + self.bias + self._rng.normal(0.0, 1.0, 6) * self.noise_std
