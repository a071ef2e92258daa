"""The vision contour estimator (docs/reference_task.md, the external estimators).

State machine of camera 2's contour estimate:

* **initialise** (once contact is established, or from a seed pixel): cues ->
  integrated map (:mod:`.cues`) -> flood fill with the automatic threshold
  (:mod:`.floodfill`) -> smoothed mask -> its edge -> least-squares natural cubic
  spline (:mod:`.spline`), then refined on the same frame by the knot tracker;
* **track** every following frame with :class:`.knot_tracker.KnotTracker`
  (no re-segmentation), and re-initialise automatically when the tracking
  quality stays low;
* **output** at ``contact_pixel``: the tangent angle of the contour line (rad in
  [-pi/2, pi/2), from +u towards +v), the curvature in 1/m (positive where the
  workpiece is locally convex) and a confidence in [0, 1]; this is the external
  estimate the solver turns into the measurement ``z3 = theta`` and the contour
  extension (docs/reference_task.md, loop a).

Metric scale: a fronto-parallel plane at depth ``Z`` (``working_distance``) maps
lengths by ``f / Z`` px/m, so ``kappa [1/m] = kappa [1/px] * f / Z`` with
``f = sqrt(fx fy)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from .cues import CueModel, compute_cues, integrate_cues, learn_cue_model
from .floodfill import Segmentation, segment, smooth_mask
from .knot_tracker import KnotTracker, TrackerParams, TrackResult
from .spline import NaturalSpline, chord_parameters, fit_natural_spline


@dataclass
class CameraModel:
    """Pinhole intrinsics (pixels) of camera 2."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def from_fov(cls, width: int, height: int, fov_y_deg: float) -> CameraModel:
        f = (height / 2.0) / np.tan(np.radians(fov_y_deg) / 2.0)
        # ROS convention: integer pixel coordinates at pixel centres
        return cls(width, height, f, f, (width - 1) / 2.0, (height - 1) / 2.0)

    @property
    def focal(self) -> float:
        return float(np.sqrt(self.fx * self.fy))

    def project(self, p: np.ndarray) -> np.ndarray:
        """Pixel (u, v) of a point (x, y, z) in the optical frame (z forward)."""
        p = np.asarray(p, dtype=np.float64)
        return np.array([self.cx + self.fx * p[0] / p[2], self.cy + self.fy * p[1] / p[2]])


@dataclass
class ProbeOcclusion:
    """The probe's cylinder in the optical frame, to mask the pixels it hides.

    ``axis_xy``: where the probe axis crosses the plane z = ``depth_range[1]``
    (it is parallel to the optical axis in the paper's set-up); ``radius`` in m.
    """

    axis_xy: tuple[float, float] = (0.0, -0.055)
    radius: float = 0.01
    depth_range: tuple[float, float] = (0.02, 0.175)
    margin_px: float = 3.0

    def mask(self, camera: CameraModel) -> np.ndarray:
        """Bool HxW, True where the probe is (the hull of its end discs, grown by ``margin_px``)."""
        pts = []
        for z in np.linspace(self.depth_range[0], self.depth_range[1], 2):
            c = camera.project(np.array([self.axis_xy[0], self.axis_xy[1], z]))
            r = camera.focal * self.radius / z + self.margin_px
            ang = np.linspace(0, 2 * np.pi, 48, endpoint=False)
            pts.append(np.stack([c[0] + r * np.cos(ang), c[1] + r * np.sin(ang)], axis=1))
        hull_pts = np.vstack(pts)
        # very near discs project far outside the image; clip before the int32 cast
        big = 4.0 * max(camera.width, camera.height)
        hull_pts = np.clip(hull_pts, -big, big)
        hull = cv2.convexHull(np.round(hull_pts).astype(np.int32))
        m = np.zeros((camera.height, camera.width), dtype=np.uint8)
        cv2.fillConvexPoly(m, hull, 1)
        return m.astype(bool)


