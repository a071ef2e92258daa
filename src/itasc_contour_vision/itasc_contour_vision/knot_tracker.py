"""Knot tracking along normals of the spline (docs/reference_task.md, step 3).

During motion the contour is not re-segmented: each knot of the spline is
corrected along a short line segment perpendicular to the spline, choosing its
new position by a vote of cues on that 1D search space (the paper, after its
ref. [20]):

* ``inside``: the average hue/saturation consistency with the workpiece model on
  the material side of the candidate (the paper: "minimal average correct
  hue/saturation" distance),
* ``contrast``: the difference of that consistency across the candidate
  ("maximal average difference in correct hue/saturation"),
* ``edge``: the candidate is a zero crossing of the ISEF band-limited Laplacian
  (:mod:`.isef`) with the right polarity; its strength is the step of the
  ISEF-smoothed map across it,
* ``distance``: a weight on the distance to the knot's previous position.

Candidates are the ISEF zero crossings on the segment, so positions are
sub-pixel. A natural spline's second derivative, which gives the curvature,
amplifies knot noise by ``1/h^2`` (knot spacing ``h``); to keep it usable the
vote also runs at points between the knots (every ``sample_spacing`` px) and the
knots are the least-squares natural spline through all voted points
(:func:`.spline.fit_natural_spline`). Afterwards the knots are re-spaced
evenly along the curve, and both ends are extended along their tangents so
contour entering the view is picked up (and trimmed where no edge is found).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from .isef import band_limited_laplacian
from .spline import NaturalSpline, fit_natural_spline


@dataclass
class TrackerParams:
    """Tuning of the 1D searches (pixels unless said otherwise)."""

    search_half_width: float = 6.0  # the segment is [-w, w] around the current curve
    side_depth: float = 4.0  # depth of the inside/outside averaging windows
    step: float = 0.5  # sampling step along the segment
    sample_spacing: float = 2.0  # voted points along the curve
    knot_spacing: float = 32.0
    extend: float = 12.0  # how far the ends are pushed out each step
    border_margin: float = 2.0
    isef_b: float = 0.55
    min_contrast: float = 0.25  # minimum fg difference across an accepted edge
    min_inside: float = 0.45
    weight_inside: float = 1.0
    weight_contrast: float = 1.5
    weight_edge: float = 1.0
    weight_distance: float = 0.7
    smoothing: float = 1e-3
    outlier_px: float = 1.5  # residuals below this are never outliers
    iterations: int = 1


@dataclass
class TrackResult:
    spline: NaturalSpline | None
    params: np.ndarray  # curve parameters of the samples (old spline)
    points: np.ndarray  # measured edge points of accepted samples (N x 2)
    accepted: np.ndarray  # bool per sample
    contrast: np.ndarray  # per accepted sample
    quality: float  # accepted fraction of the searchable samples x mean contrast, 0..1
    residual_rms: float  # px, of the accepted points about the new spline


def _inside_image(p: np.ndarray, shape: tuple[int, int], margin: float) -> np.ndarray:
    h, w = shape
    return (p[:, 0] >= margin) & (p[:, 0] <= w - 1 - margin) & (p[:, 1] >= margin) & (p[:, 1] <= h - 1 - margin)


def extend_ends(spline: NaturalSpline, length: float, shape: tuple[int, int], margin: float) -> NaturalSpline:
    """Add a knot ``length`` px beyond each end along the end tangents, where that stays in the image."""
    knots = spline.knots
    tg0 = spline.tangent(spline.t[0])[0]
    tg1 = spline.tangent(spline.t[-1])[0]
    head = knots[0] - length * tg0
    tail = knots[-1] + length * tg1
    new = [knots]
    if _inside_image(head[None], shape, margin)[0]:
        new.insert(0, head[None])
    if _inside_image(tail[None], shape, margin)[0]:
        new.append(tail[None])
    if len(new) == 1:
        return spline
    return NaturalSpline(np.vstack(new))


class KnotTracker:
    """One correction step of the spline on a new frame (pure numpy/OpenCV)."""

    def __init__(self, params: TrackerParams | None = None):
        self.params = params or TrackerParams()

    def step(self, spline: NaturalSpline, fg: np.ndarray | Callable[[int, int, int, int], np.ndarray],
             material_side: int, occluded: np.ndarray | None = None, extend: bool = True,
             search_half_width: float | None = None, iterations: int | None = None,
             shape: tuple[int, int] | None = None) -> TrackResult:
        """Correct ``spline`` on the foreground-consistency map ``fg`` (float32 HxW in [0, 1]).

        ``fg`` is the whole map, or a function ``fg(y0, y1, x0, x1)`` returning
        the window of it (then ``shape`` = the image's (H, W)): only the window
        around the curve is ever looked at, so it need not be computed elsewhere.

        ``material_side`` = +1 if the workpiece lies on the spline's
        :meth:`~.spline.NaturalSpline.normal` side; ``occluded``: pixels hidden
        by the probe (no votes there, the spline bridges them);
        ``search_half_width``/``iterations`` override the parameters for this
        call (wider right after a segmentation, whose edge is a few px off).
        """
        p = self.params
        result = None
        if callable(fg):
            if shape is None:
                raise ValueError("KnotTracker.step: give the image shape with a windowed fg")
        else:
            full = fg
            shape = full.shape

            def fg(y0, y1, x0, x1):
                return full[y0:y1, x0:x1]
        current = extend_ends(spline, p.extend, shape, p.border_margin) if extend else spline
        n_it = max(1, iterations if iterations is not None else p.iterations)
        widest = max(p.search_half_width, search_half_width or 0.0)
        # the ISEF only where the searches look: the curve's bounding box grown by the search reach
        # and the filter's support (the recursion needs ~ln(1e-3)/ln(b) px to settle)
        margin = widest + p.side_depth + 2.0 + np.ceil(np.log(1e-3) / np.log(p.isef_b))
        _, pts = current.sample(4.0)
        h, w = shape
        x0 = int(max(0, np.floor(pts[:, 0].min() - margin)))
        y0 = int(max(0, np.floor(pts[:, 1].min() - margin)))
        x1 = int(min(w, np.ceil(pts[:, 0].max() + margin) + 1))
        y1 = int(min(h, np.ceil(pts[:, 1].max() + margin) + 1))
        crop = np.ascontiguousarray(fg(y0, y1, x0, x1), dtype=np.float32)
        smoothed, bll = band_limited_laplacian(crop, p.isef_b)
        origin = np.array([x0, y0], dtype=np.float64)
        for it in range(n_it):
            # a wide first pass, then the normal width to settle on the edge
            hw = search_half_width if (search_half_width is not None and it == 0) else p.search_half_width
            result = self._correct(current, crop, smoothed, bll, origin, shape, material_side, occluded, hw)
            if result.spline is None:
                return result
            current = result.spline
        return result

    def _correct(self, spline: NaturalSpline, fg: np.ndarray, smoothed: np.ndarray, bll: np.ndarray,
                 origin: np.ndarray, shape: tuple[int, int], material_side: int, occluded: np.ndarray | None,
                 half_width: float) -> TrackResult:
        """One vote along the normals; ``fg``/``smoothed``/``bll`` are a crop of the image at ``origin``."""
        p = self.params
        h, w = shape
        ts, pts = spline.sample(p.sample_spacing)
        normals = spline.normal(ts) * float(material_side)  # towards the material
        reach = half_width + p.side_depth
        offsets = np.arange(-reach, reach + 0.5 * p.step, p.step)
        grid = pts[:, None, :] + offsets[None, :, None] * normals[:, None, :]  # N x M x 2
        mapx = grid[..., 0].astype(np.float32)
        mapy = grid[..., 1].astype(np.float32)
        remap = dict(interpolation=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        cx = mapx - np.float32(origin[0])
        cy = mapy - np.float32(origin[1])
        f = cv2.remap(fg, cx, cy, **remap).astype(np.float64)
        s = cv2.remap(smoothed, cx, cy, **remap).astype(np.float64)
        lap = cv2.remap(bll, cx, cy, **remap).astype(np.float64)
        n, m = f.shape
        # searchable: segment inside the image and not through the probe
        inside_img = (mapx >= p.border_margin) & (mapx <= w - 1 - p.border_margin) \
            & (mapy >= p.border_margin) & (mapy <= h - 1 - p.border_margin)
        searchable = inside_img.all(axis=1)
        if occluded is not None:
            occ = cv2.remap(occluded.astype(np.uint8), mapx, mapy, interpolation=cv2.INTER_NEAREST,
                            borderMode=cv2.BORDER_CONSTANT, borderValue=0)
            searchable &= ~occ.any(axis=1)
        # zero crossings: BLL goes from + (dark = background side) to - (bright = material side)
        zc = (lap[:, :-1] > 0) & (lap[:, 1:] <= 0)
        a, b = lap[:, :-1], lap[:, 1:]
        frac = np.clip(a / np.where(a - b == 0, 1.0, a - b), 0.0, 1.0)
        pos = offsets[:-1][None, :] + frac * p.step  # N x (M-1), offset of each crossing
        # inside/outside means over side_depth from the crossing, by cumulative sums
        kd = max(1, int(round(p.side_depth / p.step)))
        csum = np.concatenate([np.zeros((n, 1)), np.cumsum(f, axis=1)], axis=1)
        j = np.arange(m - 1)
        lo_out = np.clip(j + 1 - kd, 0, m)
        hi_in = np.clip(j + 1 + kd, 0, m)
        mean_out = (csum[:, j + 1] - csum[:, lo_out]) / np.maximum(j + 1 - lo_out, 1)
        mean_in = (csum[:, hi_in] - csum[:, j + 1]) / np.maximum(hi_in - (j + 1), 1)
        contrast = mean_in - mean_out
        ke = max(1, int(round(2.0 / p.step)))
        s_in = s[:, np.clip(j + 1 + ke, 0, m - 1)]
        s_out = s[:, np.clip(j - ke, 0, m - 1)]
        edge = np.clip(s_in - s_out, 0.0, 1.0)
        within = np.abs(pos) <= half_width
        valid = zc & within & (contrast >= p.min_contrast) & (mean_in >= p.min_inside)
        vote = (p.weight_inside * mean_in + p.weight_contrast * contrast + p.weight_edge * edge
                + p.weight_distance * (1.0 - np.abs(pos) / half_width))
        vote = np.where(valid, vote, -np.inf)
        best = np.argmax(vote, axis=1)
        rows = np.arange(n)
        accepted = searchable & np.isfinite(vote[rows, best])
        d = pos[rows, best]
        measured = pts + d[:, None] * normals
        n_search = int(searchable.sum())
        n_acc = int(accepted.sum())
        mean_contrast = float(contrast[rows, best][accepted].mean()) if n_acc else 0.0
        quality = (n_acc / n_search) * min(1.0, mean_contrast) if n_search else 0.0
        if n_acc < 4:
            return TrackResult(None, ts, measured[accepted], accepted, contrast[rows, best][accepted],
                               quality, float("inf"))
        acc_t = ts[accepted]
        acc_p = measured[accepted]
        # knots only over the span holding measurements: an end without edges is trimmed
        t0, t1 = float(acc_t.min()), float(acc_t.max())
        if t1 - t0 < 2.0 * p.sample_spacing:
            return TrackResult(None, ts, acc_p, accepted, contrast[rows, best][accepted], quality,
                               float("inf"))
        nk = max(2, int(round((t1 - t0) / p.knot_spacing)) + 1)
        knot_t = np.linspace(t0, t1, nk)
        fitted = fit_natural_spline(acc_p, acc_t, knot_t, smoothing=p.smoothing)
        resid = np.linalg.norm(fitted(acc_t) - acc_p, axis=1)
        # one robust pass: votes won by another edge (a shadow, the probe's rim) sit far off the fit
        inlier = resid <= max(3.0 * float(np.median(resid)) * 1.4826, p.outlier_px)
        if 4 <= inlier.sum() < len(resid):
            acc_t, acc_p = acc_t[inlier], acc_p[inlier]
            accepted[np.flatnonzero(accepted)[~inlier]] = False
            fitted = fit_natural_spline(acc_p, acc_t, knot_t, smoothing=p.smoothing)
            resid = np.linalg.norm(fitted(acc_t) - acc_p, axis=1)
        rms = float(np.sqrt(np.mean(resid ** 2)))
        try:
            new = fitted.resampled(p.knot_spacing)
        except ValueError:
            new = None
        return TrackResult(new, ts, acc_p, accepted, contrast[rows, best][accepted], quality, rms)
