"""Cost of the simulated people and sensors on this machine: one scan, one render,
one people update, and simulate_scans' throughput. Prints figures; not a test.

    .venv/bin/python benchmarks/sim_sensors.py [--scenario config/people/many.yaml] [--repeats 200]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pybullet as p

from itasc_sim_bridge.environment import build_environment, load_environment_config
from itasc_sim_bridge.people import People, PeopleScenario, load_nominal_cell, simulate_scans
from itasc_sim_bridge.sensors.camera import Camera
from itasc_sim_bridge.sensors.laser_scanner import LaserScanner

ROOT = Path(__file__).resolve().parents[1]


def link_pose(body: int, name: str) -> np.ndarray:
    idx = {p.getJointInfo(body, j)[12].decode(): j for j in range(p.getNumJoints(body))}
    state = p.getLinkState(body, idx[name], computeForwardKinematics=True)
    T = np.eye(4)
    T[:3, :3] = np.array(p.getMatrixFromQuaternion(state[5])).reshape(3, 3)
    T[:3, 3] = state[4]
    return T


def timed(fn, repeats: int) -> np.ndarray:
    """CPU time [ms] of each call: on a shared 2-core machine wall time mostly measures the neighbours."""
    out = np.empty(repeats)
    for i in range(repeats):
        t0 = time.thread_time()
        fn(i)
        out[i] = time.thread_time() - t0
    return out * 1e3


def report(name: str, ms: np.ndarray, rate_hz: float | None = None) -> None:
    line = f"{name:34s} CPU median {np.median(ms):7.2f} ms   p95 {np.percentile(ms, 95):7.2f} ms"
    if rate_hz:
        line += f"   = {100.0 * np.median(ms) * rate_hz / 1e3:5.1f} % of one core at {rate_hz:g} Hz"
    print(line)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(ROOT / "config/people/experiment1.yaml"))
    ap.add_argument("--repeats", type=int, default=200)
    args = ap.parse_args()

    client = p.connect(p.DIRECT)
    build_environment(client, load_environment_config())
    cell = load_nominal_cell(client)
    scenario = PeopleScenario.from_yaml(args.scenario)
    people = People(client, scenario, seed=0)
    scanner = LaserScanner(client, link_pose(cell, "laser_scanner"))
    cam = Camera(client)
    T1, T2 = link_pose(cell, "camera1_optical_frame"), link_pose(cell, "camera2_optical_frame")
    print(f"scenario {Path(args.scenario).name}: {len(scenario.persons)} persons, {args.repeats} repeats")
    report("people.update", timed(lambda i: people.update(0.04 * i), args.repeats), 25.0)
    report(f"scanner.scan ({scanner.n_beams} beams)", timed(lambda i: scanner.scan(), args.repeats), 25.0)
    n = max(10, args.repeats // 5)
    report(f"camera1 render {cam.width}x{cam.height}", timed(lambda i: cam.render(T1), n), 10.0)
    report(f"camera2 render {cam.width}x{cam.height}", timed(lambda i: cam.render(T2), n), 10.0)
    p.disconnect(client)

    t0, c0 = time.perf_counter(), time.process_time()
    times, _, _, _ = simulate_scans(args.scenario, 60.0, rate=25.0)
    dt, dc = time.perf_counter() - t0, time.process_time() - c0
    print(
        f"simulate_scans 60 s at 25 Hz: {len(times)} scans in {dt:.2f} s wall, {dc:.2f} s CPU "
        f"({len(times) / dc:.0f} scans per CPU second)"
    )


if __name__ == "__main__":
    main()
