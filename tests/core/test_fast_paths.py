"""The control step's shortcuts compute what the plain computations compute.

Each shortcut is compared with a reference written out here or with the
unshortened code path: the solver's per-pattern cache against a solver that
sees every problem for the first time, the block-diagonal LU of the loops'
``J_f`` against each loop's own solve, the measurement model's prepared
subsets against :meth:`MeasurementModel.h` / :meth:`MeasurementModel.H_u`,
the scene's deferred kinematics against Pinocchio called directly, and the
solver's compiled common case (control/fast_path.py) against its general path
and against the strict hierarchy written out with pseudo-inverses.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pinocchio as pin
import pytest

from itasc_core.control.solver import Level, PrioritySolver
from itasc_core.description import cell
from itasc_core.estimation.measurements import MeasurementModel
from itasc_core.tasks import contour_following as cf

N = 12


def _levels(rng: np.random.Generator, k: int) -> list[Level]:
    """A primary level whose row kinds, weights and validity change from call to call, and a posture."""
    A1 = rng.standard_normal((8, N))
    b1 = rng.standard_normal(8) * 0.2
    lower, upper = b1.copy(), b1.copy()
    kind = k % 5
    if kind == 1:  # one >= row
        upper[3] = np.inf
    elif kind == 2:  # a >= and a <= row
        upper[3] = np.inf
        lower[5] = -np.inf
    elif kind == 3:  # a NaN bound: the row is dropped
        lower[2] = upper[2] = np.nan
    elif kind == 4:  # a row switched off
        pass
    weights = np.ones(8)
    if kind == 4:
        weights[6] = 0.0
    if k % 3 == 0:
        weights[0] = 4.0
    posture = Level.equality(np.eye(N), rng.standard_normal(N) * 0.1, weights=np.full(N, 0.5 if k % 2 else 1.0))
    return [Level(A1, lower, upper, weights), posture]


def _same(a, b) -> None:
    np.testing.assert_allclose(a.qdot, b.qdot, rtol=0.0, atol=1e-12)
    assert [m.tolist() for m in a.active] == [m.tolist() for m in b.active]
    assert [m.tolist() for m in a.dropped] == [m.tolist() for m in b.dropped]
    assert a.saturated.tolist() == b.saturated.tolist()
    assert a.scale == pytest.approx(b.scale, abs=1e-12)
    np.testing.assert_allclose(a.residual, b.residual, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(a.sigma_min, b.sigma_min, rtol=1e-12)


@pytest.mark.parametrize("joint_weights", [None, np.linspace(0.5, 2.0, N)])
def test_the_pattern_cache_never_changes_a_solution(joint_weights) -> None:
    """One solver reused over changing row patterns (its cache warm) against a fresh solver per problem."""
    rng = np.random.default_rng(11)
    reused = PrioritySolver(N, joint_weights=joint_weights, qdot_max=0.4)
    for k in range(60):
        levels = _levels(rng, k)
        fresh = PrioritySolver(N, joint_weights=joint_weights, qdot_max=0.4)
        # the reused solver keeps its active set from the call before; the fresh one starts from
        # the same active set, so that only the cache differs
        fresh._signature, fresh._states = reused._signature, [s.copy() for s in reused._states]
        _same(reused.solve(levels), fresh.solve(levels))
    assert len(reused._patterns) > 3  # the patterns above were cached, not rebuilt


def test_block_diagonal_solve_equals_each_loops_own_solve() -> None:
    task = cf.build()
    q = cell.nominal_posture()
    chi_u = np.zeros(task.nu)
    chi_u[2:4] = (1.2, -1.5)
    task.initialise(q, chi_u)
    rng = np.random.default_rng(2)
    for _ in range(5):
        q = q + rng.normal(0.0, 2e-3, q.shape)
        task.update(q, chi_u)
        for i, lm in enumerate(task.models):
            rhs = np.hstack((lm.J_q, lm.J_u))
            ref = -np.linalg.solve(lm.J_f, rhs)
            np.testing.assert_allclose(task.dchi_f_dq[6 * i:6 * i + 6], ref[:, :task.scene.n], rtol=1e-10,
                                       atol=1e-12 * np.abs(ref).max())
            np.testing.assert_allclose(task.dchi_f_du[6 * i:6 * i + 6], ref[:, task.scene.n:], rtol=1e-10,
                                       atol=1e-12 * np.abs(ref).max())


def test_prepared_measurement_subsets_equal_h_and_H_u() -> None:
    task = cf.build()
    chi_u = np.array([0.001, 0.02, 1.2, -1.5, 0.002, 0.01, -0.01])
    task.initialise(cell.nominal_posture(), chi_u)
    mm = MeasurementModel(task)
    names = [m.name for m in task.measurements]
    for r in (1, 2, 3):
        for combo in itertools.combinations(range(len(names)), r):
            h, H = mm.predict(combo)
            rows = np.array(combo)
            np.testing.assert_array_equal(h, mm.h(rows))
            np.testing.assert_array_equal(H, mm.H_u(rows))


def test_deferred_scene_kinematics_equal_pinocchio() -> None:
    task = cf.build()
    scene = task.scene
    rng = np.random.default_rng(4)
    for _ in range(3):
        q = cell.nominal_posture() + rng.normal(0.0, 0.1, scene.n)
        scene.update(q)
        data = scene.model.createData()
        qp = pin.neutral(scene.model)
        qp[scene._q_idx] = q
        pin.computeJointJacobians(scene.model, data, qp)
        pin.updateFramePlacements(scene.model, data)
        for frame in ("probe", "workpiece", "camera1_optical_frame"):
            fid = scene.frame_id(frame)
            np.testing.assert_array_equal(scene.pose(frame), data.oMf[fid].homogeneous)
            J = pin.getFrameJacobian(scene.model, data, fid, pin.ReferenceFrame.WORLD)[:, scene._v_idx]
            np.testing.assert_array_equal(scene.jacobian(frame), J)


def test_prediction_with_kept_process_noise_equals_F_P_F_T_plus_Q() -> None:
    """F, F^T and Q kept for the last dt (two products and a symmetrisation) against F P F^T + Q formed
    for each dt (repeated, changed and repeated again); P stays exactly symmetric."""
    from itasc_core.estimation.ekf import UncertaintyEKF

    rng = np.random.default_rng(11)
    nu = 7
    ekf = UncertaintyEKF([f"c{i}" for i in range(nu)], rng.uniform(0.01, 1.0, nu), P0_pos=0.3, P0_vel=0.2)
    L = rng.standard_normal((2 * nu, 2 * nu))
    ekf.P[:] = L @ L.T
    ekf.x[:] = rng.standard_normal(2 * nu)
    for dt in (0.004, 0.004, 0.01, 0.004, 0.004):
        F = np.eye(2 * nu)
        F[:nu, nu:] = dt * np.eye(nu)
        P_ref = F @ ekf.P @ F.T + ekf.process_noise(dt)
        x_ref = F @ ekf.x
        ekf.predict(dt)
        np.testing.assert_allclose(ekf.P, P_ref, rtol=0.0, atol=1e-13 * np.abs(P_ref).max())
        np.testing.assert_allclose(ekf.x, x_ref, rtol=0.0, atol=1e-14)
        np.testing.assert_array_equal(ekf.P, ekf.P.T)


def test_angle_rows_wrapped_on_scalars_equal_numpy_remainder() -> None:
    """The innovation of an angle row wrapped with Python floats, as numpy's remainder wraps it."""
    from itasc_core.estimation.ekf import UncertaintyEKF

    values = [0.0, np.pi, -np.pi, 3 * np.pi, -3 * np.pi, 7.5, -7.5, 1e-17, -1e-17, np.nextafter(np.pi, 0.0)]
    for v in values:
        for m in (1, 2, 9):  # scalar path, a few rows on floats, many rows through numpy
            ekf = UncertaintyEKF(list("ab"), accel_noise=0.1, P0_pos=1.0, P0_vel=1.0)
            H = np.zeros((m, 2))
            H[:, 0] = 1.0
            z = np.full(m, v)
            ang = np.ones(m, dtype=bool)
            assert ekf.update(z, np.zeros(m), H, np.full(m, 1e6), gate=1.0, angular=ang)
            np.testing.assert_array_equal(ekf.y, (z + np.pi) % (2.0 * np.pi) - np.pi)


