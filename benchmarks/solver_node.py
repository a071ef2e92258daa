"""What the solver node's shell costs on top of its control step: the real process, over DDS (not a test).

Replays experiment 1's solver inputs into a running ``itasc-solver`` with ``step_on_joint_states:=true``
(one step per ``/joint_states``), one period at a time: the sensor messages stamped before the period's
joint state (``/ft_sensor/wrench``, ``/laser_distance/range``, ``/people/closest``, ``/contour/tangent``,
as recorded), then the joint state, then it waits for the command. Measured:

* the solver process's CPU time per control period (all its threads: ``/proc/PID/stat`` utime + stime,
  and the scheduler's nanosecond count ``/proc/PID/task/*/schedstat``), over the periods after a
  warm-up, the 1 Hz diagnostics included;
* the input-to-command latency: from just before the joint state is published to the command's
  arrival in this process (DDS's reception stamp, so this process's executor does not count);
* for comparison, ``benchmarks/solver.py``'s node step on the same periods (:class:`NodeReplay`: the
  node's code in this process without DDS, in blocks of ``--block`` periods that alternate with the
  node's, so that both see the machine alike), its median and its CPU per step
  on average (what CPU per period has beyond that is the shell: executor, DDS, deserialising), and the
  node's own step time from its ``/diagnostics``.

The inputs: a bag (``--bag``) with those topics, e.g. ``make run``'s ``output/experiment1/bag``; without
one, the first run records ``--record-duration`` sim seconds of experiment 1 in lockstep into
``output/benchmarks/solver_node_inputs/`` and later runs reuse it.

    .venv/bin/python benchmarks/solver_node.py [--bag DIR] [--steps N] [--warmup W] [--block N]
        [--solver-cmd "CMD ..."] [--profile FILE]

``--solver-cmd`` runs another build of the node (it gets the same ``--ros-args``); ``--profile`` samples
the node with py-spy (if installed) into a collapsed-stack file. The last line printed is JSON:
``{"node_cpu_per_period_us", "node_step_us", "cpu_ratio", "latency_median_us", "latency_p99_us", ...}``.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = "/joint_velocity_controller/commands"
TICKS = os.sysconf("SC_CLK_TCK")

sys.path.insert(0, str(Path(__file__).resolve().parent))
from replay_inputs import INPUTS, JOINT_STATES, _env, input_bag, input_options, load_periods  # noqa: E402


def _cpu(pid: int) -> tuple[float, float, float]:
    """CPU seconds of process ``pid``: utime + stime of all threads (/proc/PID/stat), the scheduler's sum over
    its threads (schedstat) and its main thread's alone (the Python side; the rest is DDS's threads)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    ticks = (int(fields[11]) + int(fields[12])) / TICKS
    ns = main = 0
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            t = int((task / "schedstat").read_text().split()[0])
        except (OSError, ValueError):
            continue  # a thread that ended meanwhile
        ns += t
        main += t if task.name == str(pid) else 0
    return ticks, ns * 1e-9, main * 1e-9


