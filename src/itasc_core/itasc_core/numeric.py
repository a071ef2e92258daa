"""Small array checks shared by the core's hot paths (solver, task model, EKF)."""

from __future__ import annotations

import numpy as np


def is_float_vector(a: object) -> bool:
    """A 1-D float64 ``ndarray``: used as it is, without ``asarray`` and ``reshape`` (each costs ~0.5 us
    in a control step that calls them dozens of times)."""
    return type(a) is np.ndarray and a.dtype.char == "d" and a.ndim == 1
