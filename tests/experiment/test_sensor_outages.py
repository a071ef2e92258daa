"""The F/T sensor and the laser distance sensor each silent for 1 s in contact: the task holds, no push.

Real processes over DDS: the sim bridge of the paper's cell (lockstep, no people, cameras or scans), the
solver and a recorder. The sim's own ``outages`` parameter silences ``/ft_sensor/wrench`` for 1 s of sim
time some seconds into contour following and later ``/laser_distance/range`` for 1 s. From the sim's
ground truth (``/tf`` and the true contour): the true force stays 30 +- 10 N from its rise to the end and
contact is never lost; while the F/T sensor is silent the probe does not advance along the contour; while
the laser is silent the probe keeps its depth below the front plane; after each outage the probe follows
the contour at its speed again. The solver's ``/diagnostics`` name each outage while it lasts.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from conftest import node_processes, run_quiet_sim, start_recorder_and_solver, true_contact_of

from itasc_core.analysis.bag_reader import read_messages

pytestmark = [pytest.mark.ros, pytest.mark.slow]
SPEED = 0.01  # m/s along the contour, config/task_contour_following.yaml
FT_TIMEOUT = 0.1  # s, config/solver.yaml
#: (sensor, start, duration) in sim seconds: contact comes at about 6.5 s, the force is at 30 N by 9 s
FT_OUTAGE = ("ft_sensor", 11.5, 1.0)
LASER_OUTAGE = ("laser_distance", 15.5, 1.0)
DURATION = 20.0
#: the topics the recorder takes; /joint_states and the two sensors also let the sim wait for it
TOPICS = ["/tf", "/tf_static", "/sim/ground_truth/contour", "/clock", "/diagnostics", "/joint_states",
          "/ft_sensor/wrench", "/laser_distance/range"]


@pytest.fixture(scope="module")
def outage_run(ros_env: dict[str, str], tmp_path_factory: pytest.TempPathFactory):
    """One lockstep run with both outages: ``(bag, solver log)``."""
    tmp_path = tmp_path_factory.mktemp("outages")
    env = {**ros_env, "ROS_HOME": str(tmp_path / "ros_home")}  # the kept F/T bias: this run's own
    with node_processes(env, tmp_path) as launch:
        bag = tmp_path / "bag"
        rec, solver = start_recorder_and_solver(launch, bag, TOPICS)
        outages = ",".join(f'"{s}:{t0}:{dt}"' for s, t0, dt in (FT_OUTAGE, LASER_OUTAGE))
        run_quiet_sim(launch, DURATION, solver, "-p", f"outages:=[{outages}]")
        time.sleep(1.0)
        assert rec.stop() == 0, rec.log()[-2000:]
        yield bag, solver.log()


@pytest.fixture(scope="module")
def truth(outage_run):
    return true_contact_of(outage_run[0])[1]


def _window(tc, t0: float, t1: float) -> np.ndarray:
    return (tc.t >= t0) & (tc.t < t1)


def _advance(tc, t0: float, t1: float) -> float:
    """How far [m] the contact point moved along the true contour from ``t0`` to ``t1`` [s]."""
    m = _window(tc, t0, t1)
    return float(tc.arc[m][-1] - tc.arc[m][0])


def test_the_sim_silences_each_sensor_for_its_outage(outage_run) -> None:
    """No message of the sensor stamped within its outage; messages up to its start and from its end."""
    bag, _ = outage_run
    for (sensor, t0, dt), topic, period in ((FT_OUTAGE, "/ft_sensor/wrench", 0.004),
                                            (LASER_OUTAGE, "/laser_distance/range", 0.02)):
        stamps = np.array([m.stamp for m in read_messages(bag, [topic])])
        assert not np.any((stamps >= t0) & (stamps < t0 + dt)), f"{sensor} published within its outage"
        before, after = stamps[stamps < t0].max(), stamps[stamps >= t0 + dt].min()
        assert before >= t0 - 2 * period and after <= t0 + dt + 2 * period, (sensor, before, after)


def test_the_force_stays_in_the_band_and_contact_holds(truth, outage_run) -> None:
    """From the force's first reaching 20 N to the end of the run: 30 +- 10 N, never out of contact."""
    tc = truth
    assert tc.touching.size, "no contact"
    rise = int(np.argmax(tc.force >= 20.0))
    assert tc.force[rise] >= 20.0 and tc.t[rise] < FT_OUTAGE[1] - 1.0, "the force did not rise before the outage"
    after = tc.force[rise:]
    lo, hi = float(after.min()), float(after.max())
    assert 20.0 <= lo and hi <= 40.0, f"true force {lo:.1f}..{hi:.1f} N after its rise"
    assert "contact lost" not in outage_run[1]


