"""The paper's task's controller: its estimator, gates, holds, drift and phases from the task's configuration."""

from __future__ import annotations

from itasc_core.control.solver import PrioritySolver
from itasc_core.controller import Controller, Drift, Gate, Hold
from itasc_core.tasks.config import estimator_and_solver
from itasc_core.tasks.contour_following.model import PERSON_CONSTRAINTS, PLANE, UNCERTAINTY, ContourFollowingTask
from itasc_core.tasks.contour_following.phases import APPROACH, ContourPhases


def make_controller(task: ContourFollowingTask, solver: PrioritySolver | None = None,
                    phase: str = APPROACH) -> Controller:
    """The controller of the paper's task: estimator from the config, gates, holds and phases."""
    p = task.params
    e = p["ekf"]
    ekf, solver = estimator_and_solver(task, p, solver)
    phases = ContourPhases(task)
    ctl = Controller(
        task, ekf, solver,
        gates=[Gate("z4", PERSON_CONSTRAINTS, float(p["person_timeout"]))],
        # loop d held where it was while the laser is silent (at the prior, 0, before its first reading)
        holds=[Hold("z6", PLANE, float(p["laser_timeout"]), value=None)],
        gate_probability=float(e["gate"]), angular=("z2", "z3"), phases=phases, phase=phase,
        drift=Drift("workpiece", UNCERTAINTY, e.get("rotation_drift", [0.0] * len(UNCERTAINTY))))
    phases.configure(phase)
    return ctl
