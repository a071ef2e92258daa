"""The held-out cell matrix (benchmarks/scenarios.py): what it draws stays within the issue's ranges, the
cells it writes load in the sim, and two short seeds run end to end with their figures from ground truth."""

from __future__ import annotations

import itertools
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import scenarios  # noqa: E402 - the benchmark's own module

SEEDS = range(1, 201)
#: the people's check times [s]: over the drawn scenario's 200 s
TIMES = np.arange(0.0, 200.0, 0.02)


def _waypoints(person: dict) -> np.ndarray:
    return np.array([wp["xy"] for wp in person["path"]], dtype=float)


def test_every_drawn_cell_is_within_the_ranges() -> None:
    from itasc_sim_bridge.people import PeopleScenario

    counts = set()
    for seed in SEEDS:
        cell = scenarios.draw_cell(seed)
        persons = cell["people"]["persons"]
        counts.add(len(persons))
        assert 1 <= len(persons) <= 5
        # the first walks up to robot 1's flange, from the scanner's side, to 0.35-0.6 m
        near = np.linalg.norm(_waypoints(persons[0]) - scenarios.FLANGE_1, axis=1).min()
        assert 0.35 - 1e-3 <= near <= 0.6 + 1e-3, (seed, near)
        specs = PeopleScenario.from_dict(cell["people"]).persons
        heads = [spec.head_height() for spec in specs]
        assert all(1.5 - 1e-2 <= h <= 1.9 + 1e-2 for h in heads), (seed, heads)
        # walking speeds up to 1.5 m/s, and nobody walks through anybody else (torsos are 0.4 m wide)
        for spec in specs:
            dt, step = np.diff(spec.path.times), np.hypot(*np.diff(spec.path.xy, axis=0).T)
            assert (step[dt > 0] / dt[dt > 0] <= 1.5 + 1e-5).all() and (step[dt <= 0] < 1e-5).all(), (seed, spec.id)
        tracks = [np.where((TIMES >= spec.appear)[:, None], spec.path.positions(TIMES), np.nan) for spec in specs]
        for a, b in itertools.combinations(tracks, 2):
            assert not (np.linalg.norm(a - b, axis=1) <= 0.45).any(), seed
        for track, base in itertools.product(tracks, scenarios.BASES):  # nor through a robot base
            assert not (np.linalg.norm(track - base, axis=1) < scenarios.BASE_CLEARANCE - 1e-3).any(), seed
        for p in persons:
            xy = _waypoints(p)
            assert (xy[:, 1] < 0.0).all(), (seed, p["id"])  # in the scanner's half of the room
            assert all(wp.get("speed", 1.0) <= 1.5 for wp in p["path"])
            if p.get("appear", 0.0) == 0.0:  # there when the cell starts: outside the minimum distance
                assert np.linalg.norm(xy[0] - scenarios.FLANGE_1) >= 0.7, (seed, p["id"], xy[0])
        cal = cell["sim"]["calibration"]
        base = np.asarray(cal["robot2_base"])
        assert np.linalg.norm(base[:3]) <= 0.015 + 1e-5 and np.linalg.norm(base[3:]) <= math.radians(0.5) + 1e-5
        plane = np.asarray(cal["workpiece"])
        assert abs(plane[2]) <= 0.003 + 1e-5 and np.linalg.norm(plane[3:5]) <= math.radians(0.5) + 1e-5
        assert plane[0] == plane[1] == plane[5] == 0.0
        assert 0.0 <= cell["sim"]["ft"]["friction"] <= 0.1
        assert 0.8 * 5000.0 - 0.1 <= cell["sim"]["ft"]["stiffness"] <= 1.2 * 5000.0 + 0.1
        wp = cell["workpiece"]
        assert 8.0 <= wp["max_curvature"] <= 12.0 and 0.1 <= wp["min_concave_radius"] <= 0.5
    assert counts == {1, 2, 3, 4, 5}
    assert scenarios.draw_cell(7) == scenarios.draw_cell(7)  # a seed is one cell
    assert scenarios.draw_cell(7) != scenarios.draw_cell(8)


def test_a_person_whose_path_crosses_an_earlier_ones_waits_for_him() -> None:
    """Two walkers whose paths cross at the same moment: the second waits (or steps back) until the first has
    passed, stays 0.45 m from him all along, and then walks his whole path as drawn, later."""
    from itasc_sim_bridge.people import PeopleScenario

    first = {"id": 1, "path": [{"xy": [0.0, -2.0]}, {"xy": [3.0, -2.0], "speed": 1.0}]}
    second = {"id": 2, "path": [{"xy": [1.5, -3.5]}, {"xy": [1.5, -0.5], "speed": 1.0}]}
    grid = np.arange(0.0, 20.0 + 1e-9, scenarios.APART_STEP)
    a = PeopleScenario.from_dict({"persons": [first]}).persons[0]
    retimed = scenarios.keep_apart(second, [a.path.positions(grid)], 20.0)
    assert retimed is not None and retimed != second
    b = PeopleScenario.from_dict({"persons": [retimed]}).persons[0]
    t = np.arange(0.0, 20.0, 0.01)
    assert np.linalg.norm(a.path.positions(t) - b.path.positions(t), axis=1).min() > 0.45
    assert np.allclose(b.path.positions(20.0), [1.5, -0.5])
    crossed = t[np.argmax(b.path.positions(t)[:, 1] >= -2.0)]
    assert crossed > 1.5 + 0.3  # later than drawn (he would have crossed at 1.5 s, right on the first)
    # a standing person the first walks through cannot be kept apart: drawn again
    assert scenarios.keep_apart({"id": 3, "path": [{"xy": [1.5, -2.0]}]}, [a.path.positions(grid)], 20.0) is None


