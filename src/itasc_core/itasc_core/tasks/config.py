"""What the tasks' settings have in common: a section of a YAML file in ``config/``, per-joint values, and
the estimator and solver their ``ekf`` and ``joint_weights`` settings describe."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from itasc_core.description import cell

if TYPE_CHECKING:
    from itasc_core.control.solver import PrioritySolver
    from itasc_core.estimation.ekf import UncertaintyEKF
    from itasc_core.model.task import Task


def load_task_config(path: str | Path | None, default_name: str, section: str) -> dict[str, Any]:
    """The ``section`` mapping of a task's settings file: ``path``, or ``config/<default_name>``."""
    path = Path(path) if path is not None else cell.find_config_dir() / default_name
    with open(path, encoding="utf-8") as f:
        doc = yaml.safe_load(f)
    if not isinstance(doc, dict) or section not in doc:
        raise ValueError(f"{path}: no '{section}' section")
    return doc[section]


def per_joint(value: Any, n: int, name: str) -> list[float]:
    """One number for every joint, or a list of ``n`` numbers (in the scene's joint order), each >= 0;
    ``ValueError`` naming the setting ``name`` otherwise."""
    values = [float(value)] * n if np.isscalar(value) else [float(v) for v in value]
    if len(values) != n or not all(math.isfinite(v) and v >= 0.0 for v in values):
        raise ValueError(f"{name}: one number >= 0 or {n} of them (one per joint), got {value!r}")
    return values


def estimator_and_solver(task: Task, params: dict[str, Any], solver: PrioritySolver | None = None
                         ) -> tuple[UncertaintyEKF, PrioritySolver]:
    """The estimator of ``task``'s uncertainty coordinates from ``params["ekf"]`` (constant velocity:
    ``accel_noise`` [unit/s^2] spectral std, the priors' variances ``P0_pos``, ``P0_vel``), and ``solver`` or
    one with ``params["joint_weights"]`` as W_q (one per joint or one number; default 1) within the scene's
    joint velocity limits."""
    from itasc_core.control.solver import PrioritySolver
    from itasc_core.controller import make_ekf

    e = params["ekf"]
    ekf = make_ekf(task, e["accel_noise"], np.diag(e["P0_pos"]), np.diag(e["P0_vel"]))
    if solver is None:
        # one per joint (named in the error); the solver refuses weights that are not > 0
        wq = per_joint(params.get("joint_weights", 1.0), task.scene.n, "joint_weights")
        solver = PrioritySolver(task.scene.n, joint_weights=wq, qdot_max=task.scene.velocity_limit)
    return ekf, solver
