"""Constant-velocity motion model of a walking person, state ``x = [p_x, p_y, v_x, v_y]`` in world [m, m/s].

.. math::

    x_{k+1} = F(\\Delta t)\\, x_k + w_k, \\quad
    F = \\begin{bmatrix} I & \\Delta t I \\\\ 0 & I \\end{bmatrix}, \\quad
    Q = q \\begin{bmatrix} \\Delta t^3/3\\, I & \\Delta t^2/2\\, I \\\\
                          \\Delta t^2/2\\, I & \\Delta t\\, I \\end{bmatrix}

(continuous white-noise acceleration of spectral density ``q`` [m^2/s^3]);
measurements are positions, ``z = H x + v``, ``H = [I 0]``, ``v ~ N(0, R)``.
"""

from __future__ import annotations

import numpy as np

H = np.hstack([np.eye(2), np.zeros((2, 2))])


def transition(dt: float) -> np.ndarray:
    F = np.eye(4)
    F[0, 2] = F[1, 3] = dt
    return F


def process_noise(dt: float, q: float) -> np.ndarray:
    Q = np.zeros((4, 4))
    Q[:2, :2] = np.eye(2) * dt**3 / 3.0
    Q[:2, 2:] = Q[2:, :2] = np.eye(2) * dt**2 / 2.0
    Q[2:, 2:] = np.eye(2) * dt
    return q * Q


def gaussian_likelihood(innovations: np.ndarray, S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """N(nu; 0, S) and the squared Mahalanobis distance for innovations (..., 2) and one 2x2 S."""
    Si = np.linalg.inv(S)
    d2 = np.einsum("...i,ij,...j->...", innovations, Si, innovations)
    return np.exp(-0.5 * d2) / (2.0 * np.pi * np.sqrt(np.linalg.det(S))), d2
