"""Speed of the step the solver node runs on the paper's task, against Pink on the same cell.

Not a test: prints figures. The headline (``node_step_us``) is the solver node's own code per control
period on experiment 1's recorded inputs (:class:`NodeReplay`, the recording ``benchmarks/replay_inputs.py``
keeps, which ``benchmarks/solver_node.py`` replays into the process over DDS): the node's input callbacks
and its step (the task runtime's hooks, the drives' box of
:meth:`~itasc_core.control.drive_limits.DriveLimits.prepare` around the present velocity,
:meth:`itasc_core.controller.Controller.step` with the EKF, the four loops' closure, J_q, J_f, J_u, A, B,
the contour model update and the prioritised solve within that box, the command of
:meth:`~itasc_core.control.drive_limits.DriveLimits.command`, camera pointing's priority for the next
step, and the publications), with ``config/solver.yaml``; only the executor and DDS are left out. Its parts
come from a second run with timers around them. For comparison, the controller alone on a synthetic
contour following (:class:`ItascRun`: open loop, random readings at the interface contract's rates),
with and without the box.

Pink (pin-pink) solves differential IK on the same 12-DOF cell URDF with two frame tasks (probe,
workpiece) and a posture task through its QP back-end, with the URDF's configuration and velocity limits
and the same acceleration limit (``acceleration_share`` of ``acceleration_limits``).

The runs are timed in alternating blocks of steps (``--blocks``, each keeping its state), so that other
processes on a shared machine load them alike.

Run: ``.venv/bin/python benchmarks/solver.py [--steps N] [--blocks B] [--bag DIR]`` (without a bag, the
first run records 16 s of experiment 1, about a minute). Where the environment tunes OpenBLAS
(``OPENBLAS_CORETYPE``, ``OPENBLAS_L2_SIZE``), unset them for figures of the machine itself; tests never
change them. The last line printed is JSON: ``{"node_step_us", "pink_step_us", "ratio", ...}``.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np
from replay_inputs import JOINT_STATES

#: NodeReplay's DDS domain is this plus the process id modulo 100 (Fast DDS takes domains up to 232)
REPLAY_DOMAIN_BASE = 120


def _stats(samples: list[float]) -> tuple[float, float]:
    a = np.array(samples) * 1e6
    return float(np.median(a)), float(np.percentile(a, 99))


class ItascRun:
    """The paper's task in the controller on a synthetic contour following at 250 Hz: the joints integrate the
    commands, the readings are random around their targets (state kept between blocks)."""

    def __init__(self, dt: float = 0.004, acceleration_box: bool = False) -> None:
        from itasc_core.controller import ExternalEstimate
        from itasc_core.description import cell
        from itasc_core.tasks import contour_following as cf

        self.dt = dt
        self.acceleration_box = acceleration_box
        self.saturated_steps = 0
        if acceleration_box:
            from itasc_core.control.drive_limits import DriveLimits

            self.camera = cf.CameraPriority()  # with the box, camera pointing drops a level as in the node
        self._cf = cf
        self.task = cf.build()
        self.ctl = cf.make_controller(self.task, phase=cf.CONTOUR)
        if acceleration_box:
            self.ctl.drive_limits = DriveLimits.from_parameters(self.task.scene, node_parameters(), dt)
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
            t0 = time.perf_counter()
            if self.acceleration_box:
                # the solver node's joint limits: the drives' box around the last command
                ctl.drive_limits.prepare(self.q, self.qdot, self.t)
            res = ctl.step(self.t, self.q, readings, externals)
            qdot = res.qdot
            if self.acceleration_box:
                # what the node sends (the next step's box is around it), and camera pointing's level
                qdot = ctl.drive_limits.command(qdot, res.solved)
                self._cf.apply_camera_priority(self.camera, task, ctl.solver, self.t, res.solve)
            self.step_times.append(time.perf_counter() - t0)
            if self.acceleration_box:
                self.qdot = qdot
                self.saturated_steps += box_binds(res.solve)
            else:
                levels = task.levels(self.t, ctl.ekf.chidot_u)
                t2 = time.perf_counter()
                ctl.solver.solve(levels)
                self.solve_times.append(time.perf_counter() - t2)
            self.q = self.q + dt * qdot

    def stats(self) -> dict:
        med, p99 = _stats(self.step_times)
        out = {"median_us": med, "p99_us": p99,
               "saturated_share": self.saturated_steps / max(len(self.step_times), 1)}
        if self.solve_times:
            out["solve_median_us"], out["solve_p99_us"] = _stats(self.solve_times)
        return out


def box_binds(sol) -> bool:
    """Whether the box bound a solve: a joint held at it or a level scaled to fit (a least squares within the
    box reports no level scale)."""
    return bool(sol.saturated.any()) or min(sol.level_scale, default=1.0) < 1.0


class NodeReplay:
    """The solver node's own code on experiment 1's recorded inputs, in this process and without DDS.

    A :class:`~itasc_core.nodes.solver_node.SolverNode` with ``config/solver.yaml`` and
    ``step_on_joint_states`` in a ROS context of its own (a DDS domain of its own with localhost discovery:
    its publications go to no subscriber) is never spun. Per recorded period its input callbacks get that
    period's sensor messages and its joint-state callback the joint state, which runs the step: the inputs' conversion,
    the task runtime's hooks, the drives' box, :meth:`Controller.step <itasc_core.controller.Controller.step>`,
    the command and its publication with ``/itasc/outputs``, ``/itasc/desired`` and ``/itasc/uncertainty``.
    The messages are deserialised beforehand (in the node, the executor does that). The first ``warmup``
    periods are run untimed; blocks of steps continue the recording, the task's state kept; it has
    :attr:`steps_left`.
    """

    def __init__(self, periods: list, types: dict[str, str], warmup: int = 0) -> None:
        import rclpy
        from rclpy.serialization import deserialize_message

        from itasc_core.bag.ros_shell import message_class
        from itasc_core.description import cell
        from itasc_core.nodes.shell import settle_heap
        from itasc_core.nodes.solver_node import SolverNode

        classes = {t: message_class(ty) for t, ty in types.items()}
        self.periods = [(deserialize_message(state, classes[JOINT_STATES]),
                         [(topic, deserialize_message(data, classes[topic])) for topic, data in batch])
                        for state, batch in periods]
        self.context = rclpy.Context()
        # a domain of its own, localhost only: its commands reach no cell and no other benchmark's process
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        rclpy.init(context=self.context, domain_id=REPLAY_DOMAIN_BASE + os.getpid() % 100,
                   args=["--ros-args", "--params-file", str(cell.find_config_dir() / "solver.yaml"),
                         "-p", "step_on_joint_states:=true"])
        self.node = SolverNode(context=self.context)
        settle_heap()  # as the node's shell does before it spins
        self.callbacks = {sub.topic_name: sub.callback for sub in self.node.subscriptions}
        self.k = 0
        self.times: list[float] = []
        self.cpu: list[float] = []
        self.saturated_steps = 0
        self.run(warmup)
        self.times, self.cpu, self.saturated_steps = [], [], 0

    def run(self, steps: int) -> None:
        callbacks, node = self.callbacks, self.node
        on_joint_states = callbacks[JOINT_STATES]
        for _ in range(steps):
            state, batch = self.periods[self.k]
            self.k += 1
            t0, c0 = time.perf_counter(), time.thread_time()
            for topic, msg in batch:
                callbacks[topic](msg)
            on_joint_states(state)
            self.times.append(time.perf_counter() - t0)
            self.cpu.append(time.thread_time() - c0)
            res = node.last_result
            if res is not None and res.solve is not None:
                self.saturated_steps += box_binds(res.solve)

    @property
    def steps_left(self) -> int:
        return len(self.periods) - self.k

    def stats(self) -> dict:
        med, p99 = _stats(self.times)
        return {"median_us": med, "p99_us": p99, "cpu_mean_us": float(np.mean(self.cpu)) * 1e6,
                "saturated_share": self.saturated_steps / max(len(self.times), 1)}

    def close(self) -> None:
        self.node.destroy_node()
        self.context.try_shutdown()


def node_parameters() -> dict:
    """The solver node's parameters as ``config/solver.yaml`` gives them (for
    :meth:`~itasc_core.control.drive_limits.DriveLimits.from_parameters`)."""
    import yaml

    from itasc_core.description import cell

    return yaml.safe_load((cell.find_config_dir() / "solver.yaml").read_text())["solver"]["ros__parameters"]


def breakdown(periods: list, types: dict[str, str], warmup: int, steps: int) -> dict[str, float]:
    """Median time per step [us] of the parts of the node's step (:class:`NodeReplay` again, with timers
    around them): the median per call times the calls per step, so that other processes' interruptions do
    not dominate."""
    from itasc_core.control.drive_limits import DriveLimits
    from itasc_core.control.solver import PrioritySolver
    from itasc_core.controller import Controller
    from itasc_core.estimation.ekf import UncertaintyEKF
    from itasc_core.model.task import Task
    from itasc_core.nodes.solver_node import SolverNode
    from itasc_core.runtime import TaskRuntime

    parts: dict[str, list[float]] = {}
    patched = [(TaskRuntime, "on_inputs", "the inputs to readings (the task's)"),
               (DriveLimits, "prepare", "drives' limits: the box"),
               (Task, "update", "model: closure + J + A, B"), (Task, "levels", "levels (rhs with B chidot_u)"),
               (Controller, "_correct", "measurement updates (h, H_u + EKF)"),
               (UncertaintyEKF, "update", "  of which the EKF update"), (UncertaintyEKF, "predict", "EKF predict"),
               (DriveLimits, "solve", "solve within the box"),
               (PrioritySolver, "solve", "  prioritised solves in it"),
               (DriveLimits, "command", "drives' limits: the command"),
               (SolverNode, "_publish_commands", "the command's publication"),
               (SolverNode, "_publish_step", "outputs, desired, uncertainty published")]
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
        run = NodeReplay(periods, types, warmup)
        parts.clear()
        run.run(steps)
        run.close()
    finally:
        for cls, name, f in originals:
            setattr(cls, name, f)
    return {label: float(np.median(v) * 1e6 * len(v) / steps) if (v := parts.get(label)) else 0.0
            for _, _, label in patched}


class PinkRun:
    """Pink's differential IK on the same cell: two frame tasks and a posture task (state kept between blocks)."""

    def __init__(self, dt: float = 0.004) -> None:
        import pinocchio as pin
        import qpsolvers
        from pink import Configuration
        from pink.limits import AccelerationLimit, ConfigurationLimit, VelocityLimit
        from pink.tasks import FrameTask, PostureTask

        from itasc_core.control.drive_limits import commanded_acceleration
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
        # the URDF's joint and velocity limits, and the node's commanded acceleration
        prm = node_parameters()
        self.acceleration = AccelerationLimit(self.model, commanded_acceleration(
            prm["acceleration_limits"], prm["acceleration_share"], self.model.nv))
        self.limits = [ConfigurationLimit(self.model), VelocityLimit(self.model), self.acceleration]
        self.q = q
        self.times: list[float] = []
        self.run(1)  # warm-up
        self.times = []

    def run(self, steps: int) -> None:
        import pinocchio as pin
        from pink import solve_ik

        config, tasks, dt, solver, model = self.config, self.tasks, self.dt, self.solver, self.model
        q = self.q
        for _ in range(steps):
            t0 = time.perf_counter()
            config.update(q)
            v = solve_ik(config, tasks, dt, solver=solver, limits=self.limits)
            self.acceleration.set_last_integration(v, dt)
            self.times.append(time.perf_counter() - t0)
            q = pin.integrate(model, q, v * dt)
        self.q = q

    def stats(self) -> dict:
        med, p99 = _stats(self.times)
        return {"median_us": med, "p99_us": p99, "qp_solver": self.solver}


