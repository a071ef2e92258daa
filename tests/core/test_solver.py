"""The prioritised solver (itasc_core.control.solver) on matrices: eqs. (20)-(22) of the paper."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog

from itasc_core.control import Level, PrioritySolver

N = 12


def _random_problem(rng: np.random.Generator, m1: int = 10, m2: int = 12) -> tuple[Level, Level]:
    A1 = rng.standard_normal((m1, N))
    b1 = rng.standard_normal(m1)
    A2 = rng.standard_normal((m2, N))
    b2 = rng.standard_normal(m2)
    return Level.equality(A1, b1), Level.equality(A2, b2)


def _pinv_hierarchy(levels: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """The textbook recursion qdot = A1^+ b1 + N1 (A2 N1)^+ (b2 - A2 qdot1) + ... (no damping)."""
    qdot = np.zeros(N)
    P = np.eye(N)
    for A, b in levels:
        AP = A @ P
        AP_pinv = np.linalg.pinv(AP, rcond=1e-10)
        qdot = qdot + AP_pinv @ (b - A @ qdot)
        P = P - AP_pinv @ AP
    return qdot


# ---------------------------------------------------------------- equalities, weights
def test_equality_rows_met_exactly_when_feasible() -> None:
    rng = np.random.default_rng(1)
    solver = PrioritySolver(N)
    for _ in range(20):
        primary, _ = _random_problem(rng)
        res = solver.solve([primary])
        np.testing.assert_allclose(primary.A @ res.qdot, primary.lower, atol=1e-10)
        assert res.damping[0] == 0.0 and res.feasible
        # minimum norm: the Moore-Penrose solution
        np.testing.assert_allclose(res.qdot, np.linalg.pinv(primary.A) @ primary.lower, atol=1e-10)


def test_joint_weights_give_the_weighted_minimum_norm_solution() -> None:
    rng = np.random.default_rng(2)
    wq = rng.uniform(0.2, 5.0, N)
    solver = PrioritySolver(N, joint_weights=wq)
    primary, _ = _random_problem(rng, m1=6)
    res = solver.solve([primary])
    A, b = primary.A, primary.lower
    Wi = np.diag(1.0 / wq)
    expected = Wi @ A.T @ np.linalg.solve(A @ Wi @ A.T, b)  # argmin qdot' W_q qdot s.t. A qdot = b
    np.testing.assert_allclose(res.qdot, expected, atol=1e-10)
    # a heavier joint moves less than in the unweighted solution
    heavy = np.zeros(N)
    heavy[0] = 1e4
    res_heavy = PrioritySolver(N, joint_weights=1.0 + heavy).solve([primary])
    assert abs(res_heavy.qdot[0]) < 1e-2 * abs(np.linalg.pinv(A) @ b)[0]


def test_weight_zero_removes_a_row() -> None:
    rng = np.random.default_rng(3)
    primary, secondary = _random_problem(rng, m1=8)
    w = np.ones(8)
    w[3] = 0.0
    with_zero = Level(primary.A, primary.lower, primary.upper, w)
    without = Level.equality(np.delete(primary.A, 3, axis=0), np.delete(primary.lower, 3))
    q0 = PrioritySolver(N).solve([with_zero, secondary]).qdot
    q1 = PrioritySolver(N).solve([without, secondary]).qdot
    np.testing.assert_allclose(q0, q1, atol=1e-12)
    # and the row really had an effect before it was switched off
    q_on = PrioritySolver(N).solve([primary, secondary]).qdot
    assert np.abs(q_on - q0).max() > 1e-3


def test_relative_weights_trade_off_conflicting_rows() -> None:
    # two rows that want the same joint at 1 and at 0: the weighted mean wins
    A = np.zeros((2, N))
    A[:, 4] = 1.0
    for w1, w2 in [(1.0, 1.0), (3.0, 1.0), (1.0, 9.0)]:
        level = Level(A, np.array([1.0, 0.0]), np.array([1.0, 0.0]), np.array([w1, w2]))
        qdot = PrioritySolver(N).solve([level]).qdot
        assert qdot[4] == pytest.approx(w1 / (w1 + w2), abs=1e-12)
        assert np.abs(np.delete(qdot, 4)).max() < 1e-12


# ---------------------------------------------------------------- priorities
def test_secondary_level_never_changes_the_primary_velocities() -> None:
    rng = np.random.default_rng(4)
    solver = PrioritySolver(N)
    for m1 in (3, 9, 10):
        primary, secondary = _random_problem(rng, m1=m1)
        alone = solver.solve([primary]).qdot
        both = solver.solve([primary, secondary]).qdot
        np.testing.assert_allclose(primary.A @ both, primary.A @ alone, atol=1e-10)
        # the secondary's contribution lives in the primary's null space ...
        np.testing.assert_allclose(primary.A @ (both - alone), 0.0, atol=1e-10)
        # ... and is the best it can do there (the textbook recursion)
        expected = _pinv_hierarchy([(primary.A, primary.lower), (secondary.A, secondary.lower)])
        np.testing.assert_allclose(both, expected, atol=1e-9)
        assert np.abs(both - alone).max() > 1e-3  # the secondary did something


def test_three_levels_recursive() -> None:
    rng = np.random.default_rng(5)
    levels = [(rng.standard_normal((m, N)), rng.standard_normal(m)) for m in (4, 3, 12)]
    qdot = PrioritySolver(N).solve([Level.equality(A, b) for A, b in levels]).qdot
    np.testing.assert_allclose(qdot, _pinv_hierarchy(levels), atol=1e-9)
    np.testing.assert_allclose(levels[0][0] @ qdot, levels[0][1], atol=1e-10)
    np.testing.assert_allclose(levels[1][0] @ qdot, levels[1][1], atol=1e-10)


def test_secondary_posture_task_drives_to_nominal_in_the_null_space() -> None:
    rng = np.random.default_rng(6)
    A1 = rng.standard_normal((10, N))
    q = rng.standard_normal(N)
    q_nom = np.zeros(N)
    solver = PrioritySolver(N)
    y1_0 = A1 @ q
    dt = 0.05
    for _ in range(400):
        primary = Level.equality(A1, 2.0 * (y1_0 - A1 @ q))  # hold the primary outputs
        secondary = Level.equality(np.eye(N), 2.0 * (q_nom - q))
        q = q + dt * solver.solve([primary, secondary]).qdot
    np.testing.assert_allclose(A1 @ q, y1_0, atol=1e-8)
    # the part of the posture error the primaries leave free is gone
    null = np.linalg.svd(A1)[2][10:]
    np.testing.assert_allclose(null @ (q - q_nom), 0.0, atol=1e-6)


# ---------------------------------------------------------------- inequalities
def _level_with_inequality(A_eq, b_eq, a, lower) -> Level:
    return Level.stack([Level.equality(A_eq, b_eq), Level.inequality(a[None, :], lower=[lower])])


def test_inactive_inequality_takes_no_freedom() -> None:
    rng = np.random.default_rng(7)
    primary, secondary = _random_problem(rng, m1=9)
    a = rng.standard_normal(N)
    without = PrioritySolver(N).solve([primary, secondary]).qdot
    level = _level_with_inequality(primary.A, primary.lower, a, a @ without - 1.0)  # satisfied by 1
    res = PrioritySolver(N).solve([level, secondary])
    np.testing.assert_allclose(res.qdot, without, atol=1e-12)
    assert not res.active[0].any()


def test_inequality_activates_at_the_boundary_and_is_never_violated() -> None:
    rng = np.random.default_rng(8)
    for _ in range(30):
        primary, secondary = _random_problem(rng, m1=9)
        a = rng.standard_normal(N)
        free = PrioritySolver(N).solve([primary, secondary]).qdot
        bound = a @ free + rng.uniform(0.1, 2.0)  # the unconstrained solution violates it
        level = _level_with_inequality(primary.A, primary.lower, a, bound)
        res = PrioritySolver(N).solve([level, secondary])
        assert res.active[0][-1] and not res.active[0][:-1].any()
        assert a @ res.qdot == pytest.approx(bound, abs=1e-9)  # held at the bound, not beyond
        np.testing.assert_allclose(primary.A @ res.qdot, primary.lower, atol=1e-9)


def test_inequality_beats_equalities_of_its_level_when_they_conflict() -> None:
    # a 2-joint toy where the level's equality pulls joint 0 to 1 but y = q0 <= 0.3
    A = np.array([[1.0, 0.0]])
    level = Level.stack([Level.equality(A, [1.0]), Level.inequality(A, upper=[0.3])])
    res = PrioritySolver(2).solve([level])
    assert res.qdot[0] == pytest.approx(0.3, abs=1e-12)
    assert res.active[0].tolist() == [False, True]


def _boundary_run(hysteresis: float, seed: int = 9) -> tuple[int, float]:
    """Closed loop on y = q0 >= 0: approach, hover just beyond, leave. Returns (switches, min y)."""
    rng = np.random.default_rng(seed)
    n = 3
    solver = PrioritySolver(n, hysteresis=hysteresis)
    a = np.array([1.0, 0.0, 0.0])
    q = np.array([0.5, 0.2, -0.1])
    dt, kp = 0.01, 5.0
    was_active = False
    switches = 0
    y_min = np.inf
    for step in range(1500):
        target = -0.5 if step < 500 else (-1e-4 if step < 1000 else 0.5)
        y_meas = q[0] + rng.normal(0.0, 2e-5)  # a slightly noisy distance sensor
        level1 = Level.inequality(a[None, :], lower=[kp * (0.0 - y_meas)])
        posture = Level.equality(np.eye(n), 2.0 * (np.array([target, 0.0, 0.0]) - q))
        res = solver.solve([level1, posture])
        active = bool(res.active[0][0])
        switches += active != was_active
        was_active = active
        q = q + dt * res.qdot
        y_min = min(y_min, q[0])
    return switches, y_min


def test_no_chattering_at_the_boundary() -> None:
    switches, y_min = _boundary_run(hysteresis=1e-3)
    assert switches == 2  # activated once while approaching, released once when leaving
    assert y_min > -1e-3  # only the sensor noise (5 kp sigma) gets below the bound
    # the same run without hysteresis toggles while hovering: the test can tell the difference
    naive_switches, _ = _boundary_run(hysteresis=0.0)
    assert naive_switches > 10


def test_release_shortcut_gives_the_same_answers_as_re_solving() -> None:
    """Keeping an active row is decided from the stored factorisations (no re-solve); the
    answers must be those of testing every release by solving without the row."""
    rng = np.random.default_rng(15)
    shortcut_used = 0
    for _ in range(6):
        A1 = rng.standard_normal((8, N))
        G = rng.standard_normal((2, N))
        posture_w = rng.uniform(0.5, 2.0, N)
        fast = PrioritySolver(N)
        slow = PrioritySolver(N)
        slow._release_estimate = lambda *args: None  # always test by re-solving
        for k in range(60):
            b1 = np.sin(0.1 * k + np.arange(8))
            lower = 0.8 * np.sin(0.07 * k + np.array([0.0, 2.0]))  # bounds that come and go
            levels = [Level.stack([Level.equality(A1, b1), Level.inequality(G, lower=lower)]),
                      Level(np.eye(N), -np.ones(N), -np.ones(N), posture_w)]
            r_fast, r_slow = fast.solve(levels), slow.solve(levels)
            np.testing.assert_allclose(r_fast.qdot, r_slow.qdot, atol=1e-10)
            assert r_fast.active[0].tolist() == r_slow.active[0].tolist()
            shortcut_used += r_fast.active[0].any() and r_fast.iterations < r_slow.iterations
    assert shortcut_used > 20


# ---------------------------------------------------------------- singularities
def _planar_arm_jacobian(q1: float, q2: float, l1: float = 1.0, l2: float = 0.8) -> np.ndarray:
    s1, c1, s12, c12 = np.sin(q1), np.cos(q1), np.sin(q1 + q2), np.cos(q1 + q2)
    return np.array([[-l1 * s1 - l2 * s12, -l2 * s12], [l1 * c1 + l2 * c12, l2 * c12]])


def test_joint_speeds_stay_bounded_near_a_singularity() -> None:
    solver = PrioritySolver(2, eps=0.05, lambda_max=0.05)
    xdot = np.array([0.3, 0.1])  # towards the outside of the workspace: unreachable when stretched
    bound = np.linalg.norm(xdot) / min(solver.eps, 2 * solver.lambda_max) * 1.01
    undamped = []
    for q2 in [1e-1, 1e-2, 1e-3, 1e-5, 0.0]:
        J = _planar_arm_jacobian(0.3, q2)
        res = solver.solve([Level.equality(J, xdot)])
        assert np.all(np.isfinite(res.qdot))
        assert np.linalg.norm(res.qdot) < bound
        assert res.sigma_min[0] < 0.05 and res.damping[0] > 0.0
        if q2 > 0:
            undamped.append(np.linalg.norm(np.linalg.solve(J, xdot)))
    assert max(undamped) > 100 * bound  # the plain inverse would have exploded


def test_no_damping_away_from_singularities() -> None:
    solver = PrioritySolver(2)
    J = _planar_arm_jacobian(0.3, 1.2)
    xdot = np.array([0.3, 0.1])
    res = solver.solve([Level.equality(J, xdot)])
    np.testing.assert_allclose(res.qdot, np.linalg.solve(J, xdot), atol=1e-13)
    assert res.damping[0] == 0.0


def test_singular_robot_jacobian_from_the_cell_model() -> None:
    pin = pytest.importorskip("pinocchio")
    from itasc_core.description import cell

    model = pin.buildModelFromXML(cell.build_cell_urdf(cell.load_cell_config()))
    data = model.createData()
    frame = model.getFrameId("robot1_tool0")
    q = np.array(cell.nominal_posture(), dtype=float)
    wrist = model.joints[model.getJointId("robot1_joint_5")].idx_q
    solver = PrioritySolver(model.nv, eps=0.02, lambda_max=0.05)
    twist = np.array([0.05, 0.02, -0.03, 0.2, -0.1, 0.15])
    norms = []
    for q5 in [0.5, 1e-2, 1e-4, 0.0]:  # joint 5 = 0 aligns joints 4 and 6: the wrist singularity
        q[wrist] = q5
        J = pin.computeFrameJacobian(model, data, q, frame, pin.LOCAL_WORLD_ALIGNED)
        res = solver.solve([Level.equality(J, twist)])
        assert np.all(np.isfinite(res.qdot))
        norms.append(np.linalg.norm(res.qdot))
        if q5 == 0.5:
            np.testing.assert_allclose(J @ res.qdot, twist, atol=1e-10)
    assert max(norms) < np.linalg.norm(twist) / 0.02 * 1.01


def test_closed_loop_on_the_cell_keeps_the_inequality_and_the_limits() -> None:
    """Robot 1's flange goes to a point below a minimum height: the equality rows of the
    same level want it there, the inequality z >= z_min wins; the posture level uses the
    rest (robot 2 settles at its nominal posture); joint speeds stay within the limits."""
    pin = pytest.importorskip("pinocchio")
    from itasc_core.description import cell

    model = pin.buildModelFromXML(cell.build_cell_urdf(cell.load_cell_config()))
    data = model.createData()
    frame = model.getFrameId("robot1_tool0")
    q_nom = np.array(cell.nominal_posture(), dtype=float)
    q = q_nom + np.concatenate([np.zeros(6), 0.2 * np.ones(6)])  # robot 2 starts off its posture
    pin.framesForwardKinematics(model, data, q)
    p0 = data.oMf[frame].translation.copy()
    z_min = p0[2] - 0.1
    target = p0 + np.array([0.1, -0.05, -0.3])
    qdot_max = 0.5
    solver = PrioritySolver(model.nv, qdot_max=qdot_max)
    dt, kp = 0.01, 3.0
    z_low = np.inf
    saturated = 0
    for _ in range(500):
        pin.framesForwardKinematics(model, data, q)
        p = data.oMf[frame].translation
        J = pin.computeFrameJacobian(model, data, q, frame, pin.LOCAL_WORLD_ALIGNED)[:3]
        primary = Level.stack([Level.equality(J, kp * (target - p)),
                               Level.inequality(J[2:3], lower=[kp * (z_min - p[2])])])
        posture = Level.equality(np.eye(model.nv), 2.0 * (q_nom - q))
        res = solver.solve([primary, posture])
        assert np.all(np.abs(res.qdot) <= qdot_max + 1e-9)
        saturated += res.saturated.any()
        q = q + dt * res.qdot
        z_low = min(z_low, p[2])
    pin.framesForwardKinematics(model, data, q)
    p = data.oMf[frame].translation
    assert z_low > z_min - 1e-3  # first-order integration only: a millimetre at most
    np.testing.assert_allclose(p[:2], target[:2], atol=1e-3)
    assert p[2] == pytest.approx(z_min, abs=1e-3)
    assert res.active[0][3]
    assert saturated > 5  # the limits did bite on the way
    np.testing.assert_allclose(q[6:], q_nom[6:], atol=1e-3)


# ---------------------------------------------------------------- joint velocity limits
def test_joints_without_limits_next_to_limited_ones() -> None:
    rng = np.random.default_rng(14)
    limits = np.full(N, np.inf)
    limits[:6] = 0.2  # only robot 1 is limited
    A1 = rng.standard_normal((6, N))
    b1 = A1 @ np.concatenate([rng.uniform(-0.15, 0.15, 6), rng.uniform(-2.0, 2.0, 6)])
    res = PrioritySolver(N, qdot_max=limits).solve([Level.equality(A1, b1),
                                                   Level.equality(np.eye(N), 3.0 * np.ones(N))])
    assert np.all(np.abs(res.qdot[:6]) <= 0.2 + 1e-12) and res.saturated[:6].any()
    np.testing.assert_allclose(A1 @ res.qdot, b1, atol=1e-9)


def _feasible_scaled(A: np.ndarray, b: np.ndarray, s: float, lim: float) -> bool:
    lp = linprog(np.zeros(A.shape[1]), A_eq=A, b_eq=s * b, bounds=[(-lim, lim)] * A.shape[1],
                 method="highs")
    return lp.status == 0


def test_joint_limits_respected_with_primaries_preserved_when_feasible() -> None:
    rng = np.random.default_rng(10)
    lim = 1.0
    solver = PrioritySolver(N, qdot_max=lim)
    checked = cut = 0
    for _ in range(40):
        A1 = rng.standard_normal((6, N))
        b1 = A1 @ rng.uniform(-0.9 * lim, 0.9 * lim, N)  # a solution inside the box exists
        secondary = Level.equality(np.eye(N), rng.standard_normal(N) * 3.0)  # pushes out of the box
        res = solver.solve([Level.equality(A1, b1), secondary])
        assert np.all(np.abs(res.qdot) <= lim + 1e-9)
        np.testing.assert_allclose(A1 @ res.qdot, b1, atol=1e-8)
        assert res.feasible and res.scale == 1.0
        cut += res.level_scale[1] < 1.0  # the posture had to give way to keep the primaries exact
        unlimited = PrioritySolver(N).solve([Level.equality(A1, b1), secondary]).qdot
        if np.abs(unlimited).max() > lim:
            checked += 1
            assert res.saturated.any()
            clipped = np.clip(unlimited, -lim, lim)  # what a plain clip would have done
            assert np.abs(A1 @ clipped - b1).max() > 1e-3
    assert checked > 20 and cut > 0


def test_a_box_that_excludes_rest_brakes_what_it_cannot_fit() -> None:
    """An acceleration box around a moving joint excludes rest: beyond the box, the joint the top
    level leaves free is held at the edge towards rest, not towards the lower level's demand. That
    is the reserve a velocity-resolved law keeps for the top level (docs/solver.md has what
    starting from the demand did to experiment 1); inside the box the demand is met exactly."""
    solver = PrioritySolver(2, qdot_min=np.array([0.9, -1.0]), qdot_max=np.array([1.1, 1.0]))
    top = Level.equality(np.array([[1.0, 1.0]]), np.array([0.5]))
    for demand, joint0 in ((1.05, 1.05), (1.5, 0.9)):  # level 1 asks joint 0 for `demand` rad/s
        res = solver.solve([top, Level.equality(np.array([[1.0, 0.0]]), np.array([demand]))])
        np.testing.assert_allclose(res.qdot.sum(), 0.5, atol=1e-12)  # the top level met either way
        np.testing.assert_allclose(res.qdot[0], joint0, atol=1e-9)
        assert res.feasible and res.saturated[0] == (demand > 1.1)


def test_primaries_met_whenever_the_box_allows_them() -> None:
    """Three levels with inequalities under tight limits: whenever a linear program finds the
    top level feasible within the box, the solver meets it exactly (greedy saturation alone
    misses about 1 % of these; the exact saturation set then comes from a QP)."""
    rng = np.random.default_rng(7)
    feasible = 0
    for _ in range(160):
        lim = rng.uniform(0.3, 1.5)
        m1 = rng.integers(2, 9)
        A1 = rng.standard_normal((m1, N))
        b1 = A1 @ rng.uniform(-0.8 * lim, 0.8 * lim, N)
        G1, l1 = rng.standard_normal((1, N)), rng.uniform(-1, 0.5, 1)
        m2 = rng.integers(1, 5)
        A2, b2 = rng.standard_normal((m2, N)), rng.standard_normal(m2)
        G2, l2 = rng.standard_normal((1, N)), rng.uniform(-1, 1, 1)
        levels = [Level.stack([Level.equality(A1, b1), Level.inequality(G1, lower=l1)]),
                  Level.stack([Level.equality(A2, b2), Level.inequality(G2, upper=l2)]),
                  Level.equality(np.eye(N), rng.standard_normal(N) * 2)]
        res = PrioritySolver(N, qdot_max=lim).solve(levels)
        assert np.all(np.abs(res.qdot) <= lim + 1e-9)
        lp = linprog(np.zeros(N), A_ub=-G1, b_ub=-l1, A_eq=A1, b_eq=b1, bounds=[(-lim, lim)] * N, method="highs")
        if lp.status == 0:
            feasible += 1
            np.testing.assert_allclose(A1 @ res.qdot, b1, atol=1e-7)
            assert G1 @ res.qdot >= l1 - 1e-7
            assert res.feasible
    assert feasible > 100


def test_infeasible_primary_is_scaled_and_reported() -> None:
    rng = np.random.default_rng(11)
    lim = 0.5
    scaled = 0
    for _ in range(5):
        A1 = rng.standard_normal((8, N))
        b1 = A1 @ rng.uniform(-3 * lim, 3 * lim, N)
        if _feasible_scaled(A1, b1, 1.0, lim):
            continue
        scaled += 1
        res = PrioritySolver(N, qdot_max=lim).solve([Level.equality(A1, b1)])
        assert not res.feasible and 0.0 < res.scale < 1.0
        assert np.all(np.abs(res.qdot) <= lim + 1e-9)
        np.testing.assert_allclose(A1 @ res.qdot, res.scale * b1, atol=1e-7)  # direction kept
        assert _feasible_scaled(A1, b1, res.scale, lim)
        assert not _feasible_scaled(A1, b1, res.scale + 0.01, lim)  # and the scale is (nearly) the largest
    assert scaled >= 3


# ---------------------------------------------------------------- backend, bad input
def test_daqp_backend_agrees_on_feasible_problems() -> None:
    pytest.importorskip("daqp")
    rng = np.random.default_rng(12)
    compared = 0
    for _ in range(15):
        primary, secondary = _random_problem(rng, m1=9)
        a = rng.standard_normal(N)
        A1 = primary.A
        b1 = A1 @ rng.uniform(-0.5, 0.5, N)
        level = _level_with_inequality(A1, b1, a, rng.uniform(-1.0, 1.0))
        secondary = Level.equality(np.eye(N), rng.standard_normal(N))
        wq = rng.uniform(0.5, 2.0, N)
        ours = PrioritySolver(N, joint_weights=wq, qdot_max=1.0).solve([level, secondary])
        theirs = PrioritySolver(N, joint_weights=wq, qdot_max=1.0, backend="daqp").solve([level, secondary])
        if not ours.feasible:
            continue
        assert theirs.backend == "daqp"
        np.testing.assert_allclose(ours.qdot, theirs.qdot, atol=1e-4)
        assert ours.active[0].tolist() == theirs.active[0].tolist()
        compared += ours.saturated.any() or ours.active[0].any()
    assert compared >= 5


def test_daqp_backend_keeps_the_row_weights() -> None:
    pytest.importorskip("daqp")
    A = np.zeros((2, N))
    A[:, 4] = 1.0
    level = Level(A, np.array([1.0, 0.0]), np.array([1.0, 0.0]), np.array([1.0, 9.0]))
    qdot = PrioritySolver(N, backend="daqp").solve([level]).qdot
    assert qdot[4] == pytest.approx(0.1, abs=1e-5)  # DAQP alone would normalise the rows: 0.5


def test_nan_rows_are_dropped_and_reported_shapes_are_checked() -> None:
    rng = np.random.default_rng(13)
    primary, secondary = _random_problem(rng, m1=5)
    A = primary.A.copy()
    A[2, 3] = np.nan
    lower = primary.lower.copy()
    lower[4] = np.nan
    res = PrioritySolver(N).solve([Level(A, lower, lower.copy(), np.ones(5)), secondary])
    assert np.all(np.isfinite(res.qdot))
    assert res.dropped[0].tolist() == [False, False, True, False, True]
    keep = [0, 1, 3]
    np.testing.assert_allclose(primary.A[keep] @ res.qdot, primary.lower[keep], atol=1e-10)
    with pytest.raises(ValueError, match="A must be"):
        PrioritySolver(N).solve([Level.equality(np.ones((2, N - 1)), np.zeros(2))])
    with pytest.raises(ValueError, match="entries"):
        PrioritySolver(N).solve([Level(np.ones((2, N)), np.zeros(3), np.zeros(2), np.ones(2))])
