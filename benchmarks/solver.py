"""Speed of one full iTASC control step of the paper's task, against Pink on a simpler problem.

Not a test: prints figures. One iTASC step = :meth:`itasc_core.controller.Controller.step`
at 250 Hz with the sensors at the interface contract's rates: EKF
prediction, the tracker's person estimate (25 Hz), the force (250 Hz),
laser (50 Hz) and camera (10 Hz) measurement updates (h and H_u through the loop closure), the four loops'
closure (prediction + one Newton step), J_q (one Pinocchio
computeJointJacobians + updateFramePlacements), J_f, J_u, A, B, the contour
model update and the prioritised solve with the inequality and joint limits.
Pink (pin-pink) solves differential IK on the same 12-DOF cell URDF with two
frame tasks (probe, workpiece) and a posture task through its QP backend.

The two are timed in alternating blocks of steps (``--blocks``, each side keeping
its state), so that other processes on a shared machine load both alike.

A third run steps the same task as the solver node does with its defaults: the joint box
(``config/solver.yaml``: ``acceleration_share`` of ``acceleration_limits``, the joint-limit horizon)
holds what the commands may reach in one period around the last one (and, where ``lower_level_reach`` is
set, the levels below the top stay within that share of it of the top level's own solution), and camera
pointing drops one level
while the primary level does not fit it (:class:`~itasc_core.supervision.CameraPriority`).
That box binds at almost every step of the task (97 % of experiment 1's solves), and the
solver then saturates joints level by level (SNS), several hierarchy solves per step: the
figure a cell running the node sees. The Pink comparison is the unboxed run's.

Run: ``.venv/bin/python benchmarks/solver.py [--steps N] [--blocks B]``. Where the
environment tunes OpenBLAS (``OPENBLAS_CORETYPE``, ``OPENBLAS_L2_SIZE``), unset them
for figures of the machine itself; tests never change them.
The last line printed is JSON: ``{"itasc_step_us", "pink_step_us", "ratio", ...}``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def _stats(samples: list[float]) -> tuple[float, float]:
    a = np.array(samples) * 1e6
    return float(np.median(a)), float(np.percentile(a, 99))


class ItascRun:
    """The paper's task in the controller, stepped like the solver node at 250 Hz (state kept between blocks)."""

    def __init__(self, dt: float = 0.004, acceleration_box: bool = False) -> None:
        from itasc_core.controller import ExternalEstimate
        from itasc_core.description import cell
        from itasc_core.tasks import contour_following as cf

        self.dt = dt
        self.box = _node_box() if acceleration_box else None
        self.saturated_steps = 0
        if acceleration_box:
            from itasc_core.control.drive_limits import DriveLimits

            self.camera = cf.CameraPriority()  # with the box, camera pointing drops a level as in the node
        self._cf = cf
        self.task = cf.build()
        self.ctl = cf.make_controller(self.task, phase=cf.CONTOUR)
        if acceleration_box:
            b = self.box
            self.ctl.drive_limits = DriveLimits.for_scene(
                self.task.scene, b["acceleration_limits"], lower_level_reach=b["lower_level_reach"],
                margin=b["joint_limit_margin"], horizon=b["joint_limit_horizon"], period=dt)
        self.qdot = np.zeros(self.task.scene.n)  # the last command (the node's box is around it)
        self.task.contour.set_curvature(5.0)
        self.q = cell.nominal_posture()
        self.rng = np.random.default_rng(0)
        self.person = ExternalEstimate(["x_p", "y_p"], np.array([1.2, -1.5]), np.array([0.1, 0.0]),
                                       np.eye(2) * 1e-3, np.eye(2) * 1e-2)
        # warm-up: first step closes all loops from scratch
        self.ctl.step(0.0, self.q, [], [self.person])
        self.t = 0.0
        self.k = 0
        self.step_times: list[float] = []
        self.solve_times: list[float] = []

    def run(self, steps: int) -> None:
        from itasc_core.controller import Reading

        task, ctl, rng, dt = self.task, self.ctl, self.rng, self.dt
        # sensors at the contract's rates for a 250 Hz solver (docs/design.md): F/T 250 Hz,
        # laser 50 Hz, tracker 25 Hz, camera 2 10 Hz
        for _ in range(steps):
            k = self.k
            self.k += 1
            self.t += dt
            readings = [Reading("z1", 30.0 + rng.normal(0, 1.0)), Reading("z2", rng.normal(0, 0.02))]
            if k % 5 == 0:
                readings.append(Reading("z6", float(task.feature("d", "d")) + rng.normal(0, 5e-4)))
            if k % 25 == 0:
                readings.append(Reading("z3", rng.normal(0, 0.02)))
            externals = [self.person] if k % 10 == 0 else []
            if self.box is not None:
                # the solver node's joint limits: the drives' box around the last command
                ctl.drive_limits.prepare(self.q, self.qdot, self.t)
            t0 = time.perf_counter()
            res = ctl.step(self.t, self.q, readings, externals)
            t1 = time.perf_counter()
            self.step_times.append(t1 - t0)
            levels = task.levels(self.t, ctl.ekf.chidot_u)
            t2 = time.perf_counter()
            ctl.solver.solve(levels)
            self.solve_times.append(time.perf_counter() - t2)
            qdot = res.qdot
            if self.box is not None:
                # what the node sends; the next step's box is around it
                qdot = ctl.drive_limits.command(qdot, res.solved)
                self.qdot = qdot
                self.saturated_steps += bool(res.solve.saturated.any()) or min(res.solve.level_scale) < 1.0
                self._cf.apply_camera_priority(self.camera, task, ctl.solver, self.t, res.solve)
            self.q = self.q + dt * qdot

    def stats(self) -> dict:
        med, p99 = _stats(self.step_times)
        smed, sp99 = _stats(self.solve_times)
        return {"median_us": med, "p99_us": p99, "solve_median_us": smed, "solve_p99_us": sp99,
                "saturated_share": self.saturated_steps / max(len(self.step_times), 1)}


