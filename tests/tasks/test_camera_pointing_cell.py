"""The second task end to end in the second cell: camera_pointing in the simulated camera cell.

Real processes over DDS, lockstep: the sim bridge playing the camera cell (``config/sim_camera_cell.yaml``:
one 7-DOF arm with a camera, a laser scanner, a person walking loops in front of it), the people tracker on
its scans, the solver node with ``task:=camera_pointing`` (``config/solver_camera_cell.yaml``), a recorder.
From the sim's ground truth (the true head positions and the camera's true pose on ``/tf``): once 3 s have
passed since the solver's first person estimate, the head stays within 0.05 m RMS of the optical axis, and
its depth in the camera frame never goes below the task's minimum distance.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import CONFIG, VENV_BIN, wait_for

from itasc_core.analysis.bag_reader import read_messages
from itasc_core.analysis.tf_tree import TfTree

pytestmark = [pytest.mark.ros, pytest.mark.slow]
DURATION = 30.0
SETTLE = 3.0
JUDGED = 15.0  # s of the run at least left to judge the pointing on


def test_camera_pointing_keeps_the_walking_persons_head_on_the_optical_axis(launch, tmp_path: Path) -> None:
    task_cfg = yaml.safe_load((CONFIG / "task_camera_pointing.yaml").read_text())["camera_pointing"]
    camera, min_distance = task_cfg["camera_frame"], float(task_cfg["min_distance"])
    bag = tmp_path / "pointing"
    rec = launch([str(VENV_BIN / "itasc-record"), "-o", str(bag), "/tf", "/tf_static", "/sim/ground_truth/people",
                  "/people/closest", "--progress-interval", "0"], name="record")
    tracker = launch([str(VENV_BIN / "itasc-people-tracker"), "--ros-args", "--params-file",
                      str(CONFIG / "tracker_camera_cell.yaml"), "-p", "use_sim_time:=true"], name="tracker")
    solver = launch([str(VENV_BIN / "itasc-solver"), "--ros-args", "--params-file",
                     str(CONFIG / "solver_camera_cell.yaml"), "-p", "use_sim_time:=true",
                     "-p", "step_on_joint_states:=true"], name="solver")
    wait_for(lambda: "solver ready" in solver.log(), timeout=120, what="the solver to start", needs=(solver,))
    sim = launch([str(VENV_BIN / "itasc-sim-bridge"), "--duration", str(DURATION), "--ros-args", "--params-file",
                  str(CONFIG / "sim_camera_cell.yaml"), "-p", "lockstep:=true", "-p", "real_time_factor:=0.0",
                  "-p", "wait_for_subscribers:=2"], name="sim")
    wait_for(lambda: not sim.alive(), timeout=900, what="the sim to finish", needs=(solver, tracker))
    assert sim.proc.returncode == 0, sim.log()[-2000:]
    assert solver.alive() and tracker.alive(), solver.log()[-2000:] + tracker.log()[-2000:]
    time.sleep(1.0)
    assert rec.stop() == 0, rec.log()

    tf, camera_at, heads, first_person = TfTree(), {}, [], None
    for m in read_messages(bag, ["/tf", "/tf_static", "/sim/ground_truth/people", "/people/closest"]):
        if m.topic in ("/tf", "/tf_static"):
            tf.add_message(m.msg)
            if m.topic == "/tf" and tf.knows(camera):
                camera_at[round(m.stamp, 4)] = tf.pose(camera)
        elif m.topic == "/sim/ground_truth/people":
            heads.append((m.stamp, np.array([[p.position.x, p.position.y, p.position.z] for p in m.msg.poses])))
        elif first_person is None:
            first_person = m.stamp
    # the tracker runs on its own time beside the lockstep sim: when its first estimate comes (in sim time)
    # depends on the machine's load, so only ask for one that leaves most of the run to judge
    assert first_person is not None, "no person estimate from the tracker"
    assert first_person < DURATION - SETTLE - JUDGED, f"the tracker's first estimate only at {first_person:.2f} s"
    offsets, depths = [], []
    for stamp, h in heads:
        T = camera_at.get(round(stamp, 4))  # the camera's pose at the same sim time (tf at 50 Hz, people at 25)
        if T is None or h.shape[0] != 1:
            continue
        p = np.linalg.solve(T, np.array([*h[0], 1.0]))[:3]
        depths.append(p[2])
        if stamp >= first_person + SETTLE:
            offsets.append(float(np.hypot(p[0], p[1])))
    offsets = np.array(offsets)
    assert offsets.size > 0.8 * 25 * (DURATION - first_person - SETTLE), offsets.size
    rms = float(np.sqrt(np.mean(offsets**2)))
    assert rms <= 0.05, f"head {rms:.3f} m RMS off the optical axis (max {offsets.max():.3f} m)"
    assert min(depths) >= min_distance, f"the head came to {min(depths):.3f} m of the camera"
