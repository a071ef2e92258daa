"""Schema text in rosbag2's ros2msg form, checked against independently built text and parsers."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from itasc_core.bag.schema import (
    SEPARATOR,
    message_definition,
    msg_dependencies,
    normalize_type_name,
    package_share_directory,
    type_hash,
)

sys.path.insert(0, str(Path(__file__).parent))
from contract_messages import available_topics  # noqa: E402


def _msg_file(pkg: str, name: str) -> str:
    return (Path(sys.prefix) / "share" / pkg / "msg" / f"{name}.msg").read_bytes().decode()


def test_type_without_dependencies_is_the_msg_file_verbatim():
    d = message_definition("std_msgs/msg/String")
    assert d.encoding == "ros2msg"
    assert d.text == _msg_file("std_msgs", "String")
    assert "#" in d.text  # comments are kept, as rosbag2 keeps them


def test_point_stamped_text_built_by_hand():
    # rosbag2: root text, then each dependency (sorted, depth first, once) after "\n", 80 '=', "MSG: <name>"
    expected = (
        _msg_file("geometry_msgs", "PointStamped")
        + f"\n{'=' * 80}\nMSG: geometry_msgs/Point\n"
        + _msg_file("geometry_msgs", "Point")
        + f"\n{'=' * 80}\nMSG: std_msgs/Header\n"
        + _msg_file("std_msgs", "Header")
        + f"\n{'=' * 80}\nMSG: builtin_interfaces/Time\n"
        + _msg_file("builtin_interfaces", "Time")
    )
    assert message_definition("geometry_msgs/msg/PointStamped").text == expected


def test_each_dependency_appears_once():
    text = message_definition("visualization_msgs/msg/MarkerArray").text
    names = [line[5:] for line in text.split("\n") if line.startswith("MSG: ")]
    assert len(names) == len(set(names))
    assert "std_msgs/Header" in names and "builtin_interfaces/Time" in names
    assert text.count(SEPARATOR) == len(names)


def test_dependency_parser_ignores_comments_primitives_and_constants():
    text = "# geometry_msgs/Fake in a comment\nuint8 FOO=1\nfloat64[] a\nPoint p\nstd_msgs/Header[<=3] h\n"
    assert msg_dependencies(text, "geometry_msgs") == ["geometry_msgs/Point", "std_msgs/Header"]


@pytest.mark.parametrize("topic,type_name,_kind", available_topics())
def test_contract_types_parse_like_the_jazzy_typestore(topic, type_name, _kind):
    """rosbags parses our text into the same field lists as its own Jazzy definitions."""
    store = get_typestore(Stores.ROS2_JAZZY)
    d = message_definition(type_name)
    assert d.encoding == "ros2msg"
    parsed = get_types_from_msg(d.text, type_name)
    for name, (_consts, fields) in parsed.items():
        if name not in store.fielddefs:
            continue
        ref_fields = store.fielddefs[name][1]
        assert [f[0] for f in fields] == [f[0] for f in ref_fields], name


def test_type_hash_from_generated_json():
    h = type_hash("sensor_msgs/msg/JointState")
    assert h.startswith("RIHS01_") and len(h) == 7 + 64
    assert type_hash("no_such_pkg/msg/Nothing") == ""


def test_unknown_type_gives_empty_definition_and_bad_names_are_rejected():
    d = message_definition("no_such_pkg/msg/Nothing")
    assert (d.encoding, d.text) == ("", "")
    assert package_share_directory("no_such_pkg") is None
    assert normalize_type_name("std_msgs/String") == "std_msgs/msg/String"
    with pytest.raises(ValueError):
        normalize_type_name("not a type")
