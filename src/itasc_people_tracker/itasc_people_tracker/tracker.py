"""The people-tracking pipeline (docs/reference_task.md): scan -> background -> VBC -> (S)JPDAF -> tracks.

:class:`PeopleTracker` is pure (no ROS): :meth:`PeopleTracker.step` takes one
scan as arrays with its stamp and returns a :class:`TrackerOutput`. Steps:

1. clean the ranges (``nan``/``-inf``/below ``range_min`` = unusable,
   ``+inf``/above ``range_max`` = no return) and check the scan geometry;
2. foreground beams from the :class:`~.background.BackgroundModel`;
3. foreground points to ``world`` through ``scanner_pose``; points on the
   robots' links at their current pose (:class:`~.robot_mask.RobotMask`, set
   with :meth:`PeopleTracker.set_robot_mask`: a moving arm is foreground but
   never background) and inside the optional ``ignore_regions`` (world circles
   of fixed objects) are dropped, so no track is born there, while the beams
   still count as occluders in step 4; so are isolated points, those with no
   other foreground point within ``isolation_radius`` (a spurious return of
   the scanner: dust, a mixed pixel, a reflection); the rest are clustered by
   :class:`~.vbc.VariationalClustering`, warm-started from the tracks'
   predictions; a cluster centre is moved away from the scanner by
   ``surface_offset`` because the scanner sees the front of the legs, while a
   person's position is the torso centre;
4. each track's detection probability from visibility: outside the field of
   view or range, or behind nearer returns (occluded), it is small, so the
   filters coast through occlusions and keep their id;
5. association and update with the JPDAF (Kalman) or the sample-based JPDAF
   (particles), ``method`` selects;
6. track birth from unassociated clusters (tentative until ``confirm_hits``
   detections and ``confirm_min_travel`` of walking, which keeps new static
   objects out), death after misses while visible, after ``max_coast`` unseen,
   or when the person-count posterior (:mod:`.person_count`) is confident there
   are fewer persons than tracks;
7. the background learns from the scan, except on beams that hit tracked
   persons who have walked (so a person who then stands still is not absorbed).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial import cKDTree
from scipy.stats import chi2

from .background import BackgroundConfig, BackgroundModel, looks_like_leg_pair
from .jpdaf import KalmanBank, jpdaf_step
from .person_count import CountConfig, PersonCount
from .sjpdaf import ParticleBank, sjpdaf_step
from .vbc import VariationalClustering, VBCConfig

if TYPE_CHECKING:
    from .robot_mask import RobotMask


@dataclass
class TrackerConfig:
    """Parameters of the pipeline (the sub-models have their own dataclasses).

    method: "jpdaf" (Kalman filters) or "sjpdaf" (particle filters).
    scanner_pose: [x, y, z, yaw] of the scanner in world [m, rad].
    process_noise: q of the constant-velocity model [m^2/s^3]; larger follows turns faster.
    measurement_std: std of a person cluster's centre [m].
    gate_probability: P_G, sets the chi-square gate.
    detection_probability: P_D of a visible person; occluded_detection_probability when occluded.
    clutter_density: lambda, false clusters per square metre per scan [1/m^2].
    surface_offset: shift of a cluster centre away from the scanner to the torso centre [m].
    min_cluster_points, birth_min_points: points a cluster needs to be a measurement / start a track.
    confirm_hits, confirm_min_travel: detections [scans] and distance walked [m] to confirm a track.
    tentative_max_misses: consecutive misses [scans] that end a tentative track.
    delete_visible_miss: time unseen while visible that ends a confirmed track [s].
    stop_time: a track missed while visible may have stopped walking: each such scan keeps its motion
        with probability ``exp(-dt / stop_time)`` and mixes in a stop (0: never) [s]. A walker whose
        track loses his legs has usually changed his motion, and a track coasting on at walking speed
        towards a robot makes it retreat from nobody.
    max_coast: time unseen (occluded) that ends a confirmed track [s].
    delete_gone: time unseen that ends a track predicted outside the field of view or behind a wall [s].
    max_position_std: a track whose position std exceeds this is ended [m].
    merge_distance, merge_time: two tracks closer than this for this long are merged [m, s].
    merge_separation: two tracks detected on clusters at least this far apart are two people passing
        close, not one person tracked twice, and are not merged [m]. About 2.5 ``measurement_std``:
        nearer clusters may be one person's; on the safe side, since a person tracked twice is still
        kept away from, a person merged into another is not.
    stride_length: two single-leg clusters at most this far apart with a track's prediction between them
        (nearer their midpoint than either) are that person's legs mid-stride: one measurement at the
        midpoint [m]. A brisk walk's step at the scanner's height; 0 takes every cluster as it is.
    protect_radius: beams within this of a walked track are not learned as background [m].
    point_spacing: foreground points closer than this along the scan are thinned out [m], so a
        person close to the scanner (hundreds of points) weighs as much evidence as one far away
        and the VBC prior on a person's size keeps both legs in one cluster at every range.
    isolation_radius: a foreground point with no other foreground point within this is a spurious
        return and dropped [m]. A person is two legs 0.1-0.5 m apart, each hit by
        ``2 r_leg / (R dtheta)`` beams at range R (at 0.5 degree steps still one per leg at 12 m),
        so a person always has a neighbour within 0.4 m, while the scanner's isolated false
        returns (about 2 a scan over 100 m^2) rarely do. 0 keeps every point.
    ignore_regions: circles (x, y, r) in world [m] whose foreground points are not persons
        (fixed objects; the robots are masked by their links, :meth:`PeopleTracker.set_robot_mask`);
        a track that walks in coasts and dies as when occluded. See :func:`regions_from_flat`
        for the ROS parameter's flat form.
    """

    method: str = "jpdaf"
    scanner_pose: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    process_noise: float = 0.5
    measurement_std: float = 0.08
    gate_probability: float = 0.999
    detection_probability: float = 0.9
    occluded_detection_probability: float = 0.05
    clutter_density: float = 0.02
    surface_offset: float = 0.05
    min_cluster_points: int = 2
    birth_min_points: int = 3
    birth_velocity_std: float = 1.0
    confirm_hits: int = 5
    confirm_min_travel: float = 0.2
    tentative_max_misses: int = 3
    delete_visible_miss: float = 0.6
    stop_time: float = 0.3
    max_coast: float = 3.0
    delete_gone: float = 0.2
    max_position_std: float = 1.0
    merge_distance: float = 0.4
    merge_time: float = 0.5
    merge_separation: float = 0.2
    stride_length: float = 0.8
    protect_radius: float = 0.45
    n_particles: int = 200
    max_exact_events: int = 2000
    k_best: int = 64
    max_gap: float = 2.0
    point_spacing: float = 0.03
    isolation_radius: float = 0.4
    count_deletion: bool = False
    ignore_regions: tuple[tuple[float, float, float], ...] = ()
    background: BackgroundConfig = field(default_factory=BackgroundConfig)
    clustering: VBCConfig = field(default_factory=VBCConfig)
    count: CountConfig = field(default_factory=CountConfig)


@dataclass
class TrackEstimate:
    """A person: position and velocity in world with covariances."""

    track_id: int
    position: np.ndarray  # (2,) [m]
    velocity: np.ndarray  # (2,) [m/s]
    position_covariance: np.ndarray  # (2, 2) [m^2]
    velocity_covariance: np.ndarray  # (2, 2) [m^2/s^2]
    confirmed: bool = True


@dataclass
class TrackerOutput:
    """Result of one scan; ``stamp`` is the scan's stamp [s]."""

    stamp: float
    tracks: list[TrackEstimate]
    removed: list[int]
    closest: TrackEstimate | None
    person_count: int
    count_posterior: np.ndarray
    n_foreground: int = 0
    clusters: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    learning: bool = False
    processed: bool = True
    warnings: list[str] = field(default_factory=list)
    step_time: float = 0.0
    stats: dict = field(default_factory=dict)


