"""The people tracker replayed offline on recorded runs, against the sim's ground truth; not a test.

    .venv/bin/python benchmarks/tracker_replay.py RUN [RUN ...] [--near 1.0] [--threshold 0.1]

A RUN is a directory holding a recorded bag (``*.mcap`` anywhere below it) and, when the run came from
``benchmarks/scenarios.py`` or ``itasc-experiment``, its ``config/tracker.yaml`` (else the node's defaults).
The bag's ``/scan`` goes through :class:`~itasc_people_tracker.tracker.PeopleTracker` in recorded order, with
the recorded ``/robot_description`` and ``/joint_states`` for the robot mask and ``/people/reference_point``
(robot 1's flange, from the solver) as the point the closest person is measured from, as in the node. So a
change to the tracker is judged on the scans of the full graph's runs in seconds, without running the graph
again (whose runs differ from one to the next).

Per run, on the scans after ``--from`` (the background's start-up) where the true closest person
(``/sim/ground_truth/people``) is within ``--near`` of the reference: how much the tracker's closest person
overestimates the distance (the minimum-distance constraint's input; an overestimate lets the robot nearer
than its bound), its largest value and RMS, the scans overestimated by more than ``--threshold``, and the
episodes of those; how much slower the tracker has the closest person coming at the reference than he
does (the constraint's damper brakes on that speed): the largest such underestimate and the RMS error of
the approach speed; and the scans the tracker failed on (dropped, as the node drops them). The last line
is JSON, one entry per run.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from itasc_core.analysis.bag_reader import read_messages
from itasc_people_tracker.node import PARAMETERS, tracker_config
from itasc_people_tracker.robot_mask import RobotMask
from itasc_people_tracker.tracker import PeopleTracker, regions_from_flat

TOPICS = ("/scan", "/joint_states", "/people/reference_point", "/robot_description", "/sim/ground_truth/people")


@dataclass
class Replay:
    """Per scan after the start-up: stamp [s], true and estimated distance of the closest person [m] and
    the speed [m/s] at which each has him coming at the reference (``-d'`` of the distance, NaN without an
    estimate or a previous ground truth)."""

    stamp: np.ndarray
    true_distance: np.ndarray
    estimated_distance: np.ndarray
    true_approach: np.ndarray
    estimated_approach: np.ndarray
    dropped: list[str]  # the scans the tracker failed on (the node drops them too): stamp and error


def approach_speed(position: np.ndarray, velocity: np.ndarray, reference: np.ndarray) -> float:
    """How fast [m/s] someone at ``position`` moving at ``velocity`` comes at ``reference`` (all world, m and
    m/s): ``-(p - r) . v / |p - r|``, the rate at which the distance shrinks."""
    away = position - reference
    return float(-(away @ velocity) / max(float(np.linalg.norm(away)), 1e-9))


def parameters(run: Path) -> dict:
    """The tracker node's parameters of ``run`` (its config/tracker.yaml over the node's defaults)."""
    values = {name: default for name, (default, _, _) in PARAMETERS.items()}
    path = run / "config" / "tracker.yaml"
    if path.exists():
        values.update(yaml.safe_load(path.read_text())["people_tracker"]["ros__parameters"])
    return values


def replay(run: Path, start: float = 2.0) -> Replay:
    """Run the tracker over the run's recorded scans; distances from ``/people/reference_point``."""
    bags = sorted(run.rglob("*.mcap"))
    if not bags:
        raise FileNotFoundError(f"{run}: no recorded bag (*.mcap) below it")
    prm = parameters(run)
    pose = tuple(float(v) for v in prm["scanner_pose"])
    tracker = PeopleTracker(tracker_config(prm.get, str(prm["method"]), pose,
                                           regions_from_flat(prm["ignore_regions"])))
    tracker.set_reference(np.asarray(prm["closest_to"], dtype=float))
    timeout = float(prm["reference_timeout"])
    mask, joints, truth = None, None, None
    truth_velocity, truth_stamp = None, None
    reference, reference_stamp = None, -math.inf
    rows = []
    dropped: list[str] = []
    for m in read_messages(bags[0].parent, TOPICS):
        if m.topic == "/robot_description" and not prm["robot_description"]:
            mask = RobotMask(m.msg.data, float(prm["robot_mask_margin"]))
            tracker.set_robot_mask(mask)
        elif m.topic == "/joint_states":
            joints = (list(m.msg.name), list(m.msg.position))
        elif m.topic == "/people/reference_point":
            reference, reference_stamp = np.array([m.msg.point.x, m.msg.point.y]), m.stamp
        elif m.topic == "/sim/ground_truth/people":
            now = np.array([[p.position.x, p.position.y] for p in m.msg.poses]).reshape(-1, 2)
            same = truth is not None and truth.shape == now.shape and m.stamp > truth_stamp
            truth_velocity = (now - truth) / (m.stamp - truth_stamp) if same else None
            truth, truth_stamp = now, m.stamp
        elif m.topic == "/scan":
            if mask is not None and joints is not None:
                mask.set_joint_positions(*joints)
            ref = reference if reference is not None and m.stamp - reference_stamp <= timeout else None
            tracker.set_reference(ref if ref is not None else np.asarray(prm["closest_to"], dtype=float))
            s = m.msg
            try:
                out = tracker.step(m.stamp, np.asarray(s.ranges), s.angle_min, s.angle_increment, s.range_min,
                                   s.range_max, s.angle_max)
            except Exception as e:  # as the node does: the scan is dropped, and counted
                dropped.append(f"{m.stamp:.2f} s: {type(e).__name__}: {e}")
                continue
            if m.stamp < start or truth is None or not len(truth):
                continue
            r = tracker.reference
            c = out.closest
            est = math.inf if c is None else float(np.linalg.norm(c.position - r))
            est_approach = math.nan if c is None else approach_speed(c.position, c.velocity, r)
            near = int(np.argmin(np.linalg.norm(truth - r, axis=1)))
            true_approach = math.nan if truth_velocity is None else approach_speed(truth[near], truth_velocity[near], r)
            rows.append((m.stamp, float(np.linalg.norm(truth[near] - r)), est, true_approach, est_approach))
    a = np.array(rows).reshape(-1, 5)
    return Replay(a[:, 0], a[:, 1], a[:, 2], a[:, 3], a[:, 4], dropped)


