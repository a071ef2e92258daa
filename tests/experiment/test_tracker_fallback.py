"""The solver's fallback when the people tracker dies, and its recovery.

Real processes over DDS: sim bridge (lockstep), people tracker, solver and
recorder. The tracker is killed mid-run and started again; robot 1's flange
must never come closer to a person than the minimum distance allows, the
solver must say on /diagnostics that it fell back, and recover when the
tracker is back.
"""

from __future__ import annotations

import signal
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import CONFIG, node_processes, sim_time_reader, wait_for

from itasc_core.analysis.bag_reader import read_messages
from itasc_core.analysis.report import gather

BIN = Path(sys.executable).parent


@pytest.fixture(scope="module")
def fallback_run(ros_env: dict[str, str], tmp_path_factory: pytest.TempPathFactory):
    """One run: the tracker killed at 10 s of sim time and started again at 20 s; the bag of it."""
    tmp_path = tmp_path_factory.mktemp("fallback")
    with node_processes(ros_env, tmp_path) as launch:
        yield _run(launch, tmp_path)


def _run(launch, tmp_path: Path):
    bag = tmp_path / "bag"
    rec = launch([str(BIN / "itasc-record"), "-o", str(bag), "--all"], name="record")
    time.sleep(2.0)
    tracker_cmd = [str(BIN / "itasc-people-tracker"), "--ros-args", "--params-file", str(CONFIG / "tracker.yaml"),
                   "-p", "use_sim_time:=true"]
    tracker = launch(tracker_cmd, name="tracker")
    solver = launch([str(BIN / "itasc-solver"), "--ros-args", "--params-file", str(CONFIG / "solver.yaml"),
                     "-p", "use_sim_time:=true", "-p", "step_on_joint_states:=true"], name="solver")
    sim = launch([str(BIN / "itasc-sim-bridge"), "--duration", "36", "--ros-args", "--params-file",
                  str(CONFIG / "sim.yaml"), "-p", "lockstep:=true", "-p", "real_time_factor:=0.0",
                  "-p", "rates.camera1:=0.0", "-p", "rates.camera2:=0.0"], name="sim")
    close_clock, sim_time = sim_time_reader()
    try:
        wait_for(lambda: sim_time() > 10.0, timeout=600, what="sim time 10 s", needs=(solver, sim))
        tracker.proc.send_signal(signal.SIGKILL)
        tracker.proc.wait()
        wait_for(lambda: sim_time() > 20.0, timeout=600, what="sim time 20 s", needs=(solver, sim))
        launch(tracker_cmd, name="tracker_again")
        wait_for(lambda: not sim.alive(), timeout=900, what="the sim to finish its 36 s", needs=(solver,))
        assert solver.alive(), solver.log()[-3000:]
    finally:
        close_clock()
    rec.stop()
    return bag


def _closest_distances(bag: Path) -> tuple[np.ndarray, np.ndarray, float]:
    s = gather(bag)
    t = np.asarray(s.t)
    flange = np.asarray(s.flange_xy)
    closest = []
    for tp, heads in zip(s.people_t, s.people, strict=True):
        if heads.size:
            i = min(int(np.searchsorted(t, tp)), len(t) - 1)
            closest.append((tp, float(np.min(np.linalg.norm(heads[:, :2] - flange[i], axis=1)))))
    tc, dc = np.array(closest).T
    return tc - t[0], dc, t[0]


@pytest.mark.slow
@pytest.mark.ros
def test_no_person_closer_than_the_minimum_distance(fallback_run) -> None:
    tc, dc, _ = _closest_distances(fallback_run)
    late = tc > 3.0
    i = int(np.argmin(dc[late]))
    assert dc[late][i] >= 0.68, f"a person came to {dc[late][i]:.3f} m of robot 1's flange at t = {tc[late][i]:.1f} s"


@pytest.mark.slow
@pytest.mark.ros
def test_solver_falls_back_without_the_tracker_and_recovers(fallback_run) -> None:
    bag = fallback_run
    _, _, t0 = _closest_distances(bag)
    faults = []
    for m in read_messages(bag, ["/diagnostics"]):
        for st in m.msg.status:
            if st.name == "itasc/solver":
                faults.append((m.stamp - t0, st.message))
    lost = [tt for tt, msg in faults if "people tracker silent" in msg]
    assert lost and 11.0 <= min(lost) <= 15.0, faults  # predicted for 1 s after the last scan, then fallback
    assert not [tt for tt, msg in faults if "people tracker silent" in msg and tt > 26.0], faults  # recovered
