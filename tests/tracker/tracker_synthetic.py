"""Small analytic laser scans for the tracker's unit tests: rays against circles and wall segments.

Independent of PyBullet so the algorithm modules can be tested in isolation;
the evaluation tests use the sim bridge's PyBullet scans. People are two legs
(circles of radius 0.06 m) that swing with the gait around the torso centre,
which is the ground truth, as in the sim.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

LEG_RADIUS = 0.06


@dataclass
class Walker:
    """A person walking along straight segments through ``waypoints`` at ``speed`` [m/s], after ``start`` [s]."""

    waypoints: list[tuple[float, float]]
    speed: float = 1.0
    start: float = 0.0
    stop: float = np.inf  # disappears after this time [s]
    stride: float = 0.3  # leg swing amplitude along the heading [m]
    wait: float = 0.0  # stands at the first waypoint this long after ``start`` before walking [s]

    def position(self, t: float) -> tuple[np.ndarray, np.ndarray] | None:
        """Torso centre and heading at time t, or None when absent."""
        if t < self.start or t > self.stop:
            return None
        pts = np.asarray(self.waypoints, dtype=float)
        s = max(0.0, t - self.start - self.wait) * self.speed
        for a, b in zip(pts[:-1], pts[1:], strict=True):
            seg = np.linalg.norm(b - a)
            if s <= seg:
                u = (b - a) / max(seg, 1e-9)
                return a + s * u, u
            s -= seg
        u = pts[-1] - pts[-2] if len(pts) > 1 else np.array([1.0, 0.0])
        return pts[-1], u / max(np.linalg.norm(u), 1e-9)


@dataclass
class Scene:
    """Static objects in the scanner frame (scanner at the origin looking along +x)."""

    walls: list[tuple[tuple[float, float], tuple[float, float]]] = field(default_factory=list)
    posts: list[tuple[float, float, float]] = field(default_factory=list)  # x, y, radius
    walkers: list[Walker] = field(default_factory=list)


def legs(walker: Walker, t: float) -> list[tuple[float, float, float]]:
    p = walker.position(t)
    if p is None:
        return []
    c, u = p
    n = np.array([-u[1], u[0]])
    walking_from = walker.start + walker.wait
    moving = walker.speed > 0 and walking_from < t < walking_from + _path_len(walker) / max(walker.speed, 1e-9)
    swing = walker.stride * np.sin(2 * np.pi * 0.9 * t) if moving else 0.0
    l1 = c + 0.1 * n + 0.5 * swing * u
    l2 = c - 0.1 * n - 0.5 * swing * u
    return [(l1[0], l1[1], LEG_RADIUS), (l2[0], l2[1], LEG_RADIUS)]


def _path_len(w: Walker) -> float:
    pts = np.asarray(w.waypoints, dtype=float)
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())


def cast(angles: np.ndarray, circles: list[tuple[float, float, float]], walls, range_max: float) -> np.ndarray:
    d = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    r = np.full(len(angles), np.inf)
    for cx, cy, rad in circles:
        b = d @ np.array([cx, cy])
        disc = b * b - (cx * cx + cy * cy - rad * rad)
        hit = disc >= 0
        t = b - np.sqrt(np.where(hit, disc, 0.0))
        ok = hit & (t > 0)
        r = np.where(ok & (t < r), t, r)
    for (ax, ay), (bx, by) in walls:
        e = np.array([bx - ax, by - ay])
        # solve t*d = a + s*e
        den = d[:, 0] * (-e[1]) - d[:, 1] * (-e[0])
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (ax * (-e[1]) - ay * (-e[0])) / den
            s = (d[:, 0] * ay - d[:, 1] * ax) / den
        ok = (np.abs(den) > 1e-12) & (t > 0) & (s >= 0) & (s <= 1)
        r = np.where(ok & (t < r), t, r)
    r[r > range_max] = np.inf
    return r


def simulate(
    scene: Scene,
    duration: float,
    rate: float = 25.0,
    n_beams: int = 361,
    fov: float = np.pi,
    range_max: float = 8.0,
    noise: float = 0.01,
    seed: int = 0,
):
    """Scans of ``scene``: (times, ranges (T, n_beams), angles, ground truth list of {id: (x, y)})."""
    rng = np.random.default_rng(seed)
    angles = np.linspace(-fov / 2, fov / 2, n_beams)
    times = np.arange(0.0, duration, 1.0 / rate)
    scans, truth = [], []
    for t in times:
        circles = list(scene.posts)
        gt = {}
        for i, w in enumerate(scene.walkers):
            lg = legs(w, t)
            if lg:
                circles += lg
                gt[i] = tuple(w.position(t)[0])
        r = cast(angles, circles, scene.walls, range_max)
        fin = np.isfinite(r)
        r[fin] += rng.normal(0.0, noise, fin.sum())
        scans.append(r)
        truth.append(gt)
    return times, np.array(scans), angles, truth


def room() -> Scene:
    """A 6 m x 9 m room in front of the scanner, a table (four legs) and a post."""
    walls = [((-0.5, -4.5), (8.5, -4.5)), ((8.5, -4.5), (8.5, 4.5)), ((8.5, 4.5), (-0.5, 4.5))]
    table = [(3.0, 2.5, 0.025), (3.0, 3.3, 0.025), (3.8, 2.5, 0.025), (3.8, 3.3, 0.025)]
    return Scene(walls=walls, posts=table + [(5.0, -1.0, 0.08)])
