"""The laser distance sensor on robot 2 (docs/reference_task.md, loop d, measurement z6).

The beam leaves the ``laser_distance`` frame along its +z, parallel to the
probe axis. :class:`LaserDistance` casts it as a PyBullet ray through the
scene, so whatever the beam meets first (normally the plate's front face, but
also a robot link or a person) returns the distance; no hit within
``[range_min, range_max]`` gives ``+inf``, as the contract says.
:func:`range_to_front_plane` is the same measurement computed from the plate's
geometry alone, for checking the ray cast and for ground truth.
"""

from __future__ import annotations

import numpy as np
import pybullet as p

from itasc_sim_bridge.workpiece import Contour


def range_to_front_plane(
    T_wp_laser: np.ndarray, contour: Contour, range_min: float, range_max: float
) -> float:
    """Distance along the beam to the true front plane (``z = 0`` of ``workpiece``), or ``inf``.

    ``inf`` when the beam does not point at the plane, misses the plate's
    outline or the distance is outside ``[range_min, range_max]``.
    """
    o = T_wp_laser[:3, 3]
    d = T_wp_laser[:3, 2]
    if d[2] >= -1e-9 or o[2] <= 0.0:
        return float("inf")
    t = -o[2] / d[2]
    if not range_min <= t <= range_max:
        return float("inf")
    hit = o + t * d
    return float(t) if contour.contains(hit[:2]) else float("inf")


class LaserDistance:
    """A single-beam distance sensor cast into the PyBullet scene ``client``."""

    def __init__(
        self,
        client: int,
        range_min: float = 0.03,
        range_max: float = 0.6,
        noise_std: float = 0.0,
        seed: int = 0,
        field_of_view: float = 0.002,
    ):
        if not 0.0 <= range_min < range_max:
            raise ValueError("laser distance: need 0 <= range_min < range_max")
        self.client = client
        self.range_min = float(range_min)
        self.range_max = float(range_max)
        self.noise_std = float(noise_std)
        self.field_of_view = float(field_of_view)
        self._rng = np.random.default_rng(seed)
        self.last_hit_body = -1

    def measure(self, T_world_laser: np.ndarray) -> float:
        """Range [m] along +z of ``T_world_laser`` (``inf``: no return), with noise."""
        o = T_world_laser[:3, 3]
        d = T_world_laser[:3, 2]
        # start at range_min: the ray begins outside the sensor's own housing
        start = o + self.range_min * d
        end = o + self.range_max * d
        hit = p.rayTest(start.tolist(), end.tolist(), physicsClientId=self.client)[0]
        self.last_hit_body = hit[0]
        if hit[0] < 0:
            return float("inf")
        r = self.range_min + hit[2] * (self.range_max - self.range_min)
        if self.noise_std > 0.0:
            r += float(self._rng.normal(0.0, self.noise_std))
        return float(min(max(r, self.range_min), self.range_max))
