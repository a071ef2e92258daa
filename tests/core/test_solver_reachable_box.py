"""The solver with per-step joint boxes that need not contain zero.

The solver node bounds each command by what the drives reach in one control
period (present velocity +- acceleration x period), so the box around a
moving robot does not contain qdot = 0. Found in the first full experiment
run: such boxes made the release step fail (matmul on a 0-d operand).
"""

from __future__ import annotations

import numpy as np
import pytest

from itasc_core.control.drive_limits import DriveLimits
from itasc_core.control.solver import Level, PrioritySolver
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


def _boxed_periods(solver: PrioritySolver, levels: list[Level], reach: np.ndarray, periods: int,
                   v: np.ndarray | None = None) -> list[np.ndarray]:
    """The commands of ``periods`` control periods, each solved within what the drives reach from the last."""
    v = np.zeros(solver.n) if v is None else v
    out = []
    for _ in range(periods):
        res = solver.solve(levels, v - reach, v + reach)
        assert np.all(res.qdot >= v - reach - 1e-12) and np.all(res.qdot <= v + reach + 1e-12)
        out.append(res.qdot)
        v = res.qdot
    return out


def test_lower_levels_within_reach_of_the_top_level_settle_instead_of_alternating() -> None:
    """Two joints, the top level keeps them moving together (q1 = q2, its own solution is rest), the level
    below wants both at 1 rad/s, the drives reach 0.01 rad/s per period. Without a bound the lower level
    takes the joints to the box's edge, the next box no longer holds rest, the top level saturates both at
    the edge nearest it and the lower level gets nothing: the commands alternate between 0.01 and 0.02
    (found in experiment 1 at the drives' acceleration limits on every joint). Kept within 0.005 of the
    top level's own solution, which then stays inside every box, they settle at once."""
    top = Level.equality(np.array([[1.0, -1.0]]), np.array([0.0]))
    low = Level.equality(np.array([[1.0, 1.0]]), np.array([2.0]))
    reach = np.full(2, 0.01)
    free = _boxed_periods(PrioritySolver(2), [top, low], reach, 8)
    np.testing.assert_allclose([c[0] for c in free], [0.01, 0.02] * 4, atol=1e-12)

    solver = PrioritySolver(2)
    solver.lower_level_reach = 0.5 * reach
    bounded = _boxed_periods(solver, [top, low], reach, 8)
    for c in bounded:
        np.testing.assert_allclose(c, [0.005, 0.005], atol=1e-12)
    # the bound is the lower levels' alone: a top level that needs more gets it, and the level below adds
    # up to the reach to the top level's own solution
    top_moving = Level.equality(np.array([[1.0, -1.0]]), np.array([0.004]))
    res = solver.solve([top_moving, low], np.full(2, -0.01), np.full(2, 0.01))
    np.testing.assert_allclose(res.qdot, [0.002 + 0.005, -0.002 + 0.005], atol=1e-12)
    # nothing to bound without a box or without a level below the top
    assert np.allclose(solver.solve([top, low]).qdot, [1.0, 1.0])
    assert np.allclose(solver.solve([low], -reach, reach).qdot, [0.01, 0.01])


def test_lower_level_reach_on_the_contour_task_costs_the_top_level_nothing() -> None:
    """The paper's task with camera pointing below the contact (as the node runs it while the primary level
    does not fit), boxes around random velocities: every command stays in its box and within the reach of
    the top level's solution within that box, and the top level is met as well as it is alone."""
    task = cf.build()
    cf.set_camera_level(task, demoted=True)
    ctl = cf.make_controller(task)
    q = cell.nominal_posture()
    ctl.step(0.0, q)
    levels = task.levels(0.0, ctl.ekf.chidot_u)
    assert len(levels) == 3
    box = np.array([4, 4, 4, 8, 8, 10, 3, 3, 3, 6, 6, 8]) * 0.7 * 0.004
    solver = PrioritySolver(12, joint_weights=[10.0] * 6 + [1.0] * 6, qdot_max=task.scene.velocity_limit)
    alone = solver.twin()
    solver.lower_level_reach = 0.5 * box
    rng = np.random.default_rng(1)
    beyond = 0
    for _ in range(200):
        v = rng.normal(0.0, 0.005, 12)  # the top level fits these boxes; free, the levels below take more
        res = solver.solve(levels, v - box, v + box)
        top = alone.solve(levels[:1], v - box, v + box)
        free = alone.solve(levels, v - box, v + box)
        beyond += not np.all(np.abs(free.qdot - top.qdot) <= 0.5 * box + 1e-9)
        assert np.all(res.qdot >= v - box - 1e-9) and np.all(res.qdot <= v + box + 1e-9)
        assert np.all(np.abs(res.qdot - top.qdot) <= 0.5 * box + 1e-9)
        assert res.scale == top.scale
        assert res.residual[0] <= top.residual[0] + 1e-9 * (1.0 + top.residual[0])
    assert beyond > 150


