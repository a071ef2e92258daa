"""BagWriter/BagReader against independent readers and writers, and damaged files."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as RosbagsWriter
from rosbags.typesys import Stores, get_typestore

from itasc_core.bag.qos import (
    QosProfile,
    adapt_offer_to_recorded_offers,
    adapt_request_to_offers,
    profiles_from_yaml,
    profiles_to_yaml_text,
)
from itasc_core.bag.schema import type_hash
from itasc_core.bag.storage import BagError, BagReader, BagWriter, reindex

sys.path.insert(0, str(Path(__file__).parent))
from contract_messages import available_topics, cdr_bytes  # noqa: E402

SENSOR = QosProfile(history="keep_last", depth=5, reliability="best_effort")
LATCHED = QosProfile(history="keep_last", depth=1, durability="transient_local")


def _contract_payloads(n: int) -> dict[str, tuple[str, list[bytes]]]:
    return {t: (ty, [cdr_bytes(ty, i) for i in range(n)]) for t, ty, _ in available_topics()}


def _write(path: Path, payloads, **kw) -> BagWriter:
    w = BagWriter(path, **kw)
    for topic, (ty, _) in payloads.items():
        w.add_topic(topic, ty, [SENSOR], type_hash(ty))
    n = len(next(iter(payloads.values()))[1])
    for i in range(n):
        for k, (topic, (_, datas)) in enumerate(payloads.items()):
            w.write(topic, datas[i], 1_000_000_000 + i * 10_000_000 + k, 999_000_000 + i * 10_000_000)
    w.close()
    return w


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_bag_directory_reads_back_in_rosbags_and_mcap_ros2(tmp_path, compression):
    payloads = _contract_payloads(5)
    _write(tmp_path / "bag", payloads, compression=compression)
    meta = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["relative_file_paths"] == ["bag_0.mcap"]

    store = get_typestore(Stores.ROS2_JAZZY)
    got: dict[str, list[bytes]] = {}
    with RosbagsReader(tmp_path / "bag") as r:
        assert r.message_count == 5 * len(payloads)
        for conn in r.connections:
            assert conn.msgtype == payloads[conn.topic][0]
            assert conn.ext.offered_qos_profiles[0].reliability.name.lower() == "best_effort"
        for conn, _t, raw in r.messages():
            store.deserialize_cdr(raw, conn.msgtype)  # rosbags decodes every message
            got.setdefault(conn.topic, []).append(bytes(raw))
    assert got == {t: datas for t, (_, datas) in payloads.items()}

    with open(tmp_path / "bag" / "bag_0.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert {c.compression for c in summary.chunk_indexes} == {"" if compression == "none" else compression}
        for ch in summary.channels.values():
            assert ch.message_encoding == "cdr"
            assert ch.metadata["topic_type_hash"].startswith("RIHS01_")
            assert profiles_from_yaml(ch.metadata["offered_qos_profiles"]) == [SENSOR]
        seen: dict[str, int] = {}
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            assert schema.encoding == "ros2msg"
            k = seen.get(channel.topic, 0)
            assert message.data == payloads[channel.topic][1][k]
            seen[channel.topic] = k + 1
            if channel.topic == "/joint_states":
                assert list(decoded.name)[0] == "robot1_joint_1" and len(decoded.position) == 12
        assert seen == {t: 5 for t in payloads}


def test_single_file_plays_without_metadata_yaml_and_carries_the_rosbag2_record(tmp_path):
    payloads = _contract_payloads(3)
    _write(tmp_path / "one.mcap", payloads)
    with open(tmp_path / "one.mcap", "rb") as f:
        records = list(make_reader(f).iter_metadata())
    assert [r.name for r in records] == ["rosbag2"]
    inner = yaml.safe_load(records[0].metadata["serialized_metadata"])
    assert inner["message_count"] == 3 * len(payloads)
    r = BagReader(tmp_path / "one.mcap")
    assert sum(1 for _ in r.messages()) == 3 * len(payloads) and not r.problems


def test_split_by_size_and_by_duration(tmp_path):
    payloads = {"/img": ("sensor_msgs/msg/Image", [cdr_bytes("sensor_msgs/msg/Image", i, (64, 64)) for i in range(60)])}
    w = _write(tmp_path / "by_size", payloads, compression="none", chunk_size=20_000, max_bag_size=100_000)
    files = sorted(p.name for p in (tmp_path / "by_size").glob("*.mcap"))
    assert len(files) >= 3 and w.stats.files == len(files)
    with RosbagsReader(tmp_path / "by_size") as r:
        assert [bytes(raw) for _, _, raw in r.messages()] == payloads["/img"][1]
    _write(tmp_path / "by_time", payloads, max_bag_duration_ns=200_000_000)  # 10 ms apart -> 20 per file
    meta = yaml.safe_load((tmp_path / "by_time" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert [f["message_count"] for f in meta["files"]] == [20, 20, 20]
    assert [m.data for m in BagReader(tmp_path / "by_time").messages()] == payloads["/img"][1]


def test_truncated_file_gives_the_complete_chunks_and_a_problem(tmp_path):
    payloads = {"/s": ("std_msgs/msg/String", [cdr_bytes("std_msgs/msg/String", i) for i in range(2000)])}
    _write(tmp_path / "t.mcap", payloads, chunk_size=4096)
    data = (tmp_path / "t.mcap").read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) // 2])
    r = BagReader(tmp_path / "cut.mcap")
    got = [m.data for m in r.messages()]
    assert 500 < len(got) < 2000
    assert got == payloads["/s"][1][: len(got)]
    assert any("truncated" in p for p in r.problems)

    # reindex turns it into a complete file that an independent reader opens
    from rosbags.highlevel import AnyReader

    log = reindex(tmp_path / "cut.mcap")
    assert "rewrote" in log[0] and (tmp_path / "cut.mcap.damaged").exists()
    with AnyReader([tmp_path / "cut.mcap"]) as ar:
        assert [bytes(raw) for _, _, raw in ar.messages()] == got
    assert not BagReader(tmp_path / "cut.mcap").problems


def test_corrupt_chunk_is_skipped_and_the_rest_read(tmp_path):
    payloads = {"/s": ("std_msgs/msg/String", [cdr_bytes("std_msgs/msg/String", i) for i in range(3000)])}
    _write(tmp_path / "c.mcap", payloads, chunk_size=4096, compression="zstd")
    with open(tmp_path / "c.mcap", "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    data = bytearray((tmp_path / "c.mcap").read_bytes())
    victim = chunks[len(chunks) // 2]
    mid = victim.chunk_start_offset + victim.chunk_length // 2
    data[mid: mid + 64] = bytes(64)  # inside the compressed payload: record framing stays intact
    (tmp_path / "c.mcap").write_bytes(bytes(data))
    r = BagReader(tmp_path / "c.mcap")
    got = [m.data for m in r.messages()]
    assert len(payloads["/s"][1]) - 200 < len(got) < len(payloads["/s"][1])
    assert got[-1] == payloads["/s"][1][-1]
    assert any("corrupt" in p for p in r.problems)


def test_directory_without_metadata_and_not_a_bag(tmp_path):
    payloads = _contract_payloads(2)
    _write(tmp_path / "bag", payloads)
    (tmp_path / "bag" / "metadata.yaml").unlink()
    r = BagReader(tmp_path / "bag")
    assert any("no metadata.yaml" in p for p in r.problems)
    assert sum(1 for _ in r.messages()) == 2 * len(payloads)
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagError, match="no readable .mcap"):
        BagReader(tmp_path / "empty")
    with pytest.raises(BagError, match="does not exist"):
        BagReader(tmp_path / "missing")
    with pytest.raises(BagError, match="exists already"):
        BagWriter(tmp_path / "bag")


def test_reads_a_bag_written_by_rosbags(tmp_path):
    store = get_typestore(Stores.ROS2_JAZZY)
    String = store.types["std_msgs/msg/String"]
    with RosbagsWriter(tmp_path / "rb", version=8, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/chatter", "std_msgs/msg/String", typestore=store)
        for i in range(10):
            w.write(conn, 100 + i * 1000, store.serialize_cdr(String(data=f"hi {i}"), "std_msgs/msg/String"))
    r = BagReader(tmp_path / "rb")
    msgs = list(r.messages())
    assert [m.log_time_ns for m in msgs] == [100 + i * 1000 for i in range(10)]
    assert r.topics()["/chatter"].type == "std_msgs/msg/String" and not r.problems


def test_qos_text_round_trip_and_rosbag2_adaptation_rules():
    offers = [SENSOR, QosProfile(reliability="reliable", durability="transient_local", depth=1)]
    assert profiles_from_yaml(profiles_to_yaml_text(offers)) == offers
    assert profiles_from_yaml("[]") == [] and profiles_from_yaml("::not yaml") == []
    v8 = "- history: 1\n  depth: 5\n  reliability: 2\n  durability: 2\n  liveliness: 1\n"
    assert profiles_from_yaml(v8)[0].reliability == "best_effort"
    assert adapt_request_to_offers(offers).reliability == "best_effort"  # not all reliable
    assert adapt_request_to_offers([LATCHED]).durability == "transient_local"
    assert adapt_offer_to_recorded_offers([LATCHED, LATCHED]).durability == "transient_local"
    assert adapt_offer_to_recorded_offers(offers) == QosProfile()  # mixed offers: default
    unknown = QosProfile(history="unknown", depth=0, reliability="reliable")
    assert adapt_offer_to_recorded_offers([unknown]).depth == 10


def test_disk_full_mid_recording_keeps_what_was_written(tmp_path):
    """RLIMIT_FSIZE in a child stands in for a full disk: writes fail with EFBIG part-way."""
    script = textwrap.dedent(
        f"""
        import resource, sys
        from itasc_core.bag.storage import BagWriter, BagWriteError
        resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))
        w = BagWriter({str(tmp_path / "full")!r}, compression="none", chunk_size=8192)
        w.add_topic("/s", "std_msgs/msg/String")
        try:
            for i in range(100_000):
                w.write("/s", b"\\x00\\x01\\x00\\x00" + (8).to_bytes(4, "little") + b"message\\x00" + bytes(100),
                        i * 1000, i * 1000)
        except BagWriteError as e:
            print("FAILED", w.stats.message_count, e)
            sys.exit(0)
        sys.exit(5)
        """
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "FAILED" in out.stdout and "File too large" in out.stdout
    files = list((tmp_path / "full").glob("*.mcap"))
    assert len(files) == 1 and os.path.getsize(files[0]) <= 200_000
    r = BagReader(tmp_path / "full")
    assert sum(1 for _ in r.messages()) > 1000
    assert r.problems
