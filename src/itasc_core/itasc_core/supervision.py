"""Safety supervision around the control step (issue 7 item 3), without ROS.

The solver node feeds the arrival times of its inputs; :class:`Supervisor`
decides, per control step, what the task may do:

* joint states older than ``joint_state_periods`` control periods: zero
  velocity commands (the robot must not move on a stale picture of itself);
* F/T sensor silent or reading above ``force_limit``: the contour task holds
  (no motion along the contour, no pushing: ``y2`` and the penetration
  ``y3`` commanded at zero velocity) instead of pushing blind;
* people tracker silent: its last estimate is predicted by the estimator for
  at most ``person_predict`` seconds; after that loop c is off and loop b
  keeps robot 1's flange at the minimum distance from the last known
  position, inflated by how far a person can have walked since
  (``person_speed`` x time), until the tracker is back;
* no person estimate yet (the tracker confirms its first track after a few
  scans): loops b and c are off, since the estimator's prior person (at the
  world origin) is no person at all and pointing the camera at it, or keeping
  a distance from it, moves robot 1 for nothing;
* (no laser distance: loop d's coordinates held at 0, done by the
  controller's :class:`~itasc_core.controller.Hold`).

:class:`CameraPriority` decides when camera pointing drops below the contact
and the minimum distance (the primary level does not fit the joint box) and
when it comes back.

:func:`joint_velocity_bounds` turns the URDF's position limits into
per-step velocity bounds so that position and velocity limits both hold.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass
class SupervisorConfig:
    control_period: float = 0.004  # s
    joint_state_periods: float = 3.0  # stale after this many control periods
    ft_timeout: float = 0.1  # s
    force_limit: float = 120.0  # N: contact force magnitude above which the contour task holds
    person_predict: float = 1.0  # s of prediction after the tracker's last estimate
    person_speed: float = 1.5  # m/s: how fast a person can walk (inflates the minimum distance)
    max_inflation: float = 2.0  # m: the inflated minimum distance grows no further


@dataclass
class Decision:
    """What the task may do in this step, and why not."""

    zero_commands: bool = False
    contour_hold: bool = False
    retreat: bool = False  # the hold backs off (too much force) rather than only stopping (no F/T)
    person_lost: bool = False
    no_person: bool = False  # no person estimate has arrived yet: loops b and c have nothing to act on
    min_distance: float | None = None  # inflated minimum distance while the person is lost
    faults: list[str] = field(default_factory=list)
    #: one stable key per fault in ``faults`` (for throttled logging: the texts carry numbers)
    fault_keys: list[str] = field(default_factory=list)

    def fault(self, key: str, text: str) -> None:
        self.fault_keys.append(key)
        self.faults.append(text)


class Supervisor:
    """Input watchdogs and fallbacks; times are stamps in seconds (sim or wall, the node's clock)."""

    def __init__(self, config: SupervisorConfig, min_distance: float):
        self.config = config
        self.min_distance = min_distance
        self.last_joint_state: float | None = None
        self.last_ft: float | None = None
        self.last_person: float | None = None
        self.last_person_position: np.ndarray | None = None
        self.force = 0.0

    def joint_state(self, stamp: float) -> None:
        self.last_joint_state = stamp

    def ft(self, stamp: float, force_magnitude: float) -> None:
        self.last_ft = stamp
        self.force = force_magnitude

    def person(self, stamp: float, position: np.ndarray) -> None:
        self.last_person = stamp
        self.last_person_position = np.asarray(position, dtype=float).copy()

    def decide(self, now: float) -> Decision:
        c = self.config
        d = Decision()
        js_age = math.inf if self.last_joint_state is None else now - self.last_joint_state
        # 1 us of slack: a state exactly three periods old (the clock's message taken before the state's) is
        # not older than three periods, though the subtraction of two stamps may say 0.012000000000000455
        if js_age > c.joint_state_periods * c.control_period + 1e-6:
            d.zero_commands = True
            stale = (f"joint states stale ({1e3 * js_age:.0f} ms old, limit "
                     f"{1e3 * c.joint_state_periods * c.control_period:.0f} ms): commands zero"
                     if self.last_joint_state is not None else "no joint states yet")
            d.fault("joint_states", stale)
        ft_age = math.inf if self.last_ft is None else now - self.last_ft
        if ft_age > c.ft_timeout:
            d.contour_hold = True
            d.fault("ft_silent", "F/T sensor silent: contour task holds")
        elif self.force > c.force_limit:
            d.contour_hold = True
            d.retreat = True
            d.fault("force_limit", f"contact force {self.force:.0f} N above the {c.force_limit:.0f} N limit: "
                    "contour task backs off")
        if self.last_person is None:
            d.no_person = True
        else:
            silent = now - self.last_person
            if silent > c.person_predict:
                d.person_lost = True
                d.min_distance = min(self.min_distance + c.person_speed * silent, self.min_distance + c.max_inflation)
                d.fault("person_lost", f"people tracker silent for {silent:.1f} s: camera pointing off, "
                        f"keeping {d.min_distance:.2f} m from the last known position")
        return d


def joint_velocity_bounds(q: np.ndarray, lower: np.ndarray, upper: np.ndarray, velocity_limit: np.ndarray,
                          horizon: float, margin: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
    """Velocity bounds that keep ``q`` inside ``[lower + margin, upper - margin]``.

    A joint may move towards its limit only as fast as it can still stop
    there within ``horizon`` seconds (the command is applied for about one
    control period); never faster than its URDF velocity limit. The drives'
    acceleration limits: :func:`acceleration_box` and :func:`limit_acceleration`.
    """
    q = np.asarray(q, dtype=float)
    v = np.asarray(velocity_limit, dtype=float)
    lo = np.clip((lower + margin - q) / horizon, -v, 0.0)  # 0 once at (or past) the lower margin
    hi = np.clip((upper - margin - q) / horizon, 0.0, v)
    return lo, hi


def command_interval(t: float, t_last: float | None, period: float, max_periods: float = 3.0) -> float:
    """How long the command of a step at ``t`` will stand for the drives, the previous step at ``t_last``:
    the interval between them, never less than one ``period`` (a step on time, or the first), never more
    than ``max_periods`` (the joint-state watchdog's limit: beyond it the commands are zero anyway).

    A node behind its rate (a loaded machine: 150 steps a second instead of 250) that assumed one period
    gave the drives' acceleration box 60 % of what they reach meanwhile: the box could not hold robot 1
    retreating from a person and robot 2 following it, the top level fell back to itself and the probe
    was left 0.2 m off the plate (real time, 2 cores; lockstep: always one period).
    """
    if t_last is None:
        return period
    return min(max(t - t_last, period), max_periods * period)


def commanded_acceleration(limits, share, n: int) -> np.ndarray:
    """What the commands may change by per second: ``share`` (in (0, 1]) of the drives' acceleration
    ``limits`` (``n`` positive values, rad/s^2). Each drive ramps to a new command at its own limit, so a
    change of a whole period's reach arrives late on some joints and at once on others, and the robots'
    relative motion is off what was commanded meanwhile (config/solver.yaml ``acceleration_share``).
    Raises ValueError saying which value to fix."""
    accel = np.asarray(limits, dtype=float)
    if accel.shape != (n,) or not np.all(accel > 0):
        raise ValueError(f"acceleration_limits needs {n} positive values, got {list(np.ravel(accel))}")
    return accel * share_of("acceleration_share", share)


def share_of(name: str, value, off: bool = False) -> float | None:
    """``value`` as a share in (0, 1]; with ``off``, 0 is accepted too and gives None (a bound switched
    off). ValueError naming the parameter ``name`` otherwise."""
    if off and not isinstance(value, bool) and value == 0:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 < value <= 1.0:
        raise ValueError(f"{name} must be a number in (0, 1]{' or 0 (off)' if off else ''}, got {value!r}")
    return float(value)


def acceleration_box(lo: np.ndarray, hi: np.ndarray, qdot_now: np.ndarray, acceleration_limit: np.ndarray,
                     period: float) -> tuple[np.ndarray, np.ndarray]:
    """The bounds ``lo``/``hi`` narrowed to what the drives reach from ``qdot_now`` within one ``period``.

    Given to the solver, the task is scaled to what the drives can do (its direction kept) instead of
    :func:`limit_acceleration` blending in a motion that no longer solves it.
    """
    reach = np.asarray(acceleration_limit, dtype=float) * period
    return np.clip(lo, qdot_now - reach, qdot_now + reach), np.clip(hi, qdot_now - reach, qdot_now + reach)


def lower_level_reach(share: float | None, acceleration_limit: np.ndarray, period: float) -> np.ndarray | None:
    """What the levels below the top may add to the top level's own motion within one ``period``: ``share``
    of what the drives reach in it (the node's ``lower_level_reach``; None: no such bound)."""
    return None if share is None else share * np.asarray(acceleration_limit, dtype=float) * period


def drive_command(qdot: np.ndarray, solved_within: tuple[np.ndarray, np.ndarray], qdot_now: np.ndarray,
                  acceleration_limit: np.ndarray, period: float, lo: np.ndarray, hi: np.ndarray
                  ) -> tuple[np.ndarray, float]:
    """The velocity command from a solve: clipped to the limits it was solved within (float excess only),
    moved from ``qdot_now`` as fast as the drives allow (:func:`limit_acceleration`), and within the
    joint limits ``lo``/``hi`` (:func:`joint_velocity_bounds`), which win over a smooth blend.
    Returns the command and the blend's fraction."""
    cmd, fraction = limit_acceleration(np.clip(qdot, *solved_within), qdot_now, acceleration_limit, period)
    return np.clip(cmd, lo, hi), fraction


def limit_acceleration(qdot_cmd: np.ndarray, qdot_now: np.ndarray, acceleration_limit: np.ndarray,
                       period: float) -> tuple[np.ndarray, float]:
    """Move from ``qdot_now`` towards ``qdot_cmd`` by the largest common fraction the drives allow.

    Every joint covers the same fraction ``alpha`` of its change in one
    ``period``, so the command stays a blend of two solutions of the task
    (the present motion and the new one) instead of each drive clipping its
    own acceleration: per-joint clipping would realise a motion that keeps
    no constraint, and the robots' relative motion (the contact) would break.
    Returns the command and ``alpha`` (1: the solver's answer as it is).
    """
    dq = np.asarray(qdot_cmd, dtype=float) - qdot_now
    reach = np.asarray(acceleration_limit, dtype=float) * period
    worst = float(np.max(np.abs(dq) / reach)) if dq.size else 0.0
    alpha = 1.0 if worst <= 1.0 else 1.0 / worst
    return qdot_now + alpha * dq, alpha


class CameraPriority:
    """Camera pointing (loop c) drops one priority level while the primary level cannot be met.

    When the joint box cannot hold all ten primary constraints, the solver scales the whole level
    down (its direction kept), the contact and the minimum distance included: a person beside or
    behind robot 1 that camera 1 cannot reach froze the robots at 80 N. Camera pointing is the one
    primary subtask that neither touches the workpiece nor keeps anyone safe, so from the next step it
    gets what the contact and the distance leave (a level of its own above the posture rows) instead of
    being switched off, and returns to the primary level once it has been met in full there for
    ``hold`` s. While all ten fit, both arrangements give the same motion.
    """

    def __init__(self, hold: float = 1.0) -> None:
        self.hold = float(hold)
        self.demoted = False
        self._met_since: float | None = None

    def update(self, t: float, scale: float, level_scale: list[float], may_demote: bool) -> bool | None:
        """After a step at time ``t`` whose top level was scaled by ``scale`` (each level's fraction in
        ``level_scale``): True to demote the camera rows now, False to promote them back, None to keep
        them where they are. ``may_demote``: a person is tracked and camera pointing weighs anything."""
        if not self.demoted:
            if scale < 1.0 and may_demote:
                self.demoted, self._met_since = True, None
                return True
            return None
        if not (scale >= 1.0 and len(level_scale) > 1 and level_scale[1] >= 1.0):
            self._met_since = None
        elif self._met_since is None:
            self._met_since = t
        elif t - self._met_since >= self.hold:
            self.demoted, self._met_since = False, None
            return False
        return None
