"""Task level: counts, A/B and measurement Jacobians, priorities, weights, inequalities, the second task."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from itasc_core.control.drive_limits import DriveLimits, _top_unmet
from itasc_core.control.solver import Level, PrioritySolver
from itasc_core.controller import ExternalEstimate, Reading, make_ekf
from itasc_core.description import cell
from itasc_core.estimation.measurements import MeasurementModel
from itasc_core.tasks import camera_pointing as cp
from itasc_core.tasks import contour_following as cf

H = 1e-6


@pytest.fixture(scope="module")
def paper():
    return cf.build()


def _person_at(task, xy, q=None):
    chi_u = np.zeros(task.nu)
    chi_u[2:4] = xy
    task.initialise(cell.nominal_posture() if q is None else q, chi_u)
    return chi_u


def test_paper_task_totals(paper):
    c = paper.counts()
    assert (c.loops, c.joints, c.primary_constraints, c.inequality_constraints, c.secondary_constraints,
            c.uncertainty_coordinates, c.measurements) == (4, 12, 10, 1, 12, 7, 6)
    assert paper.constraint("y2").kind == "vel" and paper.constraint("y7").kind == "ge"


def test_measurement_jacobians_match_finite_differences_through_the_closure(paper):
    chi_u = _person_at(paper, [1.5, -2.0])
    chi_u[[0, 1, 4, 5, 6]] = [0.001, 0.02, 0.001, 0.01, -0.01]
    paper.initialise(cell.nominal_posture(), chi_u)
    mm = MeasurementModel(paper)
    H_u = mm.H_u()
    start = [lm.chi_f.copy() for lm in paper.models]

    def h_at(u):
        for i, (lm, c0) in enumerate(zip(paper.models, start, strict=True)):
            paper.chi_f[6 * i:6 * i + 6] = lm.close(u, chi_f0=c0, tol=1e-14)
        paper.chi_u = u
        return mm.h()

    fd = np.array([(h_at(chi_u + H * e) - h_at(chi_u - H * e)) / (2 * H) for e in np.eye(paper.nu)]).T
    assert np.linalg.norm(H_u - fd) <= 1e-6 * np.linalg.norm(H_u)
    # z1 = K (y - R): a contour offset y_u towards the material takes the probe away from it
    assert H_u[0, 0] == pytest.approx(-5000.0 / np.cos(0.02), rel=1e-6)  # theta_u = 0.02 tilts the offset


def test_secondary_constraints_leave_primary_velocities_unchanged(paper):
    _person_at(paper, [1.2, -1.0], q=cell.nominal_posture() + 0.05)
    solver = PrioritySolver(paper.scene.n)
    levels = paper.levels(0.0, np.zeros(paper.nu))
    with_secondary = solver.solve(levels).qdot
    solver.reset()
    primary_only = solver.solve(levels[:1]).qdot
    A_p, lo, hi = levels[0].A, levels[0].lower, levels[0].upper
    eq = lo == hi
    np.testing.assert_allclose((A_p @ with_secondary)[eq], (A_p @ primary_only)[eq], atol=1e-9)
    # the inactive inequality (y7) takes no freedom: the secondary level may use it within its bound
    assert np.all(A_p[~eq] @ with_secondary >= lo[~eq] - 1e-9)
    assert np.linalg.norm(with_secondary - primary_only) > 1e-3  # the secondary level did act


def test_weight_zero_removes_a_constraint_exactly(paper):
    _person_at(paper, [1.2, -1.0], q=cell.nominal_posture() + 0.03)
    solver = PrioritySolver(paper.scene.n)
    for n in ("y7", "y8", "y9", "y10"):
        paper.set_weight(n, 0.0)
    try:
        levels = paper.levels(0.0)
        off = solver.solve(levels).qdot
        keep = [i for i, c in enumerate(paper._members[0]) if c.name not in ("y7", "y8", "y9", "y10")]
        lv = levels[0]
        removed = [Level(lv.A[keep], lv.lower[keep], lv.upper[keep], lv.weights[keep]), levels[1]]
        solver.reset()
        np.testing.assert_allclose(off, solver.solve(removed).qdot, atol=1e-10)
    finally:
        for n in ("y7", "y8", "y9", "y10"):
            paper.set_weight(n, 1.0)
    solver.reset()
    assert np.linalg.norm(solver.solve(paper.levels(0.0)).qdot - off) > 1e-3


def test_inequality_takes_no_freedom_while_inactive_and_holds_when_active(paper):
    solver = PrioritySolver(paper.scene.n)
    _person_at(paper, [0.9, -2.5])  # 2.5 m away: y7 = x_b far above 0.7
    levels = paper.levels(0.0)
    free = solver.solve(levels)
    row = [c.name for c in paper._members[0]].index("y7")
    assert not free.active[0][row]
    keep = [i for i in range(levels[0].A.shape[0]) if i != row]
    lv = levels[0]
    solver.reset()
    without = solver.solve([Level(lv.A[keep], lv.lower[keep], lv.upper[keep], lv.weights[keep]), levels[1]])
    np.testing.assert_allclose(free.qdot, without.qdot, atol=1e-10)
    # a person at 0.5 m: the bound K_p (0.7 - y7) must be met by A_7 qdot
    _person_at(paper, [1.2, -0.45])
    assert paper.output("y7") < 0.7
    levels = paper.levels(0.0)
    solver.reset()
    res = solver.solve(levels)
    assert res.active[0][row]
    assert levels[0].A[row] @ res.qdot >= levels[0].lower[row] - 1e-9


def _closest_approach(constraint, acceleration: float, speed: float = 0.5, dt: float = 0.004) -> float:
    """How far past its bound a ``>=`` distance goes: a person walks at a robot that keeps still unless
    the constraint asks it to flee, and whose velocity changes by at most ``acceleration``."""
    x_robot = v_robot = 0.0
    x_person, v_person = 2.0, -speed
    low = math.inf
    for k in range(int(8.0 / dt)):
        y = x_person - x_robot
        low = min(low, y - constraint.desired)
        # ydot = v_person - v_robot >= the velocity reference: the robot's velocity at most this
        wanted = min(0.0, v_person - constraint.velocity_reference(k * dt, y))
        v_robot += min(max(wanted - v_robot, -acceleration * dt), acceleration * dt)
        x_robot += v_robot * dt
        x_person += v_person * dt
    return low


def test_a_damped_inequality_is_kept_by_a_robot_that_reaches_only_its_deceleration():
    """Constraint.deceleration (y7 in the config): the bound is approached no faster than
    sqrt(2 a gap), so a robot that changes its speed by ``a`` keeps it; the linear feedback alone asks for
    K_p times the person's speed when it starts to bind and the person gets 0.17 m past it."""
    from itasc_core.model.constraints import Constraint

    linear = Constraint("y7", "y7", "ge", 0.7, 2.0)
    damped = Constraint("y7", "y7", "ge", 0.7, 2.0, deceleration=0.3)
    assert _closest_approach(linear, 0.3) < -0.15
    assert _closest_approach(damped, 0.3) > -0.002
    assert _closest_approach(linear, 1.0) > -0.002  # a robot that reaches K_p x speed needs no damper
    # far from the bound the damper binds, near it the linear feedback; a violated bound pushes back
    assert damped.velocity_reference(0.0, 1.0) == pytest.approx(-math.sqrt(2 * 0.3 * 0.3))
    assert damped.velocity_reference(0.0, 0.75) == pytest.approx(-2.0 * 0.05)
    assert damped.velocity_reference(0.0, 0.6) == pytest.approx(0.2)
    upper = Constraint("c", "c", "le", 1.0, 2.0, deceleration=0.5)  # <= mirrored
    assert upper.velocity_reference(0.0, 0.0) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="deceleration"):
        Constraint("y1", "y1", "eq", 0.0, 2.0, deceleration=0.3)
    with pytest.raises(ValueError, match="deceleration"):
        Constraint("y7", "y7", "ge", 0.7, 2.0, deceleration=0.0)