def test_the_drive_limits_give_the_solver_its_lower_level_reach_with_a_box_only() -> None:
    ctl = cf.make_controller(cf.build())
    drive = ctl.drive_limits = DriveLimits.for_scene(ctl.task.scene)
    lo, hi = np.full(12, -1.0), np.full(12, 1.0)
    drive.set(lo, hi, (0.5 * lo, 0.5 * hi), np.full(12, 0.01))
    drive.solve(ctl.solver, ctl.task.levels(0.0))
    assert np.all(ctl.solver.lower_level_reach == 0.01)
    drive.set(lo, hi)
    drive.solve(ctl.solver, ctl.task.levels(0.0))
    assert ctl.solver.lower_level_reach is None


def test_a_centred_solve_is_the_least_change_from_its_centre() -> None:
    """With a ``centre`` the levels' free directions keep it: one row over two joints met at the least
    change from the centre (``centre + A^+ (b - A centre)``), where the solve from rest gives the
    least-norm velocity; both inside the box, and the fast path and the general path agree."""
    A = np.array([[1.0, 1.0]])
    solver = PrioritySolver(2, qdot_max=np.array([1.0, 1.0]))
    centre = np.array([0.3, -0.1])
    level = Level.equality(A, [0.4])
    np.testing.assert_allclose(solver.solve([level]).qdot, [0.2, 0.2], atol=1e-12)
    solver.centre = centre
    expected = centre + np.linalg.pinv(A) @ (np.array([0.4]) - A @ centre)
    np.testing.assert_allclose(solver.solve([level]).qdot, expected, atol=1e-12)
    # a box around the centre that excludes rest, and a second level: the general path
    ineq = Level.inequality(np.array([[1.0, 0.0]]), upper=[0.35])
    res = solver.solve([level, ineq], centre - 0.2, centre + 0.2)
    np.testing.assert_allclose(res.qdot, [0.35, 0.05], atol=1e-12)


def test_damping_pulls_towards_rest_whatever_the_centre() -> None:
    """A row below the damping threshold: the damped answer is the same from any centre (the damping
    acts on the velocity, not on its change), so a solve repeated from its own last answer stays damped
    instead of converging to the undamped inverse."""
    solver = PrioritySolver(1, eps=0.02, lambda_max=0.05)
    s = 0.005
    level = Level.equality(np.array([[s]]), [s * 1.0])
    damped = solver.solve([level]).qdot
    assert 0.0 < damped[0] < 0.2
    qdot = np.zeros(1)
    for centre in (np.array([1.0]), np.array([-3.0]), np.array([0.5])):
        solver.centre = centre
        np.testing.assert_allclose(solver.solve([level]).qdot, damped, rtol=1e-9)
    for _ in range(50):
        solver.centre = qdot
        qdot = solver.solve([level]).qdot
    np.testing.assert_allclose(qdot, damped, rtol=1e-9)


