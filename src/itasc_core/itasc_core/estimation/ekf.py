"""Extended Kalman filter on the uncertainty coordinates (the model update and estimation block).

docs/method.md (the paper's section VI): the state is the vector of
uncertainty coordinates and their velocities,

.. math::

    x = [\\chi_u, \\dot\\chi_u] \\in R^{2 n_u},

with a constant velocity motion model ``ddot chi_u = 0`` driven by discrete
white-noise acceleration of standard deviation ``accel_noise`` per coordinate
(Bar-Shalom, *Estimation with Applications to Tracking and Navigation*, p. 274;
the model of filterpy's ``Q_discrete_white_noise(2, dt, var, order_by_dim=False)``):

.. math::

    F = \\begin{bmatrix} I & dt I \\\\ 0 & I \\end{bmatrix},\\qquad
    Q = \\begin{bmatrix} dt^4/4\\, \\Sigma_a & dt^3/2\\, \\Sigma_a \\\\
                         dt^3/2\\, \\Sigma_a & dt^2\\, \\Sigma_a \\end{bmatrix}.

Measurement equations ``z = h(q, chi_f, chi_u)`` come from the task model
(estimation/measurements.py): the caller passes the predicted measurement ``h``
at the current estimate and its Jacobian ``H_u = dh/dchi_u``, so the filter
itself stays generic. Each sensor updates when its measurement arrives
(:meth:`UncertaintyEKF.update` with the measurement's time predicts to it
first); a chi-square gate on the innovation's Mahalanobis distance rejects
outliers. External estimators (the people tracker, the vision) set their
coordinates directly with :meth:`UncertaintyEKF.set_external`, with their own
covariance and velocity, instead of being filtered a second time as if they
were raw measurements. :meth:`UncertaintyEKF.hold` keeps coordinates at a value
while nothing observes them (loop d without a laser reading, as in the paper).

Attributes are named as in filterpy and the textbook: ``x``, ``P``, and after
an update ``y`` (innovation), ``S``, ``K``. The process noise is written out in
closed form (importing filterpy pulls in scipy.stats, about 0.7 s of CPU at
each node's start); the predict and update steps are written out because filterpy's
``ExtendedKalmanFilter`` has one fixed measurement size and copies its inputs
at every call, while here each sensor brings its own size at its own rate and
a step must cost microseconds: the prediction keeps ``F`` and ``Q`` for the last
``dt`` (a control loop's period) and is two matrix products, a scalar measurement (most
of them) needs no matrix inverse, and several measurements with independent
noise (a diagonal ``R``, the controller's case) are applied through the Cholesky
factor of ``S``: for the linearised model that is what one scalar update after
the other computes (the same posterior and the same gate), in two LAPACK calls.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache

import numpy as np
from scipy.linalg import blas, lapack
from scipy.special import gammaincinv

from itasc_core.numeric import is_float_vector

__all__ = ["UncertaintyEKF"]

Index = int | str | slice | Sequence[int] | Sequence[str] | np.ndarray


@lru_cache(maxsize=256)
def _gate_threshold(prob: float, dof: int) -> float:
    # the chi-square quantile, as scipy.stats.chi2.ppf computes it; the (probability, dimension)
    # pairs in a task are few
    return float(2.0 * gammaincinv(0.5 * dof, prob)) if prob < 1.0 else np.inf


def _as_matrix(value, k: int, what: str) -> np.ndarray:
    """A covariance given as scalar (variance), ``(k,)`` (variances) or ``(k, k)``."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        return np.eye(k) * float(a)
    if a.shape == (k,):
        return np.diag(a)
    if a.shape == (k, k):
        return 0.5 * (a + a.T)
    raise ValueError(f"{what}: expected a scalar, ({k},) or ({k}, {k}), got shape {a.shape}")


