"""ISEF edge detector of Shen and Castan (docs/reference_task.md, step 3).

J. Shen, S. Castan, "An optimal linear operator for step edge detection",
CVGIP: Graphical Models and Image Processing 54(2), 1992.

The infinite symmetric exponential filter (ISEF)

.. math::  f(x) = \\frac{1-b}{1+b}\\, b^{|x|}, \\qquad 0 < b < 1

is optimal for step edges under the multi-edge criterion and, unlike a
Gaussian, has an exact two-pass recursive implementation (one causal, one
anti-causal first-order pass per axis), so its cost does not depend on its
width. The detector then uses:

1. the band-limited Laplacian ``BLL = f * I - I`` (smoothed minus original),
2. the binary Laplacian image ``BLL > 0`` and its zero crossings,
3. false-zero-crossing suppression: at a real step the BLL is positive on the
   dark side and negative on the bright side (it falls where the smoothed
   intensity rises),
4. adaptive gradient thresholding: the gradient across a zero crossing is the
   difference of the mean intensity on the two sides of the zero crossing
   within a window, kept only above a threshold (with hysteresis).

OpenCV has no ISEF; this module implements it on numpy arrays (the recursions
run through ``scipy.signal.lfilter``, an IIR filter evaluated in C).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.signal import lfilter


def _recursive_pass(x: np.ndarray, b: float, axis: int) -> np.ndarray:
    # r[n] = x[n] + b r[n-1], started in the steady state of the first sample
    # (as if the signal extended constantly before it) rather than from zero
    first = np.take(x, [0], axis=axis)
    return lfilter([1.0], [1.0, -b], x, axis=axis, zi=first * (b / (1.0 - b)))[0]


def _isef_axis(x: np.ndarray, b: float, axis: int) -> np.ndarray:
    # causal r[n] = x[n] + b r[n-1], anti-causal l[n] = x[n] + b l[n+1];
    # r + l - x = sum_k b^|n-k| x[k], normalised by the filter's DC gain.
    r = _recursive_pass(x, b, axis)
    ll = np.flip(_recursive_pass(np.flip(x, axis=axis), b, axis), axis=axis)
    return (r + ll - x) * ((1.0 - b) / (1.0 + b))


def isef_smooth(image: np.ndarray, b: float = 0.6) -> np.ndarray:
    """Separable 2D ISEF smoothing of a grey image (float32 out).

    ``b`` in (0, 1): larger = wider filter (scale ~ 1/ln(1/b) px). The border is
    handled by reflection padding so a uniform image stays uniform up to the edge.
    """
    if not 0.0 < b < 1.0:
        raise ValueError(f"ISEF parameter b must be in (0, 1), got {b}")
    img = np.asarray(image, dtype=np.float64)
    if img.ndim == 1:
        pad = _pad_width(b)
        p = np.pad(img, pad, mode="reflect")
        return _isef_axis(p, b, 0)[pad:-pad].astype(np.float32)
    if img.ndim != 2:
        raise ValueError("isef_smooth expects a 1D profile or a 2D grey image")
    pad = min(_pad_width(b), max(1, min(img.shape) - 1))
    p = np.pad(img, pad, mode="reflect")
    p = _isef_axis(p, b, 1)
    p = _isef_axis(p, b, 0)
    return p[pad:-pad, pad:-pad].astype(np.float32)


def _pad_width(b: float) -> int:
    # b^n < 1e-3: the truncated tail no longer affects the result
    return int(np.ceil(np.log(1e-3) / np.log(b))) + 1


def band_limited_laplacian(image: np.ndarray, b: float = 0.6) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(smoothed, BLL)`` with ``BLL = isef(I) - I`` (positive on the dark side of a step)."""
    img = np.asarray(image, dtype=np.float32)
    smoothed = isef_smooth(img, b)
    return smoothed, smoothed - img


@dataclass
class EdgeMap:
    """Result of :func:`isef_edges`: the thinned edge pixels and the images they came from."""

    edges: np.ndarray  # bool HxW: accepted zero crossings
    bll: np.ndarray  # float32 HxW band-limited Laplacian
    smoothed: np.ndarray  # float32 HxW ISEF-smoothed image
    gradient: np.ndarray  # float32 HxW adaptive gradient at zero crossings (0 elsewhere)


