"""Malformed joint velocity commands reach a real sim bridge over DDS: each is refused, counted under its
key on ``/diagnostics`` and logged once, and the drives go on as without a command (braking to rest
``command_timeout`` after the last good one)."""

from __future__ import annotations

import math
import sys
import threading
import time
from pathlib import Path

import pytest
from conftest import CONFIG, wait_for
from fault_player import FaultPlayer, Row

pytestmark = [pytest.mark.ros, pytest.mark.slow]
SIM = [str(Path(sys.executable).parent / "itasc-sim-bridge"), "--ros-args", "--params-file", str(CONFIG / "sim.yaml"),
       "-p", "rates.camera1:=0.0", "-p", "rates.camera2:=0.0", "-p", "rates.scan:=0.0", "-p", "people_scenario:=none"]
TOPIC = "/joint_velocity_controller/commands"


def _command(values):
    from std_msgs.msg import Float64MultiArray

    return Float64MultiArray(data=[float(v) for v in values])


def test_every_malformed_command_is_refused_counted_and_the_drives_brake(launch) -> None:
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    sim = launch(SIM, name="sim_faults")
    player = FaultPlayer("sim_bridge: cell", {TOPIC: (Float64MultiArray, "reliable")})
    states: list[tuple[float, JointState]] = []
    player.node.create_subscription(JointState, "/joint_states", lambda m: states.append((time.monotonic(), m)), 100)
    try:
        wait_for(lambda: player.node.count_subscribers(TOPIC) > 0 and states, 60, what="the sim's command topic",
                 needs=(sim,))
        nan, inf = math.nan, math.inf
        rows = [
            Row("command_length", TOPIC, lambda: _command([0.1] * 5)),
            Row("command_length", TOPIC, lambda: _command([0.1] * 13)),
            Row("command_nonfinite", TOPIC, lambda: _command([0.1] * 11 + [nan])),
            Row("command_nonfinite", TOPIC, lambda: _command([inf] + [0.0] * 11)),
            Row("command_nonfinite", TOPIC, lambda: _command([0.0] * 5 + [-inf] + [0.0] * 6)),
        ]
        q0 = list(states[-1][1].position)
        player.play(rows)
        time.sleep(0.2)
        assert list(states[-1][1].position) == q0, "a refused command moved a joint"
        player.wait_counted(rows, needs=(sim,))
        assert int(player.diagnostics["commands_rejected"]) == 3 * len(rows)
        log = sim.log()
        for text in ("5 values, expected 12", "data[11] = nan"):
            assert log.count(text) == 1, (text, log.count(text), log[-3000:])

        # joint 1 moving, then only NaN commands: it brakes to rest as if no command came
        stop = threading.Event()
        good = [0.3] + [0.0] * 11
        for _ in range(30):
            player.send(TOPIC, _command(good))
            time.sleep(0.01)
        last_good = time.monotonic()

        def flood() -> None:
            while not stop.is_set():
                player.send(TOPIC, _command([nan] + [0.0] * 11))
                time.sleep(0.01)

        thread = threading.Thread(target=flood, daemon=True)
        thread.start()
        try:
            time.sleep(0.6)
            moving = [m for t, m in states if t > last_good - 0.05]
            assert moving and moving[0].velocity[0] > 0.0, "the good command did not move joint 1"
            # command_timeout 0.1 s and 0.3 / 4 rad/s^2 of braking, with slack for a loaded machine
            late = [m for t, m in states if t > last_good + 0.4]
            assert late and all(m.velocity[0] == 0.0 for m in late), [m.velocity[0] for m in late]
        finally:
            stop.set()
            thread.join(timeout=2)
        assert sim.alive(), sim.log()[-2000:]
    finally:
        player.close()
