"""The solver's fallback when the people tracker dies while a person walks up to robot 1, and its recovery.

Real processes over DDS: sim bridge (lockstep, cameras off, ``config/people/walk_up.yaml``: one person walks
up to about 1 m from robot 1's flange, stands, steps back and walks up again), people tracker, solver and
recorder. The tracker is SIGKILLed 1 s before the person gets close and again while they walk up the second
time, and started again 5 s later each time. Judged on the sim's ground truth: robot 1's flange never comes
closer to the person than the minimum distance allows; the true contact force (``/tf`` and the true contour)
stays 30 +- 10 N from first contact plus settling to the end and the contact is never lost: a retreat robot 2
cannot follow is no safe fallback. The solver names the fallback and its recovery on ``/diagnostics``, and
the distance it keeps is continuous when the prediction ends.
"""

from __future__ import annotations

import math
import re
import signal
import time
from dataclasses import dataclass

import numpy as np
import pytest
from conftest import (
    CONFIG,
    VENV_BIN,
    node_processes,
    sim_time_reader,
    start_recorder_and_solver,
    true_contact_of,
    wait_for,
)

from itasc_core.analysis.bag_reader import read_messages
from itasc_core.analysis.report import Series, TrueContact
from itasc_core.tasks.contour_following.safety import SupervisorConfig

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.exclusive]
MIN_DISTANCE = 0.7  # m, config/task_contour_following.yaml's min_distance
#: the first kill [s of sim time]: 1 s before the person is there (9.5 s)
FIRST_KILL = 8.5
#: the second: while they walk up again (from 20.5 s, there at 24.2 s), at this time or, if the tracker
#: started again took longer to be back, 1 s after the solver had its person again; at the latest then
SECOND_KILL = (21.7, 23.5)
#: s from a kill to the start again: 4 s of the fallback's growth after the 1 s prediction, and at least
#: 9 s of sim time (15 s of wall time) for the started tracker's imports, URDF and discovery before the
#: second kill
DOWN = 5.0
DURATION = 36.0  # s of sim time
RTF = 0.6  # the sim's real-time factor (lockstep too)
SETTLE = 3.0  # s after first contact: the approach's rise to 30 N done
TOPICS = ["/tf", "/tf_static", "/sim/ground_truth/contour", "/sim/ground_truth/people", "/clock", "/diagnostics",
          "/itasc/desired", "/people/closest"]
TRACKER = [str(VENV_BIN / "itasc-people-tracker"), "--ros-args", "--params-file", str(CONFIG / "tracker.yaml"),
           "-p", "use_sim_time:=true"]


@dataclass
class Run:
    """What the run left: the outages (killed, started again) [s of sim time], the bag's series, the probe
    against the true contour, the solver's /diagnostics (sim time [s], message, values), the stamps [s] of the
    tracker's /people/closest and the solver's log."""

    outages: list[tuple[float, float]]
    series: Series
    contact: TrueContact
    diagnostics: list[tuple[float, str, dict[str, str]]]
    closest: np.ndarray
    solver_log: str


@pytest.fixture(scope="module")
def fallback_run(ros_env: dict[str, str], tmp_path_factory: pytest.TempPathFactory) -> Run:
    """One run with both outages (:data:`FIRST_KILL`, :data:`SECOND_KILL`); every process stopped afterwards."""
    tmp_path = tmp_path_factory.mktemp("fallback")
    bag = tmp_path / "bag"
    with node_processes(ros_env, tmp_path) as launch:
        tracker = launch(TRACKER, name="tracker")
        rec, solver = start_recorder_and_solver(launch, bag, TOPICS)
        sim = launch([str(VENV_BIN / "itasc-sim-bridge"), "--duration", str(DURATION), "--ros-args",
                      "--params-file", str(CONFIG / "sim.yaml"), "-p", "lockstep:=true",
                      # sim time at most 0.6 of wall time: a tracker started again needs a few wall seconds
                      # (imports, the URDF, discovery) to be back before the second kill
                      "-p", f"real_time_factor:={RTF}",
                      "-p", "wait_for_subscribers:=1", "-p", "people_scenario:=walk_up",
                      "-p", "rates.camera1:=0.0", "-p", "rates.camera2:=0.0"], name="sim")
        close, sim_time = sim_time_reader("fallback_test_clock")
        outages = []
        try:
            kill_at = FIRST_KILL
            for k in range(2):
                wait_for(lambda t=kill_at: sim_time() > t, timeout=600, what=f"sim time {kill_at:.1f} s",
                         needs=(solver, sim))
                tracker.proc.send_signal(signal.SIGKILL)
                tracker.proc.wait()
                killed = sim_time()
                wait_for(lambda t=killed + DOWN: sim_time() > t, timeout=600, what=f"sim time {killed + DOWN:.1f} s",
                         needs=(solver, sim))
                outages.append((killed, sim_time()))
                tracker = launch(TRACKER, name=f"tracker_again_{k}")
                if k == 0:  # the second kill once the solver has its person again
                    wait_for(lambda: "people tracker back" in solver.log() or sim_time() > SECOND_KILL[1] - 1.0,
                             timeout=600, what="the tracker to be back", needs=(solver, sim))
                    assert "people tracker back" in solver.log(), "the tracker started again took too long"
                    kill_at = max(SECOND_KILL[0], sim_time() + 1.0)
            wait_for(lambda: not sim.alive(), timeout=600, what=f"the sim to finish its {DURATION:g} s",
                     needs=(solver,))
            assert solver.alive(), solver.log()[-3000:]
            assert "starting without" not in sim.log(), sim.log()[-2000:]
        finally:
            close()
        time.sleep(1.0)
        assert rec.stop() == 0, rec.log()[-2000:]
        series, contact = true_contact_of(bag)
        diagnostics = [(m.stamp, st.message, {kv.key: kv.value for kv in st.values})
                       for m in read_messages(bag, ["/diagnostics"]) for st in m.msg.status
                       if st.name == "itasc/solver"]
        closest = np.array([m.stamp for m in read_messages(bag, ["/people/closest"])])
        return Run(outages, series, contact, diagnostics, closest, solver.log())


