"""The prioritised cascade: each level solved in the null space of the levels above it.

Level ``k`` (rows ``M_k u = b_k`` in the scaled variable, :mod:`~itasc_core.control.prepared`)
is solved in the null space of levels ``1..k-1`` (the paper's eq. (22), generalised
recursively):

.. math::

    u_k = u_{k-1} + Z_{k-1} (M_k Z_{k-1})^\\# (b_k - M_k u_{k-1}),

with ``Z`` an orthonormal basis of the remaining null space (cheaper and better conditioned
than the projector ``N = I - A^# A``, and identical in effect: ``N = Z Z^T``). The basis
shrinks by the directions a level uses, so a lower level can never change the velocities of
a higher one. Active inequality rows of a level are solved as a stage before its equality
rows; joints held at a limit are fixed before the first stage.

Damping (singularity robustness): each singular value ``s_i`` of a projected level is
inverted as ``s_i / (s_i^2 + lambda_i^2)`` with ``lambda_i^2 = (1 - (s_i / eps)^2)
lambda_max^2`` for ``s_i < eps`` and 0 otherwise (Maciejewski & Klein / Nakamura & Hanafusa,
applied per singular direction after Chiaverini): away from singularities the inverse is exact.

Each stage's factorisation is kept (``_factors``; per hierarchy solve the list ``_trace``)
because the solution is linear in the targets for a fixed active set: the active set's
release estimate and the top level's scaling read their answers from it without solving
again. A factorisation is the tuple ``(M, b, Z, U, inv, Vt, k, damped, MZ)``: the stage's
rows and targets, the null space it was solved in (None: all of ``u``), the SVD of ``M Z``
with ``U`` of ``k`` columns and the damped inverse singular values ``inv``, whether any was
damped, and ``M Z`` itself; ``U`` is None for a stage that had no freedom left.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import lapack

from itasc_core.control.prepared import PreparedLevel

#: per level, the smallest singular value of its projected equality rows and the largest damping used
Diagnostics = tuple[list[float], list[float]]


def svd(M: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The SVD ``M = U diag(s) Vt`` straight from LAPACK (numpy's wrapper costs more than the factorisation here).

    Args:
        M: ``(m, r)`` matrix.

    Returns:
        ``U`` ``(m, k)`` with ``k = min(m, r)`` (exactly as wide as ``s``), ``s`` ``(k,)``
        descending, ``Vt`` ``(r, r)`` always square: its last ``r - rank`` rows span the null
        space of ``M``.
    """
    U, s, Vt, info = lapack.dgesdd(M, compute_uv=1, full_matrices=1 if M.shape[0] < M.shape[1] else 0)
    if info != 0:  # divide and conquer rarely fails; the QR-iteration driver is the standard fallback
        U, s, Vt = np.linalg.svd(M, full_matrices=True)
        U = U[:, :s.shape[0]]
    return U, s, Vt


