"""Optional hierarchical-QP backend for :class:`~itasc_core.control.solver.PrioritySolver` (DAQP).

Selected with ``PrioritySolver(..., backend="daqp")``; the null-space solver stays
the default. DAQP (Arnström, Bemporad & Axehill 2022) solves a hierarchy of
least-squares problems with inequalities natively: every level's rows enter as
soft constraints ``lower <= M u <= upper`` separated by break points, and the
joint velocity box as hard simple bounds. Each level minimises its squared
violation without increasing any higher level's, which is the same strict
priority as eq. (22); weights and ``W_q`` enter through the same scaling as the
null-space solver (rows by ``sqrt(w)``, variable ``u = W_q^1/2 qdot``), with one
residual variable per row so that DAQP's row normalisation cannot undo the
weights (see :func:`solve_daqp`).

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

from itasc_core.control.levels import SolveResult
from itasc_core.control.prepared import PreparedLevel
from itasc_core.control.solver import PrioritySolver

_SOFT = 8  # DAQP sense flag: a soft constraint, the building block of its hierarchies
_EQUALITY = 5  # DAQP sense flag: an equality constraint


def solve_daqp(solver: PrioritySolver, prep: list[PreparedLevel], lo_q: np.ndarray | None,
               hi_q: np.ndarray | None) -> SolveResult:
    """Solve the prepared levels with DAQP's hierarchical mode.

    DAQP normalises every constraint row, so weighted rows given to it directly would
    lose their weights. Each weighted row ``m_i u`` therefore gets a residual variable
    ``t_i`` with the hard row ``lower_i <= m_i u - t_i <= upper_i``, and the level's soft
    rows are ``t_i = 0`` (unit rows: nothing to normalise). A level then minimises
    ``sum t_i^2 = sum w_i (a_i qdot - target_i)^2`` (eq. (20)'s ``W_y``), as the null-space
    solver does.
    """
    import daqp  # imported here: the default backend must not need it

    n = solver.n
    if lo_q is None:
        box_lo, box_hi = np.full(n, -np.inf), np.full(n, np.inf)
    else:
        box_lo, box_hi = lo_q * solver._wq_sqrt, hi_q * solver._wq_sqrt
    blocks, lows, highs, sizes = [], [], [], []
    for p in prep:
        rows = p.Meq.shape[0] + p.Min.shape[0]
        if rows == 0:
            continue
        blocks += [p.Meq, p.Min]
        lows += [p.beq, p.lo]
        highs += [p.beq, p.hi]
        sizes.append(rows)
    if not blocks:
        u = np.clip(np.zeros(n), box_lo, box_hi)
        return _result(solver, prep, u, box_lo, box_hi, 1, True)
    M = np.vstack(blocks)
    m = M.shape[0]
    nv = n + m
    # hard rows [M, -I] (u, t) within the bounds, then the soft rows [0, I] t = 0, level by level
    A = np.zeros((2 * m, nv))
    A[:m, :n] = M
    A[:m, n:] = -np.eye(m)
    A[m:, n:] = np.eye(m)
    lower_rows = np.concatenate(lows)
    upper_rows = np.concatenate(highs)
    lower = np.concatenate((box_lo, np.full(m, -np.inf), lower_rows, np.zeros(m)))
    upper = np.concatenate((box_hi, np.full(m, np.inf), upper_rows, np.zeros(m)))
    sense = np.zeros(lower.shape[0], dtype=np.int32)
    hard = slice(nv, nv + m)
    sense[hard] = np.where(lower_rows == upper_rows, _EQUALITY, 0)
    sense[nv + m:] = _SOFT
    breaks = [nv + m]
    for rows in sizes:
        breaks.append(breaks[-1] + rows)
    x, _, exitflag, info = daqp.solve(None, None, A, upper, lower, sense, np.asarray(breaks, dtype=np.int32))
    ok = exitflag in (1, 2)  # 2: optimal with some soft rows violated, the normal case for lower levels
    u = np.asarray(x, dtype=float)[:n] if ok else np.zeros(n)
    return _result(solver, prep, u, box_lo, box_hi, int(info.get("iterations", 0)), ok)


def _result(solver: PrioritySolver, prep: list[PreparedLevel], u: np.ndarray, box_lo: np.ndarray,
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