def test_constraints_change_between_steps(paper):
    _person_at(paper, [1.5, -2.0])
    paper.set_desired("y1", lambda t: (0.01 + 0.001 * t, 0.001))
    try:
        lv = paper.levels(2.0)[0]
        i = [c.name for c in paper._members[0]].index("y1")
        assert lv.lower[i] == pytest.approx(0.001 + 2.0 * (0.012 - paper.output("y1")))
        paper.set_level("y10", 1)
        assert len(paper.levels(0.0)[0].lower) == 9 and paper.counts().primary_constraints == 9
    finally:
        paper.set_desired("y1", 0.01)
        paper.set_level("y10", 0)


def test_camera_pointing_demoted_keeps_the_contact_exact_when_the_box_is_too_small(paper):
    """The solver node's fallback (CAMERA_DEMOTED_LEVEL): with all ten primaries in one level a joint box
    that cannot hold them scales the contact rows too; with camera pointing one level down the contact
    and distance rows stay exact and only the camera gives way."""
    _person_at(paper, [2.6, -1.2])  # well off camera 1's axis: loop c asks robot 1 to turn
    contact = [n for n in cf.PRIMARY if n not in cf.CAMERA_ROWS]
    solver = PrioritySolver(paper.scene.n)
    levels = paper.levels(0.0)
    # a box that holds the contact rows' own minimum-norm motion, but barely moves robot 1
    lv = levels[0]
    alone = solver.solve([Level(lv.A[:7], lv.lower[:7], lv.upper[:7], lv.weights[:7])]).qdot
    box = 1.2 * np.abs(alone) + 1e-4
    together = solver.solve(levels, -box, box)
    assert together.scale < 0.9  # the contact rows were scaled with the camera's
    try:
        cf.set_camera_level(paper, True)
        demoted = paper.levels(0.0)
        assert [lv.A.shape[0] for lv in demoted] == [7, 3, 12]
        assert [c.name for c in paper._members[0]] == contact
        solver.reset()
        res = solver.solve(demoted, -box, box)
        assert res.scale == 1.0 and res.level_scale[1] < 1.0  # the camera gave way, not the contact
        top = demoted[0]
        eq = top.lower == top.upper
        assert np.allclose(top.A[eq] @ res.qdot, top.lower[eq], atol=1e-9)
        assert np.all(np.abs(res.qdot) <= box + 1e-12)
    finally:
        cf.set_camera_level(paper, False)
    # back in one level: the same motion as before the demotion
    solver.reset()
    assert np.allclose(solver.solve(paper.levels(0.0), -box, box).qdot, together.qdot, atol=1e-12)