class UncertaintyEKF:
    """EKF with a constant velocity model on named uncertainty coordinates ``chi_u``.

    Args:
        names: the uncertainty coordinates' names, in state order (``n_u`` of them).
        accel_noise: ``(n_u,)`` or scalar standard deviation of the white-noise
            acceleration of each coordinate [unit / s^2]. Raise it for coordinates
            that change quickly (a walking person), lower it for calibration-like
            ones (the front plane's pose); it sets how fast old measurements fade.
        P0_pos: initial covariance of ``chi_u`` [unit^2] (scalar, ``(n_u,)`` or
            ``(n_u, n_u)``): how wrong the model may be before any measurement.
        P0_vel: initial covariance of ``chidot_u`` [(unit/s)^2].
        t0: time of the initial estimate [s] (the time base of :meth:`predict_to`).
        max_lag: a measurement older than the estimate by up to this much [s] is
            applied at the estimate's time; an older one is rejected.
    """

    def __init__(self, names: Sequence[str], accel_noise: np.ndarray | float, P0_pos, P0_vel,
                 t0: float | None = None, max_lag: float = 0.1) -> None:
        self.names = list(names)
        nu = len(self.names)
        if nu == 0:
            raise ValueError("UncertaintyEKF needs at least one uncertainty coordinate")
        if len(set(self.names)) != nu:
            raise ValueError(f"duplicate uncertainty coordinate names: {self.names}")
        self.nu = nu
        sa = np.broadcast_to(np.asarray(accel_noise, dtype=float), (nu,)).copy()
        if not np.all(np.isfinite(sa)) or np.any(sa < 0):
            raise ValueError("accel_noise must be finite and >= 0")
        self.accel_noise = sa
        self._var_a = sa * sa
        self._P0_pos = _as_matrix(P0_pos, nu, "P0_pos")
        self._P0_vel = _as_matrix(P0_vel, nu, "P0_vel")
        self._index = {name: i for i, name in enumerate(self.names)}
        self.max_lag = float(max_lag)
        n = 2 * nu
        self.x = np.zeros(n)
        self.P = np.zeros((n, n))
        self._I = np.eye(n)
        self._diag = np.arange(nu)
        # Q(dt) = dt^4 Q_pp + dt^3 Q_pv + dt^2 Q_vv: the discrete white-noise model at dt = 1 (state
        # ordered by derivative) split by powers of dt, scaled per coordinate; only the powers change
        # from one prediction to the next
        self._Q_pp = np.zeros((n, n))
        self._Q_pp[:nu, :nu] = np.diag(0.25 * self._var_a)
        self._Q_pv = np.zeros((n, n))
        self._Q_pv[:nu, nu:] = np.diag(0.5 * self._var_a)
        self._Q_pv[nu:, :nu] = np.diag(0.5 * self._var_a)
        self._Q_vv = np.zeros((n, n))
        self._Q_vv[nu:, nu:] = np.diag(self._var_a)
        self._q_dt: tuple = (math.nan, None, None, None)  # (dt, F, F^T, Q) of the last prediction
        self.held = np.zeros(nu, dtype=bool)
        self._any_held = False  # held.any(), kept by the methods that change held
        self._held_value = np.zeros(nu)
        self.y = np.zeros(0)
        self._S = np.zeros((0, 0))
        self._K = np.zeros((n, 0))
        self._lazy: tuple | None = None  # (S, its Cholesky factor, L^-1 H P) of a stacked update: K on demand
        self._external_blocks: dict[bytes, tuple] = {}
        self._views: tuple = (None, None)
        self.mahalanobis2 = 0.0
        self.accepted = 0
        self.rejected = 0
        self.t: float | None = t0
        self.reset()

    # ------------------------------------------------------------------ state
    @property
    def chi_u(self) -> np.ndarray:
        """Estimated uncertainty coordinates ``chi_u_hat`` (a copy)."""
        return self.x[: self.nu].copy()

    @property
    def chidot_u(self) -> np.ndarray:
        """Estimated velocities ``chidot_u_hat`` (a copy), for the ``B chidot_u`` term of eq. (20)."""
        return self.x[self.nu:].copy()

    @property
    def P_pos(self) -> np.ndarray:
        """Covariance of ``chi_u`` (a copy)."""
        return self.P[: self.nu, : self.nu].copy()

    def reset(self, chi_u: np.ndarray | None = None, chidot_u: np.ndarray | None = None) -> None:
        """Back to the prior: the given state (default 0) with covariances ``P0_pos``, ``P0_vel``."""
        nu = self.nu
        self.x[:nu] = 0.0 if chi_u is None else np.asarray(chi_u, dtype=float)
        self.x[nu:] = 0.0 if chidot_u is None else np.asarray(chidot_u, dtype=float)
        self.P[:] = 0.0
        self.P[:nu, :nu] = self._P0_pos
        self.P[nu:, nu:] = self._P0_vel
        self.held[:] = False
        self._any_held = False

    def indices(self, idx: Index) -> np.ndarray:
        """Integer positions of coordinates given by index, slice, name or a sequence of them."""
        if isinstance(idx, str):
            return np.array([self._index[idx]])
        if isinstance(idx, slice):
            return np.arange(self.nu)[idx]
        if isinstance(idx, (int, np.integer)):
            return np.array([int(idx)])
        items = list(idx)
        if items and isinstance(items[0], str):
            return np.array([self._index[s] for s in items])
        out = np.asarray(items, dtype=int)
        if np.any(out < 0) or np.any(out >= self.nu):
            raise IndexError(f"uncertainty coordinate index out of range 0..{self.nu - 1}: {out}")
        return out

    # ------------------------------------------------------------------ prediction
    def predict(self, dt: float) -> None:
        """Constant velocity prediction over ``dt`` [s]: ``x = F x``, ``P = F P F^T + Q``."""
        if not (dt >= 0.0 and dt < math.inf):  # NaN fails both comparisons
            raise ValueError(f"predict: dt must be finite and >= 0, got {dt}")
        if dt == 0.0:
            return
        views = self._views
        if views[0] is not self.x or views[1] is not self.P:  # x or P replaced: new views
            views = self._views = self._block_views()
        _, P, x_pos, x_vel = views
        x_pos += dt * x_vel
        # a control loop predicts over the same dt every step: F, F^T and Q are kept for the last dt
        # (Q = dt^4 Q_pp + dt^3 Q_pv + dt^2 Q_vv)
        q_dt = self._q_dt
        if q_dt[0] != dt:
            F = self._I.copy()
            F[:self.nu, self.nu:] = dt * np.eye(self.nu)
            q_dt = self._q_dt = (dt, F, F.T.copy(), self.process_noise(dt))
        _, F, F_T, Q = q_dt
        # F P F^T as two 2n x 2n products (fewer calls than the four blocks), then made exactly
        # symmetric (the products round the two triangles differently)
        np.matmul(F @ P, F_T, out=P)
        P += P.T  # numpy buffers the overlapping transpose: P + P^T, symmetric to the last bit
        P *= 0.5
        P += Q
        if self._any_held:
            self._apply_hold()
        if self.t is not None:
            self.t += dt

    def _block_views(self) -> tuple:
        nu, x = self.nu, self.x
        return x, self.P, x[:nu], x[nu:]

    def predict_to(self, t: float) -> bool:
        """Predict to time ``t`` [s]; False (and no change) if ``t`` is older than the estimate."""
        if self.t is None:
            self.t = float(t)
            return True
        dt = float(t) - self.t
        if dt < 0.0:
            return False
        self.predict(dt)
        self.t = float(t)
        return True

    def process_noise(self, dt: float) -> np.ndarray:
        """``Q`` over ``dt`` (for inspection; :meth:`predict` adds it without forming it)."""
        return dt ** 4 * self._Q_pp + dt ** 3 * self._Q_pv + dt * dt * self._Q_vv

    # ------------------------------------------------------------------ correction
    def update(self, z: np.ndarray, h: np.ndarray, H_u: np.ndarray, R: np.ndarray, gate: float = 0.999,
               t: float | None = None, angular: np.ndarray | None = None) -> bool:
        """Correct with one sensor's measurement ``z`` (EKF update, Joseph form).

        Args:
            z: ``(m,)`` measurement.
            h: ``(m,)`` predicted measurement ``h(q, chi_f, chi_u_hat)`` at the current estimate.
            H_u: ``(m, n_u)`` Jacobian ``dh/dchi_u`` at the current estimate.
            R: measurement noise covariance (scalar, ``(m,)`` variances or ``(m, m)``). Given as
                variances (independent noise), the rows are applied as the sequential scalar
                updates do (:meth:`_update_sequential`: the same posterior and gate, through the
                Cholesky factor of ``S`` instead of a general inverse).
            gate: probability of the chi-square acceptance region for the innovation's
                squared Mahalanobis distance ``y^T S^-1 y`` (``m`` degrees of freedom);
                1.0 disables gating.
            t: the measurement's time: the estimate is predicted to it first and ``h``
                corrected to first order (``h + H_u (chi_u(t) - chi_u)``), so ``h`` and
                ``H_u`` may be computed before the call.
            angular: ``(m,)`` bool, rows whose innovation is an angle (wrapped to [-pi, pi)).

        Returns:
            True if applied; False if gated out, stale, or the input held NaN/inf.
        """
        # float vectors and an (m, n_u) float matrix (what the controller passes) are taken as they are
        z = z if is_float_vector(z) else np.asarray(z, dtype=float).reshape(-1)
        h = h if is_float_vector(h) else np.asarray(h, dtype=float).reshape(-1)
        m = z.shape[0]
        nu = self.nu
        if not (type(H_u) is np.ndarray and H_u.dtype.char == "d" and H_u.ndim == 2):
            H_u = np.asarray(H_u, dtype=float).reshape(m, -1) if m else np.zeros((0, nu))
        if h.shape[0] != m or H_u.shape != (m, nu):
            raise ValueError(f"update: z {z.shape}, h {h.shape} and H_u {H_u.shape} do not match "
                             f"({m} measurements, {self.nu} uncertainty coordinates)")
        Rm = R if is_float_vector(R) else np.asarray(R, dtype=float)
        if Rm.ndim <= 1:
            if Rm.ndim == 1 and Rm.shape[0] not in (1, m):
                raise ValueError(f"update: R must be scalar, ({m},) or ({m}, {m}), got {Rm.shape}")
            r = Rm if Rm.shape == (m,) else np.full(m, float(Rm.reshape(-1)[0]) if Rm.size else np.nan)
            r_check = float(r @ r) if m else 0.0
        else:
            if Rm.shape != (m, m):
                raise ValueError(f"update: R must be scalar, ({m},) or ({m}, {m}), got {Rm.shape}")
            r = None
            r_check = float(Rm.sum())
        if m == 0:
            self.rejected += 1
            return False
        y = z - h
        # one dot product per array: NaN and inf propagate into it (y covers z and h)
        if not math.isfinite(float(y @ y) + float(np.vdot(H_u, H_u)) + r_check):
            self.rejected += 1
            return False
        if t is not None and self.t is not None:
            if t < self.t - self.max_lag:
                self.rejected += 1
                return False
            if t > self.t:
                before = self.x[:nu].copy()
                self.predict_to(t)
                h = h + H_u @ (self.x[:nu] - before)
                y = z - h
        elif t is not None:
            self.t = float(t)
        if self._any_held:  # held coordinates take no correction, whoever else observes them
            H_u = H_u.copy()
            H_u[:, self.held] = 0.0
        if angular is not None:
            if m <= 8:
                # a few rows: Python floats, whose % is numpy's remainder (the sign of the divisor)
                for i in range(m):
                    if angular[i]:
                        y[i] = (float(y[i]) + math.pi) % (2.0 * math.pi) - math.pi
            else:
                ang = np.asarray(angular, dtype=bool)
                y[ang] = (y[ang] + np.pi) % (2.0 * np.pi) - np.pi
        if r is not None:
            if m == 1:
                return self._update_scalar(float(y[0]), H_u[0], float(r[0]), gate)
            return self._update_sequential(y, H_u, r, gate)
        P = self.P
        PHt = P[:, :nu] @ H_u.T  # H = [H_u, 0]: only the position columns of P enter
        S = H_u @ PHt[:nu] + Rm
        try:
            S_inv_y = np.linalg.solve(S, y)
        except np.linalg.LinAlgError:
            self.rejected += 1
            return False
        d2 = float(y @ S_inv_y)
        self.mahalanobis2 = d2
        if not np.isfinite(d2) or d2 > _gate_threshold(float(gate), m):
            self.rejected += 1
            return False
        K = np.linalg.solve(S, PHt.T).T  # S is symmetric: K = P H^T S^-1
        self.x += K @ y
        # Joseph form (I - K H) P (I - K H)^T + K R K^T: keeps P symmetric positive definite
        IKH = self._I.copy()
        IKH[:, :nu] -= K @ H_u
        P_new = IKH @ P @ IKH.T + K @ Rm @ K.T
        self.P[:] = 0.5 * (P_new + P_new.T)
        self.y, self._S, self._K, self._lazy = y, S, K, None
        self.accepted += 1
        return True

    def _update_scalar(self, y: float, H_row: np.ndarray, R: float, gate: float) -> bool:
        """One scalar measurement (most sensors here): no matrix inverse, a rank-one covariance update.

        With the optimal gain ``K = P H^T / S`` the Joseph form equals
        ``P - (P H^T)(P H^T)^T / S`` exactly; the outer product of one vector with itself
        keeps ``P`` symmetric without a symmetrisation step.
        """
        nu = self.nu
        PHt = self.P[:, :nu] @ H_row
        S = float(H_row @ PHt[:nu]) + R
        if not S > 0.0:
            self.rejected += 1
            return False
        d2 = y * y / S
        self.mahalanobis2 = d2
        if d2 > _gate_threshold(float(gate), 1):
            self.rejected += 1
            return False
        K = PHt / S
        self.x += K * y
        self.P -= (PHt[:, None] * PHt) * (1.0 / S)  # a_i a_j == a_j a_i in floating point: stays symmetric
        self.y, self._S, self._K, self._lazy = np.array([y]), np.array([[S]]), K[:, None], None
        self.accepted += 1
        return True

    def _update_sequential(self, y: np.ndarray, H_u: np.ndarray, r: np.ndarray, gate: float) -> bool:
        """``m`` measurements with independent noise (``R = diag(r)``): the stacked update through
        the Cholesky factor of ``S``, which is what ``m`` sequential scalar updates compute.

        For the linearised model ``z = h + H_u (chi_u - chi_u_hat)`` the sequential scalar updates
        (Bar-Shalom et al., sequential processing of independent measurements) are the stacked update
        decorrelated by ``S = L L^T``: with ``W = L^-1 H P`` and ``v = L^-1 y`` the posterior is
        ``x + W^T v``, ``P - W^T W`` and the stacked gate ``y^T S^-1 y = v^T v``. Two LAPACK calls for
        all rows instead of a loop of small products; ``W^T W`` (a symmetric rank-m product) keeps
        ``P`` exactly symmetric, and a rejected stack leaves ``x`` and ``P`` untouched.
        """
        nu = self.nu
        x, P = self.x, self.P
        m = y.shape[0]
        n = x.shape[0]
        rhs = np.empty((m, n + 1))
        # H P = (P H^T)^T: P is symmetric, and H = [H_u, 0] reads only its position rows
        np.matmul(H_u, P[:nu], out=rhs[:, :n])
        rhs[:, n] = y
        S = rhs[:, :nu] @ H_u.T
        S.flat[::m + 1] += r
        c, info = lapack.dpotrf(S, lower=1)
        if info != 0:  # S not positive definite (a non-positive variance): as a failed scalar update
            self.mahalanobis2 = math.inf
            self.rejected += 1
            return False
        # BLAS trsm, not LAPACK trtrs: OpenBLAS runs trtrs on its thread pool whatever the size, and
        # on a loaded machine a step then waits milliseconds for a thread
        sol = blas.dtrsm(1.0, c, rhs, lower=1)
        v = sol[:, n]
        d2 = float(v @ v)
        self.mahalanobis2 = d2
        if not d2 <= _gate_threshold(float(gate), m):
            self.rejected += 1
            return False
        W = sol[:, :n]
        x += W.T @ v
        P -= W.T @ W
        self.y, self._lazy = y, (S, c, W)
        self.accepted += 1
        return True

    @property
    def S(self) -> np.ndarray:
        """Innovation covariance ``H P H^T + R`` of the last accepted update."""
        self._expand()
        return self._S

    @property
    def K(self) -> np.ndarray:
        """Kalman gain ``P H^T S^-1`` of the last accepted update (``(2 n_u, m)``)."""
        self._expand()
        return self._K

    def _expand(self) -> None:
        # a stacked update stores what S and K are made of: nobody pays for K unless asked
        if self._lazy is not None:
            S, c, W = self._lazy
            self._S = S
            self._K = blas.dtrsm(1.0, c, W, lower=1, trans_a=1).T  # K^T = S^-1 H P = L^-T W
            self._lazy = None

    def nis(self) -> float:
        """Normalised innovation squared of the last update (chi-square, ``m`` dof, if consistent)."""
        return self.mahalanobis2

    # ------------------------------------------------------------------ external estimators, hold
    def set_external(self, idx: Index, value, velocity=None, cov_pos=None, cov_vel=None) -> None:
        """Take an external estimator's own estimate for some coordinates (docs/method.md, external
        estimates: the people tracker's position and velocity, the vision's contour tangent).

        The estimate replaces the filter's, with its covariance; its cross-covariance with the
        other coordinates is set to zero (the external estimator is independent of them). This
        is deliberately not a measurement update: the external estimate is already filtered,
        and filtering it again would count its information twice.

        Args:
            idx: the coordinates (indices or names).
            value: their estimate.
            velocity: their velocity estimate; ``None`` keeps the filter's velocity and its
                variance (an estimator that gives no velocity, like the vision).
            cov_pos: covariance of ``value`` (scalar, ``(k,)`` or ``(k, k)``); ``None`` keeps
                the filter's.
            cov_vel: covariance of ``velocity``; ``None`` with a velocity given uses ``P0_vel``.
        """
        # an estimator sets the same coordinates every time: their index blocks prepared once, found by
        # the names as given (a list or tuple of names) or by the indices
        key = tuple(idx) if isinstance(idx, (list, tuple)) and idx and isinstance(idx[0], str) else None
        blocks = self._external_blocks.get(key) if key is not None else None
        if blocks is None:
            ix = self.indices(idx)
            blocks = self._external_blocks.get(ix.tobytes())
            if blocks is None:
                vel = ix + self.nu
                blocks = (ix, vel, np.ix_(ix, ix), np.ix_(vel, vel), self._P0_vel[np.ix_(ix, ix)],
                          np.concatenate((ix, vel)))
                self._external_blocks[ix.tobytes()] = blocks
            if key is not None:
                if len(self._external_blocks) > 256:
                    self._external_blocks.clear()
                self._external_blocks[key] = blocks
        ix, vel, pos_pos, vel_vel, P0_vel, both = blocks
        k = ix.shape[0]
        value = np.broadcast_to(np.asarray(value, dtype=float), (k,))
        if velocity is not None:
            velocity = np.broadcast_to(np.asarray(velocity, dtype=float), (k,))
        # one sum per vector: NaN and inf propagate into it (checked before anything changes)
        if not math.isfinite(float(np.sum(value))):
            if not np.isfinite(value).all():
                raise ValueError(f"set_external: non-finite value for {[self.names[i] for i in ix]}")
        if velocity is not None and not math.isfinite(float(np.sum(velocity))) and not np.isfinite(velocity).all():
            raise ValueError("set_external: non-finite velocity")
        if self._any_held:
            self.held[ix] = False
            self._any_held = bool(self.held.any())
        self.x[ix] = value
        P = self.P
        if cov_pos is not None and velocity is not None:
            # both blocks replaced: their rows and columns zeroed at once (zeroing the velocity's also
            # decouples position from velocity), the same as one after the other
            cp = _as_matrix(cov_pos, k, "cov_pos")
            cv = P0_vel if cov_vel is None else _as_matrix(cov_vel, k, "cov_vel")
            self._decouple(both)
            P[pos_pos] = cp
            self.x[vel] = velocity
            P[vel_vel] = cv
            return
        if cov_pos is not None:
            self._decouple(ix)
            P[pos_pos] = _as_matrix(cov_pos, k, "cov_pos")
        if velocity is not None:
            self.x[vel] = velocity
            # zeroing the velocity rows and columns also decouples position from velocity
            self._decouple(vel)
            P[vel_vel] = P0_vel if cov_vel is None else _as_matrix(cov_vel, k, "cov_vel")

    def reopen(self, idx: np.ndarray) -> None:
        """Coordinates ``idx`` (integer positions) keep their estimate and velocity but start over from their
        prior covariances ``P0_pos``, ``P0_vel`` (uncorrelated with the rest): an estimate locked off by an
        early outlier can be corrected again."""
        idx = np.asarray(idx, dtype=int)
        self.set_external(idx, self.x[idx].copy(), self.x[idx + self.nu].copy(), self._P0_pos[np.ix_(idx, idx)],
                          self._P0_vel[np.ix_(idx, idx)])

    def diffuse(self, idx: np.ndarray, variance: np.ndarray) -> None:
        """Add ``variance`` to the position variances of coordinates ``idx`` (a random-walk step that
        is not a function of time, e.g. of how far the frame the coordinates live in has turned)."""
        P = self.P
        for i, v in zip(idx.tolist(), variance.tolist(), strict=True):  # a few scalars: cheaper than fancy indexing
            P[i, i] += v
        if self._any_held:
            self._apply_hold()

    def hold(self, idx: Index, value=0.0) -> None:
        """Hold coordinates at ``value`` with zero velocity while nothing observes them.

        The paper sets loop d's front-plane coordinates to zero when no laser reading is
        available. A held coordinate keeps its value through :meth:`predict` and takes no
        correction from :meth:`update` (other sensors' equations may depend on it: loop d's
        coordinates enter loops a, b and c); its covariance is reset to the prior and
        decoupled, so after :meth:`release` (its own sensor is back) it is estimated from the
        prior rather than from a stale, overconfident value.
        """
        ix = self.indices(idx)
        self.held[ix] = True
        self._any_held = True
        self._held_value[ix] = np.broadcast_to(np.asarray(value, dtype=float), (ix.shape[0],))
        self._apply_hold()

    def release(self, idx: Index) -> None:
        """Stop holding coordinates (their sensor delivers again)."""
        self.held[self.indices(idx)] = False
        self._any_held = bool(self.held.any())

    def _apply_hold(self) -> None:
        ix = np.flatnonzero(self.held)
        nu = self.nu
        self.x[ix] = self._held_value[ix]
        self.x[ix + nu] = 0.0
        both = np.concatenate([ix, ix + nu])
        self._decouple(both)
        self.P[np.ix_(ix, ix)] = self._P0_pos[np.ix_(ix, ix)]
        self.P[np.ix_(ix + nu, ix + nu)] = self._P0_vel[np.ix_(ix, ix)]

    def _decouple(self, rows: np.ndarray) -> None:
        """Zero the covariance between ``rows`` and every other state (rows' own block is reset by the caller)."""
        self.P[rows, :] = 0.0
        self.P[:, rows] = 0.0
