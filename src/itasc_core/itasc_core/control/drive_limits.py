"""The drives' limits around a control step: joint positions, velocities and accelerations, in one place.

A velocity command stands for one control period (longer when the node is late), and the drives reach
only so much of it: every joint's velocity changes by at most its acceleration limit times that interval.
:class:`DriveLimits` is the one interface to that policy:

1. :meth:`DriveLimits.prepare`, before the solve: the joint position and velocity limits as velocity
   bounds (:func:`joint_velocity_bounds`), narrowed to what the drives reach from their present velocity
   within the interval the command will stand (:func:`acceleration_box`, :func:`command_interval`);
2. :meth:`DriveLimits.solve`, the prioritised solve within that box, from rest or from the present
   velocity (:data:`SOLVE_FROM`, the solver's ``centre``); where the box cannot meet the top
   level, not even with its targets scaled to rest, the levels in the least-squares sense within the box
   (a hierarchical QP, :meth:`~itasc_core.control.solver.PrioritySolver.twin`; the top level's equalities
   above its inequalities while a task holds a contact, :attr:`DriveLimits.keep_equalities`), and where
   that fails the top level alone within the joint limits;
3. :meth:`DriveLimits.command`, the command the drives get: within the limits it was solved within and
   reached from the present velocity by one common fraction (:func:`limit_acceleration`).

The functions below are its parts, usable alone (the benchmark, tests).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from itasc_core.control.solver import Level, PrioritySolver, SolveResult


def joint_velocity_bounds(q: np.ndarray, lower: np.ndarray, upper: np.ndarray, velocity_limit: np.ndarray,
                          horizon: float, margin: float = 0.02, deceleration: np.ndarray | None = None
                          ) -> tuple[np.ndarray, np.ndarray]:
    """Velocity bounds [rad/s] that keep ``q`` [rad] inside ``[lower + margin, upper - margin]``.

    A joint may move towards its limit only as fast as it can still stop there within ``horizon`` [s]
    and, with a ``deceleration`` [rad/s^2] (half the commands' acceleration: the bound then never falls
    faster than the drives can follow it), as fast as it can still stop there braking at it; never
    faster than ``velocity_limit`` [rad/s]. With ``d`` the distance to the limit:
    ``hi = clip(min(d / horizon, sqrt(2 deceleration d)), 0, v)``, ``lo`` the same towards ``lower``.
    """
    q = np.asarray(q, dtype=float)
    v = np.asarray(velocity_limit, dtype=float)
    to_lo = q - (lower + margin)
    to_hi = upper - margin - q
    lo = -to_lo / horizon
    hi = to_hi / horizon
    if deceleration is not None:
        two_a = 2.0 * np.asarray(deceleration, dtype=float)
        lo = np.maximum(lo, -np.sqrt(two_a * np.maximum(to_lo, 0.0)))
        hi = np.minimum(hi, np.sqrt(two_a * np.maximum(to_hi, 0.0)))
    return np.clip(lo, -v, 0.0), np.clip(hi, 0.0, v)  # 0 once at (or past) the margin


def command_interval(t: float, t_last: float | None, period: float, max_periods: float = 3.0) -> float:
    """How long [s] the command of a step at ``t`` will stand, the previous step at ``t_last``: the interval
    between them, never less than one ``period`` (a step on time, or the first) and never more than
    ``max_periods`` periods (the joint-state watchdog's limit: beyond it the commands are zero anyway)."""
    if t_last is None:
        return period
    return min(max(t - t_last, period), max_periods * period)


def share_of(name: str, value, off: bool = False) -> float | None:
    """``value`` as a share in (0, 1]; with ``off``, 0 is accepted too and gives None (a bound switched
    off). ValueError naming the parameter ``name`` otherwise."""
    if off and not isinstance(value, bool) and value == 0:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 < value <= 1.0:
        raise ValueError(f"{name} must be a number in (0, 1]{' or 0 (off)' if off else ''}, got {value!r}")
    return float(value)


def commanded_acceleration(limits, share, n: int) -> np.ndarray:
    """What the commands may change by per second [rad/s^2]: ``share`` (in (0, 1]) of the drives'
    acceleration ``limits`` (``n`` positive values). Raises ValueError saying which value to fix."""
    accel = np.asarray(limits, dtype=float)
    if accel.shape != (n,) or not np.all(accel > 0):
        raise ValueError(f"acceleration_limits needs {n} positive values, got {list(np.ravel(accel))}")
    return accel * share_of("acceleration_share", share)


def acceleration_box(lo: np.ndarray, hi: np.ndarray, qdot_now: np.ndarray, acceleration_limit: np.ndarray,
                     period: float) -> tuple[np.ndarray, np.ndarray]:
    """The bounds ``lo``/``hi`` [rad/s] narrowed to what the drives reach from ``qdot_now`` within
    ``period`` [s] at ``acceleration_limit`` [rad/s^2]: ``clip(lo/hi, qdot_now -+ a period)``."""
    reach = np.asarray(acceleration_limit, dtype=float) * period
    return np.clip(lo, qdot_now - reach, qdot_now + reach), np.clip(hi, qdot_now - reach, qdot_now + reach)


def lower_level_reach(share: float | None, acceleration_limit: np.ndarray, period: float) -> np.ndarray | None:
    """What the levels below the top may add [rad/s] to the top level's own motion within ``period`` [s]:
    ``share`` of what the drives reach in it (None: no such bound)."""
    return None if share is None else share * np.asarray(acceleration_limit, dtype=float) * period


def limit_acceleration(qdot_cmd: np.ndarray, qdot_now: np.ndarray, acceleration_limit: np.ndarray,
                       period: float) -> tuple[np.ndarray, float]:
    """Move from ``qdot_now`` towards ``qdot_cmd`` [rad/s] by the largest common fraction ``alpha`` the drives
    allow in ``period`` [s]: ``qdot_now + alpha (qdot_cmd - qdot_now)``.

    Every joint covers the same fraction of its change, so the command stays a blend of two solutions of
    the task instead of each drive clipping its own acceleration (which keeps no constraint). Returns the
    command and ``alpha`` (1: the solver's answer as it is).
    """
    dq = np.asarray(qdot_cmd, dtype=float) - qdot_now
    reach = np.asarray(acceleration_limit, dtype=float) * period
    worst = float(np.max(np.abs(dq) / reach)) if dq.size else 0.0
    alpha = 1.0 if worst <= 1.0 else 1.0 / worst
    return qdot_now + alpha * dq, alpha


def drive_command(qdot: np.ndarray, solved_within: tuple[np.ndarray, np.ndarray], qdot_now: np.ndarray,
                  acceleration_limit: np.ndarray, period: float, lo: np.ndarray, hi: np.ndarray
                  ) -> tuple[np.ndarray, float]:
    """The velocity command from a solve: clipped to the limits it was solved within (float excess only),
    moved from ``qdot_now`` as fast as the drives allow (:func:`limit_acceleration`), and within the joint
    limits ``lo``/``hi`` (:func:`joint_velocity_bounds`), which win over a smooth blend.
    Returns the command and the blend's fraction."""
    cmd, fraction = limit_acceleration(np.clip(qdot, *solved_within), qdot_now, acceleration_limit, period)
    return np.clip(cmd, lo, hi), fraction


#: where the solve within the acceleration box starts: ``rest`` (every level's free directions and the
#: top level's scaling towards zero velocity) or ``present`` (towards the joints' present velocity: the
#: least acceleration, the box centred on the solve's own starting point; damping still pulls towards rest)
SOLVE_FROM = ("rest", "present")


@dataclass
class Solved:
    """One solve within the drives' limits."""

    solve: SolveResult
    #: the box left the top level nothing, not even holding still: the levels' least squares within it
    recovery: bool = False
    #: and that least squares failed: the top level alone within the joint limits
    fallback: bool = False


class DriveLimits:
    """The drives' limits for one task's joints (see the module docstring).

    ``lower``/``upper`` [rad] and ``velocity_limit`` [rad/s] are the joints' (the URDF's);
    ``acceleration`` [rad/s^2] what the commands may change by per second (None: no acceleration box,
    only position and velocity limits); ``lower_level_reach`` a share of one interval's reach the levels
    below the top may add to its own motion (None: no such bound); ``solve_from`` where the solve within
    the box starts (:data:`SOLVE_FROM`); ``margin`` [rad] and ``horizon`` [s] as
    in :func:`joint_velocity_bounds`; ``period`` [s] the control period and ``max_periods`` the longest a
    command stands (:func:`command_interval`).
    """

    def __init__(self, lower: np.ndarray, upper: np.ndarray, velocity_limit: np.ndarray,
                 acceleration: np.ndarray | None = None, *, lower_level_reach: float | None = None,
                 solve_from: str = "rest",
                 margin: float = 0.02, horizon: float = 0.2, period: float = 0.004, max_periods: float = 3.0):
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        self.velocity_limit = np.asarray(velocity_limit, dtype=float)
        self.acceleration = None if acceleration is None else np.asarray(acceleration, dtype=float)
        #: the deceleration the joint position limits' bounds assume (:func:`joint_velocity_bounds`)
        self._stop = None if self.acceleration is None else 0.5 * self.acceleration
        self.lower_level_reach = lower_level_reach
        if solve_from not in SOLVE_FROM:
            raise ValueError(f"solve_from must be one of {', '.join(SOLVE_FROM)}, got {solve_from!r}")
        self.solve_from = solve_from
        self.margin = margin
        self.horizon = horizon
        self.period = period
        self.max_periods = max_periods
        self.box_enabled = True
        self.bounds: tuple[np.ndarray, np.ndarray] = (-self.velocity_limit, self.velocity_limit)
        self.box: tuple[np.ndarray, np.ndarray] | None = None
        self.qdot_now = np.zeros_like(self.velocity_limit)
        self.interval = period
        self._t_last: float | None = None
        self._reach: np.ndarray | None = None
        self._box_solver: PrioritySolver | None = None
        #: steps solved by the least squares within the box / by the top level within the joint limits
        self.recoveries = 0
        self.fallbacks = 0
        #: the last command's blend fraction (:func:`limit_acceleration`; 1: the solve as it is)
        self.fraction = 1.0
        #: where the box cannot hold the top level: its equalities before its inequalities (a task sets it
        #: while it holds a contact) instead of one least squares over the whole level
        self.keep_equalities = False

    @classmethod
    def for_scene(cls, scene, acceleration: np.ndarray | None = None, **kwargs) -> DriveLimits:
        """The limits of ``scene``'s joints (a :class:`~itasc_core.model.robots.RobotScene`)."""
        return cls(scene.lower, scene.upper, scene.velocity_limit, acceleration, **kwargs)

    #: the solver node's parameters :meth:`from_parameters` reads (``config/solver.yaml``'s names)
    PARAMETERS = ("acceleration_limits", "acceleration_share", "lower_level_reach", "solve_from",
                  "joint_limit_margin", "joint_limit_horizon", "acceleration_box")

    @classmethod
    def from_parameters(cls, scene, params: Mapping, period: float, max_periods: float = 3.0) -> DriveLimits:
        """The limits the solver node's parameters give ``scene``'s joints (``config/solver.yaml``'s names):
        ``acceleration_limits`` [rad/s^2] (all 0: no acceleration box) times ``acceleration_share``,
        ``lower_level_reach``, ``solve_from``, ``joint_limit_margin`` [rad], ``joint_limit_horizon`` [s] and
        ``acceleration_box`` (missing: on); ``period`` [s] and ``max_periods`` as in the constructor.
        Raises ValueError naming the parameter to fix."""
        limits = list(params["acceleration_limits"])
        accel = commanded_acceleration(limits, params["acceleration_share"], scene.n) if any(limits) else None
        drive = cls.for_scene(scene, accel,
                              lower_level_reach=share_of("lower_level_reach", params["lower_level_reach"], off=True),
                              solve_from=str(params["solve_from"]), margin=float(params["joint_limit_margin"]),
                              horizon=float(params["joint_limit_horizon"]), period=period, max_periods=max_periods)
        drive.box_enabled = bool(params.get("acceleration_box", True))
        return drive

    def prepare(self, q: np.ndarray, qdot_now: np.ndarray, t: float) -> None:
        """The limits of a step at ``t`` [s] with joints at ``q`` [rad] moving at ``qdot_now`` [rad/s]."""
        lo, hi = joint_velocity_bounds(q, self.lower, self.upper, self.velocity_limit, self.horizon, self.margin,
                                       self._stop if self.box_enabled else None)
        self.interval = command_interval(t, self._t_last, self.period, self.max_periods)
        self._t_last = t
        self.qdot_now = np.asarray(qdot_now, dtype=float)
        if self.acceleration is not None and self.box_enabled:
            self.set(lo, hi, acceleration_box(lo, hi, self.qdot_now, self.acceleration, self.interval),
                     lower_level_reach(self.lower_level_reach, self.acceleration, self.interval))
        else:
            self.set(lo, hi)

    def set(self, lower: np.ndarray, upper: np.ndarray, box: tuple[np.ndarray, np.ndarray] | None = None,
            reach: np.ndarray | None = None) -> None:
        """Velocity limits [rad/s] for the next solve: within ``box`` when one is given, falling back to
        ``lower``/``upper`` where it leaves the top level nothing; ``reach`` [rad/s] (with ``box``): the
        levels below the top stay that close to the top level's own solution."""
        self.bounds = (lower, upper)
        self.box = box
        self._reach = reach if box is not None else None

    def solve(self, solver: PrioritySolver, levels: Sequence[Level]) -> Solved:
        """The prioritised solve of ``levels`` within the limits :meth:`prepare` (or :meth:`set`) gave."""
        if self.box is None:
            solver.qdot_min, solver.qdot_max = self.bounds
            solver.lower_level_reach = solver.centre = None
            return Solved(solver.solve(levels))
        solver.qdot_min, solver.qdot_max = self.box
        solver.lower_level_reach = self._reach
        solver.centre = self.qdot_now if self.solve_from == "present" else None
        sol = solver.solve(levels)
        if not _top_unmet(sol):
            return Solved(sol)
        within = self._least_squares_in_box(solver, levels)
        if within is not None:
            self.recoveries += 1
            return Solved(within, recovery=True)
        # the top level alone within the joint limits (the levels below would add their whole demand, which
        # the box had been holding back); :meth:`command` moves the drives towards it as fast as they go
        self.fallbacks += 1
        return Solved(solver.solve(levels[:1], *self.bounds), fallback=True)

    def solved_within(self, solved: Solved | None) -> tuple[np.ndarray, np.ndarray]:
        """The limits ``solved`` was solved within (the joint limits' for a fallback, else the box's; a step
        without a solve, e.g. the stop phase, is held to the box)."""
        if self.box is None or (solved is not None and solved.fallback):
            return self.bounds
        return self.box

    def command(self, qdot: np.ndarray, solved: Solved | None) -> np.ndarray:
        """The command [rad/s] the drives get for the solve's ``qdot`` (:func:`drive_command`); without
        acceleration limits, ``qdot`` within the joint limits."""
        lo, hi = self.bounds
        if self.acceleration is None:
            self.fraction = 1.0
            return np.clip(qdot, lo, hi)
        cmd, self.fraction = drive_command(qdot, self.solved_within(solved), self.qdot_now, self.acceleration,
                                           self.interval, lo, hi)
        return cmd

    def _least_squares_in_box(self, solver: PrioritySolver, levels: Sequence[Level]) -> SolveResult | None:
        """The levels in the least-squares sense within the box, for a step where that box cannot meet the
        top level, not even with its targets scaled to rest (a bound that jumps beyond what the drives reach
        in a period, arms moving fast); None if that solve fails.

        Each level gets the velocity within the box closest to its targets (weighted, giving up none of a
        higher level's), its inequalities' breach as small as the box allows, and what no level asks for
        slows down (the hierarchical QP breaks ties towards rest). With :attr:`keep_equalities` the top
        level's equalities come first (:func:`equalities_first`), then its inequalities' breach as small as
        that leaves: one least squares over the whole level trades a held contact's rows against a breach the
        box cannot undo anyway (hundredths of a metre per second more retreat from a person whose estimate
        jumped), while without a contact the equalities' targets are large (the guarded approach's, a lost
        contact's) and would take the box from the inequalities.
        """
        if self._box_solver is None:
            self._box_solver = solver.twin("daqp")
        self._box_solver.centre = solver.centre
        split, eq = equalities_first(levels) if self.keep_equalities else (list(levels), None)
        res = self._box_solver.solve(split, *self.box)
        if not (res.feasible and np.isfinite(res.qdot).all()):
            return None
        return res if eq is None else merge_top(res, levels[0], eq, len(split) - len(levels) + 1)


def equality_rows(level: Level) -> np.ndarray:
    """``(m,)`` bool: the level's equality rows (``lower == upper``, finite), as the solver tells them."""
    return (level.lower == level.upper) & np.isfinite(level.lower)


def equalities_first(levels: Sequence[Level]) -> tuple[list[Level], np.ndarray | None]:
    """``levels`` with the top level's equality rows (:func:`equality_rows`) as a level of their own above
    its inequality rows, each with its own targets and bounds. Returns the levels and the equality mask
    (None, the levels unchanged, when the top level has no equality row or nothing else)."""
    top = levels[0]
    eq = equality_rows(top)
    if not eq.any() or eq.all():
        return list(levels), None
    return [Level(top.A[rows], top.lower[rows], top.upper[rows], top.weights[rows], top.name)
            for rows in (eq, ~eq)] + list(levels[1:]), eq


def merge_top(res: SolveResult, top: Level, eq: np.ndarray, parts: int) -> SolveResult:
    """A solve of :func:`equalities_first`'s levels reported per the original ones: the first ``parts``
    levels' entries merged into ``top``'s, active and dropped rows in its rows' order (``eq`` its equality
    rows), its residual the weighted norm of its equality rows' error, ``||W^1/2 (A qdot - target)||`` over
    the rows not dropped, the smaller ``sigma_min`` and the larger damping."""

    def rows(*masks: np.ndarray) -> np.ndarray:
        out = np.zeros(eq.shape[0], dtype=bool)
        out[eq] = masks[0]
        if len(masks) > 1:
            out[~eq] = masks[1]
        return out

    def fold(values: list, pick) -> list:
        return [pick(*values[:parts]), *values[parts:]] if len(values) >= parts else list(values)

    dropped = fold(res.dropped, rows)
    ok = eq & ~dropped[0] & (top.weights > 0) if dropped else eq & (top.weights > 0)
    e = np.sqrt(top.weights[ok]) * (top.A[ok] @ res.qdot - top.lower[ok])
    return dataclasses.replace(
        res, active=fold(res.active, rows), dropped=dropped,
        residual=fold(res.residual, lambda *_: float(np.sqrt(e @ e))),
        sigma_min=fold(res.sigma_min, lambda *v: float(np.nanmin(v)) if not np.isnan(v).all() else float("nan")),
        damping=fold(res.damping, lambda *v: float(np.nanmax(v)) if not np.isnan(v).all() else float("nan")))


def _top_unmet(sol: SolveResult) -> bool:
    """The top level scaled to 0 and still not met: not even holding its rows still fits the box."""
    if sol.scale > 0.0 or not sol.residual:
        return False
    return sol.residual[0] > 1e-6
