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

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.exclusive]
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


#: a posture that a held-out cell's robots reached (benchmarks/scenarios.py, seed 103) where PyBullet's
#: TinyRenderer does not finish camera 2's frame (it loops for minutes: the camera inside a body)
HANGING_POSTURE = [2.5199126073233495, 1.985023014106947, -0.12322165040659111, 4.026244896000783,
                   -1.93991996496768, 5.802785115956957, -0.04435513047200485, 1.6992996526628705,
                   -0.996725807552151, -1.1193128433411366, 1.2376142071313905, -4.5104526415667765]


def test_a_frame_the_renderer_never_finishes_is_dropped_and_the_sim_runs_on(launch, tmp_path, ros_env) -> None:
    """Camera 2's render process stuck on a frame: after the render timeout the sim drops the frame,
    restarts the process, logs and counts it, and its clock runs on at real time."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    import scenarios
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Image

    config = scenarios.write_config(scenarios.draw_cell(103), tmp_path / "cell")
    posture = "[" + ", ".join(repr(v) for v in HANGING_POSTURE) + "]"
    sim = launch([str(Path(sys.executable).parent / "itasc-sim-bridge"), "--ros-args", "--params-file",
                  str(config / "sim.yaml"), "-p", "rates.camera1:=0.0", "-p", "people_scenario:=none",
                  "-p", f"initial_posture:={posture}"], name="sim_render_hang",
                 env={**ros_env, "ITASC_CONFIG_DIR": str(config)})
    player = FaultPlayer("sim_bridge: cell", {})
    clock: list[float] = []
    from rclpy.qos import qos_profile_sensor_data

    player.node.create_subscription(Clock, "/clock", lambda m: clock.append(m.clock.sec + 1e-9 * m.clock.nanosec),
                                    qos_profile_sensor_data)
    # someone looks at camera 2 (a lazy camera renders only then)
    player.node.create_subscription(Image, "/camera2/image_raw", lambda m: None, qos_profile_sensor_data)
    try:
        wait_for(lambda: "not rendered in" in sim.log(), 60, what="the render timeout", needs=(sim,))
        t0 = clock[-1]
        time.sleep(2.0)
        assert clock[-1] - t0 >= 1.5, "the sim's clock stopped with the renderer"
        wait_for(lambda: int(player.diagnostics.get("warnings.render_timeouts.camera2", 0)) >= 1, 15,
                 what="the timeout counted on /diagnostics", needs=(sim,))
        assert sim.alive()
    finally:
        player.close()
