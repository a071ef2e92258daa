"""Discrete Bayes estimator of the number of persons (docs/reference_task.md, step 4).

State ``n in {0, ..., n_max}``. Prediction with a birth/death chain: per second a
person appears with rate ``birth_rate`` and each present one leaves with rate
``death_rate``. Correction with the number ``m`` of person clusters in the
scan:

.. math::

    P(m \\mid n) = \\sum_d \\mathrm{PoissonBinomial}(d; p_{D,1..n})\\,
        \\mathrm{Poisson}(m - d; \\lambda_c),

where ``p_D,i`` is the detection probability of the i-th person: that of the
tracked persons (low while a person is occluded, see ``tracker.py``), and the
nominal one for persons beyond the tracked ones, and ``lambda_c`` the expected
number of clutter clusters per scan. The posterior's mode is the estimated count.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import gammaln


@dataclass
class CountConfig:
    """n_max: largest count considered; birth_rate [1/s]; death_rate [1/s per person];
    detection_probability: nominal P_D of a visible person; clutter_clusters: lambda_c [clusters/scan]."""

    n_max: int = 20
    birth_rate: float = 0.2
    death_rate: float = 0.1
    detection_probability: float = 0.9
    clutter_clusters: float = 0.1


class PersonCount:
    """Posterior over the number of persons present."""

    def __init__(self, config: CountConfig | None = None):
        self.config = config or CountConfig()
        n = self.config.n_max + 1
        self.posterior = np.zeros(n)
        self.posterior[0] = 1.0

    @property
    def estimate(self) -> int:
        return int(np.argmax(self.posterior))

    def predict(self, dt: float) -> None:
        c = self.config
        n = np.arange(c.n_max + 1)
        pb = 1.0 - np.exp(-c.birth_rate * dt)
        pd = 1.0 - np.exp(-c.death_rate * dt * n)
        new = self.posterior * (1.0 - pb - pd).clip(0.0)
        new[1:] += self.posterior[:-1] * pb
        new[:-1] += self.posterior[1:] * pd[1:]
        self.posterior = new / new.sum()

    def likelihood(self, m: int, track_detection: np.ndarray) -> np.ndarray:
        """P(m | n) for every n; track_detection = P_D of the tracked persons (any order)."""
        c = self.config
        pds = np.sort(np.asarray(track_detection, dtype=float))[::-1]
        n_max = c.n_max
        p_i = np.full(n_max, c.detection_probability)
        k = min(len(pds), n_max)
        p_i[:k] = pds[:k]
        lam = c.clutter_clusters
        k = np.arange(m + 1)
        clutter = np.exp(-lam + k * np.log(max(lam, 1e-300)) - gammaln(k + 1.0))  # Poisson(k; lambda_c)
        # rows: the distribution of detections among the first n persons (Poisson-binomial), n = 0..n_max
        dist = np.zeros((n_max + 1, m + 1))
        dist[0, 0] = 1.0
        for n in range(n_max):
            p = p_i[n]
            dist[n + 1] = dist[n] * (1.0 - p)
            dist[n + 1, 1:] += dist[n, :-1] * p
        out = dist @ clutter[::-1]
        return out

    def update(self, m: int, track_detection: np.ndarray) -> int:
        """Bayes correction with m clusters; returns the new estimate."""
        post = self.posterior * self.likelihood(int(m), track_detection)
        s = post.sum()
        if s > 0 and np.isfinite(s):
            self.posterior = post / s
        return self.estimate