def test_plane_coordinates_diffuse_as_robot_1_turns_not_as_robot_2_moves():
    """ekf.rotation_drift: the variance of h_u grows by std^2 per radian robot 1 turns the workpiece."""
    task = cf.build()
    std = dict(zip(cf.UNCERTAINTY, task.params["ekf"]["rotation_drift"], strict=True))
    assert std["h_u"] > 0.0 and std["x_p"] == 0.0
    i = task.uncertainty.index("h_u")
    q0 = cell.nominal_posture()

    def growth(joint: int, angle: float) -> float:
        ctl = cf.make_controller(task)
        ctl.step(0.0, q0, [Reading("z6", 0.2, stamp=0.0)])  # a laser reading: loop d's plane is not held
        before = ctl.ekf.P[i, i]
        q = q0.copy()
        q[joint] += angle
        ctl.step(0.0, q)  # dt = 0: no time-based process noise
        return ctl.ekf.P[i, i] - before

    # robot 1's last joint turns the flange (and the workpiece) by exactly its angle
    assert growth(5, 0.1) == pytest.approx(std["h_u"] ** 2 * 0.1, rel=1e-6)
    assert growth(5, -0.1) == pytest.approx(std["h_u"] ** 2 * 0.1, rel=1e-6)
    assert growth(11, 0.1) == 0.0  # robot 2's wrist: the workpiece frame did not turn
    with pytest.raises(ValueError, match="drift"):
        from itasc_core.controller import Controller, Drift
        Controller(task, cf.make_controller(task).ekf, drift=Drift("workpiece", ["h_u"], [-1.0]))


def _person_walking_up(task, distance: float, speed: float):
    """A person ``distance`` from o1b (the workpiece frame) in +x, walking at it at ``speed``: the
    tracker's estimates as a function of time, and the controller primed with them."""
    from itasc_core.controller import ExternalEstimate

    q = cell.nominal_posture()
    chi_u = _person_at(task, [10.0, 0.0])
    task.scene.update(q)
    start = task.scene.pose("workpiece")[:2, 3] + np.array([distance, 0.0])
    chi_u[2:4] = start
    task.initialise(q, chi_u)

    def seen(t: float) -> list:
        return [ExternalEstimate(["x_p", "y_p"], start - np.array([speed * t, 0.0]), np.array([-speed, 0.0]),
                                 np.eye(2) * 1e-4, np.eye(2) * 1e-4, stamp=t)]
    return q, seen


def _weighted_residual(level, qdot: np.ndarray) -> float:
    """sum w (a qdot - target)^2 over a level's rows, an inequality counting only where it is broken."""
    y = level.A @ qdot
    breach = np.maximum(level.lower - y, 0.0) + np.maximum(y - level.upper, 0.0)
    return float(level.weights @ breach**2)


