"""The static room around the robot cell: floor, walls, furniture and posts.

docs/reference_task.md (the cell) puts a fixed laser scanner in front of the cell; what
it sees besides the people (walls, a table's legs, a cabinet, posts) is the
background the people tracker has to learn (docs/reference_task.md, people
tracker step 1). The geometry lives in ``config/environment.yaml``; this module
only turns it into static PyBullet bodies.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pybullet as p
import yaml


def find_environment_config() -> Path:
    """``config/environment.yaml`` of the project (same lookup as ``cell.yaml``)."""
    from itasc_core.description.cell import find_config_dir

    return find_config_dir() / "environment.yaml"


def load_environment_config(path: str | Path | None = None) -> dict[str, Any]:
    """Read an environment description (default: the project's) into a dict."""
    path = Path(path) if path is not None else find_environment_config()
    with open(path, encoding="utf-8") as f:
        cfg = yaml.safe_load(f)
    if not isinstance(cfg, dict):
        raise ValueError(f"{path}: not an environment description (expected a mapping at top level)")
    return cfg


def _vec(spec: Mapping[str, Any], key: str, n: int, where: str) -> np.ndarray:
    try:
        v = np.asarray(spec[key], dtype=float)
    except KeyError:
        raise ValueError(f"{where}: missing '{key}'") from None
    except (TypeError, ValueError):
        raise ValueError(f"{where}: '{key}' must be {n} numbers") from None
    if v.shape != (n,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{where}: '{key}' must be {n} finite numbers, got {spec[key]!r}")
    return v


def _rgba(spec: Mapping[str, Any], default: Sequence[float]) -> list[float]:
    rgba = spec.get("rgba", default)
    if len(rgba) != 4:
        raise ValueError(f"rgba must have 4 values, got {rgba!r}")
    return [float(c) for c in rgba]


def _face_visual(
    client: int, size: Sequence[float], normal: Sequence[float], rgba: Sequence[float], tile: float = 1.0
) -> int:
    """The one face of a box of ``size`` whose outward normal is ``normal``, as a double-sided mesh.

    The tiny renderer's cost grows with the screen-space bounding box of every
    triangle, and a triangle that crosses the near plane (the floor under the
    camera) spans the whole image: measured, the floor seen from 1 m above it
    costs 17 ms per 320x240 frame as a box and 6 ms as one face in 1 m tiles.
    """
    half = 0.5 * np.asarray(size, dtype=float)
    n = np.asarray(normal, dtype=float)
    axis = int(np.argmax(np.abs(n)))
    a, b = [k for k in range(3) if k != axis]
    edges_a = np.linspace(-half[a], half[a], max(1, int(np.ceil(2 * half[a] / tile))) + 1)
    edges_b = np.linspace(-half[b], half[b], max(1, int(np.ceil(2 * half[b] / tile))) + 1)
    vertices: list[list[float]] = []
    normals: list[list[float]] = []
    indices: list[int] = []
    # front (+n) then back (-n) side, each with its own vertices so that its shading faces the viewer
    for side in (1.0, -1.0):
        for a0, a1 in zip(edges_a[:-1], edges_a[1:], strict=True):
            for b0, b1 in zip(edges_b[:-1], edges_b[1:], strict=True):
                k = len(vertices)
                for va, vb in ((a0, b0), (a1, b0), (a1, b1), (a0, b1)):
                    v = np.zeros(3)
                    v[axis] = np.sign(n[axis]) * half[axis]
                    v[a], v[b] = va, vb
                    vertices.append(v.tolist())
                    normals.append((side * n).tolist())
                # counter-clockwise seen from the side the normal points to; (a, b, axis) is right-handed
                # when axis follows b cyclically, and a negative normal flips it as well
                ccw = (side * np.sign(n[axis]) > 0) == ((b - a) % 3 == 1)
                quad = [k, k + 1, k + 2, k, k + 2, k + 3] if ccw else [k, k + 2, k + 1, k, k + 3, k + 2]
                indices.extend(quad)
    return p.createVisualShape(
        p.GEOM_MESH, vertices=vertices, indices=indices, normals=normals, rgbaColor=list(rgba),
        physicsClientId=client,
    )


def _static_box(
    client: int,
    centre: Sequence[float],
    size: Sequence[float],
    rgba: Sequence[float],
    yaw: float = 0.0,
    visible_face: Sequence[float] | None = None,
) -> int:
    """A static box; with ``visible_face`` (an outward normal in the box frame) only that face is drawn."""
    half = [0.5 * float(s) for s in size]
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
    if visible_face is None:
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=list(rgba), physicsClientId=client)
    else:
        vis = _face_visual(client, size, visible_face, rgba)
    return p.createMultiBody(
        baseMass=0.0,
        baseCollisionShapeIndex=col,
        baseVisualShapeIndex=vis,
        basePosition=[float(c) for c in centre],
        baseOrientation=p.getQuaternionFromEuler([0.0, 0.0, yaw]),
        physicsClientId=client,
    )


def _static_cylinder(
    client: int, centre: Sequence[float], radius: float, height: float, rgba: Sequence[float]
) -> int:
    col = p.createCollisionShape(p.GEOM_CYLINDER, radius=radius, height=height, physicsClientId=client)
    vis = p.createVisualShape(
        p.GEOM_CYLINDER, radius=radius, length=height, rgbaColor=list(rgba), physicsClientId=client
    )
    return p.createMultiBody(
        baseMass=0.0,
        baseCollisionShapeIndex=col,
        baseVisualShapeIndex=vis,
        basePosition=[float(c) for c in centre],
        physicsClientId=client,
    )


def _table(client: int, spec: Mapping[str, Any], where: str) -> list[int]:
    """Top plus four square legs; the legs are what a scanner at shin height sees."""
    cx, cy = _vec(spec, "centre", 2, where)
    sx, sy, sz = _vec(spec, "top_size", 3, where)
    height = float(spec.get("height", 0.75))
    leg = float(spec.get("leg_size", 0.05))
    inset = float(spec.get("leg_inset", 0.04))
    yaw = float(spec.get("yaw", 0.0))
    if min(sx, sy, sz, height, leg) <= 0.0 or height <= sz or 2 * (inset + leg) > min(sx, sy):
        raise ValueError(f"{where}: table dimensions do not fit together")
    rgba = _rgba(spec, [0.55, 0.40, 0.25, 1.0])
    c, s = np.cos(yaw), np.sin(yaw)
    ids = [_static_box(client, [cx, cy, height - 0.5 * sz], [sx, sy, sz], rgba, yaw)]
    leg_h = height - sz
    for dx in (-1.0, 1.0):
        for dy in (-1.0, 1.0):
            lx = dx * (0.5 * sx - inset - 0.5 * leg)
            ly = dy * (0.5 * sy - inset - 0.5 * leg)
            centre = [cx + c * lx - s * ly, cy + s * lx + c * ly, 0.5 * leg_h]
            ids.append(_static_box(client, centre, [leg, leg, leg_h], rgba, yaw))
    return ids


def build_environment(client: int, cfg: Mapping[str, Any]) -> list[int]:
    """Create the room's static bodies in the PyBullet world ``client``.

    ``cfg`` is the content of ``config/environment.yaml`` (see its header):
    ``floor``, ``walls``, ``tables``, ``cabinets`` and ``posts``, each optional.
    Returns the body ids, in that order. Raises ``ValueError`` naming the entry
    that is malformed.
    """
    ids: list[int] = []
    floor = cfg.get("floor")
    room_centre = np.zeros(2)
    if floor:
        centre = _vec(floor, "centre", 3, "floor")
        room_centre = centre[:2]
        ids.append(
            _static_box(
                client,
                centre,
                _vec(floor, "size", 3, "floor"),
                _rgba(floor, [0.55, 0.55, 0.52, 1.0]),
                visible_face=[0.0, 0.0, 1.0],
            )
        )
    for kind in ("walls", "cabinets"):
        for i, spec in enumerate(cfg.get(kind) or []):
            where = f"{kind}[{i}] ({spec.get('name', '?')})"
            centre = _vec(spec, "centre", 3, where)
            size = _vec(spec, "size", 3, where)
            if np.any(size <= 0.0):
                raise ValueError(f"{where}: sizes must be positive")
            yaw = float(spec.get("yaw", 0.0))
            face = None
            if kind == "walls":
                # seen only from inside the room: draw the face across the wall's thin axis towards the room
                thin = int(np.argmin(size[:2]))
                to_room = room_centre - centre[:2]
                local = np.array([np.cos(yaw) * to_room[0] + np.sin(yaw) * to_room[1],
                                  -np.sin(yaw) * to_room[0] + np.cos(yaw) * to_room[1]])
                face = [0.0, 0.0, 0.0]
                face[thin] = 1.0 if local[thin] >= 0.0 else -1.0
            ids.append(_static_box(client, centre, size, _rgba(spec, [0.8, 0.8, 0.8, 1.0]), yaw, face))
    for i, spec in enumerate(cfg.get("tables") or []):
        ids.extend(_table(client, spec, f"tables[{i}] ({spec.get('name', '?')})"))
    for i, spec in enumerate(cfg.get("posts") or []):
        where = f"posts[{i}] ({spec.get('name', '?')})"
        x, y = _vec(spec, "xy", 2, where)
        radius = float(spec.get("radius", 0.05))
        height = float(spec.get("height", 1.2))
        if radius <= 0.0 or height <= 0.0:
            raise ValueError(f"{where}: radius and height must be positive")
        ids.append(
            _static_cylinder(client, [x, y, 0.5 * height], radius, height, _rgba(spec, [0.25, 0.25, 0.25, 1]))
        )
    return ids
