"""Message definitions and type hashes for bags, in rosbag2's own forms.

rosbag2 (Jazzy, ``rosbag2_cpp::LocalMessageDefinitionSource``) stores each
topic's schema as ``ros2msg`` text: the type's ``.msg`` file verbatim, then
for each dependency, depth-first and once per bag schema, a newline, a line of
80 ``=``, a line ``MSG: <type as written in the field>`` and that type's
``.msg``. Dependencies of one file are visited in sorted order (rosbag2 keeps
them in a ``std::set``). A type without a ``.msg`` file falls back to the
``ros2idl`` form (every definition after ``IDL: pkg/msg/Type``). Tools such as
Foxglove, ``mcap_ros2`` and ``rosbags`` parse this text to decode messages, so
it has to be exactly that form.

The ``.msg``/``.idl``/``.json`` files come from ``<prefix>/share/<pkg>/msg/``
of the installed interface packages; no rclpy is needed here.
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import sys
from dataclasses import dataclass
from functools import cache
from pathlib import Path

SEPARATOR = "=" * 80
PRIMITIVE_TYPES = frozenset(
    {
        "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
        "int32", "uint32", "int64", "uint64", "string",
    }
)
# A field line's type: first token of a line, optional array suffix, then whitespace.
_MSG_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_IDL_INCLUDE = re.compile(r'(?:^|\n)#include\s+(?:"|<)([a-zA-Z0-9_/]+)\.idl(?:"|>)')
_ROS_NAME = r"[a-zA-Z][a-zA-Z0-9_]*"
_TYPE_NAME = re.compile(rf"^({_ROS_NAME})/(?:({_ROS_NAME})/)?({_ROS_NAME})$")


class DefinitionNotFound(LookupError):
    """No ``.msg`` or ``.idl`` file for a type in any known share directory."""


@dataclass(frozen=True)
class MessageDefinition:
    """A complete message definition as rosbag2 stores it in an MCAP schema record."""

    type_name: str  # pkg/msg/Type
    encoding: str  # "ros2msg", "ros2idl" or "" (unknown)
    text: str


def split_type_name(type_name: str) -> tuple[str, str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` -> ``(pkg, "msg", Type)``; ValueError if not a type name."""
    m = _TYPE_NAME.match(type_name)
    if not m:
        raise ValueError(f"not a ROS 2 type name: {type_name!r} (expected pkg/msg/Type)")
    pkg, ns, name = m.groups()
    return pkg, ns or "msg", name


def normalize_type_name(type_name: str) -> str:
    """``pkg/Type`` -> ``pkg/msg/Type`` (the form rosbag2 writes as schema name and topic type)."""
    pkg, ns, name = split_type_name(type_name)
    return f"{pkg}/{ns}/{name}"


def _prefixes() -> list[Path]:
    out: list[Path] = []
    for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if p:
            out.append(Path(p))
    out.append(Path(sys.prefix))
    return out


@cache
def package_share_directory(package: str) -> Path | None:
    """The ``share/<package>`` directory of an installed interface package, or None.

    Looks on ``AMENT_PREFIX_PATH`` (what ``ament_index`` does), then in this
    Python's prefix (pip wheels install there), then next to the importable
    Python package (an interface generated into a colcon install space).
    """
    for prefix in _prefixes():
        d = prefix / "share" / package
        if (d / "msg").is_dir() or (d / "srv").is_dir():
            return d
    try:
        spec = importlib.util.find_spec(package)
    except (ImportError, ValueError):
        spec = None
    if spec is not None and spec.submodule_search_locations:
        pkg_dir = Path(next(iter(spec.submodule_search_locations))).resolve()
        # <prefix>/lib/pythonX.Y/site-packages/<package> or <prefix>/local/lib/...
        for parent in pkg_dir.parents:
            d = parent / "share" / package
            if (d / "msg").is_dir():
                return d
    return None


