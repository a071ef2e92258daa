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


#: a setting's kind in a :data:`Schema`: a number, a string, numbers (a list; ``(n,)``: of that length),
#: a number or numbers, or a nested schema; a ``?`` after the key's name makes it optional
Schema = dict[str, Any]
NUMBER, TEXT, NUMBERS, NUMBER_OR_NUMBERS = "a number", "a string", "a list of numbers", "a number or a list of numbers"


def load_task_config(path: str | Path | None, default_name: str, section: str,
                     schema: Schema | None = None) -> dict[str, Any]:
    """The ``section`` mapping of a task's settings file: ``path``, or ``config/<default_name>``, checked
    against ``schema`` (:func:`check`). ValueError naming the file, the key and what is expected."""
    path = Path(path) if path is not None else cell.find_config_dir() / default_name
    try:
        with open(path, encoding="utf-8") as f:
            doc = yaml.safe_load(f)
    except OSError as e:
        raise ValueError(f"{path}: {e.strerror}") from None
    except yaml.YAMLError as e:
        raise ValueError(f"{path}: not YAML: {e}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get(section), dict):
        raise ValueError(f"{path}: no '{section}' section")
    if schema is not None:
        problems = check(doc[section], schema)
        if problems:
            raise ValueError(f"{path}: " + "; ".join(f"{section}.{p}" for p in problems))
    return doc[section]


def check(values: Any, schema: Schema, prefix: str = "") -> list[str]:
    """What is wrong with ``values`` against ``schema``: each missing, unknown or mistyped key as
    ``"key: what is expected"`` (empty: nothing)."""
    if not isinstance(values, dict):
        return [f"{prefix.rstrip('.') or 'section'}: a mapping expected, got {values!r}"]
    problems = []
    keys = {k.rstrip("?"): k.endswith("?") for k in schema}
    for key, optional in keys.items():
        kind = schema[key + "?" if optional else key]
        if key not in values:
            if not optional:
                problems.append(f"{prefix}{key}: missing ({kind if isinstance(kind, str) else 'a mapping'})")
            continue
        v = values[key]
        if isinstance(kind, dict):
            problems += check(v, kind, f"{prefix}{key}.")
        elif not _is(v, kind):
            problems.append(f"{prefix}{key}: {kind} expected, got {v!r}")
    problems += [f"{prefix}{k}: unknown (known: {', '.join(sorted(keys))})" for k in values if k not in keys]
    return problems


def _is(value: Any, kind: Any) -> bool:
    def number(v: Any) -> bool:
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

    if kind == NUMBER:
        return number(value)
    if kind == TEXT:
        return isinstance(value, str)
    if kind == NUMBERS:
        return isinstance(value, list) and all(number(v) for v in value)
    if kind == NUMBER_OR_NUMBERS:
        return number(value) or _is(value, NUMBERS)
    if isinstance(kind, tuple):  # (n,): n numbers
        return _is(value, NUMBERS) and len(value) == kind[0]
    raise ValueError(f"unknown kind {kind!r} in a schema")


def per_joint(value: Any, n: int, name: str) -> list[float]:
    """One number for every joint, or a list of ``n`` numbers (in the scene's joint order), each >= 0;
    ``ValueError`` naming the setting ``name`` otherwise."""
    values = [float(value)] * n if np.isscalar(value) else [float(v) for v in value]
    if len(values) != n or not all(math.isfinite(v) and v >= 0.0 for v in values):
        raise ValueError(f"{name}: one number >= 0 or {n} of them (one per joint), got {value!r}")
    return values


def joint_rows(joint_names: list[str], nominal: Any, gain: float, weights: list[float], level: int,
               output: str, constraint: str) -> tuple[list[Any], list[Any]]:
    """One output ``<output><i> = q_i`` and one equality ``<constraint><i>`` per joint, holding it at
    ``nominal[i]`` [rad] with feedback ``gain`` [1/s] and weight ``weights[i]`` at priority ``level``
    (a task's posture rows; ``i`` counts from 1)."""
    from itasc_core.model.constraints import Constraint, Output

    outputs, constraints = [], []
    for i, jn in enumerate(joint_names):
        outputs.append(Output(f"{output}{i + 1}", None, jn, unit="rad"))
        constraints.append(Constraint(f"{constraint}{i + 1}", f"{output}{i + 1}", "eq", float(nominal[i]),
                                      float(gain), weights[i], level))
    return outputs, constraints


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
