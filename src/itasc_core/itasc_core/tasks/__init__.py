"""The tasks the solver node can run, by name.

A task registers a function ``runtime(config_path: str | None) -> TaskRuntime``
(:class:`itasc_core.runtime.TaskRuntime`): the project's own below, and any other Python package's through
the entry-point group ``itasc_core.tasks`` in its packaging metadata, e.g. in ``setup.py``::

    entry_points={"itasc_core.tasks": ["laser_standoff = my_tasks.standoff:runtime"]}

The node's ``task`` parameter takes a registered name or ``package.module:function`` directly.
"""

from __future__ import annotations

from collections.abc import Callable
from importlib import import_module
from importlib.metadata import entry_points

from itasc_core.runtime import TaskRuntime

#: entry-point group other packages register their tasks in
GROUP = "itasc_core.tasks"

#: the project's own tasks
BUILTIN: dict[str, str] = {
    "contour_following": "itasc_core.tasks.contour_following.runtime:runtime",
    "camera_pointing": "itasc_core.tasks.camera_pointing.runtime:runtime",
}


def registered() -> dict[str, str]:
    """Every registered task: name -> ``module:function`` (the entry points' after the project's own)."""
    tasks = dict(BUILTIN)
    for ep in entry_points(group=GROUP):
        tasks.setdefault(ep.name, ep.value)
    return tasks


def factory(task: str) -> Callable[[str | None], TaskRuntime]:
    """The runtime factory of ``task``: a registered name or ``package.module:function``.

    Raises ValueError saying what to fix: an unknown name (with the known ones), a module that does not
    import, a missing function.
    """
    known = registered()
    target = known.get(task, task if ":" in task else None)
    if target is None:
        raise ValueError(f"unknown task {task!r}: a registered name ({', '.join(sorted(known))}) or "
                         "package.module:function")
    mod_name, _, fn_name = target.partition(":")
    try:
        mod = import_module(mod_name)
    except ImportError as e:
        raise ValueError(f"task {task!r}: cannot import {mod_name!r}: {e}") from None
    fn = getattr(mod, fn_name, None)
    if not callable(fn):
        raise ValueError(f"task {task!r}: {mod_name!r} has no function {fn_name!r}")
    return fn


def load(task: str, config_path: str | None = None) -> TaskRuntime:
    """The runtime of ``task`` (:func:`factory`) with its configuration file ``config_path`` (None: its
    default); ValueError if the factory does not return a :class:`TaskRuntime`."""
    rt = factory(task)(config_path or None)
    if not isinstance(rt, TaskRuntime):
        raise ValueError(f"task {task!r}: its function returned {type(rt).__name__}, not a TaskRuntime")
    return rt