def test_a_box_that_cannot_hold_the_top_level_gives_its_least_squares_within_the_box():
    """DriveLimits.solve: a person walking up asks robot 1 at once for more than the drives
    reach in a period, and the arms already move, so that no velocity in the box (what the drives reach in
    one period) meets the top level, not even holding its rows still. The step is then the levels'
    least squares within the box, not the joint limits' answer the node would blend in at the pace of the
    joint furthest from it: within the box, the top level as close to its targets as any velocity there
    (scipy's bounded least squares on the same rows), and robot 1's joint moving against the task slowing
    down as far as the box allows."""
    from scipy.optimize import lsq_linear

    task = cf.build()
    q, seen = _person_walking_up(task, 0.85, 1.2)
    ctl = cf.make_controller(task, phase=cf.CONTOUR)
    ctl.step(0.0, q, [], seen(0.0))
    v = task.scene.velocity_limit
    rng = np.random.default_rng(7)
    centre = rng.normal(0.0, 0.05, 12)  # moving, and not along the task
    centre[0] = -0.3  # robot 1's first joint turning the flange past the person's line
    reach = np.full(12, 0.004)
    box = (centre - reach, centre + reach)
    ctl.solver.qdot_min, ctl.solver.qdot_max = box  # the box alone: the regular solve has no answer
    assert _top_unmet(ctl.step(0.004, q, [], seen(0.004)).solve)
    drive = ctl.drive_limits = DriveLimits.for_scene(task.scene)
    drive.set(-v, v, box)
    res = ctl.step(0.008, q, [], seen(0.008))
    assert res.box_recovery and not res.box_fallback
    assert np.all(res.qdot >= box[0] - 1e-9) and np.all(res.qdot <= box[1] + 1e-9)
    lo, hi = drive.solved_within(res.solved)  # the node clips to the box: nothing to blend
    assert np.array_equal(lo, box[0]) and np.array_equal(hi, box[1])
    top = task.levels(0.008, ctl.ekf.x[task.nu:])[0]
    i7 = [c.name for c in task.constraints if c.level == 0].index("y7")
    assert top.A[i7] @ res.qdot > top.A[i7] @ centre  # the retreat started
    # the top level's equalities and the retreat (y7 >= its bound) as rows of one bounded least squares
    rows = (top.lower == top.upper) & (top.weights > 0)
    rows[i7] = True
    target = np.where(np.isfinite(top.lower), top.lower, top.upper)
    sw = np.sqrt(top.weights[rows])
    best = lsq_linear(sw[:, None] * top.A[rows], sw * target[rows], bounds=box, tol=1e-12)
    assert top.A[i7] @ best.x < target[i7]  # the bound out of reach: its row is one of the least squares
    assert _weighted_residual(top, res.qdot) <= _weighted_residual(top, best.x) * (1 + 1e-3) + 1e-12
    assert _weighted_residual(top, res.qdot) < _weighted_residual(top, centre) - 1e-3  # towards the targets
    assert abs(res.qdot[0]) < abs(centre[0])  # slowing down within the box
    # the least squares failing (no answer from the QP): the top level alone within the joint limits
    drive._box_solver.solve = lambda *a, **k: dataclasses.replace(res.solve, feasible=False)
    old = ctl.step(0.012, q, [], seen(0.012))
    assert old.box_fallback and not old.box_recovery and len(old.solve.residual) == 1
    assert np.all(np.abs(old.qdot) <= v + 1e-12)
    assert np.array_equal(drive.solved_within(old.solved)[1], v)
    drive.set(-v, v, box=(-0.5 * v, 0.5 * v))  # a box that holds the task: neither
    ok = ctl.step(0.016, q, [], seen(0.016))
    assert not ok.box_fallback and not ok.box_recovery
    assert np.array_equal(drive.solved_within(ok.solved)[1], 0.5 * v)
    assert (drive.recoveries, drive.fallbacks) == (1, 1)


def test_joint_weights_give_the_contour_motion_to_robot_2():
    """joint_weights (W_q): robot 1, holding the workpiece and camera 1, costs more to move."""
    task = cf.build()
    wq = np.asarray(task.params["joint_weights"], dtype=float)
    assert wq.shape == (12,) and wq[:6].min() > wq[6:].max()
    _person_at(task, [1.5, -2.5])
    for name in cf.PERSON_CONSTRAINTS:  # contour following alone: any split between the robots meets it
        task.set_weight(name, 0.0)
    levels = task.levels(0.0)[:1]
    weighted = cf.make_controller(task).solver
    assert np.array_equal(weighted.joint_weights, wq)
    share = {}
    for name, solver in (("weighted", weighted), ("equal", PrioritySolver(task.scene.n))):
        qdot = solver.solve(levels).qdot
        share[name] = np.linalg.norm(qdot[:6]) / np.linalg.norm(qdot[6:])
        lv = levels[0]
        eq = (lv.lower == lv.upper) & (lv.weights > 0)
        assert np.allclose(lv.A[eq] @ qdot, lv.lower[eq], atol=1e-9)  # both meet the task exactly
    assert share["weighted"] < 0.4 * share["equal"]  # W_q 10: about 1/sqrt(10)
    task.params["joint_weights"] = [1.0] * 11 + [0.0]
    with pytest.raises(ValueError, match="joint_weights"):
        cf.make_controller(task)