def test_no_person_closer_than_the_minimum_distance(fallback_run: Run) -> None:
    s = fallback_run.series
    t, flange = np.asarray(s.t), np.asarray(s.flange_xy)
    closest = [(tp, float(np.min(np.linalg.norm(heads[:, :2] - flange[min(int(np.searchsorted(t, tp)), len(t) - 1)],
                                                axis=1))))
               for tp, heads in zip(s.people_t, s.people, strict=True) if heads.size]
    tc, dc = np.array(closest).T
    assert tc[-1] > DURATION - 1.0, "the ground truth of the people ends early"
    i = int(np.argmin(dc))
    assert dc[i] >= 0.68, f"the person came to {dc[i]:.3f} m of robot 1's flange at t = {tc[i]:.1f} s"


def test_the_contact_force_holds_and_the_contact_is_kept_through_both_outages(fallback_run: Run) -> None:
    t, force = fallback_run.contact.t, fallback_run.contact.force
    touching = np.flatnonzero(force > 0.0)
    assert touching.size and t[touching[0]] < fallback_run.outages[0][0] - 2.0, "no contact before the first outage"
    after = t >= t[touching[0]] + SETTLE
    assert t[after][-1] > DURATION - 1.0
    lost = np.flatnonzero(force[touching[0]:] <= 0.0)
    assert not lost.size, f"contact lost at t = {t[touching[0] + lost[0]]:.2f} s"
    assert "contact lost" not in fallback_run.solver_log
    k = int(np.argmax(np.abs(force[after] - 30.0)))
    assert abs(force[after][k] - 30.0) <= 10.0, f"true force {force[after][k]:.1f} N at t = {t[after][k]:.2f} s"


def test_the_fallback_keeps_a_continuous_distance_is_named_and_recovers(fallback_run: Run) -> None:
    """Both outages: from 1 s after the kill the solver says it falls back, keeping the minimum distance
    grown at fallback_speed since the prediction ended (no jump) up to max_inflation, the bound on y7 it keeps
    never jumps; the fallback lasts until the tracker's restart and ends with its first estimate (the second
    restart's comes within the run unless starting the tracker takes more than 9 s of sim time)."""
    diag, closest = fallback_run.diagnostics, fallback_run.closest
    speed, cap = SupervisorConfig.fallback_speed, SupervisorConfig.max_inflation
    pattern = re.compile(r"people tracker silent for ([\d.]+) s: .*fallback keeps ([\d.]+) m from where the person "
                         r"was carried to, growing at ([\d.]+) m/s")
    s = fallback_run.series
    i7 = s.labels.index("y7")
    t_bound = np.interp(np.asarray(s.des_t), s.clock_log, s.clock_sim)
    bound = np.array([d[i7] for d in s.desired])
    recovered = 0
    outages = fallback_run.outages
    for k, (killed, again) in enumerate(outages):
        until = outages[k + 1][0] if k + 1 < len(outages) else DURATION + 1.0
        back = closest[(closest > again) & (closest < until)]
        back = float(back[0]) if back.size else math.inf
        window = [(t, msg) for t, msg, _ in diag if killed < t < min(until, DURATION + 1.0)]
        fallback = [(t, pattern.search(msg)) for t, msg in window]
        first = next((t for t, m in fallback if m), math.inf)
        assert killed + 1.0 < first < killed + 2.5, window  # predicted for 1 s after the last estimate
        # the fallback lasts while the tracker is away and ends once it is back: by the recorder's first estimate
        # of the restarted tracker, seen on 1 Hz diagnostics; each subscriber matches the new publisher on its
        # own, and the solver's match was seen up to 2.5 s of sim time after the recorder's
        ended = next((t for t, m in fallback if t > first and not m), math.inf)
        assert again < ended <= back + 3.5, f"fallback ended at {ended} s, the tracker back at {back:.2f} s: {window}"
        assert all(m for t, m in fallback if first <= t < ended) and not any(m for t, m in fallback if t > ended), (
            window)
        for _, m in fallback:
            if m:
                silent, kept, growth = float(m[1]), float(m[2]), float(m[3])
                assert growth == pytest.approx(speed)
                assert kept == pytest.approx(MIN_DISTANCE + min(speed * (silent - 1.0), cap), abs=0.011), window
        recovered += ended < math.inf
        # the bound in force is continuous when the prediction ends and grows at the fallback's pace
        during = (t_bound > killed) & (t_bound < min(ended - 1.0, DURATION))
        rise = np.diff(bound[during])
        assert during.sum() > 100 and rise.max() <= 0.002, f"the bound on y7 jumps by {rise.max():.3f} m"
    values = diag[-1][2]
    assert recovered >= 1 and values["person_fallback"] == str(recovered < len(outages))
    assert (values["person_fallbacks"], values["person_recoveries"]) == (str(len(outages)), str(recovered)), values
