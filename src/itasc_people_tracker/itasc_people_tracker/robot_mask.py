"""Scan points on the robots: distance to the links' collision geometry at their current pose (no ROS).

A moving arm is foreground that the background model never absorbs, and a
link that comes down to the scanner's height looks like a leg. The robots'
geometry is known, though: the URDF's ``<collision>`` primitives (box,
cylinder, sphere) placed by forward kinematics (Pinocchio, through
:class:`itasc_core.model.robots.RobotScene`) at the current joint positions.
A scan point ``p`` (world, at the scan plane's height ``z``) lies on a robot when

.. math::

    \\min_s d_s(T_{world,s}^{-1} p) \\le \\text{margin},

with ``d_s`` the distance from a point to the surface of shape ``s`` in its own
frame (negative inside): for a box of half extents ``h``,
``d = |max(|q| - h, 0)| + min(max_i(|q_i| - h_i), 0)``, for a cylinder along
``z`` the same in the two coordinates ``(sqrt(q_x^2 + q_y^2) - R, |q_z| - L/2)``,
for a sphere ``|q| - R``. Only the robots are masked, with a margin of a few
centimetres, so a person standing next to a robot is still seen.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Shape:
    """One collision primitive: ``kind`` "box" (``size`` = half extents, 3), "cylinder"
    (radius, half length; axis z) or "sphere" (radius), at ``T_link_shape`` in ``link`` [m]."""

    link: str
    kind: str
    size: np.ndarray
    T_link_shape: np.ndarray


def _rpy_matrix(rpy: Sequence[float]) -> np.ndarray:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def _numbers(text: str | None, n: int) -> list[float]:
    vals = [float(v) for v in (text or "").split()]
    return vals if len(vals) == n else [0.0] * n


def collision_shapes(urdf: str) -> tuple[list[Shape], list[str]]:
    """The URDF's collision primitives, and the links whose collision geometry is not one (meshes).

    urdf: the URDF text. Returns ``(shapes, unsupported_links)``.
    """
    root = ET.fromstring(urdf)
    shapes: list[Shape] = []
    unsupported: list[str] = []
    for link in root.iter("link"):
        name = link.get("name", "")
        for col in link.findall("collision"):
            T = np.eye(4)
            origin = col.find("origin")
            if origin is not None:
                T[:3, :3] = _rpy_matrix(_numbers(origin.get("rpy"), 3))
                T[:3, 3] = _numbers(origin.get("xyz"), 3)
            geom = col.find("geometry")
            prim = None if geom is None or len(geom) == 0 else geom[0]
            if prim is not None and prim.tag == "box":
                shapes.append(Shape(name, "box", 0.5 * np.array(_numbers(prim.get("size"), 3)), T))
            elif prim is not None and prim.tag == "cylinder":
                size = np.array([float(prim.get("radius", 0.0)), 0.5 * float(prim.get("length", 0.0))])
                shapes.append(Shape(name, "cylinder", size, T))
            elif prim is not None and prim.tag == "sphere":
                shapes.append(Shape(name, "sphere", np.array([float(prim.get("radius", 0.0))]), T))
            elif name not in unsupported:
                unsupported.append(name)
    return shapes, unsupported


def bounding_radius(shape: Shape) -> float:
    """Radius [m] of the smallest sphere about the shape's origin that holds the shape."""
    if shape.kind == "cylinder":
        return float(np.hypot(shape.size[0], shape.size[1]))
    return float(np.linalg.norm(shape.size))


def surface_distance(q: np.ndarray, shape: Shape) -> np.ndarray:
    """Distance [m] from points ``q`` (N x 3, in the shape's frame) to its surface; negative inside."""
    if shape.kind == "sphere":
        return np.linalg.norm(q, axis=1) - shape.size[0]
    if shape.kind == "cylinder":
        e = np.stack([np.hypot(q[:, 0], q[:, 1]) - shape.size[0], np.abs(q[:, 2]) - shape.size[1]], axis=1)
    else:
        e = np.abs(q) - shape.size[None, :]
    return np.linalg.norm(np.maximum(e, 0.0), axis=1) + np.minimum(e.max(axis=1), 0.0)


