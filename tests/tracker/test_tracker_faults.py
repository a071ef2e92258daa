"""Malformed inputs reach a real people_tracker process over DDS: each is refused (or, for single beams,
treated as missing), counted under its key on ``/diagnostics``, logged once, and the node keeps tracking.

A player in this process streams good scans at 25 Hz stamped with the wall clock (the tracker's clock),
and, the stream paused, sends each malformed scan, reference point, joint state and URDF three times.
"""

from __future__ import annotations

import math
import time

import pytest
from conftest import CONFIG, VENV_BIN, wait_for
from fault_player import FaultPlayer, Row, point, stamp_msg

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def _scan(stamp: float, n: int = 361, frame: str = "laser_scanner", **fields):
    from sensor_msgs.msg import LaserScan

    m = LaserScan()
    m.header.stamp = stamp_msg(stamp)
    m.header.frame_id = frame
    m.angle_min, m.angle_max, m.angle_increment = -math.pi / 2, math.pi / 2, math.pi / 360
    m.range_min, m.range_max = 0.05, 8.0
    m.ranges = [5.0] * n
    for k, v in fields.items():
        setattr(m, k, v)
    return m


def _joint_state(names, positions):
    from sensor_msgs.msg import JointState

    m = JointState()
    m.header.stamp = stamp_msg(time.time())
    m.name, m.position = list(names), [float(v) for v in positions]
    return m


def test_every_malformed_input_is_refused_counted_and_logged_once(launch) -> None:
    from geometry_msgs.msg import PointStamped
    from sensor_msgs.msg import JointState, LaserScan
    from std_msgs.msg import String

    from itasc_core.description.cell import build_cell_urdf, joint_names, nominal_posture

    tracker = launch([str(VENV_BIN / "itasc-people-tracker"), "--ros-args", "--params-file",
                      str(CONFIG / "tracker.yaml")], name="people_tracker")
    player = FaultPlayer("people_tracker", {"/scan": (LaserScan, "sensor"),
                                            "/people/reference_point": (PointStamped, "reliable"),
                                            "/joint_states": (JointState, "sensor"),
                                            "/robot_description": (String, "latched")})
    try:
        wait_for(lambda: player.node.count_subscribers("/scan") > 0, 30, what="the tracker's /scan", needs=(tracker,))
        player.stream(lambda: player.send("/scan", _scan(time.time())), 0.04)  # the scanner at 25 Hz
        player.send("/robot_description", String(data=build_cell_urdf()))
        wait_for(lambda: "robot mask:" in tracker.log(), 30, what="the robot mask", needs=(tracker,))
        names, q = joint_names(), list(nominal_posture())
        wait_for(lambda: player.n_diagnostics > 0, 30, what="the first /diagnostics", needs=(tracker,))

        t_last = {}

        def last_good() -> float:  # a good scan the tracker takes; the duplicates and the old ones follow it
            t_last["t"] = time.time()
            player.send("/scan", _scan(t_last["t"]))
            time.sleep(0.2)
            return t_last["t"]

        nan, ref = math.nan, "/people/reference_point"
        rows = [
            Row("scan_frame", "/scan", lambda: _scan(time.time(), frame="base_link")),
            Row("scan_stamp_ahead", "/scan", lambda: _scan(time.time() + 5.0)),
            Row("scan_stamp_duplicate", "/scan", lambda: _scan(t_last["t"])),
            Row("scan_stamp_old", "/scan", lambda: _scan(t_last["t"] - 0.3)),
            Row("ranges_do_not_match_the_angles", "/scan", lambda: _scan(time.time(), n=300)),
            Row("unusable_scan_angles", "/scan", lambda: _scan(time.time(), angle_increment=nan)),
            Row("unusable_scan_angles", "/scan", lambda: _scan(time.time(), angle_max=math.inf)),
            Row("unusable_range_max", "/scan", lambda: _scan(time.time(), range_max=nan)),
            Row("empty_scan", "/scan", lambda: _scan(time.time(), n=0)),
            # single beams: NaN (invalid) and negative are missing beams, the scan is used
            Row("unusable_ranges", "/scan", lambda: _scan(time.time(), ranges=[5.0] * 360 + [nan])),
            Row("unusable_ranges", "/scan", lambda: _scan(time.time(), ranges=[-1.0] + [5.0] * 360)),
            Row("reference_point_not_finite", ref, lambda: point(nan, 0.0, "world", time.time())),
            Row("reference_point_frame", ref, lambda: point(1.0, 0.0, "laser_scanner", time.time())),
            Row("joint_states_length", "/joint_states", lambda: _joint_state(names, q[:-1])),
            Row("joint_states_nonfinite", "/joint_states", lambda: _joint_state(names, [nan] + q[1:])),
            Row("joint_states_names", "/joint_states", lambda: _joint_state([f"other_{n}" for n in names], q)),
            Row("joint_states_names", "/joint_states", lambda: _joint_state([names[0]] * len(q), q)),
            Row("robot_description", "/robot_description", lambda: String(data="<robot name='broken'>")),
        ]

        player.play(rows, before=lambda row: row.key in ("scan_stamp_duplicate", "scan_stamp_old") and last_good())
        player.wait_counted(rows, needs=(tracker,))
        log = tracker.log()
        for text in ("in frame 'base_link'", "ahead of the clock", "(a duplicate)", "before the last one taken",
                     "first ranges[360] = nan", "unusable scan angles: angle_increment nan",
                     "reference_point x = nan", "must be in 'world', got 'laser_scanner'",
                     "non-finite position robot1_joint_1 = nan", "cannot use the URDF"):
            assert log.count(text) == 1, (text, log.count(text), log[-3000:])
        assert tracker.alive()
        # still tracking: good scans are taken after all the bad ones
        total = int(player.diagnostics["scans_total"])
        wait_for(lambda: int(player.diagnostics["scans_total"]) > total, 5, what="more scans taken")
    finally:
        player.close()