def _plain_levels(task, t: float, chidot_u: np.ndarray) -> list[tuple]:
    """Each level written out constraint by constraint: (A rows, lower, upper, weights)."""
    out = []
    Bu = task.B @ chidot_u
    for lv in sorted({c.level for c in task.constraints}):
        rows, lo, hi, w = [], [], [], []
        for c in task.constraints:
            if c.level != lv:
                continue
            i = task.output_index[c.output]
            y_d, yd_d = c.reference(t)
            fb = 0.0 if c.kind == "vel" else c.gain * (y_d - task.y[i])
            if c.max_feedback is not None:
                fb = min(max(fb, -c.max_feedback), c.max_feedback)
            if c.deceleration is not None:  # the velocity damper: y7 in the config
                gap = task.y[i] - y_d if c.kind == "ge" else y_d - task.y[i]
                limit = math.sqrt(2.0 * c.deceleration * max(gap, 0.0))
                fb = max(fb, -limit) if c.kind == "ge" else min(fb, limit)
            rhs = yd_d + fb - Bu[i]
            if c.max_rate is not None and c.kind not in ("ge", "le"):
                rhs = min(max(rhs, -c.max_rate), c.max_rate)
            rows.append(task.A[i])
            lo.append(-np.inf if c.kind == "le" else rhs)
            hi.append(np.inf if c.kind == "ge" else rhs)
            w.append(c.weight)
        out.append((np.array(rows), np.array(lo), np.array(hi), np.array(w)))
    return out


