"""Virtual kinematic chains: elementary motions and their analytic Jacobians.

A feature chain ``o1 -> f1 -> f2 -> o2`` (docs/method.md, eq. (1))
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
    """A constant offset (4x4).

    ``mutable=True`` marks an offset whose value may change between steps
    (loop a keeps its integrated contour frame in one): it is read at every
    evaluation. Immutable ones are folded into the compiled chain.
    """

    T: np.ndarray = field(default_factory=lambda: np.eye(4))
    mutable: bool = False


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
            if it.mutable:
                raise ValueError("a mutable offset cannot be inverted once for all: invert the chain around it")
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


def arc_planar(s: float, kappa: float) -> tuple[float, float, float, float]:
    """``(x, y, cos, sin)`` of :func:`arc_pose`: the planar pose after arc length ``s`` (scalars, no array)."""
    a = kappa * s
    c, sn = math.cos(a), math.sin(a)
    if abs(a) > 1e-8:
        return sn / kappa, (1.0 - c) / kappa, c, sn
    # series, so a straight line (kappa = 0) is exact too
    return s * (1.0 - a * a / 6.0), s * a / 2.0, c, sn


def arc_pose(s: float, kappa: float) -> np.ndarray:
    """``exp(s (e_x, kappa e_z))``: the exact pose after arc length ``s`` on a circle of curvature ``kappa``."""
    x, y, c, sn = arc_planar(s, kappa)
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


def _cancel_inverse_pairs(items: Sequence[Item]) -> list[Item]:
    """Drop a motion immediately followed by its own inverse (e.g. o1c = o1a's plane uncertainty
    entering and leaving loop c): exact, since the pose is unchanged and the two Jacobian columns,
    taken about the same axis of the same frame with opposite signs, cancel."""
    out: list[Item] = []
    for it in items:
        if (out and isinstance(it, Motion) and isinstance(out[-1], Motion) and out[-1].kind == it.kind
                and out[-1].axis == it.axis and out[-1].coordinate == it.coordinate
                and out[-1].sign == -it.sign):
            out.pop()
        else:
            out.append(it)
    return out


def _merge_fixed(items: Sequence[Item]) -> list[Item]:
    """Consecutive constant offsets as one product; identity offsets dropped (exact)."""
    out: list[Item] = []
    for it in items:
        if isinstance(it, Fixed) and not it.mutable:
            if np.allclose(it.T, np.eye(4), rtol=0.0, atol=1e-15):
                continue
            if out and isinstance(out[-1], Fixed) and not out[-1].mutable:
                out[-1] = Fixed(out[-1].T @ it.T)
                continue
        out.append(it)
    return out


class CompiledChain:
    """A chain prepared for fast repeated evaluation with its spatial Jacobian columns.

    ``index`` maps each coordinate name to ``(block, column)`` of the output
    Jacobians (block 0 = feature, 1 = uncertainty; several motions may share a
    coordinate: their columns add). Coordinates not in ``index`` must not
    occur. The evaluation runs on Python floats: for 3-vectors that is several
    times faster than numpy's per-call overhead.
    """

    def __init__(self, items: Sequence[Item], index: dict[str, tuple[int, int]]):
        self.items = list(items)
        self._ops: list[tuple] = []
        for it in _merge_fixed(_cancel_inverse_pairs(self.items)):
            if isinstance(it, Fixed):
                self._ops.append(("F", it))
                continue
            if it.coordinate not in index:
                raise KeyError(f"coordinate {it.coordinate!r} of the chain is neither a feature nor an "
                               f"uncertainty coordinate of its loop")
            blk, col = index[it.coordinate]
            if isinstance(it, Arc):
                self._ops.append(("A", it, blk, col))
            else:
                self._ops.append((it.kind, it.axis, it.sign, blk, col))
        self._cols = sorted({(op[-2], op[-1]) for op in self._ops if op[0] != "F"})

        self._fn = _generate(self._ops)
        self._fixed = [op[1] for op in self._ops if op[0] == "F" and op[1].mutable]
        self._arcs = [op[1] for op in self._ops if op[0] == "A"]
        self._idx = [np.array([k[1] for k in self._cols if k[0] == blk], dtype=int) for blk in (0, 1)]

    def evaluate(
        self,
        T0: np.ndarray,
        values: Sequence[np.ndarray],
        jacobians: Sequence[np.ndarray],
        sign: float = 1.0,
    ) -> np.ndarray:
        """Pose at the end of the chain from world pose ``T0``; ``sign *`` columns added into ``jacobians``.

        ``values[blk][col]`` is each motion's coordinate; ``jacobians[blk]``
        (6 x ncols) receives the columns (added, so shared coordinates sum).
        """
        vu = values[1].tolist() if len(values) > 1 else []
        pose, cols0, cols1 = self._fn(T0.tolist(), values[0].tolist(), vu, self._fixed, self._arcs, sign)
        if cols0:
            jacobians[0][:, self._idx[0]] += np.array(cols0).T
        if cols1:
            jacobians[1][:, self._idx[1]] += np.array(cols1).T
        return np.array(pose)


def _generate(ops: list[tuple]):
    """Straight-line Python for one chain (its frames' columns as locals): no per-motion dispatch.

    Locals: ``a*``, ``b*``, ``d*`` the x, y, z columns of the rotation, ``p*`` the position;
    ``j<blk>_<col>_<k>`` the Jacobian columns being accumulated.
    """
    L = ["def chain(T0, vf, vu, fixed, arcs, sg):",
         "    (a0, b0, d0, px), (a1, b1, d1, py), (a2, b2, d2, pz), _ = T0"]
    cols = {"x": ("a0", "a1", "a2"), "y": ("b0", "b1", "b2"), "z": ("d0", "d1", "d2")}
    names = ["x", "y", "z"]
    seen: set[tuple[int, int]] = set()
    nf = na = 0

    def acc(key, exprs):
        blk, col = key
        for k, e in enumerate(exprs):
            var = f"j{blk}_{col}_{k}"
            L.append(f"    {var} {'+=' if key in seen else '='} {e}")
        seen.add(key)

    for op in ops:
        code = op[0]
        if code == "F":
            if op[1].mutable:
                L.append(f"    (f00, f01, f02, tx), (f10, f11, f12, ty), (f20, f21, f22, tz), _ = "
                         f"fixed[{nf}].T.tolist()")
                nf += 1
            else:  # a constant: its numbers go into the code
                L.append(f"    (f00, f01, f02, tx), (f10, f11, f12, ty), (f20, f21, f22, tz), _ = "
                         f"{op[1].T.tolist()!r}")
            L += ["    px, py, pz = (px + a0 * tx + b0 * ty + d0 * tz, py + a1 * tx + b1 * ty + d1 * tz,",
                  "                  pz + a2 * tx + b2 * ty + d2 * tz)",
                  "    a0, a1, a2, b0, b1, b2, d0, d1, d2 = (",
                  "        a0 * f00 + b0 * f10 + d0 * f20, a1 * f00 + b1 * f10 + d1 * f20,",
                  "        a2 * f00 + b2 * f10 + d2 * f20, a0 * f01 + b0 * f11 + d0 * f21,",
                  "        a1 * f01 + b1 * f11 + d1 * f21, a2 * f01 + b2 * f11 + d2 * f21,",
                  "        a0 * f02 + b0 * f12 + d0 * f22, a1 * f02 + b1 * f12 + d1 * f22,",
                  "        a2 * f02 + b2 * f12 + d2 * f22)"]
            continue
        if code == "A":
            it, blk, col = op[1], op[2], op[3]
            v = "vf" if blk == 0 else "vu"
            L += [f"    kap = arcs[{na}].kappa", f"    s = {it.sign!r} * sg", f"    sl = {it.sign!r} * {v}[{col}]",
                  "    wx, wy, wz = kap * d0, kap * d1, kap * d2"]
            na += 1
            acc((blk, col), ["s * (a0 + py * wz - pz * wy)", "s * (a1 + pz * wx - px * wz)",
                             "s * (a2 + px * wy - py * wx)", "s * wx", "s * wy", "s * wz"])
            L += ["    ang = kap * sl", "    ca, sa = cos(ang), sin(ang)",
                  "    if abs(ang) > 1e-8:", "        dx, dy = sa / kap, (1.0 - ca) / kap", "    else:",
                  "        dx, dy = sl * (1.0 - ang * ang / 6.0), sl * ang / 2.0",
                  "    px, py, pz = px + a0 * dx + b0 * dy, py + a1 * dx + b1 * dy, pz + a2 * dx + b2 * dy",
                  "    a0, a1, a2, b0, b1, b2 = (ca * a0 + sa * b0, ca * a1 + sa * b1, ca * a2 + sa * b2,",
                  "                              ca * b0 - sa * a0, ca * b1 - sa * a1, ca * b2 - sa * a2)"]
            continue
        axis, msign, blk, col = op[1], op[2], op[3], op[4]
        v = "vf" if blk == 0 else "vu"
        ax, ay, az = cols[names[axis]]
        L += [f"    s = {msign!r} * sg", f"    v = {msign!r} * {v}[{col}]"]
        if code == "T":
            acc((blk, col), [f"s * {ax}", f"s * {ay}", f"s * {az}", "0.0", "0.0", "0.0"])
            L.append(f"    px, py, pz = px + v * {ax}, py + v * {ay}, pz + v * {az}")
        else:
            acc((blk, col), [f"s * (py * {az} - pz * {ay})", f"s * (pz * {ax} - px * {az})",
                             f"s * (px * {ay} - py * {ax})", f"s * {ax}", f"s * {ay}", f"s * {az}"])
            i0, i1, i2 = cols[names[(axis + 1) % 3]]
            k0, k1, k2 = cols[names[(axis + 2) % 3]]
            L += ["    cv, sv = cos(v), sin(v)",
                  f"    {i0}, {i1}, {i2}, {k0}, {k1}, {k2} = (cv * {i0} + sv * {k0}, cv * {i1} + sv * {k1}, "
                  f"cv * {i2} + sv * {k2}, cv * {k0} - sv * {i0}, cv * {k1} - sv * {i1}, cv * {k2} - sv * {i2})"]
    out = []
    for blk in (0, 1):
        keys = sorted(k for k in seen if k[0] == blk)
        out.append("[" + ", ".join("[" + ", ".join(f"j{b}_{c}_{k}" for k in range(6)) + "]" for b, c in keys) + "]")
    L.append("    pose = [[a0, b0, d0, px], [a1, b1, d1, py], [a2, b2, d2, pz], [0.0, 0.0, 0.0, 1.0]]")
    L.append(f"    return pose, {out[0]}, {out[1]}")
    namespace = {"cos": math.cos, "sin": math.sin}
    exec(compile("\n".join(L), "<itasc chain>", "exec"), namespace)  # noqa: S102 - code generated above
    return namespace["chain"]


def chain_jacobian(items: Sequence[Item], coordinates: Sequence[str], values: dict[str, float],
                   T0: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Pose and spatial Jacobian (6 x len(coordinates)) of a chain; the convenient, slower form.

    For a six-motion feature chain this is ``J_f`` of docs/method.md.
    """
    index = {c: (0, i) for i, c in enumerate(coordinates)}
    cc = CompiledChain(items, index)
    J = np.zeros((6, len(coordinates)))
    x = np.array([values[c] for c in coordinates], dtype=float)
    T_end = cc.evaluate(np.eye(4) if T0 is None else np.asarray(T0, float), [x], [J])
    return T_end, J