@cache
def _read_definition_file(type_name: str, extension: str) -> str:
    pkg, ns, name = split_type_name(type_name)
    share = package_share_directory(pkg)
    if share is None:
        raise DefinitionNotFound(type_name)
    path = share / ns / f"{name}{extension}"
    try:
        # newline="" keeps the file's bytes as they are (rosbag2 reads it in binary-safe mode)
        with open(path, encoding="utf-8", newline="") as f:
            return f.read()
    except OSError as e:
        raise DefinitionNotFound(type_name) from e


def msg_dependencies(text: str, package: str) -> list[str]:
    """Non-primitive field types of one ``.msg`` text, sorted, as rosbag2 finds them.

    A type without a package (``Foo``) belongs to ``package``. rosbag2 takes
    the first token of every line that looks like a field; comment lines start
    with ``#`` and never match.
    """
    deps: set[str] = set()
    for m in _MSG_FIELD_TYPE.finditer(text):
        t = m.group(1)
        if t in PRIMITIVE_TYPES:
            continue
        deps.add(t if "/" in t else f"{package}/{t}")
    return sorted(deps)


def idl_dependencies(text: str) -> list[str]:
    """Included ``.idl`` types of one IDL text, sorted."""
    return sorted({m.group(1) for m in _IDL_INCLUDE.finditer(text)})


def _full_text(root: str, extension: str, max_depth: int = 50) -> str:
    seen: set[str] = set()
    marker = "MSG: " if extension == ".msg" else "IDL: "

    def expand(type_name: str, depth: int) -> str:
        if depth <= 0:
            raise RecursionError(f"definition of {root} nests deeper than {max_depth}")
        text = _read_definition_file(type_name, extension)
        pkg = split_type_name(type_name)[0]
        deps = msg_dependencies(text, pkg) if extension == ".msg" else idl_dependencies(text)
        parts = [text]
        for dep in deps:
            if dep in seen:
                continue
            seen.add(dep)
            parts.append(f"\n{SEPARATOR}\n{marker}{dep}\n")
            parts.append(expand(dep, depth - 1))
        return "".join(parts)

    if extension == ".msg":
        return expand(root, max_depth)
    return f"{SEPARATOR}\n{marker}{root}\n" + expand(root, max_depth)


@cache
def message_definition(type_name: str) -> MessageDefinition:
    """The complete definition of ``type_name`` (``pkg/msg/Type``) in rosbag2's schema form.

    Falls back to ``ros2idl`` when a ``.msg`` is missing (as rosbag2 does), and
    to an empty definition with encoding ``""`` when neither exists, so a
    topic of an unknown type can still be recorded and replayed byte for byte.
    """
    full = normalize_type_name(type_name)
    try:
        return MessageDefinition(full, "ros2msg", _full_text(full, ".msg"))
    except DefinitionNotFound:
        pass
    try:
        return MessageDefinition(full, "ros2idl", _full_text(full, ".idl"))
    except DefinitionNotFound:
        return MessageDefinition(full, "", "")


@cache
def type_hash(type_name: str) -> str:
    """The type's ``RIHS01_...`` description hash from its generated ``.json``, or ``""``.

    rosidl (Iron and later) writes ``<share>/<pkg>/msg/<Type>.json`` with the
    hashes of the type and its dependencies; it is the value rosbag2 stores as
    ``topic_type_hash`` when discovery does not give one.
    """
    try:
        pkg, ns, name = split_type_name(type_name)
    except ValueError:
        return ""
    share = package_share_directory(pkg)
    if share is None:
        return ""
    try:
        with open(share / ns / f"{name}.json", encoding="utf-8") as f:
            doc = json.load(f)
    except (OSError, ValueError):
        return ""
    full = f"{pkg}/{ns}/{name}"
    for entry in doc.get("type_hashes", []):
        if entry.get("type_name") == full:
            return str(entry.get("hash_string", ""))
    return ""
