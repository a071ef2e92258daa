"""The EKF on the uncertainty coordinates (itasc_core.estimation.ekf)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from filterpy.common import Q_discrete_white_noise
from scipy.stats import chi2

from itasc_core.estimation import UncertaintyEKF
from itasc_core.estimation.ekf import _gate_threshold


def _cv_truth_step(x: np.ndarray, dt: float, sigma_a: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One step of the constant velocity model with discrete white-noise acceleration."""
    nu = sigma_a.shape[0]
    a = rng.normal(0.0, sigma_a)
    out = x.copy()
    out[:nu] += dt * x[nu:] + 0.5 * dt * dt * a
    out[nu:] += dt * a
    return out


def test_prediction_matches_filterpy_process_model() -> None:
    sigma = np.array([0.5, 2.0, 0.1])
    ekf = UncertaintyEKF(["a", "b", "c"], sigma, P0_pos=[0.3, 0.2, 0.1], P0_vel=0.05)
    rng = np.random.default_rng(0)
    L = rng.standard_normal((6, 6))
    ekf.P[:] = L @ L.T
    ekf.x[:] = rng.standard_normal(6)
    P0, x0 = ekf.P.copy(), ekf.x.copy()
    dt = 0.037
    ekf.predict(dt)
    F = np.eye(6)
    F[:3, 3:] = dt * np.eye(3)
    D = np.diag(np.concatenate([sigma, sigma]))
    Q = D @ Q_discrete_white_noise(2, dt=dt, var=1.0, block_size=3, order_by_dim=False) @ D
    np.testing.assert_allclose(ekf.process_noise(dt), Q, atol=1e-15)
    np.testing.assert_allclose(ekf.x, F @ x0, atol=1e-14)
    np.testing.assert_allclose(ekf.P, F @ P0 @ F.T + Q, atol=1e-13)


def test_converges_to_a_constant_true_chi_u() -> None:
    rng = np.random.default_rng(1)
    truth = np.array([0.02, -0.05])
    ekf = UncertaintyEKF(["y_u", "theta_u"], accel_noise=1e-3, P0_pos=0.1 ** 2, P0_vel=0.01 ** 2)
    H = np.array([[5000.0, 0.0], [0.0, 1.0], [0.0, 1.0]])  # like z1 = K y, z2 = z3 = theta
    R = np.array([2.0, 0.02, 0.01]) ** 2
    accepted = 0
    for _ in range(500):
        ekf.predict(0.004)
        z = H @ truth + rng.normal(0.0, np.sqrt(R))
        accepted += ekf.update(z, H @ ekf.chi_u, H, R)
    assert accepted >= 490  # the 99.9 % gate refuses about one good measurement in a thousand
    np.testing.assert_allclose(ekf.chi_u, truth, atol=3e-3)
    assert np.all(np.abs(ekf.chi_u - truth) < 4 * np.sqrt(np.diag(ekf.P_pos)))