def test_levels_in_one_pass_equal_each_constraint_written_out() -> None:
    """All levels' right-hand sides computed at once (views per level) against each constraint's own
    arithmetic, also after weights, gains, desired values and a level change at run time."""
    from itasc_core.model.task import Task

    task = cf.build()
    ctl = cf.make_controller(task, phase=cf.CONTOUR)
    q = cell.nominal_posture()
    ctl.step(0.0, q, [])
    rng = np.random.default_rng(3)
    changes = [lambda: None, lambda: task.set_weight("y8", 0.0), lambda: task.set_gain("y1", 3.0),
               lambda: task.set_desired("y5", 0.02), lambda: task.set_level("y9", 2),
               lambda: task.set_desired("y2", lambda t: (0.01 * t, 0.01))]
    for k, change in enumerate(changes):
        change()
        t = 0.1 * (k + 1)
        ctl.step(t, q + rng.normal(0.0, 1e-3, q.shape), [])
        chidot = rng.normal(0.0, 0.1, task.nu)
        got = Task.levels(task, t, chidot)
        ref = _plain_levels(task, t, chidot)
        assert len(got) == len(ref)
        for lv, (A, lo, hi, w) in zip(got, ref, strict=True):
            np.testing.assert_allclose(lv.A, A, rtol=0.0, atol=0.0)
            np.testing.assert_allclose(lv.lower, lo, rtol=0.0, atol=1e-15)
            np.testing.assert_allclose(lv.upper, hi, rtol=0.0, atol=1e-15)
            np.testing.assert_array_equal(lv.weights, w)
            assert not np.shares_memory(lv.A, task.A)
    # a fast person: camera pointing's rows at their max_rate (the config's), the same as written out
    chidot = np.zeros(task.nu)
    chidot[task.uncertainty.index("x_p")] = 5.0  # m/s: a person running past
    got, ref = Task.levels(task, 1.0, chidot), _plain_levels(task, 1.0, chidot)
    lv = task._where["y8"][0]
    np.testing.assert_allclose(got[lv].lower, ref[lv][1], rtol=0.0, atol=1e-15)
    bound = task.constraint("y8").max_rate
    assert bound is not None and abs(got[lv].lower[task._where["y8"][1]]) == bound


def test_closure_errors_from_kept_frame_references_equal_fresh_lookups() -> None:
    """The engine keeps references into Pinocchio's data.oMf: after new joint positions (and a new data)
    its closure errors are log6(T1 T2^-1) of the frames looked up afresh."""
    task = cf.build()
    ctl = cf.make_controller(task, phase=cf.CONTOUR)
    q = cell.nominal_posture()
    rng = np.random.default_rng(5)
    eng = task.engine
    n, nu = task.scene.n, task.nu
    for k in range(4):
        if k == 2:
            eng.data = eng.model.createData()  # a new data: the references follow it
        ctl.step(0.004 * k, q + rng.normal(0.0, 0.02, q.shape), [])
        eng.evaluate(task.chi_f, task.chi_u)
        for i, (e1, e2) in enumerate(eng._ends):
            ref = pin.log6(eng.data.oMf[e1] * eng.data.oMf[e2].inverse()).vector
            np.testing.assert_array_equal(task._buf[i, :, n + nu], ref)


def test_external_estimate_with_both_blocks_equals_position_then_velocity() -> None:
    """set_external with position and velocity covariances (both blocks decoupled at once, names found
    in the prepared blocks) equals setting the position and then the velocity, by index."""
    from itasc_core.estimation.ekf import UncertaintyEKF

    rng = np.random.default_rng(8)
    names = [f"c{i}" for i in range(7)]
    one = UncertaintyEKF(names, 0.1, P0_pos=0.5, P0_vel=0.2)
    two = UncertaintyEKF(names, 0.1, P0_pos=0.5, P0_vel=0.2)
    L = rng.standard_normal((14, 14))
    for f in (one, two):
        f.P[:] = L @ L.T
        f.x[:] = rng.standard_normal(14) if f is one else one.x
    for k in range(3):
        v, vel = rng.standard_normal(2), rng.standard_normal(2)
        cp, cv = np.diag(rng.uniform(0.1, 1.0, 2)), np.diag(rng.uniform(0.1, 1.0, 2))
        one.set_external(["c2", "c3"], v, vel, cp, None if k == 1 else cv)
        two.set_external([2, 3], v, None, cp)
        two.set_external(np.array([2, 3]), v, vel, None, None if k == 1 else cv)
        np.testing.assert_array_equal(one.x, two.x)
        np.testing.assert_array_equal(one.P, two.P)


