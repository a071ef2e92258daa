"""Optional hierarchical-QP backend for :class:`~itasc_core.control.solver.PrioritySolver` (DAQP).

Selected with ``PrioritySolver(..., backend="daqp")``; the null-space solver stays
the default. DAQP (Arnström, Bemporad & Axehill 2022) solves a hierarchy of
least-squares problems with inequalities natively: every level's rows enter as
soft constraints ``lower <= M u <= upper`` separated by break points, and the
joint velocity box as hard simple bounds. Each level minimises its squared
violation without increasing any higher level's, which is the same strict
priority as eq. (22); weights and ``W_q`` enter through the same scaling as the
null-space solver (rows by ``sqrt(w)``, variable ``u = W_q^1/2 qdot``).

Differences to the default backend, worth knowing when comparing them:
* no singularity damping: DAQP's soft-constraint regularisation (about 1e-6)
  is all that keeps a singular level bounded, so speeds near a singularity are
  limited only by the joint box;
* an infeasible top level is resolved in the least-squares sense, not by
  scaling its targets (``scale`` is reported as 1.0, ``feasible`` from the
  residual);
* the results match to about 1e-6 (the regularisation).
"""

from __future__ import annotations

import numpy as np

from itasc_core.control.solver import PrioritySolver, SolveResult, _Prepared

_SOFT = 8  # DAQP sense flag: a soft constraint, the building block of its hierarchies


def solve_daqp(solver: PrioritySolver, prep: list[_Prepared], lo_q: np.ndarray | None,
               hi_q: np.ndarray | None) -> SolveResult:
    """Solve the prepared levels with DAQP's hierarchical mode."""
    import daqp  # imported here: the default backend must not need it

    n = solver.n
    if lo_q is None:
        box_lo, box_hi = np.full(n, -np.inf), np.full(n, np.inf)
    else:
        box_lo, box_hi = lo_q * solver._wq_sqrt, hi_q * solver._wq_sqrt
    blocks, lows, highs, breaks = [], [box_lo], [box_hi], [n]
    for p in prep:
        rows = p.Meq.shape[0] + p.Min.shape[0]
        if rows == 0:
            continue
        blocks.append(p.Meq)
        blocks.append(p.Min)
        lows += [p.beq, p.lo]
        highs += [p.beq, p.hi]
        breaks.append(breaks[-1] + rows)
    if not blocks:
        u = np.clip(np.zeros(n), box_lo, box_hi)
        return _result(solver, prep, u, box_lo, box_hi, 1, True)
    A = np.ascontiguousarray(np.vstack(blocks))
    lower = np.concatenate(lows)
    upper = np.concatenate(highs)
    sense = np.zeros(lower.shape[0], dtype=np.int32)
    sense[n:] = _SOFT
    x, _, exitflag, info = daqp.solve(None, None, A, upper, lower, sense, np.asarray(breaks, dtype=np.int32))
    ok = exitflag in (1, 2)  # 2: optimal with some soft rows violated, the normal case for lower levels
    u = np.asarray(x, dtype=float) if ok else np.zeros(n)
    return _result(solver, prep, u, box_lo, box_hi, int(info.get("iterations", 0)), ok)


def _result(solver: PrioritySolver, prep: list[_Prepared], u: np.ndarray, box_lo: np.ndarray,
            box_hi: np.ndarray, iterations: int, ok: bool) -> SolveResult:
    tol = 1e-6
    active, residual = [], []
    for p in prep:
        mask = np.zeros(p.m, dtype=bool)
        if p.Min.shape[0]:
            val = p.Min @ u
            hit = (val <= p.lo + tol * (1.0 + np.abs(np.nan_to_num(p.lo)))) | (
                val >= p.hi - tol * (1.0 + np.abs(np.nan_to_num(p.hi))))
            mask[p.ineq] = hit
        active.append(mask)
        residual.append(float(np.linalg.norm(p.Meq @ u - p.beq)) if p.Meq.shape[0] else 0.0)
    with np.errstate(invalid="ignore"):  # infinite limits give inf - inf; those joints are never saturated
        saturated = (u >= box_hi - tol * (1.0 + np.abs(box_hi))) | (u <= box_lo + tol * (1.0 + np.abs(box_lo)))
    nan = [float("nan")] * len(prep)
    return SolveResult(qdot=u * solver._wq_isqrt, active=active, saturated=saturated, scale=1.0,
                       feasible=ok, sigma_min=nan, damping=list(nan), residual=residual,
                       iterations=iterations, dropped=[p.dropped for p in prep], backend="daqp")
