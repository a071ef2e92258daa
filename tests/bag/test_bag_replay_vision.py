"""Deterministic replay: the contour estimator rerun on a recorded experiment
gives the same /contour/tangent as live, per image stamp.

Live: the sim bridge's camera 2 feeds the estimator while ``record`` captures
the images, camera info, /clock, /itasc/contact and the estimator's output.
Replay: those inputs are played from the bag into a fresh estimator.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import pytest
from conftest import CONFIG, wait_for

from itasc_core.bag.storage import BagReader

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.exclusive]
VENV_BIN = Path(sys.executable).parent
# The estimator keeps only the newest image (it drops frames when it is slower than the camera),
# so live and replay see the same frames only when neither run is short of time: the sim runs
# at a fraction of real time and the replay at the same rate.
RTF = 0.5
INPUTS = ["/camera2/image_raw", "/camera2/camera_info", "/clock", "/itasc/contact"]


def _tangents(bag: Path) -> dict[int, tuple[float, float, float]]:
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.serialization import deserialize_message

    out = {}
    for m in BagReader(bag).messages(topics={"/contour/tangent"}):
        t = deserialize_message(m.data, Vector3Stamped)
        out[t.header.stamp.sec * 1_000_000_000 + t.header.stamp.nanosec] = (t.vector.x, t.vector.y, t.vector.z)
    return out


def images_stamps(bag: Path) -> set[int]:
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import Image

    out = set()
    for m in BagReader(bag).messages(topics={"/camera2/image_raw"}):
        h = deserialize_message(m.data, Image).header
        out.add(h.stamp.sec * 1_000_000_000 + h.stamp.nanosec)
    return out


# A recorder whose subscription the estimator discovered late (seen: 2 s on a loaded 2-core machine)
# would miss the first tangents; a transient-local output with a history for the whole run (ROS 2's
# standard QoS override parameters) reaches it anyway, in order.
LOSSLESS_OUTPUT = {"reliability": "reliable", "durability": "transient_local", "history": "keep_last", "depth": 400}


def _vision(launch, name: str):
    return launch([str(VENV_BIN / "itasc-contour-estimator"), "--ros-args", "--params-file",
                   str(CONFIG / "vision.yaml"), "-p", "use_sim_time:=true", "-p", "publish_debug_image:=false",
                   *[a for k, v in LOSSLESS_OUTPUT.items()
                     for a in ("-p", f"qos_overrides./contour/tangent.publisher.{k}:={v}")]],
                  name=name)


def test_contour_estimator_replay_equals_live(launch, tmp_path):
    pytest.importorskip("itasc_contour_vision.node")
    pytest.importorskip("itasc_sim_bridge.node")
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Image
    from std_msgs.msg import Bool

    live, replay = tmp_path / "live", tmp_path / "replay"
    rec = launch([str(VENV_BIN / "itasc-record"), "-o", str(live), *INPUTS, "/contour/tangent",
                  "--progress-interval", "0"], name="record_live")
    vision = _vision(launch, "vision_live")
    sim = launch([str(VENV_BIN / "itasc-sim-bridge"), "--duration", "120", "--ros-args", "--params-file",
                  str(CONFIG / "sim.yaml"), "-p", "people_scenario:=none", "-p", "rates.camera1:=0.0",
                  "-p", "rates.scan:=0.0", "-p", f"real_time_factor:={RTF}"], name="sim_bridge")
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("vision_replay_test", context=ctx)
    try:
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        pub = node.create_publisher(Bool, "/itasc/contact", latched)
        wait_for(lambda: all(f"recording {t} " in rec.log() for t in ["/camera2/image_raw", "/itasc/contact"]),
                 timeout=120, what=f"recorder to subscribe\n{rec.log()[-1000:]}\n{sim.log()[-1000:]}")
        # the estimator must have matched /itasc/contact too, or it would see contact later than the bag says
        wait_for(lambda: pub.get_subscription_count() >= 2, timeout=60, what="estimator to subscribe to contact")
        # Contact halfway between two images, with images already flowing: the estimator initialises on the
        # first image after contact, with the one before as the motion cue's reference, and the recorder and
        # the estimator must agree which images those are. Published before the sim's first image, or within
        # milliseconds of one, the two could order contact and image differently (seen on a loaded machine).
        arrivals: list[float] = []
        node.create_subscription(Image, "/camera2/image_raw", lambda _m: arrivals.append(time.monotonic()),
                                 QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        period = 0.1 / RTF  # camera 2 at 10 Hz of sim time
        deadline = time.monotonic() + 120
        while len(arrivals) < 5 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        n0 = len(arrivals)
        while len(arrivals) == n0 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.005)
        assert len(arrivals) > n0 >= 5, f"no images from the sim\n{sim.log()[-1000:]}"
        time.sleep(max(0.0, arrivals[-1] + 0.5 * period - time.monotonic()))
        pub.publish(Bool(data=True))
        wait_for(lambda: "recording /contour/tangent " in rec.log(), timeout=60, what="estimator output")
        time.sleep(8.0)  # ~25 images in contact (10 Hz of sim time)
        assert sim.alive() and vision.alive(), vision.log()[-2000:]
        assert rec.stop() == 0, rec.log()
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    sim.stop()
    vision.stop()

    live_t = _tangents(live)
    images = {m.log_time_ns for m in BagReader(live).messages(topics={"/camera2/image_raw"})}
    assert len(live_t) >= 10, len(live_t)

    vision2 = _vision(launch, "vision_replay")
    rec2 = launch([str(VENV_BIN / "itasc-record"), "-o", str(replay), "/contour/tangent",
                   "--progress-interval", "0"], name="record_replay")
    play = launch([str(VENV_BIN / "itasc-play"), str(live), "--topics", *INPUTS, "--rate", str(RTF),
                   "--wait-for-subscribers", "30", "--delay", "2.0"], name="play")
    assert play.proc.wait(timeout=300) == 0, play.log()
    time.sleep(1.5)
    assert rec2.stop() == 0, rec2.log()
    assert vision2.alive(), vision2.log()[-2000:]
    replay_t = _tangents(replay)

    common = sorted(set(live_t) & set(replay_t))
    print(f"live {len(live_t)} tangents from {len(images)} images, replay {len(replay_t)}, common {len(common)}")
    assert len(common) >= 0.9 * len(live_t), (len(common), len(live_t), len(replay_t))
    assert set(replay_t) <= set(live_t) | images_stamps(live)
    for stamp in common:
        a, b = live_t[stamp], replay_t[stamp]
        assert max(abs(x - y) for x, y in zip(a, b, strict=True)) < 1e-9, (stamp, a, b)
