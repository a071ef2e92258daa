"""The iTASC control law: prioritised, weighted, damped least squares with inequalities.

Implements the velocity-resolved control law of the paper's eqs. (20)-(22):

.. math::

    \\dot q_d = A_W^\\# (\\dot y^\\circ_d - B \\hat{\\dot\\chi}_u),
    \\qquad \\dot y^\\circ_d = \\dot y_d + K_p (y_d - \\hat y)          (20), (21)

The caller (the task model's controller) forms the right-hand side
``ydot°_d - B chidot_u`` and passes it as the bounds of each :class:`Level`:
``lower == upper`` for an equality row, one finite bound for an inequality row
``y >= y_min`` (its bound is ``K_p (y_min - y) - B chidot_u``).

Weighted pseudo-inverse (``W_y`` per row, ``W_q`` per joint):

.. math::

    A_W^\\# = W_q^{-1/2} (W_y^{1/2} A W_q^{-1/2})^\\# W_y^{1/2}

so every level is solved in the scaled variable ``u = W_q^{1/2} qdot`` with
rows scaled by ``sqrt(w)``; a weight of 0 drops the row (experiment 2 switches
loops b and c off that way).

Priorities (eq. (22), generalised recursively): level ``k`` is solved in the
null space of levels ``1..k-1``,

.. math::

    u_k = u_{k-1} + Z_{k-1} (M_k Z_{k-1})^\\# (b_k - M_k u_{k-1}),

with ``Z`` an orthonormal basis of the remaining null space (cheaper and better
conditioned than the projector ``N = I - A^# A``, and identical in effect:
``N = Z Z^T``). The basis shrinks by the directions a level uses, so a lower
level can never change the velocities of a higher one.

Damping (singularity robustness): each singular value ``s_i`` of a projected
level is inverted as ``s_i / (s_i^2 + lambda_i^2)`` with
``lambda_i^2 = (1 - (s_i / eps)^2) lambda_max^2`` for ``s_i < eps`` and 0
otherwise (Maciejewski & Klein / Nakamura & Hanafusa, applied per singular
direction after Chiaverini): away from singularities the inverse is exact.

Inequalities by an active set: an inequality row takes no degree of freedom
until the solution would violate it; then it becomes a hard row of its level,
solved before that level's equality rows (so a minimum distance beats the
level's equalities when they conflict). It is released only when the solution
without it satisfies its bound by ``hysteresis``; the active set is kept from
one call to the next (warm start), so a sequence of steps along a boundary does
not chatter.

Joint velocity limits (saturation in the null space, SNS: Flacco, De Luca &
Khatib 2012): when the solution leaves the box, the levels are re-solved one
by one; a joint that would exceed its limit is fixed there and the level is
solved with the remaining joints, but only if that costs the levels above
nothing; otherwise that level's contribution is scaled down to fit (and the
levels below it get no motion; ``level_scale``). When the highest level itself
cannot be met within the box, its equality targets are scaled by the largest
factor found (``scale``, ``feasible = False``): the direction of the primary
motion is kept, never clipped joint by joint. SNS is greedy: before the top
level is scaled, the saturation set of its minimum-norm point within the box
is taken from a small QP (DAQP), so the top level is met whenever the box
allows it.

The saturation passes start from rest: what the box cannot fit brakes. Under an
acceleration box around a moving arm (which excludes rest) a joint the top level
leaves free is held at the box's edge towards rest. With ``lower_level_reach``
the levels below the top keep every joint within that reach of the top level's
own solution within the box; below the box's half-width that solution stays
inside the next period's box, so the commands settle instead of alternating.
docs/solver.md has the design and what the alternatives did to the paper's task.

Cost: one hierarchy solve is one SVD per level (two when an active inequality
conflicts with its level's equalities). Whether an active inequality can be
released is read from the stored factorisations (the solution is affine in the
row's target), so keeping it costs no extra solve; releasing it, or a case
where that shortcut is not exact (damped or tall lower stages), costs one.
Saturation costs a few solves more.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from itasc_core.control import fast_path
from itasc_core.control.active_set import ActiveSet
from itasc_core.control.hierarchy import errors, residuals
from itasc_core.control.levels import Level, SolveResult
from itasc_core.control.prepared import EMPTY, EMPTY_STATE, PreparedLevel
from itasc_core.numeric import is_float_vector

__all__ = ["Level", "PrioritySolver", "SolveResult"]


def _within(lo: np.ndarray, hi: np.ndarray, centre: np.ndarray, reach: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The box ``lo``/``hi`` narrowed to ``centre +- reach``."""
    return np.maximum(lo, centre - reach), np.minimum(hi, centre + reach)