def isef_edges(
    image: np.ndarray,
    b: float = 0.6,
    window: int = 7,
    high_ratio: float = 0.15,
    low_ratio: float = 0.07,
) -> EdgeMap:
    """Full Shen-Castan detector on a grey image.

    ``window``: side (px) of the window for the adaptive gradient;
    ``high_ratio``/``low_ratio``: hysteresis thresholds as fractions of the
    image's intensity range (seeds at ``high``, continued down to ``low``).
    """
    img = np.asarray(image, dtype=np.float32)
    smoothed, bll = band_limited_laplacian(img, b)
    positive = bll > 0
    # a zero crossing sits between a pixel and its right/lower neighbour of opposite sign
    zc = np.zeros_like(positive)
    zc[:, :-1] |= positive[:, :-1] != positive[:, 1:]
    zc[:-1, :] |= positive[:-1, :] != positive[1:, :]
    # adaptive gradient: mean intensity on the BLL<=0 side minus the BLL>0 side;
    # positive for a real step (bright side has negative BLL), so false crossings
    # (where BLL changes sign without an intensity step of the right polarity) drop out
    k = (window, window)
    pos_f = positive.astype(np.float32)
    neg_f = 1.0 - pos_f
    sum_pos = cv2.boxFilter(img * pos_f, -1, k, normalize=False, borderType=cv2.BORDER_REFLECT)
    sum_neg = cv2.boxFilter(img * neg_f, -1, k, normalize=False, borderType=cv2.BORDER_REFLECT)
    n_pos = cv2.boxFilter(pos_f, -1, k, normalize=False, borderType=cv2.BORDER_REFLECT)
    n_neg = cv2.boxFilter(neg_f, -1, k, normalize=False, borderType=cv2.BORDER_REFLECT)
    with np.errstate(invalid="ignore", divide="ignore"):
        grad = np.where((n_pos > 0) & (n_neg > 0), sum_neg / np.maximum(n_neg, 1) - sum_pos / np.maximum(n_pos, 1), 0)
    # false zero crossings: at a real step the BLL falls (from + to -) in the direction in which the
    # smoothed intensity rises; noise crossings beside a strong edge have the opposite or no alignment
    gx_s = cv2.Sobel(smoothed, cv2.CV_32F, 1, 0, ksize=3)
    gy_s = cv2.Sobel(smoothed, cv2.CV_32F, 0, 1, ksize=3)
    gx_b = cv2.Sobel(bll, cv2.CV_32F, 1, 0, ksize=3)
    gy_b = cv2.Sobel(bll, cv2.CV_32F, 0, 1, ksize=3)
    aligned = (gx_s * gx_b + gy_s * gy_b) < 0
    grad = np.where(zc & aligned, np.maximum(grad, 0.0), 0.0).astype(np.float32)
    span = float(img.max() - img.min()) or 1.0
    strong = grad >= high_ratio * span
    weak = grad >= low_ratio * span
    edges = _hysteresis(strong, weak)
    return EdgeMap(edges=edges, bll=bll, smoothed=smoothed, gradient=grad)


def _hysteresis(strong: np.ndarray, weak: np.ndarray) -> np.ndarray:
    """Keep weak pixels 8-connected to a strong one."""
    n, labels = cv2.connectedComponents(weak.astype(np.uint8), connectivity=8)
    if n <= 1:
        return np.zeros_like(weak)
    keep = np.zeros(n, dtype=bool)
    keep[np.unique(labels[strong])] = True
    keep[0] = False
    return keep[labels]


def zero_crossings_1d(bll: np.ndarray, intensity: np.ndarray, min_step: float, half_window: int = 3
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Sub-pixel zero crossings of a band-limited-Laplacian profile.

    ``bll`` and ``intensity`` are sampled along one line (e.g. a spline normal);
    a crossing at position x is kept when the mean intensity over
    ``half_window`` samples on its BLL<=0 side exceeds that on its BLL>0 side by
    at least ``min_step`` (adaptive gradient thresholding with false-crossing
    suppression, in 1D). Returns ``(positions, steps)``; position 0 = first sample.
    """
    bll = np.asarray(bll, dtype=np.float64)
    inten = np.asarray(intensity, dtype=np.float64)
    s = bll > 0
    idx = np.nonzero(s[:-1] != s[1:])[0]
    if idx.size == 0:
        return np.empty(0), np.empty(0)
    a, c = bll[idx], bll[idx + 1]
    frac = a / np.where(a - c == 0, 1.0, a - c)
    pos = idx + np.clip(frac, 0.0, 1.0)
    n = len(inten)
    csum = np.concatenate([[0.0], np.cumsum(inten)])
    lo_l = np.clip(idx + 1 - half_window, 0, n)
    hi_l = idx + 1
    lo_r = idx + 1
    hi_r = np.clip(idx + 1 + half_window, 0, n)
    mean_l = (csum[hi_l] - csum[lo_l]) / np.maximum(hi_l - lo_l, 1)
    mean_r = (csum[hi_r] - csum[lo_r]) / np.maximum(hi_r - lo_r, 1)
    # the bright side is the one where BLL <= 0
    step = np.where(s[idx], mean_r - mean_l, mean_l - mean_r)
    keep = step >= min_step
    return pos[keep], step[keep]
