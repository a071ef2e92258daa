"""Model update and estimation block of iTASC: the EKF on the uncertainty coordinates
(ekf.py) and the task's measurement equations (measurements.py)."""

from itasc_core.estimation.ekf import UncertaintyEKF

__all__ = ["UncertaintyEKF"]
