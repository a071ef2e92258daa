"""Bag tools throughput on the experiment's full topic set at 2x the contract's default rates.

    .venv/bin/python benchmarks/bags.py [--duration 10] [--compression zstd]

A synthetic publisher process publishes every topic of the experiment
(docs/design.md; images 320x240 rgb8) at twice the default rates; a
real ``itasc-record`` process records it. Printed: published vs recorded per
topic (drops), record messages/s and MB/s, then ``itasc-play`` of that bag at
rate 1 into a second recorder (replay drops, schedule lateness) and at a high
rate with no subscribers (player throughput), then the write throughput of
our BagWriter and of the ``rosbags`` Writer on the same messages.
Not a test: it prints figures.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "bag"))
VENV_BIN = Path(sys.executable).parent

# topic, type, QoS kind, rate (Hz) = 2x the contract default; "once" topics are latched
TOPICS = [
    ("/joint_states", "sensor_msgs/msg/JointState", "reliable", 500),
    ("/joint_velocity_controller/commands", "std_msgs/msg/Float64MultiArray", "reliable", 500),
    ("/ft_sensor/wrench", "geometry_msgs/msg/WrenchStamped", "sensor", 500),
    ("/laser_distance/range", "sensor_msgs/msg/Range", "sensor", 100),
    ("/scan", "sensor_msgs/msg/LaserScan", "sensor", 50),
    ("/camera1/image_raw", "sensor_msgs/msg/Image", "sensor", 20),
    ("/camera1/camera_info", "sensor_msgs/msg/CameraInfo", "sensor", 20),
    ("/camera2/image_raw", "sensor_msgs/msg/Image", "sensor", 20),
    ("/camera2/camera_info", "sensor_msgs/msg/CameraInfo", "sensor", 20),
    ("/clock", "rosgraph_msgs/msg/Clock", "sensor", 500),
    ("/tf", "tf2_msgs/msg/TFMessage", "reliable", 100),
    ("/people/closest", "nav_msgs/msg/Odometry", "reliable", 50),
    ("/people/poses", "geometry_msgs/msg/PoseArray", "reliable", 50),
    ("/people/markers", "visualization_msgs/msg/MarkerArray", "reliable", 50),
    ("/contour/tangent", "geometry_msgs/msg/Vector3Stamped", "reliable", 20),
    ("/contour/path", "nav_msgs/msg/Path", "reliable", 20),
    ("/itasc/outputs", "std_msgs/msg/Float64MultiArray", "reliable", 500),
    ("/itasc/desired", "std_msgs/msg/Float64MultiArray", "reliable", 500),
    ("/itasc/uncertainty", "std_msgs/msg/Float64MultiArray", "reliable", 500),
    ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", "reliable", 2),
    ("/sim/ground_truth/people", "geometry_msgs/msg/PoseArray", "reliable", 50),
    ("/robot_description", "std_msgs/msg/String", "latched", 0),
    ("/itasc/contact", "std_msgs/msg/Bool", "latched", 0),
]
IMAGE = (320, 240)


def publisher_main(duration: float, wait_s: float) -> None:
    """Publish pre-serialised messages on absolute deadlines; print counts as JSON."""
    import rclpy
    from contract_messages import available_topics, cdr_bytes, message_class, qos_for
    from rclpy.node import Node

    have = {t for t, _, _ in available_topics()} | {"/camera1/image_raw", "/camera1/camera_info", "/itasc/outputs",
                                                    "/itasc/desired", "/itasc/uncertainty",
                                                    "/sim/ground_truth/people"}
    rclpy.init()
    node = Node("bag_bench_publisher")
    pubs = []
    for topic, ty, kind, rate in TOPICS:
        try:
            cls = message_class(ty)
        except (ImportError, AttributeError):
            continue
        if topic not in have:
            continue
        # a few distinct payloads per topic, serialised once (publishing bytes is what we measure)
        payloads = [cdr_bytes(ty, i, IMAGE) for i in range(4)]
        pubs.append([topic, node.create_publisher(cls, topic, qos_for(kind)), rate, payloads, 0])
    deadline = time.monotonic() + wait_s
    while time.monotonic() < deadline and not all(p[1].get_subscription_count() > 0 for p in pubs):
        time.sleep(0.05)
    for p in pubs:
        if p[2] == 0:
            p[1].publish(p[3][0])
            p[4] = 1
    time.sleep(0.2)
    t0 = time.monotonic()
    events = sorted((0.0, k) for k, p in enumerate(pubs) if p[2] > 0)
    import heapq

    heapq.heapify(events)
    nbytes = 0
    while events:
        t, k = heapq.heappop(events)
        if t >= duration:
            continue
        delay = t0 + t - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        p = pubs[k]
        data = p[3][p[4] % 4]
        p[1].publish(data)
        p[4] += 1
        nbytes += len(data)
        heapq.heappush(events, (t + 1.0 / p[2], k))
    elapsed = time.monotonic() - t0
    time.sleep(0.5)
    print(json.dumps({"counts": {p[0]: p[4] for p in pubs}, "bytes": nbytes, "elapsed": elapsed}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(10 + os.getpid() % 90))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def _counts(bag: Path) -> tuple[dict[str, int], int, int, int]:
    from itasc_core.bag.storage import BagReader

    r = BagReader(bag)
    counts: dict[str, int] = {}
    nbytes = 0
    first = last = None
    for m in r.messages():
        counts[m.topic] = counts.get(m.topic, 0) + 1
        nbytes += len(m.data)
        first = m.log_time_ns if first is None else first
        last = m.log_time_ns
    return counts, nbytes, first or 0, last or 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--compression", default="zstd", choices=["zstd", "lz4", "none"])
    ap.add_argument("--publisher", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.publisher:
        publisher_main(args.duration, wait_s=20.0)
        return 0

    env = _env()
    tmp = Path(tempfile.mkdtemp(prefix="itasc_bag_bench_"))
    try:
        names = [t for t, _, _, _ in TOPICS]
        bag = tmp / "record"
        rec = subprocess.Popen([str(VENV_BIN / "itasc-record"), "-o", str(bag), "--compression-format",
                                args.compression, "--progress-interval", "0", *names],
                               env=env, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        pub = subprocess.run([sys.executable, __file__, "--publisher", "--duration", str(args.duration)],
                             env=env, capture_output=True, text=True, timeout=args.duration + 120)
        time.sleep(1.0)
        _stop(rec)
        rec_log = rec.stdout.read().decode(errors="replace") if rec.stdout else ""
        published = json.loads(pub.stdout.strip().splitlines()[-1])
        counts, nbytes, first, last = _counts(bag)
        pub_total = sum(published["counts"].values())
        span = max(1e-9, (last - first) / 1e9)
        print(f"== record ({args.compression} chunks), {len(published['counts'])} topics, "
              f"{args.duration:.0f} s at 2x default rates")
        drops = 0
        for topic, n in published["counts"].items():
            got = counts.get(topic, 0)
            drops += max(0, n - got)
            print(f"  {topic:<38} published {n:>6}  recorded {got:>6}  dropped {max(0, n - got)}")
        size = sum(f.stat().st_size for f in bag.glob("*.mcap"))
        print(f"record: {sum(counts.values())} of {pub_total} messages ({drops} dropped), "
              f"{sum(counts.values()) / span:.0f} msg/s, {nbytes / 1e6 / span:.2f} MB/s of payload, "
              f"file {size / 1e6:.1f} MB (payload {nbytes / 1e6:.1f} MB)")
        if "Traceback" in rec_log or rec.returncode != 0:
            print("recorder log:\n" + rec_log[-2000:])

        # replay at rate 1 into a second recorder: does the replay lose anything?
        bag2 = tmp / "replayed"
        rec2 = subprocess.Popen([str(VENV_BIN / "itasc-record"), "-o", str(bag2), "--compression-format", "none",
                                 "--progress-interval", "0", *names], env=env, start_new_session=True,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(1.0)
        play = subprocess.run([str(VENV_BIN / "itasc-play"), str(bag), "--wait-for-subscribers", "20"],
                              env=env, capture_output=True, text=True, timeout=args.duration * 3 + 60)
        time.sleep(1.0)
        _stop(rec2)
        counts2, _, _, _ = _counts(bag2)
        lost = sum(max(0, n - counts2.get(t, 0)) for t, n in counts.items())
        print("== play, rate 1, into a second recorder")
        print("  " + play.stdout.strip().splitlines()[-1])
        print(f"  replayed bag holds {sum(counts2.values())} of {sum(counts.values())} messages ({lost} lost)")

        play_fast = subprocess.run([str(VENV_BIN / "itasc-play"), str(bag), "--rate", "1000"],
                                   env=env, capture_output=True, text=True, timeout=300)
        print("== play, rate 1000 (as fast as it goes), no subscribers")
        print("  " + play_fast.stdout.strip().splitlines()[-1])

        # in-process write throughput on the same messages: ours vs rosbags' Writer
        from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin
        from rosbags.rosbag2 import Writer as RosbagsWriter
        from rosbags.typesys import Stores, get_typestore

        from itasc_core.bag.storage import BagReader, BagWriter

        reader = BagReader(bag)
        topics = reader.topics()
        msgs = list(reader.messages())
        total = sum(len(m.data) for m in msgs)
        print(f"== write throughput, {len(msgs)} messages, {total / 1e6:.1f} MB in memory")
        for compression in ("none", "zstd", "lz4"):
            t0 = time.perf_counter()
            w = BagWriter(tmp / f"ours_{compression}", compression=compression)
            for t in topics.values():
                w.add_topic(t.name, t.type, t.offered_qos_profiles, t.type_description_hash)
            for m in msgs:
                w.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns)
            w.close()
            dt = time.perf_counter() - t0
            print(f"  itasc BagWriter ({compression:>4}): {len(msgs) / dt:>8.0f} msg/s {total / 1e6 / dt:>7.1f} MB/s")
        store = get_typestore(Stores.ROS2_JAZZY)
        if "tf2_msgs/msg/TFMessage" not in store.types:
            from rosbags.typesys import get_types_from_msg

            store.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms",
                                              "tf2_msgs/msg/TFMessage"))
        for comp_name, mode in (("none", None), ("zstd", CompressionMode.STORAGE)):
            t0 = time.perf_counter()
            w = RosbagsWriter(tmp / f"rosbags_{comp_name}", version=9, storage_plugin=StoragePlugin.MCAP)
            if mode is not None:
                # STORAGE = MCAP chunk compression, the same thing our writer does
                w.set_compression(mode, CompressionFormat.ZSTD)
            with w:
                conns = {t.name: w.add_connection(t.name, t.type, typestore=store) for t in topics.values()}
                for m in msgs:
                    w.write(conns[m.topic], m.log_time_ns, m.data)
            dt = time.perf_counter() - t0
            print(f"  rosbags Writer  ({comp_name:>4}): {len(msgs) / dt:>8.0f} msg/s {total / 1e6 / dt:>7.1f} MB/s")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
