"""The vision node killed in contact and started again: contact held, 30 +- 10 N, contour following resumes.

Real processes over DDS: the sim bridge of the paper's cell (lockstep, at most real time so that the new
node's start-up takes as much sim time as it would on a cell; camera 2 at 5 Hz, no people, no camera 1 or
scans), the vision node, the solver and a recorder. The vision node is SIGKILLed four seconds of sim time
into contour following and started again three seconds later, while the probe is in contact: it gets the
solver's latched ``/itasc/contact`` and must find the contour again from its own seed pixel. From the sim's
ground truth (``/tf`` and the true contour): the true force stays 30 +- 10 N from its rise to the end and
contact is never lost; the restarted node's ``/contour/tangent`` comes again with confidence, its curvature
at the contact within 20 % of the true contour's; the probe follows the contour at its speed.

(The curvature's error before the kill and after the restart is not compared: the two cover different
stretches of the contour, along which the estimator's own error changes by as much as between runs.)
"""

from __future__ import annotations

import signal
import time

import numpy as np
import pytest
from conftest import (
    CONFIG,
    QUIET_CELL,
    VENV_BIN,
    node_processes,
    sim_time_reader,
    start_recorder_and_solver,
    true_contact_of,
    wait_for,
)

from itasc_core.analysis.metrics import Polyline, rms
from itasc_core.analysis.report import _contact_curvature

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.exclusive]
SPEED = 0.01  # m/s along the contour, config/task_contour_following.yaml
MIN_CONFIDENCE = 0.3  # the solver's vision_min_confidence: tangents it takes
CAMERA_RATE = 5.0  # Hz of camera 2: half the default, enough for the knot tracker at 10 mm/s
#: sim seconds: contact comes at about 6.5 s, the force is at 30 N by 9 s
KILL, RESTART, DURATION = 10.5, 13.5, 22.0
TOPICS = ["/tf", "/tf_static", "/sim/ground_truth/contour", "/clock", "/contour/tangent", "/joint_states",
          "/ft_sensor/wrench", "/laser_distance/range"]


@pytest.fixture(scope="module")
def restart_run(ros_env: dict[str, str], tmp_path_factory: pytest.TempPathFactory):
    """One lockstep run with the vision node killed at ``KILL`` and started again at ``RESTART`` (sim s):
    ``(Series of the bag, the probe against the true contour, solver log, the restarted vision node's log)``."""
    tmp_path = tmp_path_factory.mktemp("vision_restart")
    env = {**ros_env, "ROS_HOME": str(tmp_path / "ros_home")}  # the kept F/T bias: this run's own
    with node_processes(env, tmp_path) as launch:
        bag = tmp_path / "bag"
        vision_cmd = [str(VENV_BIN / "itasc-contour-estimator"), "--ros-args", "--params-file",
                      str(CONFIG / "vision.yaml"), "-p", "use_sim_time:=true"]
        vision = launch(vision_cmd, name="vision")
        rec, solver = start_recorder_and_solver(launch, bag, TOPICS)
        wait_for(lambda: "estimator ready" in vision.log(), timeout=120, what="the vision node to start",
                 needs=(vision,))
        sim = launch([str(VENV_BIN / "itasc-sim-bridge"), "--duration", str(DURATION), "--ros-args",
                      "--params-file", str(CONFIG / "sim.yaml"), *QUIET_CELL, "-p", f"rates.camera2:={CAMERA_RATE}",
                      "-p", "real_time_factor:=1.0"],
                     name="sim")
        close_clock, sim_time = sim_time_reader("vision_restart_clock")
        try:
            wait_for(lambda: sim_time() >= KILL, timeout=600, what=f"sim time {KILL} s", needs=(solver, sim, vision))
            assert "contour initialised" in vision.log(), vision.log()[-2000:]
            vision.proc.send_signal(signal.SIGKILL)
            vision.proc.wait()
            wait_for(lambda: sim_time() >= RESTART, timeout=600, what=f"sim time {RESTART} s", needs=(solver, sim))
            again = launch(vision_cmd, name="vision_again")
            wait_for(lambda: not sim.alive(), timeout=900, what=f"the sim to finish its {DURATION} s",
                     needs=(solver, again))
        finally:
            close_clock()
        assert sim.proc.returncode == 0, sim.log()[-2000:]
        time.sleep(1.0)
        assert rec.stop() == 0, rec.log()[-2000:]
        yield *true_contact_of(bag), solver.log(), again.log()


def test_contact_holds_at_30_n_through_the_restart(restart_run) -> None:
    """From the force's first reaching 20 N to the end: 30 +- 10 N, never out of contact."""
    _, tc, solver_log, _ = restart_run
    assert tc.touching.size, "no contact"
    rise = int(np.argmax(tc.force >= 20.0))
    assert tc.force[rise] >= 20.0 and tc.t[rise] < KILL - 1.0, "the force did not rise before the kill"
    lo, hi = float(tc.force[rise:].min()), float(tc.force[rise:].max())
    assert 20.0 <= lo and hi <= 40.0, f"true force {lo:.1f}..{hi:.1f} N after its rise"
    assert "contact lost" not in solver_log


def test_the_restarted_vision_node_tracks_the_contour_again(restart_run) -> None:
    """It takes the latched contact and initialises on its first images; from its first confident tangent
    to the end it gives one for 80 % of the frames at least (and 10 at least, to judge them by), with the
    curvature at the contact within 20 % RMS of the true contour's."""
    s, tc, _, log = restart_run
    assert "contact established: initialising" in log and "contour initialised" in log, log[-2000:]
    tt, conf = np.asarray(s.tangent_t), np.asarray(s.tangent_confidence)
    taken = tt[(tt > RESTART) & (conf >= MIN_CONFIDENCE)]  # the tangents the solver takes
    assert taken.size, "no confident tangent after the restart"
    back = float(taken[0])
    frames = CAMERA_RATE * (DURATION - back)
    assert taken.size >= max(10, 0.8 * frames), f"{taken.size} confident of {frames:.0f} frames from {back:.1f} s"
    samples = _contact_curvature(s, Polyline(s.contour_true), tc.t, tc.raw_arc, back, MIN_CONFIDENCE)
    assert samples is not None
    _, k, k_true = samples
    error, scale = rms(k - k_true), rms(k_true)
    assert error <= 0.2 * scale, f"curvature at the contact off by {100 * error / scale:.1f} % RMS after the restart"


def test_contour_following_resumes(restart_run) -> None:
    """The arc length along the true contour grows at the task's speed (within 10 %) from the restart to the
    end."""
    tc = restart_run[1]
    after = (tc.t >= RESTART) & (tc.t < DURATION)
    moved = float(tc.arc[after][-1] - tc.arc[after][0])
    assert moved == pytest.approx(SPEED * (DURATION - RESTART), rel=0.1), f"{1e3 * moved:.1f} mm after the restart"
