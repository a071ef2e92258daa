"""Loops of the paper's task: J_q, J_f, J_u, A and B against finite differences of the loop closure.

Every loop at random configurations near the nominal working pose (random
joints, random uncertainty coordinates, a person in front of the cell);
relative error <= 1e-6 (docs/method.md, loop closure).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from itasc_core.description import cell
from itasc_core.model.chains import invert
from itasc_core.tasks import contour_following as cf

H = 1e-6
TOL = 1e-6


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-12))


def _closure(lm, chi_u):
    lm.evaluate(chi_u)
    return lm.T_path @ invert(lm.T_o2)


def _twist_fd(f, x: np.ndarray, h: float = H) -> np.ndarray:
    """Columns d/dx_i of a pose-valued f as spatial twists (central differences)."""
    cols = []
    for i in range(x.size):
        xp, xm = x.copy(), x.copy()
        xp[i] += h
        xm[i] -= h
        Mp, Mm = f(xp), f(xm)
        cols.append((pin.log6(Mp).vector - pin.log6(Mm).vector) / (2 * h))
    return np.array(cols).T


def _configurations(n: int, seed: int):
    rng = np.random.default_rng(seed)
    q0 = cell.nominal_posture()
    for _ in range(n):
        q = q0 + rng.normal(0.0, 0.05, q0.size)
        chi_u = np.array([rng.normal(0, 0.002), rng.normal(0, 0.05), rng.uniform(0.0, 2.0),
                          rng.uniform(-3.0, -1.5), rng.normal(0, 0.002), rng.normal(0, 0.02),
                          rng.normal(0, 0.02)])
        yield q, chi_u


@pytest.fixture(scope="module")
def task():
    return cf.build()


@pytest.mark.parametrize("loop", ["a", "b", "c", "d"])
def test_loop_jacobians_match_finite_differences(task, loop):
    lm = task.loop_model(loop)
    for q, chi_u in _configurations(5, seed=ord(loop)):
        task.initialise(q, chi_u)
        chi_f = lm.chi_f.copy()
        lm.evaluate(chi_u)
        J_q, J_f, J_u = lm.J_q.copy(), lm.J_f.copy(), lm.J_u.copy()

        def at_q(qq, chi_u=chi_u):
            task.scene.update(qq)
            return _closure(lm, chi_u)

        fd_q = _twist_fd(at_q, q)
        task.scene.update(q)
        fd_f = _twist_fd(lambda x, chi_u=chi_u: _closure_f(lm, x, chi_u), chi_f)
        lm.chi_f[:] = chi_f
        fd_u = _twist_fd(lambda u: _closure(lm, u), chi_u)
        assert _rel(J_q, fd_q) <= TOL, f"J_q of loop {loop}"
        assert _rel(J_f, fd_f) <= TOL, f"J_f of loop {loop}"
        used = lm.uncertainty_indices
        assert _rel(J_u[:, used], fd_u[:, used]) <= TOL, f"J_u of loop {loop}"
        # coordinates the loop does not contain have zero columns, analytic and numeric
        unused = [j for j in range(task.nu) if j not in used]
        assert np.abs(J_u[:, unused]).max(initial=0.0) == 0.0
        assert np.abs(fd_u[:, unused]).max(initial=0.0) < 1e-8
        assert np.linalg.cond(J_f) < 1e3


def _closure_f(lm, x, chi_u):
    lm.chi_f[:] = x
    return _closure(lm, chi_u)


def _outputs_closed(task, q, chi_u):
    """y with every loop closed by the full Newton solve, starting from the present chi_f."""
    task.scene.update(q)
    for i, lm in enumerate(task.models):
        task.chi_f[6 * i:6 * i + 6] = lm.close(chi_u, chi_f0=lm.chi_f.copy(), tol=1e-14)
    return task.C_q @ q + task.C_f @ task.chi_f + task.c


def test_A_and_B_match_finite_differences_of_the_closed_loops(task):
    for q, chi_u in _configurations(3, seed=7):
        task.initialise(q, chi_u)
        A, B = task.A.copy(), task.B.copy()
        start = [lm.chi_f.copy() for lm in task.models]

        def y_of(qq, uu, start=start):
            for lm, c0 in zip(task.models, start, strict=True):
                lm.chi_f[:] = c0
            return _outputs_closed(task, qq, uu)

        fd_A = np.array([(y_of(q + H * e, chi_u) - y_of(q - H * e, chi_u)) / (2 * H)
                         for e in np.eye(q.size)]).T
        fd_B = np.array([(y_of(q, chi_u + H * e) - y_of(q, chi_u - H * e)) / (2 * H)
                         for e in np.eye(chi_u.size)]).T
        assert _rel(A, fd_A) <= TOL
        assert _rel(B, fd_B) <= TOL
        # loop c: the plane uncertainty enters and leaves (o1c = o1a), so it cannot move the camera outputs
        rows = [task.output_index[n] for n in ("y8", "y9", "y10")]
        cols = [task.uncertainty.index(n) for n in cf.PLANE]
        assert np.abs(B[np.ix_(rows, cols)]).max() < 1e-12


def test_drift_correction_keeps_loops_closed_along_a_motion(task):
    rng = np.random.default_rng(11)
    q, chi_u = next(_configurations(1, seed=3))
    task.initialise(q, chi_u)
    for _ in range(50):
        q = q + rng.normal(0, 0.002, q.size)
        chi_u = chi_u + rng.normal(0, 1e-4, chi_u.size)
        task.update(q, chi_u)
    for lm in task.models:
        lm.evaluate(chi_u)
        assert np.linalg.norm(lm.closure_error) < 1e-9


def test_pinocchio_evaluation_equals_the_python_chains(task):
    """The running code evaluates all loops as Pinocchio joints; the chains give the same model."""
    task.contour.set_curvature(4.0)
    try:
        for q, chi_u in _configurations(3, seed=21):
            task.initialise(q, chi_u)
            task.loop_model("a").chi_f[0] = 0.03  # along the arc, away from the stored contour pose
            for lm in task.models:
                lm.evaluate(chi_u)
                fast = [a.copy() for a in (lm.J_q, lm.J_f, lm.J_u, lm.closure_error, lm.T_path, lm.T_o2)]
                engine, lm.engine = lm.engine, None
                try:
                    lm.evaluate(chi_u)
                    slow = (lm.J_q, lm.J_f, lm.J_u, lm.closure_error, lm.T_path, lm.T_o2)
                    for a, b in zip(fast, slow, strict=True):
                        np.testing.assert_allclose(a, b, atol=1e-12)
                finally:
                    lm.engine = engine
    finally:
        task.contour.set_curvature(0.0)


def test_a_jump_of_the_closest_person_is_followed_by_a_full_closure(task):
    q, chi_u = next(_configurations(1, seed=5))
    chi_u[2:4] = [1.8, -2.0]
    task.initialise(q, chi_u)
    before = task.output("y7")
    chi_u = chi_u.copy()
    chi_u[2:4] = [0.2, -1.2]  # the tracker now reports another person, 1.7 m away from the first
    task.update(q, chi_u)
    for lm in task.models:
        lm.evaluate(chi_u)
        assert np.linalg.norm(lm.closure_error) < 1e-9
    wp = task.scene.pose("workpiece")[:3, 3]
    assert task.output("y7") == pytest.approx(np.hypot(0.2 - wp[0], -1.2 - wp[1]), abs=1e-3)
    assert task.output("y7") != pytest.approx(before, abs=0.1)
