"""The people_tracker node over real DDS: scans from this process, /people/* back with the scans' stamps."""

from __future__ import annotations

import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from conftest import CONFIG, VENV_BIN, wait_for  # noqa: E402
from tracker_synthetic import Walker, room, simulate  # noqa: E402

pytestmark = pytest.mark.ros

def _stamp(t: float):
    from builtin_interfaces.msg import Time

    sec = int(np.floor(t))
    return Time(sec=1000 + sec, nanosec=int(round((t - sec) * 1e9)))

def _to_float(stamp) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec

# /scan carried reliably with a history for the whole run (ROS 2's standard QoS overrides on the tracker's
# subscription): a dropped scan changes the background model and so everything after it. Seen once in a
# fresh clone with a best-effort /scan (depth 5): the closest person before t = 3.9 s was not the near
# walker (the tracker's first scans, first imports included, can take longer than the pacing; the replay
# tests saw single scans lost the same way).
SCAN_QOS = {"reliability": "reliable", "history": "keep_last", "depth": 400}


def test_node_tracks_a_walker_and_survives_bad_scans(launch):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PointStamped, PoseArray
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import LaserScan
    from visualization_msgs.msg import MarkerArray

    scene = room()
    # two walkers appear after the start-up phase, walk across and vanish at t = 6 s
    scene.walkers = [
        Walker([(2.5, -3.0), (2.5, 3.0)], speed=1.2, start=1.5, stop=6.0),
        Walker([(6.0, -3.0), (6.0, 3.0)], speed=1.2, start=1.5, stop=6.0),
    ]
    times, ranges, angles, truth = simulate(scene, duration=9.0)

    proc = launch(
        [
            str(VENV_BIN / "itasc-people-tracker"),
            "--ros-args",
            "--params-file",
            str(CONFIG / "tracker.yaml"),
            "-p",
            "scanner_pose:=[0.0, 0.0, 0.3, 0.0]",
            *[a for k, v in SCAN_QOS.items() for a in ("-p", f"qos_overrides./scan.subscription.{k}:={v}")],
        ],
        name="people_tracker",
    )
    rclpy.init()
    node = rclpy.create_node("tracker_test_client")
    got: dict[str, list] = {"poses": [], "closest": [], "markers": [], "diag": []}
    reliable = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(PoseArray, "/people/poses", got["poses"].append, reliable)
    node.create_subscription(Odometry, "/people/closest", got["closest"].append, reliable)
    node.create_subscription(MarkerArray, "/people/markers", got["markers"].append, reliable)
    node.create_subscription(DiagnosticArray, "/diagnostics", got["diag"].append, reliable)
    lossless = QoSProfile(depth=SCAN_QOS["depth"], history=HistoryPolicy.KEEP_LAST,
                          reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(LaserScan, "/scan", lossless)
    pub_ref = node.create_publisher(PointStamped, "/people/reference_point", reliable)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    stop = threading.Event()
    spinner = threading.Thread(target=lambda: [ex.spin_once(timeout_sec=0.05) for _ in iter(stop.is_set, True)])
    spinner.start()
    try:
        wait_for(lambda: pub.get_subscription_count() > 0 and node.count_publishers("/people/poses") > 0, 30.0,
                 what="the tracker node to come up")

        def scan(t: float, r: np.ndarray, inc: float = float(angles[1] - angles[0]), amin: float = float(angles[0]),
                 amax: float = float(angles[-1])) -> LaserScan:
            m = LaserScan()
            m.header.stamp = _stamp(t)
            m.header.frame_id = "laser_scanner"
            m.angle_min, m.angle_max, m.angle_increment = amin, amax, inc
            m.range_min, m.range_max = 0.05, 8.0
            m.ranges = [float(v) for v in r]
            return m

        sent = set()
        bad_at = {60: "nan", 61: "length", 62: "zero_inc", 63: "empty", 64: "negative"}
        for k, t in enumerate(times):
            r = ranges[k].copy()
            kind = bad_at.get(k)
            if kind == "nan":
                r[::3] = np.nan
                msg = scan(t, r)
            elif kind == "length":
                msg = scan(t, r[:-40])
            elif kind == "zero_inc":
                msg = scan(t, r, inc=0.0)
            elif kind == "empty":
                msg = scan(t, np.zeros(0))
            elif kind == "negative":
                r[100:140] = -1.0
                msg = scan(t, r)
            else:
                msg = scan(t, r)
            pub.publish(msg)
            sent.add(round(_to_float(msg.header.stamp), 6))
            if 4.0 <= t < 6.0 and k % 5 == 0:
                # from t = 4 s the solver's reference point sits at the far walker: it becomes the closest
                ref = PointStamped()
                ref.header.stamp = msg.header.stamp
                ref.header.frame_id = "world"
                ref.point.x, ref.point.y = 6.0, 0.0
                pub_ref.publish(ref)
            # the tracker keeps up with far more than this; the pacing keeps the reliable history short

            time.sleep(0.01)
        wait_for(lambda: any(m.action == 2 for ma in got["markers"] for m in ma.markers), 20.0,
                 what="a DELETE marker after the walker vanished")
        wait_for(lambda: len(got["diag"]) >= 3, 10.0, what="diagnostics")
        wait_for(lambda: any(_to_float(pa.header.stamp) >= 1000.0 + times[-1] - 1e-6 for pa in got["poses"]), 10.0,
                 what="the last scan tracked")
        # the scanner's clock starts again (a restarted sim): the first 4 s once more, no reference point
        again = {k: len(v) for k, v in got.items()}
        for k, t in enumerate(times[times < 4.0]):
            pub.publish(scan(t, ranges[k]))
            time.sleep(0.01)
        wait_for(lambda: any(2.0 <= _to_float(od.header.stamp) - 1000.0 for od in got["closest"][again["closest"]:])
                 and len(got["diag"]) - again["diag"] >= 2, 10.0, what="the restarted run's closest and diagnostics")
        assert proc.alive(), proc.log()
    finally:
        stop.set()
        spinner.join()
        node.destroy_node()
        rclpy.shutdown()

    log = proc.log()
    # a confirmed walker was tracked, near the truth, with the stamps of the scans
    tracked = [pa for pa in got["poses"] if pa.poses]
    assert len(tracked) > 50, f"only {len(tracked)} PoseArrays with persons"
    for pa in got["poses"]:
        assert pa.header.frame_id == "world"
        assert round(_to_float(pa.header.stamp), 6) in sent
    errs = []
    for pa in tracked:
        t = _to_float(pa.header.stamp) - 1000.0
        k = int(round(t * 25.0))
        for gt in truth[k].values():
            errs.append(min(np.hypot(p.position.x - gt[0], p.position.y - gt[1]) for p in pa.poses))
    assert errs and np.median(errs) < 0.15, f"median error {np.median(errs) if errs else None}"
    assert max(len(pa.poses) for pa in got["poses"]) == 2
    # closest: to closest_to (0, 0) = the near walker, then to the reference point = the far one
    before = [od for od in got["closest"] if _to_float(od.header.stamp) - 1000.0 < 3.9]
    after = [od for od in got["closest"] if 4.6 < _to_float(od.header.stamp) - 1000.0 < 5.9]
    assert before and all(abs(od.pose.pose.position.x - 2.5) < 0.3 for od in before)
    assert after and all(abs(od.pose.pose.position.x - 6.0) < 0.3 for od in after)
    # nobody after the walker vanished (plus the time to notice it): no phantom tracks from the bad scans
    late = [pa for pa in got["poses"] if _to_float(pa.header.stamp) - 1000.0 > 7.5]
    assert late and all(len(pa.poses) == 0 for pa in late)

    od = after[-1]
    assert od.header.frame_id == "world" and od.child_frame_id.startswith("person_")
    assert round(_to_float(od.header.stamp), 6) in sent
    cov = np.array(od.pose.covariance).reshape(6, 6)
    assert 0 < cov[0, 0] < 1.0 and 0 < cov[1, 1] < 1.0
    assert np.all(np.isfinite(np.array(od.twist.covariance)))
    assert abs(od.twist.twist.linear.y) > 0.5  # walking along +y at 1.2 m/s

    # the restarted run: diagnostics on its own clock, and the first run's reference point is not taken for
    # the new run's (its age there would be negative): the closest is to closest_to, the near walker again
    restarted = got["closest"][again["closest"]:]
    assert restarted and all(abs(od.pose.pose.position.x - 2.5) < 0.3 for od in restarted), \
        [round(od.pose.pose.position.x, 2) for od in restarted]
    assert all(_to_float(d.header.stamp) - 1000.0 < 4.0 for d in got["diag"][again["diag"]:])
    assert "time jumped back" in log
    got["diag"] = got["diag"][:again["diag"]]  # the counts below are the first run's

    ids = {m.id for ma in got["markers"] for m in ma.markers if m.action == 0}
    deleted = {m.id for ma in got["markers"] for m in ma.markers if m.action == 2}
    assert deleted and deleted <= ids
    assert all(m.ns == "tracks" for ma in got["markers"] for m in ma.markers)
    assert int(od.child_frame_id.split("_")[1]) in ids

    # each bad scan was reported, none killed the node
    for text in ("unusable ranges", "ranges do not match the angles", "unusable scan angles", "empty scan"):
        assert text in log, f"no warning containing {text!r} in the node's log:\n{log}"
    keys = {kv.key: kv.value for kv in got["diag"][-1].status[0].values}
    assert int(keys["warnings_total"]) >= 4
    for key in ("unusable_ranges", "ranges_do_not_match_the_angles", "unusable_scan_angles", "empty_scan"):
        assert int(keys.get(f"warnings.{key}", 0)) >= 1, keys  # each kind counted, though the log is throttled
    assert got["diag"][-1].status[0].name == "people_tracker"


def test_node_help_and_bad_parameters(ros_env):
    import subprocess

    exe = str(VENV_BIN / "itasc-people-tracker")
    done = subprocess.run([exe, "--help"], env=ros_env, capture_output=True, text=True, timeout=30)
    assert done.returncode == 0 and "/people/closest" in done.stdout
    done = subprocess.run(
        [exe, "--ros-args", "-p", "scanner_pose:=[1.0, 2.0]"], env=ros_env, capture_output=True, text=True, timeout=30
    )
    assert done.returncode == 2
    assert "scanner_pose = [x, y, z, yaw]" in done.stderr
    for bad, says in (("[1.0, 2.0]", "triples"), ("[0.0, 0.0, -0.5]", "r > 0")):
        done = subprocess.run(
            [exe, "--ros-args", "-p", f"ignore_regions:={bad}"], env=ros_env, capture_output=True, text=True,
            timeout=30,
        )
        assert done.returncode == 2, done.stderr
        assert "ignore_regions" in done.stderr and says in done.stderr, done.stderr
