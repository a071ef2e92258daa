"""The workpiece of docs/reference_task.md: a 2.5D plate with an unknown contour.

The plate is ``thickness`` thick; its front plane is ``z = 0`` of the
``workpiece`` frame and the material lies at ``z`` in ``[-thickness, 0]``.
Its outline is a smooth closed curve in the workpiece x-y plane, followed
counter-clockwise seen from ``+z`` (material on the left of the motion), with
a curvature that varies along about 1.6 m of arc (the paper's Fig. 6b).

The outline is a star-shaped polar curve about a centre ``c``::

    r(phi) = r0 * (1 + sum_k a_k cos(k phi) + b_k sin(k phi))

rotated and shifted so that the arc-length origin ``s = 0`` sits at
``start_xy`` (default ``(0.25, 0)``) with tangent ``+y``: there ``r'(phi0) = 0``,
so the polar point lies on the ray from ``c`` along ``+x``. The curve is
evaluated analytically; only the arc-length map ``s <-> phi`` is tabulated.

This module is pure (numpy only): the scene turns :func:`plate_mesh` into a
PyBullet body, the F/T and laser sensors query :class:`Contour`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

# the arc-length table: 2**14 samples over ~1.6 m is 0.1 mm of arc a sample
_TABLE_SAMPLES = 16384


@dataclass(frozen=True)
class PolarOutline:
    """Coefficients of ``r(phi)``; ``cos[k-1]``, ``sin[k-1]`` multiply harmonic ``k``."""

    r0: float
    cos: tuple[float, ...]
    sin: tuple[float, ...]

    def radius(self, phi: np.ndarray, order: int = 0) -> np.ndarray:
        """``d^order r / d phi^order`` (order 0, 1 or 2)."""
        return self.radii(phi)[order]

    def radii(self, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``r``, ``r'`` and ``r''`` at ``phi`` in one pass."""
        phi = np.asarray(phi, dtype=float)
        k = np.arange(1, len(self.cos) + 1, dtype=float)
        a, b = np.asarray(self.cos, dtype=float), np.asarray(self.sin, dtype=float)
        kp = phi[..., None] * k
        c, s = np.cos(kp), np.sin(kp)
        r = 1.0 + c @ a + s @ b
        r1 = s @ (-k * a) + c @ (k * b)
        r2 = -(c @ (k * k * a) + s @ (k * k * b))
        return self.r0 * r, self.r0 * r1, self.r0 * r2