@dataclass
class EstimatorParams:
    working_distance: float = 0.175  # m, camera to the front plane
    contact_pixel: tuple[float, float] | None = None  # default: image centre
    seed_pixel: tuple[float, float] | None = None  # default: below the contact pixel
    occlusion: ProbeOcclusion | None = field(default_factory=ProbeOcclusion)
    knot_spacing_fraction: float = 0.1  # knot spacing as a fraction of the image width
    min_quality: float = 0.35  # tracking quality below which frames count as bad
    bad_frames_to_reinit: int = 3
    min_mask_pixels: int = 200
    tracker: TrackerParams = field(default_factory=TrackerParams)
    curvature_window: float = 0.5  # averaging window of the curvature, in curvature knot spacings
    curvature_knot_fraction: float = 0.2  # knot spacing of the curvature spline, fraction of the image width
    map_blur: float = 1.5  # px, Gaussian sigma on the integrated cue map before the flood fill


@dataclass
class ContourEstimate:
    """Output of one frame: what /contour/tangent and /contour/path carry."""

    angle: float  # rad in [-pi/2, pi/2)
    curvature: float  # 1/m, positive where convex
    confidence: float  # 0..1
    contact_point: np.ndarray  # (u, v) of the curve point closest to the contact pixel
    path: np.ndarray  # N x 2 pixels along the spline
    knots: np.ndarray  # K x 2
    quality: float
    reinitialised: bool