def figures(rep: Replay, near: float, threshold: float) -> dict:
    """The overestimate ``estimated - true`` [m] on the scans with the true distance below ``near``."""
    sel = rep.true_distance < near
    over = (rep.estimated_distance - rep.true_distance)[sel]
    stamps = rep.stamp[sel]
    episodes: list[list[float]] = []  # [first, last, largest overestimate, true distance there]
    for t, o, d in zip(stamps, over, rep.true_distance[sel], strict=True):
        if o <= threshold:
            continue
        if episodes and t - episodes[-1][1] <= 0.2:
            e = episodes[-1]
            e[1] = t
            if o > e[2]:
                e[2], e[3] = o, d
        else:
            episodes.append([t, t, o, d])
    finite = np.minimum(over, 10.0)  # no confirmed track at all counts as 10 m off
    slower = (rep.true_approach - rep.estimated_approach)[sel]
    slower = slower[np.isfinite(slower)]
    return {
        "scans_near": int(sel.sum()),
        "largest_overestimate": float(finite.max()) if len(over) else 0.0,
        "rms_error": float(np.sqrt(np.mean(finite**2))) if len(over) else 0.0,
        "scans_over_threshold": int((over > threshold).sum()),
        "episodes": [[round(v, 3) for v in e] for e in episodes],
        "largest_approach_underestimate": float(slower.max()) if len(slower) else 0.0,
        "approach_rms_error": float(np.sqrt(np.mean(slower**2))) if len(slower) else 0.0,
        "dropped_scans": rep.dropped,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", type=Path, help="run directories (a bag below each)")
    ap.add_argument("--near", type=float, default=1.0, help="score scans whose true closest person is nearer [m]")
    ap.add_argument("--threshold", type=float, default=0.1, help="an overestimate counted as one [m]")
    ap.add_argument("--from", dest="start", type=float, default=2.0, help="score from this stamp on [s]")
    args = ap.parse_args(argv)
    result = {}
    print(f"{'run':<28} {'scans':>6} {'largest':>8} {'rms':>6} {'over':>5} {'slower':>7} {'rms':>6}  episodes "
          "(from-to s: overestimate at true distance, m)")
    for run in args.runs:
        try:
            f = figures(replay(run, args.start), args.near, args.threshold)
        except (FileNotFoundError, KeyError, ValueError) as e:
            print(f"tracker_replay: {run}: {e}", file=sys.stderr)
            return 1
        result[str(run)] = f
        eps = ", ".join(f"{a:.2f}-{b:.2f}: {o:.2f} at {d:.2f}" for a, b, o, d in f["episodes"])
        print(f"{str(run)[-28:]:<28} {f['scans_near']:>6} {f['largest_overestimate']:>8.3f} {f['rms_error']:>6.3f} "
              f"{f['scans_over_threshold']:>5} {f['largest_approach_underestimate']:>7.2f} "
              f"{f['approach_rms_error']:>6.2f}  {eps}", flush=True)
        for d in f["dropped_scans"]:
            print(f"    scan dropped at {d}")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