class Driver:
    """This benchmark's node: publishes the inputs, receives the commands and the solver's diagnostics."""

    def __init__(self, types: dict[str, str]) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from std_msgs.msg import Float64MultiArray

        from itasc_core.bag.ros_shell import message_class

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("solver_node_benchmark", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)  # matches reliable and best effort
        self.pubs = {t: self.node.create_publisher(message_class(ty), t, qos) for t, ty in types.items()}
        self.received: list[int] = []  # reception stamps [ns, system clock]
        self.diagnostics: dict[str, str] = {}

        def on_command(_msg, info) -> None:
            self.received.append(int(info["received_timestamp"]))

        def on_diagnostics(msg) -> None:
            for st in msg.status:
                if st.name == "itasc/solver":
                    self.diagnostics = {kv.key: kv.value for kv in st.values}

        self.node.create_subscription(Float64MultiArray, COMMANDS, on_command, QoSProfile(depth=50))
        self.node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, QoSProfile(depth=10))

    def matched(self) -> bool:
        self.executor.spin_once(timeout_sec=0.05)
        return all(p.get_subscription_count() > 0 for p in self.pubs.values())

    def period(self, state: bytes, batch: list[tuple[str, bytes]], timeout: float = 1.0) -> float | None:
        """Send one period's inputs; the latency [s] of its command, or None if none came."""
        for topic, data in batch:
            self.pubs[topic].publish(data)
        n = len(self.received)
        t0 = time.time_ns()
        self.pubs[JOINT_STATES].publish(state)
        deadline = time.monotonic() + timeout
        while len(self.received) == n and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=timeout)
        return (self.received[n] - t0) * 1e-9 if len(self.received) > n else None

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def run_node(periods, types, solver_cmd: list[str], warmup: int, profile: Path | None, block: int = 0,
             between=None) -> dict:
    """The node as a process on ``periods`` (after ``warmup`` of them): its CPU per period, latencies and
    missed commands. With ``block``, ``between(n)`` is called after every ``block`` measured periods (and
    after the last), outside the node's measurement: the in-process reference runs the same ``n``
    periods there, so both see the machine alike."""
    from bags import _stop

    env = _env()
    cmd = [*solver_cmd, "--ros-args", "--params-file", str(ROOT / "config" / "solver.yaml"),
           "-p", "step_on_joint_states:=true"]
    log = tempfile.TemporaryFile()
    proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)

    def output() -> str:
        log.seek(0)
        return log.read().decode(errors="replace")

    while "solver ready" not in output():
        if proc.poll() is not None:
            raise SystemExit(f"the solver did not start: {' '.join(cmd)}\n{output()[-2000:]}")
        time.sleep(0.1)
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    driver = Driver(types)
    spy = None
    try:
        deadline = time.monotonic() + 30
        while not driver.matched():
            if time.monotonic() > deadline:
                raise SystemExit("the solver's subscriptions did not match")
        driver.spin(1.0)  # the readers' side matches too
        latencies, missing = [], 0
        cpu = np.zeros(3)
        wall = 0.0
        start = None

        def close_block(k: int) -> None:
            nonlocal cpu, wall, start
            c, w = np.array(_cpu(proc.pid)), time.monotonic()
            cpu, wall = cpu + c - start[0], wall + w - start[1]
            if between is not None:
                between(k - start[2])
            start = None

        for k, (state, batch) in enumerate(periods):
            if k > warmup and block and (k - warmup) % block == 0:
                close_block(k)
            if k >= warmup and start is None:
                start = (np.array(_cpu(proc.pid)), time.monotonic(), k)
            if k == warmup and profile is not None and shutil.which("py-spy"):
                spy = subprocess.Popen(["py-spy", "record", "-p", str(proc.pid), "-r", "500", "-f", "raw",
                                        "--nonblocking", "-o", str(profile)], stdout=subprocess.DEVNULL,
                                       stderr=subprocess.DEVNULL)
            lat = driver.period(state, batch)
            if lat is None:
                missing += 1
                if missing >= 5 and not driver.received:  # it never answers (a node that does not step)
                    raise SystemExit(f"no command for {missing} joint states:\n{output()[-2000:]}")
            elif k >= warmup:
                latencies.append(lat)
        close_block(len(periods))
        if spy is not None:
            spy.send_signal(signal.SIGINT)
            spy.wait(timeout=30)
        driver.spin(1.5)  # one more /diagnostics with the steps' times
        n = len(periods) - warmup
        return {"periods": n, "missing_commands": missing,
                "cpu_per_period_us": 1e6 * cpu[0] / n,
                "cpu_per_period_schedstat_us": 1e6 * cpu[1] / n,
                "main_thread_cpu_per_period_us": 1e6 * cpu[2] / n,
                "wall_per_period_us": 1e6 * wall / n,
                "latency_us": np.array(latencies) * 1e6,
                "node_step_time_median_us": float(driver.diagnostics.get("step_time_median_us", "nan"))}
    finally:
        driver.close()
        if proc.poll() is not None:  # it died under the run: say why
            print(output()[-2000:], file=sys.stderr)
        _stop(proc)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    input_options(parser, 16.0)
    parser.add_argument("--steps", type=int, default=0, help="control periods to replay (0: the whole bag)")
    parser.add_argument("--warmup", type=int, default=250, help="periods before the measurement starts")
    parser.add_argument("--profile", type=Path, default=None, help="py-spy's collapsed stacks of the node here")
    parser.add_argument("--block", type=int, default=500,
                        help="periods per block: the node's blocks alternate with the in-process reference's")
    args = parser.parse_args()

    bag = input_bag(args, INPUTS)
    types, periods = load_periods(bag)
    if args.steps:
        periods = periods[: args.warmup + args.steps]
    if len(periods) <= args.warmup:
        raise SystemExit(f"{bag}: {len(periods)} joint states, not more than the warm-up ({args.warmup})")
    from solver import NodeReplay

    # benchmarks/solver.py's node step on the same periods in this process, in blocks between the node's
    # (its own DDS domain: the node's driver does not hear it)
    replay = NodeReplay(periods, types, args.warmup)
    node = run_node(periods, types, shlex.split(args.solver_cmd), args.warmup, args.profile, args.block,
                    replay.run)
    replay.close()
    step = replay.stats()
    step_us = step["median_us"]
    lat = node["latency_us"]
    med, p99 = (float(np.median(lat)), float(np.percentile(lat, 99))) if lat.size else (float("nan"),) * 2
    cpu = node["cpu_per_period_us"]
    print(f"{node['periods']} control periods replayed ({node['missing_commands']} without a command), "
          f"{node['wall_per_period_us']:.0f} us of wall time each")
    print(f"solver process CPU per period: {cpu:.0f} us (utime+stime; schedstat "
          f"{node['cpu_per_period_schedstat_us']:.0f} us, of which the main thread "
          f"{node['main_thread_cpu_per_period_us']:.0f} us); the node's own step time (its /diagnostics): "
          f"median {node['node_step_time_median_us']:.0f} us")
    shell = cpu - step["cpu_mean_us"]
    print(f"benchmarks/solver.py's node step, the same periods in this process without DDS: median {step_us:.0f} "
          f"us; CPU ratio {cpu / step_us:.2f} (required <= 1.5); its CPU {step['cpu_mean_us']:.0f} us a step on "
          f"average, so the shell (executor, DDS, deserialising) costs {shell:.0f} us a period")
    print(f"input-to-command latency: median {med:.0f} us, p99 {p99:.0f} us, max {float(np.max(lat)):.0f} us "
          "(required p99 <= 2000 us)")
    print(json.dumps({"node_cpu_per_period_us": round(cpu, 1), "node_step_us": round(step_us, 1),
                      "cpu_ratio": round(cpu / step_us, 3), "latency_median_us": round(med, 1),
                      "latency_p99_us": round(p99, 1),
                      "node_cpu_per_period_schedstat_us": round(node["cpu_per_period_schedstat_us"], 1),
                      "node_main_thread_cpu_per_period_us": round(node["main_thread_cpu_per_period_us"], 1),
                      "node_inner_step_us": round(node["node_step_time_median_us"], 1),
                      "step_cpu_mean_us": round(step["cpu_mean_us"], 1), "shell_cpu_per_period_us": round(shell, 1),
                      "periods": node["periods"], "missing_commands": node["missing_commands"]}))


if __name__ == "__main__":
    main()
