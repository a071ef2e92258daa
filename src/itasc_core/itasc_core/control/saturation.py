"""The joint velocity box: saturation in the null space (SNS) and scaling of the top level.

When the solution leaves the box ``box_lo <= u <= box_hi`` (the joint velocity limits in the
scaled variable), the levels are solved again one by one (Flacco, De Luca & Khatib 2012): a
joint that would exceed its limit is fixed there and the level is solved with the remaining
joints, but only if that costs the levels above nothing; otherwise that level's contribution
is scaled down to fit (and the levels below it get no motion; ``level_scale``). When the top
level itself cannot be met within the box, its equality targets are scaled by the largest
factor found (``scale``): the direction of the primary motion is kept, never clipped joint by
joint. SNS is greedy: before the top level is scaled, the saturation set of its minimum-norm
point within the box is taken from a small QP (DAQP), so the top level is met whenever the
box allows it.

The passes start from rest: what the box cannot fit brakes. With a reach (the solver's
``lower_level_reach``) the levels below the top work within that reach of the top level's
result. docs/solver.md has what the alternatives did to the paper's task.
"""

from __future__ import annotations

import numpy as np

from itasc_core.control.active_set import ActiveSet
from itasc_core.control.hierarchy import Diagnostics, errors, residuals, stage_step
from itasc_core.control.prepared import PreparedLevel


