"""A priority level's rows and bounds (:class:`Level`) and what a solve returns (:class:`SolveResult`)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Level", "SolveResult"]


@dataclass
class Level:
    """One strict priority level: ``lower <= A @ qdot <= upper`` in least squares.

    Attributes:
        A: ``(m, n)`` rows on ``qdot`` (the task model's ``A``, eq. (20)).
        lower: ``(m,)`` lower bound on ``A @ qdot`` [row units / s]. Equality rows:
            ``lower == upper``. ``-inf`` for a ``<=`` row.
        upper: ``(m,)`` upper bound; ``+inf`` for a ``>=`` row.
        weights: ``(m,)`` diagonal of ``W_y``, ``>= 0``. Within a level, rows that
            conflict are traded off in proportion to their weights; 0 switches a
            row off entirely.
        name: optional label used in diagnostics.
    """

    A: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    weights: np.ndarray
    name: str = ""

    @classmethod
    def equality(cls, A: np.ndarray, target: np.ndarray, weights: np.ndarray | None = None,
                 name: str = "") -> Level:
        """Rows ``A @ qdot = target`` (each weighted by ``weights``, default 1)."""
        A = np.atleast_2d(np.asarray(A, dtype=float))
        target = np.asarray(target, dtype=float).reshape(-1)
        w = np.ones(A.shape[0]) if weights is None else np.asarray(weights, dtype=float).reshape(-1)
        return cls(A, target.copy(), target.copy(), w, name)

    @classmethod
    def inequality(cls, A: np.ndarray, lower: np.ndarray | None = None, upper: np.ndarray | None = None,
                   weights: np.ndarray | None = None, name: str = "") -> Level:
        """Rows ``lower <= A @ qdot <= upper`` (a missing side is unbounded)."""
        A = np.atleast_2d(np.asarray(A, dtype=float))
        m = A.shape[0]
        lo = np.full(m, -np.inf) if lower is None else np.broadcast_to(np.asarray(lower, float), (m,)).copy()
        hi = np.full(m, np.inf) if upper is None else np.broadcast_to(np.asarray(upper, float), (m,)).copy()
        w = np.ones(m) if weights is None else np.asarray(weights, dtype=float).reshape(-1)
        return cls(A, lo, hi, w, name)

    @classmethod
    def stack(cls, levels: Sequence[Level], name: str = "") -> Level:
        """Several constraint sets merged into one level (same priority)."""
        return cls(np.vstack([lv.A for lv in levels]), np.concatenate([lv.lower for lv in levels]),
                   np.concatenate([lv.upper for lv in levels]),
                   np.concatenate([lv.weights for lv in levels]), name)


@dataclass
class SolveResult:
    """The joint velocities and what the solver did to get them.

    Attributes:
        qdot: ``(n,)`` desired joint velocities [rad/s].
        active: per level, ``(m,)`` bool mask of the inequality rows whose bound is
            active (equality rows are always False).
        saturated: ``(n,)`` bool, joints held at a velocity limit.
        scale: factor (0..1] applied to the highest level's equality targets
            because they were infeasible within the joint velocity limits; 1.0
            when feasible.
        feasible: False when the highest level had to be scaled.
        sigma_min: per level, smallest singular value of the level's projected
            equality rows (weighted); ``inf`` when the level has no rows or no
            freedom left. Its drop towards 0 announces a singularity.
        damping: per level, the largest ``lambda`` used (0 away from singularities).
        residual: per level, weighted norm of the equality rows' error
            ``||W^1/2 (A qdot - target)||``.
        level_scale: per level, the fraction of its contribution that fitted in the joint
            box: 1.0 normally; the top level's entry equals ``scale``; a lower level
            that had to be cut is scaled by ``alpha < 1`` and the levels below it get 0.
        iterations: hierarchy solves in this call (active-set and saturation changes).
        dropped: per level, bool mask of rows ignored because of NaN/inf in ``A``,
            NaN bounds or ``lower > upper``; a caller should report them.
        backend: "nullspace" or "daqp".
    """

    qdot: np.ndarray
    active: list[np.ndarray]
    saturated: np.ndarray
    scale: float = 1.0
    feasible: bool = True
    sigma_min: list[float] = field(default_factory=list)
    damping: list[float] = field(default_factory=list)
    residual: list[float] = field(default_factory=list)
    level_scale: list[float] = field(default_factory=list)
    iterations: int = 0
    dropped: list[np.ndarray] = field(default_factory=list)
    backend: str = "nullspace"
