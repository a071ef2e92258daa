"""Tasks written with the task API: the paper's contour following and a second, simpler one.

:data:`TASKS` maps a task's name to its builder (``build() -> Task``), so tools
such as ``itasc-task-info`` find every task by name.
"""

from __future__ import annotations

from collections.abc import Callable
from importlib import import_module

TASKS: dict[str, str] = {
    "contour_following": "itasc_core.tasks.contour_following:build",
    "camera_pointing": "itasc_core.tasks.camera_pointing:build",
}


def builder(name: str) -> Callable:
    """The ``build`` function of task ``name``; ``KeyError`` lists the known tasks."""
    try:
        mod, fn = TASKS[name].split(":")
    except KeyError:
        raise KeyError(f"unknown task {name!r}; known tasks: {', '.join(sorted(TASKS))}") from None
    return getattr(import_module(mod), fn)
