"""A fixed, horizontal 2-D laser scanner (SICK-type) emulated by ray casting.

docs/reference_task.md (the cell): a 180 degree scanner in front of the cell that sees
the people's legs; its scans feed the people tracker (docs/reference_task.md). The
beams follow ``sensor_msgs/LaserScan`` conventions so that the node can copy the
attributes into the message: beam ``i`` points at
``angle_min + i * angle_increment``, counter-clockwise about the scanner's z
axis, measured from its x axis; no return is ``+inf``.

Besides Gaussian range noise, a real scanner's scan has isolated spurious
returns (dust in the beam, mixed pixels at edges, specular reflections) and
dropouts (beams with no echo from a dark or glancing surface); both are
optional here, seeded, and drawn from a stream of their own so switching them
on does not change the range noise.
"""

from __future__ import annotations

import numpy as np
import pybullet as p


class LaserScanner:
    """Ranges of ``n_beams`` coplanar beams cast with one ``rayTestBatch``.

    Parameters
    ----------
    client:
        PyBullet physics client id.
    T_world_scanner:
        4x4 pose of the scanner frame (x forward, z up; the scan plane is its
        xy plane) in the world [m].
    n_beams, fov:
        Number of beams and the angle [rad] they span, end beams included.
    range_min, range_max:
        Measurable interval [m]; a beam that hits nothing inside it returns ``+inf``.
    noise_std:
        Standard deviation [m] of the Gaussian range noise (a SICK LMS is about 0.01 m).
    spurious_rate:
        Expected number of isolated spurious returns per scan (Poisson). Each lands on a beam drawn
        uniformly over the field of view, at a range uniform between ``range_min`` and the beam's
        true range (``range_max`` if it hits nothing): what scatters the light lies in front of the
        surface the beam would reach.
    dropout_probability:
        Probability that a beam returns no echo (``+inf``), independently per beam and scan.
    seed:
        Seed of the noise generators: the same seed and scene give the same scans.
    """

    def __init__(
        self,
        client: int,
        T_world_scanner: np.ndarray,
        n_beams: int = 361,
        fov: float = np.pi,
        range_min: float = 0.05,
        range_max: float = 8.0,
        noise_std: float = 0.01,
        seed: int = 0,
        spurious_rate: float = 0.0,
        dropout_probability: float = 0.0,
    ) -> None:
        if int(n_beams) < 2:
            raise ValueError(f"n_beams must be at least 2, got {n_beams}")
        if not (0.0 < fov <= 2.0 * np.pi):
            raise ValueError(f"fov must be in (0, 2 pi] rad, got {fov}")
        if not (0.0 <= range_min < range_max) or not np.isfinite(range_max):
            raise ValueError(f"need 0 <= range_min < range_max < inf, got {range_min}, {range_max}")
        if not (noise_std >= 0.0):
            raise ValueError(f"noise_std must be >= 0, got {noise_std}")
        if not (0.0 <= spurious_rate < n_beams):
            raise ValueError(f"spurious_rate must be in [0, n_beams) returns per scan, got {spurious_rate}")
        if not (0.0 <= dropout_probability <= 1.0):
            raise ValueError(f"dropout_probability must be in [0, 1], got {dropout_probability}")
        self.client = client
        self.n_beams = int(n_beams)
        self.fov = float(fov)
        self.angle_min = -0.5 * self.fov
        self.angle_max = 0.5 * self.fov
        self.angle_increment = self.fov / (self.n_beams - 1)
        self.range_min = float(range_min)
        self.range_max = float(range_max)
        self.noise_std = float(noise_std)
        self.spurious_rate = float(spurious_rate)
        self.dropout_probability = float(dropout_probability)
        self._rng = np.random.default_rng(seed)
        # a stream of its own: clutter on or off leaves the range noise of every beam as it was
        self._clutter_rng = np.random.default_rng([int(seed), 1])
        self.angles = self.angle_min + self.angle_increment * np.arange(self.n_beams)
        self.last_hit_bodies = np.full(self.n_beams, -1, dtype=int)
        self.set_pose(T_world_scanner)

    def set_pose(self, T_world_scanner: np.ndarray) -> None:
        """Move the scanner (e.g. to a calibrated pose); the beams are recomputed once here."""
        T = np.asarray(T_world_scanner, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ValueError("T_world_scanner must be a finite 4x4 matrix")
        self.T_world_scanner = T.copy()
        dirs_scanner = np.stack([np.cos(self.angles), np.sin(self.angles), np.zeros(self.n_beams)], axis=1)
        dirs = dirs_scanner @ T[:3, :3].T
        origin = T[:3, 3]
        # start at range_min so a body touching the scanner does not swallow every beam
        self._ray_from = (origin + self.range_min * dirs).tolist()
        self._ray_to = (origin + self.range_max * dirs).tolist()

    def scan(self) -> np.ndarray:
        """One scan: ``(n_beams,)`` ranges [m], ``+inf`` where nothing is hit within ``range_max``."""
        hits = p.rayTestBatch(self._ray_from, self._ray_to, physicsClientId=self.client)
        # which body each beam hit (-1: none), for ground truth such as "was this person visible"
        self.last_hit_bodies = np.array([h[0] for h in hits], dtype=int)
        fraction = np.array([h[2] if h[0] >= 0 else np.inf for h in hits])
        ranges = self.range_min + fraction * (self.range_max - self.range_min)
        if self.noise_std > 0.0:
            # noise is drawn for every beam, hit or not, so the stream does not depend on the scene
            ranges = ranges + self._rng.normal(0.0, self.noise_std, self.n_beams)
        hit = np.isfinite(ranges)
        ranges[hit] = np.clip(ranges[hit], self.range_min, self.range_max)
        return self._add_clutter(ranges)

    def _add_clutter(self, ranges: np.ndarray) -> np.ndarray:
        """Dropouts (``+inf``) and isolated spurious returns on ``ranges`` [m], in place; returns them."""
        rng = self._clutter_rng
        spurious = np.zeros(self.n_beams, dtype=bool)
        if self.spurious_rate > 0.0:
            k = min(int(rng.poisson(self.spurious_rate)), self.n_beams)
            beams = rng.choice(self.n_beams, size=k, replace=False)
            far = np.minimum(ranges[beams], self.range_max)
            ranges[beams] = self.range_min + rng.random(k) * (far - self.range_min)
            spurious[beams] = True
        if self.dropout_probability > 0.0:
            # a spurious echo is an echo: it is not dropped
            ranges[(rng.random(self.n_beams) < self.dropout_probability) & ~spurious] = np.inf
        return ranges

    def params(self) -> dict:
        """The ``LaserScan`` fields and the pose, for the node and for offline users."""
        T = self.T_world_scanner
        return {
            "angle_min": self.angle_min,
            "angle_max": self.angle_max,
            "angle_increment": self.angle_increment,
            "range_min": self.range_min,
            "range_max": self.range_max,
            "n_beams": self.n_beams,
            "T_world_scanner": T.copy(),
            # people_tracker's `scanner_pose` parameter (docs/design.md)
            "scanner_pose": [float(T[0, 3]), float(T[1, 3]), float(T[2, 3]), float(np.arctan2(T[1, 0], T[0, 0]))],
            "frame_id": "laser_scanner",
        }
