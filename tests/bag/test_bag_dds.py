"""record and play as real processes over DDS (conftest: isolated domain, processes always killed).

The test process holds its own raw subscriptions: what they receive is what
was on the wire, and the bag must hold exactly those bytes. The player's timing
is in test_bag_dds_timing.py, which has the machine to itself.
"""

from __future__ import annotations

import os
import signal
import sys
import time
from pathlib import Path

import pytest
from conftest import LEG_TRACKER_DEMO, wait_for

from itasc_core.bag.storage import BagReader, BagWriter

sys.path.insert(0, str(Path(__file__).parent))
from contract_messages import available_topics, cdr_bytes, message_class, qos_for  # noqa: E402
from dds_probe import open_probe, record_cmd, same_payloads  # noqa: E402

pytestmark = [pytest.mark.ros]
VENV_BIN = Path(sys.executable).parent
HERE = Path(__file__).parent
DEMO = LEG_TRACKER_DEMO


@pytest.fixture(scope="module")
def probe():
    yield from open_probe()

def test_round_trip_of_every_contract_type_is_byte_exact(probe, launch, tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rclpy.serialization import deserialize_message
    from rosbags.rosbag2 import Reader as RosbagsReader
    from rosbags.typesys import Stores, get_typestore

    topics = available_topics()
    if "/tf" not in {t for t, _, _ in topics}:
        pytest.skip("tf2_msgs is not importable yet")  # reported, not hidden: see the issue note
    for topic, type_name, kind in topics:
        # deep queues in the probe, so it is not the one that drops messages
        qos = qos_for(kind)
        qos.depth = 1000
        probe.subscribe(topic, message_class(type_name), qos)
    bag = tmp_path / "contract"
    rec = launch(record_cmd(bag, *[t for t, _, _ in topics], "--max-chunk-age", "0.2"), name="record")
    time.sleep(1.0)
    pub = launch([sys.executable, str(HERE / "contract_messages.py"), "20", "4", "2"], name="publisher")
    wait_for(lambda: pub.proc.poll() is not None, timeout=30, what="publisher to finish")
    time.sleep(0.5)
    os.killpg(rec.proc.pid, signal.SIGTERM)  # SIGTERM must finish the bag as cleanly as SIGINT
    assert rec.proc.wait(timeout=15) == 0, rec.log()
    assert "recorded" in rec.log() and (bag / "metadata.yaml").exists()

    reader = BagReader(bag)
    assert not reader.problems
    stored: dict[str, list[bytes]] = {}
    for m in reader.messages():
        stored.setdefault(m.topic, []).append(m.data)
    for topic, type_name, _kind in topics:
        wire = [d for _, d in probe.get(topic)]
        got = stored.get(topic, [])
        assert len(got) >= 10, (topic, len(got))
        # match each stored message to the wire message with the same content, then compare bytes
        cls = message_class(type_name)
        wire_index = {repr(deserialize_message(d, cls)): k for k, d in enumerate(wire)}
        positions = []
        for d in got:
            k = wire_index.get(repr(deserialize_message(d, cls)))
            if k is not None:  # (under load either receiver can miss a sample the other got)
                assert d == wire[k], f"{topic}: stored bytes differ from the wire bytes"
                positions.append(k)
        # most of what both could have received is matched (neither is required to have every sample)
        assert len(positions) >= 10 and len(positions) >= 0.8 * min(len(got), len(wire)), (
            topic, len(positions), len(got), len(wire))
        if len(wire_index) == len(wire):  # (std_msgs/Bool has two contents only: no order to check)
            assert positions == sorted(positions), f"{topic}: stored out of order"

    infos = reader.topics()
    for topic, type_name, kind in topics:
        pubs = probe.node.get_publishers_info_by_topic(topic)
        t = infos[topic]
        assert t.type == type_name
        assert t.offered_qos_profiles[0].reliability == ("best_effort" if kind == "sensor" else "reliable")
        if pubs:
            assert t.type_description_hash == str(pubs[0].topic_type_hash)

    store = get_typestore(Stores.ROS2_JAZZY)
    if "tf2_msgs/msg/TFMessage" not in store.types:
        from rosbags.typesys import get_types_from_msg

        store.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
    n = 0
    with RosbagsReader(bag) as r:
        for conn, _t, raw in r.messages():
            store.deserialize_cdr(raw, conn.msgtype)
            n += 1
    assert n == sum(len(v) for v in stored.values())
    with open(next(bag.glob("*.mcap")), "rb") as f:
        decoded = sum(1 for _ in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
    assert decoded == n


@pytest.mark.skipif(not DEMO.exists(), reason="shared leg_tracker_demo bag not present")
def test_plays_the_shared_leg_tracker_demo_bag(probe, launch):
    from sensor_msgs.msg import LaserScan

    probe.subscribe("/scan", LaserScan, 100)
    probe.clear()
    play = launch([str(VENV_BIN / "itasc-play"), str(DEMO), "--topics", "/scan", "--playback-duration", "2.0",
                   "--rate", "4", "--wait-for-subscribers", "10"], name="play")
    assert play.proc.wait(timeout=60) == 0, play.log()
    reader = BagReader(DEMO)
    end = reader.time_range()[0] + 2_000_000_000
    expected = [m.data for m in reader.messages() if m.log_time_ns <= end]
    got = [d for _, d in probe.get("/scan")]
    assert len(got) == len(expected) > 10, (len(got), len(expected), play.log())
    assert same_payloads(got, expected)


def test_sigkill_keeps_all_closed_chunks(probe, launch, tmp_path):
    from std_msgs.msg import String

    bag = tmp_path / "killed"
    topic = "/bag_test/kill"
    probe.subscribe(topic, String, 100)
    rec = launch(record_cmd(bag, topic, "--max-chunk-age", "0.5"), name="record")
    time.sleep(1.0)
    from rclpy.qos import QoSProfile

    pub = probe.node.create_publisher(String, topic, QoSProfile(depth=100))
    wait_for(lambda: pub.get_subscription_count() >= 2, timeout=10, what="recorder to subscribe")
    time.sleep(0.3)
    for i in range(150):
        pub.publish(String(data=f"kill test {i}"))
        time.sleep(0.02)
    time.sleep(2.0)  # > max-chunk-age (0.5 s) with room for a busy host: the last chunk is closed
    for i in range(150, 160):
        pub.publish(String(data=f"kill test {i}"))
    time.sleep(0.1)
    os.killpg(rec.proc.pid, signal.SIGKILL)
    rec.proc.wait(timeout=5)
    reader = BagReader(bag)
    assert any("metadata.yaml" in p for p in reader.problems)
    stored = [m.data for m in reader.messages()]
    wire = [d for _, d in probe.get(topic)]
    print(f"after SIGKILL the bag holds {len(stored)} of {len(wire)} messages")
    assert len(stored) >= 150  # everything older than max-chunk-age survived
    # the probe shares the publisher's process (no padding on that path): compare up to padding
    assert same_payloads(stored, wire[: len(stored)])
    probe.node.destroy_publisher(pub)

    # reindex makes it a complete bag that other tools open (rosbags needs the summary and metadata.yaml)
    import subprocess

    from rosbags.rosbag2 import Reader as RosbagsReader

    out = subprocess.run([str(VENV_BIN / "itasc-bag-info"), "--reindex", str(bag)], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "rewrote" in out.stdout and "wrote metadata.yaml" in out.stdout
    with RosbagsReader(bag) as r:
        assert [bytes(raw) for _, _, raw in r.messages()] == stored


def test_disk_full_stops_recording_with_a_message_and_a_readable_bag(probe, launch, tmp_path):
    from rclpy.qos import QoSProfile
    from std_msgs.msg import String

    bag = tmp_path / "full"
    topic = "/bag_test/full"
    limit = 64 * 1024
    # RLIMIT_FSIZE stands in for a full disk (no root needed): writes past it fail with EFBIG
    wrapper = (f"import os, resource, sys; resource.setrlimit(resource.RLIMIT_FSIZE, ({limit}, {limit})); "
               "os.execv(sys.argv[1], sys.argv[1:])")
    rec = launch([sys.executable, "-c", wrapper, *record_cmd(bag, topic, "--compression-format", "none",
                                                              "--chunk-size", "4096")], name="record")
    pub = probe.node.create_publisher(String, topic, QoSProfile(depth=100))
    wait_for(lambda: pub.get_subscription_count() >= 1, timeout=15, what="recorder to subscribe")
    time.sleep(0.3)
    i = 0
    while rec.alive() and i < 5000:
        pub.publish(String(data=f"{i:06d}" + "x" * 200))
        i += 1
        time.sleep(0.001)
    wait_for(lambda: not rec.alive(), timeout=20, what="recorder to stop on the full disk")
    assert rec.proc.returncode == 1, rec.log()
    log = rec.log()
    assert "recording stopped" in log and "free disk space" in log and "Traceback" not in log
    reader = BagReader(bag)
    stored = list(reader.messages())
    assert len(stored) > 100
    probe.node.destroy_publisher(pub)


def test_unknown_types_are_reported_and_the_rest_played(probe, launch, tmp_path):
    from std_msgs.msg import String

    w = BagWriter(tmp_path / "mixed")
    w.add_topic("/bag_test/known", "std_msgs/msg/String")
    w.add_topic("/bag_test/weird", "no_such_msgs/msg/Thing")
    for i in range(5):
        w.write("/bag_test/known", cdr_bytes("std_msgs/msg/String", i), 10**9 + i * 10**7, 0)
        w.write("/bag_test/weird", b"\x00\x01\x00\x00abcd", 10**9 + i * 10**7, 0)
    w.close()
    probe.subscribe("/bag_test/known", String, 100)
    play = launch([str(VENV_BIN / "itasc-play"), str(tmp_path / "mixed"), "--wait-for-subscribers", "10"],
                  name="play")
    assert play.proc.wait(timeout=60) == 3
    assert "no_such_msgs" in play.log() and "Traceback" not in play.log()
    assert same_payloads([d for _, d in probe.get("/bag_test/known")],
                         [cdr_bytes("std_msgs/msg/String", i) for i in range(5)])


@pytest.mark.skipif(not DEMO.exists(), reason="shared leg_tracker_demo bag not present")
def test_record_with_sim_time_stamps_messages_with_the_played_clock(launch, tmp_path):
    """play --clock drives /clock from the bag; record --use-sim-time stores that time as log time."""
    bag = tmp_path / "simtime"
    rec = launch(record_cmd(bag, "/scan", "--use-sim-time", "--progress-interval", "0"), name="record")
    play = launch([str(VENV_BIN / "itasc-play"), str(DEMO), "--topics", "/scan", "--clock", "100",
                   "--playback-duration", "1.0", "--rate", "2", "--delay", "1.5", "--wait-for-subscribers", "10"],
                  name="play")
    assert play.proc.wait(timeout=60) == 0, play.log()
    time.sleep(0.5)
    assert rec.stop() == 0, rec.log()
    start, _end = BagReader(DEMO).time_range()
    stored = list(BagReader(bag).messages())
    assert len(stored) >= 5
    # log times are the demo's 2014 bag time (within the clock's 10 ms tick), not this machine's wall clock
    assert all(start - 20_000_000 <= m.log_time_ns <= start + 1_100_000_000 for m in stored)
