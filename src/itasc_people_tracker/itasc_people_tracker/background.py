"""Probabilistic background subtraction on a 2D laser scan (docs/reference_task.md, step 1).

Each beam ``b`` keeps a histogram over range bins (plus one "no return" bin) that
approximates the density ``p(r | environment, b)`` of the static scene. A reading
``r`` on beam ``b`` is compared with the density of a person's return,
``p(r | person) = foreground_density``, so by Bayes' rule

.. math::

    P(\\text{env} \\mid r, b) = \\frac{\\pi_e\\, p(r \\mid \\text{env}, b)}
        {\\pi_e\\, p(r \\mid \\text{env}, b) + (1 - \\pi_e)\\, p(r \\mid \\text{person})}

and the beam is foreground when ``P(env | r, b) < threshold``. The histograms
are running averages of the bin indicator, so their mass in a bin is the
fraction of recent time the beam returned there; mass that free space has
cleared is not renormalised onto the other bins (it is unknown, not environment).

Learning (online, no map needed):

* **start-up phase**: during the first ``startup_scans`` every reading is
  averaged into its beam's histogram with weight ``1 / (k + 1)``;
* **slow adaptation**: afterwards each scan adds weight ``dt / adaptation_time``
  (an exponential forgetting with that time constant), so furniture that is moved
  and left becomes background after a while. Beams whose return lies near a
  tracked person (``protect`` points) are *not* adapted: a person who stands
  still for minutes is never absorbed while tracked;
* **free space**: a beam that returns at range ``r`` has passed through every
  shorter range, so mass of the histogram bins well in front of ``r`` decays
  with time constant ``free_space_time``. Someone standing in the scene during
  the start-up phase is forgotten soon after they walk away.

Static leg-like clutter (table legs, posts) is present in the start-up phase and
keeps returning at the same range, so it is background. A person who already
stands in the scene during the start-up phase looks static too; what tells them
apart is the width: a post or a table leg is one narrow object (< ``max_clutter_width``),
a standing person is two legs side by side, 0.18-0.55 m wide in all. Such person-shaped
objects, seen in enough start-up scans, are released from the model at its end
(:func:`person_shaped_objects`); their beams relearn quickly what lies behind
once the person has walked away. To tolerate the edge
beams of thin objects, a beam also accepts the environment densities of its
``beam_neighbours`` neighbours on either side.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class BackgroundConfig:
    """Parameters of :class:`BackgroundModel`.

    threshold: a beam is foreground when P(env | r) is below this [probability].
        Raise it to find people standing close to walls, lower it to suppress clutter.
    prior_environment: pi_e, the prior probability that a beam hits the static scene.
    foreground_density: p(r | person) [1/m]. With pi_e = 0.5 a bin becomes background once
        about ``foreground_density * bin_size * 2`` of a beam's recent returns fell into it
        (0.2 by default: about 25 s of standing still with the default adaptation_time).
    bin_size: range resolution of the per-beam histograms [m]; about 2 sigma of the range noise.
    startup_scans: length of the start-up phase [scans].
    adaptation_time: time constant of the slow adaptation after start-up [s].
    free_space_time: time constant with which seeing through a range bin clears it [s].
    free_space_margin: a bin is cleared only when the return is this much farther [m].
    beam_neighbours: neighbouring beams (each side) whose density a beam also accepts.
    release_persons: release person-shaped objects at the end of the start-up phase.
    max_clutter_width, max_person_width: objects narrower than the first are clutter, those
        up to the second may be a standing person [m].
    relearn_time: learning time constant of released beams (little mass left) [s].
    release_fraction: a person-shaped object must be seen in this fraction of the start-up scans.
    """

    threshold: float = 0.5
    prior_environment: float = 0.5
    foreground_density: float = 2.0
    bin_size: float = 0.05
    startup_scans: int = 25
    adaptation_time: float = 120.0
    free_space_time: float = 1.5
    free_space_margin: float = 0.25
    beam_neighbours: int = 1
    release_persons: bool = True
    max_clutter_width: float = 0.18
    max_person_width: float = 0.55
    relearn_time: float = 1.0
    release_fraction: float = 0.2


class BackgroundModel:
    """Per-beam histogram model of the static environment, learned online."""

    def __init__(self, n_beams: int, range_max: float, config: BackgroundConfig | None = None):
        if n_beams <= 0 or not np.isfinite(range_max) or range_max <= 0.0:
            raise ValueError(f"need n_beams > 0 and a positive finite range_max, got {n_beams}, {range_max}")
        self.config = config or BackgroundConfig()
        self.n_beams = int(n_beams)
        self.range_max = float(range_max)
        self.n_bins = int(np.ceil(self.range_max / self.config.bin_size)) + 1
        # last column: "no return" (inf, or beyond range_max)
        self.hist = np.zeros((self.n_beams, self.n_bins + 1))
        self._cols = np.arange(self.n_bins + 1)
        self.scans_seen = 0
        self._density: np.ndarray | None = None
        self.angles: np.ndarray | None = None  # set by the owner to enable releasing persons
        # farthest released person per beam: returns beyond it are the scene behind them
        self.released_range = np.full(self.n_beams, np.inf)
        self._cand = np.zeros((self.n_beams, self.n_bins))  # start-up detections of standing persons
        self.released: list[tuple[int, int, float]] = []

    @property
    def learning(self) -> bool:
        """True while the start-up phase lasts (no foreground is reported then)."""
        return self.scans_seen < self.config.startup_scans

    def _bins(self, ranges: np.ndarray, valid: np.ndarray) -> np.ndarray:
        idx = np.full(self.n_beams, self.n_bins, dtype=np.intp)
        r = ranges[valid]
        idx[valid] = np.clip((r / self.config.bin_size).astype(np.intp), 0, self.n_bins - 1)
        return idx

    def _environment_density(self) -> np.ndarray:
        """p(r | env, b) per bin [1/m], smoothed over one bin and max over neighbour beams."""
        if self._density is None:
            p = self.hist[:, : self.n_bins] / self.config.bin_size
            # range noise straddles bin edges: spread each bin over its neighbours
            s = p.copy()
            s[:, 1:] += 0.5 * p[:, :-1]
            s[:, :-1] += 0.5 * p[:, 1:]
            s /= 2.0
            out = s.copy()
            for k in range(1, self.config.beam_neighbours + 1):
                out[k:] = np.maximum(out[k:], s[:-k])
                out[:-k] = np.maximum(out[:-k], s[k:])
            self._density = out
        return self._density

    def _density_at(self, beams: np.ndarray, bins: np.ndarray) -> np.ndarray:
        """p(r | env) [1/m] at the given (beam, bin) pairs: the same smoothing as
        :meth:`_environment_density`, evaluated only where a scan needs it."""
        h = self.hist
        nb = self.n_bins
        lo, hi = np.maximum(bins - 1, 0), np.minimum(bins + 1, nb - 1)
        best = np.zeros(len(beams))
        for off in range(-self.config.beam_neighbours, self.config.beam_neighbours + 1):
            bb = np.clip(beams + off, 0, self.n_beams - 1)
            s = h[bb, bins] + 0.5 * np.where(bins > 0, h[bb, lo], 0.0) + 0.5 * np.where(bins < nb - 1, h[bb, hi], 0.0)
            best = np.maximum(best, s)
        return best / (2.0 * self.config.bin_size)

    def probability_environment(self, ranges: np.ndarray) -> np.ndarray:
        """P(env | r_b) for every beam; beams without a return get 1 (nothing to track there).

        ranges: (n_beams,) [m], ``inf`` = no return, ``nan`` = unusable reading.
        """
        valid = np.isfinite(ranges)
        idx = self._bins(ranges, valid)
        p_env = np.ones(self.n_beams)
        b = np.flatnonzero(valid)
        pe = self.config.prior_environment * self._density_at(b, idx[b])
        pf = (1.0 - self.config.prior_environment) * self.config.foreground_density
        p_env[b] = pe / (pe + pf)
        behind = valid & (ranges > self.released_range + 0.3)
        p_env[behind] = 1.0
        return p_env

    def foreground(self, ranges: np.ndarray) -> np.ndarray:
        """Boolean mask of foreground beams (none while the start-up phase lasts)."""
        if self.learning:
            return np.zeros(self.n_beams, dtype=bool)
        return np.isfinite(ranges) & (self.probability_environment(ranges) < self.config.threshold)

    def update(self, ranges: np.ndarray, dt: float, protect: np.ndarray | None = None) -> None:
        """Learn from one scan.

        ranges: (n_beams,) [m], ``inf`` = no return, ``nan`` = unusable (skipped);
        dt: time since the previous scan [s]; protect: (n_beams,) bool, beams that
        hit a tracked person and must not be learned.
        """
        cfg = self.config
        valid = np.isfinite(ranges)
        usable = ~np.isnan(ranges)
        idx = self._bins(ranges, valid)
        rows = np.arange(self.n_beams)
        if self.learning:
            w = 1.0 / (self.scans_seen + 1.0)
            learn = usable.copy()
        else:
            w = min(1.0, max(dt, 0.0) / cfg.adaptation_time)
            learn = usable if protect is None else usable & ~protect
        w = np.full(self.n_beams, w)
        if not self.learning:
            # released beams (little mass left) learn the scene behind quickly
            fresh = self.hist.sum(axis=1) < 0.5
            w[fresh] = min(1.0, max(dt, 0.0) / cfg.relearn_time)
            # once relearned, a beam's returns are judged by its histogram again
            self.released_range[~fresh] = np.inf
        w = np.where(learn, w, 0.0)
        factor = np.broadcast_to((1.0 - w)[:, None], self.hist.shape)
        # free space in front of each return (the bins it clears never include the return's own bin)
        decay = min(1.0, max(dt, 0.0) / cfg.free_space_time) if self.scans_seen > 0 else 0.0
        if decay > 0.0:
            reach = np.where(valid, ranges - cfg.free_space_margin, np.where(usable, self.range_max, 0.0))
            last = np.clip((reach / cfg.bin_size).astype(np.intp), 0, self.n_bins)
            factor = factor * np.where(self._cols[None, :] < last[:, None], 1.0 - decay, 1.0)
        self.hist *= factor
        self.hist[rows, idx] += w
        self.scans_seen += 1
        self._density = None
        if self.learning and cfg.release_persons and self.angles is not None:
            # a standing person may be hidden by a walker in some scans: look in every start-up scan
            for a, b, rng in person_shaped_objects(np.where(np.isnan(ranges), np.inf, ranges), self.angles, cfg):
                k = min(int(rng / cfg.bin_size), self.n_bins - 1)
                self._cand[a : b + 1, max(0, k - 1) : k + 2] += 1.0
        if self.scans_seen == cfg.startup_scans and cfg.release_persons and self.angles is not None:
            self.release(self._persistent_candidates())

    def _persistent_candidates(self) -> list[tuple[int, int, float]]:
        """(beam, beam, range) of person-shaped objects seen in ``release_fraction`` of the start-up scans."""
        thr = max(1.0, self.config.release_fraction * self.config.startup_scans)
        beams, bins = np.nonzero(self._cand >= thr)
        return [(int(b), int(b), (k + 0.5) * self.config.bin_size) for b, k in zip(beams, bins, strict=True)]

    def release(self, objects: list[tuple[int, int, float]]) -> None:
        """Forget the given objects (first beam, last beam, range [m]): their ranges become foreground."""
        cfg = self.config
        nb = cfg.beam_neighbours
        for a, b, rng in objects:
            k0 = max(0, int((rng - 0.4) / cfg.bin_size))
            k1 = min(self.n_bins, int((rng + 0.4) / cfg.bin_size) + 1)
            self.hist[max(0, a - nb) : min(self.n_beams, b + nb + 1), k0:k1] = 0.0
            cur = self.released_range[a : b + 1]
            self.released_range[a : b + 1] = np.where(np.isfinite(cur), np.maximum(cur, rng), rng)
        self.released = objects
        self._density = None


def leg_runs(points: np.ndarray, jump: float = 0.08) -> list[tuple[int, int]]:
    """Split points given in beam order where consecutive points are more than ``jump`` apart [m]."""
    if len(points) == 0:
        return []
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    cuts = np.flatnonzero(steps > jump) + 1
    bounds = np.concatenate([[0], cuts, [len(points)]])
    return [(int(a), int(b) - 1) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]


def looks_like_leg_pair(points: np.ndarray, config: BackgroundConfig, footprint: float = 0.03) -> bool:
    """True for two leg-sized runs of points that together are as wide as a person.

    A post, a table leg or a robot's base is one run (one convex object); a
    standing person is two legs, seen as two runs (a gap or a range step between
    them) that are each narrower than ``max_clutter_width`` and together
    between ``max_clutter_width`` and ``max_person_width`` wide.
    """
    runs = leg_runs(points)
    if len(runs) != 2:
        return False
    widths = [np.linalg.norm(points[b] - points[a]) + footprint for a, b in runs]
    total = float(np.linalg.norm(points[runs[1][1]] - points[runs[0][0]])) + footprint
    return max(widths) < config.max_clutter_width and config.max_clutter_width <= total <= config.max_person_width


def person_shaped_objects(
    ranges: np.ndarray, angles: np.ndarray, config: BackgroundConfig
) -> list[tuple[int, int, float]]:
    """Standing persons in a range profile: (first beam, last beam, range [m]).

    The profile is cut into runs of beams whose consecutive points are closer
    than 0.08 m. A person is two leg-sized runs (each narrower than
    ``max_clutter_width``) with a gap below 0.3 m between them, everything
    between them at least 0.3 m farther (the wall seen between the legs) or
    nothing between them (one leg partly behind the other), a depth
    discontinuity of 0.3 m just outside the pair on both sides (the scene behind,
    or an occluder in front), and the pair's total width between
    ``max_clutter_width`` and ``max_person_width`` (:func:`looks_like_leg_pair`).
    """
    fin = np.isfinite(ranges)
    rr = np.where(fin, ranges, 0.0)
    x = np.where(fin, rr * np.cos(angles), np.nan)
    y = np.where(fin, rr * np.sin(angles), np.nan)
    pts = np.stack([x, y], axis=1)
    runs: list[list[int]] = []
    for i in np.flatnonzero(fin):
        if runs and runs[-1][1] == i - 1 and np.hypot(x[i] - x[i - 1], y[i] - y[i - 1]) < 0.08:
            runs[-1][1] = int(i)
        else:
            runs.append([int(i), int(i)])
    step = abs(float(angles[1] - angles[0])) if len(angles) > 1 else 0.0
    near = [float(np.min(ranges[a : b + 1])) for a, b in runs]
    width = [float(np.linalg.norm(pts[b] - pts[a])) + near[k] * step for k, (a, b) in enumerate(runs)]

    def farther(beam: int, than: float) -> bool:
        # a depth discontinuity: the scene behind, or an occluder in front hiding part of a leg
        if beam < 0 or beam >= len(ranges):
            return True
        return bool(not np.isfinite(ranges[beam]) or abs(ranges[beam] - than) > 0.3)

    out = []
    for i, (a, b) in enumerate(runs):
        if width[i] >= config.max_clutter_width:
            continue
        for j in range(i + 1, len(runs)):
            c, d = runs[j]
            if near[j] > near[i] + 0.3:
                continue  # seen between the legs, behind them
            front = min(near[i], near[j])
            if (
                np.linalg.norm(pts[c] - pts[b]) < 0.3
                and width[j] < config.max_clutter_width
                and abs(near[i] - near[j]) < 0.4
                and farther(a - 1, front)
                and farther(d + 1, front)
                and all(near[k] > max(near[i], near[j]) + 0.3 for k in range(i + 1, j))
            ):
                total = float(np.linalg.norm(pts[d] - pts[a])) + front * step
                if config.max_clutter_width <= total <= config.max_person_width:
                    out.append((a, d, float(0.5 * (near[i] + near[j]))))
            break
    return out
