"""The prioritised solve's common case compiled in one call (numba): the same arithmetic as
:class:`itasc_core.control.solver.PrioritySolver` for it, without ~150 small numpy calls.

The common case (the paper's task at almost every step): one or two levels, every row usable
(finite ``A``, bounds and weights, weights > 0, ``lower <= upper``), no inequality row active
at the start nor violated by the result, no joint at a limit. Then the solve is the hierarchy
of eqs. (20)-(22) on the equality rows only: per level the SVD of ``M Z`` (damped below
``eps``), its step, and the null space ``Z`` that remains. Anything else
(status 0) goes to the general solver, which computes the whole thing from scratch.

numba is optional: without it (:data:`AVAILABLE` False) every call takes the general path.
Compiled functions are cached on disk when the cache directory is writable; otherwise numba
compiles them again in each process (a few seconds on the first call).
"""

from __future__ import annotations

import math
import warnings

import numpy as np

try:
    import numba
except ImportError:  # the general path is complete without it
    numba = None

AVAILABLE = numba is not None


def _jit(f):
    if numba is None:
        return f
    try:
        return numba.njit(cache=True)(f)
    except RuntimeError:  # no writable cache location: compiled per process instead
        return numba.njit(f)


@_jit
def _prepare(A, lower, upper, weights, wq_isqrt, unit_wq):  # pragma: no cover - compiled
    """A level's equality rows ``M``, ``b`` and its inequality rows' ``M_in`` and tolerant bounds,
    scaled as :class:`prepared.PreparedLevel` does; ok False where the general path must decide."""
    m, n = A.shape
    n_eq = 0
    n_in = 0
    unit_rows = True
    eq = np.zeros(m, dtype=np.bool_)
    ineq = np.zeros(m, dtype=np.bool_)
    sw = np.empty(m)
    for i in range(m):
        w = weights[i]
        lo = lower[i]
        hi = upper[i]
        if not (math.isfinite(w) and w > 0.0 and lo <= hi):
            return False, A, lower, A, lower, lower
        for j in range(n):
            if not math.isfinite(A[i, j]):
                return False, A, lower, A, lower, lower
        sw[i] = math.sqrt(w)
        if sw[i] != 1.0:
            unit_rows = False
        if lo == hi and abs(lo) < np.inf:
            eq[i] = True
            n_eq += 1
        elif lo > -np.inf or hi < np.inf:
            ineq[i] = True
            n_in += 1
    scaled = not (unit_rows and unit_wq)
    M = np.empty((n_eq, n))
    b = np.empty(n_eq)
    M_in = np.empty((n_in, n))
    lo_tol = np.empty(n_in)
    hi_tol = np.empty(n_in)
    ke = 0
    ki = 0
    for i in range(m):
        if not (eq[i] or ineq[i]):
            continue
        # S = sw[:, None] * wq_isqrt, then A * S: the general path's order of the products
        row = M[ke] if eq[i] else M_in[ki]
        for j in range(n):
            row[j] = A[i, j] * (sw[i] * wq_isqrt[j]) if scaled else A[i, j]
        if eq[i]:
            b[ke] = lower[i] if unit_rows else lower[i] * sw[i]
            ke += 1
        else:
            lo = lower[i] * sw[i]
            hi = upper[i] * sw[i]
            lo_tol[ki] = lo - 1e-9 * (1.0 + abs(lo))
            hi_tol[ki] = hi + 1e-9 * (1.0 + abs(hi))
            ki += 1
    return True, M, b, M_in, lo_tol, hi_tol


@_jit
def _stage(M, b, u, Z, has_Z, last, eps, lambda_max, rank_tol):  # pragma: no cover - compiled
    """:meth:`hierarchy.Hierarchy._stage` (``Z`` the identity and ``u`` zero while not has_Z)."""
    if has_Z:
        MZ = M @ Z
        r = b - M @ u
    else:
        MZ = M
        r = b
    # Vt square for wide matrices (its last rows span the null space), U as wide as s: hierarchy.svd
    U, s, Vt = np.linalg.svd(MZ, full_matrices=MZ.shape[0] < MZ.shape[1])
    k = s.shape[0]
    s_min = s[k - 1]
    if s_min >= eps:
        inv = 1.0 / s
        lam = 0.0
    else:
        inv = np.zeros(k)
        lam2 = np.empty(k)
        for i in range(k):
            c = min(s[i], eps) / eps
            lam2[i] = (1.0 - c ** 2) * lambda_max ** 2
            denom = s[i] * s[i] + lam2[i]
            if denom > 0.0:
                inv[i] = s[i] / denom
        lam = math.sqrt(lam2[k - 1])
    z = Vt[:k].T @ (inv * (U.T @ r))
    u_new = u + Z @ z if has_Z else z
    if last:
        return u_new, Z, s_min, lam
    rank = k
    if not s_min > rank_tol:
        rank = 0
        for i in range(k):
            if s[i] > rank_tol:
                rank += 1
    N = np.ascontiguousarray(Vt[rank:].T)
    return u_new, (Z @ N if has_Z else N), s_min, lam


