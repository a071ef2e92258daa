"""Deterministic replay of the solver , in its mode that steps once per /joint_states.

"Live": the sim bridge (lockstep) and the solver run together while ``record``
captures everything. "Replay": the recorded joint states and sensor messages
are played into a fresh solver. Its commands must equal the live ones, step by
step, within float noise: the solver uses, at the joint state stamped t, the
messages stamped before t in stamp order, whatever order DDS delivered them in.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import CONFIG, wait_for

from itasc_core.bag.storage import BagReader

pytestmark = [pytest.mark.ros, pytest.mark.slow]
BIN = Path(sys.executable).parent
INPUTS = ["/joint_states", "/ft_sensor/wrench", "/laser_distance/range"]
COMMANDS = "/joint_velocity_controller/commands"
# The replay carries the inputs and the commands losslessly (ROS 2's standard QoS overrides: on the
# player, and as qos_overrides parameters of the solver): best-effort wrenches and ranges can be lost
# under load, and an endpoint discovered late (seen: 2 s on a loaded 2-core machine) would miss the
# first messages; reliable transient-local streams with a history for the whole run reach it in order.
LOSSLESS = {"reliability": "reliable", "durability": "transient_local", "history": "keep_last", "depth": 3000}
SOLVER = [str(BIN / "itasc-solver"), "--ros-args", "--params-file", str(CONFIG / "solver.yaml"),
          "-p", "use_sim_time:=true", "-p", "step_on_joint_states:=true"]
REPLAY_SOLVER = SOLVER + [a for topic, end in [(t, "subscription") for t in INPUTS] + [(COMMANDS, "publisher")]
                          for k, v in LOSSLESS.items() for a in ("-p", f"qos_overrides.{topic}.{end}.{k}:={v}")]


def _commands(bag: Path) -> np.ndarray:
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Float64MultiArray

    return np.array([deserialize_message(m.data, Float64MultiArray).data
                     for m in BagReader(bag).messages(topics={COMMANDS})])


def _solver_up(launch, name: str, command: list[str]):
    solver = launch(command, name=name)
    wait_for(lambda: "solver ready" in solver.log(), timeout=120, what="the solver to start")
    time.sleep(2.0)  # discovery: its subscriptions matched before the first message
    return solver


def test_solver_replay_equals_live(launch, tmp_path: Path) -> None:
    live, replay = tmp_path / "live", tmp_path / "replay"
    rec = launch([str(BIN / "itasc-record"), "-o", str(live), *INPUTS, COMMANDS, "--progress-interval", "0"],
                 name="record_live")
    solver = _solver_up(launch, "solver_live", SOLVER)
    sim = launch([str(BIN / "itasc-sim-bridge"), "--duration", "6", "--ros-args", "--params-file",
                  str(CONFIG / "sim.yaml"), "-p", "lockstep:=true", "-p", "real_time_factor:=0.0",
                  # the recorder learns the topics from the graph once the sim is up: time 0 waits for it
                  # and the solver, so the bag holds every input the live solver used
                  "-p", "wait_for_subscribers:=2",
                  "-p", "people_scenario:=none", "-p", "rates.camera1:=0.0", "-p", "rates.camera2:=0.0",
                  "-p", "rates.scan:=0.0"], name="sim")
    wait_for(lambda: not sim.alive(), timeout=600, what="the sim to finish its 6 s", needs=(solver,))
    time.sleep(1.0)
    assert rec.stop() == 0, rec.log()
    solver.stop()

    rec2 = launch([str(BIN / "itasc-record"), "-o", str(replay), COMMANDS, "--progress-interval", "0"],
                  name="record_replay")
    solver2 = _solver_up(launch, "solver_replay", REPLAY_SOLVER)
    wait_for(lambda: f"recording {COMMANDS} " in rec2.log(), timeout=60, what="the recorder to subscribe")
    # --delay: seeing the solver's subscriptions is not yet the end of matching; --rate 0.5: "a replay rate
    # where no input is dropped" (at the live pace the solver's joint-state queue overflowed once on a loaded
    # machine)
    qos_file = tmp_path / "inputs_qos.yaml"
    qos_file.write_text(yaml.safe_dump(dict.fromkeys(INPUTS, LOSSLESS)))
    play = launch([str(BIN / "itasc-play"), str(live), "--topics", *INPUTS, "--wait-for-subscribers", "15",
                   "--qos-profile-overrides-path", str(qos_file),
                   "--delay", "2.0", "--rate", "0.5"], name="play")
    assert play.proc.wait(timeout=600) == 0, play.log()
    time.sleep(1.5)
    assert rec2.stop() == 0, rec2.log()
    assert solver2.alive(), solver2.log()

    a, b = _commands(live), _commands(replay)
    n_js = sum(1 for _ in BagReader(live).messages(topics={"/joint_states"}))
    # the sim waited for the solver and the recorder: live answered every recorded joint state, and so did
    # the replay; step k of one is step k of the other
    assert len(a) == n_js and len(b) == n_js, (len(a), len(b), n_js)
    diff = np.abs(a - b).max(axis=1)
    first = int(np.argmax(diff > 1e-9))
    assert diff.max() < 1e-9, f"replay differs from step {first} of {n_js} on (max difference {diff.max():.3g})"
    assert np.abs(a).max() > 1e-3  # the robots really moved (not a comparison of zeros)
