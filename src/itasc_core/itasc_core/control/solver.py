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

The solver is built in layers, one concept per module:

* :mod:`~itasc_core.control.prepared`: the levels in the scaled variable, and the
  cache of their row patterns;
* :mod:`~itasc_core.control.hierarchy`: the prioritised cascade (eq. (22),
  generalised recursively: each level in the null space of the levels above,
  damped near singularities);
* :mod:`~itasc_core.control.active_set`: the inequality rows' active set, warm
  started from the last call, released with hysteresis;
* :mod:`~itasc_core.control.saturation`: the joint velocity box (saturation in
  the null space, scaling of the top level);
* this module: :class:`PrioritySolver`, which holds the configuration and the
  warm start and chooses a back-end: the compiled common case
  (:mod:`~itasc_core.control.fast_path`), the general null-space path above, or
  a hierarchical QP (:mod:`~itasc_core.control.qp_backend`).

Cost: one hierarchy solve is one SVD per level (two when an active inequality
conflicts with its level's equalities); keeping an active row costs no extra
solve, releasing one costs one, and saturation a few more. docs/solver.md has
the design and what the alternatives did to the paper's task.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from itasc_core.control import fast_path
from itasc_core.control.hierarchy import residuals
from itasc_core.control.levels import Level, SolveResult
from itasc_core.control.prepared import EMPTY, EMPTY_STATE, PreparedLevel
from itasc_core.control.saturation import Saturation, box_violation, within
from itasc_core.numeric import is_float_vector

__all__ = ["Level", "PrioritySolver", "SolveResult"]


class PrioritySolver(Saturation):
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

    Attribute ``centre`` (``(n,)`` [rad/s] or None): the velocity the solve starts from. Each level's
    free directions keep it (the minimum-norm point of ``qdot - centre``, as if the levels' targets and
    the box were given relative to it) and a top level that does not fit is scaled from it:
    ``A qdot = A centre + scale (target - A centre)``. Damping near a singularity still pulls towards
    ``qdot = 0``, so iterating the solve from its last answer does not undo the damping. None: from rest.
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
        self.centre: np.ndarray | None = None
        self._rest: np.ndarray | None = None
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
    def _limits(self, qdot_min: np.ndarray | float | None, qdot_max: np.ndarray | float | None
                ) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The joint velocity limits as ``(n,)`` arrays [rad/s]: ``qdot_min`` defaults to ``-qdot_max``,
        a missing ``qdot_max`` to +inf; ``(None, None)`` when both are missing.

        Raises:
            ValueError: a NaN limit or ``qdot_min > qdot_max``.
        """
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
        twin.centre = self.centre
        return twin

    # ------------------------------------------------------------------ public API
    def solve(self, levels: Sequence[Level], qdot_min: np.ndarray | float | None = None,
              qdot_max: np.ndarray | float | None = None) -> SolveResult:
        """Joint velocities for the levels, highest priority first (eqs. (20)-(22)).

        The compiled common case where it applies (:meth:`_solve_common`); otherwise the
        hierarchy with its active set (warm started from the last call with the same level
        sizes) and, when the result leaves the box, saturation level by level; or DAQP for
        ``backend="daqp"``.

        Args:
            levels: the levels, highest priority first.
            qdot_min, qdot_max: joint velocity limits [rad/s] for this call, overriding the
                solver's ``qdot_min``/``qdot_max``.

        Returns:
            The joint velocities [rad/s] and what the solver did (:class:`SolveResult`).

        Raises:
            ValueError: wrongly shaped input. Rows with NaN are dropped instead and reported in
                :attr:`SolveResult.dropped`.
        """
        if qdot_min is None and qdot_max is None:
            lo_q, hi_q = self.qdot_min, self.qdot_max
        else:
            lo_q, hi_q = self._limits(qdot_min, qdot_max)
        if self.centre is None:
            self._rest = None
            return self._solve(levels, lo_q, hi_q)
        # in the deviation from the centre: v = qdot - centre, min-norm in v, the damping towards qdot = 0
        c = np.broadcast_to(np.asarray(self.centre, dtype=float), (self.n,))
        shifted = []
        for lv in levels:
            Ac = lv.A @ c if lv.A.shape[0] else np.zeros(0)
            shifted.append(Level(lv.A, lv.lower - Ac, lv.upper - Ac, lv.weights, lv.name))
        self._rest = -(c if self._unit_wq else c * self._wq_sqrt)
        res = self._solve(shifted, None if lo_q is None else lo_q - c, None if hi_q is None else hi_q - c)
        res.qdot = res.qdot + c
        return res

    def _solve(self, levels: Sequence[Level], lo_q: np.ndarray | None, hi_q: np.ndarray | None) -> SolveResult:
        """:meth:`solve` in the solver's own variable (no centre), within ``lo_q``/``hi_q`` [rad/s] or None."""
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
        lo_in, hi_in = (box_lo, box_hi) if reach is None else within(box_lo, box_hi, self._u_top, reach)
        if has_box and (np.count_nonzero(u > hi_in) or np.count_nonzero(u < lo_in)) \
                and box_violation(u, box, lo_in, hi_in) is not None:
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

    def _solve_common(self, levels: Sequence[Level], lo_q: np.ndarray | None, hi_q: np.ndarray | None
                      ) -> SolveResult | None:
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
        if not ok or (self._rest is not None and np.any(diag[1:3 * L:3] > 0.0)):
            return None  # a damped stage around a centre: the general path damps towards rest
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