def main() -> None:
    from replay_inputs import INPUTS, input_bag, input_options, load_periods

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=3000, help="steps timed (at most the recording's)")
    parser.add_argument("--warmup", type=int, default=250, help="recorded periods before the timing starts")
    parser.add_argument("--blocks", type=int, default=6,
                        help="the runs are timed in this many alternating blocks of steps")
    input_options(parser, 16.0, process=False)
    args = parser.parse_args()
    types, periods = load_periods(input_bag(args, INPUTS))
    steps = min(args.steps, len(periods) - args.warmup)
    if steps <= 0:
        raise SystemExit(f"the recording has {len(periods)} periods, not more than the warm-up ({args.warmup})")
    node = NodeReplay(periods, types, args.warmup)
    pink, synthetic, unboxed = PinkRun(), ItascRun(acceleration_box=True), ItascRun()
    # alternating blocks: whatever else the machine runs weighs on all alike (on a shared machine the
    # load changes over a run of seconds); each keeps its state from block to block
    blocks = max(1, args.blocks)
    for b in range(blocks):
        n = steps // blocks + (1 if b < steps % blocks else 0)
        for run in (node, pink, synthetic, unboxed):
            run.run(n)
    node.close()
    nd, pk, sy, ub = node.stats(), pink.stats(), synthetic.stats(), unboxed.stats()
    parts = breakdown(periods, types, args.warmup, min(steps, 1000))
    print(f"the solver node's step on experiment 1's recorded inputs ({steps} periods; the paper's task, 4 loops, "
          f"22 constraints, EKF, the drives' box, the node's inputs and publications without DDS): median "
          f"{nd['median_us']:.0f} us, p99 {nd['p99_us']:.0f} us, CPU {nd['cpu_mean_us']:.0f} us a step on "
          f"average; the box binds at {100 * nd['saturated_share']:.0f} % of the steps")
    print("  its parts, median per call x calls per step (a separate run with timers):")
    for label, us in parts.items():
        print(f"    {label:40s} {us:7.1f} us")
    print(f"the controller's step on a synthetic contour following (open loop, random readings), with the box: "
          f"median {sy['median_us']:.0f} us; without the box: median {ub['median_us']:.0f} us (the prioritised "
          f"solve alone: median {ub['solve_median_us']:.0f} us)")
    print(f"Pink (12 DOF, 2 frame tasks + posture, configuration, velocity and acceleration limits, "
          f"{pk['qp_solver']}): median {pk['median_us']:.0f} us, p99 {pk['p99_us']:.0f} us")
    print(json.dumps({"node_step_us": round(nd["median_us"], 1), "pink_step_us": round(pk["median_us"], 1),
                      "ratio": round(nd["median_us"] / pk["median_us"], 3),
                      "node_p99_us": round(nd["p99_us"], 1), "pink_p99_us": round(pk["p99_us"], 1),
                      "node_step_cpu_mean_us": round(nd["cpu_mean_us"], 1),
                      "box_binds_share": round(nd["saturated_share"], 3),
                      "synthetic_step_us": round(sy["median_us"], 1),
                      "unboxed_step_us": round(ub["median_us"], 1),
                      "unboxed_solve_us": round(ub["solve_median_us"], 1)}))


if __name__ == "__main__":
    main()
