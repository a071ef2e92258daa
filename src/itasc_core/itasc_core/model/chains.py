"""Virtual kinematic chains: elementary motions and their analytic Jacobians.

A feature chain ``o1 -> f1 -> f2 -> o2`` (shared/TASK.md section 1, paper eq. (1))
is a product of six *elementary motions*, each a translation along or a rotation
about one axis of the frame reached so far, driven by one feature coordinate.
Uncertainty chains (paper eq. (2)) are built from the same pieces, and fixed
offsets may sit between them. Euler-angle sets are nothing but orderings of
elementary rotations (:func:`euler`): ZXY (loop a), ZXZ (loop b), XYZ (loop c).

Twist convention (see :mod:`itasc_core.model.robots`): spatial twists
``(v, omega)`` in the world frame, reference point at the world origin. For an
elementary motion about the unit axis ``a`` of a frame with world pose
``(R, p)`` the Jacobian column is ``(R a, 0)`` for a translation and
``(p x R a, R a)`` for a rotation; the axis is invariant under its own motion,
so the frame before or after the motion gives the same column. The unknown
contour of loop a uses one more kind, :class:`Arc`: a motion along the x axis
with rotation ``kappa`` per metre about z (constant curvature), whose body
twist ``(e_x, kappa e_z)`` is likewise invariant under its own motion.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

AXES = {"x": 0, "y": 1, "z": 2}


@dataclass
class Motion:
    """One elementary motion ``exp(sign * value * xi)`` driven by coordinate ``coordinate``.

    ``kind`` is ``"T"`` (translation, metres) or ``"R"`` (rotation, radians);
    ``axis`` 0, 1, 2 for x, y, z of the frame reached so far. ``sign = -1``
    moves along the negative axis (or is the inverse of a motion).
    """

    kind: str
    axis: int
    coordinate: str
    sign: float = 1.0


@dataclass
class Arc:
    """Motion along a curve of curvature ``kappa`` [1/m] in the x-y plane, coordinate = arc length [m].

    Body twist ``(e_x, kappa e_z)``: the frame moves along its x axis and turns
    about its z axis (counter-clockwise for ``kappa > 0``). ``kappa`` may be
    changed between steps (the current curvature estimate).
    """

    coordinate: str
    kappa: float = 0.0
    sign: float = 1.0


@dataclass
class Fixed:
    """A constant offset (4x4). Mutable on purpose: loop a keeps its integrated contour frame here."""

    T: np.ndarray = field(default_factory=lambda: np.eye(4))


Item = Motion | Arc | Fixed


def T(axis: str, coordinate: str, sign: float = 1.0) -> Motion:
    """Translation along ``axis`` ('x', 'y', 'z')."""
    return Motion("T", AXES[axis], coordinate, sign)


def R(axis: str, coordinate: str, sign: float = 1.0) -> Motion:
    """Rotation about ``axis`` ('x', 'y', 'z')."""
    return Motion("R", AXES[axis], coordinate, sign)


def euler(order: str, coordinates: Sequence[str]) -> list[Motion]:
    """Euler angles as elementary rotations about moving axes, e.g. ``euler("ZXY", ("theta", "phi", "psi"))``.

    The result is ``R_order[0](c0) R_order[1](c1) R_order[2](c2)``. A set named
    after fixed axes (roll-pitch-yaw style, "XYZ about the fixed axes") is the
    reversed moving-axes order.
    """
    if len(order) != 3 or len(coordinates) != 3:
        raise ValueError("an Euler set has three axes and three coordinates")
    return [R(a.lower(), c) for a, c in zip(order, coordinates, strict=True)]


def inverse(items: Sequence[Item]) -> list[Item]:
    """The items of the inverse transform: reversed order, negated motions, inverted offsets."""
    out: list[Item] = []
    for it in reversed(items):
        if isinstance(it, Fixed):
            out.append(Fixed(invert(it.T)))
        elif isinstance(it, Motion):
            out.append(Motion(it.kind, it.axis, it.coordinate, -it.sign))
        else:
            out.append(Arc(it.coordinate, it.kappa, -it.sign))
    return out


def invert(T_: np.ndarray) -> np.ndarray:
    """Inverse of a homogeneous transform."""
    out = np.eye(4)
    Rt = T_[:3, :3].T
    out[:3, :3] = Rt
    out[:3, 3] = -Rt @ T_[:3, 3]
    return out


def arc_pose(s: float, kappa: float) -> np.ndarray:
    """``exp(s (e_x, kappa e_z))``: the exact pose after arc length ``s`` on a circle of curvature ``kappa``."""
    a = kappa * s
    c, sn = math.cos(a), math.sin(a)
    if abs(a) > 1e-8:
        x, y = sn / kappa, (1.0 - c) / kappa
    else:  # series, so a straight line (kappa = 0) is exact too
        x, y = s * (1.0 - a * a / 6.0), s * a / 2.0
    out = np.eye(4)
    out[0, 0], out[0, 1], out[1, 0], out[1, 1] = c, -sn, sn, c
    out[0, 3], out[1, 3] = x, y
    return out


def motion_pose(item: Motion, value: float) -> np.ndarray:
    """4x4 pose of one elementary motion."""
    v = item.sign * value
    out = np.eye(4)
    if item.kind == "T":
        out[item.axis, 3] = v
    else:
        i, j = (item.axis + 1) % 3, (item.axis + 2) % 3
        c, s = math.cos(v), math.sin(v)
        out[i, i], out[i, j], out[j, i], out[j, j] = c, -s, s, c
    return out


def item_pose(item: Item, values: dict[str, float]) -> np.ndarray:
    """4x4 pose of one item for the named coordinate ``values``."""
    if isinstance(item, Fixed):
        return item.T
    if isinstance(item, Arc):
        return arc_pose(item.sign * values[item.coordinate], item.kappa)
    return motion_pose(item, values[item.coordinate])


def chain_pose(items: Sequence[Item], values: dict[str, float], T0: np.ndarray | None = None) -> np.ndarray:
    """Pose at the end of ``items`` starting from ``T0`` (identity by default)."""
    out = np.eye(4) if T0 is None else np.array(T0, dtype=float)
    for it in items:
        out = out @ item_pose(it, values)
    return out


class CompiledChain:
    """A chain prepared for fast repeated evaluation with its spatial Jacobian columns.

    ``index`` maps each coordinate name to a column of the output Jacobian
    (several motions may share a coordinate: their columns add). Coordinates
    not in ``index`` must not occur.
    """

    def __init__(self, items: Sequence[Item], index: dict[str, tuple[int, int]]):
        # index[name] = (which output block, column): block 0 = feature, 1 = uncertainty
        self.items = list(items)
        self._ops: list[tuple] = []
        for it in self.items:
            if isinstance(it, Fixed):
                self._ops.append(("F", it))
            else:
                if it.coordinate not in index:
                    raise KeyError(f"coordinate {it.coordinate!r} of the chain is neither a feature nor an "
                                   f"uncertainty coordinate of its loop")
                blk, col = index[it.coordinate]
                if isinstance(it, Arc):
                    self._ops.append(("A", it, blk, col))
                else:
                    self._ops.append((it.kind, it.axis, it.sign, blk, col))

    def evaluate(
        self,
        T0: np.ndarray,
        values: Sequence[np.ndarray],
        jacobians: Sequence[np.ndarray],
        sign: float = 1.0,
    ) -> np.ndarray:
        """Pose at the end of the chain from world pose ``T0``; ``sign *`` columns added into ``jacobians``.

        ``values[blk][col]`` is each motion's coordinate, ``jacobians[blk]``
        (6 x ncols) receives the columns (added, so shared coordinates sum).
        """
        Rm = T0[:3, :3].copy()
        p = T0[:3, 3].copy()
        for op in self._ops:
            code = op[0]
            if code == "F":
                Tf = op[1].T
                p = p + Rm @ Tf[:3, 3]
                Rm = Rm @ Tf[:3, :3]
                continue
            if code == "A":
                it, blk, col = op[1], op[2], op[3]
                s = it.sign * sign
                a = Rm[:, 0]
                w = it.kappa * Rm[:, 2]
                Jc = jacobians[blk]
                # column of twist (e_x, kappa e_z): v = R e_x + p x (kappa R e_z)
                Jc[0, col] += s * (a[0] + p[1] * w[2] - p[2] * w[1])
                Jc[1, col] += s * (a[1] + p[2] * w[0] - p[0] * w[2])
                Jc[2, col] += s * (a[2] + p[0] * w[1] - p[1] * w[0])
                Jc[3:, col] += s * w
                Ta = arc_pose(it.sign * values[blk][col], it.kappa)
                p = p + Rm @ Ta[:3, 3]
                Rm = Rm @ Ta[:3, :3]
                continue
            axis, msign, blk, col = op[1], op[2], op[3], op[4]
            a = Rm[:, axis]
            Jc = jacobians[blk]
            s = msign * sign
            v = msign * values[blk][col]
            if code == "T":
                Jc[:3, col] += s * a
                p = p + v * a
            else:
                Jc[0, col] += s * (p[1] * a[2] - p[2] * a[1])
                Jc[1, col] += s * (p[2] * a[0] - p[0] * a[2])
                Jc[2, col] += s * (p[0] * a[1] - p[1] * a[0])
                Jc[3:, col] += s * a
                i, j = (axis + 1) % 3, (axis + 2) % 3
                c, sn = math.cos(v), math.sin(v)
                ci, cj = Rm[:, i].copy(), Rm[:, j]
                Rm[:, i] = c * ci + sn * cj
                Rm[:, j] = c * cj - sn * ci
        out = np.eye(4)
        out[:3, :3] = Rm
        out[:3, 3] = p
        return out


def chain_jacobian(items: Sequence[Item], coordinates: Sequence[str], values: dict[str, float],
                   T0: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Pose and spatial Jacobian (6 x len(coordinates)) of a chain; the convenient, slower form.

    For a six-motion feature chain this is ``J_f`` of shared/TASK.md section 1.
    """
    index = {c: (0, i) for i, c in enumerate(coordinates)}
    cc = CompiledChain(items, index)
    J = np.zeros((6, len(coordinates)))
    x = np.array([values[c] for c in coordinates], dtype=float)
    T_end = cc.evaluate(np.eye(4) if T0 is None else np.asarray(T0, float), [x], [J])
    return T_end, J
