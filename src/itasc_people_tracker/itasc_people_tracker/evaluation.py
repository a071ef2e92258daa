"""Tracking metrics against ground truth: CLEAR-MOT and GOSPA (for tests and benchmarks, not for the node).

CLEAR-MOT (Bernardin & Stiefelhagen, 2008): per frame, correspondences of the
previous frame are kept while they stay within ``threshold``; the remaining
objects and hypotheses are matched by minimum total distance. A ground-truth
object whose hypothesis id changed is an id switch (mismatch).

.. math::

    \\mathrm{MOTA} = 1 - \\frac{\\sum_k (FN_k + FP_k + IDSW_k)}{\\sum_k GT_k}, \\qquad
    \\mathrm{MOTP} = \\frac{\\sum_{k,i} d_{k,i}}{\\sum_k c_k}

GOSPA (Rahmathullah, García-Fernández, Svensson, 2017) with ``alpha = 2``:
``(min_assignment sum d^p + c^p / 2 * (#missed + #false))^(1/p)`` with distances
cut off at ``c``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment


@dataclass
class ClearMot:
    mota: float
    motp: float
    id_switches: int
    misses: int
    false_positives: int
    matches: int
    ground_truth: int


def clear_mot(
    truth: list[dict[int, tuple[float, float]]],
    hypotheses: list[dict[int, tuple[float, float]]],
    threshold: float = 0.5,
) -> ClearMot:
    """CLEAR-MOT over a sequence; each frame maps object/track id -> (x, y) [m]."""
    prev: dict[int, int] = {}  # gt id -> hypothesis id of the last frame
    last_match: dict[int, int] = {}  # gt id -> last hypothesis id it was matched to (ever)
    fn = fp = sw = n_match = n_gt = 0
    dist_sum = 0.0
    for gt, hyp in zip(truth, hypotheses, strict=True):
        n_gt += len(gt)
        match: dict[int, int] = {}
        for g, h in prev.items():
            if g in gt and h in hyp and np.hypot(*np.subtract(gt[g], hyp[h])) <= threshold:
                match[g] = h
        free_g = [g for g in gt if g not in match]
        used = set(match.values())
        free_h = [h for h in hyp if h not in used]
        if free_g and free_h:
            D = np.array([[np.hypot(*np.subtract(gt[g], hyp[h])) for h in free_h] for g in free_g])
            rows, cols = linear_sum_assignment(np.where(D <= threshold, D, 1e6))
            for r, c in zip(rows, cols, strict=True):
                if D[r, c] <= threshold:
                    match[free_g[r]] = free_h[c]
        for g, h in match.items():
            if g in last_match and last_match[g] != h:
                sw += 1
            last_match[g] = h
            dist_sum += float(np.hypot(*np.subtract(gt[g], hyp[h])))
        n_match += len(match)
        fn += len(gt) - len(match)
        fp += len(hyp) - len(match)
        prev = match
    mota = 1.0 - (fn + fp + sw) / n_gt if n_gt else float("nan")
    motp = dist_sum / n_match if n_match else float("nan")
    return ClearMot(mota, motp, sw, fn, fp, n_match, n_gt)


def gospa(truth: np.ndarray, estimate: np.ndarray, c: float = 1.0, p: float = 2.0) -> float:
    """GOSPA distance (alpha = 2) between two point sets (N, 2) and (M, 2) [m]."""
    X = np.asarray(truth, dtype=float).reshape(-1, 2)
    Y = np.asarray(estimate, dtype=float).reshape(-1, 2)
    if len(X) == 0 and len(Y) == 0:
        return 0.0
    cost = 0.0
    n_unassigned = len(X) + len(Y)
    if len(X) and len(Y):
        D = np.minimum(np.linalg.norm(X[:, None] - Y[None], axis=2), c) ** p
        rows, cols = linear_sum_assignment(D)
        for r, q in zip(rows, cols, strict=True):
            if D[r, q] < c**p:
                cost += D[r, q]
                n_unassigned -= 2
    cost += c**p / 2.0 * n_unassigned
    return float(cost ** (1.0 / p))