CAMERA_CELL = cp.load_cell(cp.load_config())
CAMERA_NOMINAL = cell.nominal_posture(CAMERA_CELL)


def _simulate_camera_task(task, q, person, duration=6.0, dt=0.01, solver=None):
    """The camera task fed the person's true floor position and velocity as the tracker's estimate; joint
    velocities integrated. Returns (t, head in the camera frame, q, step result) per step."""
    ctl = cp.make_controller(task, solver)
    log = []
    t = 0.0
    head = float(task.params["head_height"])
    while t < duration:
        xy, v = person(t)
        res = ctl.step(t, q, (), [ExternalEstimate(["x_t", "y_t"], xy, v, np.eye(2) * 1e-4, np.eye(2) * 1e-4, t)])
        assert not res.fault
        task.scene.update(q)
        p_cam = np.linalg.solve(task.scene.pose("camera_optical_frame"), np.array([*xy, head, 1.0]))[:3]
        log.append((t, p_cam, q.copy(), res))
        q = q + dt * res.qdot
        t += dt
    return log


def test_second_task_is_built_from_the_camera_cell():
    task = cp.build()
    assert task.scene.joint_names == [f"arm_joint_{i}" for i in range(1, 8)]
    assert task.uncertainty == ["x_t", "y_t"]
    assert [m.external for m in task.measurements] == [True, True]
    nominal = [c.desired for c in task.constraints if c.name.startswith("posture")]
    assert np.allclose(nominal, CAMERA_NOMINAL)
    # a person whose head (head_height above the floor) is on the nominal camera's optical axis, s ahead
    task.scene.update(CAMERA_NOMINAL)
    cam = task.scene.pose("camera_optical_frame")
    head_height = float(task.params["head_height"])
    s_axis = (head_height - cam[2, 3]) / cam[2, 2]
    task.initialise(CAMERA_NOMINAL, cam[:2, 3] + s_axis * cam[:2, 2])
    assert s_axis > 1.0 and np.allclose(task.y[:3], [0.0, 0.0, s_axis], atol=1e-9)
    task.initialise(CAMERA_NOMINAL, np.array([0.3, -2.5]))
    expected = np.linalg.solve(cam, np.array([0.3, -2.5, head_height, 1.0]))[:3]
    assert np.allclose(task.y[:3], expected, atol=1e-9)


def test_second_task_keeps_the_target_centred_at_a_minimum_distance():
    task = cp.build()
    d_min = float(task.params["min_distance"])

    def person(t):  # walks towards the camera, closer than the minimum distance, and sideways
        return np.array([0.4 * math.sin(0.5 * t), -2.6 + 0.15 * min(t, 7.0)]), \
            np.array([0.2 * math.cos(0.5 * t), 0.15 if t < 7.0 else 0.0])

    log = _simulate_camera_task(task, CAMERA_NOMINAL.copy(), person, duration=9.0)
    late = np.array([p for t, p, _, _ in log if t > 3.0])
    assert np.abs(late[:, 0]).max() < 0.02 and np.abs(late[:, 1]).max() < 0.02
    assert min(p[2] for _, p, _, _ in log) >= d_min - 0.01
    # the head ends 1.55 m in front of the nominal camera's position: the limit holds it at its distance
    assert log[-1][1][2] < d_min + 0.05


def test_second_task_loop_and_A_B_against_finite_differences():
    task = cp.build()
    u = np.array([0.5, -2.2])
    q = CAMERA_NOMINAL + 0.1
    task.initialise(q, u)
    A, B = task.A.copy(), task.B.copy()
    c0 = task.models[0].chi_f.copy()

    def y(q, uu):
        task.scene.update(q)
        task.chi_f[:] = task.models[0].close(uu, chi_f0=c0, tol=1e-14)
        return task.C_q @ q + task.C_f @ task.chi_f + task.c

    fdA = np.array([(y(q + H * e, u) - y(q - H * e, u)) / (2 * H) for e in np.eye(7)]).T
    fdB = np.array([(y(q, u + H * e) - y(q, u - H * e)) / (2 * H) for e in np.eye(2)]).T
    assert np.linalg.norm(A - fdA) <= 1e-6 * np.linalg.norm(A)
    assert np.linalg.norm(B - fdB) <= 1e-6 * np.linalg.norm(B)