def test_a_written_cell_loads_in_the_sim(tmp_path: Path) -> None:
    from itasc_sim_bridge.config import load_sim_config
    from itasc_sim_bridge.people import PeopleScenario
    from itasc_sim_bridge.workpiece import Contour

    for seed in (3, 4):
        cell = scenarios.draw_cell(seed)
        folder = scenarios.write_config(cell, tmp_path / f"seed{seed}", {"lower_level_reach": 0.5})
        prm = load_sim_config(folder / "sim.yaml")
        assert prm["people_scenario"] == "heldout"
        assert prm["calibration.robot2_base"] == cell["sim"]["calibration"]["robot2_base"]
        assert prm["ft.stiffness"] == cell["sim"]["ft"]["stiffness"]
        scene = PeopleScenario.from_yaml(folder / "people" / "heldout.yaml")
        assert len(scene.persons) == len(cell["people"]["persons"])
        doc = yaml.safe_load((folder / "workpiece.yaml").read_text(encoding="utf-8"))
        contour = Contour.from_config(doc["contour"])
        assert contour is not None
        exp = yaml.safe_load((folder / "experiment1.yaml").read_text(encoding="utf-8"))
        assert exp["nodes"]["sim_bridge"]["parameters"]["people_scenario"] == "heldout"
        solver = yaml.safe_load((folder / "solver.yaml").read_text(encoding="utf-8"))["solver"]["ros__parameters"]
        assert solver["lower_level_reach"] == 0.5 and solver["acceleration_share"] == 0.7


def test_a_solver_override_without_a_value_is_refused() -> None:
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "scenarios.py"), "--solver", "lower_level_reach"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "--solver takes NAME=VALUE" in out.stderr and "Traceback" not in out.stderr


def test_the_rows_flag_every_figure_that_misses_its_goal() -> None:
    good = {"contact": True, "contact_force_rms_error_N": 0.5, "contact_lost_s": 0.0, "depth_rms_error_mm": 0.3,
            "orientation_rms_deg": {"theta": 0.5, "phi": 0.4, "psi": 0.3}, "min_person_distance_m": 0.75,
            "contour_max_error_mm": 1.0, "tangent_curvature_rms_error_pct": 5.0, "curvature_rms_error_pct": 12.0,
            "camera1_head_offset_settled_rms_m": 0.04}
    assert scenarios.row(good)[1] == []
    bad = dict(good, contact_force_rms_error_N=2.5, min_person_distance_m=0.6, curvature_rms_error_pct=25.0)
    del bad["camera1_head_offset_settled_rms_m"]
    assert scenarios.row(bad)[1] == ["force RMS [N]", "min dist [m]", "curv. tangent/points [%]",
                                     "camera 1 settled [m]"]
    assert "contact never made" in scenarios.row({"contact": False})[1]


@pytest.mark.ros
@pytest.mark.slow
def test_two_short_seeds_run_end_to_end(tmp_path: Path, ros_env: dict[str, str]) -> None:
    """Seeds 1 and 2, 15 s each (the approach, the first 8 s of following, and the first person's walk up to
    robot 1, there from 6.6-6.8 s), a solver parameter set through ``--solver`` (to its default value), both at
    once (``--jobs 2``: this test's domain and the next): every run ends with its figures, and robot 1 keeps
    the minimum distance from the people drawn to walk up to it."""
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "scenarios.py"), "--seeds", "2", "--first", "1",
                          "--duration", "15", "--output", str(tmp_path), "--domain", ros_env["ROS_DOMAIN_ID"],
                          "--jobs", "2",
                          "--solver", "joint_limit_margin=0.02"],
                         env=ros_env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert [r["seed"] for r in result["rows"]] == [1, 2]
    for r in result["rows"]:
        assert "error" not in r, r
        assert all(v is not None for v in r["figures"].values()), r
        assert "contact never made" not in r["missed"], r
        assert r["figures"]["min_person_distance_m"] >= 0.68, r


def test_bad_jobs_are_refused() -> None:
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "scenarios.py"), "--jobs", "0"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "--jobs must be at least 1" in out.stderr and "Traceback" not in out.stderr


def test_jobs_run_cells_at_once_each_on_a_domain_of_its_own(monkeypatch, capsys, tmp_path: Path) -> None:
    """``--jobs 2``: two cells run at a time, never two on one DDS domain, and the table comes out in seed
    order whatever order the cells finish in (the cells' runs themselves are timed by the sleep here)."""
    import threading

    running: dict[int, int] = {}
    seen: list[tuple[int, int]] = []
    most = [0]
    lock = threading.Lock()

    def run_seed(seed, duration, out, domain, solver=None):
        with lock:
            assert domain not in running.values(), (seed, domain, running)
            running[seed] = domain
            most[0] = max(most[0], len(running))
            seen.append((seed, domain))
        time.sleep(0.3 if seed % 2 else 0.05)  # odd seeds finish after the even ones started with them
        with lock:
            del running[seed]
        return {"seed": seed, "cell": "drawn", "figures": {k: 1.0 for _, keys, _, _ in scenarios.FIGURES
                                                          for k in keys}, "missed": []}

    monkeypatch.setattr(scenarios, "run_seed", run_seed)
    assert scenarios.main(["--seeds", "5", "--first", "11", "--jobs", "2", "--domain", "40",
                           "--output", str(tmp_path)]) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert [r["seed"] for r in result["rows"]] == [11, 12, 13, 14, 15]
    assert most[0] == 2 and {d for _, d in seen} == {40, 41}
