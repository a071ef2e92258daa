"""Held-out cells: experiment 1 on cells drawn from seeds, one row of ground-truth figures per seed.

Each seed draws a cell none of the defaults was chosen on (:func:`draw_cell`):

* the workpiece's outline: a random polar outline (``generator: random``) with its greatest curvature
  drawn in 8-12 1/m and its tightest concave stretch in 0.1-0.5 m radius;
* the people: 1-5 persons, the first always walking up to robot 1 (to 0.35-0.6 m of its flange,
  horizontally, from any side the scanner sees), the others walking loops through the room at up to
  1.5 m/s (crossing and occluding each other), walking up to robot 1 as well, or standing next to a robot
  base (never inside the task's minimum distance of robot 1's flange when the cell starts: nothing could
  have kept it); nobody walks through anybody else: a person drawn later waits or steps back where his
  next step would bring him too close to one drawn before (:func:`keep_apart`), over 200 s, longer than a
  run of the whole contour; head heights 1.5-1.9 m (the task assumes 1.7 m);
* the calibration errors: robot 2's base up to 15 mm and 0.5 deg, the workpiece's front plane up to 3 mm
  (height) and 0.5 deg (tilts);
* the contact: friction 0-0.1, the sim's stiffness within +-20 % of the solver's model (5000 N/m).

It writes the cell as a configuration folder (a copy of ``config/`` with the drawn ``workpiece.yaml``,
``people/heldout.yaml`` and ``sim.yaml``), runs ``itasc-experiment experiment1 --lockstep`` on it
(``--duration``: the whole contour by default) on a DDS domain of its own, and prints the run's figures
against the goals, one row per seed; a row names the figures that miss their goal. The last line is
JSON: ``{"seeds", "seeds_all_met", "runs_failed", "all_met", "missed": {figure: seeds}, "rows": [{"seed",
"cell", "figures", "missed"}, ...]}``; a run that fails to produce figures is a row with ``"error"``.
Exit code 0 whether or not the goals are met (it is a benchmark), 1 if a run failed.

    .venv/bin/python benchmarks/scenarios.py --seeds 10 [--first 101] [--duration 160] [--output DIR]
        [--solver NAME=VALUE ...] [--jobs 2]

``--jobs`` runs that many cells at once, each on a DDS domain of its own (a lockstep run's figures do not
depend on the machine's load); the rows come out as the cells finish, the table in seed order.

``--solver`` sets a solver node parameter in every cell: the way to choose a default on seeds other than
the ones it is then reported on.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import queue
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent
sys.path.insert(0, str(ROOT / "scripts"))
sys.path.insert(0, str(ROOT / "benchmarks"))
from config_copy import copy_config  # noqa: E402 - beside this file

#: robot 1's flange (nominal posture) and the two robots' bases in the world frame [m] (config/cell.yaml)
FLANGE_1 = np.array([0.87, 0.0])
BASES = (np.array([0.0, 0.0]), np.array([2.3, 0.0]))
#: where people walk: the scanner's side of the cell (config/environment.yaml) [m]
AREA_X, AREA_Y = (-1.8, 3.8), (-3.1, -0.7)
#: nobody's path comes closer to a base's axis than this [m] (the base's radius and a person's half-width)
BASE_CLEARANCE = 0.55
#: nobody stands closer to robot 1's flange in its start posture than the task's minimum distance [m]: a
#: person inside it when the cell starts breaks the bound before anything can move
START_DISTANCE = float(yaml.safe_load((ROOT / "config" / "task_contour_following.yaml").read_text())
                       ["contour_following"]["min_distance"])
from itasc_core.analysis.report import DEFAULT_STIFFNESS as MODEL_STIFFNESS  # noqa: E402 - N/m, the model's

#: no two people's torso centres come closer than this [m] (torsos are 0.4 m wide), checked every
#: :data:`APART_STEP`; between two checks two walkers close in by at most 0.3 m, so they stay 0.45 m apart
BODY_GAP = 0.5
#: a person waits while his next step would bring him closer than this to somebody drawn before him [m]
YIELD_GAP = 0.8
#: a person who would wait longer than this at one place is drawn again [s]
MAX_WAIT = 10.0
#: the fastest anybody walks [m/s]
MAX_SPEED = 1.5
#: the time step of the people's drawing [s]
APART_STEP = 0.1
#: how many times a person who cannot keep apart is drawn again before he is left out
REDRAWS = 20

#: (label, metrics keys, goal test, digits): the row's figures; a figure misses when the test fails
FIGURES: list[tuple[str, tuple[str, ...], Any, int]] = [
    ("force RMS [N]", ("contact_force_rms_error_N",), lambda v: v <= 2.0, 2),
    ("contact lost [s]", ("contact_lost_s",), lambda v: v == 0.0, 2),
    ("depth [mm]", ("depth_rms_error_mm",), lambda v: v <= 1.0, 2),
    ("theta/phi/psi [deg]", ("orientation_rms_deg.theta", "orientation_rms_deg.phi", "orientation_rms_deg.psi"),
     lambda v: v <= 1.0, 2),
    ("min dist [m]", ("min_person_distance_m",), lambda v: v >= 0.68, 3),
    ("contour max [mm]", ("contour_max_error_mm",), lambda v: v <= 2.0, 2),
    ("curv. tangent/points [%]", ("tangent_curvature_rms_error_pct", "curvature_rms_error_pct"),
     lambda v: v <= 20.0, 1),
    ("camera 1 settled [m]", ("camera1_head_offset_settled_rms_m",), lambda v: v <= 0.05, 2),
]


# ------------------------------------------------------------------------------------------- drawing a cell
def _clear(xy: np.ndarray) -> bool:
    """Whether ``xy`` is clear of both robot bases."""
    return all(np.linalg.norm(xy - b) >= BASE_CLEARANCE for b in BASES)


def _free(xy: np.ndarray) -> bool:
    """Whether a person may walk through ``xy``: in the area and clear of both bases."""
    return AREA_X[0] <= xy[0] <= AREA_X[1] and AREA_Y[0] <= xy[1] <= AREA_Y[1] and _clear(xy)


def _area_point(rng: np.random.Generator, *after: np.ndarray) -> np.ndarray:
    """A point in the area from which the straight walks to and from each of ``after`` keep clear of both
    bases."""
    while True:
        xy = np.array([rng.uniform(*AREA_X), rng.uniform(*AREA_Y)])
        if _free(xy) and all(_walk_clear(xy, q) for q in after):
            return xy


def _walk_clear(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether the straight walk from ``a`` to ``b`` keeps :data:`BASE_CLEARANCE` from both bases' axes."""
    d = b - a
    for base in BASES:
        s = float(np.clip(np.dot(base - a, d) / max(float(np.dot(d, d)), 1e-12), 0.0, 1.0))
        if np.linalg.norm(a + s * d - base) < BASE_CLEARANCE:
            return False
    return True