@_jit
def _solve_common(A0, lo0, hi0, w0, A1, lo1, hi1, w1, two, wq_isqrt, unit_wq, box_lo, box_hi, has_box,
                 eps, lambda_max, rank_tol):  # pragma: no cover - compiled
    """One or two levels (``two`` False: level 1's arrays are ignored) in the common case.

    Returns ``(ok, u, diag)`` with ``u`` the scaled solution and ``diag`` =
    ``[sigma_min_0, damping_0, residual_0, sigma_min_1, damping_1, residual_1]``; ok False:
    not the common case, nothing decided.
    """
    n = A0.shape[1]
    diag = np.zeros(6)
    ok0, M0, b0, Mi0, lt0, ht0 = _prepare(A0, lo0, hi0, w0, wq_isqrt, unit_wq)
    if not ok0:
        return False, np.zeros(n), diag
    ok1, M1, b1, Mi1, lt1, ht1 = _prepare(A1, lo1, hi1, w1, wq_isqrt, unit_wq)
    if two and not ok1:
        return False, np.zeros(n), diag
    u = np.zeros(n)
    Z = np.empty((n, 0))
    has_Z = False
    levels = 2 if two else 1
    for k in range(levels):
        M = M0 if k == 0 else M1
        b = b0 if k == 0 else b1
        free = Z.shape[1] if has_Z else n
        if M.shape[0] and free:
            u, Z, smin, lam = _stage(M, b, u, Z, has_Z, k == levels - 1, eps, lambda_max, rank_tol)
            has_Z = True
        else:
            smin, lam = np.inf, 0.0
        diag[3 * k] = smin
        diag[3 * k + 1] = lam
    for j in range(n):
        if not math.isfinite(u[j]):
            return False, u, diag
        if has_box and (u[j] > box_hi[j] or u[j] < box_lo[j]):
            return False, u, diag
    for k in range(levels):
        M = M0 if k == 0 else M1
        b = b0 if k == 0 else b1
        Mi = Mi0 if k == 0 else Mi1
        if Mi.shape[0]:
            val = Mi @ u
            lt = lt0 if k == 0 else lt1
            ht = ht0 if k == 0 else ht1
            for i in range(Mi.shape[0]):
                if lt[i] - val[i] > 0.0 or val[i] - ht[i] > 0.0:
                    return False, u, diag
        if M.shape[0]:
            e = M @ u - b
            diag[3 * k + 2] = math.sqrt(e @ e)
    return True, u, diag


_compiled = False


def solve_common(A0: np.ndarray, lo0: np.ndarray, hi0: np.ndarray, w0: np.ndarray, A1: np.ndarray,
                 lo1: np.ndarray, hi1: np.ndarray, w1: np.ndarray, two: bool, wq_isqrt: np.ndarray,
                 unit_wq: bool, box_lo: np.ndarray, box_hi: np.ndarray, has_box: bool, eps: float,
                 lambda_max: float, rank_tol: float) -> tuple[bool, np.ndarray, np.ndarray]:
    """See :func:`_solve_common`; the first call compiles (or loads the cache) without numba's
    advice on contiguous products: those operands are views on purpose (the general path's
    products, the same numbers)."""
    global _compiled
    args = (A0, lo0, hi0, w0, A1, lo1, hi1, w1, two, wq_isqrt, unit_wq, box_lo, box_hi, has_box, eps,
            lambda_max, rank_tol)
    if _compiled:
        return _solve_common(*args)
    with warnings.catch_warnings():
        if numba is not None:
            warnings.simplefilter("ignore", numba.NumbaPerformanceWarning)
        out = _solve_common(*args)
    _compiled = True
    return out


def warm_up() -> None:
    """Compile (or load from the cache) now, once per process: a solver built before its control
    loop starts must not spend its first step compiling."""
    if _compiled or numba is None:
        return
    A = np.eye(2)
    v = np.zeros(2)
    w = np.ones(2)
    solve_common(A, v, v, w, A, v, v, w, True, w, True, v, v, False, 0.02, 0.05, 1e-9)
