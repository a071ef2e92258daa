"""The sim restarted under a running solver: the solver resets its task as a fresh start would.

Real processes over DDS: the sim bridge of the paper's cell (lockstep, no people, cameras or scans), the
solver (config/solver.yaml: it steps on its 250 Hz timer, on sim time) and a recorder (receive times, so
both runs stay in the order they happened). The guarded approach makes contact, the sim is SIGKILLed and
started again, its /clock from 0. The solver must say so once, command nothing but zeros until it has taken
a joint state of the new cell (the timer runs on the new /clock from its first message, while the solver
still holds the old cell's state: the window starts at the new sim's first joint state and ends when the
reset task publishes ``/itasc/contact`` false), tare the F/T sensor again and make contact again from the
guarded approach, with no negative age on its ``/diagnostics``.
"""

from __future__ import annotations

import re
import signal
from pathlib import Path

import numpy as np
import pytest
from conftest import CONFIG, QUIET_CELL, VENV_BIN, NodeProcess, wait_for

from itasc_core.analysis.bag_reader import read_messages
from itasc_core.nodes.shell import CLOCK_RESTART

pytestmark = [pytest.mark.ros, pytest.mark.slow]
COMMANDS = "/joint_velocity_controller/commands"
#: a duration [ms or s] with a minus sign in a diagnostics text ("-9990 ms old", "silent for -9.9 s")
NEGATIVE_AGE = re.compile(r"-\d+(\.\d+)?\s*(ms|s)\b")


@pytest.fixture(scope="module")
def restart_run(ros_env: dict[str, str], tmp_path_factory: pytest.TempPathFactory):
    """One run: contact, the sim killed and started again, contact again; the solver's log and the bag."""
    tmp = tmp_path_factory.mktemp("cell_restart")
    env = {**ros_env, "ROS_HOME": str(tmp / "ros_home")}  # the kept F/T bias: this run's own
    started: list[NodeProcess] = []

    def launch(cmd: list[str], name: str) -> NodeProcess:
        p = NodeProcess(cmd, env, tmp / f"{name}.log")
        started.append(p)
        return p

    bag = tmp / "bag"
    sim_cmd = [str(VENV_BIN / "itasc-sim-bridge"), "--duration", "60", "--ros-args", "--params-file",
               str(CONFIG / "sim.yaml"), *QUIET_CELL]
    try:
        # the sim's wait_for_subscribers (2) counts the recorder on the F/T and laser topics too
        rec = launch([str(VENV_BIN / "itasc-record"), "-o", str(bag), "/joint_states", COMMANDS, "/itasc/contact",
                      "/diagnostics", "/ft_sensor/wrench", "/laser_distance/range", "--progress-interval", "0"],
                     name="record")
        solver = launch([str(VENV_BIN / "itasc-solver"), "--ros-args", "--params-file", str(CONFIG / "solver.yaml"),
                         "-p", "use_sim_time:=true"], name="solver")
        wait_for(lambda: "solver ready" in solver.log(), timeout=120, what="the solver to start", needs=(solver,))
        sim = launch(sim_cmd, name="sim")
        wait_for(lambda: "contact established" in solver.log(), timeout=120, what="contact", needs=(solver, sim))
        sim.proc.send_signal(signal.SIGKILL)
        sim.proc.wait()
        again = launch(sim_cmd, name="sim_again")
        wait_for(lambda: solver.log().count("contact established") >= 2, timeout=120,
                 what="contact in the new run", needs=(solver, again))
        alive = solver.alive()
        log = solver.log()
        again.stop()
        assert rec.stop() == 0, rec.log()
        yield alive, log, bag
    finally:
        for p in reversed(started):
            p.stop()


def _new_run(bag: Path):
    """The receive time [s] of the new sim's first joint state, and the bag's messages in receive order."""
    msgs = list(read_messages(bag, ["/joint_states", COMMANDS, "/itasc/contact", "/diagnostics"]))
    last = None
    for m in msgs:
        if m.topic == "/joint_states":
            if last is not None and m.stamp < last - CLOCK_RESTART:
                return m.log_time, msgs
            last = m.stamp
    raise AssertionError("no joint state of a restarted sim in the bag")


def test_the_solver_says_once_that_the_cell_restarted_and_runs_on(restart_run) -> None:
    alive, log, _ = restart_run
    assert alive, log[-3000:]
    lines = [li for li in log.splitlines() if "cell clock went back from" in li]
    assert len(lines) == 1 and lines[0].endswith("task reset"), lines or log[-3000:]
    # the supervision as at a fresh start: the free probe of the new cell is tared again
    assert log.count("F/T tared") == 2, log[-3000:]


def test_no_motion_from_the_old_cell_and_contact_again_from_the_approach(restart_run) -> None:
    _, log, bag = restart_run
    t_new, msgs = _new_run(bag)
    after = [m for m in msgs if m.log_time >= t_new]
    reset = next((m.log_time for m in after if m.topic == "/itasc/contact" and not m.msg.data), None)
    stale = [m for m in after if m.topic == COMMANDS and (reset is None or m.log_time < reset)]
    moving = [m for m in stale if np.max(np.abs(m.msg.data)) > 0.0]
    assert reset is not None and not moving, (
        f"{len(moving)} of {len(stale)} commands non-zero before the reset (reset at "
        f"{None if reset is None else reset - t_new:.3f} s after the new sim's first joint state)\n{log[-2000:]}")
    commanded = [m for m in after if m.topic == COMMANDS and np.max(np.abs(m.msg.data)) > 1e-3]
    assert commanded, "the new cell's robots never moved"
    assert any(m.topic == "/itasc/contact" and m.msg.data and m.log_time > reset for m in after), log[-2000:]


def test_no_negative_age_on_the_solvers_diagnostics(restart_run) -> None:
    _, _, bag = restart_run
    t_new, msgs = _new_run(bag)
    texts, restarts = [], []
    for m in msgs:
        for st in m.msg.status if m.topic == "/diagnostics" else ():
            if st.name == "itasc/solver":
                values = {kv.key: kv.value for kv in st.values}
                texts += [st.message, *values.values()]
                if m.log_time > t_new:
                    restarts.append(values.get("warnings.cell_restart"))
    assert restarts and restarts[-1] == "1", restarts
    negative = [t for t in texts if NEGATIVE_AGE.search(t)]
    assert not negative, negative[:5]
