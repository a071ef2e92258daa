"""Control block of iTASC: the prioritised, weighted, damped least-squares solver (eqs. (20)-(22)).

docs/solver.md says which module holds which part of it.
"""

from itasc_core.control.levels import Level, SolveResult
from itasc_core.control.solver import PrioritySolver

__all__ = ["Level", "PrioritySolver", "SolveResult"]
