"""The robot's own safety rule around every control step, for any task: no motion on a stale picture of itself.

:class:`JointStateWatchdog` zeroes the commands when the latest joint state is older than
``periods`` control periods. A task's own rules (a silent sensor, a force limit, a lost person) are its
runtime's (:meth:`itasc_core.runtime.TaskRuntime.supervise`); the drives' limits are
:mod:`itasc_core.control.drive_limits`'.
"""

from __future__ import annotations

import math


class JointStateWatchdog:
    """Joint states older than ``periods`` control periods of ``control_period`` [s]: zero commands; so are
    joint states that the clock went back behind by as much (a restarted cell's clock: their age would be
    negative, and a negative age is no fresh state of the new cell)."""

    def __init__(self, control_period: float = 0.004, periods: float = 3.0) -> None:
        self.control_period = control_period
        self.periods = periods
        self.last: float | None = None

    @property
    def timeout(self) -> float:
        """The age [s] beyond which a joint state is stale."""
        return self.periods * self.control_period

    def joint_state(self, stamp: float) -> None:
        """A joint state stamped ``stamp`` [s] arrived."""
        self.last = stamp

    def fault(self, now: float) -> str | None:
        """Why the commands must be zero at ``now`` [s], or None: usable while ``|now - last| <= timeout``."""
        age = math.inf if self.last is None else now - self.last
        # 1 us of slack: a state exactly three periods old (the clock's message taken before the state's) is
        # not older than three periods, though the subtraction of two stamps may say 0.012000000000000455
        if abs(age) <= self.timeout + 1e-6:
            return None
        if self.last is None:
            return "no joint states yet"
        if age < 0.0:
            return (f"clock {-age:.3f} s behind the last joint state (the cell's clock went back): commands zero "
                    "until a joint state of the new cell")
        return (f"joint states stale ({1e3 * age:.0f} ms old, limit {1e3 * self.timeout:.0f} ms): "
                "commands zero")
