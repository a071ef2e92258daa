"""A solver killed in contact and started again with the same parameters keeps the contact force.

The F/T bias is tared only when the sensor shows no load (the probe's weight and the kept bias) and kept
across restarts: a solver started again while the probe presses on the workpiece must not take the contact
force for a bias and then press with twice it. Real processes over DDS: the sim bridge of the paper's cell
(real time, no people or cameras), the solver, a recorder; the solver is SIGKILLed three seconds into
contour following and started again a second later. The true force, from the sim's geometry (``/tf`` and
the true contour), stays 30 +- 3 N from the first contact to the end.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import CONFIG, VENV_BIN, wait_for

from itasc_core.analysis.metrics import Polyline
from itasc_core.analysis.report import _workpiece_thickness, gather, probe_axes, true_penetration
from itasc_core.description import cell

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.exclusive]
STIFFNESS = 5000.0  # N/m, config/sim.yaml's ft.stiffness


def test_a_solver_restarted_in_contact_keeps_the_force(launch, ros_env, tmp_path: Path) -> None:
    env = {**ros_env, "ROS_HOME": str(tmp_path / "ros_home")}  # the kept bias: this test's own
    bag = tmp_path / "restart"
    rec = launch([str(VENV_BIN / "itasc-record"), "-o", str(bag), "/tf", "/tf_static", "/sim/ground_truth/contour",
                  "/clock", "--progress-interval", "0"], name="record", env=env)
    solver_cmd = [str(VENV_BIN / "itasc-solver"), "--ros-args", "--params-file", str(CONFIG / "solver.yaml"),
                  "-p", "use_sim_time:=true"]
    solver = launch(solver_cmd, name="solver", env=env)
    wait_for(lambda: "solver ready" in solver.log(), timeout=120, what="the solver to start", needs=(solver,))
    sim = launch([str(VENV_BIN / "itasc-sim-bridge"), "--duration", "24", "--ros-args", "--params-file",
                  str(CONFIG / "sim.yaml"), "-p", "real_time_factor:=1.0", "-p", "wait_for_subscribers:=1",
                  "-p", "people_scenario:=none", "-p", "rates.camera1:=0.0", "-p", "rates.camera2:=0.0",
                  "-p", "rates.scan:=0.0"], name="sim", env=env)
    wait_for(lambda: "contact established" in solver.log(), timeout=120, what="contact", needs=(solver, sim))
    assert "F/T tared" in solver.log()
    time.sleep(3.0)
    solver.proc.send_signal(signal.SIGKILL)
    solver.proc.wait()
    time.sleep(1.0)
    again = launch(solver_cmd, name="solver_again", env=env)
    wait_for(lambda: "contact established" in again.log(), timeout=60, what="contact after the restart",
             needs=(again, sim))
    wait_for(lambda: not sim.alive(), timeout=120, what="the sim to finish", needs=(again,))
    assert "not tared" in again.log() and "F/T tared" not in again.log(), again.log()[-2000:]
    time.sleep(1.0)
    assert rec.stop() == 0, rec.log()

    s = gather(bag)
    tip = np.asarray(s.tip_wp)
    pen = true_penetration(Polyline(s.contour_true), tip, float(cell.load_cell_config()["probe"]["radius"]),
                           probe_axes(s), _workpiece_thickness())
    force = STIFFNESS * pen
    t = np.asarray(s.t)
    touching = np.flatnonzero(pen > 0)
    assert touching.size, "no contact"
    after = t >= t[touching[0]] + 3.0  # the approach's rise to 30 N done
    assert t[after].size and t[-1] - t[after][0] > 10.0
    worst = float(np.max(np.abs(force[after] - 30.0)))
    assert worst <= 3.0, f"true force off 30 N by up to {worst:.1f} N"
