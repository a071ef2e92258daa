"""Topic selection and QoS overrides of record and play (rosbag2's rules), without DDS."""

from __future__ import annotations

import argparse

import pytest

from itasc_core.bag.play import load_qos_overrides, select_topics
from itasc_core.bag.record import TopicFilter, parse_args
from itasc_core.bag.storage import BagError


def test_record_filter_all_list_regex_exclude_and_hidden():
    f = TopicFilter(all_topics=True, exclude_regex="^/camera")
    assert f.wants("/joint_states") and not f.wants("/camera1/image_raw")
    assert not f.wants("/_hidden/topic") and not f.wants("/ns/_private")
    assert TopicFilter(all_topics=True, include_hidden=True).wants("/_hidden/topic")
    f = TopicFilter(topics=["scan", "/people/closest"])
    assert f.wants("/scan") and f.wants("/people/closest") and not f.wants("/tf")
    f = TopicFilter(regex="^/people/", exclude_topics=["/people/markers"])
    assert f.wants("/people/poses") and not f.wants("/people/markers") and not f.wants("/scan")


def test_record_options_follow_ros2_bag_record():
    a = parse_args(["-o", "out", "/scan", "--topics", "/tf", "--storage-preset-profile", "zstd_small"])
    assert a.topics == ["/tf", "/scan"] and a.compression == "zstd" and a.chunk_size == 4 * 1024 * 1024
    a = parse_args(["-a", "--compression-format", "lz4", "-b", "1000000", "-d", "30"])
    assert a.compression == "lz4" and a.max_bag_size == 1_000_000 and a.max_bag_duration == 30
    assert a.output.startswith("rosbag2_")
    with pytest.raises(SystemExit):
        parse_args(["-o", "x", "--custom-data", "novalue", "--all"])


def test_play_topic_selection():
    bag = ["/clock", "/scan", "/tf", "/people/poses"]

    def ns(**kw):
        d = {"topics": [], "exclude_topics": [], "regex": "", "exclude_regex": ""}
        d.update(kw)
        return argparse.Namespace(**d)

    assert select_topics(bag, ns()) == bag
    assert select_topics(bag, ns(topics=["scan", "/tf"])) == ["/scan", "/tf"]
    assert select_topics(bag, ns(regex="^/people")) == ["/people/poses"]
    assert select_topics(bag, ns(exclude_regex="clock", exclude_topics=["/tf"])) == ["/scan", "/people/poses"]


def test_qos_overrides_file(tmp_path):
    p = tmp_path / "qos.yaml"
    p.write_text("/scan:\n  reliability: best_effort\n  depth: 3\n/robot_description:\n  durability: transient_local\n")
    o = load_qos_overrides(p)
    assert o["/scan"].reliability == "best_effort" and o["/scan"].depth == 3
    assert o["/robot_description"].durability == "transient_local"
    (tmp_path / "bad.yaml").write_text("/scan:\n  reliability: sometimes\n")
    with pytest.raises(BagError, match="sometimes"):
        load_qos_overrides(tmp_path / "bad.yaml")
    assert load_qos_overrides(None) == {}