def test_secondary_constraints_drive_the_free_joints_to_the_nominal_posture():
    task = cp.build()
    q0 = CAMERA_NOMINAL + np.array([0.3, -0.1, 0.4, 0.1, -0.3, 0.1, 0.5])
    log = _simulate_camera_task(task, q0, lambda t: (np.array([0.3, -2.5]), np.zeros(2)), duration=10.0)
    q_end = log[-1][2]
    # the primaries are met; the posture error left is only what they need
    assert np.abs(log[-1][1][:2]).max() < 0.01
    assert np.linalg.norm(q_end - CAMERA_NOMINAL) < 0.5 * np.linalg.norm(q0 - CAMERA_NOMINAL)


def test_joint_speeds_stay_bounded_near_a_singular_configuration():
    task = cp.build()
    q = np.zeros(7)  # arm straight up: shoulder, elbow and wrist aligned
    q[3] = 1e-3
    task.initialise(q, np.array([0.5, -2.0]))
    solver = PrioritySolver(7)  # no joint limits: the damping alone must bound the speeds
    qdot = solver.solve(task.levels(0.0)).qdot
    assert np.isfinite(qdot).all() and np.abs(qdot).max() < 50.0


def test_second_task_rows_wait_for_the_person():
    """Before the tracker's first estimate (and once it is older than person_timeout) the camera rows are off:
    the estimator's prior person is no person."""
    task = cp.build()
    ctl = cp.make_controller(task)
    res = ctl.step(0.0, CAMERA_NOMINAL)
    assert set(res.switched_off) == set(cp.PERSON_CONSTRAINTS)
    est = ExternalEstimate(["x_t", "y_t"], np.array([0.5, -2.5]), np.zeros(2))
    assert not ctl.step(0.01, CAMERA_NOMINAL, (), [est]).switched_off
    late = ctl.step(0.02 + float(task.params["person_timeout"]), CAMERA_NOMINAL)
    assert set(late.switched_off) == set(cp.PERSON_CONSTRAINTS)


def test_a_silent_laser_holds_loop_d_at_zero_before_its_first_reading_and_at_its_estimate_after():
    """Loop d's plane (h_u, alpha_u, beta_u): at the prior's 0 until the laser's first reading; a laser silent
    for laser_timeout later holds the estimate it had (no jump back to 0), until its readings come again."""
    task = cf.build()
    ctl = cf.make_controller(task)
    idx = ctl.ekf.indices(cf.PLANE)
    q = cell.nominal_posture()
    dt, timeout = 0.004, float(task.params["laser_timeout"])
    ctl.step(0.0, q)
    assert ctl.held == {"z6"} and np.all(ctl.ekf.x[idx] == 0.0)
    z6 = ctl.measurements.rows(["z6"])
    d = float(ctl.measurements.h(z6)[0]) - 0.002  # the laser sees the plane 2 mm nearer than the model
    t = 0.0
    for _ in range(50):
        t += dt
        ctl.step(t, q, [Reading("z6", d, stamp=t)])
    assert ctl.held == frozenset()
    estimate = ctl.ekf.x[idx].copy()
    assert float(ctl.measurements.h(z6)[0]) == pytest.approx(d, abs=2e-4)  # the plane moved to the readings
    while not ctl.held:  # silent
        t += dt
        ctl.step(t, q)
    assert t == pytest.approx(50 * dt + timeout, abs=1.5 * dt)
    held = ctl.ekf.x[idx].copy()
    np.testing.assert_allclose(held, estimate, atol=1e-6)  # where it was (not back at 0)
    for _ in range(20):
        t += dt
        ctl.step(t, q)
    np.testing.assert_array_equal(ctl.ekf.x[idx], held)
    ctl.step(t + dt, q, [Reading("z6", 0.2, stamp=t + dt)])
    assert ctl.held == frozenset()


