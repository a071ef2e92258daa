"""The inequality rows' active set.

An inequality row takes no degree of freedom until the solution would violate it; then the
most violated row becomes a hard row of its level, solved before that level's equality rows
(so a minimum distance beats the level's equalities when they conflict). It is released only
when the solution without it satisfies its bound by ``hysteresis``; the active set is kept
from one call to the next (warm start), so a sequence of steps along a boundary does not
chatter.

Whether an active row can be released is read from the stored factorisations of the last
hierarchy solve (the solution is affine in the row's target), so keeping it costs no extra
solve; releasing it, or a case where that shortcut is not exact (damped or tall lower
stages), costs one.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

from itasc_core.control.hierarchy import Diagnostics, Hierarchy, stage_step
from itasc_core.control.prepared import PreparedLevel


def most_violated(prep: list[PreparedLevel], states: list[np.ndarray], u: np.ndarray
                  ) -> tuple[int, int, int] | None:
    """The worst violated inactive inequality row of the levels ``prep`` at ``u``.

    A row's violation is ``lo_tol - M_in u`` or ``M_in u - hi_tol`` (its bounds widened by a
    relative 1e-9), divided by the row's norm so that rows of different scales compare.

    Args:
        prep: the levels, highest first.
        states: per level, the inequality rows' state (0 inactive, -1 at ``lo``, +1 at ``hi``).
        u: the solution [scaled joint units].

    Returns:
        ``(level, row, side)`` of the first level that has one (``side`` -1: below ``lo``,
        +1: above ``hi``), or None.
    """
    for k, p in enumerate(prep):
        if not p.ineq.shape[0]:
            continue
        if p.ineq.shape[0] == 1:
            # one row: the same tests on scalars (NaN fails both, as it fails np.maximum's)
            if states[k][0] != 0:
                continue
            val1 = float(p.Min[0] @ u)
            below1, above1 = float(p.lo_tol[0]) - val1, val1 - float(p.hi_tol[0])
            if below1 > 0.0 or above1 > 0.0:
                return k, 0, -1 if below1 >= above1 else 1
            continue
        val = p.Min @ u
        below = p.lo_tol - val
        above = val - p.hi_tol
        worst = np.maximum(below, above)
        worst[states[k] != 0] = -np.inf
        i = int(np.argmax(worst / p.norm_in))
        if worst[i] > 0.0:
            return k, i, -1 if below[i] >= above[i] else 1
    return None


def undamped_when_freed(M: np.ndarray, Z: np.ndarray | None, MZ: np.ndarray | None, d_in: np.ndarray,
                        eps: float, rank_tol: float) -> bool:
    """Whether stage ``M`` stays undamped with the released row's direction added to its freedom.

    The stage was solved in the null space ``Z`` (None: all of ``u``) as ``MZ = M Z``; the release
    adds the part of ``d_in`` outside ``Z`` to it. True when every singular value of
    ``[MZ, M w / |w|]`` is either at least ``eps`` or at most ``rank_tol``, so that the stage
    with the extra freedom is still an exact least-squares solve.
    """
    w = d_in if Z is None else d_in - Z @ (Z.T @ d_in)
    nw = float(np.sqrt(w @ w))
    if nw < 1e-9:
        return False
    r = 0 if MZ is None else MZ.shape[1]
    B = np.empty((M.shape[0], r + 1))
    if r:
        B[:, :r] = MZ
    B[:, r] = M @ (w / nw)
    s = lapack.dgesdd(B, compute_uv=0)[1]
    return bool(np.all((s >= eps) | (s <= rank_tol)))


class ActiveSet(Hierarchy):
    """The active-set iteration over the cascade, a base of :class:`~itasc_core.control.solver.PrioritySolver`.

    Reads the solver's ``hysteresis`` [row units / s] and ``max_iterations`` (None: 4 per
    inequality row, plus 4).
    """

    hysteresis: float
    max_iterations: int | None

    def _active_set(self, prep: list[PreparedLevel], states: list[np.ndarray], box: np.ndarray,
                    box_lo: np.ndarray | None, box_hi: np.ndarray | None, scale_top: float | None,
                    release: bool = True) -> tuple[np.ndarray, Diagnostics]:
        """The hierarchy with its inequality active set settled, for a fixed joint saturation.

        Adds the most violated row and solves again until none is violated, then tries
        releases (:meth:`_releasable`), at most ``max_iterations`` hierarchy solves. The
        saturation passes on partial hierarchies run it with ``release=False``: rows can only
        be added there; the pass on the whole hierarchy tests releases.

        Args:
            prep, states, box, box_lo, box_hi, scale_top: as for :meth:`_hierarchy`; ``states``
                is updated in place.
            release: whether active rows may be released.

        Returns:
            The solution [scaled joint units] and the per-level diagnostics.
        """
        n_rows = sum(p.ineq.shape[0] for p in prep)
        cap = self.max_iterations or (4 * n_rows + 4)
        start = self._solves
        u, diag = self._hierarchy(prep, states, box, box_lo, box_hi, scale_top)
        while self._solves - start < cap:
            worst = most_violated(prep, states, u)
            if worst is not None:
                k, i, side = worst
                states[k][i] = side
                u, diag = self._hierarchy(prep, states, box, box_lo, box_hi, scale_top)
                continue
            released = self._releasable(prep, states, box, box_lo, box_hi, scale_top, u) if release else None
            if released is None:
                break
            u, diag = released
        return u, diag

    def _releasable(self, prep: list[PreparedLevel], states: list[np.ndarray], box: np.ndarray,
                    box_lo: np.ndarray | None, box_hi: np.ndarray | None, scale_top: float | None,
                    u: np.ndarray) -> tuple[np.ndarray, Diagnostics] | None:
        """Releases the first active inequality row that the solution without it satisfies by ``hysteresis``.

        A row at ``hi`` is released when the solution without it has ``M_in u <= hi - h sqrt(w)``
        (at ``lo``: ``>= lo + h sqrt(w)``). A row that :meth:`_release_estimate` shows to be
        needed is kept without solving the hierarchy again; the others are tested by solving
        without them. Joints in the box are never released within a call: the box starts empty
        at every call and only grows (SNS), which bounds the work by ``n`` saturations.

        Args:
            prep, states, box, box_lo, box_hi, scale_top: as for :meth:`_hierarchy`; the released
                row's state is set to 0 in ``states``.
            u: the present solution [scaled joint units], the one ``_trace`` holds.

        Returns:
            The solution and diagnostics without the released row, or None when every active
            row is needed.
        """
        candidates = []
        for k, st in enumerate(states):
            if st.shape[0] and np.count_nonzero(st):
                candidates.extend((k, int(i)) for i in st.nonzero()[0])
        if not candidates:
            return None
        h = self.hysteresis
        margins = [h * prep[k].sw_in[i] for k, i in candidates]
        # estimates first: they read the factorisations of the current solution
        estimates = [self._release_estimate(k, i, u) for k, i in candidates]
        for (k, i), margin, est in zip(candidates, margins, estimates, strict=True):
            st = states[k]
            side = st[i]
            if est is not None and (est < margin if side < 0 else est > -margin):
                continue  # needed: without it the row would end up below its bound + margin
            st[i] = 0
            u2, diag = self._hierarchy(prep, states, box, box_lo, box_hi, scale_top)
            p = prep[k]
            val = p.Min[i] @ u2
            ok = (val <= p.hi[i] - margin) if side > 0 else (val >= p.lo[i] + margin)
            if ok:
                return u2, diag
            st[i] = side
        return None

    def _release_estimate(self, k: int, i: int, u: np.ndarray) -> float | None:
        """How far row ``i`` of level ``k`` would move off its bound if released, without a re-solve.

        With the active set fixed, the hierarchy's solution is affine in the row's target
        ``g``: ``u(g) = u + (g - g_0) d``, where ``d`` comes from the stored factorisations
        (no new SVD). The solution without the row is the member of that family that the
        levels below like best, so the released value ``g_f`` minimises the first lower
        stage's residual that depends on ``g`` (or, if none does, the norm of ``u``, the
        hierarchy's tie-break).

        Args:
            k: the row's level.
            i: the row's index among the level's inequality rows.
            u: the present solution [scaled joint units], the one ``_trace`` holds.

        Returns:
            ``g_f - g_0`` [weighted row units], or None where that reasoning does not hold
            exactly (a damped stage, a dependent row, a tall stage below).
        """
        trace = self._trace
        start = -1
        pos = 0
        for si, (lvl, act, factors) in enumerate(trace):
            if factors[7]:
                return None  # damped stages are not exact least squares
            if start < 0 and act is not None and lvl == k:
                hit = (act == i).nonzero()[0]
                if hit.shape[0]:
                    start, pos = si, int(hit[0])
        if start < 0:
            return None
        d = None
        d_before = []  # d as it enters each later stage: the direction the release frees there
        for si in range(start, len(trace)):
            M, U = trace[si][2][0], trace[si][2][3]
            d_before.append(d)
            if U is None:
                d_before.extend([d] * (len(trace) - si - 1))
                break  # no freedom left from here on: d is complete
            if d is None:
                r = np.zeros(M.shape[0])
                r[pos] = 1.0
            else:
                r = -(M @ d)
            step = stage_step(trace[si][2], r)
            d = step if d is None else d + step
        if d is None:
            return None  # the row sits in a level without freedom left
        M0 = trace[start][2][0]
        if abs(float(M0[pos] @ d) - 1.0) > 1e-6:
            return None
        for j, si in enumerate(range(start + 1, len(trace)), start=1):
            M, b, Zin = trace[si][2][0], trace[si][2][1], trace[si][2][2]
            Md = M @ d
            nn = float(Md @ Md)
            if nn > 1e-14:
                if not undamped_when_freed(M, Zin, trace[si][2][8], d_before[j], self.eps, self.rank_tol):
                    return None
                return -float(Md @ (M @ u - b)) / nn
            free_cols = 0 if Zin is None or trace[si][2][3] is None else Zin.shape[1]
            if M.shape[0] > free_cols:
                return None  # a tall stage might lose rank with the extra freedom
        dd = float(d @ d)
        return -float(d @ u) / dd if dd > 0.0 else None