class Contour:
    """The true contour: an arc-length parametrised closed curve in the workpiece x-y plane.

    ``s`` is in metres and wraps modulo :attr:`length`. :meth:`curvature` is
    signed, positive where the plate is locally convex; :meth:`normal` points
    out of the material; :meth:`closest` gives a distance that is positive
    outside the plate.
    """

    def __init__(self, outline: PolarOutline, start_xy: tuple[float, float] = (0.25, 0.0)):
        self.outline = outline
        phi = np.linspace(0.0, 2.0 * np.pi, 4096, endpoint=False)
        r = outline.radius(phi)
        if np.any(r <= 0.0):
            raise ValueError("workpiece outline: r(phi) must stay positive (a star-shaped curve)")
        # s = 0 where r'(phi0) = 0 at the largest radius: the tangent there is radial-perpendicular
        self.phi0 = self._refine_stationary(float(phi[np.argmax(r)]))
        self.start_xy = np.asarray(start_xy, dtype=float)
        self.centre = self.start_xy - np.array([float(outline.radius(self.phi0)), 0.0])
        u = np.linspace(0.0, 2.0 * np.pi, _TABLE_SAMPLES + 1)
        speed = self._speed(u)
        # trapezoid on a 1e-4 m grid of a smooth curve: far below any sensor's resolution
        self._s_table = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(u))])
        self._u_table = u
        self.length = float(self._s_table[-1])
        # coarse samples (~1.6 mm apart) only seed the Newton refinement of closest()
        self._dense_u = np.linspace(0.0, 2.0 * np.pi, 1024, endpoint=False)
        self._dense_xy = self._position(self._dense_u)

    # --- construction -----------------------------------------------------------------
    @classmethod
    def from_config(cls, cfg: Mapping[str, Any]) -> Contour:
        """From the ``contour`` mapping of ``config/workpiece.yaml`` (``fourier`` or ``random``)."""
        kind = cfg.get("generator", "fourier")
        start = tuple(float(v) for v in cfg.get("start_xy", (0.25, 0.0)))
        if kind == "fourier":
            cos = tuple(float(v) for v in cfg["cos"])
            sin = tuple(float(v) for v in cfg.get("sin", [0.0] * len(cos)))
            if len(sin) != len(cos):
                raise ValueError("workpiece contour: 'cos' and 'sin' need the same number of harmonics")
            outline = PolarOutline(float(cfg["r0"]), cos, sin)
            if "perimeter" in cfg:
                outline = _scaled_to_perimeter(outline, float(cfg["perimeter"]))
            return cls(outline, start)
        if kind == "random":
            return cls.random(
                seed=int(cfg.get("seed", 0)),
                perimeter=float(cfg.get("perimeter", 1.6)),
                harmonics=int(cfg.get("harmonics", 5)),
                max_curvature=float(cfg.get("max_curvature", 12.0)),
                min_concave_radius=float(cfg.get("min_concave_radius", 0.1)),
                start_xy=start,
            )
        raise ValueError(f"workpiece contour: unknown generator {kind!r} (use 'fourier' or 'random')")

    @classmethod
    def random(
        cls,
        seed: int,
        perimeter: float = 1.6,
        harmonics: int = 5,
        max_curvature: float = 12.0,
        min_concave_radius: float = 0.1,
        start_xy: tuple[float, float] = (0.25, 0.0),
    ) -> Contour:
        """A seeded random outline whose curvature stays in ``(-1/min_concave_radius, max_curvature]``.

        Harmonic ``k`` gets an amplitude ~ 0.12 / k so the shape has a few
        lobes rather than ripples; draws that break the bounds are rejected.
        """
        rng = np.random.default_rng(seed)
        for _ in range(2000):
            k = np.arange(2, harmonics + 2)
            amp = 0.12 / (k - 1) * rng.uniform(0.2, 1.0, size=k.size)
            ang = rng.uniform(0.0, 2.0 * np.pi, size=k.size)
            cos = np.zeros(harmonics + 1)
            sin = np.zeros(harmonics + 1)
            cos[1:] = amp * np.cos(ang)
            sin[1:] = amp * np.sin(ang)
            outline = _scaled_to_perimeter(PolarOutline(0.25, tuple(cos), tuple(sin)), perimeter)
            kappa = _polar_curvature(outline, np.linspace(0.0, 2.0 * np.pi, 4096, endpoint=False))
            if kappa.max() <= max_curvature and kappa.min() > -1.0 / min_concave_radius and kappa.max() > 6.0:
                return cls(outline, start_xy)
        raise ValueError("workpiece contour: no random outline met the curvature bounds; relax them")

    # --- geometry in the polar parameter u = phi - phi0 ----------------------------------
    def _refine_stationary(self, phi: float) -> float:
        for _ in range(30):
            d1 = float(self.outline.radius(phi, 1))
            d2 = float(self.outline.radius(phi, 2))
            if abs(d2) < 1e-12:
                break
            step = d1 / d2
            phi -= step
            if abs(step) < 1e-14:
                break
        return phi

    def _position(self, u: np.ndarray) -> np.ndarray:
        u = np.asarray(u, dtype=float)
        r = self.outline.radius(self.phi0 + u)
        return self.centre + np.stack([r * np.cos(u), r * np.sin(u)], axis=-1)

    def _derivatives(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """First and second derivative of the position with respect to u."""
        u = np.asarray(u, dtype=float)
        phi = self.phi0 + u
        r, r1, r2 = self.outline.radii(phi)
        c, s = np.cos(u), np.sin(u)
        d1 = np.stack([r1 * c - r * s, r1 * s + r * c], axis=-1)
        d2 = np.stack([r2 * c - 2 * r1 * s - r * c, r2 * s + 2 * r1 * c - r * s], axis=-1)
        return d1, d2

    def _speed(self, u: np.ndarray) -> np.ndarray:
        return np.linalg.norm(self._derivatives(u)[0], axis=-1)

    def _u_of_s(self, s: np.ndarray) -> np.ndarray:
        s = np.mod(np.asarray(s, dtype=float), self.length)
        return np.interp(s, self._s_table, self._u_table)

    def _s_of_u(self, u: np.ndarray) -> np.ndarray:
        u = np.mod(np.asarray(u, dtype=float), 2.0 * np.pi)
        return np.interp(u, self._u_table, self._s_table)

    # --- public API -------------------------------------------------------------------
    def point(self, s: float | np.ndarray) -> np.ndarray:
        """Contour point(s) at arc length ``s`` [m], shape ``(..., 2)`` in the workpiece x-y plane."""
        return self._position(self._u_of_s(s))

    def tangent(self, s: float | np.ndarray) -> np.ndarray:
        """Unit tangent in the direction of increasing ``s`` (counter-clockwise)."""
        d1, _ = self._derivatives(self._u_of_s(s))
        return d1 / np.linalg.norm(d1, axis=-1, keepdims=True)

    def normal(self, s: float | np.ndarray) -> np.ndarray:
        """Unit normal pointing out of the material: the tangent turned by -90 degrees."""
        t = self.tangent(s)
        return np.stack([t[..., 1], -t[..., 0]], axis=-1)

    def curvature(self, s: float | np.ndarray) -> np.ndarray | float:
        """Signed curvature [1/m], positive where the plate is locally convex."""
        d1, d2 = self._derivatives(self._u_of_s(s))
        cross = d1[..., 0] * d2[..., 1] - d1[..., 1] * d2[..., 0]
        k = cross / np.linalg.norm(d1, axis=-1) ** 3
        return float(k) if np.ndim(k) == 0 else k

    def closest(self, p_xy: np.ndarray) -> tuple[float, float]:
        """Arc length of the contour point closest to ``p_xy`` and the signed distance to it.

        The distance is positive outside the plate and negative inside.
        Nearest dense sample, then Newton on ``|c(u) - p|^2`` (exact to
        rounding for points within the curvature radius of the contour).
        """
        p = np.asarray(p_xy, dtype=float).reshape(2)
        i = int(np.argmin(np.sum((self._dense_xy - p) ** 2, axis=1)))
        u = float(self._dense_u[i])
        px, py = float(p[0]), float(p[1])
        for _ in range(10):
            x, y, dx, dy, ddx, ddy = self._scalar(u)
            ex, ey = x - px, y - py
            h = dx * dx + dy * dy + ex * ddx + ey * ddy
            if h <= 0.0:
                break
            du = (ex * dx + ey * dy) / h
            u -= du
            if abs(du) < 1e-13:
                break
        x, y, dx, dy, _, _ = self._scalar(u)
        norm = math.hypot(dx, dy)
        # outward normal = tangent turned by -90 degrees
        dist = ((px - x) * dy - (py - y) * dx) / norm
        return float(self._s_of_u(u)) % self.length, dist

    def _scalar(self, u: float) -> tuple[float, float, float, float, float, float]:
        """Position, first and second derivative in u at one u (plain floats: the F/T hot path)."""
        phi = self.phi0 + u
        r, r1, r2 = 1.0, 0.0, 0.0
        for k, (a, b) in enumerate(zip(self.outline.cos, self.outline.sin, strict=True), start=1):
            c, s = math.cos(k * phi), math.sin(k * phi)
            r += a * c + b * s
            r1 += k * (b * c - a * s)
            r2 -= k * k * (a * c + b * s)
        r0 = self.outline.r0
        r, r1, r2 = r0 * r, r0 * r1, r0 * r2
        cu, su = math.cos(u), math.sin(u)
        return (self.centre[0] + r * cu, self.centre[1] + r * su, r1 * cu - r * su, r1 * su + r * cu,
                r2 * cu - 2 * r1 * su - r * cu, r2 * su + 2 * r1 * cu - r * su)

    def contains(self, p_xy: np.ndarray) -> bool:
        """Whether ``p_xy`` lies inside the outline (a star-shaped curve about :attr:`centre`)."""
        d = np.asarray(p_xy, dtype=float).reshape(2) - self.centre
        u = np.arctan2(d[1], d[0])
        return bool(np.hypot(d[0], d[1]) < float(self.outline.radius(self.phi0 + u)))

    def polyline(self, ds: float) -> np.ndarray:
        """Points every ``ds`` metres of arc (the last one short of closing), shape ``(N, 2)``."""
        n = max(3, int(np.ceil(self.length / ds)))
        return self.point(np.arange(n) * (self.length / n))


def _polar_curvature(outline: PolarOutline, phi: np.ndarray) -> np.ndarray:
    r, r1, r2 = outline.radii(phi)
    return (r * r + 2 * r1 * r1 - r * r2) / (r * r + r1 * r1) ** 1.5


def _scaled_to_perimeter(outline: PolarOutline, perimeter: float) -> PolarOutline:
    phi = np.linspace(0.0, 2.0 * np.pi, 8192, endpoint=False)
    r, r1 = outline.radius(phi), outline.radius(phi, 1)
    length = float(np.mean(np.sqrt(r * r + r1 * r1)) * 2.0 * np.pi)
    return PolarOutline(outline.r0 * perimeter / length, outline.cos, outline.sin)


@dataclass(frozen=True)
class Workpiece:
    """The plate: its contour, thickness [m] and display colour."""

    contour: Contour
    thickness: float = 0.03
    rgba: tuple[float, float, float, float] = (0.05, 0.25, 0.95, 1.0)
    mesh_spacing: float = 0.002

    def bounding_cylinder(self) -> dict[str, Any]:
        """The plate's bounds as a ``cell.yaml`` geometry entry in the workpiece frame: a cylinder along z
        through the front (z = 0) and back (z = -thickness) faces, about the centre of the outline's
        bounding box, with the radius of its furthest point [m]."""
        c = self.contour
        ring = c.point(np.linspace(0.0, c.length, 2048, endpoint=False))
        centre = 0.5 * (ring.min(axis=0) + ring.max(axis=0))
        radius = float(np.max(np.linalg.norm(ring - centre, axis=1)))
        return {"cylinder": {"radius": radius, "length": self.thickness},
                "xyz": [float(centre[0]), float(centre[1]), -0.5 * self.thickness]}

    @classmethod
    def from_yaml(cls, path: str | Path) -> Workpiece:
        """Read ``config/workpiece.yaml``."""
        with open(path, encoding="utf-8") as f:
            cfg = yaml.safe_load(f)
        if not isinstance(cfg, dict) or "contour" not in cfg:
            raise ValueError(f"{path}: not a workpiece description (no 'contour' key)")
        return cls.from_config(cfg)

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any]) -> Workpiece:
        thickness = float(cfg.get("thickness", 0.03))
        if not thickness > 0.0:
            raise ValueError("workpiece thickness must be positive")
        return cls(
            Contour.from_config(cfg["contour"]),
            thickness,
            tuple(float(v) for v in cfg.get("rgba", (0.05, 0.25, 0.95, 1.0))),
            float(cfg.get("mesh_spacing", 0.002)),
        )


