"""The solver drops into a cell that is not ours with only parameters changed.

The sim bridge plays a foreign cell: other joint names, one velocity controller per robot
(``/robot1/commands``, ``/robot2/commands``, 6 values each). The solver gets the same
``joint_names`` and ``command_topics`` and nothing else; real processes over DDS, lockstep,
everything recorded to a bag and checked from the file: both controllers commanded at every
period, and the guarded approach reaches contact with the workpiece.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import pytest
from conftest import CONFIG, run_quiet_sim, wait_for

from itasc_core.analysis.bag_reader import read_messages

pytestmark = [pytest.mark.ros, pytest.mark.slow]
BIN = Path(sys.executable).parent
FOREIGN = [f"joint_a{i}" for i in range(1, 7)] + [f"joint_b{i}" for i in range(1, 7)]
TOPICS = ["/robot1/commands", "/robot2/commands"]
CELL = ["-p", f"joint_names:=[{','.join(FOREIGN)}]", "-p", f"command_topics:=[{','.join(TOPICS)}]"]


def test_solver_runs_a_foreign_cell_from_parameters_only(launch, tmp_path: Path) -> None:
    bag = tmp_path / "foreign"
    rec = launch([str(BIN / "itasc-record"), "-o", str(bag), "/joint_states", *TOPICS, "/itasc/contact",
                  "--progress-interval", "0"], name="record")
    solver = launch([str(BIN / "itasc-solver"), "--ros-args", "--params-file", str(CONFIG / "solver.yaml"),
                     "-p", "use_sim_time:=true", *CELL], name="solver")
    wait_for(lambda: "solver ready" in solver.log(), timeout=120, what=f"the solver to start\n{solver.log()}")
    # the sim's wait counts its own topics' subscribers: the recorder takes the solver's commands from the start
    wait_for(lambda: all(f"recording {t} " in rec.log() for t in TOPICS), timeout=60,
             what="the recorder to subscribe to the commands", needs=(solver, rec))
    time.sleep(0.5)  # the readers' side of the match
    # the recorder takes /joint_states only: one subscriber (the solver) on the F/T and laser topics
    run_quiet_sim(launch, 12, solver, *CELL, "-p", "wait_for_subscribers:=1")
    time.sleep(1.0)  # the last commands reach the recorder
    assert rec.stop() == 0, rec.log()
    solver.stop()

    names, n_states, commands, contact = None, 0, {t: [] for t in TOPICS}, []
    for m in read_messages(bag, ["/joint_states", *TOPICS, "/itasc/contact"]):
        if m.topic == "/joint_states":
            names = list(m.msg.name)
            n_states += 1
        elif m.topic == "/itasc/contact":
            contact.append(bool(m.msg.data))
        else:
            commands[m.topic].append(list(m.msg.data))
    assert names == FOREIGN
    for topic, cmds in commands.items():
        assert all(len(c) == 6 for c in cmds), topic
        # lockstep: the sim advanced only on a command for both robots, one per joint state
        assert len(cmds) >= 0.95 * n_states, (topic, len(cmds), n_states)
    assert max(abs(v) for c in commands["/robot2/commands"] for v in c) > 1e-3  # robot 2 approached
    assert any(contact), f"no contact in 12 s of the guarded approach\n{solver.log()[-2000:]}"