class ContourEstimator:
    """Initialise from a seed, then track; pure numpy (no ROS)."""

    def __init__(self, camera: CameraModel, params: EstimatorParams | None = None):
        self.params = params or EstimatorParams()
        self.camera = camera
        # the caller's params stay untouched: the knot spacing depends on this camera's width
        tp = replace(self.params.tracker, knot_spacing=max(8.0, self.params.knot_spacing_fraction * camera.width))
        self.tracker = KnotTracker(tp)
        self.occluded = self.params.occlusion.mask(camera) if self.params.occlusion else None
        self.spline: NaturalSpline | None = None
        self.material_side = 1
        self.model: CueModel | None = None
        self.segmentation: Segmentation | None = None
        self.mask: np.ndarray | None = None
        self._previous_intensity: np.ndarray | None = None
        self._bad_frames = 0
        self.last_track: TrackResult | None = None
        self.reinit_count = 0

    # -- geometry -----------------------------------------------------------------
    @property
    def contact_pixel(self) -> np.ndarray:
        c = self.params.contact_pixel
        return np.array(c if c is not None else (self.camera.cx, self.camera.cy), dtype=np.float64)

    @property
    def seed_pixel(self) -> np.ndarray:
        if self.params.seed_pixel is not None:
            return np.array(self.params.seed_pixel, dtype=np.float64)
        c = self.contact_pixel
        return np.array([c[0], min(self.camera.height - 2.0, c[1] + 0.2 * self.camera.height)])

    @property
    def initialised(self) -> bool:
        return self.spline is not None

    def reset(self) -> None:
        self.spline = None
        self._bad_frames = 0

    def _check_image(self, image: np.ndarray) -> None:
        if image.shape[0] != self.camera.height or image.shape[1] != self.camera.width:
            raise ValueError(f"image is {image.shape[1]}x{image.shape[0]}, camera model says "
                             f"{self.camera.width}x{self.camera.height}")

    # -- foreground map used by the tracker (hue/saturation consistency) -----------
    def _consistency(self, cues) -> np.ndarray:
        names = ("hue", "saturation") if cues.has_colour else ("intensity",)
        return integrate_cues(cues, self.model, names)

    # -- initialisation -------------------------------------------------------------
    def initialise(self, image: np.ndarray, seed: tuple[float, float] | None = None) -> bool:
        """Segment from ``seed`` (u, v; default :attr:`seed_pixel`) and fit the spline. True on success."""
        self._check_image(image)
        seed_px = np.asarray(seed if seed is not None else self.seed_pixel, dtype=np.float64)
        h, w = image.shape[:2]
        if not (0 <= seed_px[0] < w and 0 <= seed_px[1] < h):
            raise ValueError(f"seed pixel {seed_px} outside the {w}x{h} image")
        cues = compute_cues(image, self._previous_intensity)
        self._previous_intensity = cues.intensity
        model = learn_cue_model(cues, (seed_px[0], seed_px[1]))
        # pixel noise punches holes into the map that the fill would mistake for valleys
        cue_map = cv2.GaussianBlur(integrate_cues(cues, model), (0, 0), self.params.map_blur)
        seg = segment(cue_map, (seed_px[0], seed_px[1]), excluded=self.occluded,
                      min_pixels=self.params.min_mask_pixels)
        self.segmentation = seg
        if seg.quality <= 0.0:
            self.spline = None
            return False
        mask = smooth_mask(seg.mask, (seed_px[0], seed_px[1]))
        self.mask = mask
        spline = self._spline_from_mask(mask)
        if spline is None:
            self.spline = None
            return False
        self.model = model
        self.material_side = self._material_side(spline, mask)
        fg = self._consistency(cues)
        res = self.tracker.step(spline, fg, self.material_side, self.occluded,
                                search_half_width=2.5 * self.tracker.params.search_half_width, iterations=3)
        self.spline = res.spline if res.spline is not None else spline
        self.last_track = res
        self._bad_frames = 0
        return True

    @staticmethod
    def _material_side(spline: NaturalSpline, mask: np.ndarray) -> int:
        """+1 if the mask (the workpiece) lies on the spline's normal side: a vote over points and offsets."""
        ts, pts = spline.sample(max(2.0, spline.length / 40.0))
        nrm = spline.normal(ts)
        h, w = mask.shape
        votes = 0
        for d in (3.0, 6.0, 10.0):
            for sign in (1.0, -1.0):
                q = np.round(pts + sign * d * nrm).astype(int)
                ok = (q[:, 0] >= 0) & (q[:, 0] < w) & (q[:, 1] >= 0) & (q[:, 1] < h)
                votes += int(sign * np.count_nonzero(mask[q[ok, 1], q[ok, 0]]))
        return 1 if votes >= 0 else -1

    def _spline_from_mask(self, mask: np.ndarray) -> NaturalSpline | None:
        """The edge of the mask (minus the image border and the probe) as a natural spline.

        The closed boundary is cut where it runs along the image border; the
        piece nearest the contact pixel is the workpiece contour; its points
        inside the probe's shadow are dropped and the gap is bridged by the
        chord (the least-squares spline spans it smoothly).
        """
        contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        if not contours:
            return None
        h, w = mask.shape
        occ = self.occluded
        best: tuple[float, np.ndarray] | None = None
        for c in contours:
            pts = c[:, 0, :].astype(np.float64)
            on_border = (pts[:, 0] <= 1) | (pts[:, 0] >= w - 2) | (pts[:, 1] <= 1) | (pts[:, 1] >= h - 2)
            if on_border.all():
                continue
            # rotate the closed polygon so it starts on a border point: pieces are then contiguous
            if on_border.any():
                start = int(np.argmax(on_border))
                pts = np.roll(pts, -start, axis=0)
                on_border = np.roll(on_border, -start)
            pieces = _split_runs(~on_border)
            for lo, hi in pieces:
                piece = pts[lo:hi]
                if occ is not None:
                    keep = ~occ[piece[:, 1].astype(int), piece[:, 0].astype(int)]
                    piece = piece[keep]
                if len(piece) < 10:
                    continue
                d = float(np.min(np.linalg.norm(piece - self.contact_pixel, axis=1)))
                score = d - 0.05 * len(piece)  # prefer near the contact, then long
                if best is None or score < best[0]:
                    best = (score, piece)
        if best is None:
            return None
        piece = best[1]
        t = chord_parameters(piece)
        if t[-1] < 2 * self.tracker.params.knot_spacing / 2:
            return None
        nk = max(2, int(round(t[-1] / self.tracker.params.knot_spacing)) + 1)
        spline = fit_natural_spline(piece, t, np.linspace(0.0, t[-1], nk), smoothing=1e-2)
        return spline.resampled(self.tracker.params.knot_spacing)

    # -- per frame ------------------------------------------------------------------
    def update(self, image: np.ndarray) -> ContourEstimate | None:
        """Track on a new frame; re-initialise when quality stays low. ``None`` = no estimate."""
        self._check_image(image)
        if self.spline is None:
            self.observe(image)
            return None
        reinit = False
        cues = compute_cues(image, appearance_only=True)
        res = self.tracker.step(self.spline, lambda y0, y1, x0, x1: self._consistency(cues.crop(y0, y1, x0, x1)),
                                self.material_side, self.occluded, shape=cues.shape)
        self.last_track = res
        good = res.spline is not None and res.quality >= self.params.min_quality \
            and self._covers_contact(res.spline)
        if good:
            self.spline = res.spline
            self._bad_frames = 0
        else:
            self._bad_frames += 1
            if res.spline is not None and self._covers_contact(res.spline):
                self.spline = res.spline
            if self._bad_frames >= self.params.bad_frames_to_reinit:
                # (re-)initialisation's motion cue compares with the previous frame, still stored
                reinit = self._reinitialise(image)
                if not reinit:
                    self._previous_intensity = cues.intensity
                    return None
        self._previous_intensity = cues.intensity
        return self.current_estimate(reinit)

    def observe(self, image: np.ndarray) -> None:
        """Remember a frame seen while idle (before contact) for the motion cue of the initialisation."""
        self._check_image(image)
        self._previous_intensity = compute_cues(image, appearance_only=True).intensity

    def _covers_contact(self, spline: NaturalSpline) -> bool:
        tc = spline.closest_parameter(self.contact_pixel)
        d = float(np.linalg.norm(spline(tc) - self.contact_pixel))
        return d < 0.25 * self.camera.height

    def _reinitialise(self, image: np.ndarray) -> bool:
        """Seed from the material side of the last curve near the contact (the seed must be workpiece)."""
        seed = None
        if self.spline is not None:
            tc = self.spline.closest_parameter(self.contact_pixel)
            n = self.spline.normal(tc)[0] * self.material_side
            cand = self.spline(tc) + n * 0.15 * self.camera.height
            if 0 <= cand[0] < self.camera.width and 0 <= cand[1] < self.camera.height:
                seed = (float(cand[0]), float(cand[1]))
        self.reinit_count += 1
        ok = self.initialise(image, seed)
        if not ok and seed is not None:
            ok = self.initialise(image, None)
        return ok

    def current_estimate(self, reinitialised: bool = False) -> ContourEstimate:
        """The estimate of the current spline at the contact pixel (after :meth:`initialise` or :meth:`update`)."""
        s = self.spline
        c = self.contact_pixel
        tc = s.closest_parameter(c)
        angle = s.line_angle(tc)
        kappa_px = self._curvature_px(s, tc)
        kappa = kappa_px * self.camera.focal / self.params.working_distance
        res = self.last_track
        quality = res.quality if res is not None else 0.0
        dist = float(np.linalg.norm(s(tc) - c))
        # the contact pixel should be on the curve (up to the probe's penetration): confidence drops
        # with the distance, with a curve that ends near the contact, and with the tracking quality
        interior = min(tc - s.t[0], s.t[-1] - tc) / max(self.tracker.params.knot_spacing, 1.0)
        conf = quality * np.exp(-0.5 * (dist / (0.05 * self.camera.height)) ** 2) * min(1.0, interior)
        path_t, path = s.sample(max(2.0, self.tracker.params.knot_spacing / 8.0))
        return ContourEstimate(angle=angle, curvature=float(kappa), confidence=float(np.clip(conf, 0, 1)),
                               contact_point=s(tc), path=path, knots=s.knots.copy(), quality=quality,
                               reinitialised=reinitialised)

    def _curvature_px(self, s: NaturalSpline, tc: float) -> float:
        """Signed curvature (1/px) at the contact from a natural spline with sparser knots.

        The tracking spline's knots must be dense enough to follow the contour
        from frame to frame, but its second derivative then carries the edge
        noise amplified by ``1/h^2``; the same voted edge points, fitted with
        knots ``curvature_knot_fraction * width`` apart, give the curvature
        (the tangent keeps the tracking spline).
        """
        res = self.last_track
        hc = max(self.tracker.params.knot_spacing, self.params.curvature_knot_fraction * self.camera.width)
        half = 0.5 * self.params.curvature_window * hc
        if res is not None and len(res.points) >= 8:
            pts = res.points
            t = chord_parameters(pts)
            if t[-1] > hc:
                nk = max(2, int(round(t[-1] / hc)) + 1)
                cs = fit_natural_spline(pts, t, np.linspace(0.0, t[-1], nk), smoothing=1e-3)
                c = cs.closest_parameter(s(tc))
                tw = np.linspace(max(cs.t[0], c - half), min(cs.t[-1], c + half), 9)
                # the normal of the refit may be flipped with respect to the tracking spline
                flip = float(np.sign(np.dot(cs.normal(c)[0], s.normal(tc)[0])) or 1.0)
                return float(np.mean(cs.signed_curvature(tw, self.material_side))) * flip
        tw = np.linspace(max(s.t[0], tc - half), min(s.t[-1], tc + half), 9)
        return float(np.mean(s.signed_curvature(tw, self.material_side)))

    # -- display --------------------------------------------------------------------
    def debug_image(self, image: np.ndarray, estimate: ContourEstimate | None) -> np.ndarray:
        """RGB overlay: the segmentation mask (tinted, on the frame it was made), the voted edge
        points (green), the spline (red), its knots (yellow), the probe mask (blue outline), the
        tangent at the contact (magenta) and the contact pixel (white cross)."""
        out = image.copy() if image.ndim == 3 else cv2.cvtColor(image, cv2.COLOR_GRAY2RGB)
        if estimate is not None and estimate.reinitialised and self.mask is not None \
                and self.mask.shape == out.shape[:2]:
            tint = out.astype(np.float32)
            tint[self.mask] = 0.5 * tint[self.mask] + np.array([0.0, 60.0, 0.0])
            out = tint.clip(0, 255).astype(np.uint8)
        elif self.last_track is not None and len(self.last_track.points):
            q = np.round(self.last_track.points).astype(int)
            ok = (q[:, 0] >= 0) & (q[:, 0] < out.shape[1]) & (q[:, 1] >= 0) & (q[:, 1] < out.shape[0])
            out[q[ok, 1], q[ok, 0]] = (0, 255, 0)
        if self.occluded is not None:
            cnts, _ = cv2.findContours(self.occluded.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
            cv2.drawContours(out, cnts, -1, (120, 120, 255), 1)
        if estimate is not None:
            cv2.polylines(out, [np.round(estimate.path).astype(np.int32)], False, (255, 0, 0), 1, cv2.LINE_AA)
            for k in estimate.knots:
                cv2.circle(out, (int(round(k[0])), int(round(k[1]))), 2, (255, 255, 0), -1)
            cp = estimate.contact_point
            d = np.array([np.cos(estimate.angle), np.sin(estimate.angle)]) * 0.15 * out.shape[1]
            cv2.line(out, tuple(np.round(cp - d).astype(int)), tuple(np.round(cp + d).astype(int)),
                     (255, 0, 255), 1, cv2.LINE_AA)
        c = self.contact_pixel
        cv2.drawMarker(out, (int(round(c[0])), int(round(c[1]))), (255, 255, 255), cv2.MARKER_CROSS, 7, 1)
        return out


def _split_runs(flags: np.ndarray) -> list[tuple[int, int]]:
    """[lo, hi) index ranges of the True runs of ``flags``."""
    f = np.concatenate([[False], flags, [False]]).astype(np.int8)
    d = np.diff(f)
    return list(zip(np.nonzero(d == 1)[0].tolist(), np.nonzero(d == -1)[0].tolist(), strict=True))