def test_nees_is_consistent_over_monte_carlo_runs() -> None:
    """Asynchronous sensors at 50 Hz and 20 Hz; the average NEES stays in its chi-square band."""
    rng = np.random.default_rng(2)
    runs, steps, dt = 40, 250, 0.01
    sigma_a = np.array([0.2, 0.5, 0.1])
    P0_pos, P0_vel = np.array([0.05, 0.1, 0.02]) ** 2, np.array([0.05, 0.1, 0.05]) ** 2
    H1 = np.array([[1.0, 0.3, 0.0], [0.0, 1.0, -0.5]])
    R1 = np.array([0.01, 0.02]) ** 2
    R2 = 0.005 ** 2
    nees = np.zeros((runs, steps))
    for r in range(runs):
        truth = np.concatenate([rng.normal(0.0, np.sqrt(P0_pos)), rng.normal(0.0, np.sqrt(P0_vel))])
        ekf = UncertaintyEKF(["a", "b", "c"], sigma_a, P0_pos, P0_vel, t0=0.0)
        for k in range(steps):
            truth = _cv_truth_step(truth, dt, sigma_a, rng)
            t = (k + 1) * dt
            if k % 2 == 0:  # sensor 1 (linear, two rows)
                z = H1 @ truth[:3] + rng.normal(0.0, np.sqrt(R1))
                ekf.update(z, H1 @ ekf.chi_u, H1, R1, t=t, gate=1.0)
            if k % 5 == 0:  # sensor 2 (nonlinear: a distance-like measurement)
                def h2(c):
                    return np.array([np.sin(c[2]) + 0.2 * c[0] ** 2])
                c = ekf.chi_u
                H2 = np.array([[0.4 * c[0], 0.0, np.cos(c[2])]])
                z = h2(truth[:3]) + rng.normal(0.0, np.sqrt(R2))
                ekf.update(z, h2(c), H2, R2, t=t, gate=1.0)
            ekf.predict_to(t)
            e = truth - ekf.x
            nees[r, k] = e @ np.linalg.solve(ekf.P, e)
    mean = nees.mean(axis=0)
    lo, hi = chi2.ppf([0.025, 0.975], 6 * runs) / runs
    inside = np.mean((mean > lo) & (mean < hi))
    assert inside > 0.85, f"only {inside:.0%} of the steps have a consistent average NEES"
    assert 5.0 < nees.mean() < 7.0  # 6 state dimensions


def test_gating_rejects_an_outlier_and_keeps_the_estimate() -> None:
    rng = np.random.default_rng(3)
    ekf = UncertaintyEKF(["x_p", "y_p"], accel_noise=0.5, P0_pos=1.0, P0_vel=0.5)
    H = np.eye(2)
    R = 0.05 ** 2
    truth = np.array([1.5, -0.4])
    for _ in range(50):
        ekf.predict(0.04)
        ekf.update(truth + rng.normal(0.0, 0.05, 2), ekf.chi_u, H, R)
    ekf.rejected = 0
    x, P = ekf.x.copy(), ekf.P.copy()
    assert not ekf.update(truth + np.array([2.0, 0.0]), ekf.chi_u, H, R)  # 40 sigma off
    np.testing.assert_array_equal(ekf.x, x)
    np.testing.assert_array_equal(ekf.P, P)
    assert ekf.nis() > chi2.ppf(0.999, 2)
    assert not ekf.update(np.array([np.nan, 0.0]), ekf.chi_u, H, R)  # bad input: refused, no crash
    np.testing.assert_array_equal(ekf.x, x)
    assert ekf.update(truth + np.array([0.05, 0.0]), ekf.chi_u, H, R)  # one sigma: accepted
    assert ekf.rejected == 2


def test_set_external_takes_the_estimate_without_double_counting() -> None:
    ekf = UncertaintyEKF(["y_u", "theta_u", "x_p", "y_p"], accel_noise=0.3, P0_pos=1.0, P0_vel=1.0)
    ekf.update(np.array([0.1]), np.array([0.0]), np.array([[1.0, 0.0, 0.5, 0.0]]), 0.01)
    assert ekf.P[0, 2] != 0.0  # the update correlated y_u and x_p
    cov = np.array([[0.02, 0.005], [0.005, 0.03]])
    for _ in range(3):  # the same external estimate three times: the same covariance, not a third of it
        ekf.set_external(["x_p", "y_p"], [2.0, -1.0], velocity=[0.5, 0.1], cov_pos=cov, cov_vel=0.01)
    np.testing.assert_allclose(ekf.chi_u[2:], [2.0, -1.0])
    np.testing.assert_allclose(ekf.chidot_u[2:], [0.5, 0.1])
    np.testing.assert_allclose(ekf.P_pos[2:, 2:], cov)
    assert np.all(ekf.P[2:4, :2] == 0.0) and np.all(ekf.P[:2, 2:4] == 0.0)  # independent of the rest
    np.testing.assert_allclose(ekf.P[6:, 6:], 0.01 * np.eye(2))
    ekf.predict(0.2)  # between tracker messages the constant velocity model carries it on
    np.testing.assert_allclose(ekf.chi_u[2:], [2.1, -0.98])
    # a vision-like estimator without velocity: the filter's velocity and its variance stay
    v_before, pv_before = ekf.chidot_u[1], ekf.P[5, 5]
    ekf.set_external("theta_u", 0.05, cov_pos=0.001)
    assert ekf.chi_u[1] == 0.05 and ekf.P[1, 1] == 0.001
    assert ekf.chidot_u[1] == v_before and ekf.P[5, 5] == pv_before