def _node_box() -> dict:
    """The solver node's box parameters from ``config/solver.yaml``."""
    import yaml

    from itasc_core.description import cell

    prm = yaml.safe_load((cell.find_config_dir() / "solver.yaml").read_text())["solver"]["ros__parameters"]
    from itasc_core.control.drive_limits import commanded_acceleration, share_of

    # the node's box: the share of the drives' limits its commands use (solver_node: acceleration_share)
    accel = commanded_acceleration(prm["acceleration_limits"], prm["acceleration_share"], 12)
    return {"acceleration_limits": accel,
            "lower_level_reach": share_of("lower_level_reach", prm["lower_level_reach"], off=True),
            "joint_limit_horizon": float(prm["joint_limit_horizon"]),
            "joint_limit_margin": float(prm["joint_limit_margin"])}


def bench_itasc(steps: int, dt: float = 0.004) -> dict:
    """Median and p99 of :meth:`Controller.step` (and of the prioritised solve alone) over ``steps`` steps."""
    run = ItascRun(dt)
    run.run(steps)
    return run.stats()


def breakdown(steps: int) -> dict[str, float]:
    """Median time per step of the parts of the iTASC step (a second run, with timers around them)."""
    from itasc_core.control.solver import PrioritySolver
    from itasc_core.controller import Controller
    from itasc_core.estimation.ekf import UncertaintyEKF
    from itasc_core.model.task import Task

    parts: dict[str, list[float]] = {}
    patched = [(Task, "update", "model: closure + J + A, B"), (Task, "levels", "levels (rhs with B chidot_u)"),
               (Controller, "_correct", "measurement updates (h, H_u + EKF)"),
               (UncertaintyEKF, "update", "  of which the EKF update"), (UncertaintyEKF, "predict", "EKF predict"),
               (PrioritySolver, "solve", "prioritised solve")]
    originals = []
    for cls, name, label in patched:
        f = getattr(cls, name)
        originals.append((cls, name, f))

        def timed(*a, _f=f, _label=label, **k):
            t0 = time.perf_counter()
            r = _f(*a, **k)
            parts.setdefault(_label, []).append(time.perf_counter() - t0)
            return r
        setattr(cls, name, timed)
    try:
        bench_itasc(steps)
    finally:
        for cls, name, f in originals:
            setattr(cls, name, f)
    # median per call times calls per step (bench_itasc solves and builds the levels once more outside
    # the step: those count once); medians, so that other processes' interruptions do not dominate
    out = {}
    for _, _, label in patched:
        v = parts.get(label, [])
        calls = len(v) / (steps + 1) / (2 if label in ("prioritised solve", "levels (rhs with B chidot_u)") else 1)
        out[label] = float(np.median(v) * 1e6 * calls) if v else 0.0
    return out


