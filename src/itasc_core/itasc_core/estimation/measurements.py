"""Measurement equations ``z = h(q, chi_f, chi_u)`` from the task model (paper eqs. (8), (14), z6).

Each :class:`Measurement` is affine in one coordinate of the model:
``z = gain * coordinate + offset``, the coordinate being a feature coordinate
of a loop (``z1 = K (y_a - R)``, ``z2 = z3 = theta_a``, ``z6 = d``), an
uncertainty coordinate (``z4 = x_p``, ``z5 = y_p``) or a joint. The feature
coordinates are not free: the loop closure ties them to ``q`` and ``chi_u``,
so the Jacobian the estimator needs is

    H_u = dh/dchi_u + dh/dchi_f * dchi_f/dchi_u,   dchi_f/dchi_u = -J_f^-1 J_u

(analytic, from :class:`itasc_core.model.task.Task`), and ``h`` is evaluated at
the ``chi_f`` that closes the loops for the current ``chi_u`` estimate.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from itasc_core.model.task import Task

KINDS = ("feature", "uncertainty", "joint")


@dataclass
class Measurement:
    """``z = gain * coordinate + offset``; ``variance`` is the default R (per reading).

    ``kind``: "feature" (``loop`` + feature ``coordinate``), "uncertainty"
    (``coordinate`` names an uncertainty coordinate) or "joint".
    ``external=True`` marks an input that is already an estimate (the people
    tracker's position): the controller takes it as the estimate of its
    uncertainty coordinate instead of filtering it a second time.
    """

    name: str
    kind: str
    coordinate: str
    loop: str | None = None
    gain: float = 1.0
    offset: float = 0.0
    variance: float = 1e-4
    unit: str = ""
    external: bool = False

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"measurement {self.name}: kind must be one of {KINDS}")
        if self.kind == "feature" and self.loop is None:
            raise ValueError(f"measurement {self.name}: a feature measurement needs its loop")

    def describe(self) -> dict:
        return {"name": self.name, "kind": self.kind, "loop": self.loop, "coordinate": self.coordinate,
                "gain": self.gain, "offset": self.offset, "unit": self.unit, "external": self.external}


class MeasurementModel:
    """The task's measurement equations, bound to a task: ``h`` and ``H_u`` for any subset."""

    def __init__(self, task: Task, measurements: Sequence[Measurement] | None = None):
        self.task = task
        self.measurements = list(task.measurements if measurements is None else measurements)
        self.index = {m.name: i for i, m in enumerate(self.measurements)}
        nm = len(self.measurements)
        # z = gain * (S_f chi_f + S_u chi_u + S_q q) + offset, with selection rows S_*
        self._sel_f = np.zeros((nm, task.nf))
        self._sel_u = np.zeros((nm, task.nu))
        self._sel_q = np.zeros((nm, task.scene.n))
        self._offset = np.zeros(nm)
        for i, m in enumerate(self.measurements):
            self._offset[i] = m.offset
            if m.kind == "feature":
                if m.loop not in task.loop_index:
                    raise ValueError(f"measurement {m.name}: no loop {m.loop!r}")
                li = task.loop_index[m.loop]
                feats = task.loops[li].feature_coordinates
                if m.coordinate not in feats:
                    raise ValueError(f"measurement {m.name}: loop {m.loop} has no coordinate {m.coordinate!r}")
                self._sel_f[i, 6 * li + feats.index(m.coordinate)] = m.gain
            elif m.kind == "uncertainty":
                if m.coordinate not in task.uncertainty:
                    raise ValueError(f"measurement {m.name}: no uncertainty coordinate {m.coordinate!r}")
                self._sel_u[i, task.uncertainty.index(m.coordinate)] = m.gain
            else:
                if m.coordinate not in task.scene.joint_names:
                    raise ValueError(f"measurement {m.name}: no joint {m.coordinate!r}")
                self._sel_q[i, task.scene.joint_names.index(m.coordinate)] = m.gain
        self._plans: dict[tuple[int, ...], tuple] = {}

    def rows(self, names: Sequence[str]) -> np.ndarray:
        try:
            return np.array([self.index[n] for n in names], dtype=int)
        except KeyError as e:
            raise KeyError(f"unknown measurement {e.args[0]!r}; known: {list(self.index)}") from None

    def h(self, rows: np.ndarray | None = None) -> np.ndarray:
        """Predicted measurements at the task's current ``(q, chi_f, chi_u)``."""
        t = self.task
        if rows is None:
            return self._sel_f @ t.chi_f + self._sel_u @ t.chi_u + self._sel_q @ t.q + self._offset
        return self._sel_f[rows] @ t.chi_f + self._sel_u[rows] @ t.chi_u + self._sel_q[rows] @ t.q + self._offset[rows]

    def H_u(self, rows: np.ndarray | None = None) -> np.ndarray:
        """``dh/dchi_u`` through the loop closure (``dchi_f/dchi_u = -J_f^-1 J_u``)."""
        sf = self._sel_f if rows is None else self._sel_f[rows]
        su = self._sel_u if rows is None else self._sel_u[rows]
        return su + sf @ self.task.dchi_f_du

    def predict(self, rows: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
        """``(h, H_u)`` for the measurements ``rows`` (a tuple of row indices), as :meth:`h` and
        :meth:`H_u` compute them, with the selections for that subset prepared once: the
        controller asks for the same few subsets (the sensors that arrived together) every step.
        """
        plan = self._plans.get(rows)
        if plan is None:
            r = np.array(rows, dtype=int)
            sf, su, sq = self._sel_f[r], self._sel_u[r], self._sel_q[r]
            plan = (sf, su if su.any() else None, sq if sq.any() else None, self._offset[r])
            if len(self._plans) > 256:
                self._plans.clear()
            self._plans[tuple(rows)] = plan
        sf, su, sq, off = plan
        t = self.task
        # the same sums as h() and H_u(), without the terms that are zero for this subset
        if su is None and sq is None:
            return sf @ t.chi_f + off, sf @ t.dchi_f_du
        h = sf @ t.chi_f + (0.0 if su is None else su @ t.chi_u) + (0.0 if sq is None else sq @ t.q) + off
        H = sf @ t.dchi_f_du
        return h, (H if su is None else su + H)