@dataclass
class _Track:
    track_id: int
    born: float
    origin: np.ndarray
    confirmed: bool = False
    hits: int = 1
    misses: int = 0
    last_seen: float = 0.0
    visible_miss: float = 0.0
    travel: float = 0.0
    close_time: float = 0.0
    detection_probability: float = 0.9
    public_id: int = 0
    wide_hits: int = 0  # detections as a person-wide cluster (two legs), not a narrow post

    def person_like(self, min_travel: float) -> bool:
        return self.confirmed or self.travel >= min_travel or self.wide_hits > 0


@dataclass(frozen=True)
class ScanGeometry:
    n_beams: int
    angle_min: float
    angle_increment: float
    range_max: float


class PeopleTracker:
    """Background subtraction, VBC, (S)JPDAF and person count over a stream of scans."""

    def __init__(self, config: TrackerConfig | None = None):
        self.config = config or TrackerConfig()
        if self.config.method not in ("jpdaf", "sjpdaf"):
            raise ValueError(f"method must be 'jpdaf' or 'sjpdaf', got {self.config.method!r}")
        self.config.ignore_regions = _checked_regions(self.config.ignore_regions)
        self.reference = np.array(self.config.scanner_pose[:2], dtype=float)
        self.robot_mask: RobotMask | None = None
        self.gate = float(chi2.ppf(self.config.gate_probability, df=2))
        self._reset()

    # ------------------------------------------------------------------ state
    def _reset(self) -> None:
        c = self.config
        if c.method == "jpdaf":
            self.bank = KalmanBank(c.process_noise, c.measurement_std)
        else:
            self.bank = ParticleBank(c.process_noise, c.measurement_std, c.n_particles)
        self.tracks: dict[int, _Track] = {}
        self.next_id = getattr(self, "next_id", 1)  # internal keys, tentative tracks included
        # public ids (person_<id>) are given at confirmation, consecutive and never reused
        self.next_public_id = getattr(self, "next_public_id", 1)
        self.background: BackgroundModel | None = None
        self.geometry: ScanGeometry | None = None
        self.vbc = VariationalClustering(c.clustering)
        self.count = PersonCount(c.count)
        self.last_stamp: float | None = None

    def set_reference(self, xy: np.ndarray) -> None:
        """The point (world x, y) the closest person is measured from."""
        self.reference = np.asarray(xy, dtype=float)[:2].copy()

    def set_scanner_pose(self, pose: tuple[float, float, float, float]) -> None:
        self.config.scanner_pose = tuple(float(v) for v in pose)

    def set_ignore_regions(self, regions: tuple[tuple[float, float, float], ...]) -> None:
        """Replace the ignore regions (checked as by :func:`regions_from_flat`); tracks are kept."""
        self.config.ignore_regions = _checked_regions(regions)

    def set_robot_mask(self, mask: RobotMask | None) -> None:
        """Drop the scan points on the robots' links (``mask``'s current joint positions); None: none."""
        self.robot_mask = mask

    def _scanner_transform(self) -> tuple[np.ndarray, np.ndarray]:
        x, y, _, yaw = self.config.scanner_pose
        c, s = np.cos(yaw), np.sin(yaw)
        return np.array([[c, -s], [s, c]]), np.array([x, y])

    # ------------------------------------------------------------------ outputs
    def _estimate(self, tid: int) -> TrackEstimate:
        x, P = self.bank.mean_cov(tid)
        tr = self.tracks[tid]
        return TrackEstimate(tr.public_id, x[:2].copy(), x[2:].copy(), P[:2, :2].copy(), P[2:, 2:].copy(), tr.confirmed)

    def _output(self, stamp: float, removed: list[int], warnings: list[str], processed: bool, **kw) -> TrackerOutput:
        tracks = [self._estimate(t) for t, tr in self.tracks.items() if tr.confirmed]
        closest = None
        if tracks:
            d = [np.linalg.norm(t.position - self.reference) for t in tracks]
            closest = tracks[int(np.argmin(d))]
        return TrackerOutput(
            stamp=stamp,
            tracks=tracks,
            removed=removed,
            closest=closest,
            person_count=self.count.estimate,
            count_posterior=self.count.posterior.copy(),
            learning=self.background is not None and self.background.learning,
            processed=processed,
            warnings=warnings,
            **kw,
        )

    def _drop(self, tid: int, removed: list[int]) -> None:
        tr = self.tracks.pop(tid)
        self.bank.remove(tid)
        if tr.confirmed:
            removed.append(tr.public_id)

    # ------------------------------------------------------------------ input checks
    def _clean(
        self,
        ranges: np.ndarray,
        angle_min: float,
        angle_max: float | None,
        angle_increment: float,
        range_min: float,
        range_max: float,
        warnings: list[str],
    ) -> tuple[np.ndarray, ScanGeometry] | None:
        r = np.asarray(ranges, dtype=float).ravel()
        if r.size == 0:
            warnings.append("empty scan: ignored")
            return None
        if not (np.isfinite(angle_increment) and abs(angle_increment) > 1e-9 and np.isfinite(angle_min)):
            warnings.append(
                f"unusable scan angles: angle_increment {angle_increment}, angle_min {angle_min}; scan ignored"
            )
            return None
        if angle_max is not None and not np.isfinite(angle_max):
            warnings.append(f"unusable scan angles: angle_max {angle_max}; scan ignored")
            return None
        if angle_max is not None:
            expected = int(round((angle_max - angle_min) / angle_increment)) + 1
            if abs(expected - r.size) > 1:
                warnings.append(
                    f"ranges do not match the angles: {r.size} ranges but the angles give {expected} beams "
                    f"(angle_min {angle_min:.4f}, angle_max {angle_max:.4f}, "
                    f"increment {angle_increment:.6f}); scan ignored"
                )
                return None
        if not (np.isfinite(range_max) and range_max > 0.0):
            warnings.append(f"unusable range_max: {range_max}; scan ignored")
            return None
        rmin = range_min if np.isfinite(range_min) and range_min >= 0.0 else 0.0
        bad = np.isnan(r) | (r < rmin) | (r == -np.inf)
        n_bad = int(bad.sum())
        out = np.where(r > range_max, np.inf, r)
        out[bad] = np.nan
        if n_bad:
            first = int(np.flatnonzero(bad)[0])
            warnings.append(
                f"unusable ranges: {n_bad} of {r.size} (NaN, negative or below range_min; first ranges[{first}] = "
                f"{r[first]}), treated as missing"
            )
        return out, ScanGeometry(r.size, float(angle_min), float(angle_increment), float(range_max))

    # ------------------------------------------------------------------ the step
    def step(
        self,
        stamp: float,
        ranges: np.ndarray,
        angle_min: float,
        angle_increment: float,
        range_min: float = 0.0,
        range_max: float = 8.0,
        angle_max: float | None = None,
    ) -> TrackerOutput:
        """Process one scan taken at ``stamp`` [s] (the scan's header stamp)."""
        t0 = time.perf_counter()
        c = self.config
        warnings: list[str] = []
        removed: list[int] = []
        if not np.isfinite(stamp):
            warnings.append(f"unusable stamp: {stamp}; scan ignored")
            return self._output(float("nan"), removed, warnings, False)
        cleaned = self._clean(ranges, angle_min, angle_max, angle_increment, range_min, range_max, warnings)
        if cleaned is None:
            return self._output(stamp, removed, warnings, False)
        r, geom = cleaned
        if self.geometry is not None and geom != self.geometry:
            warnings.append(f"scan geometry changed: {self.geometry} -> {geom}; background and tracks restarted")
            for tid in list(self.tracks):
                self._drop(tid, removed)
            self._reset()
        if self.last_stamp is not None:
            dt = stamp - self.last_stamp
            if dt <= 0.0:
                if dt < -1.0:
                    warnings.append(f"time jumped back: by {-dt:.2f} s; tracker restarted")
                    for tid in list(self.tracks):
                        self._drop(tid, removed)
                    self._reset()
                else:
                    warnings.append(f"stamp not increasing: {stamp:.3f} after {self.last_stamp:.3f}; scan ignored")
                    return self._output(stamp, removed, warnings, False)
        if self.geometry is None:
            self.geometry = geom
            self.background = BackgroundModel(geom.n_beams, geom.range_max, c.background)
            self.background.angles = geom.angle_min + geom.angle_increment * np.arange(geom.n_beams)
        dt = 0.0 if self.last_stamp is None else stamp - self.last_stamp
        if dt > c.max_gap:
            warnings.append(f"gap in the scans: {dt:.2f} s since the previous one")
        self.last_stamp = stamp
        bg = self.background
        assert bg is not None
        angles = geom.angle_min + geom.angle_increment * np.arange(geom.n_beams)

        # predict
        if dt > 0.0:
            self.bank.predict(dt)
            self.count.predict(dt)
        Rw, tw = self._scanner_transform()
        ids = list(self.tracks)
        pred = np.array([self.bank.mean_cov(t)[0][:2] for t in ids]).reshape(-1, 2)

        # foreground points and clusters
        t_fg = time.perf_counter()
        fg = bg.foreground(r)
        n_fg = int(fg.sum())
        pts_s = np.stack([r[fg] * np.cos(angles[fg]), r[fg] * np.sin(angles[fg])], axis=1)
        pts_w = pts_s @ Rw.T + tw
        n_in_fg = len(pts_w)
        pts_w = pts_w[outside_regions(pts_w, c.ignore_regions)]
        n_ignored = n_in_fg - len(pts_w)
        n_robot = 0
        if self.robot_mask is not None and len(pts_w):
            on_robot = self.robot_mask.covers(pts_w, c.scanner_pose[2])
            pts_w = pts_w[~on_robot]
            n_robot = int(on_robot.sum())
        n_before = len(pts_w)
        pts_w = pts_w[accompanied(pts_w, c.isolation_radius)]
        n_isolated = n_before - len(pts_w)
        Z = np.zeros((0, 2))
        counts = np.zeros(0)
        wide = np.zeros(0, dtype=bool)
        pts_w = thin_points(pts_w, c.point_spacing)
        if len(pts_w):
            cl = self.vbc.fit(pts_w, init_means=pred if len(pred) else None)
            ok = np.flatnonzero(cl.counts >= c.min_cluster_points)
            Z, counts = cl.means[ok], cl.counts[ok]
            wide = np.array([looks_like_leg_pair(pts_w[cl.labels == k], c.background) for k in ok], dtype=bool)
            Z, counts, wide = pair_strides(Z, counts, wide, pred, c.stride_length)
            if len(Z):
                away = Z - tw
                away /= np.maximum(np.linalg.norm(away, axis=1, keepdims=True), 1e-6)
                Z = Z + c.surface_offset * away

        # visibility -> detection probability per track
        pd = np.array([self._detection_probability(p, r, fg, geom, Rw, tw) for p in pred])
        for tid, p in zip(ids, pd, strict=True):
            self.tracks[tid].detection_probability = p

        t_assoc = time.perf_counter()
        # association and update
        stats: dict = {}
        if ids:
            step_fn = jpdaf_step if c.method == "jpdaf" else sjpdaf_step
            clutter = max(c.clutter_density, 1e-6)
            beta, stats = step_fn(
                self.bank, ids, Z, pd, self.gate, c.gate_probability, clutter, c.max_exact_events, c.k_best
            )
        else:
            beta = np.zeros((0, len(Z) + 1))

        # track management
        detected_on: dict[int, int] = {}  # track -> the cluster it was most probably detected on
        for i, tid in enumerate(ids):
            tr = self.tracks[tid]
            x, P = self.bank.mean_cov(tid)
            tr.travel = max(tr.travel, float(np.linalg.norm(x[:2] - tr.origin)))
            if 1.0 - beta[i, 0] > 0.5:
                detected_on[tid] = int(np.argmax(beta[i, 1:]))
                if wide[int(np.argmax(beta[i, 1:]))]:
                    tr.wide_hits += 1
                tr.hits += 1
                tr.misses = 0
                tr.last_seen = stamp
                tr.visible_miss = 0.0
            else:
                tr.misses += 1
                if pd[i] >= 0.5 * c.detection_probability:
                    tr.visible_miss += dt
                    if c.stop_time > 0.0:
                        self.bank.may_have_stopped(tid, math.exp(-dt / c.stop_time))
            if not tr.confirmed:
                if tr.misses > c.tentative_max_misses:
                    self._drop(tid, removed)
                    continue
                if tr.hits >= c.confirm_hits and (
                    tr.travel >= c.confirm_min_travel or tr.wide_hits >= c.confirm_hits
                ):
                    tr.confirmed = True
                    tr.public_id = self.next_public_id
                    self.next_public_id += 1
            else:
                std = float(np.sqrt(np.max(np.linalg.eigvalsh(P[:2, :2]))))
                if (
                    tr.visible_miss > c.delete_visible_miss
                    or stamp - tr.last_seen > c.max_coast
                    or std > c.max_position_std
                    or pd[i] < 0.02 and stamp - tr.last_seen > c.delete_gone
                ):
                    self._drop(tid, removed)
        self._merge(stamp, dt, removed, detected_on, Z)

        # births from clusters no track explains
        explained = beta[:, 1:].sum(axis=0) if len(ids) else np.zeros(len(Z))
        for j in range(len(Z)):
            if explained[j] < 0.2 and counts[j] >= c.birth_min_points:
                if any(
                    np.linalg.norm(self.bank.mean_cov(tid)[0][:2] - Z[j]) < c.merge_distance for tid in self.tracks
                ):
                    continue
                tid = self.next_id
                self.next_id += 1
                self.bank.add(tid, Z[j], c.birth_velocity_std)
                self.tracks[tid] = _Track(
                    tid, born=stamp, origin=Z[j].copy(), last_seen=stamp, wide_hits=int(wide[j])
                )

        # person count, and deaths/confirmations it is confident about
        confirmed = [t for t, tr in self.tracks.items() if tr.confirmed]
        self.count.update(len(Z), np.array([self.tracks[t].detection_probability for t in confirmed]))
        post = self.count.posterior
        if c.count_deletion and confirmed and post[: len(confirmed)].sum() > 0.95:
            stale = max(confirmed, key=lambda t: stamp - self.tracks[t].last_seen)
            if stamp - self.tracks[stale].last_seen > 0.3:
                self._drop(stale, removed)

        t_learn = time.perf_counter()
        # background learning, protecting tracks that look like persons
        protect = np.zeros(geom.n_beams, dtype=bool)
        walked = [
            self.bank.mean_cov(t)[0][:2] for t, tr in self.tracks.items() if tr.person_like(c.confirm_min_travel)
        ]
        valid = np.isfinite(r)
        if walked and valid.any():
            pw = np.stack([r[valid] * np.cos(angles[valid]), r[valid] * np.sin(angles[valid])], axis=1) @ Rw.T + tw
            d = np.linalg.norm(pw[:, None, :] - np.array(walked)[None, :, :], axis=2).min(axis=1)
            protect[np.flatnonzero(valid)[d < c.protect_radius]] = True
        bg.update(r, dt, protect)

        t_end = time.perf_counter()
        stats = dict(stats)
        stats["ignored_points"] = n_ignored
        stats["robot_points"] = n_robot
        stats["isolated_points"] = n_isolated
        # where the time goes [s]: foreground + clustering, association + track management, learning
        stats["time_detection"] = t_assoc - t_fg
        stats["time_tracking"] = t_learn - t_assoc
        stats["time_background_update"] = t_end - t_learn
        return self._output(
            stamp,
            removed,
            warnings,
            True,
            n_foreground=n_fg,
            clusters=Z,
            step_time=time.perf_counter() - t0,
            stats=stats,
        )

    def _detection_probability(
        self, p_world: np.ndarray, r: np.ndarray, fg: np.ndarray, geom: ScanGeometry, Rw: np.ndarray, tw: np.ndarray
    ) -> float:
        c = self.config
        ps = Rw.T @ (p_world - tw)
        rng = float(np.hypot(ps[0], ps[1]))
        bearing = float(np.arctan2(ps[1], ps[0]))
        k = (bearing - geom.angle_min) / geom.angle_increment
        if rng > geom.range_max - 0.3 or k < 0 or k > geom.n_beams - 1:
            return 0.01
        def hidden(lateral: float, by_background: bool) -> bool:
            half = max(1, int(np.ceil(np.arctan2(lateral, max(rng, 0.1)) / abs(geom.angle_increment))))
            sl = slice(max(0, int(k) - half), min(geom.n_beams, int(k) + half + 1))
            window, fgw = r[sl], fg[sl]
            ok = ~np.isnan(window)
            nearer = bool(ok.any()) and bool(np.all(window[ok] < rng - 0.35))
            return nearer and (not by_background or not bool(np.any(fgw[ok])))

        if hidden(0.2, False):
            # behind static scene as wide as a wall: the person has left the room, not stepped
            # behind a post or another person
            return 0.01 if hidden(0.6, True) else c.occluded_detection_probability
        return c.detection_probability

    def _merge(
        self, stamp: float, dt: float, removed: list[int], detected_on: dict[int, int], Z: np.ndarray
    ) -> None:
        """Two tracks that sit on one person for merge_time: keep the older one.

        Two tracks closer than ``merge_distance`` sit on one person unless this scan detected them on two
        clusters of ``Z`` (world, [m]) at least ``merge_separation`` apart (``detected_on``: track ->
        cluster index): then they are two people passing close.
        """
        c = self.config
        ids = sorted(self.tracks)
        if len(ids) < 2:
            return
        pos = np.array([self.bank.mean_cov(t)[0][:2] for t in ids])
        d = np.linalg.norm(pos[:, None] - pos[None], axis=2)
        close = set()
        for a in range(len(ids)):
            for b in range(a + 1, len(ids)):
                ja, jb = detected_on.get(ids[a], -1), detected_on.get(ids[b], -1)
                two = ja >= 0 and jb >= 0 and float(np.linalg.norm(Z[ja] - Z[jb])) >= c.merge_separation
                if d[a, b] < c.merge_distance and not two:
                    close.add(ids[b])  # ids are increasing: b is the younger track
        for tid, tr in list(self.tracks.items()):
            if tid in close:
                tr.close_time += dt
                if tr.close_time > c.merge_time or not tr.confirmed:
                    self._drop(tid, removed)
            else:
                # two tracks on one person drift apart now and then: forget slowly, not at once
                tr.close_time = max(0.0, tr.close_time - 0.5 * dt)