class PinkRun:
    """Pink's differential IK on the same cell: two frame tasks and a posture task (state kept between blocks)."""

    def __init__(self, dt: float = 0.004) -> None:
        import pinocchio as pin
        import qpsolvers
        from pink import Configuration
        from pink.tasks import FrameTask, PostureTask

        from itasc_core.description import cell

        self.dt = dt
        self.model = pin.buildModelFromXML(cell.build_cell_urdf())
        data = self.model.createData()
        q = pin.neutral(self.model)
        q[:] = cell.nominal_posture()  # both arms are 1-DOF revolute chains in contract order
        self.config = Configuration(self.model, data, q)
        probe = FrameTask("probe", position_cost=1.0, orientation_cost=0.5)
        work = FrameTask("workpiece", position_cost=1.0, orientation_cost=0.5)
        posture = PostureTask(cost=1e-3)
        for task_ in (probe, work):
            task_.set_target_from_configuration(self.config)
        posture.set_target(q.copy())
        probe.transform_target_to_world.translation[2] += 0.05
        work.transform_target_to_world.translation[1] -= 0.05
        self.solver = "daqp" if "daqp" in qpsolvers.available_solvers else qpsolvers.available_solvers[0]
        self.tasks = [probe, work, posture]
        self.q = q
        from pink import solve_ik

        solve_ik(self.config, self.tasks, dt, solver=self.solver)
        self.times: list[float] = []

    def run(self, steps: int) -> None:
        import pinocchio as pin
        from pink import solve_ik

        config, tasks, dt, solver, model = self.config, self.tasks, self.dt, self.solver, self.model
        q = self.q
        for _ in range(steps):
            t0 = time.perf_counter()
            config.update(q)
            v = solve_ik(config, tasks, dt, solver=solver)
            self.times.append(time.perf_counter() - t0)
            q = pin.integrate(model, q, v * dt)
        self.q = q

    def stats(self) -> dict:
        med, p99 = _stats(self.times)
        return {"median_us": med, "p99_us": p99, "qp_solver": self.solver}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--blocks", type=int, default=6,
                        help="the two are timed in this many alternating blocks of steps")
    args = parser.parse_args()
    # alternating blocks: whatever else the machine runs weighs on both alike (on a shared machine the
    # load changes over a run of seconds); each keeps its state from block to block
    itasc, pink, boxed = ItascRun(), PinkRun(), ItascRun(acceleration_box=True)
    blocks = max(1, args.blocks)
    for b in range(blocks):
        n = args.steps // blocks + (1 if b < args.steps % blocks else 0)
        itasc.run(n)
        pink.run(n)
        boxed.run(n)
    it, pk, bx = itasc.stats(), pink.stats(), boxed.stats()
    parts = breakdown(min(args.steps, 1000))
    print(f"iTASC full step (paper's task, 4 loops, 22 constraints, EKF): median {it['median_us']:.0f} us, "
          f"p99 {it['p99_us']:.0f} us")
    print(f"  of which the prioritised solve: median {it['solve_median_us']:.0f} us, "
          f"p99 {it['solve_p99_us']:.0f} us")
    print("  its parts, median per call x calls per step (a separate run with timers):")
    for label, us in parts.items():
        print(f"    {label:38s} {us:7.1f} us")
    print(f"iTASC step with the solver node's acceleration box: median {bx['median_us']:.0f} us, "
          f"p99 {bx['p99_us']:.0f} us; the box binds at {100 * bx['saturated_share']:.0f} % of the steps "
          f"(solve: median {bx['solve_median_us']:.0f} us)")
    print(f"Pink (12 DOF, 2 frame tasks + posture, {pk['qp_solver']}): median {pk['median_us']:.0f} us, "
          f"p99 {pk['p99_us']:.0f} us")
    print(json.dumps({"itasc_step_us": round(it["median_us"], 1), "pink_step_us": round(pk["median_us"], 1),
                      "ratio": round(it["median_us"] / pk["median_us"], 3),
                      "itasc_p99_us": round(it["p99_us"], 1), "pink_p99_us": round(pk["p99_us"], 1),
                      "solve_us": round(it["solve_median_us"], 1),
                      "itasc_box_step_us": round(bx["median_us"], 1), "itasc_box_p99_us": round(bx["p99_us"], 1),
                      "box_binds_share": round(bx["saturated_share"], 3)}))


if __name__ == "__main__":
    main()
