"""A user's own task, written outside the project's sources, runs in the solver node unchanged.

``examples/laser_standoff`` is a package of its own that registers its task through the entry-point group
``itasc_core.tasks``. Real processes over DDS, lockstep: the paper's simulated cell (no people, no cameras)
and the solver node with ``task:=laser_standoff``; everything recorded to a bag. From the sim's ground
truth (``/tf``: the true workpiece front plane and laser frame, with the cell's calibration errors) the
laser stays at its standoff along its beam within 1 mm RMS once settled, while robot 1 sways.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import run_quiet_sim, wait_for

from itasc_core.analysis.bag_reader import read_messages
from itasc_core.analysis.tf_tree import TfTree

pytestmark = [pytest.mark.ros, pytest.mark.slow]
BIN = Path(sys.executable).parent
DURATION = 30.0
SETTLE = 8.0


def _standoff(tf: TfTree) -> tuple[float, float]:
    """The laser's true distance to the front plane along its beam [m], and the beam's angle to the plane's
    normal [rad]."""
    wp = np.linalg.inv(tf.pose("workpiece")) @ tf.pose("laser_distance")
    p, beam = wp[:3, 3], wp[:3, 2]
    return float(-p[2] / beam[2]), float(np.arccos(min(1.0, -beam[2])))


def test_the_task_is_listed_with_its_interface() -> None:
    out = subprocess.run([str(BIN / "itasc-task-info"), "--list"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "laser_standoff" in out.stdout, out.stderr
    info = subprocess.run([str(BIN / "itasc-task-info"), "laser_standoff"], capture_output=True, text=True,
                          timeout=60)
    assert info.returncode == 0, info.stderr
    assert "/laser_distance/range (sensor_msgs/msg/Range, sensor_queue): z_d" in info.stdout


def test_a_users_task_holds_the_laser_standoff_from_ground_truth(launch, tmp_path: Path) -> None:
    from laser_standoff.task import STANDOFF

    bag = tmp_path / "standoff"
    rec = launch([str(BIN / "itasc-record"), "-o", str(bag), "/tf", "/tf_static", "/laser_distance/range",
                  "/ft_sensor/wrench", "/itasc/outputs", "--progress-interval", "0"], name="record")
    solver = launch([str(BIN / "itasc-solver"), "--ros-args", "-p", "task:=laser_standoff",
                     "-p", "use_sim_time:=true", "-p", "step_on_joint_states:=true"], name="solver")
    wait_for(lambda: "solver ready" in solver.log(), timeout=120, what=f"the solver to start\n{solver.log()}",
             needs=(solver,))
    # the sim waits for one subscriber on each controller input: the solver's joint states, the recorder's F/T
    run_quiet_sim(launch, DURATION, solver, "-p", "wait_for_subscribers:=1")
    time.sleep(1.0)  # the last messages reach the recorder
    assert rec.stop() == 0, rec.log()
    solver.stop()

    tf = TfTree()
    truth, ranges, tilt = [], [], []
    for m in read_messages(bag, ["/tf", "/tf_static", "/laser_distance/range"]):
        if m.topic == "/laser_distance/range":
            if np.isfinite(m.msg.range) and m.stamp > SETTLE:
                ranges.append(m.msg.range)
            continue
        tf.add_message(m.msg)
        if m.topic == "/tf" and m.stamp > SETTLE and tf.knows("laser_distance") and tf.knows("workpiece"):
            d, angle = _standoff(tf)
            truth.append(d)
            tilt.append(angle)
    truth = np.array(truth)
    assert truth.size > 0.9 * 50 * (DURATION - SETTLE), truth.size  # /tf at 50 Hz throughout
    rms = float(np.sqrt(np.mean((truth - STANDOFF) ** 2)))
    assert rms <= 1e-3, f"standoff {rms * 1e3:.2f} mm RMS off {STANDOFF} m (range {truth.min():.4f}-{truth.max():.4f})"
    assert abs(np.mean(ranges) - STANDOFF) < 1e-3  # the laser sees it too
    # robot 1 swayed: the workpiece moved, robot 2 followed it
    assert np.degrees(max(tilt)) < 2.5, np.degrees(max(tilt))
