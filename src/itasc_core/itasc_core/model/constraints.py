"""Outputs and constraints (docs/method.md, eqs. (7), (13), (18)-(21)).

An :class:`Output` is a feature coordinate of a loop or a joint, scaled and
offset: ``y = gain * coordinate + offset`` (so ``y = C_q q + C_f chi_f + c``).
A :class:`Constraint` puts a desired value on an output:

* ``"eq"``:  ``y = y_d``; velocity reference ``ydot_d + K_p (y_d - y_hat)`` (eq. (21)).
* ``"ge"`` / ``"le"``: ``y >= y_d`` / ``y <= y_d``; the same reference is a
  bound on ``ydot`` (``ydot >= ydot_d + K_p (y_d - y_hat)``), so the constraint
  only acts when the output would cross its limit (the solver's active set).
* ``"vel"``: velocity only (``y2 = s`` of loop a): ``ydot = ydot_d``, no feedback.

``desired`` is a constant or a trajectory ``t -> (y_d, ydot_d)``. ``gain``
(``K_p``, 1/s), ``weight`` (``W_y`` diagonal; 0 switches the constraint off)
and ``level`` (0 = primary, 1 = secondary, ...) may be changed between
control steps; ``max_feedback`` optionally bounds the feedback term.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

KINDS = ("eq", "ge", "le", "vel")


@dataclass
class Output:
    """``y = gain * coordinate + offset``; ``loop = None`` means ``coordinate`` is a joint name."""

    name: str
    loop: str | None
    coordinate: str
    gain: float = 1.0
    offset: float = 0.0
    unit: str = ""


Trajectory = Callable[[float], tuple[float, float]]


@dataclass
class Constraint:
    """A constraint on one output. See the module docstring for the kinds."""

    name: str
    output: str
    kind: str = "eq"
    desired: float | Trajectory = 0.0
    gain: float = 1.0
    weight: float = 1.0
    level: int = 0
    #: bound on the feedback term ``|K_p (y_d - y_hat)|`` [unit/s]; None: unbounded. A large
    #: initial error (a person far off the optical axis) then gives a bounded rate, not a jump.
    max_feedback: float | None = None
    #: bound on the whole rate an equality (or velocity-only) row asks for, ``ydot_d`` + feedback
    #: ``- B chidot_u`` [unit/s]; None: unbounded; ignored on inequalities (their bound is a safety bound).
    #: Camera pointing uses it: the camera lags a person walking past close by instead of panning the
    #: robot faster than the rest of the task can follow.
    max_rate: float | None = None
    #: inequalities only: the deceleration [unit/s^2] the robots can hold the output's approach to its
    #: bound with. The bound is then approached no faster than ``sqrt(2 a (y_hat - y_d))`` besides
    #: ``K_p (y_hat - y_d)``, so keeping it never needs more than ``a`` (a velocity damper); None: the
    #: linear feedback alone, which asks for ``K_p`` times the approach speed at once where it binds.
    deceleration: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"constraint {self.name}: kind must be one of {KINDS}, got {self.kind!r}")
        if self.weight < 0.0 or self.gain < 0.0:
            raise ValueError(f"constraint {self.name}: weight and gain must be >= 0")
        if self.deceleration is not None and not (self.deceleration > 0.0 and self.kind in ("ge", "le")):
            raise ValueError(f"constraint {self.name}: deceleration must be > 0 and on an inequality, got "
                             f"{self.deceleration} on a {self.kind!r} constraint")

    def reference(self, t: float) -> tuple[float, float]:
        """``(y_d, ydot_d)`` at time ``t``. For ``"vel"`` a constant ``desired`` is the velocity."""
        if callable(self.desired):
            y_d, yd_d = self.desired(t)
            return float(y_d), float(yd_d)
        if self.kind == "vel":
            return 0.0, float(self.desired)
        return float(self.desired), 0.0

    def velocity_reference(self, t: float, y_hat: float) -> float:
        """``ydot_d + K_p (y_d - y_hat)`` (eq. (21)); only ``ydot_d`` for a velocity-only constraint."""
        y_d, yd_d = self.reference(t)
        if self.kind == "vel":
            return yd_d
        fb = self.gain * (y_d - y_hat)
        if self.max_feedback is not None:
            fb = min(max(fb, -self.max_feedback), self.max_feedback)
        if self.deceleration is not None:
            sign = 1.0 if self.kind == "ge" else -1.0
            fb = float(damped_feedback(fb, sign * (y_hat - y_d), self.deceleration, sign))
        return yd_d + fb


def damped_feedback(fb, gap, deceleration, sign):
    """An inequality's feedback with the approach to its bound limited to ``sqrt(2 a gap)``.

    ``sign`` is +1 for ``>=``, -1 for ``<=``; ``gap = sign (y - y_d)`` is the distance to the bound on the
    side the inequality allows (<= 0 when violated, where the linear feedback pushes back alone). Works on
    floats and arrays alike.
    """
    limit = np.sqrt(2.0 * deceleration * np.maximum(gap, 0.0))
    return sign * np.maximum(sign * fb, -limit)
