"""The paper's task's sensors as measurements: the F/T sensor's contact force (``z1``, ``z2``) and camera 2's
tangent angle (``z3``), from the readings the cell gives; the F/T bias kept across restarts."""

from __future__ import annotations

import math
import os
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


def force_measurements(contact_ft: np.ndarray, friction: float = 0.0, sliding: float = 0.0) -> tuple[float, float]:
    """``(z1, z2)`` from the contact force in the probe/F-T frame (same orientation).

    The workpiece pushes the probe along ``-y`` of ``f1a``; in the probe frame
    that is ``|F| (sin theta, -cos theta)``, so ``z1 = |F_xy|`` and
    ``z2 = atan2(F_x, -F_y)``. Coulomb friction (coefficient ``friction``)
    opposes the sliding along the contour: with the probe sliding along ``+x``
    of ``f1a`` (``sliding = +1``, ``sdot > 0``) the workpiece's force is
    ``|F_n| (-mu, -1)`` in ``f1a``, which turns the measured direction by
    ``+atan(mu)``; that turn is removed. It is a bias, not noise: 250 readings
    a second of it would outweigh camera 2's unbiased ``z3``. ``sliding = 0``
    (no motion along the contour: static friction, direction unknown) leaves
    ``z2`` as measured. (``z1`` is the total in-plane force, ``|F_n| sqrt(1 + mu^2)``,
    which differs from ``|F_n|`` by 0.02 % at ``mu = 0.02``: kept.)
    """
    fx, fy = float(contact_ft[0]), float(contact_ft[1])
    return math.hypot(fx, fy), math.atan2(fx, -fy) - math.atan(friction) * float(np.sign(sliding))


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