class Hierarchy:
    """The cascade's solves, a base of :class:`~itasc_core.control.solver.PrioritySolver`.

    The solver's constructor sets the configuration (``n``, ``eps``, ``lambda_max``, ``rank_tol``,
    ``_eye``) and the state the stages leave for the layers above: ``_solves`` (hierarchy
    solves so far), ``_factors`` (the last stage's factorisation), ``_trace`` (the last
    hierarchy solve's stages as ``(level, active rows or None, factorisation)``) and ``_u_top``
    (level 0's solution in the last hierarchy solve); ``_rest`` (zero velocity in the solve's variable
    when it is relative to a centre, else None).
    """

    n: int
    eps: float
    lambda_max: float
    rank_tol: float
    _eye: np.ndarray
    _solves: int
    _factors: tuple
    _trace: list
    _u_top: np.ndarray
    _rest: np.ndarray | None

    def _stage(self, M: np.ndarray, b: np.ndarray, u: np.ndarray | None, Z: np.ndarray | None,
               null_space: bool = True) -> tuple[np.ndarray, np.ndarray, float, float]:
        """One stage of the cascade: ``u + Z (M Z)^#_damped (b - M u)``, and the null space left.

        The damped inverse takes each singular value ``s_i`` of ``M Z`` to ``s_i / (s_i^2 +
        lambda_i^2)`` with ``lambda_i^2 = (1 - (s_i / eps)^2) lambda_max^2`` below ``eps`` and 0
        above. The stage's factorisation is left in ``_factors``. With ``_rest`` set (the variable's
        origin moved to the solver's ``centre``; ``_rest`` is where zero velocity lies), a damped
        direction ``i`` minimises ``(s_i y_i - r_i)^2 + lambda_i^2 (y_i + g_i)^2``, ``g`` the stage's
        solution so far relative to ``_rest`` in its singular directions: the damping pulls towards
        rest wherever the origin lies.

        Args:
            M: ``(m, n)`` the stage's rows [weighted row units per scaled joint unit].
            b: ``(m,)`` their targets [weighted row units].
            u: the solution of the stages above [scaled joint units]; None for 0.
            Z: ``(n, f)`` orthonormal basis of the null space they leave; None for all of ``u``.
            null_space: False for the last stage, whose remaining null space nobody needs:
                ``Z`` is returned as it came.

        Returns:
            The new solution, the basis of the null space that remains (of the directions with
            singular values above ``rank_tol`` removed), the smallest singular value of ``M Z``
            (inf for an empty stage) and the damping ``lambda`` at it.
        """
        MZ = M if Z is None else M @ Z
        r = b if u is None else b - M @ u
        U, s, Vt = svd(MZ)
        k = s.shape[0]
        if k == 0:
            return (np.zeros(self.n) if u is None else u), (Z if Z is not None else self._eye), np.inf, 0.0
        s_min = float(s[-1])
        eps = self.eps
        if s_min >= eps:  # away from singularities: the exact pseudo-inverse
            inv = 1.0 / s
            lam = 0.0
        else:
            lam2 = (1.0 - (np.minimum(s, eps) / eps) ** 2) * self.lambda_max ** 2
            denom = s * s + lam2
            inv = np.divide(s, denom, out=np.zeros_like(s), where=denom > 0.0)
            lam = float(np.sqrt(lam2[-1]))
        y = inv * (U.T @ r)  # U has k columns (svd)
        if lam > 0.0 and self._rest is not None:
            # the damping pulls the velocity towards rest, wherever the variable's origin lies
            d = -self._rest if u is None else u - self._rest
            g = d if Z is None else Z.T @ d
            y = y - np.divide(lam2, denom, out=np.zeros_like(s), where=denom > 0.0) * (Vt[:k] @ g)
        z = Vt[:k].T @ y
        self._factors = (M, b, Z, U, inv, Vt, k, lam > 0.0, MZ)
        step = z if Z is None else Z @ z
        if not null_space:
            return (step if u is None else u + step), Z, s_min, lam
        rank = k if s_min > self.rank_tol else int(np.count_nonzero(s > self.rank_tol))
        return (step if u is None else u + step), (Vt[rank:].T if Z is None else Z @ Vt[rank:].T), s_min, lam

    def _hierarchy(self, prep: list[PreparedLevel], states: list[np.ndarray], box: np.ndarray,
                   box_lo: np.ndarray | None, box_hi: np.ndarray | None, scale_top: float | None
                   ) -> tuple[np.ndarray, Diagnostics]:
        """The levels ``prep`` solved one after the other, each in the null space of those above.

        Eq. (22) generalised: ``u_k = u_{k-1} + Z_{k-1} (M_k Z_{k-1})^# (b_k - M_k u_{k-1})``.
        Joints held at a limit are fixed first (``u`` at the limit, ``Z`` the other joints); a
        level's active inequality rows are solved as one stage with its equality rows when that
        stage is undamped, otherwise as a stage of their own before them. Records every stage in
        ``_trace`` and level 0's solution in ``_u_top``.

        Args:
            prep: the levels, highest priority first.
            states: per level, its inequality rows' state (0 inactive, -1 at ``lo``, +1 at ``hi``).
            box: ``(n,)`` per joint 0 (free), +1 (held at ``box_hi``) or -1 (held at ``box_lo``).
            box_lo, box_hi: ``(n,)`` joint limits [scaled joint units]; read only where ``box`` holds.
            scale_top: factor on level 0's equality targets; None for 1.

        Returns:
            The solution ``u`` [scaled joint units] and the per-level diagnostics.
        """
        self._solves += 1
        n = self.n
        u: np.ndarray | None = None
        Z: np.ndarray | None = None
        if np.count_nonzero(box):
            fixed = box != 0
            u = np.zeros(n)
            u[fixed] = np.where(box[fixed] > 0, box_hi[fixed], box_lo[fixed])
            Z = self._eye[:, ~fixed]
        sig, lam = [], []
        trace = self._trace = []
        last = len(prep) - 1
        for k, p in enumerate(prep):
            if k == 1:
                self._u_top = np.zeros(n) if u is None else u
            st = states[k]
            free_dims = n if Z is None else Z.shape[1]
            beq = p.beq if (scale_top is None or k != 0) else p.beq * scale_top
            if not free_dims:
                # no freedom left: nothing to solve, but its rows still rank the solutions
                # (see _release_estimate)
                if st.shape[0] and st.any():
                    act = st != 0
                    trace.append((k, act.nonzero()[0], (p.Min[act], np.where(st[act] > 0, p.hi[act], p.lo[act]),
                                                        None, None, None, None, 0, False, None)))
                if p.Meq.shape[0]:
                    trace.append((k, None, (p.Meq, beq, None, None, None, None, 0, False, None)))
                sig.append(np.inf)
                lam.append(0.0)
                continue
            if st.shape[0] and np.count_nonzero(st):
                act = st != 0
                g = np.where(st[act] > 0, p.hi[act], p.lo[act])
                if p.Meq.shape[0]:
                    # active rows and equalities together when they do not conflict (the same
                    # solution and null space as the two sub-levels, one factorisation less)
                    u2, Z2, smin, lmax = self._stage(np.vstack((p.Min[act], p.Meq)), np.concatenate((g, beq)),
                                                     u, Z)
                    if smin >= self.eps:
                        u, Z = u2, Z2
                        trace.append((k, act.nonzero()[0], self._factors))
                        sig.append(smin)
                        lam.append(0.0)
                        continue
                u, Z, _, _ = self._stage(p.Min[act], g, u, Z)
                trace.append((k, act.nonzero()[0], self._factors))
                free_dims = Z.shape[1]
            if p.Meq.shape[0] and free_dims:
                u, Z, smin, lmax = self._stage(p.Meq, beq, u, Z, null_space=k < last)
                trace.append((k, None, self._factors))
            elif p.Meq.shape[0]:
                trace.append((k, None, (p.Meq, beq, None, None, None, None, 0, False, None)))
                smin, lmax = np.inf, 0.0
            else:
                smin, lmax = np.inf, 0.0
            sig.append(smin)
            lam.append(lmax)
        return (np.zeros(n) if u is None else u), (sig, lam)