class PrioritySolver(ActiveSet):
    """Prioritised weighted damped least squares with inequality rows and joint velocity limits.

    Args:
        n: number of joints.
        joint_weights: diagonal of ``W_q`` (``(n,)`` or scalar, > 0) [cost / (rad/s)^2]: a
            heavier joint moves less when the levels leave freedom.
        qdot_max: joint velocity limit [rad/s], ``(n,)`` or scalar; ``None`` for no limit.
        qdot_min: lower joint velocity limit, default ``-qdot_max``.
        eps: singular value below which damping starts [weighted row units per scaled
            joint unit]. Raise it to get away from singularities earlier.
        lambda_max: damping reached at an exact singularity; joint speeds near a
            singularity stay below about ``|rhs| / min(eps, 2 lambda_max)``.
        hysteresis: margin [row units / s, rad/s for the joint box] by which an active
            inequality must be satisfied without it before it is released.
        backend: "nullspace" (this module) or "daqp" (a hierarchical QP, see qp_backend).
        max_iterations: cap on hierarchy solves per call (active set changes).

    Attribute ``lower_level_reach`` (``(n,)`` [rad/s] or None, set like ``qdot_min``/``qdot_max``):
    within a box, the levels below the top keep every joint within this of the top level's own
    solution (the top level solved alone within the box, from rest). Under an acceleration box
    of half-width ``a dt`` a reach below ``a dt`` means the drives can always return to the top
    level's own motion within one period, so the top level is never cut for the momentum the
    levels below gave the arms, and the commands do not chatter (docs/solver.md).
    The null-space backend only.
    """

    def __init__(self, n: int, joint_weights: np.ndarray | float | None = None,
                 qdot_max: np.ndarray | float | None = None, qdot_min: np.ndarray | float | None = None,
                 eps: float = 0.02, lambda_max: float = 0.05, hysteresis: float = 1e-3,
                 backend: str = "nullspace", max_iterations: int | None = None,
                 rank_tol: float = 1e-9) -> None:
        if n < 1:
            raise ValueError("n must be >= 1")
        self.n = n
        wq = np.ones(n) if joint_weights is None else np.broadcast_to(
            np.asarray(joint_weights, dtype=float), (n,)).copy()
        if not (np.all(np.isfinite(wq)) and np.all(wq > 0)):
            raise ValueError("joint_weights must be finite and > 0")
        self.joint_weights = wq
        self._wq_sqrt = np.sqrt(wq)
        self._wq_isqrt = 1.0 / self._wq_sqrt
        self._unit_wq = not np.any(wq != 1.0)  # W_q = I: the scaled variable is qdot itself
        self.qdot_min, self.qdot_max = self._limits(qdot_min, qdot_max)
        self.lower_level_reach: np.ndarray | None = None
        if eps <= 0 or lambda_max < 0:
            raise ValueError("eps must be > 0 and lambda_max >= 0")
        self.eps = float(eps)
        self.lambda_max = float(lambda_max)
        self.hysteresis = float(hysteresis)
        self.rank_tol = float(rank_tol)
        if backend not in ("nullspace", "daqp"):
            raise ValueError(f"backend must be 'nullspace' or 'daqp', got {backend!r}")
        self.backend = backend
        self.max_iterations = max_iterations
        self._eye = np.eye(n)
        self._signature: tuple[int, ...] | None = None
        self._states: list[np.ndarray] = []
        self._box_state = np.zeros(n, dtype=np.int8)
        self._solves = 0
        self._factors: tuple = ()
        self._trace: list = []
        self._u_top = np.zeros(n)  # level 0's solution in the last hierarchy solve
        self._patterns: dict = {}
        if fast_path.AVAILABLE and backend == "nullspace":
            fast_path.warm_up()

    # ------------------------------------------------------------------ set-up helpers
    def _limits(self, qdot_min, qdot_max) -> tuple[np.ndarray | None, np.ndarray | None]:
        if qdot_max is None and qdot_min is None:
            return None, None
        hi = np.full(self.n, np.inf) if qdot_max is None else np.broadcast_to(
            np.asarray(qdot_max, dtype=float), (self.n,)).copy()
        lo = -hi if qdot_min is None else np.broadcast_to(np.asarray(qdot_min, dtype=float), (self.n,)).copy()
        if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
            raise ValueError("joint velocity limits must satisfy qdot_min <= qdot_max (no NaN)")
        return lo, hi

    def reset(self) -> None:
        """Forget the active set (e.g. after the task changed)."""
        self._signature = None

    def twin(self, backend: str | None = None) -> PrioritySolver:
        """A solver of the same configuration (joint weights, limits, damping; the backend unless given)
        with an active set and caches of its own, for solves that must not disturb this one's warm start."""
        twin = PrioritySolver(self.n, self.joint_weights, self.qdot_max, self.qdot_min, eps=self.eps,
                              lambda_max=self.lambda_max, hysteresis=self.hysteresis,
                              backend=backend or self.backend, max_iterations=self.max_iterations,
                              rank_tol=self.rank_tol)
        twin.lower_level_reach = self.lower_level_reach
        return twin

    # ------------------------------------------------------------------ public API
    def solve(self, levels: Sequence[Level], qdot_min: np.ndarray | float | None = None,
              qdot_max: np.ndarray | float | None = None) -> SolveResult:
        """Joint velocities for the levels, highest priority first (eqs. (20)-(22)).

        ``qdot_min``/``qdot_max`` override the constructor's limits for this call.
        Raises ValueError for wrongly shaped input; rows with NaN are dropped and
        reported in :attr:`SolveResult.dropped`.
        """
        if qdot_min is None and qdot_max is None:
            lo_q, hi_q = self.qdot_min, self.qdot_max
        else:
            lo_q, hi_q = self._limits(qdot_min, qdot_max)
        has_box = lo_q is not None
        reach = self.lower_level_reach if has_box and len(levels) > 1 else None
        if fast_path.AVAILABLE and self.backend == "nullspace" and reach is None:
            res = self._solve_common(levels, lo_q, hi_q)
            if res is not None:
                return res
        prep = [PreparedLevel(lv, self.n, self._wq_isqrt, self._patterns) for lv in levels]
        signature = tuple(p.m for p in prep)
        if signature != self._signature:
            self._signature = signature
            self._states = [np.zeros(p.m, dtype=np.int8) for p in prep]
            self._box_state = np.zeros(self.n, dtype=np.int8)
        if self.backend == "daqp":
            from itasc_core.control.qp_backend import solve_daqp
            return solve_daqp(self, prep, lo_q, hi_q)
        if has_box:
            box_lo, box_hi = (lo_q, hi_q) if self._unit_wq else (lo_q * self._wq_sqrt, hi_q * self._wq_sqrt)
        else:
            box_lo = box_hi = None
            self._box_state[:] = 0
        if reach is not None:
            reach = np.broadcast_to(np.asarray(reach, dtype=float), (self.n,))
            reach = reach if self._unit_wq else reach * self._wq_sqrt
        box = self._box_state
        box[:] = 0  # joint saturation is rebuilt at every call (see _releasable)
        states = [s[p.ineq] if p.ineq.shape[0] else EMPTY_STATE for s, p in zip(self._states, prep, strict=True)]
        start = self._solves
        u, diag = self._active_set(prep, states, box, box_lo, box_hi, None)
        scale = 1.0
        level_scale = [1.0] * len(prep)
        # a solution strictly inside the box needs no closer look (the common case)
        lo_in, hi_in = (box_lo, box_hi) if reach is None else _within(box_lo, box_hi, self._u_top, reach)
        if has_box and (np.count_nonzero(u > hi_in) or np.count_nonzero(u < lo_in)) \
                and self._box_violation(u, box, lo_in, hi_in) is not None:
            u, diag, scale, level_scale = self._sns(prep, states, box, box_lo, box_hi, reach)
        iters = self._solves - start
        active = []
        for s, p, st in zip(self._states, prep, states, strict=True):
            if p.ineq.shape[0] or np.count_nonzero(s):
                s[:] = 0
                s[p.ineq] = st
            active.append(s != 0)
        return SolveResult(qdot=u if self._unit_wq else u * self._wq_isqrt, active=active, saturated=box != 0,
                           scale=scale,
                           feasible=scale >= 1.0, sigma_min=diag[0], damping=diag[1],
                           residual=residuals(prep, u, scale if scale < 1.0 else None),
                           level_scale=level_scale, iterations=iters, dropped=[p.dropped for p in prep],
                           backend="nullspace")

    def _solve_common(self, levels: Sequence[Level], lo_q, hi_q) -> SolveResult | None:
        """The common case in one compiled call (:mod:`fast_path`: the same arithmetic), or None
        where the general path must decide: more than two levels, a row that is not plainly
        usable, an active inequality row kept from the last call, or one violated or a joint
        beyond its limit in the result."""
        L = len(levels)
        if L == 0 or L > 2:
            return None
        n = self.n
        for lv in levels:
            A = lv.A
            # C-contiguous float arrays (what a task sends): the one compiled specialisation
            if not (type(A) is np.ndarray and A.dtype.char == "d" and A.ndim == 2 and A.shape[1] == n
                    and A.flags.c_contiguous and is_float_vector(lv.lower) and is_float_vector(lv.upper)
                    and is_float_vector(lv.weights) and lv.lower.flags.c_contiguous
                    and lv.upper.flags.c_contiguous and lv.weights.flags.c_contiguous):
                return None
            m = A.shape[0]
            if lv.lower.shape[0] != m or lv.upper.shape[0] != m or lv.weights.shape[0] != m:
                return None
        signature = tuple(lv.A.shape[0] for lv in levels)
        if signature == self._signature:
            for s in self._states:
                if s.shape[0] and np.count_nonzero(s):
                    return None  # a warm-started active set: the general path
        a, b = levels[0], levels[-1]
        has_box = lo_q is not None
        if has_box:
            box_lo, box_hi = (lo_q, hi_q) if self._unit_wq else (lo_q * self._wq_sqrt, hi_q * self._wq_sqrt)
        else:
            box_lo = box_hi = EMPTY
        try:
            ok, u, diag = fast_path.solve_common(a.A, a.lower, a.upper, a.weights, b.A, b.lower, b.upper,
                                                 b.weights, L == 2, self._wq_isqrt, self._unit_wq, box_lo,
                                                 box_hi, has_box, self.eps, self.lambda_max, self.rank_tol)
        except np.linalg.LinAlgError:  # the SVD did not converge: the general path's fallback driver
            return None
        if not ok:
            return None
        if signature != self._signature:
            self._signature = signature
            self._states = [np.zeros(m, dtype=np.int8) for m in signature]
        self._box_state[:] = 0
        self._solves += 1
        d = diag.tolist()
        return SolveResult(qdot=u if self._unit_wq else u * self._wq_isqrt,
                           active=[np.zeros(m, dtype=bool) for m in signature], saturated=np.zeros(n, dtype=bool),
                           scale=1.0, feasible=True, sigma_min=d[0:3 * L:3], damping=d[1:3 * L:3],
                           residual=d[2:3 * L:3], level_scale=[1.0] * L, iterations=1,
                           dropped=[np.zeros(m, dtype=bool) for m in signature], backend="nullspace")

    # ------------------------------------------------------------------ joint velocity limits
    @staticmethod
    def _box_violation(u, box, box_lo, box_hi):
        """(joint, side) of the free joint furthest beyond its limit, relative to the limit."""
        free = box == 0
        scale = 1.0 + np.minimum(np.abs(box_lo), np.abs(box_hi))
        scale[~np.isfinite(scale)] = 1.0  # a joint without limits: its violation is -inf, not NaN
        over = np.where(free, (u - box_hi) / scale, -np.inf)
        under = np.where(free, (box_lo - u) / scale, -np.inf)
        worst = np.maximum(over, under)
        j = int(np.argmax(worst))
        if worst[j] > 1e-12:
            return j, 1 if over[j] >= under[j] else -1
        return None

    @staticmethod
    def _box_step(u_from, u_to, box_lo, box_hi) -> float:
        """Largest alpha in [0, 1] keeping ``u_from + alpha (u_to - u_from)`` inside the box."""
        d = u_to - u_from
        with np.errstate(divide="ignore", invalid="ignore"):
            up = np.where(d > 1e-15, (box_hi - u_from) / d, np.inf)
            down = np.where(d < -1e-15, (box_lo - u_from) / d, np.inf)
        return float(np.clip(min(up.min(), down.min(), 1.0), 0.0, 1.0))

    def _saturate(self, prep, states, box, box_lo, box_hi, scale_top):
        """Levels ``prep`` with joints saturated one at a time until the box holds (SNS)."""
        u, diag = self._active_set(prep, states, box, box_lo, box_hi, scale_top, release=False)
        while (worst := self._box_violation(u, box, box_lo, box_hi)) is not None:
            box[worst[0]] = worst[1]
            u, diag = self._active_set(prep, states, box, box_lo, box_hi, scale_top, release=False)
        return u, diag

    def _free_residual(self, top: PreparedLevel, st: np.ndarray, scale: float) -> float:
        """The top level alone without the box: what it achieves anyway (damping, conflicts)."""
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
        tol = 1e-7 * (1.0 + scale * float(np.sqrt(top.beq @ top.beq)))
        return residual <= (self._free_residual(top, st, scale) if free is None else free) + tol

    def _scale_top(self, prep, states, box, box_lo, box_hi):
        """Largest factor on the top level's equality targets that the joint box allows.

        The task scaling of SNS (Flacco, De Luca & Khatib 2012): for a saturation set the
        solution is affine in the factor, ``u(s) = u(0) + s (u(1) - u(0))``, so the largest
        factor that keeps the free joints in the box is a ratio test; the joint that limits
        it is saturated next, until the level loses rank. The best factor seen wins.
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
        """What the top level's equality targets add to the solution of the last (top-only) hierarchy.

        With the active set and the saturation fixed, the hierarchy is a fixed linear map of its
        targets (damping included), so ``u(s) = u(0) + s * step``: read from the stored
        factorisation of the stage that solved the equalities (stacked below the active rows when
        they were solved together). None when the equalities have no freedom left.
        """
        if not top.Meq.shape[0] or not self._trace:
            return None
        _, act, (M, _, Z, U, inv, Vt, kk, _, _) = self._trace[-1]
        if U is None:
            return None
        r = top.beq if act is None else np.concatenate((np.zeros(M.shape[0] - top.beq.shape[0]), top.beq))
        z = Vt[:kk].T @ (inv * (U[:, :kk].T @ r))
        return z if Z is None else Z @ z

    def _sns(self, prep, states, box, box_lo, box_hi, reach=None):
        """Saturation in the null space, level by level (after Flacco et al. 2012).

        A joint saturated for level ``k`` is only kept when it costs the levels above
        ``k`` nothing; otherwise level ``k``'s contribution is scaled down to fit the
        box and the levels below it get no motion. The top level instead has its
        targets scaled (``scale``) when it cannot be met within the box. With ``reach``
        (scaled units) the levels below the top work within ``reach`` of the top level's
        result (``lower_level_reach``).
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
            while (worst := self._box_violation(u_k, box, box_lo, box_hi)) is not None:
                box[worst[0]] = worst[1]
                u2, diag2 = self._active_set(sub, sst, box, box_lo, box_hi, scale_top, release=last)
                if k > 0 and any(r2 > r + 1e-9 * (1.0 + r) for r2, r in zip(
                        errors(sub[:k], sst[:k], u2, scale_top), errors(sub[:k], sst[:k], u_k, scale_top),
                        strict=True)):
                    box[worst[0]] = 0
                    alpha = self._box_step(u, u_k, box_lo, box_hi)
                    level_scale[k] = alpha
                    for i in range(k + 1, K):
                        level_scale[i] = 0.0
                    u = u + alpha * (u_k - u)
                    return u, self._pad(diag_k, prep), top_scale, level_scale
                u_k, diag_k = u2, diag2
            if k == 0 and prep[0].Meq.shape[0] and box.any() and not self._top_feasible(
                    prep[0], states[0], residuals(prep[:1], u_k, None)[0], 1.0):
                # greedy saturation found no way; before scaling, ask an exact QP whether one exists
                exact = self._top_saturation_qp(prep[0], states[0], box_lo, box_hi)
                if exact is not None:
                    box[:] = exact[0]
                    states[0][:] = exact[1]
                    u_k, diag_k = self._active_set(sub, sst, box, box_lo, box_hi, None, release=last)
                if exact is None or self._box_violation(u_k, box, box_lo, box_hi) is not None or \
                        not self._top_feasible(prep[0], states[0], residuals(prep[:1], u_k, None)[0], 1.0):
                    top_scale, u_k, diag_k = self._scale_top(sub, sst, box, box_lo, box_hi)
                    scale_top = top_scale
                    level_scale[0] = top_scale
            u, diag = u_k, diag_k
            if k == 0 and reach is not None:
                # a joint level 0 holds at the box's edge keeps that edge (u is on it)
                box_lo, box_hi = _within(box_lo, box_hi, u, reach)
        return u, diag, top_scale, level_scale

    def _top_saturation_qp(self, top: PreparedLevel, st: np.ndarray, box_lo, box_hi
                           ) -> tuple[np.ndarray, np.ndarray] | None:
        """The joints saturated (and the inequality rows active) in the minimum-norm solution
        of the top level within the box.

        SNS saturates greedily and can miss a feasible saturation set (about 1 % of random
        heavily saturated problems). The minimum-norm point of {top level met, box} solves,
        by its KKT conditions, the same equality problem as the hierarchy with its active
        bounds fixed, so its active sets make the null-space solver exact. Its inequality rows
        are all of the level's, as hard constraints. Needs DAQP; None if it is missing or the
        level is infeasible within the box.
        """
        try:
            import daqp
        except ImportError:
            return None
        n = self.n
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

    @staticmethod
    def _pad(diag, prep):
        """Diagnostics for all levels when the lower ones were cut off."""
        missing = len(prep) - len(diag[0])
        return list(diag[0]) + [np.inf] * missing, list(diag[1]) + [0.0] * missing
