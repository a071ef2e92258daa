"""Experiment 1 end to end, short enough for CI.

The real launcher starts the real nodes (sim bridge, tracker, vision, solver,
recorder) over DDS in an isolated domain, in lockstep with time 0 held until
every node listens, so the result depends on how loaded the machine is only
through when the tracker's and the contour estimator's readings arrive; the
checks read the recorded bag.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from itasc_core.analysis.bag_reader import mcap_files

CONTRACT_TOPICS = [
    "/joint_states", "/joint_velocity_controller/commands", "/ft_sensor/wrench", "/laser_distance/range", "/scan",
    "/camera2/image_raw", "/camera2/camera_info", "/clock", "/robot_description", "/tf", "/tf_static",
    "/people/closest", "/people/reference_point", "/people/poses", "/people/markers", "/contour/tangent",
    "/contour/path", "/itasc/contact", "/itasc/outputs", "/itasc/desired", "/itasc/uncertainty",
    "/itasc/contour_estimate", "/diagnostics", "/sim/ground_truth/people", "/sim/ground_truth/contour",
]


@pytest.fixture(scope="module")
def experiment1_run(ros_env: dict[str, str], tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    out = tmp_path_factory.mktemp("e2e") / "experiment1"
    proc = subprocess.run(
        [str(Path(sys.executable).parent / "itasc-experiment"), "experiment1", "--duration", "20", "--lockstep",
         "--rtf", "0", "--output", str(out)],
        env=ros_env, capture_output=True, text=True, timeout=1500,
    )
    return out, proc


@pytest.mark.slow
@pytest.mark.ros
def test_experiment1_runs_every_node_and_records_every_topic(experiment1_run) -> None:
    out, proc = experiment1_run
    logs = "\n".join(f"--- {p.name}\n{p.read_text(errors='replace')[-3000:]}" for p in (out / "logs").glob("*.log"))
    assert proc.returncode == 0, f"{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}\n{logs}"
    assert "died" not in proc.stderr  # every node stayed alive to the end

    from mcap.reader import make_reader

    topics = set()
    for f in mcap_files(out / "bag"):
        with open(f, "rb") as fh:
            topics |= {c.topic for c in make_reader(fh).get_summary().channels.values()}
    missing = [t for t in CONTRACT_TOPICS if t not in topics]
    assert not missing, f"the bag lacks {missing}"
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["contact"], metrics  # the guarded approach reached the contour
    # the recorded contour estimate carries its tangent (the report's curvature profile is taken from it)
    assert "tangent_curvature_rms_error_pct" in metrics, metrics
    # the speed's 1 s windows and the commands' smoothness are measured from the recorded commands
    assert 0.0 <= metrics["speed_1s_within_5pct_share"] <= 1.0, metrics
    assert metrics["command_acceleration_rms_rad_s2"] > 0.0, metrics
    assert 0.0 <= metrics["command_reversal_share"] <= 1.0, metrics
    for png in ("fig8_outputs.png", "contact_force.png", "fig7_people.png"):
        assert (out / png).stat().st_size > 10_000


@pytest.mark.slow
@pytest.mark.ros
def test_experiment1_meets_the_goals_over_the_stretch_it_runs(experiment1_run) -> None:
    """From 5 s after the first contact to the end, against the sim's ground truth: the contact force
    (K x the true penetration) within 2 N RMS of 30 N, the depth within 1 mm RMS, the probe's tilts within
    1 deg RMS, robot 1's flange at least 0.68 m from every person, the estimated contour within 2 mm of
    the true one after rigid alignment."""
    out, proc = experiment1_run
    m = json.loads((out / "metrics.json").read_text())
    assert m["contact_force_rms_error_N"] <= 2.0, m
    assert m["depth_rms_error_mm"] <= 1.0, m
    assert max(m["orientation_rms_deg"].values()) <= 1.0, m
    assert m["min_person_distance_m"] >= 0.68, m
    assert m["contour_max_error_mm"] <= 2.0, m


@pytest.mark.slow
@pytest.mark.ros
def test_experiment1_commands_change_by_their_share_of_the_drives_reach(experiment1_run) -> None:
    """In lockstep each command stands for one period, and it changes from the last by at most
    acceleration_share of what the drives reach in that period (config/solver.yaml), so every drive reaches
    it early in the period and the robots' relative motion is what the solver commanded."""
    import numpy as np
    import yaml

    from itasc_core.analysis.bag_reader import read_messages
    from itasc_core.description.cell import find_config_dir

    out, _ = experiment1_run
    prm = yaml.safe_load((find_config_dir() / "solver.yaml").read_text())["solver"]["ros__parameters"]
    sim = yaml.safe_load((find_config_dir() / "sim.yaml").read_text())["sim_bridge"]["ros__parameters"]
    period = 1.0 / float(sim["rates"]["joint_states"])
    reach = float(prm["acceleration_share"]) * np.asarray(prm["acceleration_limits"]) * period
    cmds = np.array([m.msg.data for m in read_messages(out / "bag", ["/joint_velocity_controller/commands"])])
    # the zero commands at the end are the stop (the solver's shutdown, its watchdog once the sim has
    # ended): the drives brake to rest, no control period
    while len(cmds) and not cmds[-1].any():
        cmds = cmds[:-1]
    assert len(cmds) > 1000
    change = np.abs(np.diff(cmds, axis=0))
    assert np.all(change <= reach * (1 + 1e-6) + 1e-12), (change / reach).max(axis=0)
    assert (change / reach).max() > 0.9  # the box did bind: the figure is its share, not a looser one