def stage_step(factors: tuple, r: np.ndarray) -> np.ndarray:
    """What a solved stage adds to the solution for targets ``r``: ``Z (M Z)^#_damped r``.

    With the active set and the saturation fixed, the cascade is linear in its targets, so the
    stored factorisation answers for other targets without a new SVD.

    Args:
        factors: the stage's factorisation ``(M, b, Z, U, inv, Vt, k, damped, MZ)`` (``U`` not None).
        r: ``(m,)`` targets of the stage's rows [weighted row units].

    Returns:
        ``(n,)`` the step [scaled joint units].
    """
    _, _, Z, U, inv, Vt, k, _, _ = factors
    z = Vt[:k].T @ (inv * (U[:, :k].T @ r))
    return z if Z is None else Z @ z


def errors(prep: list[PreparedLevel], states: list[np.ndarray], u: np.ndarray,
           scale_top: float | None) -> list[float]:
    """Per level, how far ``u`` misses it: ``||M_eq u - b_eq|| + ||max(0, wrong side of active rows)||``.

    Args:
        prep: the levels, highest first.
        states: per level, its inequality rows' state (0 inactive, -1 at ``lo``, +1 at ``hi``).
        u: the solution [scaled joint units].
        scale_top: factor on level 0's equality targets; None for 1.

    Returns:
        Per level, the equality residual plus the norm of the active rows' violations
        [weighted row units].
    """
    out = residuals(prep, u, scale_top)
    for k, (p, st) in enumerate(zip(prep, states, strict=True)):
        if st.shape[0] and st.any():
            act = st != 0
            val = p.Min[act] @ u
            wrong = np.where(st[act] > 0, val - p.hi[act], p.lo[act] - val)
            out[k] += float(np.sqrt(np.sum(np.maximum(wrong, 0.0) ** 2)))
    return out


def residuals(prep: list[PreparedLevel], u: np.ndarray, scale_top: float | None) -> list[float]:
    """Per level, the weighted norm of the equality error ``||W^1/2 (A qdot - target)|| = ||M_eq u - b_eq||``.

    Args:
        prep: the levels, highest first.
        u: the solution [scaled joint units].
        scale_top: factor on level 0's equality targets; None for 1.

    Returns:
        Per level the residual [weighted row units]; 0 for a level without equality rows.
    """
    out = []
    for k, p in enumerate(prep):
        if p.Meq.shape[0]:
            e = p.Meq @ u - (p.beq if (scale_top is None or k != 0) else p.beq * scale_top)
            out.append(math.sqrt(float(e @ e)))
        else:
            out.append(0.0)
    return out
