"""Control block of iTASC: the prioritised, weighted, damped least-squares solver (eqs. (20)-(22))."""

from itasc_core.control.solver import Level, PrioritySolver, SolveResult

__all__ = ["Level", "PrioritySolver", "SolveResult"]
