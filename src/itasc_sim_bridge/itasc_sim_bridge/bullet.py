"""PyBullet helpers shared by the scene and the headless scan simulation."""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pybullet as p


@contextlib.contextmanager
def quiet_c_stdout() -> Iterator[None]:
    """Silence Bullet's C-level stdout (its URDF importer prints a line for every frame-only link)."""
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def load_urdf_text(client: int, urdf: str) -> int:
    """Load a URDF given as a string (PyBullet reads only files) with a fixed base; returns the body id."""
    with tempfile.NamedTemporaryFile("w", suffix=".urdf", delete=False) as f:
        f.write(urdf)
        path = f.name
    try:
        with quiet_c_stdout():
            return p.loadURDF(path, useFixedBase=True, physicsClientId=client)
    finally:
        Path(path).unlink(missing_ok=True)
