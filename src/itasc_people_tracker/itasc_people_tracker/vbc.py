"""Variational Bayesian clustering of foreground points (docs/reference_task.md, step 2).

A Gaussian mixture with conjugate priors (Bishop, *Pattern Recognition and
Machine Learning*, section 10.2):

.. math::

    \\pi \\sim \\mathrm{Dir}(\\alpha_0), \\quad
    \\Lambda_k \\sim \\mathcal{W}(W_0, \\nu_0), \\quad
    \\mu_k \\mid \\Lambda_k \\sim \\mathcal{N}(m_0, (\\beta_0 \\Lambda_k)^{-1})

fitted by the variational updates (10.46)-(10.66) of that chapter. With a small
Dirichlet concentration ``alpha_0`` the posterior drives the weight of
components that explain no data to zero (automatic relevance determination):
the mixture starts with more components than needed and the surplus ones are
pruned, so the number of clusters is chosen by the evidence, not fixed.

The Wishart prior encodes the size of one person as seen by a scanner at leg
height: ``E[Sigma] = person_std**2 I``. With enough prior weight (``nu_0``) the
two legs of one person (0.1-0.5 m apart while walking) are one cluster, while
two people side by side are two.

Warm start: :meth:`VariationalClustering.fit` takes the previous scan's (or the
tracks' predicted) cluster centres and initialises the responsibilities from
them, so a few iterations suffice in steady state.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.special import digamma

_LN2PI = np.log(2.0 * np.pi)
_LN2 = np.log(2.0)


@dataclass
class VBCConfig:
    """Priors and iteration control of the variational mixture.

    alpha0: Dirichlet concentration per component; << 1 prunes unneeded components.
    beta0: precision scale of the prior on the means (small = uninformative).
    nu0: Wishart degrees of freedom, the prior's weight in points; > 1 (D - 1) for D = 2.
    person_std: expected per-axis standard deviation of one person's points [m].
    seed_spacing: initial components are seeded along the scan every this much [m].
    min_weight: components with fewer expected points than this are pruned [points].
    max_iter, tol: variational iterations and convergence tolerance on the counts N_k.
    """

    alpha0: float = 1e-3
    beta0: float = 1e-3
    nu0: float = 20.0
    person_std: float = 0.12
    seed_spacing: float = 0.35
    min_weight: float = 1.5
    max_iter: int = 60
    tol: float = 1e-3


@dataclass
class Clusters:
    """Result of one fit: K clusters found in N points."""

    means: np.ndarray  # (K, 2) [m]
    covariances: np.ndarray  # (K, 2, 2) expected covariance E[Sigma_k] [m^2]
    counts: np.ndarray  # (K,) N_k, expected points per cluster
    weights: np.ndarray  # (K,) E[pi_k]
    labels: np.ndarray  # (N,) most responsible cluster per point
    iterations: int = 0
    extra: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return int(self.means.shape[0])


def _empty() -> Clusters:
    return Clusters(np.zeros((0, 2)), np.zeros((0, 2, 2)), np.zeros(0), np.zeros(0), np.zeros(0, dtype=int))


def _renormalise(resp: np.ndarray, X: np.ndarray, means: np.ndarray) -> np.ndarray:
    """Rows back to sum 1 after pruning; a point left with no support goes to the nearest kept mean."""
    tot = resp.sum(axis=1, keepdims=True)
    lost = tot[:, 0] <= 1e-300
    if lost.any():
        nearest = np.argmin(((X[lost, None, :] - means[None, :, :]) ** 2).sum(axis=2), axis=1)
        resp[lost] = 0.0
        resp[np.flatnonzero(lost), nearest] = 1.0
        tot = resp.sum(axis=1, keepdims=True)
    return resp / tot


def seed_centres(points: np.ndarray, spacing: float) -> np.ndarray:
    """Seeds along the scan order: a new seed whenever the path walked from the last one exceeds ``spacing``.

    The points come in beam order, so consecutive points are neighbours on a
    surface; a jump between objects also exceeds the spacing.
    """
    if len(points) == 0:
        return np.zeros((0, 2))
    seeds = [0]
    acc = 0.0
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    for i, s in enumerate(steps, start=1):
        acc += s
        if acc > spacing:
            seeds.append(i)
            acc = 0.0
    # use the middle of each stretch rather than its first point
    bounds = seeds + [len(points)]
    return np.array([points[a:b].mean(axis=0) for a, b in zip(bounds[:-1], bounds[1:], strict=True)])


class VariationalClustering:
    """Vectorised variational Bayesian Gaussian mixture in 2D with ARD pruning."""

    def __init__(self, config: VBCConfig | None = None):
        self.config = config or VBCConfig()
        c = self.config
        # W0^-1 chosen so that E[Sigma] = W0^-1 / (nu0 - D - 1) ~ person_std^2 for nu0 > 3,
        # and W0^-1 = nu0 * person_std^2 otherwise (mode-like scaling, keeps the prior proper)
        scale = (c.nu0 - 3.0) if c.nu0 > 4.0 else c.nu0
        self.W0_inv = np.eye(2) * (c.person_std**2) * scale
        self.previous: np.ndarray = np.zeros((0, 2))

    def fit(self, points: np.ndarray, init_means: np.ndarray | None = None) -> Clusters:
        """Cluster ``points`` (N, 2) [m].

        init_means: (J, 2) warm-start centres (e.g. the tracks' predictions); when
        None the previous fit's centres are used. Seeds along the scan are added
        wherever no warm-start centre is near, so new people are found too.
        """
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        if len(pts) == 0:
            self.previous = np.zeros((0, 2))
            return _empty()
        c = self.config
        warm = self.previous if init_means is None else np.asarray(init_means, dtype=float).reshape(-1, 2)
        seeds = seed_centres(pts, c.seed_spacing)
        if len(warm):
            # only keep warm centres that still have points near them
            d_w = np.linalg.norm(pts[:, None, :] - warm[None, :, :], axis=2)
            warm = warm[d_w.min(axis=0) < 3.0 * c.person_std]
        if len(warm):
            d = np.linalg.norm(seeds[:, None, :] - warm[None, :, :], axis=2).min(axis=1)
            seeds = np.vstack([warm, seeds[d > c.seed_spacing]])
        resp = self._initial_responsibilities(pts, seeds)
        result = self._iterate(pts, resp)
        self.previous = result.means.copy()
        return result

    def _initial_responsibilities(self, pts: np.ndarray, centres: np.ndarray) -> np.ndarray:
        d2 = ((pts[:, None, :] - centres[None, :, :]) ** 2).sum(axis=2)
        logr = -0.5 * d2 / self.config.person_std**2
        logr -= logr.max(axis=1, keepdims=True)
        r = np.exp(logr)
        return r / r.sum(axis=1, keepdims=True)

    def _iterate(self, X: np.ndarray, resp: np.ndarray) -> Clusters:
        c = self.config
        N = len(X)
        m0 = X.mean(axis=0)
        it = 0
        Nk_old = None
        x, y = X[:, 0], X[:, 1]
        moments = np.stack([x, y, x * x, y * y, x * y], axis=1)  # per-point sufficient statistics
        w0a, w0b, w0d = self.W0_inv[0, 0], self.W0_inv[0, 1], self.W0_inv[1, 1]
        for it in range(1, c.max_iter + 1):  # noqa: B007 (it is reported)
            # M-step (Bishop 10.51-10.53, 10.58, 10.60-10.63) from the responsibility-weighted moments;
            # 2x2 matrices as their three distinct elements, which is several times faster than einsum
            Nk = resp.sum(axis=0) + 1e-10
            sx, sy, sxx, syy, sxy = moments.T @ resp
            mx, my = sx / Nk, sy / Nk  # xbar_k
            alpha = c.alpha0 + Nk
            beta = c.beta0 + Nk
            mk = (c.beta0 * m0 + Nk[:, None] * np.stack([mx, my], axis=1)) / beta[:, None]
            f = c.beta0 * Nk / (c.beta0 + Nk)
            dx, dy = mx - m0[0], my - m0[1]
            a = w0a + (sxx - Nk * mx * mx) + f * dx * dx  # W_k^-1 = W0^-1 + N_k S_k + f (xbar - m0)(.)^T
            b = w0b + (sxy - Nk * mx * my) + f * dx * dy
            d = w0d + (syy - Nk * my * my) + f * dy * dy
            nu = c.nu0 + Nk
            # E-step (10.64-10.67); 2x2 inverse and determinant in closed form
            det_inv = a * d - b * b
            W00, W01, W11 = d / det_inv, -b / det_inv, a / det_inv
            ln_det_W = -np.log(det_inv)
            e_ln_lambda = digamma(0.5 * nu) + digamma(0.5 * (nu - 1.0)) + 2.0 * _LN2 + ln_det_W
            e_ln_pi = digamma(alpha) - digamma(alpha.sum())
            ex = x[:, None] - mk[None, :, 0]
            ey = y[:, None] - mk[None, :, 1]
            quad = W00 * ex * ex + 2.0 * W01 * ex * ey + W11 * ey * ey
            e_quad = 2.0 / beta + nu * quad
            log_rho = e_ln_pi + 0.5 * e_ln_lambda - _LN2PI - 0.5 * e_quad
            log_rho -= log_rho.max(axis=1, keepdims=True)
            resp = np.exp(log_rho)
            resp /= resp.sum(axis=1, keepdims=True)
            # ARD: drop components whose support has vanished
            Nk_new = resp.sum(axis=0)
            keep = Nk_new >= min(c.min_weight, 0.5 * N) * 0.1
            if not keep.all():
                resp = _renormalise(resp[:, keep], X, mk[keep])
                Nk_old = None
                continue
            if Nk_old is not None and len(Nk_old) == len(Nk_new) and np.max(np.abs(Nk_new - Nk_old)) < c.tol * N:
                break
            Nk_old = Nk_new
        # final pruning at the full threshold and one M-step for the reported parameters; the fallback for
        # points left without support is the nearest kept mean of the responsibilities themselves (mk is a
        # step behind them when the last iteration pruned)
        Nk = resp.sum(axis=0)
        keep = Nk >= min(c.min_weight, float(N))
        if not keep.any():
            keep = Nk == Nk.max()
        means = (resp.T @ X) / (Nk[:, None] + 1e-10)
        resp = _renormalise(resp[:, keep], X, means[keep])
        Nk = resp.sum(axis=0) + 1e-10
        xbar = (resp.T @ X) / Nk[:, None]
        beta = c.beta0 + Nk
        mk = (c.beta0 * m0 + Nk[:, None] * xbar) / beta[:, None]
        diff = X[:, None, :] - xbar[None, :, :]
        Sk = np.einsum("nk,nki,nkj->kij", resp, diff, diff) / Nk[:, None, None]
        dm = xbar - m0
        Winv = (
            self.W0_inv[None]
            + Nk[:, None, None] * Sk
            + (c.beta0 * Nk / (c.beta0 + Nk))[:, None, None] * dm[:, :, None] * dm[:, None, :]
        )
        nu = c.nu0 + Nk
        # E[Sigma] of the inverse-Wishart posterior, (nu - D - 1)^-1 W^-1, defined for nu > 3
        cov = Winv / np.maximum(nu - 3.0, 1.0)[:, None, None]
        alpha = c.alpha0 + Nk
        return Clusters(
            means=mk,
            covariances=cov,
            counts=Nk,
            weights=alpha / alpha.sum(),
            labels=np.argmax(resp, axis=1),
            iterations=it,
        )
