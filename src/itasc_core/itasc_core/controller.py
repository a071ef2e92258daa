"""One full iTASC control step: estimation, model update, derivation of ``A`` and ``B``, prioritised solve.

docs/method.md and the paper's Fig. 1 (controller ``C`` + model
update and estimation ``M+E``). Per step (:meth:`Controller.step`):

1. predict the uncertainty estimate to the step's time (constant velocity);
2. external estimators' estimates replace their coordinates
   (:meth:`UncertaintyEKF.set_external`, not filtered twice); coordinates
   whose sensor has gone quiet are held (loop d without the laser);
3. the task model at ``(q, chi_u_hat)``: loops closed (one Newton step after
   a first-order prediction), ``J``'s, ``A``, ``B``, ``y_hat``;
4. the measurements that arrived correct the estimate
   (``z = h(q, chi_f, chi_u)``, ``H_u`` through the loop closure; one stacked
   update, each alone if the gate rejects the stack), and the model follows
   the corrected ``chi_u`` to first order;
5. the task's model updates (loop a folds the travelled arc and the contour
   error into its contour);
6. levels ``ydot_d + K_p (y_d - y_hat) - B chidot_u_hat`` (eqs. (20)-(22)),
   constraints whose inputs are stale switched off;
7. the prioritised solve, within the drives' limits when the caller gives them
   (:class:`~itasc_core.control.drive_limits.DriveLimits`).

A *phase* (``"approach"``, ``"contour"``, ``"stop"``, or any name a task's
:class:`PhaseLogic` uses) lets the solver node run a guarded approach before
the task proper and stop cleanly; ``"stop"`` commands zero velocities.
The controller imports no ROS: the solver node converts messages into
:class:`Reading` and :class:`ExternalEstimate` and calls :meth:`Controller.step`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from collections.abc import Set as AbstractSet
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from itasc_core.control.drive_limits import DriveLimits, Solved
from itasc_core.control.solver import PrioritySolver, SolveResult
from itasc_core.estimation.ekf import UncertaintyEKF
from itasc_core.estimation.measurements import MeasurementModel
from itasc_core.model.task import Task

STOP = "stop"


@dataclass
class Reading:
    """One scalar measurement that arrived (``name`` = a task measurement, e.g. ``"z1"``)."""

    name: str
    value: float
    variance: float | None = None  # None: the measurement's default
    stamp: float | None = None


@dataclass
class ExternalEstimate:
    """An external estimator's estimate of some uncertainty coordinates (e.g. the tracker's person)."""

    coordinates: Sequence[str]
    value: np.ndarray
    velocity: np.ndarray | None = None
    cov_pos: np.ndarray | None = None
    cov_vel: np.ndarray | None = None
    stamp: float | None = None


@dataclass
class StepResult:
    """What one control step computed; the solver node publishes these."""

    qdot: np.ndarray
    outputs: np.ndarray
    desired: np.ndarray
    chi_u: np.ndarray
    chidot_u: np.ndarray
    phase: str
    active: list[np.ndarray] = field(default_factory=list)
    accepted: dict[str, bool] = field(default_factory=dict)
    switched_off: list[str] = field(default_factory=list)
    solve: SolveResult | None = None
    fault: str = ""
    #: the solve within the drives' limits (:meth:`DriveLimits.solve`; None without them or without a solve)
    solved: Solved | None = None
    #: measurements whose coordinates were re-opened after too many rejections in a row (:attr:`Controller.recover`)
    reopened: list[str] = field(default_factory=list)

    @property
    def box_recovery(self) -> bool:
        """The drives' box left the top level nothing, not even holding still: the hierarchy in the
        least-squares sense within the box instead."""
        return self.solved is not None and self.solved.recovery

    @property
    def box_fallback(self) -> bool:
        """And that least squares failed: the top level alone solved within the joint limits."""
        return self.solved is not None and self.solved.fallback


class PhaseLogic(Protocol):
    """A task's phases: reads the step's readings, may switch phase and reconfigure constraints."""

    def step(self, controller: Controller, t: float, readings: Sequence[Reading]) -> list[Reading]:
        """Return the readings the estimator should use in this phase."""
        ...


@dataclass
class Gate:
    """Constraints that need a recent measurement: off while ``measurement`` is older than ``timeout``."""

    measurement: str
    constraints: Sequence[str]
    timeout: float


@dataclass
class Hold:
    """Uncertainty coordinates held at ``value`` while ``measurement`` is older than ``timeout`` [s].

    ``value`` None: held at their estimate when the measurement went quiet (the prior's mean before its
    first reading), so that a sensor silent for a while leaves the model where it was.
    """

    measurement: str
    coordinates: Sequence[str]
    timeout: float
    value: float | None = 0.0


@dataclass
class Drift:
    """Uncertainty coordinates that wander as ``frame`` turns: variance ``std**2`` per radian of its rotation.

    Coordinates expressed in a moving frame (the paper's front plane relative to robot 1's flange) are
    constant only up to what the model leaves out: the robots' relative calibration error is fixed in
    the world, so when robot 1 turns the workpiece it shows in the flange frame as a plane that moves.
    Without this, a constant-coordinate model explains that motion with the wrong coordinates (a height
    drift under a single laser taken for a tilt).
    """

    frame: str
    coordinates: Sequence[str]
    std: Sequence[float]  # [unit / sqrt(rad)]


class Controller:
    """The control and estimation loop of one task (see the module docstring)."""

    def __init__(self, task: Task, ekf: UncertaintyEKF, solver: PrioritySolver | None = None, *,
                 gates: Iterable[Gate] = (), holds: Iterable[Hold] = (), gate_probability: float = 0.999,
                 angular: Iterable[str] = (), phases: PhaseLogic | None = None, phase: str = "run",
                 drift: Drift | None = None):
        self.task = task
        self.ekf = ekf
        if list(ekf.names) != list(task.uncertainty):
            raise ValueError(f"the estimator's coordinates {ekf.names} differ from the task's {task.uncertainty}")
        self.solver = solver or PrioritySolver(task.scene.n, qdot_max=task.scene.velocity_limit)
        #: the drives' limits the solve respects (set by the caller every step); None: the solver's own limits
        self.drive_limits: DriveLimits | None = None
        self.measurements = MeasurementModel(task)
        self.gates = list(gates)
        self.holds = list(holds)
        self.gate_probability = gate_probability
        self.angular = set(angular)
        self.phases = phases
        self.phase = phase
        #: measurements whose every reading the gate rejects ``max_rejections`` times in a row mean the
        #: estimate, not the sensor, is off: their coordinates start over from the prior covariance
        self.recover: set[str] = set()
        self.max_rejections = 15
        self._rejections: dict[str, int] = {}
        #: an external estimate stamped before the step is carried to it along its own velocity, for at most
        #: this long [s] (the tracker's person: its scan's time, which real time on a loaded machine leaves
        #: tens of milliseconds to a second behind the step)
        self.external_horizon = 1.0
        self.t: float | None = None
        self.last_seen: dict[str, float] = {}
        self._rows = {m.name: self.measurements.rows([m.name]) for m in self.measurements.measurements}
        self._external = {m.name for m in self.measurements.measurements if m.external}
        #: measurements the estimator filters (the external ones set their coordinates instead)
        self._usable = {m.name for m in self.measurements.measurements if not m.external}
        self._plans: dict[tuple[str, ...], tuple] = {}
        # external coordinate -> the measurement names it stands for (their last_seen)
        self._external_of: dict[str, list[str]] = {}
        for m in self.measurements.measurements:
            if m.external:
                self._external_of.setdefault(m.coordinate, []).append(m.name)
        # per measurement: (row, default variance, is an angle)
        self._info = {m.name: (i, m.variance, m.name in self.angular)
                      for i, m in enumerate(self.measurements.measurements)}
        self._held_now: set[str] = set()
        self._held_cols = np.zeros(0, dtype=int)
        self._drift = None
        if drift is not None:
            std = np.asarray(drift.std, dtype=float)
            if std.shape != (len(drift.coordinates),) or not (np.isfinite(std).all() and (std >= 0).all()):
                raise ValueError(f"drift: one finite std >= 0 per coordinate of {list(drift.coordinates)}, got "
                                 f"{np.asarray(drift.std).tolist()}")
            idx = np.array([task.uncertainty.index(c) for c in drift.coordinates], dtype=int)
            keep = std > 0
            if keep.any():
                # the frame turns with its parent joint: that joint's placement, which the loops' own
                # kinematics computes every step (the scene's frame poses would cost a second pass)
                joint = task.scene.model.frames[task.scene.frame_id(drift.frame)].parentJoint
                self._drift = (joint, idx[keep], std[keep] ** 2)
        self._drift_R: np.ndarray | None = None

    @property
    def held(self) -> AbstractSet[str]:
        """The measurements whose coordinates are held now (:class:`Hold`: their sensor has gone quiet); a
        view, read every step, not to be changed."""
        return self._held_now

    # ------------------------------------------------------------------ phases
    def set_phase(self, phase: str) -> None:
        self.phase = phase
        self.solver.reset()

    def stopped_result(self, q: np.ndarray, fault: str = "") -> StepResult:
        t = self.task
        return StepResult(np.zeros(t.scene.n), t.y.copy(), t.desired(self.t or 0.0), self.ekf.chi_u,
                          self.ekf.chidot_u, self.phase, fault=fault)

    def shift_uncertainty(self, indices: np.ndarray, delta: np.ndarray) -> None:
        """Move the estimate (not its covariance) by ``delta``: a model update absorbed that much of it."""
        self.ekf.x[np.asarray(indices, dtype=int)] += delta

    # ------------------------------------------------------------------ the step
    def step(self, t: float, q: np.ndarray, readings: Sequence[Reading] = (),
             externals: Sequence[ExternalEstimate] = ()) -> StepResult:
        """One control step at time ``t`` [s] with joint positions ``q`` [rad] (scene order): the steps of
        the module docstring.

        Never raises for bad input: a wrong-length or non-finite ``q`` returns
        zero velocities with :attr:`StepResult.fault` saying why; a non-finite
        reading is skipped and reported as not accepted.
        """
        task = self.task
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.shape != (task.scene.n,) or not np.isfinite(q).all():
            return self.stopped_result(q, f"joint positions must be {task.scene.n} finite values, got {q.tolist()}")
        if not math.isfinite(t):
            return self.stopped_result(q, "non-finite time")
        dt = 0.0 if self.t is None else max(0.0, t - self.t)
        self.t = t
        # estimation: predict, take the external estimates, hold what has gone quiet
        self.ekf.predict(dt)
        self._take_externals(t, externals)
        self._hold_quiet(t, readings)
        # model update: the loops closed at (q, chi_u), A, B and y
        try:
            task.update(q, self.ekf.x[:self.ekf.nu])  # the task keeps its own copy
        except (np.linalg.LinAlgError, ValueError, RuntimeError) as e:
            return self.stopped_result(q, f"task model: {e}")
        if self._drift is not None:
            self._diffuse()
        # the task's phase, then the correction by the measurements and the task's model updates
        ignored: dict[str, bool] = {}
        if self.phases is not None:
            kept = self.phases.step(self, t, readings)
            kept_ids = {id(k) for k in kept}
            ignored = {r.name: False for r in readings if id(r) not in kept_ids}
            readings = kept
        accepted = {**ignored, **self._correct(readings)}
        for update in task.model_updates:
            update(task, self.shift_uncertainty)
        if self.phase == STOP:
            res = self.stopped_result(q)
            res.accepted = accepted
            return res
        # derivation of the levels (eqs. (20)-(22)) and the prioritised solve within the drives' limits
        levels = task.levels(t, self.ekf.x[self.ekf.nu:])
        off = self._gated_off(t, levels)
        try:
            solved = None if self.drive_limits is None else self.drive_limits.solve(self.solver, levels)
            sol = self.solver.solve(levels) if solved is None else solved.solve
        except (np.linalg.LinAlgError, ValueError) as e:
            return self.stopped_result(q, f"solver: {e}")
        qdot, fault = sol.qdot, ""
        if not np.isfinite(qdot).all():
            qdot, fault = np.zeros_like(qdot), "solver returned non-finite velocities"
        return StepResult(qdot, task.y.copy(), task.desired(t), self.ekf.chi_u, self.ekf.chidot_u, self.phase,
                          active=sol.active, accepted=accepted, switched_off=off, solve=sol, fault=fault,
                          solved=solved, reopened=self._recover(accepted))

    def _take_externals(self, t: float, externals: Sequence[ExternalEstimate]) -> None:
        """External estimators' estimates, carried to ``t``, replace their coordinates' estimate."""
        for ext in externals:
            value, cov_pos = _carried_to(ext, t, self.external_horizon)
            try:
                self.ekf.set_external(list(ext.coordinates), value, ext.velocity, cov_pos, ext.cov_vel)
            except (ValueError, KeyError, IndexError):
                continue
            for c in ext.coordinates:
                for name in self._external_of.get(c, ()):
                    self.last_seen[name] = t

    def _hold_quiet(self, t: float, readings: Sequence[Reading]) -> None:
        """Note the readings' arrival; hold the coordinates whose measurement has gone quiet (:class:`Hold`),
        release those whose measurement is back."""
        for r in readings:
            if math.isfinite(r.value):
                self.last_seen[r.name] = t
        changed = False
        for hd in self.holds:
            stale = t - self.last_seen.get(hd.measurement, -math.inf) > hd.timeout
            if stale and hd.measurement not in self._held_now:
                coords = list(hd.coordinates)
                self.ekf.hold(coords, self.ekf.x[self.ekf.indices(coords)] if hd.value is None else hd.value)
                self._held_now.add(hd.measurement)
                changed = True
            elif not stale and hd.measurement in self._held_now:
                self.ekf.release(list(hd.coordinates))
                self._held_now.discard(hd.measurement)
                changed = True
        if changed:
            self._held_cols = np.array(sorted({self.task.uncertainty.index(c) for hd in self.holds
                                               if hd.measurement in self._held_now for c in hd.coordinates}),
                                       dtype=int)

    def _gated_off(self, t: float, levels) -> list[str]:
        """Switch off (weight 0 in ``levels``) the constraints whose measurement is older than its gate's
        timeout (:class:`Gate`); returns their names."""
        off = {c for g in self.gates if t - self.last_seen.get(g.measurement, -math.inf) > g.timeout
               for c in g.constraints}
        if off:
            self._switch_off(levels, off)
        return sorted(off)

    def _recover(self, accepted: Mapping[str, bool]) -> list[str]:
        """Re-open the covariance of coordinates whose sensor the gate keeps rejecting (:attr:`recover`):
        after ``max_rejections`` rejections in a row the coordinates the measurement moves start over
        from their prior covariance. Returns the measurements re-opened in this step."""
        reopened = []
        for name, ok in accepted.items():
            if name not in self.recover:
                continue
            n = 0 if ok else self._rejections.get(name, 0) + 1
            self._rejections[name] = n
            if n != self.max_rejections:
                continue
            mm, ekf = self.measurements, self.ekf
            idx = np.flatnonzero(np.abs(mm.H_u(mm.rows([name]))).max(axis=0) > 1e-9)
            if idx.size:
                ekf.reopen(idx)
                reopened.append(name)
        return reopened

    def _diffuse(self) -> None:
        """The drift's variance for the angle its frame turned since the last step."""
        joint, idx, var = self._drift
        R = self.task.engine.data.oMi[joint].rotation  # a view of the placement: copied for the next step
        if self._drift_R is not None:
            c = 0.5 * (float(np.vdot(self._drift_R, R)) - 1.0)  # cos of the angle of R_prev^T R
            if c < 1.0:
                self.ekf.diffuse(idx, var * math.acos(max(-1.0, c)))
        self._drift_R = R.copy()

    def _correct(self, readings: Sequence[Reading]) -> dict[str, bool]:
        """Measurement updates. The readings that arrived since the last step were taken at
        (nearly) the same time and have independent noise, so they are applied as one stacked
        update, which is the same correction as one update per sensor for a linearised model,
        at the cost of one; if the gate rejects the stack, each reading is tried alone so that one
        outlier does not discard the others."""
        accepted: dict[str, bool] = {}
        use: list[Reading] = []
        names: list[str] = []
        values: list[float] = []
        own_variance = False
        usable = self._usable
        # one pass: the readings used, their names (the plan's key), values, and whether any brings its R
        for r in readings:
            if r.name in usable and math.isfinite(r.value):
                use.append(r)
                names.append(r.name)
                values.append(r.value)
                own_variance = own_variance or r.variance is not None
            else:
                accepted[r.name] = False
        if not use:
            return accepted
        mm, ekf, task = self.measurements, self.ekf, self.task
        key = tuple(names)
        plan = self._plans.get(key)
        if plan is None:
            # per combination of sensors (a handful): rows, default variances, angle rows
            info = self._info
            ang = np.array([info[n][2] for n in key])
            plan = (tuple(info[n][0] for n in key), np.array([info[n][1] for n in key], dtype=float),
                    ang if ang.any() else None)
            if len(self._plans) > 256:  # combinations that do not come back (bursts of one sensor)
                self._plans.clear()
            self._plans[key] = plan
        rows, R, ang = plan
        z = np.array(values, dtype=float)
        if own_variance:
            R = np.array([R[k] if r.variance is None else r.variance for k, r in enumerate(use)], dtype=float)
        h, H = mm.predict(rows)
        if self._held_cols.size:
            # held coordinates stay at their value (loop d without the laser): no other sensor moves them
            H[:, self._held_cols] = 0.0
        if ekf.update(z, h, H, R, gate=self.gate_probability, angular=ang):
            task.shift_uncertainty(ekf.x[:ekf.nu])  # the task keeps its own copy
            accepted.update(dict.fromkeys(names, True))
            return accepted
        for k, r in enumerate(use):
            ok = ekf.update(z[k:k + 1], mm.predict(rows[k:k + 1])[0], H[k:k + 1], R[k:k + 1],
                            gate=self.gate_probability, angular=None if ang is None else ang[k:k + 1])
            accepted[r.name] = ok
            if ok:
                task.shift_uncertainty(ekf.chi_u)
        return accepted

    def _switch_off(self, levels, names: set[str]) -> None:
        for lv, members in zip(levels, self.task._members, strict=True):
            for i, c in enumerate(members):
                if c.name in names:
                    # a copy: the task's own weights stay as configured
                    lv.weights = lv.weights.copy()
                    lv.weights[i] = 0.0