def test_the_contour_task_holds_while_the_ft_sensor_is_silent(truth) -> None:
    """No advance along the contour from the F/T timeout (and the probe's stop) to the outage's end (at most
    1 mm, against 8 mm at the task's speed), and no push: the force grows by at most 2 N (0.4 mm of
    penetration) over its value when the sensor fell silent, where pressing on blind at the approach's
    speed would add 25 N a second."""
    _, t0, dt = FT_OUTAGE
    tc = truth
    held = _advance(tc, t0 + FT_TIMEOUT + 0.1, t0 + dt)
    assert abs(held) <= 1e-3, f"advanced {1e3 * held:.2f} mm along the contour while held"
    at_start = float(np.interp(t0, tc.t, tc.force))
    push = float(tc.force[_window(tc, t0, t0 + dt)].max()) - at_start
    assert push <= 2.0, f"the force rose {push:.2f} N while the F/T sensor was silent"


def test_the_probe_keeps_its_depth_while_the_laser_is_silent(truth) -> None:
    """Loop d held at its last estimate: the probe's depth below the front plane moves by at most 1 mm
    during the laser's outage and the second after it."""
    _, t0, dt = LASER_OUTAGE
    tc = truth
    before = float(np.mean(tc.depth[_window(tc, t0 - 0.5, t0)]))
    worst = float(np.max(np.abs(tc.depth[_window(tc, t0, t0 + dt + 1.0)] - before)))
    assert worst <= 1e-3, f"the depth moved {1e3 * worst:.2f} mm without the laser"
    # the contour task goes on meanwhile
    moved = _advance(tc, t0 + 0.5, t0 + dt)
    assert moved == pytest.approx(SPEED * (dt - 0.5), rel=0.1), f"{1e3 * moved:.2f} mm along the contour"


@pytest.mark.parametrize("outage", [FT_OUTAGE, LASER_OUTAGE], ids=lambda o: o[0])
def test_the_task_follows_the_contour_again_after_the_outage(truth, outage) -> None:
    """In the 2 s from 0.5 s after the outage's end: the speed along the true contour within 10 % of 0.01 m/s."""
    _, t0, dt = outage
    moved = _advance(truth, t0 + dt + 0.5, t0 + dt + 2.5)
    assert moved == pytest.approx(2.0 * SPEED, rel=0.1), f"{1e3 * moved:.2f} mm in 2 s after the outage"


@pytest.mark.parametrize("outage,key,text", [(FT_OUTAGE, "ft_silent", "F/T sensor silent"),
                                             (LASER_OUTAGE, "laser_silent", "no laser distance reading")],
                         ids=["ft_sensor", "laser_distance"])
def test_the_solver_names_each_outage_on_diagnostics(outage_run, outage, key, text) -> None:
    """A status within the outage says so, and ``warnings.<key>`` counts the outage's steps (250 Hz from the
    timeout to the outage's end, within 10 %)."""
    _, t0, dt = outage
    diags = []
    for m in read_messages(outage_run[0], ["/diagnostics"]):
        for st in m.msg.status:
            if st.name == "itasc/solver":
                count = {kv.key: kv.value for kv in st.values}.get(f"warnings.{key}", 0)
                diags.append((m.stamp, st.message, int(count)))
    during = [msg for t, msg, _ in diags if t0 < t < t0 + dt]
    assert during and all(text in msg for msg in during), (key, during)
    count_before = max(n for t, _, n in diags if t <= t0)
    count_after = min(n for t, _, n in diags if t >= t0 + dt + 0.5)
    timeout = FT_TIMEOUT if key == "ft_silent" else 0.2  # laser_timeout, config/task_contour_following.yaml
    assert count_after - count_before == pytest.approx(250 * (dt - timeout), rel=0.1), (key, count_before, count_after)