def test_hold_keeps_coordinates_at_zero_until_released() -> None:
    names = ["y_u", "theta_u", "h_u", "alpha_u", "beta_u"]
    ekf = UncertaintyEKF(names, accel_noise=0.1, P0_pos=0.01, P0_vel=0.001)
    ekf.x[2:5] = [0.3, 0.1, -0.1]
    ekf.x[7:10] = 1.0
    ekf.hold(["h_u", "alpha_u", "beta_u"])
    for _ in range(20):
        ekf.predict(0.02)
        H = np.array([[1.0, 0.0, 0.3, 0.2, 0.0]])  # the force: y_u, and through loop a the plane's pose
        ekf.update(np.array([0.01]), ekf.chi_u[:1], H, 1e-4)
    np.testing.assert_array_equal(ekf.chi_u[2:], 0.0)
    np.testing.assert_array_equal(ekf.chidot_u[2:], 0.0)
    np.testing.assert_allclose(np.diag(ekf.P_pos)[2:], 0.01)  # back at the prior, not shrunk or grown
    assert ekf.chi_u[0] > 0.0  # while y_u was estimated
    # the laser is back: released and estimated again, from the prior
    ekf.release(["h_u", "alpha_u", "beta_u"])
    assert not ekf.held.any()
    H = np.array([[0.0, 0.0, 1.0, 0.1, -0.2]])
    assert ekf.update(np.array([0.004]), np.array([0.0]), H, 1e-6)
    assert ekf.chi_u[2] > 0.0


def test_one_scalar_measurement_leaves_unobserved_directions_uncertain() -> None:
    """Loop d: one laser distance sees the front plane's (h_u, alpha_u, beta_u) only along H."""
    rng = np.random.default_rng(4)
    truth = np.array([0.004, 0.01, -0.008])
    P0 = 0.01 ** 2

    def run(moving: bool) -> np.ndarray:
        ekf = UncertaintyEKF(["h_u", "alpha_u", "beta_u"], accel_noise=1e-5, P0_pos=P0, P0_vel=1e-8)
        for k in range(1000):
            ekf.predict(0.02)
            # the spot's position in the plane: fixed, or moving along the contour
            xs, ys = (0.3 * np.cos(0.01 * k), 0.2 * np.sin(0.013 * k)) if moving else (0.1, 0.05)
            H = np.array([[1.0, ys, -xs]])  # d ~ h_u + y alpha_u - x beta_u near the nominal pose
            z = H @ truth + rng.normal(0.0, 2e-4)
            ekf.update(z, H @ ekf.chi_u, H, 2e-4 ** 2)
        return ekf

    fixed = run(moving=False)
    H = np.array([1.0, 0.05, -0.1])
    h_dir = H / np.linalg.norm(H)
    P = fixed.P_pos
    assert h_dir @ P @ h_dir < 1e-4 * P0  # well determined along the one observed direction
    ortho = np.linalg.svd(h_dir[None, :])[2][1:]  # the plane orthogonal to it
    for v in ortho:
        assert v @ P @ v > 0.9 * P0  # and as uncertain as the prior everywhere else
    moving = run(moving=True)
    assert np.linalg.eigvalsh(moving.P_pos).max() < 1e-2 * P0  # a moving spot observes all three
    np.testing.assert_allclose(moving.chi_u, truth, atol=1e-3)


