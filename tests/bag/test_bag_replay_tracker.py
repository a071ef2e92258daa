"""Deterministic replay: the people tracker rerun on a recorded experiment
gives the same outputs as live, per scan stamp.

"Live": the shared leg_tracker_demo scans are played into a tracker while
``record`` captures /scan and the tracker's outputs. "Replay": /scan of that
recorded bag is played into a fresh tracker. Outputs are compared per header
stamp (every output carries the stamp of its scan).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import pytest
import yaml
from conftest import LEG_TRACKER_DEMO, wait_for

from itasc_core.bag.storage import BagReader

pytestmark = [pytest.mark.ros, pytest.mark.slow]
VENV_BIN = Path(sys.executable).parent
DEMO = LEG_TRACKER_DEMO
OUTPUTS = ["/people/poses", "/people/closest"]
SECONDS = 10.0  # of the demo bag: the background start-up (25 scans) and people walking in
# Half speed: the tracker's first scans (imports, first allocations) take longer than the 100 ms
# between scans, and a dropped scan changes the background model, hence everything after it.
RATE = 2.0  # lossless QoS: every scan reaches the tracker however fast it is played
# A dropped scan changes everything after it, and a missed output hides one, so both runs carry
# /scan and the compared outputs reliably, transient-local, with a history that holds the whole run
# (ROS 2's standard QoS overrides: on the player, and as qos_overrides parameters of the tracker).
# Seen without: a best-effort /scan lost single scans under load, and endpoints discovered late (2 s
# on a loaded 2-core machine) missed the first scans or outputs; a late reader now gets them, in order.
HISTORY = 400
LOSSLESS = {"reliability": "reliable", "durability": "transient_local", "history": "keep_last", "depth": HISTORY}


def _by_stamp(bag: Path, topic: str, cls) -> dict[int, object]:
    from rclpy.serialization import deserialize_message

    out = {}
    for m in BagReader(bag).messages(topics={topic}):
        msg = deserialize_message(m.data, cls)
        out[msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec] = msg
    return out


def _run_tracker_on(launch, bag: Path, out: Path, record_scan: bool, name: str, extra: list[str]) -> None:
    qos_file = out.parent / f"scan_qos_{name}.yaml"
    qos_file.write_text(yaml.safe_dump({"/scan": LOSSLESS}))
    overrides = [("/scan", "subscription")] + [(t, "publisher") for t in OUTPUTS]
    tracker = launch([str(VENV_BIN / "itasc-people-tracker"), "--ros-args",
                      *[a for topic, end in overrides for k, v in LOSSLESS.items()
                        for a in ("-p", f"qos_overrides.{topic}.{end}.{k}:={v}")]],
                     name=f"tracker_{name}")
    topics = OUTPUTS + (["/scan"] if record_scan else [])
    rec = launch([str(VENV_BIN / "itasc-record"), "-o", str(out), *topics, "--progress-interval", "0"],
                 name=f"record_{name}")
    wait_for(lambda: all(f"recording {t} " in rec.log() for t in OUTPUTS), timeout=60,
             what="the recorder to subscribe to the tracker's outputs")
    time.sleep(0.5)  # subscription matching
    play = launch([str(VENV_BIN / "itasc-play"), str(bag), "--topics", "/scan", *extra,
                   "--qos-profile-overrides-path", str(qos_file),
                   "--wait-for-subscribers", "15", "--delay", "1.5"], name=f"play_{name}")
    assert play.proc.wait(timeout=SECONDS / RATE + 60) == 0, play.log()
    time.sleep(1.5)  # the last outputs reach the recorder
    assert rec.stop() == 0, rec.log()
    assert tracker.alive(), tracker.log()
    tracker.stop()


@pytest.mark.skipif(not DEMO.exists(), reason="shared leg_tracker_demo bag not present")
def test_tracker_replay_equals_live(launch, tmp_path):
    pytest.importorskip("itasc_people_tracker.node")
    from geometry_msgs.msg import PoseArray
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import LaserScan

    live = tmp_path / "live"
    replay = tmp_path / "replay"
    _run_tracker_on(launch, DEMO, live, record_scan=True, name="live",
                    extra=["--playback-duration", str(SECONDS), "--rate", str(RATE)])
    scans = [m for m in BagReader(live).messages(topics={"/scan"})]
    assert len(scans) >= 0.95 * SECONDS * 10  # the live experiment has (nearly) all scans
    # the live bag's receive times already run at RATE and are played at RATE again: the lossless QoS
    # queues what a fresh tracker's slow first scans (imports, first allocations) leave waiting
    _run_tracker_on(launch, live, replay, record_scan=False, name="replay", extra=["--rate", str(RATE)])

    live_poses = _by_stamp(live, "/people/poses", PoseArray)
    replay_poses = _by_stamp(replay, "/people/poses", PoseArray)
    scan_stamps = sorted(_by_stamp(live, "/scan", LaserScan))
    # one output per input, none dropped, live and replay
    for run, poses in (("live", live_poses), ("replay", replay_poses)):
        missed = [i for i, s in enumerate(scan_stamps) if s not in poses]
        assert not missed and len(poses) == len(scan_stamps), f"{run}: no output for scans {missed}"
    n_people = 0
    for stamp, a in live_poses.items():
        b = replay_poses[stamp]
        assert len(a.poses) == len(b.poses), stamp
        for pa, pb in zip(a.poses, b.poses, strict=True):
            assert abs(pa.position.x - pb.position.x) < 1e-9 and abs(pa.position.y - pb.position.y) < 1e-9
        n_people += len(a.poses)
    assert n_people > 0, "nobody was tracked in the compared part of the demo"
    live_closest = _by_stamp(live, "/people/closest", Odometry)
    replay_closest = _by_stamp(replay, "/people/closest", Odometry)
    assert set(live_closest) == set(replay_closest)
    for stamp, a in live_closest.items():
        b = replay_closest[stamp]
        assert a.child_frame_id == b.child_frame_id
        assert abs(a.pose.pose.position.x - b.pose.pose.position.x) < 1e-9
        assert abs(a.twist.twist.linear.y - b.twist.twist.linear.y) < 1e-9
        assert max(abs(x - y) for x, y in zip(a.pose.covariance, b.pose.covariance, strict=True)) < 1e-9
    print(f"replay equals live on {len(live_poses)} scans, {n_people} person detections, "
          f"{len(live_closest)} closest-person outputs")
