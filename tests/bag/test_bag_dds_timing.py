"""The player's schedule over DDS: rate, start offset, loop, /clock and pause (real processes).

Its figures are wall-clock intervals, so the file runs with the machine to itself (``exclusive``).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import wait_for

sys.path.insert(0, str(Path(__file__).parent))
from contract_messages import cdr_bytes  # noqa: E402
from dds_probe import open_probe, same_payloads, timing_bag  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.exclusive]
VENV_BIN = Path(sys.executable).parent


@pytest.fixture(scope="module")
def probe():
    yield from open_probe()

def test_replay_timing_rate_and_start_offset(probe, launch, tmp_path):
    from std_msgs.msg import String

    rng = np.random.default_rng(3)
    intervals = list(rng.uniform(20, 80, size=30))
    times = timing_bag(tmp_path / "timing", intervals)
    topic = "/bag_test/timing"
    probe.subscribe(topic, String, 100)
    for rate, offset in [(1.0, 0.0), (2.0, 0.5)]:
        probe.clear()
        first = next(i for i, t in enumerate(times) if t >= times[0] + offset * 1e9)
        expected = times[first:]
        play = launch([str(VENV_BIN / "itasc-play"), str(tmp_path / "timing"), "--rate", str(rate),
                       "--start-offset", str(offset), "--wait-for-subscribers", "10"], name="play")
        assert play.proc.wait(timeout=60) == 0, play.log()
        got = probe.get(topic)
        sent = [cdr_bytes("std_msgs/msg/String", i) for i in range(first, len(times))]
        assert same_payloads([d for _, d in got], sent)
        # when the player wrote each message (the publisher's source timestamp), not when it arrived here:
        # the schedule is the player's; a sample DDS repaired on localhost arrived 260 ms late once and held
        # the ones behind it back (reliable, in order), which says nothing about the schedule
        written = probe.source_stamps(topic)
        wire_dt = np.diff(written) / 1e6
        bag_dt = np.diff(expected) / 1e6 / rate
        err = np.abs(wire_dt - bag_dt)
        # correctness of the schedule, with a tolerance generous enough for a loaded 2-core host
        assert np.median(err) < 10.0, (rate, err)
        assert err.max() < 100.0, (rate, err)
        # deadlines are absolute: the errors do not add up over the run (no drift). Measured against the
        # median lag, not the first message's: the first delivery can be late on its own (seen: 82 ms)
        lag = written / 1e6 - (np.asarray(expected) - expected[0]) / 1e6 / rate
        lag -= np.median(lag)
        assert abs(lag[-1]) < 60.0, (rate, lag)
        print(f"rate {rate}: interval error median {np.median(err):.2f} ms, max {err.max():.2f} ms")


def test_loop_clock_and_pause_service(probe, launch, tmp_path):
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String
    from std_srvs.srv import SetBool

    times = timing_bag(tmp_path / "loop", [50.0] * 9, topic="/bag_test/loop")
    probe.subscribe("/bag_test/loop", String, 100)
    clock_ticks: list[int] = []
    probe.node.create_subscription(
        Clock, "/clock", lambda m: clock_ticks.append(m.clock.sec * 1_000_000_000 + m.clock.nanosec),
        QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    client = probe.node.create_client(SetBool, "/itasc_play/pause")
    play = launch([str(VENV_BIN / "itasc-play"), str(tmp_path / "loop"), "--loop", "--clock", "50",
                   "--wait-for-subscribers", "10"], name="play")
    wait_for(lambda: probe.count("/bag_test/loop") >= 15, timeout=30, what="a second loop")
    assert client.wait_for_service(timeout_sec=10)

    def call(flag: bool) -> str:
        fut = client.call_async(SetBool.Request(data=flag))
        wait_for(fut.done, timeout=10, what="pause service reply")
        assert fut.result().success
        return fut.result().message

    assert "paused" in call(True)
    time.sleep(0.3)  # in-flight messages land
    n_paused, ticks_paused = probe.count("/bag_test/loop"), len(clock_ticks)
    time.sleep(0.6)
    assert probe.count("/bag_test/loop") == n_paused  # nothing is played while paused
    assert len(clock_ticks) > ticks_paused and len(set(clock_ticks[ticks_paused:])) == 1  # /clock stands still
    assert "playing" in call(False)
    wait_for(lambda: probe.count("/bag_test/loop") >= n_paused + 5, timeout=10, what="playback to resume")
    assert play.stop() == 0
    got = [d for _, d in probe.get("/bag_test/loop")]
    assert same_payloads(got[:20], [cdr_bytes("std_msgs/msg/String", i % 10) for i in range(20)])  # in order
    # /clock is bag time (a tick can fall just after the last message, before the loop restarts)
    assert times[0] <= min(clock_ticks) and max(clock_ticks) <= times[-1] + 100_000_000