def test_controller_survives_bad_input_and_stops_on_request():
    task = cf.build()
    ctl = cf.make_controller(task)
    q = cell.nominal_posture()
    assert not ctl.step(0.0, q).fault
    bad_q = ctl.step(0.01, np.full(12, np.nan))
    assert bad_q.fault and np.all(bad_q.qdot == 0.0)
    assert ctl.step(0.02, q[:5]).fault
    res = ctl.step(0.03, q, [Reading("z1", float("nan")), Reading("no_such_sensor", 1.0), Reading("z6", 0.17)])
    assert not res.fault and res.accepted == {"z1": False, "no_such_sensor": False, "z6": True}
    from itasc_core.controller import ExternalEstimate
    res = ctl.step(0.04, q, [], [ExternalEstimate(["x_p", "y_p"], np.array([np.nan, 0.0]))])
    assert not res.fault and np.isfinite(res.qdot).all()
    ctl.set_phase("stop")
    assert np.all(ctl.step(0.05, q).qdot == 0.0)


def test_an_external_estimate_is_carried_from_its_stamp_to_the_step():
    """The tracker's person is for its scan's time: a step 0.3 s later takes it 0.3 s along its velocity
    (real time on a loaded machine delivered it up to a second late), with the position's variance grown by
    the velocity's; never more than the horizon, never backwards, and as given without a stamp."""
    from itasc_core.controller import ExternalEstimate

    task = cf.build()
    ctl = cf.make_controller(task)
    q = cell.nominal_posture()
    ix, iy = task.uncertainty.index("x_p"), task.uncertainty.index("y_p")
    cv = np.diag([0.04, 0.04])
    for stamp, moved in ((9.7, 0.3), (5.0, ctl.external_horizon), (10.2, 0.0), (None, 0.0)):
        ext = ExternalEstimate(["x_p", "y_p"], np.array([1.0, -2.0]), np.array([0.5, 0.0]), np.diag([0.01, 0.01]),
                               cv, stamp)
        ctl.step(10.0, q, [], [ext])
        np.testing.assert_allclose(ctl.ekf.chi_u[[ix, iy]], [1.0 + 0.5 * moved, -2.0], atol=1e-12)
        np.testing.assert_allclose(ctl.ekf.P[ix, ix], 0.01 + 0.04 * moved**2, rtol=1e-9)


def test_plane_coordinates_held_at_zero_without_laser_even_when_force_sees_them():
    task = cf.build()
    ctl = cf.make_controller(task, phase=cf.CONTOUR)
    q = cell.nominal_posture()
    i = [task.uncertainty.index(n) for n in cf.PLANE]
    for k in range(20):  # force readings that disagree with the model, no laser at all
        res = ctl.step(0.004 * k, q, [Reading("z1", 45.0), Reading("z2", 0.01)])
    assert np.all(res.chi_u[i] == 0.0)
    assert res.chi_u[task.uncertainty.index("y_u")] == 0.0  # folded into the contour model...
    assert task.contour.base.T[1, 3] != 0.0 or task.contour.base.T[0, 3] != 0.0


def test_lost_contact_returns_to_the_guarded_approach():
    task = cf.build()
    ctl = cf.make_controller(task)
    q = cell.nominal_posture()
    ctl.step(0.0, q, [Reading("z1", 0.3), Reading("z2", 0.0)])
    assert ctl.phase == cf.APPROACH
    ctl.step(0.004, q, [Reading("z1", 12.0), Reading("z2", 0.01)])
    assert ctl.phase == cf.CONTOUR and task.constraint("y2").desired == pytest.approx(0.01)
    t = 0.008
    while t < 0.4:
        ctl.step(t, q, [Reading("z1", 0.5), Reading("z2", 0.4)])
        t += 0.004
    assert ctl.phase == cf.APPROACH and task.constraint("y2").desired == 0.0
    assert task.constraint("y3").kind == "vel"


def test_the_approach_back_to_a_followed_contour_closes_the_model_gap_faster():
    """``approach.speed`` on the first approach (the model contour a guess) and within ``return_margin`` of
    the model contour; beyond it, ``speed + K_p (gap - margin)`` up to ``return_speed``."""
    task = cf.build()
    phases = cf.ContourPhases(task)
    a = task.params["approach"]
    v, v_r, margin, gain = a["speed"], a["return_speed"], a["return_margin"], task.params["gains"]["y3"]
    assert phases.approach_rate(-0.2) == v  # no contact yet
    phases.contact_time = 1.0
    assert phases.approach_rate(-0.2) == pytest.approx(v_r)
    assert phases.approach_rate(-margin - 0.001) == pytest.approx(v + gain * 0.001)
    assert phases.approach_rate(-margin) == v and phases.approach_rate(0.004) == v
    ctl = cf.make_controller(task)
    ctl.phases.contact_time, ctl.phases.held = 1.0, True  # the runtime holds the probe: y3 is left alone
    task.constraint("y3").desired = 0.0
    ctl.step(0.0, cell.nominal_posture(), [Reading("z1", 0.3)])
    assert task.constraint("y3").desired == 0.0