def test_asynchronous_updates_predict_to_the_measurement_time() -> None:
    ekf = UncertaintyEKF(["a"], accel_noise=0.1, P0_pos=1.0, P0_vel=1.0, t0=0.0, max_lag=0.05)
    ekf.x[:] = [0.0, 2.0]
    twin = UncertaintyEKF(["a"], accel_noise=0.1, P0_pos=1.0, P0_vel=1.0, t0=0.0)
    twin.x[:] = [0.0, 2.0]
    H = np.array([[1.0]])
    # h computed at the old estimate (a caller that did not predict first) ...
    assert ekf.update(np.array([0.25]), ekf.chi_u, H, 0.01, t=0.1)
    assert ekf.t == pytest.approx(0.1)
    # ... gives the same result as predicting first and computing h there
    twin.predict_to(0.1)
    twin.update(np.array([0.25]), twin.chi_u, H, 0.01)
    np.testing.assert_allclose(ekf.x, twin.x, atol=1e-12)
    np.testing.assert_allclose(ekf.P, twin.P, atol=1e-12)
    # a measurement a little late is applied now, a stale one is refused
    assert ekf.update(np.array([0.2]), ekf.chi_u, H, 0.01, t=0.07)
    assert not ekf.update(np.array([0.2]), ekf.chi_u, H, 0.01, t=0.0)
    assert not ekf.predict_to(0.05)


def test_angular_innovation_is_wrapped() -> None:
    ekf = UncertaintyEKF(["theta_u"], accel_noise=0.1, P0_pos=0.1, P0_vel=0.1)
    ekf.x[0] = np.pi - 0.01
    assert ekf.update(np.array([-np.pi + 0.01]), ekf.chi_u, np.array([[1.0]]), 0.01, angular=np.array([True]))
    assert ekf.y[0] == pytest.approx(0.02)


def test_wrong_shapes_raise_with_a_clear_message() -> None:
    ekf = UncertaintyEKF(["a", "b"], accel_noise=0.1, P0_pos=1.0, P0_vel=1.0)
    with pytest.raises(ValueError, match="do not match"):
        ekf.update(np.zeros(2), np.zeros(2), np.zeros((2, 3)), 1.0)
    with pytest.raises(ValueError, match="R must be"):
        ekf.update(np.zeros(2), np.zeros(2), np.zeros((2, 2)), np.eye(3))
    with pytest.raises(ValueError, match="dt"):
        ekf.predict(-1.0)
    with pytest.raises(ValueError, match="duplicate"):
        UncertaintyEKF(["a", "a"], 0.1, 1.0, 1.0)


def test_scalar_update_equals_the_joseph_form() -> None:
    rng = np.random.default_rng(5)
    ekf = UncertaintyEKF(list("abcd"), accel_noise=0.2, P0_pos=0.5, P0_vel=0.1)
    L = rng.standard_normal((8, 8))
    ekf.P[:] = L @ L.T + 0.1 * np.eye(8)
    ekf.x[:] = rng.standard_normal(8)
    P, x = ekf.P.copy(), ekf.x.copy()
    H_u = rng.standard_normal((1, 4))
    H = np.hstack([H_u, np.zeros((1, 4))])
    R = np.array([[0.3]])
    z = np.array([0.7])
    assert ekf.update(z, H_u @ x[:4], H_u, R, gate=1.0)
    S = H @ P @ H.T + R
    K = P @ H.T @ np.linalg.inv(S)
    IKH = np.eye(8) - K @ H
    np.testing.assert_allclose(ekf.x, x + K @ (z - H @ x), atol=1e-12)
    np.testing.assert_allclose(ekf.P, IKH @ P @ IKH.T + K @ R @ K.T, atol=1e-12)


