"""A node's parameter files and ``-p`` overrides, checked before anything starts.

rcl reads ``--params-file`` files and ``-p name:=value`` overrides itself: a file that is not YAML stops
``rclpy.init`` with a parse error of its own, and a key no node declares is kept and never used, so a
mistyped name (``rat: 500.0``) runs the node on its default without a word. This module reads the same
sources first, so that a node can name what is wrong before it starts:

- :func:`read_sources`: every parameter file is YAML of the form ``node: {ros__parameters: {...}}``
  (:class:`ParameterFileError` names the file, the line and what is expected);
- :func:`origins`: where each parameter of one node was set (file and key, or the ``-p`` override);
- :func:`unknown`: the parameters set for a node that it does not declare, each with the names it
  does declare that come closest.

Sections for a wildcard node name (``/**``, ``/*/x``) apply to every node; only the sections that
name the node itself are checked for unknown keys. No ROS import: the node shell
(:func:`itasc_core.nodes.shell.run`) asks the node what it declares.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

PARAMETERS_KEY = "ros__parameters"


class ParameterFileError(ValueError):
    """A parameter file or override that cannot be read: the message names it and what is expected."""


@dataclass(frozen=True)
class Source:
    """One source of parameters on a command line: a file (``path``) or a ``-p`` override (``rule``)."""

    path: Path | None = None
    rule: str = ""
    #: a file's document: node name -> {ros__parameters: {...}}
    document: Any = None

    def where(self, node: str = "", name: str = "") -> str:
        """How a user finds a parameter ``name`` of ``node`` in this source."""
        if self.path is None:
            return f"-p {self.rule}"
        return f"{self.path}: {node}.{PARAMETERS_KEY}.{name}" if name else str(self.path)


def read_sources(ros_args: Sequence[str]) -> list[Source]:
    """The parameter sources of the ROS arguments ``ros_args`` (without ``--ros-args``), in order.

    Each ``--params-file`` is read and checked: YAML, a mapping of node names to mappings with a
    ``ros__parameters`` mapping. Raises :class:`ParameterFileError` naming the file (and the line of a
    YAML error) otherwise.
    """
    out = []
    args = list(ros_args)
    for i, a in enumerate(args):
        if a == "--params-file":
            if i + 1 >= len(args):
                raise ParameterFileError("--params-file needs a file")
            out.append(Source(path=Path(args[i + 1]), document=read_file(Path(args[i + 1]))))
        elif a in ("-p", "--param") and i + 1 < len(args):
            out.append(Source(rule=args[i + 1]))
    return out


def read_file(path: Path) -> dict[str, Any]:
    """The document of the parameter file ``path``, checked as :func:`read_sources` says."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise ParameterFileError(f"{path}: cannot be read ({e.strerror or e})") from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        line = f" line {mark.line + 1}:" if mark is not None else ""
        problem = getattr(e, "problem", None) or str(e)
        raise ParameterFileError(f"{path}:{line} not YAML ({problem})") from None
    if not isinstance(doc, dict):
        raise ParameterFileError(f"{path}: expected node names, each with {PARAMETERS_KEY}: {{...}}; "
                                 f"got {type(doc).__name__}")
    for node, section in doc.items():
        if not isinstance(section, dict) or not isinstance(section.get(PARAMETERS_KEY), dict):
            raise ParameterFileError(f"{path}: {node}: expected {PARAMETERS_KEY}: {{name: value, ...}}")
        extra = [k for k in section if k != PARAMETERS_KEY]
        if extra:
            raise ParameterFileError(f"{path}: {node}: only {PARAMETERS_KEY} may be under a node, not {extra}")
    return doc


def _names_node(key: str, name: str | None, fully_qualified: str | None) -> bool:
    """Whether a file's node key names this node itself (not a wildcard); for no node (``name`` None),
    whether it names any one node."""
    if "*" in key:
        return False
    if name is None:
        return True
    return key in (name, fully_qualified) or "/" + key.lstrip("/") == fully_qualified


def flatten(params: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"a": {"b": 1}}`` as ``{"a.b": 1}``: ROS's parameter names of a nested ``ros__parameters``."""
    out: dict[str, Any] = {}
    for k, v in params.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, name + "."))
        else:
            out[name] = v
    return out


def origins(sources: Sequence[Source], name: str | None = None, fully_qualified: str | None = None
            ) -> dict[str, str]:
    """Parameter name -> where it was last set for the node ``name`` (``fully_qualified``: with its
    namespace), from the sections that name the node and the ``-p`` overrides; without a name (a node whose
    constructor failed), from every section that names one node."""
    out: dict[str, str] = {}
    for src in sources:
        if src.path is None:
            key = src.rule.split(":=", 1)[0]
            if ":" in key:  # node:name:=value targets one node
                node, key = key.rsplit(":", 1)
                if not _names_node(node, name, fully_qualified):
                    continue
            out[key] = src.where()
            continue
        for node, section in src.document.items():
            if _names_node(str(node), name, fully_qualified):
                for key in flatten(section[PARAMETERS_KEY]):
                    out[key] = src.where(str(node), key)
    return out


def unknown(set_at: dict[str, str], declared: Callable[[str], bool], names: Sequence[str]) -> list[str]:
    """A message per parameter in ``set_at`` (:func:`origins`) that ``declared`` denies, with the closest
    of the declared ``names``."""
    out = []
    for key, where in set_at.items():
        if declared(key):
            continue
        close = difflib.get_close_matches(key, list(names), n=3, cutoff=0.6)
        hint = f" (did you mean {', '.join(close)}?)" if close else ""
        out.append(f"{where}: the node has no parameter {key!r}{hint}")
    return out


_OUT_OF_RANGE = re.compile(r"Invalid parameter value \((?P<value>.*)\) for parameter\. Reason: Parameter \S+ out of "
                           r"range\.? Min: (?P<lo>\S+), Max: (?P<hi>\S+), value: .*")


def describe(error: Exception, set_at: dict[str, str]) -> str:
    """rclpy's message for a parameter it refused (``...: <name>``), led by where that parameter was set; a
    value out of its declared range says what is expected (``> 0``, ``>= 1``, ``within [0, 1]``)."""
    text = str(error)
    message, _, name = text.rpartition(": ")
    if not message:
        return text
    m = _OUT_OF_RANGE.fullmatch(message)
    if m:
        positive = 0.0 < float(m["lo"]) < 1e-6  # nodes.shell.POSITIVE: rclpy's ranges include their ends
        if float(m["hi"]) >= 2.0 ** 60:
            expected = "> 0" if positive else f">= {m['lo']}"
        else:
            expected = f"in {'(0' if positive else '[' + m['lo']}, {m['hi']}]"
        message = f"{name} must be {expected}, got {m['value']}"
    where = set_at.get(name)
    return f"{where}: {message}" if where else f"{name}: {message}"