def test_plane_estimate_from_the_laser_is_consistent_nees():
    """Loop d's three plane coordinates seen by one scalar laser distance while robot 2 moves the spot
    over the plane: the estimate converges and its covariance is consistent (NEES, Monte Carlo)."""
    from scipy.stats import chi2

    model, truth = cf.build(), cf.build()
    plane = [model.uncertainty.index(n) for n in cf.PLANE]
    p = model.params["ekf"]
    P0 = np.diag(p["P0_pos"])
    sigma = 5e-4
    rng = np.random.default_rng(42)
    q0 = cell.nominal_posture()
    mm = MeasurementModel(model)
    row = mm.rows(["z6"])
    runs, steps, nees = 15, 150, []
    for _ in range(runs):
        u_true = np.zeros(model.nu)
        u_true[2:4] = [1.5, -2.5]
        u_true[plane] = rng.normal(0.0, np.sqrt(np.diag(P0)[plane]))
        ekf = make_ekf(model, p["accel_noise"], P0, np.diag(p["P0_vel"]))
        ekf.reset(np.array([0, 0, 1.5, -2.5, 0, 0, 0], dtype=float))
        model._initialised = truth._initialised = False
        for k in range(steps):
            q = q0.copy()
            # robot 2 sweeps the laser spot over the plate (about 10 cm each way)
            q[6] += 0.06 * np.sin(0.11 * k)
            q[7] += 0.05 * np.sin(0.07 * k + 1.0)
            truth.update(q, u_true)
            ekf.predict(0.02)
            model.update(q, ekf.chi_u)
            z = truth.feature("d", "d") + rng.normal(0.0, sigma)
            ekf.update(np.array([z]), mm.h(row), mm.H_u(row), np.array([sigma**2]), gate=1.0)
        e = ekf.chi_u[plane] - u_true[plane]
        nees.append(float(e @ np.linalg.solve(ekf.P_pos[np.ix_(plane, plane)], e)))
        assert abs(e[0]) < 2e-3  # the height is observed well
    lo, hi = chi2.ppf([0.005, 0.995], 3 * runs) / runs
    assert lo <= np.mean(nees) <= hi, (np.mean(nees), lo, hi)


def test_run_time_changes_in_place_equal_a_full_refresh(paper):
    _person_at(paper, [1.2, -1.0])
    try:
        paper.set_weight("y8", 0.3)
        paper.set_gain("y3", 4.0)
        paper.set_desired("y1", 0.012)
        paper.set_desired("y2", 0.02)
        fast = paper.levels(0.5, np.ones(paper.nu) * 0.01)
        fast = [(lv.A.copy(), lv.lower.copy(), lv.upper.copy(), lv.weights.copy()) for lv in fast]
        paper.refresh()
        for (A, lo, hi, w), lv in zip(fast, paper.levels(0.5, np.ones(paper.nu) * 0.01), strict=True):
            np.testing.assert_array_equal(A, lv.A)
            np.testing.assert_array_equal(lo, lv.lower)
            np.testing.assert_array_equal(hi, lv.upper)
            np.testing.assert_array_equal(w, lv.weights)
        assert paper.desired(0.0)[paper.output_index["y1"]] == 0.012
    finally:
        paper.set_weight("y8", 1.0)
        paper.set_gain("y3", 2.0)
        paper.set_desired("y1", 0.01)
        paper.set_desired("y2", 0.01)


def test_secondary_weights_per_joint_and_bad_ones_refused() -> None:
    """``weights.secondary`` as one number or one per joint (in the scene's joint order); bad ones refused."""
    cfg = cf.load_config()
    heavy = [10.0] * 6 + [1.0] * 6  # robot 1 holds the workpiece still, robot 2 does the moving
    task = cf.build({**cfg, "weights": {**cfg["weights"], "secondary": heavy}})
    got = [c.weight for c in task.constraints if c.name.startswith("ys")]
    assert got == heavy
    for bad in ([1.0] * 5, [1.0] * 11 + [-1.0], [float("nan")] * 12):
        with pytest.raises(ValueError, match="weights.secondary"):
            cf.build({**cfg, "weights": {**cfg["weights"], "secondary": bad}})