def _persons(people: dict[str, Any]) -> list[Any]:
    """The sim's persons (:class:`PersonSpec`) of a scenario in config/people/ format."""
    from itasc_sim_bridge.people import PeopleScenario

    return PeopleScenario.from_dict(people).persons


def _body(rng: np.random.Generator) -> dict[str, Any]:
    """A person's build for a head height drawn in 1.5-1.9 m: the sim's default build with hip and torso
    scaled together (neck and head as they are)."""
    default = _persons({"persons": [{"id": 1, "path": [{"xy": [0.0, 0.0]}]}]})[0]
    legs_and_torso = default.hip_height + default.torso[2]
    scale = (rng.uniform(1.5, 1.9) - (default.head_height() - legs_and_torso)) / legs_and_torso
    torso = [default.torso[0], default.torso[1], round(default.torso[2] * scale, 3)]
    return {"hip_height": round(default.hip_height * scale, 3), "torso": torso,
            "gait_frequency": round(rng.uniform(0.75, 1.0), 2),
            "shirt_rgba": [round(float(c), 2) for c in rng.uniform(0.1, 0.9, 3)] + [1.0]}


def _walk_up(rng: np.random.Generator) -> list[dict[str, Any]]:
    """A loop: from a room point up to robot 1's flange (0.35-0.6 m, any side), a wait, away again."""
    while True:
        ang = rng.uniform(-math.pi + 0.35, -0.35)
        near = FLANGE_1 + rng.uniform(0.35, 0.6) * np.array([math.cos(ang), math.sin(ang)])
        if _clear(near):
            break
    start = _area_point(rng, near)
    away = _area_point(rng, near, start)
    speed = lambda: round(float(rng.uniform(0.5, 1.5)), 2)  # noqa: E731 - a draw per leg
    return [{"xy": start.round(3).tolist(), "pause": round(float(rng.uniform(0.0, 6.0)), 1)},
            {"xy": near.round(3).tolist(), "speed": speed(), "pause": round(float(rng.uniform(1.0, 6.0)), 1)},
            {"xy": away.round(3).tolist(), "speed": speed(), "pause": round(float(rng.uniform(0.0, 4.0)), 1)},
            {"xy": start.round(3).tolist(), "speed": speed()}]


