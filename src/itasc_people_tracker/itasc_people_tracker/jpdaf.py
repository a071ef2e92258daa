"""JPDAF: one Kalman filter per person (filterpy), constant-velocity model (docs/reference_task.md, step 3).

Per scan: predict every filter, compute innovations ``nu_tj = z_j - H x_t`` and
``S_t = H P_t H^T + R``, gate on ``nu^T S^-1 nu < gamma`` (chi-square, 2 dof),
get the marginals ``beta_tj`` of all joint events (:mod:`.association`), then
the PDA update (Bar-Shalom & Fortmann, eqs. 6.2.3-6.2.4 of *Tracking and Data
Association*):

.. math::

    \\nu_t = \\sum_j \\beta_{tj} \\nu_{tj}, \\quad K_t = P_t H^T S_t^{-1}, \\quad
    x_t \\leftarrow x_t + K_t \\nu_t,

    P_t \\leftarrow \\beta_{t0} P_t + (1 - \\beta_{t0}) (I - K_t H) P_t
        + K_t \\Big(\\sum_j \\beta_{tj} \\nu_{tj} \\nu_{tj}^T - \\nu_t \\nu_t^T\\Big) K_t^T .
"""

from __future__ import annotations

import numpy as np
from filterpy.kalman import KalmanFilter

from .association import association_probabilities
from .motion import H, gaussian_likelihood, process_noise, transition


class KalmanBank:
    """The per-person Kalman filters of a JPDAF, keyed by track id."""

    def __init__(self, q: float, measurement_std: float):
        self.q = float(q)
        self.R = np.eye(2) * measurement_std**2
        self.filters: dict[int, KalmanFilter] = {}

    def add(self, track_id: int, z: np.ndarray, velocity_std: float) -> None:
        kf = KalmanFilter(dim_x=4, dim_z=2)
        kf.x = np.array([z[0], z[1], 0.0, 0.0])
        kf.P = np.diag([self.R[0, 0], self.R[1, 1], velocity_std**2, velocity_std**2])
        kf.H = H.copy()
        kf.R = self.R.copy()
        self.filters[track_id] = kf

    def remove(self, track_id: int) -> None:
        self.filters.pop(track_id, None)

    def predict(self, dt: float) -> None:
        F, Q = transition(dt), process_noise(dt, self.q)
        for kf in self.filters.values():
            kf.predict(F=F, Q=Q)

    def may_have_stopped(self, track_id: int, keep: float) -> None:
        """Mix the track's motion with a stop: with probability ``keep`` the person walks on, else stands.

        The velocity's mean becomes ``keep v`` and its covariance ``P_vv + keep (1 - keep) v v^T`` (the two
        hypotheses' moments, each with the filter's ``P``).
        """
        kf = self.filters[track_id]
        v = kf.x[2:].copy()
        kf.x[2:] = keep * v
        kf.P[2:, 2:] += keep * (1.0 - keep) * np.outer(v, v)

    def mean_cov(self, track_id: int) -> tuple[np.ndarray, np.ndarray]:
        kf = self.filters[track_id]
        return kf.x.copy(), kf.P.copy()

    def likelihoods(self, ids: list[int], Z: np.ndarray, gate: float) -> np.ndarray:
        """g_tj (T, M): Gaussian innovation likelihood inside the gate, 0 outside."""
        g = np.zeros((len(ids), len(Z)))
        for i, tid in enumerate(ids):
            kf = self.filters[tid]
            S = H @ kf.P @ H.T + self.R
            lik, d2 = gaussian_likelihood(Z - kf.x[:2], S)
            g[i] = np.where(d2 < gate, lik, 0.0)
        return g

    def update(self, ids: list[int], Z: np.ndarray, beta: np.ndarray) -> None:
        """PDA update of every filter with its row of beta (column 0 = missed)."""
        for i, tid in enumerate(ids):
            b = beta[i]
            if b[0] >= 1.0 - 1e-12 or len(Z) == 0:
                continue
            kf = self.filters[tid]
            S = H @ kf.P @ H.T + self.R
            K = kf.P @ H.T @ np.linalg.inv(S)
            nus = Z - kf.x[:2]
            nu = b[1:] @ nus
            spread = (nus * b[1:, None]).T @ nus - np.outer(nu, nu)
            kf.x = kf.x + K @ nu
            P_c = (np.eye(4) - K @ H) @ kf.P
            kf.P = b[0] * kf.P + (1.0 - b[0]) * P_c + K @ spread @ K.T
            kf.P = 0.5 * (kf.P + kf.P.T)


def jpdaf_step(
    bank: KalmanBank,
    ids: list[int],
    Z: np.ndarray,
    detection_probability: np.ndarray,
    gate: float,
    gate_probability: float,
    clutter_density: float,
    max_exact_events: int,
    k_best: int,
) -> tuple[np.ndarray, dict]:
    """Association and update for already predicted filters; returns beta (T, M + 1) and statistics."""
    g = bank.likelihoods(ids, Z, gate)
    beta, stats = association_probabilities(
        g, detection_probability, gate_probability, clutter_density, max_exact_events, k_best
    )
    bank.update(ids, Z, beta)
    return beta, stats
