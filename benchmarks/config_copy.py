"""A copy of the project's ``config/`` with some of its YAML files edited: the benchmarks' own cells."""

from __future__ import annotations

import shutil
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import yaml

ROOT = Path(__file__).resolve().parents[1]


def edit_yaml(path: Path, edit: Callable[[Any], None]) -> None:
    """Rewrite the YAML file ``path`` with ``edit(document)`` applied (in place)."""
    doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    edit(doc)
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")


def copy_config(folder: Path, edits: Mapping[str, Callable[[Any], None]]) -> Path:
    """``config/`` copied to ``folder`` (replacing what is there), each file named in ``edits`` (relative to
    the folder) rewritten by its edit; returns ``folder``, for ``itasc-experiment --config-dir``."""
    if folder.exists():
        shutil.rmtree(folder)
    shutil.copytree(ROOT / "config", folder)
    for name, edit in edits.items():
        edit_yaml(folder / name, edit)
    return folder
