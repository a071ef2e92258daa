"""The paper's task's sensors as measurements: the F/T sensor's contact force (``z1``, ``z2``) and camera 2's
tangent angle (``z3``), from the readings the cell gives; the friction angle that turns ``z2``, estimated
from ``z2`` against ``z3``; the F/T bias kept across restarts."""

from __future__ import annotations

import bisect
import math
import os
from collections import deque
from pathlib import Path

import numpy as np

from itasc_core.model import chains as ch
from itasc_core.model.robots import RobotScene
from itasc_core.tasks.contour_following.model import _rot


def bias_file(path: str = "") -> Path:
    """Where the F/T bias is kept: ``path``, or ``$ROS_HOME/itasc/ft_bias.yaml`` (``ROS_HOME``: ``~/.ros``)."""
    if path:
        return Path(path).expanduser()
    return Path(os.environ.get("ROS_HOME") or Path.home() / ".ros") / "itasc" / "ft_bias.yaml"


def load_bias(path: Path) -> np.ndarray | None:
    """The F/T force bias [N] kept in ``path`` (``bias: [x, y, z]``), or None if there is none. ValueError
    naming the file for one that is not such a file."""
    import yaml

    if not path.is_file():
        return None
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
        bias = np.asarray(doc["bias"], dtype=float)
    except (yaml.YAMLError, KeyError, TypeError, ValueError) as e:
        raise ValueError(f"{path}: not an F/T bias file (bias: [x, y, z] in N): {e}") from None
    if bias.shape != (3,) or not np.isfinite(bias).all():
        raise ValueError(f"{path}: bias must be three finite numbers [N], got {bias.tolist()}")
    return bias


