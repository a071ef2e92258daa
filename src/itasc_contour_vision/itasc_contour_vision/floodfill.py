"""Flood-fill segmentation with an automatically chosen threshold (docs/reference_task.md, step 1).

From the seed pixel the region of the integrated cue map ``M >= t`` connected to
the seed is grown for a ladder of thresholds ``t_1 > t_2 > ...``. The paper
picks the threshold by a voting "quality number" over four criteria:

* the number of segmented pixels ``n_k`` (the more the better),
* the jump ``n_{k+1} - n_k`` to the next, lower threshold: when the fill
  overflows into the next valley the previous threshold sat on an intensity
  ridge, so a large jump *after* ``t_k`` votes for ``t_k``,
* the mean value of ``M`` under the mask (the higher the better),
* whether the mask reaches the image border (the less the better: a fill that
  leaked into the background runs round the whole image).

Each criterion ranks the thresholds of the ladder (a Borda count: rank 0 for
the worst, 1 for the best, ties share their mean rank); the quality number is
the weighted mean of the four ranks and the best threshold wins. Ranks rather
than raw values keep one criterion's scale (pixel counts) from drowning the
others, so a fill that leaks wins on count but loses on mean value, border
and the jump, while the threshold just before a leak wins on the jump.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy.stats import rankdata


@dataclass
class ThresholdStats:
    """The four voting criteria of one threshold."""

    threshold: float
    count: int
    jump: int
    mean_cue: float
    border_fraction: float  # fraction of the image border covered by the mask
    quality: float = 0.0


@dataclass
class Segmentation:
    mask: np.ndarray  # bool HxW, the region connected to the seed
    threshold: float
    quality: float
    ladder: list[ThresholdStats] = field(default_factory=list)


@dataclass
class VoteWeights:
    """Weights of the four criteria in the quality number."""

    count: float = 1.0
    jump: float = 1.5
    mean_cue: float = 1.0
    border: float = 1.0


def _border_fraction(mask: np.ndarray) -> float:
    h, w = mask.shape
    touched = int(mask[0, :].sum() + mask[-1, :].sum() + mask[1:-1, 0].sum() + mask[1:-1, -1].sum())
    return touched / float(2 * (h + w) - 4)


def _rank(x: np.ndarray) -> np.ndarray:
    """Borda score in [0, 1]: 1 for the largest value, ties share their mean rank."""
    if len(x) < 2:
        return np.ones(len(x))
    return (rankdata(x, method="average") - 1.0) / (len(x) - 1.0)


def flood_fill(cue_map: np.ndarray, seed: tuple[float, float], threshold: float,
               excluded: np.ndarray | None = None) -> np.ndarray:
    """The 4-connected region of ``cue_map >= threshold`` containing ``seed`` = (u, v)."""
    h, w = cue_map.shape
    u, v = int(round(seed[0])), int(round(seed[1]))
    if not (0 <= u < w and 0 <= v < h):
        raise ValueError(f"seed pixel ({seed[0]:.1f}, {seed[1]:.1f}) is outside the {w}x{h} image")
    binary = cue_map >= threshold
    if excluded is not None:
        binary &= ~excluded
    if not binary[v, u]:
        return np.zeros_like(binary)
    _, labels = cv2.connectedComponents(binary.astype(np.uint8), connectivity=4)
    return labels == labels[v, u]


def segment(cue_map: np.ndarray, seed: tuple[float, float], thresholds: np.ndarray | None = None,
            excluded: np.ndarray | None = None, weights: VoteWeights | None = None,
            min_pixels: int = 50) -> Segmentation:
    """Flood fill from ``seed`` at the threshold with the best quality number.

    ``thresholds``: the ladder, tried from high to low; by default steps of
    0.05 from just below the seed's own cue values (the 5th percentile in a
    15 x 15 patch: a threshold that cuts into the seed's distribution only
    measures noise) down to 0.05; ``excluded``: pixels never segmented (e.g.
    the probe); masks smaller than ``min_pixels`` get quality 0.
    """
    weights = weights or VoteWeights()
    if thresholds is None:
        h, w = cue_map.shape
        u, v = int(round(seed[0])), int(round(seed[1]))
        patch = cue_map[max(0, v - 7):min(h, v + 8), max(0, u - 7):min(w, u + 8)]
        top = min(0.95, float(np.percentile(patch, 5)) - 0.02) if patch.size else 0.95
        thresholds = np.arange(max(top, 0.1), 0.025, -0.05)
    ladder = np.sort(np.asarray(thresholds))[::-1]
    masks: list[np.ndarray] = []
    stats: list[ThresholdStats] = []
    for t in ladder:
        m = flood_fill(cue_map, seed, float(t), excluded)
        n = int(m.sum())
        masks.append(m)
        stats.append(ThresholdStats(threshold=float(t), count=n, jump=0,
                                    mean_cue=float(cue_map[m].mean()) if n else 0.0,
                                    border_fraction=_border_fraction(m) if n else 0.0))
    for k in range(len(stats) - 1):
        stats[k].jump = stats[k + 1].count - stats[k].count
    if not stats:
        raise ValueError("empty threshold ladder")
    count = _rank(np.array([s.count for s in stats], dtype=np.float64))
    # relative jump: a leak of 1000 px means more for a small mask than for a large one
    jump = _rank(np.array([s.jump / max(s.count, 1) for s in stats], dtype=np.float64))
    mean = _rank(np.array([s.mean_cue for s in stats], dtype=np.float64))
    border = _rank(-np.array([s.border_fraction for s in stats], dtype=np.float64))
    total_w = weights.count + weights.jump + weights.mean_cue + weights.border
    quality = (weights.count * count + weights.jump * jump + weights.mean_cue * mean
               + weights.border * border) / total_w
    for s, q in zip(stats, quality, strict=True):
        s.quality = float(q) if s.count >= min_pixels else 0.0
    best = int(np.argmax([s.quality for s in stats]))
    return Segmentation(mask=masks[best], threshold=stats[best].threshold, quality=stats[best].quality,
                        ladder=stats)


def smooth_mask(mask: np.ndarray, seed: tuple[float, float], radius: int = 3) -> np.ndarray:
    """Morphological opening/closing, hole filling and a blur-and-threshold pass.

    Keeps only the component containing ``seed``; the result's boundary is the
    edge the spline is fitted to (docs/reference_task.md, step 2).
    """
    m = mask.astype(np.uint8)
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, k)
    m = cv2.morphologyEx(m, cv2.MORPH_OPEN, k)
    blurred = cv2.GaussianBlur(m.astype(np.float32), (0, 0), radius / 2.0)
    m = (blurred >= 0.5).astype(np.uint8)
    # fill holes: everything not reachable from the border through background
    contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    filled = np.zeros_like(m)
    cv2.drawContours(filled, contours, -1, 1, thickness=cv2.FILLED)
    u, v = int(round(seed[0])), int(round(seed[1]))
    _, labels = cv2.connectedComponents(filled, connectivity=4)
    if labels[v, u] == 0:
        return filled.astype(bool)
    return labels == labels[v, u]
