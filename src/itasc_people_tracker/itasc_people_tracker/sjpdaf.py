"""Sample-based JPDAF: one particle filter per person (Schulz, Burgard, Fox, Cremers, IJRR 2003).

Each person is a set of ``n_particles`` equally structured samples of the
constant-velocity state (:mod:`.motion`). The pair likelihood that the joint
association needs is the particle average

.. math::

    g_{tj} = \\frac{1}{N} \\sum_i w_t^{(i)}\\, \\mathcal{N}(z_j; H x_t^{(i)}, R),

the marginals ``beta_tj`` come from the same joint-event computation as the
JPDAF (:mod:`.association`), and each particle is reweighted by the
association-weighted measurement likelihood

.. math::

    w_t^{(i)} \\propto w_t^{(i)} \\Big(\\beta_{t0}\\, \\bar g_t + \\sum_j \\beta_{tj}\\,
        \\mathcal{N}(z_j; H x_t^{(i)}, R)\\Big),

where ``g_bar_t`` (the mean likelihood of the associated measurements) plays the
role of the "not detected" likelihood, so a miss leaves the weights unchanged.
Systematic resampling when the effective sample size drops below half.
"""

from __future__ import annotations

import numpy as np

from .association import association_probabilities


class ParticleBank:
    """The per-person particle filters of a sample-based JPDAF, keyed by track id."""

    def __init__(self, q: float, measurement_std: float, n_particles: int = 200, seed: int = 0):
        self.q = float(q)
        self.R = np.eye(2) * measurement_std**2
        self.n = int(n_particles)
        self.rng = np.random.default_rng(seed)
        self.particles: dict[int, np.ndarray] = {}  # (N, 4)
        self.weights: dict[int, np.ndarray] = {}  # (N,)

    def add(self, track_id: int, z: np.ndarray, velocity_std: float) -> None:
        s = np.sqrt(self.R[0, 0])
        p = np.empty((self.n, 4))
        p[:, :2] = z[None, :2] + self.rng.normal(0.0, s, (self.n, 2))
        p[:, 2:] = self.rng.normal(0.0, velocity_std, (self.n, 2))
        self.particles[track_id] = p
        self.weights[track_id] = np.full(self.n, 1.0 / self.n)

    def remove(self, track_id: int) -> None:
        self.particles.pop(track_id, None)
        self.weights.pop(track_id, None)

    def predict(self, dt: float) -> None:
        """Sample the white-noise-acceleration model exactly (correlated position/velocity noise)."""
        if not self.particles:
            return
        # Cholesky factor of the per-axis 2x2 block of Q(dt)
        a, b, c = dt**3 / 3.0, dt**2 / 2.0, dt
        l11 = np.sqrt(self.q * a)
        l21 = self.q * b / l11 if l11 > 0 else 0.0
        l22 = np.sqrt(max(self.q * c - l21**2, 0.0))
        for p in self.particles.values():
            e = self.rng.standard_normal((self.n, 2, 2))  # [:, axis, component]
            p[:, :2] += dt * p[:, 2:]
            p[:, :2] += l11 * e[:, :, 0]
            p[:, 2:] += l21 * e[:, :, 0] + l22 * e[:, :, 1]

    def may_have_stopped(self, track_id: int, keep: float) -> None:
        """With probability ``1 - keep`` each particle's person stands: its velocity is set to zero."""
        p = self.particles[track_id]
        p[self.rng.random(self.n) >= keep, 2:] = 0.0

    def mean_cov(self, track_id: int) -> tuple[np.ndarray, np.ndarray]:
        p, w = self.particles[track_id], self.weights[track_id]
        m = w @ p
        d = p - m
        return m, (d * w[:, None]).T @ d

    def _particle_likelihoods(self, tid: int, Z: np.ndarray) -> np.ndarray:
        """(N, M) N(z_j; H x_i, R) for an isotropic R."""
        s2 = self.R[0, 0]
        d2 = ((self.particles[tid][:, None, :2] - Z[None, :, :]) ** 2).sum(axis=2)
        return np.exp(-0.5 * d2 / s2) / (2.0 * np.pi * s2)

    def likelihoods(self, ids: list[int], Z: np.ndarray, gate: float) -> tuple[np.ndarray, list[np.ndarray]]:
        """g_tj (T, M) with a Gaussian gate from the particle covariance, and the per-particle terms."""
        g = np.zeros((len(ids), len(Z)))
        per = []
        for i, tid in enumerate(ids):
            lp = self._particle_likelihoods(tid, Z) if len(Z) else np.zeros((self.n, 0))
            per.append(lp)
            if len(Z) == 0:
                continue
            m, P = self.mean_cov(tid)
            S = P[:2, :2] + self.R
            nu = Z - m[:2]
            d2 = np.einsum("ji,ik,jk->j", nu, np.linalg.inv(S), nu)
            g[i] = np.where(d2 < gate, self.weights[tid] @ lp, 0.0)
        return g, per

    def update(self, ids: list[int], beta: np.ndarray, per: list[np.ndarray]) -> None:
        for i, tid in enumerate(ids):
            b = beta[i]
            if b[0] >= 1.0 - 1e-12 or per[i].shape[1] == 0:
                continue
            lp = per[i]
            w = self.weights[tid]
            g_bar = float(w @ lp @ b[1:]) / max(1.0 - b[0], 1e-12)
            w = w * (b[0] * g_bar + lp @ b[1:])
            tot = w.sum()
            if not np.isfinite(tot) or tot <= 0.0:
                continue  # every particle far from the data: keep the prior, the gate will decide
            w /= tot
            if 1.0 / (w @ w) < 0.5 * self.n:
                idx = _systematic_resample(w, self.rng)
                self.particles[tid] = self.particles[tid][idx]
                w = np.full(self.n, 1.0 / self.n)
            self.weights[tid] = w


def _systematic_resample(w: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    n = len(w)
    u = (rng.random() + np.arange(n)) / n
    return np.minimum(np.searchsorted(np.cumsum(w), u), n - 1)


def sjpdaf_step(
    bank: ParticleBank,
    ids: list[int],
    Z: np.ndarray,
    detection_probability: np.ndarray,
    gate: float,
    gate_probability: float,
    clutter_density: float,
    max_exact_events: int,
    k_best: int,
) -> tuple[np.ndarray, dict]:
    """Association and update for already predicted particle filters; returns beta (T, M + 1) and statistics."""
    g, per = bank.likelihoods(ids, Z, gate)
    beta, stats = association_probabilities(
        g, detection_probability, gate_probability, clutter_density, max_exact_events, k_best
    )
    bank.update(ids, beta, per)
    return beta, stats
