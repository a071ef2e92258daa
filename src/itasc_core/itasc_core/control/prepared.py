"""Levels in the solver's scaled variable, and the cache of their row patterns.

Every level is solved in ``u = W_q^1/2 qdot`` with its rows scaled by ``sqrt(w)``
(the weighted pseudo-inverse ``A_W^# = W_q^-1/2 (W_y^1/2 A W_q^-1/2)^# W_y^1/2``):
:class:`PreparedLevel` holds a level's equality rows ``M_eq u = b_eq`` and inequality rows
``lo <= M_in u <= hi`` in that form. Which rows are of which kind is decided by the bounds'
kinds and the weights, which a task keeps from step to step: :class:`RowPattern` records that
decision, and the solver keeps one per pattern seen.
"""

from __future__ import annotations

import math

import numpy as np

from itasc_core.control.levels import Level
from itasc_core.numeric import is_float_vector


class PreparedLevel:
    """A level in the scaled variable ``u = W_q^1/2 qdot`` with rows scaled by ``sqrt(w)``.

    Its equality rows are ``M_eq u = b_eq`` with ``M_eq = W_y^1/2 A W_q^-1/2`` and ``b_eq =
    W_y^1/2 target``; its inequality rows ``lo <= M_in u <= hi`` the same way, with
    ``lo_tol``/``hi_tol`` the bounds widened by a relative 1e-9 (what counts as violated) and
    ``norm_in`` the rows' norms. ``ineq`` indexes the inequality rows in the level, ``dropped``
    marks the rows ignored (NaN or inf in ``A``, NaN bounds, ``lower > upper``, weight not
    finite).

    Args:
        level: the level as the caller gave it.
        n: number of joints.
        wq_isqrt: ``(n,)`` ``W_q^-1/2`` [1 / sqrt(cost)].
        cache: the solver's patterns by row pattern (which rows are equalities, inequalities,
            unused or dropped, and their scaling), kept between calls: a task sends the same
            pattern every step, with new numbers. None: decided afresh.

    Raises:
        ValueError: ``A`` is not ``(m, n)`` or a bound or the weights have not ``m`` entries.
    """

    __slots__ = ("m", "ineq", "Meq", "beq", "Min", "lo", "hi", "sw_in", "norm_in", "dropped", "lo_tol",
                 "hi_tol")

    def __init__(self, level: Level, n: int, wq_isqrt: np.ndarray, cache: dict | None = None) -> None:
        A = level.A if isinstance(level.A, np.ndarray) else np.asarray(level.A, dtype=float)
        if A.ndim != 2 or A.shape[1] != n:
            raise ValueError(f"level {level.name!r}: A must be (m, {n}), got {A.shape}")
        m = A.shape[0]
        # float vectors (what a task sends) are taken as they are
        lower, upper, weights = level.lower, level.upper, level.weights
        if not is_float_vector(lower):
            lower = np.asarray(lower, dtype=float).reshape(-1)
        if not is_float_vector(upper):
            upper = np.asarray(upper, dtype=float).reshape(-1)
        if not is_float_vector(weights):
            weights = np.asarray(weights, dtype=float).reshape(-1)
        if lower.shape[0] != m or upper.shape[0] != m or weights.shape[0] != m:
            raise ValueError(f"level {level.name!r}: lower/upper/weights need {m} entries, got "
                             f"{lower.shape[0]}/{upper.shape[0]}/{weights.shape[0]}")
        self.m = m
        # a dot product costs ~0.5 us, a reduction ~1.5: NaN and inf propagate into it
        A_finite = m > 0 and math.isfinite(np.dot(A.ravel(), _ONES[m * n]))
        if cache is not None and A_finite:
            key = ((lower == upper).tobytes(), (lower > -np.inf).tobytes(), (upper < np.inf).tobytes(),
                   (lower <= upper).tobytes(), weights.tobytes())
            pattern = cache.get(key)
            if pattern is None:
                pattern = _remember(cache, key, RowPattern(lower, upper, weights, None, wq_isqrt))
        else:
            pattern = RowPattern(lower, upper, weights, np.isfinite(A).all(axis=1) if m else _EMPTY_BOOL, wq_isqrt)
        if pattern.all_eq and not pattern.general:
            # a pure equality level with every row usable: the common case, no fancy indexing
            self.dropped = np.zeros(m, dtype=bool)
            # unit weights (the common configuration) scale by nothing: no product, the same numbers
            self.Meq = A if pattern.S is None else A * pattern.S
            self.beq = lower if pattern.unit_rows else lower * pattern.sw
            self.ineq = _EMPTY_INT
            self.Min = _EMPTY_ROWS[n]
            self.sw_in = self.lo = self.hi = self.norm_in = self.lo_tol = self.hi_tol = EMPTY
            return
        self.dropped = pattern.dropped.copy()
        M = (A * wq_isqrt) * pattern.sw[:, None] if pattern.general else (A if pattern.S is None else A * pattern.S)
        rows = self.ineq = pattern.rows
        self.Meq = M if pattern.all_eq else M[pattern.eq_rows]
        self.beq = lower if pattern.all_eq else lower[pattern.eq_rows]
        if not pattern.unit_rows:
            self.beq = self.beq * pattern.sw_eq
        self.sw_in = sw_in = pattern.sw_in
        if rows.shape[0] == 1:
            # one inequality row (a minimum distance): scalars, the same arithmetic as below
            r = pattern.single
            self.Min = M[r:r + 1]
            s = float(sw_in[0])
            lo, hi = float(lower[r]) * s, float(upper[r]) * s
            # the four one-element arrays as views of one
            b4 = np.array((lo, hi, lo - 1e-9 * (1.0 + abs(lo)), hi + 1e-9 * (1.0 + abs(hi))))
            self.lo, self.hi, self.lo_tol, self.hi_tol = b4[0:1], b4[1:2], b4[2:3], b4[3:4]
            self.norm_in = _ONE
            return
        self.Min = M[rows]
        self.lo = lower[rows] * sw_in
        self.hi = upper[rows] * sw_in
        # row norms make violations of differently scaled rows comparable; one row needs none
        self.norm_in = (np.maximum(np.sqrt(np.einsum("ij,ij->i", self.Min, self.Min)), 1e-12)
                        if rows.shape[0] > 1 else _ONE)
        # violation thresholds, relative to the bound; an infinite bound stays infinite
        self.lo_tol = self.lo - 1e-9 * (1.0 + np.abs(self.lo))
        self.hi_tol = self.hi + 1e-9 * (1.0 + np.abs(self.hi))