def _stacked_joseph(P: np.ndarray, x: np.ndarray, H_u: np.ndarray, r: np.ndarray, y: np.ndarray):
    """The textbook stacked update, written out: the reference for the sequential one."""
    n, nu = P.shape[0], H_u.shape[1]
    H = np.hstack([H_u, np.zeros((H_u.shape[0], n - nu))])
    R = np.diag(r)
    S = H @ P @ H.T + R
    K = P @ H.T @ np.linalg.inv(S)
    IKH = np.eye(n) - K @ H
    return x + K @ y, IKH @ P @ IKH.T + K @ R @ K.T, S, K, float(y @ np.linalg.solve(S, y))


def test_independent_measurements_applied_in_sequence_equal_the_stacked_update() -> None:
    rng = np.random.default_rng(6)
    for m in (2, 3, 5):
        ekf = UncertaintyEKF(list("abcdefg"), accel_noise=0.2, P0_pos=0.5, P0_vel=0.1)
        L = rng.standard_normal((14, 14))
        ekf.P[:] = L @ L.T + 0.1 * np.eye(14)
        ekf.x[:] = rng.standard_normal(14)
        P, x = ekf.P.copy(), ekf.x.copy()
        H_u = rng.standard_normal((m, 7))
        r = rng.uniform(0.1, 2.0, m)
        z = H_u @ x[:7] + rng.normal(0.0, 0.5, m)
        assert ekf.update(z, H_u @ x[:7], H_u, r, gate=1.0)
        x_ref, P_ref, S_ref, K_ref, d2_ref = _stacked_joseph(P, x, H_u, r, z - H_u @ x[:7])
        np.testing.assert_allclose(ekf.x, x_ref, rtol=0, atol=1e-12 * (1 + np.abs(x_ref).max()))
        np.testing.assert_allclose(ekf.P, P_ref, rtol=0, atol=1e-12 * np.abs(P_ref).max())
        np.testing.assert_array_equal(ekf.P, ekf.P.T)
        assert ekf.nis() == pytest.approx(d2_ref, rel=1e-10)
        np.testing.assert_allclose(ekf.S, S_ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(ekf.K, K_ref, rtol=1e-10, atol=1e-12)


def test_the_sequential_update_gates_the_stack_as_a_whole() -> None:
    """Two rows each within the gate alone, together outside it: the stack is refused, untouched."""
    ekf = UncertaintyEKF(["a", "b"], accel_noise=0.1, P0_pos=1.0, P0_vel=1.0)
    H = np.eye(2)
    r = np.array([1e-4, 1e-4])
    thr1, thr2 = chi2.ppf(0.999, 1), chi2.ppf(0.999, 2)
    y = np.full(2, np.sqrt(0.75 * thr1 * (1.0 + r[0])))  # each row: d2 = 0.75 thr1 (accepted alone)
    assert 2 * 0.75 * thr1 > thr2
    x, P = ekf.x.copy(), ekf.P.copy()
    assert not ekf.update(y, np.zeros(2), H, r)
    np.testing.assert_array_equal(ekf.x, x)
    np.testing.assert_array_equal(ekf.P, P)
    assert ekf.nis() == pytest.approx(2 * 0.75 * thr1)
    assert ekf.update(y[:1], np.zeros(1), H[:1], r[:1])


def test_the_gate_is_the_chi_square_quantile() -> None:
    """The gate threshold is scipy.stats' chi-square quantile, computed without importing scipy.stats."""
    for prob in (0.9, 0.99, 0.999, 0.9999):
        for dof in (1, 2, 3, 6):
            assert _gate_threshold(prob, dof) == pytest.approx(chi2.ppf(prob, dof), rel=1e-12)
    assert _gate_threshold(1.0, 2) == np.inf


def test_the_solver_node_starts_without_scipy_stats() -> None:
    """Importing the solver node leaves out filterpy and scipy.stats (about 0.7 s of CPU per start)."""
    code = ("import sys, itasc_core.nodes.solver_node; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'filterpy' or m.startswith('scipy.stats')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