def within(lo: np.ndarray, hi: np.ndarray, centre: np.ndarray, reach: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The box ``[max(lo, centre - reach), min(hi, centre + reach)]``, all ``(n,)`` [scaled joint units]."""
    return np.maximum(lo, centre - reach), np.minimum(hi, centre + reach)


def box_violation(u: np.ndarray, box: np.ndarray, box_lo: np.ndarray, box_hi: np.ndarray
                  ) -> tuple[int, int] | None:
    """The free joint furthest beyond its limit, measured relative to the limit.

    A joint's violation is ``(u - box_hi) / (1 + min(|box_lo|, |box_hi|))`` above the box (below:
    ``box_lo - u`` over the same); one counts beyond 1e-12.

    Args:
        u: ``(n,)`` the solution [scaled joint units].
        box: ``(n,)`` per joint 0 (free) or +-1 (already held at a limit: not counted).
        box_lo, box_hi: ``(n,)`` the limits [scaled joint units].

    Returns:
        ``(joint, side)`` with ``side`` +1 above ``box_hi`` or -1 below ``box_lo``; None inside.
    """
    scale = 1.0 + np.minimum(np.abs(box_lo), np.abs(box_hi))
    scale[~np.isfinite(scale)] = 1.0  # a joint without limits: its violation is -inf, not NaN
    over = (u - box_hi) / scale
    under = (box_lo - u) / scale
    worst = np.maximum(over, under)
    worst[box != 0] = -np.inf
    j = int(worst.argmax())
    if worst[j] > 1e-12:
        return j, 1 if over[j] >= under[j] else -1
    return None


def box_step(u_from: np.ndarray, u_to: np.ndarray, box_lo: np.ndarray, box_hi: np.ndarray) -> float:
    """The largest ``alpha`` in [0, 1] that keeps ``u_from + alpha (u_to - u_from)`` inside the box.

    A ratio test over the joints that move: ``alpha = min_j (box_hi_j - u_from_j) / d_j`` for
    ``d_j > 0`` (``box_lo`` for ``d_j < 0``), with ``d = u_to - u_from``, clipped to [0, 1].
    All arguments ``(n,)`` [scaled joint units].
    """
    d = u_to - u_from
    with np.errstate(divide="ignore", invalid="ignore"):
        up = np.where(d > 1e-15, (box_hi - u_from) / d, np.inf)
        down = np.where(d < -1e-15, (box_lo - u_from) / d, np.inf)
    return float(np.clip(min(up.min(), down.min(), 1.0), 0.0, 1.0))


def top_saturation_qp(top: PreparedLevel, st: np.ndarray, box_lo: np.ndarray, box_hi: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray] | None:
    """The joints saturated and the inequality rows active at the top level's minimum-norm point within the box.

    Solves ``min |u|^2`` subject to ``M_eq u = b_eq``, ``lo <= M_in u <= hi`` (all the level's
    inequality rows, as hard constraints) and ``box_lo <= u <= box_hi`` with DAQP. By its KKT
    conditions that point solves the same equality problem as the hierarchy with its active
    bounds fixed, so its active sets make the null-space solver exact where the greedy
    saturation missed a feasible set.

    Args:
        top: the top level.
        st: its inequality rows' present state (only its length is read).
        box_lo, box_hi: ``(n,)`` the limits [scaled joint units].

    Returns:
        ``(n,)`` int8 saturation (+1 at ``box_hi``, -1 at ``box_lo``, 0 free) and the rows' state
        (+1 at ``hi``, -1 at ``lo``), or None without DAQP or when the level is infeasible
        within the box.
    """
    try:
        import daqp
    except ImportError:
        return None
    n = box_lo.shape[0]
    A = np.vstack((top.Meq, top.Min)) if top.Min.shape[0] else top.Meq
    upper = np.concatenate((box_hi, top.beq, top.hi))
    lower = np.concatenate((box_lo, top.beq, top.lo))
    sense = np.zeros(upper.shape[0], dtype=np.int32)
    sense[n:n + top.beq.shape[0]] = 5  # equality rows
    x, _, exitflag, _ = daqp.solve(np.eye(n), np.zeros(n), np.ascontiguousarray(A), upper, lower, sense)
    if exitflag != 1:
        return None
    x = np.asarray(x)
    tol = 1e-9 * (1.0 + np.minimum(np.abs(box_lo), np.abs(box_hi)))
    sat = np.zeros(n, dtype=np.int8)
    sat[x >= box_hi - tol] = 1
    sat[x <= box_lo + tol] = -1
    rows = np.zeros(st.shape[0], dtype=np.int8)
    if st.shape[0]:
        val = top.Min @ x
        rows[val >= top.hi - 1e-9 * (1.0 + np.abs(np.nan_to_num(top.hi)))] = 1
        rows[val <= top.lo + 1e-9 * (1.0 + np.abs(np.nan_to_num(top.lo)))] = -1
    return sat, rows


def pad(diag: Diagnostics, prep: list[PreparedLevel]) -> Diagnostics:
    """The diagnostics of the levels solved, extended to all of ``prep`` (``sigma_min`` inf, damping 0)."""
    missing = len(prep) - len(diag[0])
    return list(diag[0]) + [np.inf] * missing, list(diag[1]) + [0.0] * missing


class Saturation(ActiveSet):
    """The saturation passes over the active set, a base of :class:`~itasc_core.control.solver.PrioritySolver`."""

    def _sns(self, prep: list[PreparedLevel], states: list[np.ndarray], box: np.ndarray, box_lo: np.ndarray,
             box_hi: np.ndarray, reach: np.ndarray | None = None
             ) -> tuple[np.ndarray, Diagnostics, float, list[float]]:
        """Saturation in the null space, level by level (after Flacco, De Luca & Khatib 2012).

        Level ``k`` is added to the hierarchy and the free joint furthest beyond the box is held
        at its limit until the box holds. A joint saturated for level ``k`` is only kept when it
        costs the levels above ``k`` nothing; otherwise level ``k``'s contribution is cut to the
        largest ``alpha`` that fits (``u = u_{k-1} + alpha (u_k - u_{k-1})``) and the levels
        below it get no motion. The top level instead has its targets scaled when it cannot be
        met within the box (:meth:`_scale_top`), after asking :func:`top_saturation_qp` whether a
        saturation set meets it.

        Args:
            prep, states: as for :meth:`_hierarchy`; ``states`` is updated in place.
            box: ``(n,)`` int8, filled with the saturation found (rebuilt from 0).
            box_lo, box_hi: ``(n,)`` the limits [scaled joint units].
            reach: ``(n,)`` [scaled joint units] or None: the levels below the top work within
                ``reach`` of the top level's result (the solver's ``lower_level_reach``).

        Returns:
            The solution [scaled joint units], the per-level diagnostics, the factor on the top
            level's targets and per level the fraction of its contribution kept.
        """
        box[:] = 0
        K = len(prep)
        level_scale = [1.0] * K
        scale_top: float | None = None
        top_scale = 1.0
        u = np.zeros(self.n)
        diag: tuple[list, list] = ([], [])
        for k in range(K):
            sub, sst = prep[: k + 1], states[: k + 1]
            # rows a partial hierarchy activates may be unnecessary with the levels below it:
            # releases are tested with the whole hierarchy only
            last = k == K - 1
            u_k, diag_k = self._active_set(sub, sst, box, box_lo, box_hi, scale_top, release=last)
            while (worst := box_violation(u_k, box, box_lo, box_hi)) is not None:
                box[worst[0]] = worst[1]
                u2, diag2 = self._active_set(sub, sst, box, box_lo, box_hi, scale_top, release=last)
                if k > 0 and any(r2 > r + 1e-9 * (1.0 + r) for r2, r in zip(
                        errors(sub[:k], sst[:k], u2, scale_top), errors(sub[:k], sst[:k], u_k, scale_top),
                        strict=True)):
                    box[worst[0]] = 0
                    alpha = box_step(u, u_k, box_lo, box_hi)
                    level_scale[k] = alpha
                    for i in range(k + 1, K):
                        level_scale[i] = 0.0
                    u = u + alpha * (u_k - u)
                    return u, pad(diag_k, prep), top_scale, level_scale
                u_k, diag_k = u2, diag2
            if k == 0 and prep[0].Meq.shape[0] and box.any() and not self._top_feasible(
                    prep[0], states[0], residuals(prep[:1], u_k, None)[0], 1.0):
                # greedy saturation found no way; before scaling, ask an exact QP whether one exists
                exact = top_saturation_qp(prep[0], states[0], box_lo, box_hi)
                if exact is not None:
                    box[:] = exact[0]
                    states[0][:] = exact[1]
                    u_k, diag_k = self._active_set(sub, sst, box, box_lo, box_hi, None, release=last)
                if exact is None or box_violation(u_k, box, box_lo, box_hi) is not None or \
                        not self._top_feasible(prep[0], states[0], residuals(prep[:1], u_k, None)[0], 1.0):
                    top_scale, u_k, diag_k = self._scale_top(sub, sst, box, box_lo, box_hi)
                    scale_top = top_scale
                    level_scale[0] = top_scale
            u, diag = u_k, diag_k
            if k == 0 and reach is not None:
                # a joint level 0 holds at the box's edge keeps that edge (u is on it)
                box_lo, box_hi = within(box_lo, box_hi, u, reach)
        return u, diag, top_scale, level_scale

    def _saturate(self, prep: list[PreparedLevel], states: list[np.ndarray], box: np.ndarray,
                  box_lo: np.ndarray, box_hi: np.ndarray, scale_top: float | None
                  ) -> tuple[np.ndarray, Diagnostics]:
        """The levels ``prep`` with joints saturated one at a time until the box holds (SNS).

        Arguments as for :meth:`_hierarchy`; ``box`` and ``states`` grow in place. Returns the
        solution [scaled joint units] and the per-level diagnostics.
        """
        u, diag = self._active_set(prep, states, box, box_lo, box_hi, scale_top, release=False)
        while (worst := box_violation(u, box, box_lo, box_hi)) is not None:
            box[worst[0]] = worst[1]
            u, diag = self._active_set(prep, states, box, box_lo, box_hi, scale_top, release=False)
        return u, diag

    def _scale_top(self, prep: list[PreparedLevel], states: list[np.ndarray], box: np.ndarray,
                   box_lo: np.ndarray, box_hi: np.ndarray) -> tuple[float, np.ndarray, Diagnostics]:
        """The largest factor on the top level's equality targets that the joint box allows.

        The task scaling of SNS (Flacco, De Luca & Khatib 2012): for a saturation set the
        solution is affine in the factor, ``u(s) = u(0) + s (u(1) - u(0))``, so the largest
        factor that keeps the free joints in the box is a ratio test; the joint that limits
        it is saturated next, until the level loses rank. The best factor seen wins.

        Args:
            prep, states: the hierarchy so far (only its top level is read); ``states`` is
                updated in place.
            box: ``(n,)`` int8, filled with the saturation of the best factor.
            box_lo, box_hi: ``(n,)`` the limits [scaled joint units].

        Returns:
            The factor in [0, 1], the top level's solution with it [scaled joint units] and its
            diagnostics.
        """
        top, st = prep[:1], states[:1]
        box[:] = 0
        best_s, best_box = -1.0, None
        free_res = self._free_residual(prep[0], states[0], 1.0)
        for _ in range(self.n + 1):
            u0, _ = self._hierarchy(top, st, box, box_lo, box_hi, 0.0)
            # u(1) from the same factorisations: the hierarchy is linear in the targets
            step = self._target_step(prep[0])
            u1 = u0 if step is None else u0 + step
            if not self._top_feasible(prep[0], states[0], residuals(top, u1, 1.0)[0], 1.0, free_res):
                break  # this saturation set leaves the level too few joints at any factor > 0
            d = u1 - u0
            free = box == 0
            with np.errstate(divide="ignore", invalid="ignore"):
                to_hi = np.where(free & (d > 1e-15), (box_hi - u0) / d, np.inf)
                to_lo = np.where(free & (d < -1e-15), (box_lo - u0) / d, np.inf)
                # joints moving away from a bound they already exceed at s = 0 bound s from below
                from_hi = np.where(free & (d < -1e-15), (box_hi - u0) / d, -np.inf)
                from_lo = np.where(free & (d > 1e-15), (box_lo - u0) / d, -np.inf)
            stuck = free & (np.abs(d) <= 1e-15) & ((u0 > box_hi) | (u0 < box_lo))
            s_low = max(float(from_hi.max()), float(from_lo.max()), 0.0)
            j_hi, j_lo = int(np.argmin(to_hi)), int(np.argmin(to_lo))
            s_high = min(float(to_hi[j_hi]), float(to_lo[j_lo]), 1.0)
            if stuck.any() or s_low > s_high:
                break
            if s_high > best_s:
                best_s, best_box = s_high, box.copy()
            if s_high >= 1.0:
                break
            if to_hi[j_hi] <= to_lo[j_lo]:
                box[j_hi] = 1
            else:
                box[j_lo] = -1
        if best_box is None:
            box[:] = 0
            u, diag = self._saturate(top, st, box, box_lo, box_hi, 0.0)
            return 0.0, u, diag
        box[:] = best_box
        u, diag = self._saturate(top, st, box, box_lo, box_hi, best_s)
        return best_s, u, diag

    def _target_step(self, top: PreparedLevel) -> np.ndarray | None:
        """What the top level's equality targets add to the last (top-only) hierarchy's solution [scaled joint units].

        With the active set and the saturation fixed, the hierarchy is a fixed linear map of its
        targets (damping included), so ``u(s) = u(0) + s * step``: read from the stored
        factorisation of the stage that solved the equalities (stacked below the active rows when
        they were solved together). None when the equalities have no freedom left.
        """
        if not top.Meq.shape[0] or not self._trace:
            return None
        _, act, factors = self._trace[-1]
        M, U = factors[0], factors[3]
        if U is None:
            return None
        r = top.beq if act is None else np.concatenate((np.zeros(M.shape[0] - top.beq.shape[0]), top.beq))
        return stage_step(factors, r)

    def _free_residual(self, top: PreparedLevel, st: np.ndarray, scale: float) -> float:
        """The residual ``||M_eq u - scale b_eq||`` of the top level solved alone without the box.

        What the level misses anyway (damping, conflicts with its active rows), the reference for
        :meth:`_top_feasible`. ``st``: its inequality rows' state; ``scale``: the factor on its
        targets. Returns [weighted row units].
        """
        u = np.zeros(self.n)
        Z = None
        if st.shape[0] and st.any():
            act = st != 0
            g = np.where(st[act] > 0, top.hi[act], top.lo[act])
            u, Z, _, _ = self._stage(top.Min[act], g, u, Z)
        if Z is None or Z.shape[1]:
            u, Z, _, _ = self._stage(top.Meq, top.beq * scale, u, Z)
        e = top.Meq @ u - top.beq * scale
        return float(np.sqrt(e @ e))

    def _top_feasible(self, top: PreparedLevel, st: np.ndarray, residual: float, scale: float,
                      free: float | None = None) -> bool:
        """Whether ``residual`` is no worse than the top level's without the box, up to ``1e-7 (1 + scale |b_eq|)``.

        Args:
            top, st, scale: the level, its inequality rows' state, the factor on its targets.
            residual: the level's residual within the box [weighted row units].
            free: its :meth:`_free_residual`, when already known.
        """
        tol = 1e-7 * (1.0 + scale * float(np.sqrt(top.beq @ top.beq)))
        return residual <= (self._free_residual(top, st, scale) if free is None else free) + tol
