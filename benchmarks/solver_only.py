"""Time per solve of the prioritised solver alone, on the paper's problem size (not a test).

The paper's task: 10 primary rows (9 equalities + the minimum-distance
inequality) and 12 secondary rows (the nominal posture) on 12 joints. The
rows are drawn at random (well conditioned, like the cell away from
singularities) and the right-hand side drifts a little from step to step, as
in a control loop, so the active-set warm start is exercised as in use.

Cases: the inequality inactive / active, joint velocity limits loose / biting,
and the DAQP hierarchical backend on the same problems; plus the EKF's
predict and a scalar update on 7 uncertainty coordinates.

    .venv/bin/python benchmarks/solver_only.py [--steps N]

Prints median and p99 per call in microseconds and, last, one JSON line.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from itasc_core.control import Level, PrioritySolver
from itasc_core.estimation import UncertaintyEKF

N = 12


def _problem(rng: np.random.Generator):
    A1 = rng.standard_normal((9, N)) * 0.5
    a = rng.standard_normal(N) * 0.5
    b1 = A1 @ rng.uniform(-0.2, 0.2, N)
    q_err = rng.uniform(-0.5, 0.5, N)
    return A1, a, b1, q_err


def _levels(A1, a, b1, q_err, bound, k, posture_gain=1.0):
    wobble = 1e-3 * np.sin(0.01 * k)
    primary = Level(np.vstack([A1, a]), np.concatenate([b1 + wobble, [bound]]),
                    np.concatenate([b1 + wobble, [np.inf]]), np.ones(10), name="primary")
    secondary = Level.equality(np.eye(N), posture_gain * q_err, name="posture")
    return [primary, secondary]


def _time(fn, steps: int) -> tuple[float, float, float, float]:
    """Wall-clock median and p99, the median CPU time of this thread, and the fastest call [us].

    On a shared machine the wall clock also counts the time other processes held
    the core; the thread's CPU time does not. Where other processes also slow the
    core itself (a loaded virtual machine), the fastest call is the best guide to
    the cost on an idle one.
    """
    wall = np.empty(steps)
    cpu = np.empty(steps)
    for k in range(steps):
        c0 = time.thread_time_ns()
        t0 = time.perf_counter_ns()
        fn(k)
        wall[k] = time.perf_counter_ns() - t0
        cpu[k] = time.thread_time_ns() - c0
    return (float(np.median(wall) / 1e3), float(np.percentile(wall, 99) / 1e3), float(np.median(cpu) / 1e3),
            float(wall.min() / 1e3))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000, help="calls per case (default 3000)")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    A1, a, b1, q_err = _problem(rng)
    free = PrioritySolver(N).solve(_levels(A1, a, b1, q_err, -np.inf, 0)).qdot
    inactive_bound = a @ free - 1.0
    active_bound = a @ free + 0.3
    cases = {
        "inequality inactive": dict(bound=inactive_bound, qdot_max=None, gain=1.0),
        "inequality active": dict(bound=active_bound, qdot_max=None, gain=1.0),
        "limits loose, inequality active": dict(bound=active_bound, qdot_max=10.0, gain=1.0),
        "limits biting (secondary saturates), inequality active": dict(bound=active_bound, qdot_max=0.35,
                                                                        gain=3.0),
        "limits infeasible (primary scaled), inequality active": dict(bound=active_bound, qdot_max=0.12,
                                                                       gain=3.0),
    }
    results: dict[str, dict[str, float]] = {}
    print(f"{'case':58s} {'backend':10s} {'median us':>10s} {'p99 us':>10s} {'cpu us':>8s} {'min us':>8s}  notes")
    for name, c in cases.items():
        for backend in ("nullspace", "daqp"):
            solver = PrioritySolver(N, qdot_max=c["qdot_max"], backend=backend)
            last = {}
            # built beforehand: only the solve is timed
            problems = [_levels(A1, a, b1, q_err, c["bound"], k, c["gain"]) for k in range(args.steps)]

            def step(k, solver=solver, problems=problems, last=last):
                last["res"] = solver.solve(problems[k])

            step(0)
            med, p99, cpu, fastest = _time(step, args.steps)
            res = last["res"]
            note = (f"active={int(res.active[0].sum())} saturated={int(res.saturated.sum())} "
                    f"scale={res.scale:.3f} solves={res.iterations}")
            print(f"{name:58s} {backend:10s} {med:10.1f} {p99:10.1f} {cpu:8.1f} {fastest:8.1f}  {note}")
            results[f"{name} [{backend}]"] = {"median_us": round(med, 1), "p99_us": round(p99, 1),
                                              "cpu_median_us": round(cpu, 1), "min_us": round(fastest, 1)}

    # the estimator: 7 uncertainty coordinates (2 + 2 + 3), one scalar measurement per call
    ekf = UncertaintyEKF(["y_u", "theta_u", "x_p", "y_p", "h_u", "alpha_u", "beta_u"], 0.1, 0.01, 0.01)
    H = rng.standard_normal((1, 7)) * 0.1
    med_p, p99_p, cpu_p, min_p = _time(lambda k: ekf.predict(0.004), args.steps)
    med_u, p99_u, cpu_u, min_u = _time(lambda k: ekf.update(np.array([1e-3 * np.sin(k)]), H @ ekf.chi_u, H, 1e-4),
                                       args.steps)
    print(f"{'EKF predict (7 coordinates)':58s} {'':10s} {med_p:10.1f} {p99_p:10.1f} {cpu_p:8.1f} {min_p:8.1f}")
    print(f"{'EKF scalar update (7 coordinates)':58s} {'':10s} {med_u:10.1f} {p99_u:10.1f} {cpu_u:8.1f} {min_u:8.1f}")
    results["ekf predict"] = {"median_us": round(med_p, 1), "p99_us": round(p99_p, 1),
                              "cpu_median_us": round(cpu_p, 1), "min_us": round(min_p, 1)}
    results["ekf scalar update"] = {"median_us": round(med_u, 1), "p99_us": round(p99_u, 1),
                                    "cpu_median_us": round(cpu_u, 1), "min_us": round(min_u, 1)}
    load = os.getloadavg()[0]
    print(f"load average (1 min) during the run: {load:.1f} on {os.cpu_count()} cores")
    results["load_average"] = round(load, 1)
    print(json.dumps(results))


if __name__ == "__main__":
    main()