class RowPattern:
    """Which rows of a level are equalities, inequalities, unused (weight 0) or dropped, and their scaling.

    Decided by the bounds' kinds and the weights, not by the bounds' values. ``sw`` is
    ``sqrt(w)`` per row (0 for an unused or dropped one), ``S`` the scaling ``sqrt(w_i) /
    sqrt(W_q,j)`` of ``A`` (None when every factor is 1).

    Args:
        lower, upper, weights: ``(m,)`` the level's bounds and row weights.
        good_A: ``(m,)`` rows of ``A`` without NaN or inf; None when all are (then a row is
            dropped only for its bounds or weight).
        wq_isqrt: ``(n,)`` ``W_q^-1/2``.
    """

    __slots__ = ("general", "dropped", "sw", "S", "eq_rows", "rows", "all_eq", "sw_eq", "sw_in", "single",
                 "unit_rows")

    def __init__(self, lower: np.ndarray, upper: np.ndarray, weights: np.ndarray, good_A: np.ndarray | None,
                 wq_isqrt: np.ndarray) -> None:
        m = lower.shape[0]
        if good_A is None and m and math.isfinite(weights @ _ONES[m]) and weights.min() > 0.0 \
                and (lower <= upper).all():
            # every row usable, some are inequalities
            self.general = False
            self.dropped = np.zeros(m, dtype=bool)
            sw = np.sqrt(weights)
            eq = (lower == upper) & (np.abs(lower) < np.inf)
            ineq = ~eq & ((lower > -np.inf) | (upper < np.inf))
        else:
            # NaN compares False, so `lower <= upper` also rejects NaN bounds
            good = (lower <= upper) & np.isfinite(weights)
            if good_A is not None:
                good &= good_A
            use = good & (weights > 0.0)
            eq = use & (lower == upper) & (np.abs(lower) < np.inf)
            self.general = True
            self.dropped = ~good
            sw = np.sqrt(np.where(use, weights, 0.0))
            ineq = use & ~eq & ((lower > -np.inf) | (upper < np.inf))
        self.sw = sw
        #: every row's weight 1 (sqrt exactly 1): no scaling of the rows; S None: no scaling at all
        self.unit_rows = not self.general and not np.any(sw != 1.0)
        self.S = None if self.unit_rows and not np.any(wq_isqrt != 1.0) else sw[:, None] * wq_isqrt
        self.eq_rows = eq.nonzero()[0]
        self.rows = ineq.nonzero()[0]
        self.all_eq = self.eq_rows.shape[0] == m
        self.sw_eq = sw[self.eq_rows]
        self.sw_in = sw[self.rows]
        self.single = int(self.rows[0]) if self.rows.shape[0] == 1 else -1


def _remember(cache: dict, key: tuple, value: RowPattern) -> RowPattern:
    """``value`` stored under ``key``; the cache is emptied first once it holds more than 256."""
    if len(cache) > 256:  # patterns that never come back (a caller changing weights every step)
        cache.clear()
    cache[key] = value
    return value


class _EmptyRows(dict):
    """(0, n) matrices, one per n, shared by every level without inequality rows."""

    def __missing__(self, n: int) -> np.ndarray:
        self[n] = np.zeros((0, n))
        return self[n]


EMPTY = np.zeros(0)
_ONE = np.ones(1)
_EMPTY_INT = np.zeros(0, dtype=np.intp)
_EMPTY_BOOL = np.zeros(0, dtype=bool)
_EMPTY_ROWS = _EmptyRows()
EMPTY_STATE = np.zeros(0, dtype=np.int8)


class _Ones(dict):
    """Vectors of ones by length (for sums as dot products), made once per length."""

    def __missing__(self, size: int) -> np.ndarray:
        if len(self) > 64:
            self.clear()
        v = self[size] = np.ones(size)
        return v


_ONES = _Ones()
