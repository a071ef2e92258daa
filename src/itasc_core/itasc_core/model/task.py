"""A task: loops + outputs + constraints + measurements, and the derivation of ``A`` and ``B``.

For every loop (:mod:`itasc_core.model.loop`) the closure gives
``dchi_f/dq = -J_f^-1 J_q`` and ``dchi_f/dchi_u = -J_f^-1 J_u``. Stacking the
loops (``chi_f`` = all loops' feature coordinates, loop after loop) and with
the outputs ``y = C_q q + C_f chi_f + c`` (:class:`~itasc_core.model.constraints.Output`):

    A = C_q - C_f J_f^-1 J_q,        B = -C_f J_f^-1 J_u       (docs/method.md)

so that ``ydot = A qdot + B chidot_u``. :meth:`Task.levels` turns the
constraints into the solver's priority levels with right-hand side
``ydot_d + K_p (y_d - y_hat) - B chidot_u_hat`` (paper eqs. (20)-(22)),
inequalities as one-sided bounds.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.lib.stride_tricks import as_strided
from scipy.linalg import lapack

from itasc_core.control.solver import Level
from itasc_core.model.constraints import Constraint, Output, damped_feedback
from itasc_core.model.loop import Loop, LoopModel, PinocchioLoops
from itasc_core.model.robots import RobotScene
from itasc_core.numeric import is_float_vector

if TYPE_CHECKING:
    from itasc_core.estimation.measurements import Measurement


@dataclass
class TaskCounts:
    """The task's sizes: loops, joints, constraints, uncertainty coordinates, measurements
    (docs/reference_task.md, totals)."""

    loops: int
    joints: int
    primary_constraints: int
    inequality_constraints: int
    secondary_constraints: int
    uncertainty_coordinates: int
    measurements: int
    feature_coordinates: int
    levels: int


@dataclass
class Task:
    """The geometric task model of one application, with its constraints and measurements.

    Build it once (:mod:`itasc_core.tasks` has the paper's task and a second
    one), call :meth:`initialise` with the first joint positions, then
    :meth:`update` and :meth:`levels` every control step.
    ``model_updates`` are called by the controller after the estimator's
    correction (loop a's contour integration uses this).
    """

    name: str
    scene: RobotScene
    loops: list[Loop]
    uncertainty: list[str]
    outputs: list[Output]
    constraints: list[Constraint]
    measurements: list[Measurement] = field(default_factory=list)
    description: str = ""
    model_updates: list[Callable[..., None]] = field(default_factory=list)

    def __post_init__(self) -> None:
        n = self.scene.n
        names = [lp.name for lp in self.loops]
        if len(set(names)) != len(names):
            raise ValueError(f"task {self.name}: loop names must be unique, got {names}")
        if len(set(self.uncertainty)) != len(self.uncertainty):
            raise ValueError(f"task {self.name}: uncertainty coordinate names must be unique")
        self.models = [LoopModel(lp, self.scene, self.uncertainty) for lp in self.loops]
        self.loop_index = {lp.name: i for i, lp in enumerate(self.loops)}
        self.nf = 6 * len(self.loops)
        self.nu = len(self.uncertainty)
        m = len(self.outputs)
        self.output_index = {o.name: i for i, o in enumerate(self.outputs)}
        if len(self.output_index) != m:
            raise ValueError(f"task {self.name}: output names must be unique")
        self.C_q = np.zeros((m, n))
        self.C_f = np.zeros((m, self.nf))
        self.c = np.zeros(m)
        for i, o in enumerate(self.outputs):
            self.c[i] = o.offset
            if o.loop is None:
                if o.coordinate not in self.scene.joint_names:
                    raise ValueError(f"output {o.name}: {o.coordinate!r} is not a joint of the scene")
                self.C_q[i, self.scene.joint_names.index(o.coordinate)] = o.gain
            else:
                li = self.loop_index.get(o.loop)
                if li is None:
                    raise ValueError(f"output {o.name}: no loop {o.loop!r}")
                feats = self.loops[li].feature_coordinates
                if o.coordinate not in feats:
                    raise ValueError(f"output {o.name}: loop {o.loop} has no feature coordinate {o.coordinate!r}")
                self.C_f[i, 6 * li + feats.index(o.coordinate)] = o.gain
        for con in self.constraints:
            if con.output not in self.output_index:
                raise ValueError(f"constraint {con.name}: no output {con.output!r}")
        self.constraint_index = {c.name: i for i, c in enumerate(self.constraints)}
        self.chi_f = np.zeros(self.nf)
        # [dchi_f/dq | dchi_f/dchi_u] in one array: one product predicts chi_f from (dq, dchi_u)
        self._D = np.zeros((self.nf, n + self.nu))
        self.dchi_f_dq = self._D[:, :n]
        self.dchi_f_du = self._D[:, n:]
        self._dv = np.zeros(n + self.nu)
        # [A | B] in one array: one product with [dchi_f/dq | dchi_f/dchi_u] fills both (views of it)
        self._AB = np.zeros((m, n + self.nu))
        self.A = self._AB[:, :n]
        self.B = self._AB[:, n:]
        self.y = np.zeros(m)
        self._y_q = np.zeros(m)  # C_q q + c at the last update: the part of y that chi_u does not move
        self.q = np.zeros(n)
        self.chi_u = np.zeros(self.nu)
        # stacked per-loop buffers: [J_q | J_u | closure error] for one batched solve with the J_f's
        L = len(self.loops)
        # one buffer [J_q | J_u | e | J_f] per loop, which the engine fills in place
        self._buf = np.zeros((L, 6, n + self.nu + 7))
        self._Jf = self._buf[:, :, n + self.nu + 1:]
        self._rhs = self._buf[:, :, :n + self.nu + 1]
        self._rhs_rows = self._rhs.reshape(6 * L, n + self.nu + 1)  # a view: the loops' rows stacked
        self._closure_error = self._rhs_rows[:, -1]  # every loop's closure error, a view
        # the J_f's as the diagonal blocks of one matrix: one LU for all loops (the pivots stay in their
        # block, so it is the loops' own factorisations), cheaper than a batched solve of small ones
        self._Jf_diag = np.zeros((6 * L, 6 * L))
        st = self._Jf_diag.strides
        self._Jf_blocks = as_strided(self._Jf_diag, shape=(L, 6, 6), strides=(6 * (st[0] + st[1]), st[0], st[1]))
        for i, lm in enumerate(self.models):
            s6 = slice(6 * i, 6 * i + 6)
            lm.bind(self._Jf[i], self._rhs[i, :, :n], self._rhs[i, :, n:n + self.nu], self._rhs[i, :, -1],
                    self.chi_f[s6], self.dchi_f_dq[s6], self.dchi_f_du[s6])
        #: closure error [m or rad] after the first-order prediction above which a loop is closed anew
        self.reclose_threshold = 1e-4
        self.engine = PinocchioLoops(self.scene, self.models, self.uncertainty)
        self.engine.bind_buffer(self._buf)
        for lm in self.models:
            lm.engine, lm.engine_chi_f = self.engine, self.chi_f
        self._initialised = False
        self.refresh()

    # ------------------------------------------------------------------ constraints at run time
    def refresh(self) -> None:
        """Re-read the constraints (kinds, levels, weights, gains, desired values) into arrays.

        Called by the ``set_*`` methods; call it after changing a
        :class:`Constraint` directly.
        """
        cons = self.constraints
        self._desired = np.full(len(self.outputs), np.nan)
        self._desired_traj = []
        for c in cons:
            if c.kind != "vel":
                i = self.output_index[c.output]
                if callable(c.desired):
                    self._desired_traj.append((i, c))
                else:
                    self._desired[i] = c.reference(0.0)[0]
        self._levels_of = sorted({c.level for c in cons})
        self._rows = [np.array([self.output_index[c.output] for c in cons if c.level == lv], dtype=int)
                      for lv in self._levels_of]
        self._members = [[c for c in cons if c.level == lv] for lv in self._levels_of]
        # constraint name -> (level position, row within the level): run-time changes in place
        self._where = {c.name: (k, i) for k, members in enumerate(self._members) for i, c in enumerate(members)}
        # every level's rows one after the other (level order): levels() computes all right-hand sides
        # in one pass and hands each level views of the result; the per-level arrays below are views of
        # these, so the set_* methods' changes in place reach both
        ordered = [c for members in self._members for c in members]
        kinds = np.array([c.kind for c in ordered])
        all_rows = np.concatenate(self._rows) if self._rows else np.zeros(0, dtype=int)
        gain = np.array([0.0 if c.kind == "vel" else c.gain for c in ordered], dtype=float)
        y_d = np.array([c.reference(0.0)[0] for c in ordered], dtype=float)
        yd_d = np.array([c.reference(0.0)[1] for c in ordered], dtype=float)
        clip = np.array([np.inf if c.max_feedback is None else c.max_feedback for c in ordered])
        rate = np.array([np.inf if c.max_rate is None or c.kind in ("ge", "le") else c.max_rate for c in ordered])
        weights = np.array([c.weight for c in ordered], dtype=float)
        ge, le = kinds == "ge", kinds == "le"
        damped = [(i, c.deceleration, 1.0 if c.kind == "ge" else -1.0) for i, c in enumerate(ordered)
                  if c.deceleration is not None]
        damper = None if not damped else tuple(np.array(v) for v in zip(*damped, strict=True))
        self._arrays = []
        bounds = []
        start = 0
        for members in self._members:
            sl = slice(start, start + len(members))
            bounds.append(sl)
            # the arrays the set_* methods change in place, per level (views of the stacked ones)
            self._arrays.append({"weights": weights[sl], "gain": gain[sl], "y_d": y_d[sl], "yd_d": yd_d[sl]})
            start += len(members)
        contiguous = all_rows.shape[0] > 0 and np.array_equal(
            all_rows, np.arange(all_rows[0], all_rows[0] + all_rows.shape[0]))
        clipped = bool(np.isfinite(clip).any())
        rate_bounded = bool(np.isfinite(rate).any())
        # what levels() needs every step, decided here once: the rows as a slice where they are
        # contiguous (a view, no gather), which rows clip their feedback or are one-sided, trajectories
        self._plan = (slice(int(all_rows[0]), int(all_rows[0]) + all_rows.shape[0]) if contiguous else all_rows,
                      (-clip, clip) if clipped else None, (-rate, rate) if rate_bounded else None,
                      le.nonzero()[0] if le.any() else None, ge.nonzero()[0] if ge.any() else None,
                      [(i, c) for i, c in enumerate(ordered) if callable(c.desired)],
                      gain, y_d, yd_d, bounds, [f"level {lv}" for lv in self._levels_of], damper)

    def constraint(self, name: str) -> Constraint:
        try:
            return self.constraints[self.constraint_index[name]]
        except KeyError:
            raise KeyError(f"task {self.name} has no constraint {name!r}") from None

    def set_weight(self, name: str, weight: float) -> None:
        """Change a constraint's weight (0 switches it off; experiment 2)."""
        if not weight >= 0.0:
            raise ValueError(f"weight of {name} must be >= 0, got {weight}")
        c = self.constraint(name)
        c.weight = float(weight)
        k, i = self._where[name]  # in place: cheap enough to call every step
        self._arrays[k]["weights"][i] = c.weight

    def set_gain(self, name: str, gain: float) -> None:
        if not gain >= 0.0:
            raise ValueError(f"gain of {name} must be >= 0, got {gain}")
        c = self.constraint(name)
        c.gain = float(gain)
        k, i = self._where[name]
        self._arrays[k]["gain"][i] = 0.0 if c.kind == "vel" else c.gain

    def set_desired(self, name: str, desired) -> None:
        """A new desired value (or velocity for ``"vel"``) or trajectory ``t -> (y_d, ydot_d)``."""
        c = self.constraint(name)
        was_trajectory = callable(c.desired)
        c.desired = desired
        if was_trajectory or callable(desired):
            self.refresh()
            return
        k, i = self._where[name]
        y_d, yd_d = c.reference(0.0)
        self._arrays[k]["y_d"][i], self._arrays[k]["yd_d"][i] = y_d, yd_d
        if c.kind != "vel":
            self._desired[self.output_index[c.output]] = y_d

    def set_level(self, name: str, level: int) -> None:
        self.constraint(name).level = int(level)
        self.refresh()

    # ------------------------------------------------------------------ the model
    def loop_model(self, name: str) -> LoopModel:
        return self.models[self.loop_index[name]]

    def initialise(self, q: np.ndarray, chi_u: np.ndarray | None = None) -> None:
        """Close every loop from scratch (Newton from each loop's initial guess)."""
        chi_u = np.zeros(self.nu) if chi_u is None else np.asarray(chi_u, dtype=float)
        self.scene.update(q)
        for i, lm in enumerate(self.models):
            self.chi_f[6 * i:6 * i + 6] = lm.close(chi_u)
        self.q = self.scene.q.copy()
        self.chi_u = chi_u.copy()
        self._stack()
        self._initialised = True

    def update(self, q: np.ndarray, chi_u: np.ndarray) -> None:
        """One control step of the model: ``chi_f`` consistent with ``(q, chi_u)``, then ``J``'s, ``A``, ``B``, ``y``.

        ``chi_f`` is first predicted to first order from the last step's
        ``dchi_f/dq`` and ``dchi_f/dchi_u``, then corrected by one Newton step
        of the loop closure (drift correction).
        """
        if not self._initialised:
            self.initialise(q, chi_u)
            return
        if not is_float_vector(q):
            q = np.asarray(q, dtype=float)
        if not is_float_vector(chi_u):
            chi_u = np.asarray(chi_u, dtype=float)
        n, nu = self.scene.n, self.nu
        q_prev = self.q
        self.scene.update(q)  # first: it says what is wrong with a bad q
        dv = self._dv
        np.subtract(q, q_prev, out=dv[:n])
        np.subtract(chi_u, self.chi_u, out=dv[n:])
        self.chi_f += self._D @ dv
        # all loops in one Pinocchio pass, into views of chi_f and of the stacked buffers
        self.engine.evaluate(self.chi_f, chi_u)
        # one solve: J_f^-1 [J_q, J_u, e] for all loops, their rows stacked
        try:
            sol = self._solve_loops()
        except np.linalg.LinAlgError:
            # a loop at an exact chain singularity: least squares keeps A and B finite (the solver damps)
            sol = np.concatenate([np.linalg.lstsq(Jf, rhs, rcond=1e-10)[0] for Jf, rhs in zip(self._Jf, self._rhs,
                                                                                                  strict=True)])
        np.negative(sol[:, :n + nu], out=self._D)
        self.chi_f -= sol[:, -1]  # Newton step on the closure (drift correction)
        self.q = self.scene.q  # the scene's copy of q (replaced, never changed in place)
        e = self._closure_error
        # max |e| <= ||e||: a norm within the threshold (the common case) needs no max; NaN fails both
        if float(e @ e) > self.reclose_threshold ** 2 and float(np.abs(e).max()) > self.reclose_threshold:
            err = np.abs(self._rhs[:, :, -1]).max(axis=1)
            # a jump the first-order prediction cannot follow (the tracker switched to another person):
            # close those loops fully, from their initial guess if Newton from here does not converge
            self.chi_u = chi_u.copy()
            for i in np.flatnonzero(err > self.reclose_threshold):
                lm = self.models[i]
                start = lm.chi_f.copy()
                if lm.loop.initial_guess is not None and lm.loop.reinitialise_on_jump:
                    # the closed-form guess is on the right branch; angles kept next to their last values
                    guess = np.asarray(lm.loop.initial_guess(self.scene, chi_u), dtype=float)
                    d = guess - start
                    d[lm.angular] = (d[lm.angular] + np.pi) % (2.0 * np.pi) - np.pi
                    start = start + d
                lm.close(chi_u, chi_f0=start)
            self.engine.evaluate(self.chi_f, chi_u)
            sol = self._solve_loops()
            np.negative(sol[:, :n + nu], out=self._D)
        self.chi_u = chi_u.copy()
        self._stack()

    def _solve_loops(self) -> np.ndarray:
        """``J_f^-1 [J_q | J_u | e]`` of every loop, rows stacked loop after loop (``nf x (n + nu + 1)``)."""
        self._Jf_blocks[...] = self._Jf
        _, _, sol, info = lapack.dgesv(self._Jf_diag, self._rhs_rows)
        if info > 0:
            raise np.linalg.LinAlgError("a loop's J_f is singular")
        return sol

    def shift_uncertainty(self, chi_u: np.ndarray) -> None:
        """The estimator changed ``chi_u``: move ``chi_f`` and ``y`` along to first order (loops stay closed)."""
        if not is_float_vector(chi_u):
            chi_u = np.asarray(chi_u, dtype=float)
        d = chi_u - self.chi_u
        if np.count_nonzero(d):
            self.chi_f += self.dchi_f_du @ d
            self.chi_u = chi_u.copy()
            self.y = self._y_q + self.C_f @ self.chi_f

    def reclose(self, loop: str, chi_f0: np.ndarray | None = None) -> None:
        """Close one loop from scratch (e.g. after its model changed) and restack ``A``, ``B``, ``y``."""
        i = self.loop_index[loop]
        lm = self.models[i]
        self.chi_f[6 * i:6 * i + 6] = lm.close(self.chi_u, chi_f0=lm.chi_f.copy() if chi_f0 is None else chi_f0)
        for j, other in enumerate(self.models):
            if j != i:
                other.evaluate(self.chi_u)
                other.derivatives()
        self._stack()

    def _stack(self) -> None:
        # the loops' chi_f and derivatives are views of the stacked arrays: nothing to copy
        # A = C_q - C_f J_f^-1 J_q ; B = -C_f J_f^-1 J_u  (dchi_f/dq, dchi_f/du carry the minus signs)
        np.matmul(self.C_f, self._D, out=self._AB)
        self.A += self.C_q
        self._y_q = self.C_q @ self.q + self.c
        self.y = self._y_q + self.C_f @ self.chi_f

    def feature(self, loop: str, coordinate: str) -> float:
        """Current value of one feature coordinate."""
        li = self.loop_index[loop]
        return float(self.chi_f[6 * li + self.loops[li].feature_coordinates.index(coordinate)])

    def output(self, name: str) -> float:
        return float(self.y[self.output_index[name]])

    # ------------------------------------------------------------------ control
    def desired(self, t: float) -> np.ndarray:
        """Desired value of every constrained output (NaN for outputs without a position reference)."""
        out = self._desired.copy()
        for i, c in self._desired_traj:
            out[i] = c.reference(t)[0]
        return out

    def levels(self, t: float, chidot_u: np.ndarray | None = None) -> list[Level]:
        """The solver's priority levels, highest first: rows of ``A`` with bounds
        ``ydot_d + K_p (y_d - y_hat) - B chidot_u`` (eqs. (20), (21)), the feedback within each
        constraint's ``max_feedback`` and the whole within its ``max_rate``."""
        rows, clip, rate, le, ge, traj, gain, y_d, yd_d, bounds, names, damper = self._plan
        # all levels' rows at once (the same elementwise arithmetic as level by level)
        if traj:
            y_d, yd_d = y_d.copy(), yd_d.copy()
            for i, c in traj:
                y_d[i], yd_d[i] = c.reference(t)
        y = self.y[rows]
        fb = gain * (y_d - y)
        if clip is not None:  # the same as np.clip(fb, -clip, clip), without its overhead
            np.maximum(fb, clip[0], out=fb)
            np.minimum(fb, clip[1], out=fb)
        if damper is not None:  # inequalities approached no faster than they can still be kept
            i, a, sign = damper
            fb[i] = damped_feedback(fb[i], sign * (y[i] - y_d[i]), a, sign)
        rhs = yd_d + fb
        if chidot_u is not None:
            Bu = self.B[rows] @ chidot_u
            rhs -= Bu
        if rate is not None:  # each constraint's max_rate (inf on inequalities and unbounded rows)
            np.maximum(rhs, rate[0], out=rhs)
            np.minimum(rhs, rate[1], out=rhs)
        lower = rhs.copy()
        upper = rhs
        if le is not None:
            lower[le] = -np.inf
        if ge is not None:
            upper[ge] = np.inf
        # a copy of the rows (a slice's copy when they are contiguous): the levels own their A
        A = self.A[rows].copy() if isinstance(rows, slice) else self.A[rows]
        return [Level(A[sl], lower[sl], upper[sl], arr["weights"], name=name)
                for sl, arr, name in zip(bounds, self._arrays, names, strict=True)]

    def counts(self) -> TaskCounts:
        lv0 = min((c.level for c in self.constraints), default=0)
        primary = [c for c in self.constraints if c.level == lv0]
        return TaskCounts(
            loops=len(self.loops),
            joints=self.scene.n,
            primary_constraints=len(primary),
            inequality_constraints=sum(c.kind in ("ge", "le") for c in self.constraints),
            secondary_constraints=sum(c.level > lv0 for c in self.constraints),
            uncertainty_coordinates=self.nu,
            measurements=len(self.measurements),
            feature_coordinates=self.nf,
            levels=len({c.level for c in self.constraints}),
        )

    def summary(self) -> dict:
        """A JSON-friendly description: counts, loops, coordinates, constraints, measurements."""
        cnt = self.counts()
        return {
            "task": self.name,
            "description": self.description,
            **{k: v for k, v in cnt.__dict__.items()},
            "joint_names": list(self.scene.joint_names),
            "loop_list": [
                {"name": lp.name, "o1": lp.o1.frame or "world", "o2": lp.o2.frame or "world",
                 "chi_fI": list(lp.feature_groups[0]), "chi_fII": list(lp.feature_groups[1]),
                 "chi_fIII": list(lp.feature_groups[2]),
                 "uncertainty": [self.uncertainty[j] for j in self.models[i].uncertainty_indices],
                 "description": lp.description}
                for i, lp in enumerate(self.loops)],
            "uncertainty_list": list(self.uncertainty),
            "constraint_list": [
                {"name": c.name, "output": c.output, "kind": c.kind, "level": c.level, "weight": c.weight,
                 "gain": c.gain, "desired": None if callable(c.desired) else c.desired}
                for c in self.constraints],
            "measurement_list": [m.describe() for m in self.measurements],
        }