def save_bias(path: Path, bias: np.ndarray) -> None:
    """Keep the F/T force bias [N] in ``path`` for the next start (written whole, then moved into place)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(f"# the F/T sensor's force bias [N], from its last tare\nbias: {[float(b) for b in bias]}\n",
                   encoding="utf-8")
    tmp.replace(path)


def contact_force(force_ft: np.ndarray, R_world_ft: np.ndarray, mass: float, com_force_bias: np.ndarray | None = None,
                  g: float = 9.81) -> np.ndarray:
    """The contact force on the probe in the ``ft_sensor`` frame: reading - bias - the probe's weight.

    Convention (a wrist sensor measuring the load on the tool): ``reading =
    F_contact + m g_ft + bias``, with ``F_contact`` the force the workpiece
    exerts on the probe and ``g_ft = R_world_ft^T (0, 0, -g)`` gravity in the
    sensor frame; the probe's mass ``m`` is in config/cell.yaml (``probe``).
    """
    f = np.asarray(force_ft, dtype=float) - (0.0 if com_force_bias is None else np.asarray(com_force_bias))
    return f - mass * (R_world_ft.T @ np.array([0.0, 0.0, -g]))


def force_measurements(contact_ft: np.ndarray) -> tuple[float, float]:
    """``(z1, z2)`` from the contact force in the probe/F-T frame (same orientation).

    The workpiece pushes the probe along ``-y`` of ``f1a``; in the probe frame
    that is ``|F| (sin theta, -cos theta)``, so ``z1 = |F_xy|`` and
    ``z2 = atan2(F_x, -F_y)``. Coulomb friction (coefficient ``mu``) opposes
    the sliding along the contour: with the probe sliding along ``+x`` of
    ``f1a`` (``sdot > 0``) the workpiece's force is ``|F_n| (-mu, -1)`` in
    ``f1a``, which turns the measured direction by ``+atan(mu)``. That turn is a
    bias, not noise (250 readings a second of it would outweigh camera 2's
    unbiased ``z3``): :class:`FrictionAngle` estimates and removes it. (``z1``
    is the total in-plane force, ``|F_n| sqrt(1 + mu^2)``, which differs from
    ``|F_n|`` by 0.5 % at ``mu = 0.1``: kept.)
    """
    fx, fy = float(contact_ft[0]), float(contact_ft[1])
    return math.hypot(fx, fy), math.atan2(fx, -fy)


class FrictionAngle:
    """The friction angle ``beta = atan(mu)`` that turns the force direction ``z2`` from ``theta``, estimated
    online from ``z2`` against camera 2's unbiased ``z3`` at the same stamps.

    While the probe slides along ``+s`` (``sliding = +1``; ``-1`` along ``-s``) the measured direction is
    ``z2 = theta + sliding beta + v2`` (:func:`force_measurements`), so each camera reading gives
    ``d = sliding (z2(t_3) - z3) = beta + v2 - v3``. ``beta`` is a random walk
    (``beta_k = beta_{k-1} + w``, ``E[w^2] = drift^2 dt``) and is filtered by a scalar Kalman filter:

    .. math::

        P^- = P + \\text{drift}^2\\, \\Delta t,\\quad K = P^- / (P^- + R),\\quad
        \\beta \\leftarrow \\beta + K (d - \\beta),\\quad P = (1 - K) P^-,

    with ``R = var(z2) + var(z3)``; a ``d`` more than ``gate`` standard deviations from ``beta`` is refused
    (a tangent from a misread image). The ``z2`` paired with a camera reading is the F/T reading nearest its
    stamp, within ``tolerance``.

    mu: the prior coefficient (the task's ``friction``); prior_std: its angle's standard deviation [rad];
    drift: [rad/sqrt(s)]; var_force: ``var(z2)`` [rad^2]; history: how far back ``z2`` is kept [s].
    """

    def __init__(self, mu: float, prior_std: float, drift: float, var_force: float, *, history: float = 2.0,
                 tolerance: float = 0.01, gate: float = 4.0) -> None:
        for name, v in (("prior_std", prior_std), ("drift", drift), ("var_force", var_force)):
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"FrictionAngle: {name} must be finite and >= 0, got {v}")
        self.angle = math.atan(mu)
        self.variance = prior_std * prior_std
        self.drift = float(drift)
        self.var_force = float(var_force)
        self.history, self.tolerance, self.gate = float(history), float(tolerance), float(gate)
        self.updates = 0
        self.refused = 0
        self._t: float | None = None  # the stamp of the last update
        self._stamps: deque[float] = deque()
        self._raw: deque[tuple[float, float]] = deque()  # (z2 as measured, sliding)

    @property
    def mu(self) -> float:
        """The estimated Coulomb coefficient ``tan(beta)``."""
        return math.tan(self.angle)

    def correct(self, stamp: float, z2: float, sliding: float) -> float:
        """``z2`` as measured [rad] at ``stamp`` [s] with the probe sliding along ``sliding`` (+1, -1; 0: not
        sliding, left as it is): kept for :meth:`observe`, returned less ``sliding beta``."""
        if sliding == 0.0 or not math.isfinite(z2):
            return z2
        if self._stamps and stamp < self._stamps[-1]:  # time went back (a replay restarted): start again
            self._stamps.clear()
            self._raw.clear()
        self._stamps.append(float(stamp))
        self._raw.append((float(z2), float(sliding)))
        while self._stamps[0] < stamp - self.history:
            self._stamps.popleft()
            self._raw.popleft()
        return z2 - sliding * self.angle

    def observe(self, stamp: float, z3: float, var_camera: float) -> bool:
        """Update ``beta`` from camera 2's ``z3`` [rad] (variance ``var_camera`` [rad^2]) taken at ``stamp``
        [s]; False if no ``z2`` was kept within the tolerance of that stamp or the gate refused it."""
        i = bisect.bisect_left(self._stamps, stamp)
        near = [j for j in (i - 1, i) if 0 <= j < len(self._stamps)]
        if not near or not math.isfinite(z3):
            return False
        j = min(near, key=lambda k: abs(self._stamps[k] - stamp))
        if abs(self._stamps[j] - stamp) > self.tolerance:
            return False
        z2, sliding = self._raw[j]
        d = sliding * (z2 - z3)
        dt = 0.0 if self._t is None else max(stamp - self._t, 0.0)
        P = self.variance + self.drift * self.drift * dt
        R = self.var_force + float(var_camera)
        if (d - self.angle) ** 2 > self.gate * self.gate * (P + R):
            self.refused += 1
            return False
        K = P / (P + R)
        self.angle += K * (d - self.angle)
        self.variance = (1.0 - K) * P
        self._t = float(stamp)
        self.updates += 1
        return True


def camera2_rotation(scene: RobotScene) -> np.ndarray:
    """``R_o2a_camera2``: camera 2's optical frame in loop a's ``o2a`` (fixed on robot 2's flange)."""
    T_o2a = scene.pose("probe") @ _rot("y", math.pi)
    return (ch.invert(T_o2a) @ scene.pose("camera2_optical_frame"))[:3, :3]


def camera_theta(image_angle: float, R_o2a_camera: np.ndarray) -> float:
    """``z3 = theta`` from camera 2's tangent angle (``/contour/tangent`` x: from +u towards +v).

    The tangent line's direction in the camera frame is mapped into ``o2a``;
    the tangent makes the angle ``-theta`` with ``o2a``'s x axis, taken
    modulo pi (a line has no direction) into [-pi/2, pi/2).
    """
    d_cam = np.array([math.cos(image_angle), math.sin(image_angle), 0.0])
    d = R_o2a_camera @ d_cam
    th = -math.atan2(d[1], d[0])
    return (th + math.pi / 2) % math.pi - math.pi / 2