def _face_triangulation(ring: np.ndarray, centre: np.ndarray, coarse: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """2D vertices and counter-clockwise triangles covering the outline ``ring``.

    Thin rings near the edge (full resolution), then a ring with every
    ``coarse``-th direction, then a fan about the centre. A plain fan from the
    centre would give long slivers whose screen bounding boxes cover the whole
    close-up image of camera 2, and the tiny renderer's cost grows with them.
    The outline is star-shaped about ``centre``, so the scaled rings nest.
    """
    n = len(ring)
    m = n // coarse
    d = ring - centre
    rings = [centre + lam * d for lam in (1.0, 0.97, 0.9)]
    inner = centre + 0.75 * d[::coarse]
    verts = np.vstack([*rings, inner, centre[None, :]])
    i = np.arange(n)
    j = (i + 1) % n
    tris = []
    for r in range(len(rings) - 1):
        a, b = r * n, (r + 1) * n
        tris += [np.column_stack([a + i, a + j, b + j]), np.column_stack([a + i, b + j, b + i])]
    f, cbase = (len(rings) - 1) * n, len(rings) * n
    k = np.arange(m)
    k1 = (k + 1) % m
    tris.append(np.column_stack([f + i, f + j, cbase + i // coarse]))
    tris.append(np.column_stack([cbase + k, f + ((k + 1) * coarse) % n, cbase + k1]))
    tris.append(np.column_stack([np.full(m, cbase + m), cbase + k, cbase + k1]))
    return verts, np.vstack(tris)


def plate_mesh(workpiece: Workpiece, coarse: int = 8) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Triangle mesh of the plate in the workpiece frame: ``(vertices, normals, indices)``.

    Front face (z = 0, normal +z) and back face from :func:`_face_triangulation`,
    and the side wall as quads. Each face has its own vertices so the renderer
    shades it flat; triangles wind counter-clockwise seen from outside.
    """
    c = workpiece.contour
    n = coarse * int(np.ceil(c.length / workpiece.mesh_spacing / coarse))
    ring = c.point(np.arange(n) * (c.length / n))
    z0, z1 = 0.0, -workpiece.thickness
    verts: list[np.ndarray] = []
    norms: list[np.ndarray] = []
    idx: list[np.ndarray] = []

    def face(v: np.ndarray, nrm: np.ndarray, tri: np.ndarray) -> None:
        base = sum(len(x) for x in verts)
        verts.append(v)
        norms.append(nrm)
        idx.append(tri + base)

    i = np.arange(n)
    j = (i + 1) % n
    v2, t2 = _face_triangulation(ring, c.centre, coarse)
    for z, sign in ((z0, 1.0), (z1, -1.0)):
        v = np.column_stack([v2, np.full(len(v2), z)])
        face(v, np.tile([0.0, 0.0, sign], (len(v2), 1)), t2 if sign > 0 else t2[:, ::-1])
    # side wall: 4 vertices per segment, outward normal of the segment
    a, b = ring, ring[j]
    seg = b - a
    out = np.column_stack([seg[:, 1], -seg[:, 0]])
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    v = np.empty((4 * n, 3))
    v[0::4] = np.column_stack([a, np.full(n, z0)])
    v[1::4] = np.column_stack([a, np.full(n, z1)])
    v[2::4] = np.column_stack([b, np.full(n, z1)])
    v[3::4] = np.column_stack([b, np.full(n, z0)])
    nrm = np.repeat(np.column_stack([out, np.zeros(n)]), 4, axis=0)
    q = 4 * i
    tri = np.vstack([np.column_stack([q, q + 1, q + 2]), np.column_stack([q, q + 2, q + 3])])
    face(v, nrm, tri)
    return np.vstack(verts), np.vstack(norms), np.vstack(idx).reshape(-1)