def _common_case_levels(rng: np.random.Generator, k: int) -> list[Level]:
    """Problems around the compiled common case: plain, weighted, damped, rank-deficient, with an
    inequality row inactive or violated, joint limits met or not, one, two or three levels."""
    m1 = 9 if k % 4 else 12
    A1 = rng.standard_normal((m1, N))
    kind = k % 6
    if kind == 1:  # nearly dependent rows: a damped stage (eq. (22))
        A1[1] = A1[0] + 1e-4 * rng.standard_normal(N)
    elif kind == 2:  # exactly dependent rows: rank below the row count
        A1[2] = 2.0 * A1[0]
    b1 = rng.standard_normal(m1) * 0.2
    lower, upper = b1.copy(), b1.copy()
    if kind == 3:  # a minimum distance row, far from its bound (inactive) or beyond it (violated)
        lower[6] = -5.0 if k % 12 == 3 else 5.0
        upper[6] = np.inf
    weights = np.ones(m1)
    if kind == 4:
        weights[0] = 4.0
    levels = [Level(A1, lower, upper, weights)]
    if k % 7 != 0:
        levels.append(Level.equality(np.eye(N), rng.standard_normal(N) * (2.0 if k % 5 == 0 else 0.1),
                                     weights=np.full(N, 0.5 if k % 2 else 1.0)))
    if k % 11 == 0:
        levels.append(Level.equality(np.eye(N)[:2], np.zeros(2)))
    return levels


@pytest.mark.parametrize("joint_weights", [None, np.linspace(0.5, 2.0, N)])
def test_compiled_common_path_equals_the_general_solver(joint_weights, monkeypatch) -> None:
    """The compiled common case (control/fast_path.py) against the general path on the same problems;
    the cases it declines (violated rows, joint limits, three levels) fall back to that path."""
    from itasc_core.control import fast_path

    if not fast_path.AVAILABLE:
        pytest.skip("numba not installed: every solve takes the general path")
    rng = np.random.default_rng(5)
    problems = [_common_case_levels(rng, k) for k in range(120)]
    compiled = PrioritySolver(N, joint_weights=joint_weights, qdot_max=0.6)
    results = [compiled.solve(lv) for lv in problems]
    taken = 0
    for lv in problems:
        two = len(lv) == 2
        b = lv[-1]
        ok, _, _ = fast_path.solve_common(lv[0].A, lv[0].lower, lv[0].upper, lv[0].weights, b.A, b.lower,
                                          b.upper, b.weights, two, compiled._wq_isqrt, compiled._unit_wq,
                                          compiled.qdot_min * compiled._wq_sqrt,
                                          compiled.qdot_max * compiled._wq_sqrt, True, compiled.eps,
                                          compiled.lambda_max, compiled.rank_tol)
        taken += bool(ok) and len(lv) <= 2
    monkeypatch.setattr(fast_path, "AVAILABLE", False)
    general = PrioritySolver(N, joint_weights=joint_weights, qdot_max=0.6)
    for lv, res in zip(problems, results, strict=True):
        ref = general.solve(lv)
        _same(res, ref)
        np.testing.assert_allclose(res.damping, ref.damping, rtol=1e-12, atol=0.0)
        assert res.level_scale == ref.level_scale and res.feasible == ref.feasible
    # both kinds occur: the comparison covers the compiled path and its refusals
    assert 40 < taken < len(problems)
    assert any(max(r.damping) > 0.0 for r in results)


def test_compiled_common_path_without_a_box_and_against_plain_pseudo_inverses() -> None:
    """Two equality levels away from singularities, no joint limits: the strict hierarchy written
    out with numpy's pseudo-inverse (eq. (21): the second level in the first's null space)."""
    rng = np.random.default_rng(8)
    solver = PrioritySolver(N)
    for _ in range(20):
        A1, b1 = rng.standard_normal((9, N)), rng.standard_normal(9)
        A2, b2 = rng.standard_normal((12, N)), rng.standard_normal(12)
        res = solver.solve([Level.equality(A1, b1), Level.equality(A2, b2)])
        P1 = np.linalg.pinv(A1)
        u1 = P1 @ b1
        N1 = np.eye(N) - P1 @ A1
        u = u1 + np.linalg.pinv(A2 @ N1, rcond=1e-10) @ (b2 - A2 @ u1)
        np.testing.assert_allclose(res.qdot, u, atol=1e-9)
        np.testing.assert_allclose(res.residual[0], 0.0, atol=1e-9)
        assert res.damping == [0.0, 0.0] and res.iterations == 1