def _walk(rng: np.random.Generator) -> list[dict[str, Any]]:
    """A loop through 2-4 room points at 0.5-1.5 m/s, with pauses."""
    points = [_area_point(rng)]
    for _ in range(1, int(rng.integers(2, 5))):
        points.append(_area_point(rng, points[-1], *points[:1]))  # the walk on and the one back to the start
    path = [{"xy": points[0].round(3).tolist(), "pause": round(float(rng.uniform(0.0, 2.0)), 1)}]
    for xy in [*points[1:], points[0]]:
        path.append({"xy": xy.round(3).tolist(), "speed": round(float(rng.uniform(0.5, 1.5)), 2),
                     "pause": round(float(rng.uniform(0.0, 2.0)), 1)})
    return path


def _stand_by_a_base(rng: np.random.Generator) -> list[dict[str, Any]]:
    """Standing still 0.3 m from a robot base's surface (0.55-0.65 m from its axis), on the scanner's side,
    and at least :data:`START_DISTANCE` from robot 1's flange."""
    base = BASES[int(rng.integers(0, 2))]
    while True:
        ang = rng.uniform(-math.pi + 0.3, -0.3)
        xy = base + rng.uniform(0.55, 0.65) * np.array([math.cos(ang), math.sin(ang)])
        if (AREA_X[0] <= xy[0] <= AREA_X[1] and _clear(xy)
                and np.linalg.norm(xy.round(3) - FLANGE_1) >= START_DISTANCE):
            return [{"xy": xy.round(3).tolist()}]


def _person(rng: np.random.Generator, pid: int, kind: str) -> dict[str, Any]:
    """One person of ``kind`` (``walk_up``, ``walk`` or ``stand``) in config/people/ format."""
    path = {"walk_up": _walk_up, "walk": _walk, "stand": _stand_by_a_base}[kind](rng)
    person = {"id": pid, **_body(rng), "path": path}
    if kind == "stand":
        person["heading"] = round(float(rng.uniform(-math.pi, math.pi)), 3)
    else:
        person["loop"] = True
        person["appear"] = round(float(rng.uniform(0.0, 10.0)), 1)
    return person


