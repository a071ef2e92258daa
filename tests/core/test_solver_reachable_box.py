"""The solver with per-step joint boxes that need not contain zero.

The solver node bounds each command by what the drives reach in one control
period (present velocity +- acceleration x period), so the box around a
moving robot does not contain qdot = 0. Found in the first full experiment
run: such boxes made the release step fail (matmul on a 0-d operand).
"""

from __future__ import annotations

import numpy as np

from itasc_core.control.solver import PrioritySolver
from itasc_core.description import cell
from itasc_core.tasks import contour_following as cf


def test_boxes_around_a_moving_robot_are_solved_and_respected() -> None:
    task = cf.build()
    ctl = cf.make_controller(task)
    q = cell.nominal_posture()
    ctl.step(0.0, q)
    levels = task.levels(0.0, ctl.ekf.chidot_u)
    solver = PrioritySolver(12, qdot_max=task.scene.velocity_limit)
    reach = np.array([4, 4, 4, 8, 8, 10, 3, 3, 3, 6, 6, 8]) * 0.004
    rng = np.random.default_rng(0)
    for _ in range(300):
        v = rng.normal(0.0, 0.3, 12)
        res = solver.solve(levels, v - reach, v + reach)
        assert np.all(res.qdot >= v - reach - 1e-9) and np.all(res.qdot <= v + reach + 1e-9)