def pair_strides(Z: np.ndarray, counts: np.ndarray, wide: np.ndarray, pred: np.ndarray,
                 stride: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One walker's two legs, split into two clusters mid-stride, as one measurement between them.

    ``Z`` (N x 2, world [m]) are the cluster centres with their point ``counts`` and whether each is
    ``wide`` (looks like a leg pair; a leg seen obliquely may too); ``pred`` (M x 2) the tracks'
    predicted positions. For each track, of the clusters whose nearest prediction is its own, the pair
    at most ``stride`` [m] apart
    whose midpoint is nearer the prediction than either cluster and nearest it of all such pairs
    becomes one cluster at the midpoint (a leg pair: ``wide``). A cluster joins at most one pair; a
    cluster on a person of its own is nearer its track's prediction than any midpoint and stays.
    Returns the new ``(Z, counts, wide)``; unchanged when ``stride`` is 0 or no pair qualifies.
    """
    if stride <= 0.0 or len(Z) < 2 or len(pred) == 0:
        return Z, counts, wide
    d = np.linalg.norm(Z[:, None] - pred[None], axis=2)  # cluster x track
    owner = np.argmin(d, axis=1)
    used = np.zeros(len(Z), dtype=bool)
    pairs: list[tuple[int, int]] = []
    for j, p in enumerate(pred):
        mine = [int(a) for a in np.flatnonzero((owner == j) & ~used)]
        best, best_d = None, np.inf
        for ia, a in enumerate(mine):
            for b in mine[ia + 1:]:
                if np.linalg.norm(Z[a] - Z[b]) > stride:
                    continue
                dm = float(np.linalg.norm(0.5 * (Z[a] + Z[b]) - p))
                if dm < min(d[a, j], d[b, j]) and dm < best_d:
                    best, best_d = (a, b), dm
        if best is not None:
            used[list(best)] = True
            pairs.append(best)
    if not pairs:
        return Z, counts, wide
    keep = ~used
    a, b = np.array(pairs).T
    return (np.vstack([Z[keep], 0.5 * (Z[a] + Z[b])]), np.concatenate([counts[keep], counts[a] + counts[b]]),
            np.concatenate([wide[keep], np.ones(len(pairs), dtype=bool)]))


def thin_points(points: np.ndarray, spacing: float) -> np.ndarray:
    """Keep points (in beam order) at least ``spacing`` apart from the previously kept one."""
    if len(points) < 2 or spacing <= 0.0:
        return points
    keep = [0]
    last = points[0]
    for i in range(1, len(points)):
        if abs(points[i, 0] - last[0]) + abs(points[i, 1] - last[1]) >= spacing:
            keep.append(i)
            last = points[i]
    return points[keep]


def accompanied(points: np.ndarray, radius: float) -> np.ndarray:
    """Mask of the ``points`` (N x 2) [m] with at least one other point within ``radius`` [m].

    ``radius <= 0`` keeps every point.
    """
    if radius <= 0.0 or len(points) == 0:
        return np.ones(len(points), dtype=bool)
    if len(points) == 1:
        return np.zeros(1, dtype=bool)
    d, _ = cKDTree(points).query(points, k=2, distance_upper_bound=radius)
    return np.isfinite(d[:, 1])


def outside_regions(points: np.ndarray, regions: tuple[tuple[float, float, float], ...]) -> np.ndarray:
    """Mask of the ``points`` (N x 2, world) outside every circle (x, y, r) of ``regions``.

    A point on a circle's boundary counts as inside.
    """
    keep = np.ones(len(points), dtype=bool)
    for x, y, r in regions:
        keep &= (points[:, 0] - x) ** 2 + (points[:, 1] - y) ** 2 > r * r
    return keep


def regions_from_flat(values) -> tuple[tuple[float, float, float], ...]:
    """Circles from the flat ROS parameter form ``[x1, y1, r1, x2, y2, r2, ...]`` (world, metres).

    ROS parameters cannot be nested lists, hence the flat form. Raises
    ``ValueError`` saying what is wrong: not numbers, a length that is not a
    multiple of 3, non-finite values or a radius that is not positive.
    """
    try:
        a = [float(v) for v in values]
    except (TypeError, ValueError) as e:
        raise ValueError(f"ignore_regions must be numbers [x, y, r, ...], got {values!r}") from e
    if len(a) % 3:
        raise ValueError(f"ignore_regions must be triples [x, y, r, ...]: {len(a)} numbers given")
    return _checked_regions(tuple((a[i], a[i + 1], a[i + 2]) for i in range(0, len(a), 3)))


def _checked_regions(regions) -> tuple[tuple[float, float, float], ...]:
    out = []
    for reg in regions:
        x, y, r = (float(v) for v in reg)
        if not (np.isfinite(x) and np.isfinite(y) and np.isfinite(r)) or r <= 0.0:
            raise ValueError(f"ignore_regions: circle ({x}, {y}, r={r}) needs finite values and r > 0")
        out.append((x, y, r))
    return tuple(out)