def _path_knots(path: Any, lo: float, hi: float) -> np.ndarray:
    """The times [s after the path's start] of ``path``'s own waypoints strictly between ``lo`` and ``hi``,
    a looping path's repeated."""
    base = path.times - path.times[0]
    if path.loop:
        period = float(base[-1])
        base = (base[:-1][None, :] + period * np.arange(int(lo // period), int(hi // period) + 1)[:, None]).ravel()
    return base[(base > lo + 1e-9) & (base < hi - 1e-9)]


def keep_apart(person: dict[str, Any], others: list[np.ndarray], horizon: float) -> dict[str, Any] | None:
    """``person`` (config/people/ format) retimed so that he never comes within :data:`BODY_GAP` of the
    ``others`` (their torso positions every :data:`APART_STEP` from 0 to ``horizon`` [s], NaN while
    absent), or None if he cannot: he appears once his start is :data:`YIELD_GAP` clear of everybody, and
    walks on along his path while his next step keeps him that clear of everybody, and otherwise takes
    whichever of a step on, waiting and a step back keeps him farthest from the nearest, waiting at most
    :data:`MAX_WAIT` at a time. The retimed path is unrolled up to ``horizon`` as waypoints with arrival
    times (after it he stands); one who never has to wait, and a standing person, is kept as he is."""
    path = _persons({"persons": [person]})[0].path
    n = int(round(horizon / APART_STEP)) + 1
    grid = np.arange(n) * APART_STEP
    own = path.positions(path.start + grid)  # where he is after tau seconds of walking, tau on the grid
    standing = len(path.times) == 1

    def nearest(xy: np.ndarray, k: int, among: list[np.ndarray] = others) -> float:
        return min((math.hypot(xy[0] - o[k, 0], xy[1] - o[k, 1]) for o in among if not math.isnan(o[k, 0])),
                   default=math.inf)

    # the others standing where they will appear until they do, for the bound on how soon one comes close
    waiting = [np.where(np.isnan(o), o[np.argmax(~np.isnan(o[:, 0]))], o) for o in others]

    first = int(math.ceil(path.start / APART_STEP - 1e-9))
    appear = next((k for k in range(first, n) if nearest(own[0], k) >= YIELD_GAP), None)
    if appear is None or (standing and appear != first):
        return None
    taus, waited, k = [0], 0, appear + 1
    while k < n:
        now = taus[-1]
        # nobody can come within YIELD_GAP of him for ``free`` steps: he walks on
        gap = nearest(own[now], k - 1, waiting)
        free = n - k if gap == math.inf else min(int((gap - YIELD_GAP) / (2 * MAX_SPEED * APART_STEP)), n - k)
        if free > 0 and now + free < n:
            taus.extend(range(now + 1, now + 1 + free))
            k, waited = k + free, 0
            continue
        # on along his path if that keeps him clear, else whichever of on, wait and back keeps him farthest
        options = [t for t in (now + 1, now, now - 1) if 0 <= t < n]
        gaps = [nearest(own[t], k) for t in options]
        pick = 0 if gaps[0] >= YIELD_GAP else int(np.argmax(gaps))
        tau = options[pick]
        if gaps[pick] < BODY_GAP:
            return None
        waited = 0 if tau != taus[-1] else waited + 1
        if waited * APART_STEP > MAX_WAIT and not standing:
            return None
        taus.append(tau)
        k += 1
    if standing or (appear == first and taus == list(range(len(taus)))):
        return person  # he never waits
    # the knots where he starts or stops walking, and his path's own waypoints while he walks
    slope = np.diff(taus)
    turns = [0, *(i for i in range(1, len(slope)) if slope[i] != slope[i - 1]), len(taus) - 1]

    def knot(xy: np.ndarray, t: float) -> dict[str, Any]:
        return {"xy": [round(float(v), 6) for v in xy], "t": round(float(t), 6)}

    waypoints = []
    for i, j in zip(turns, turns[1:], strict=False):
        waypoints.append(knot(own[taus[i]], grid[appear + i]))
        if taus[j] != taus[i]:  # his own waypoints (corners, pauses) on the way, none within 1 ms of an end
            a, b = taus[i] * APART_STEP, taus[j] * APART_STEP
            way = _path_knots(path, min(a, b) + 1e-3, max(a, b) - 1e-3)
            for tk in (way if b > a else way[::-1]):
                waypoints.append(knot(path.positions(path.start + tk), grid[appear + i] + abs(tk - a)))
    waypoints.append(knot(own[taus[-1]], grid[n - 1]))
    out = {k: v for k, v in person.items() if k not in ("loop", "path")}
    out["appear"] = round(float(grid[appear]), 6)
    out["path"] = waypoints
    return out


def draw_people(rng: np.random.Generator, seed: int = 0, duration: float = 200.0) -> dict[str, Any]:
    """A people scenario (config/people/ format) of ``duration`` [s]: 1-5 persons, the first walking up to
    robot 1, each later one kept apart from those before him (:func:`keep_apart`); one who cannot be is
    drawn again (from a generator of his own, of ``seed``, so that the rest of the cell stays as drawn), up
    to :data:`REDRAWS` times, then left out."""
    persons, tracks = [], []
    n = int(round(duration / APART_STEP)) + 1
    grid = np.arange(n) * APART_STEP
    for i in range(int(rng.integers(1, 6))):
        kind = "walk_up" if i == 0 else str(rng.choice(["walk_up", "walk", "stand"], p=[0.3, 0.5, 0.2]))
        person = None
        for attempt in range(REDRAWS + 1):
            draw = rng if attempt == 0 else np.random.default_rng([20261224, seed, i, attempt])
            person = keep_apart(_person(draw, len(persons) + 1, kind), tracks, duration)
            if person is not None:
                break
        if person is None:
            continue
        spec = _persons({"persons": [person]})[0]
        xy = spec.path.positions(grid)
        xy[grid < spec.appear] = np.nan
        persons.append(person)
        tracks.append(xy)
    return {"duration": duration, "persons": persons}


def _pose_error(rng: np.random.Generator, max_shift: float, max_tilt_deg: float) -> list[float]:
    """``[dx, dy, dz, droll, dpitch, dyaw]`` [m, rad]: a shift of up to ``max_shift`` and a rotation of up to
    ``max_tilt_deg`` about a random axis (small angles)."""
    d = rng.normal(size=3)
    shift = d / np.linalg.norm(d) * rng.uniform(0.2, 1.0) * max_shift
    a = rng.normal(size=3)
    rot = a / np.linalg.norm(a) * math.radians(rng.uniform(0.2, 1.0) * max_tilt_deg)
    return [round(float(v), 5) for v in (*shift, *rot)]


def draw_cell(seed: int) -> dict[str, Any]:
    """The held-out cell of ``seed``: ``{"workpiece", "people", "sim"}`` (the drawn parts of each file)."""
    rng = np.random.default_rng([20261224, seed])
    plane = _pose_error(rng, 0.003, 0.5)
    plane[0] = plane[1] = plane[5] = 0.0  # the front plane's height and two tilts only (loop d)
    return {
        "workpiece": {"generator": "random", "seed": int(seed), "perimeter": 1.6,
                      "max_curvature": round(float(rng.uniform(8.0, 12.0)), 2),
                      "min_concave_radius": round(float(rng.uniform(0.1, 0.5)), 3)},
        "people": draw_people(rng, seed),
        "sim": {"calibration": {"robot2_base": _pose_error(rng, 0.015, 0.5), "workpiece": plane},
                "ft": {"friction": round(float(rng.uniform(0.0, 0.1)), 3),
                       "stiffness": round(MODEL_STIFFNESS * float(rng.uniform(0.8, 1.2)), 1)}},
    }


def write_config(cell: dict[str, Any], folder: Path, solver: dict[str, Any] | None = None) -> Path:
    """``config/`` copied to ``folder`` with the cell's workpiece, people and sim parameters in it, and the
    solver node's parameters ``solver`` (name: value) set in its ``solver.yaml``."""

    def sim(doc: dict[str, Any]) -> None:
        prm = doc["sim_bridge"]["ros__parameters"]
        prm["people_scenario"] = "heldout"
        prm["calibration"].update(cell["sim"]["calibration"])
        prm["ft"].update(cell["sim"]["ft"])

    copy_config(folder, {
        "workpiece.yaml": lambda doc: doc.update(contour=dict(cell["workpiece"])),
        "sim.yaml": sim,
        "experiment1.yaml": lambda doc: doc["nodes"]["sim_bridge"]["parameters"].update(people_scenario="heldout"),
        "solver.yaml": lambda doc: doc["solver"]["ros__parameters"].update(solver or {}),
    })
    (folder / "people" / "heldout.yaml").write_text(yaml.safe_dump(cell["people"], sort_keys=False),
                                                   encoding="utf-8")
    return folder


def describe(cell: dict[str, Any]) -> str:
    """One line naming what was drawn."""
    cal, ft, wp = cell["sim"]["calibration"], cell["sim"]["ft"], cell["workpiece"]
    b = np.asarray(cal["robot2_base"])
    heads = [round(p.head_height(), 2) for p in _persons(cell["people"])]
    return (f"outline kappa<={wp['max_curvature']} 1/m concave>={wp['min_concave_radius']} m; "
            f"{len(heads)} people (heads {heads} m); robot 2 base {1e3 * np.linalg.norm(b[:3]):.1f} mm "
            f"{math.degrees(np.linalg.norm(b[3:])):.2f} deg; plane {1e3 * abs(cal['workpiece'][2]):.1f} mm "
            f"{math.degrees(np.linalg.norm(cal['workpiece'][3:5])):.2f} deg; friction {ft['friction']}, "
            f"stiffness {ft['stiffness'] / MODEL_STIFFNESS:.2f} x model")


# --------------------------------------------------------------------------------------------- a run's row
def _value(metrics: dict[str, Any], key: str) -> float | None:
    """The figure ``key`` (dotted: ``orientation_rms_deg.theta``) as a number, None when absent."""
    from results import _get

    v = _get(metrics, key)
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None


def row(metrics: dict[str, Any]) -> tuple[dict[str, float | None], list[str]]:
    """The figures of one run and the labels of those that miss their goal (a missing figure misses)."""
    figures, missed = {}, []
    if not metrics.get("contact"):
        missed.append("contact never made")
    for label, keys, ok, _ in FIGURES:
        vals = [_value(metrics, k) for k in keys]
        figures.update(zip(keys, vals, strict=True))
        if any(v is None or not ok(v) for v in vals):
            missed.append(label)
    return figures, missed


def run_seed(seed: int, duration: float | None, out: Path, domain: int, solver: dict[str, Any] | None = None
             ) -> dict[str, Any]:
    """Draw, write and run the cell of ``seed`` (with the solver parameters ``solver``); its row (``"error"``
    if the run gave no figures)."""
    cell = draw_cell(seed)
    config = write_config(cell, out / f"seed{seed}" / "config", solver)
    run_out = out / f"seed{seed}" / "run"
    if run_out.exists():
        shutil.rmtree(run_out)  # a run of the same seed before: this one starts afresh
    cmd = [str(VENV_BIN / "itasc-experiment"), "experiment1", "--lockstep", "--rtf", "0",
           "--config-dir", str(config), "--output", str(run_out)]
    if duration is not None:
        cmd += ["--duration", str(duration)]
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    log = out / f"seed{seed}" / "experiment.log"
    with open(log, "wb") as f:
        code = subprocess.run(cmd, env=env, stdout=f, stderr=subprocess.STDOUT).returncode
    result: dict[str, Any] = {"seed": seed, "cell": describe(cell)}
    metrics_path = run_out / "metrics.json"
    if code != 0 or not metrics_path.is_file():
        result["error"] = f"itasc-experiment exited {code}; see {log}"
        return result
    result["figures"], result["missed"] = row(json.loads(metrics_path.read_text(encoding="utf-8")))
    return result


def table(rows: list[dict[str, Any]]) -> str:
    """The rows as a Markdown table (a figure that misses its goal in bold)."""
    head = "| seed | " + " | ".join(label for label, *_ in FIGURES) + " |"
    lines = [head, "|" + "---|" * (len(FIGURES) + 1)]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['seed']} | {r['error']} |" + " |" * (len(FIGURES) - 1))
            continue
        cells = []
        for label, keys, _, digits in FIGURES:
            text = " / ".join("-" if r["figures"][k] is None else f"{r['figures'][k]:.{digits}f}" for k in keys)
            cells.append(f"**{text}**" if label in r["missed"] else text)
        lines.append(f"| {r['seed']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The benchmark's last line: how many seeds met every goal, how often each figure missed, the rows."""
    met = [r for r in rows if "error" not in r and not r["missed"]]
    missed = {label: sum(label in r.get("missed", []) for r in rows) for label, *_ in FIGURES}
    return {"seeds": len(rows), "seeds_all_met": len(met), "runs_failed": sum("error" in r for r in rows),
            "all_met": len(met) == len(rows), "missed": missed, "rows": rows}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="scenarios.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=10, help="how many cells (default 10)")
    ap.add_argument("--first", type=int, default=101, help="the first seed (default 101)")
    ap.add_argument("--duration", type=float, default=None,
                    help="sim seconds per run (default: experiment 1's, the whole contour)")
    ap.add_argument("--output", type=Path, default=ROOT / "output" / "benchmarks" / "scenarios")
    ap.add_argument("--domain", type=int, default=None,
                    help="ROS_DOMAIN_ID (default: 60 + this pid % 40); with --jobs, job k uses this + k")
    ap.add_argument("--jobs", type=int, default=1,
                    help="cells run at once, each on a DDS domain of its own (default 1)")
    ap.add_argument("--solver", action="append", default=[], metavar="NAME=VALUE",
                    help="a solver node parameter for every cell, instead of config/solver.yaml's (repeatable; "
                         "the value in YAML: 0.5, present, [1, 2])")
    args = ap.parse_args(argv)
    if args.seeds < 1:
        ap.error("--seeds must be at least 1")
    if args.jobs < 1:
        ap.error("--jobs must be at least 1")
    solver = {}
    for item in args.solver:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            ap.error(f"--solver takes NAME=VALUE, got {item!r}")
        try:
            solver[name.strip()] = yaml.safe_load(value)
        except yaml.YAMLError as e:
            ap.error(f"--solver {name}: not a YAML value ({e})")
    args.output.mkdir(parents=True, exist_ok=True)
    domain = args.domain if args.domain is not None else 60 + os.getpid() % 40
    seeds = list(range(args.first, args.first + args.seeds))
    jobs = min(args.jobs, len(seeds))
    free = queue.SimpleQueue()  # the jobs' domains: a cell takes one while it runs
    for k in range(jobs):
        free.put(domain + k)

    def run(seed: int) -> dict[str, Any]:
        d = free.get()
        try:
            return run_seed(seed, args.duration, args.output, d, solver)
        finally:
            free.put(d)

    rows = []
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        for r in (f.result() for f in as_completed([pool.submit(run, seed) for seed in seeds])):
            rows.append(r)
            status = r.get("error") or ("all goals met" if not r["missed"] else "missed: " + ", ".join(r["missed"]))
            print(f"seed {r['seed']}: {r['cell']}\n  {status}", flush=True)
    rows.sort(key=lambda r: r["seed"])
    print(table(rows))
    print(json.dumps(summary(rows)))
    return 1 if any("error" in r for r in rows) else 0


if __name__ == "__main__":
    sys.exit(main())
