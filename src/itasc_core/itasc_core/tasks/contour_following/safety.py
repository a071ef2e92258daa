"""The paper's task's safety rules: the F/T sensor's watchdog and force limit, and the people tracker's outage.

The solver node feeds the arrival of the readings; :class:`Supervisor` decides, per control step, what the
contour task may do:

* F/T sensor silent for ``ft_timeout`` or reading above ``force_limit``: the contour task holds (no motion
  along the contour, no pushing: ``y2`` and the penetration ``y3`` commanded at zero velocity, or backing
  off above the limit) instead of pushing blind;
* people tracker silent: its last estimate is carried along its velocity for at most ``person_predict``
  seconds; after that loop c is off and loop b keeps robot 1 away from where the person was carried to,
  at the distance in force when the prediction ended, growing at ``fallback_speed`` (at most by
  ``max_inflation``), until the tracker is back. The kept distance is continuous when the prediction ends
  and grows no faster than robot 2 can follow robot 1 with the contact kept: a jump to a distance that a
  walking person might need makes robot 1 flee faster than the probe can follow;
* no person estimate yet, or the tracker's latest scan (``/people/poses``, every scan) shows nobody since its
  last estimate: loops b and c are off (nobody in view is no outage: the tracker publishes a closest person
  only while it tracks one, and a fallback would make robot 1 back away from nobody).

:func:`distance_bound` turns the minimum distance of a frame on robot 1 into the bound on ``y7``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass
class SupervisorConfig:
    ft_timeout: float = 0.1  # s
    force_limit: float = 120.0  # N: contact force magnitude above which the contour task holds
    person_predict: float = 1.0  # s of prediction after the tracker's last estimate
    fallback_speed: float = 0.1  # m/s: how fast the kept distance grows after the prediction
    max_inflation: float = 1.0  # m: the kept distance grows by no more than this


@dataclass
class Decision:
    """What the contour task may do in this step, and why not."""

    contour_hold: bool = False
    retreat: bool = False  # the hold backs off (too much force) rather than only stopping (no F/T)
    person_lost: bool = False
    no_person: bool = False  # no person estimate has arrived yet: loops b and c have nothing to act on
    min_distance: float | None = None  # inflated minimum distance while the person is lost
    #: while the person is lost: where the prediction left them (the last estimate carried along its velocity
    #: for ``person_predict`` s), the point the inflated minimum distance is kept from
    person_position: np.ndarray | None = None
    #: (stable key, text) per fault (the key for throttled logging: the texts carry numbers)
    faults: list[tuple[str, str]] = field(default_factory=list)


class Supervisor:
    """The F/T and people-tracker watchdogs; times are stamps in seconds (sim or wall, the node's clock)."""

    def __init__(self, config: SupervisorConfig, min_distance: float):
        self.config = config
        self.min_distance = min_distance
        self.last_ft: float | None = None
        self.last_person: float | None = None
        self.last_person_position: np.ndarray | None = None
        self.carried_position: np.ndarray | None = None
        self.last_scan: float | None = None
        self.scan_people = 0
        self.force = 0.0

    def ft(self, stamp: float, force_magnitude: float) -> None:
        self.last_ft = stamp
        self.force = force_magnitude

    def person(self, stamp: float, position: np.ndarray, velocity: np.ndarray | None = None) -> None:
        """The tracker's person at ``stamp`` [s]: horizontal ``position`` [m] and ``velocity`` [m/s] in the
        world (None: standing). Where the prediction leaves them: ``position + person_predict * velocity``."""
        self.last_person = stamp
        self.last_person_position = np.asarray(position, dtype=float).copy()
        v = np.zeros(2) if velocity is None else np.asarray(velocity, dtype=float)
        self.carried_position = self.last_person_position + self.config.person_predict * v

    def people(self, stamp: float, count: int) -> None:
        """The tracker's people of one scan at ``stamp`` [s] (``count`` of them): its heartbeat."""
        self.last_scan = stamp
        self.scan_people = count

    def nobody_in_view(self, now: float) -> bool:
        """The tracker is alive (a scan's people within ``person_predict`` s of ``now`` [s]) and its latest scan,
        newer than its last person estimate, shows nobody."""
        return (self.last_scan is not None and now - self.last_scan <= self.config.person_predict
                and self.scan_people == 0 and (self.last_person is None or self.last_scan > self.last_person))

    def decide(self, now: float) -> Decision:
        c = self.config
        d = Decision()
        ft_age = math.inf if self.last_ft is None else now - self.last_ft
        if ft_age > c.ft_timeout:
            d.contour_hold = True
            d.faults.append(("ft_silent", "F/T sensor silent: contour task holds"))
        elif self.force > c.force_limit:
            d.contour_hold = True
            d.retreat = True
            d.faults.append(("force_limit", f"contact force {self.force:.0f} N above the {c.force_limit:.0f} N "
                             "limit: contour task backs off"))
        if self.last_person is None or self.nobody_in_view(now):
            d.no_person = True
        else:
            # silent since the tracker was last heard: its last estimate, or a later scan showing nobody
            silent = now - max(self.last_person, -math.inf if self.last_scan is None else self.last_scan)
            if silent > c.person_predict:
                d.person_lost = True
                d.person_position = self.carried_position
                d.min_distance = self.min_distance + self.inflation(silent)
                d.faults.append(("person_lost", f"people tracker silent for {silent:.1f} s: camera pointing off, "
                                 f"fallback keeps {d.min_distance:.2f} m from where the person was carried to, "
                                 f"growing at {c.fallback_speed:g} m/s"))
        return d

    def inflation(self, silent: float) -> float:
        """How much [m] the fallback adds to the minimum distance after ``silent`` [s] without the tracker:
        ``min(fallback_speed * (silent - person_predict), max_inflation)``, 0 while the prediction lasts
        (continuous when it ends: the distance then in force, from the point the person was carried to)."""
        c = self.config
        return min(c.fallback_speed * max(silent - c.person_predict, 0.0), c.max_inflation)


def distance_bound(distance: float, o1b: np.ndarray, frame: np.ndarray | None, person: np.ndarray) -> float:
    """The bound on ``y7`` (o1b's horizontal distance to the person) that keeps both o1b and ``frame`` at
    least ``distance`` [m] from the person (horizontal positions [m] in the world; ``frame`` None: o1b only).

    With ``o`` the horizontal offset from the frame to o1b and ``u`` the unit direction from the person to
    o1b, the frame's distance at ``y7 = r`` is ``|r u - o|``; it equals ``distance`` at
    ``r = u.o + sqrt((u.o)^2 - |o|^2 + distance^2)``. A person behind the frame needs the whole offset
    more, one beside it (``u.o = 0``) none.
    """
    if frame is None:
        return distance
    o = o1b - frame
    v = o1b - person
    n = float(math.hypot(v[0], v[1]))
    if n < 1e-6:
        return distance + float(math.hypot(o[0], o[1]))
    uo = float(v @ o) / n
    r = uo + math.sqrt(max(uo * uo - float(o @ o) + distance * distance, 0.0))
    return max(distance, r)