def test_the_drive_limits_solve_from_the_present_velocity_when_asked() -> None:
    """Two joints moving together at 0.5 rad/s, one level asking only that they move together: solved
    from the present velocity they keep it (no acceleration), solved from rest the free direction brakes
    at the drives' limit (the box's edge towards rest); a bad value is refused naming the parameter."""
    level = Level.equality(np.array([[1.0, -1.0]]), [0.0])
    accel = np.array([2.0, 2.0])  # rad/s^2: 0.008 rad/s in a 4 ms period
    limits = {sf: DriveLimits(np.full(2, -3.0), np.full(2, 3.0), np.full(2, 2.0), accel, solve_from=sf)
              for sf in ("rest", "present")}
    moving = np.array([0.5, 0.5])
    for drive in limits.values():
        drive.prepare(np.zeros(2), moving, 0.0)
    np.testing.assert_allclose(limits["present"].solve(PrioritySolver(2), [level]).solve.qdot, moving, atol=1e-12)
    np.testing.assert_allclose(limits["rest"].solve(PrioritySolver(2), [level]).solve.qdot, moving - 0.008,
                               atol=1e-12)
    with pytest.raises(ValueError, match="solve_from"):
        DriveLimits(np.full(2, -3.0), np.full(2, 3.0), np.full(2, 2.0), accel, solve_from="now")


def test_the_drive_limits_from_the_solver_nodes_parameters() -> None:
    """``config/solver.yaml``'s parameters give the node's limits: the commanded share of the drives'
    acceleration, the solve's start and the box switch; all-zero limits give no acceleration box, and a
    bad value is refused naming its parameter."""
    import yaml

    prm = yaml.safe_load((cell.find_config_dir() / "solver.yaml").read_text())["solver"]["ros__parameters"]
    scene = cf.build().scene
    drive = DriveLimits.from_parameters(scene, prm, 0.004)
    np.testing.assert_allclose(drive.acceleration, np.array(prm["acceleration_limits"]) * prm["acceleration_share"])
    assert drive.solve_from == prm["solve_from"] and drive.box_enabled == prm["acceleration_box"]
    assert DriveLimits.from_parameters(scene, {**prm, "acceleration_limits": [0.0]}, 0.004).acceleration is None
    with pytest.raises(ValueError, match="lower_level_reach"):
        DriveLimits.from_parameters(scene, {**prm, "lower_level_reach": 2.0}, 0.004)


def test_a_top_level_the_box_cannot_hold_keeps_its_equalities_first_while_a_contact_is_held() -> None:
    """DriveLimits.solve's least squares within the box: two arms that must move together (the equality
    ``q1 - q2 = 0``, the contact) already move apart, and an inequality asks for a retreat
    (``q1 + q2 + q3 >= 5``) far beyond what the drives reach in a period. No velocity in the box meets the
    top level, not even holding still. With ``keep_equalities`` (a task holding a contact) the equality is
    brought as close to its target as the box allows (``q1 - q2 = -0.03``) and the retreat takes what that
    leaves; without it one least squares over both rows keeps the arms further apart for a little more
    retreat. Either way the step is reported per the task's levels."""
    now = np.array([0.0, 0.05, 0.0])
    top = Level.stack([Level.equality([[1.0, -1.0, 0.0]], [0.0]), Level.inequality([[1.0, 1.0, 1.0]], lower=[5.0])])
    steps = {}
    for keep in (True, False):
        drive = DriveLimits(np.full(3, -10.0), np.full(3, 10.0), np.ones(3), np.full(3, 2.5))
        drive.keep_equalities = keep
        drive.prepare(np.zeros(3), now, 0.0)  # the box: now +- 2.5 rad/s^2 x 4 ms
        solved = drive.solve(PrioritySolver(3, qdot_max=np.ones(3)), [top])
        assert solved.recovery and not solved.fallback
        assert len(solved.solve.active) == 1 and solved.solve.active[0].tolist() == [False, True]
        steps[keep] = solved.solve
    kept, one = steps[True].qdot, steps[False].qdot
    assert np.allclose(kept, [0.01, 0.04, 0.01], atol=1e-6)
    assert kept[0] - kept[1] == pytest.approx(-0.03, abs=1e-6)
    assert steps[True].residual[0] == pytest.approx(0.03, abs=1e-6)
    assert one[0] - one[1] < -0.03 - 1e-3  # the contact traded ...
    assert one.sum() > kept.sum() + 1e-4  # ... for more retreat