class RobotMask:
    """Which scan points lie on the robots of a URDF at their current joint positions.

    urdf: the URDF text (e.g. the cell's, as ``/robot_description`` carries it).
    margin: points this close to a link's surface [m] are on the robot (range noise, the
        joint states' latency while an arm moves, the model's calibration error).
    Until :meth:`set_joint_positions` first matches a joint, only the links that no joint
    moves (the robots' bases) are known and masked.
    """

    def __init__(self, urdf: str, margin: float = 0.1):
        from itasc_core.model.robots import RobotScene

        if not (np.isfinite(margin) and margin >= 0.0):
            raise ValueError(f"margin must be a finite distance >= 0 m, got {margin}")
        self.margin = float(margin)
        self.scene = RobotScene(urdf)
        self.shapes, self.unsupported = collision_shapes(urdf)
        model = self.scene.model
        self._index = {n: i for i, n in enumerate(self.scene.joint_names)}
        # shapes on links the model knows, and which of them no joint moves (parent joint: the universe)
        self._shape_ok = np.array([model.existFrame(s.link) for s in self.shapes], dtype=bool)
        self._fixed = np.array([
            bool(ok) and model.frames[model.getFrameId(s.link)].parentJoint == 0
            for s, ok in zip(self.shapes, self._shape_ok, strict=True)
        ], dtype=bool)
        self._radius = np.array([bounding_radius(s) for s in self.shapes])
        self.known = False
        self._q = self.scene.q.copy()  # the latest joint positions; the kinematics runs when a scan needs them
        self._poses: np.ndarray | None = None  # (S, 4, 4) T_world_shape at the current joints

    @property
    def joint_names(self) -> list[str]:
        return list(self.scene.joint_names)

    def set_joint_positions(self, names: Sequence[str], positions: Sequence[float]) -> int:
        """Set the joints given by name [rad or m]; unknown names are skipped. Returns how many matched."""
        q = self._q.copy()
        matched = 0
        for n, v in zip(names, positions, strict=False):
            i = self._index.get(n)
            if i is not None and np.isfinite(v):
                q[i] = float(v)
                matched += 1
        if matched:
            self._q = q
            self.known = True
            self._poses = None
        return matched

    def _shape_poses(self) -> np.ndarray:
        if self._poses is None:
            self.scene.update(self._q)
            poses = np.tile(np.eye(4), (len(self.shapes), 1, 1))
            for k, s in enumerate(self.shapes):
                if self._shape_ok[k]:
                    poses[k] = self.scene.pose(s.link) @ s.T_link_shape
            self._poses = poses
        return self._poses

    def distance(self, points_xy: np.ndarray, z: float, within: float = np.inf) -> np.ndarray:
        """Distance [m] from world points ``(x, y, z)`` (``points_xy`` N x 2, ``z`` the scan plane's
        height) to the nearest known link surface; ``inf`` where no link is known.

        within: distances up to this [m] are exact; a link whose bounding sphere is farther than that
            from the scan plane is skipped, so larger distances may come out as ``inf``.
        """
        pts = np.asarray(points_xy, dtype=float).reshape(-1, 2)
        out = np.full(len(pts), np.inf)
        if len(pts) == 0 or not self.shapes:
            return out
        P = np.column_stack([pts, np.full(len(pts), float(z))])
        poses = self._shape_poses()
        use = self._shape_ok & (self._fixed | self.known) & (np.abs(poses[:, 2, 3] - z) <= self._radius + within)
        for k in np.flatnonzero(use):
            T = poses[k]
            q = (P - T[:3, 3]) @ T[:3, :3]  # R^T (p - t) for every point
            out = np.minimum(out, surface_distance(q, self.shapes[k]))
        return out

    def covers(self, points_xy: np.ndarray, z: float) -> np.ndarray:
        """Boolean mask of the points within ``margin`` of a robot link (see :meth:`distance`)."""
        return self.distance(points_xy, z, within=self.margin) <= self.margin