def _carried_to(ext: ExternalEstimate, t: float, horizon: float) -> tuple[np.ndarray, np.ndarray | None]:
    """``ext``'s value (and position covariance) at time ``t``: moved along its velocity from its stamp, for at
    most ``horizon`` s (constant velocity, the tracker's own motion model); as given without a stamp, a
    velocity or a lag."""
    lag = 0.0 if ext.stamp is None or not math.isfinite(ext.stamp) else min(max(t - ext.stamp, 0.0), horizon)
    if lag <= 0.0 or ext.velocity is None:
        return ext.value, ext.cov_pos
    value = np.asarray(ext.value, dtype=float) + lag * np.asarray(ext.velocity, dtype=float)
    cov = ext.cov_pos
    if cov is not None and ext.cov_vel is not None and np.shape(cov) == np.shape(ext.cov_vel):
        cov = np.asarray(cov, dtype=float) + lag * lag * np.asarray(ext.cov_vel, dtype=float)
    return value, cov


def make_ekf(task: Task, accel_noise: Sequence[float] | float, P0_pos, P0_vel,
             chi_u0: Mapping[str, float] | None = None) -> UncertaintyEKF:
    """The estimator for a task's uncertainty coordinates."""
    ekf = UncertaintyEKF(task.uncertainty, np.asarray(accel_noise, dtype=float), P0_pos, P0_vel)
    if chi_u0:
        x0 = np.zeros(task.nu)
        for k, v in chi_u0.items():
            x0[task.uncertainty.index(k)] = v
        ekf.reset(x0)
    return ekf
