"""``itasc-experiment``: the paper's experiments in the simulated cell, in place of a launch file.

Starts the sim bridge, the people tracker, the vision contour estimator, the
solver and the recorder as child processes from ``config/experiment<N>.yaml``,
waits for them to be ready, shows progress, stops them all cleanly (Ctrl-C is
forwarded; nothing is left behind), and writes the bag, the plots and
``metrics.json`` into the output folder. A child that dies stops the run with
its log tail and a non-zero exit.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import sys
import time
from pathlib import Path
from typing import Any

import yaml

from itasc_core.description.cell import find_config_dir
from itasc_core.launcher import ChildSpec, ProcessGroup, ros_args
from itasc_core.parameter_files import PARAMETERS_KEY, ParameterFileError, flatten, read_file

EXPERIMENTS = ("experiment1", "experiment2")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog="itasc-experiment",
        description="Run one of the paper's experiments in the simulated cell: start all nodes, "
        "record a bag, and write plots and metrics.json.",
    )
    p.add_argument("experiment", choices=EXPERIMENTS, help="experiment1: all constraints; "
                   "experiment2: contour following only (loops b and c at weight 0)")
    p.add_argument("--duration", type=float, default=None, help="sim seconds to run (default: from the config)")
    p.add_argument("--output", type=Path, default=None, help="output folder (default: output/<experiment>)")
    p.add_argument("--no-record", action="store_true", help="do not record a bag (no plots either)")
    p.add_argument("--rtf", type=float, default=None, help="real-time factor of the sim (0 = as fast as possible)")
    p.add_argument("--lockstep", action="store_true", help="the sim waits for each control command")
    p.add_argument("--config-dir", type=Path, default=None, help="folder with the YAML files (default: config/)")
    return p.parse_args(argv)


def load_experiment(config_dir: Path, name: str) -> dict[str, Any]:
    path = config_dir / f"{name}.yaml"
    try:
        cfg = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise SystemExit(f"itasc-experiment: cannot read {path}: {e}") from None
    if not isinstance(cfg, dict) or not isinstance(cfg.get("nodes"), dict):
        raise SystemExit(f"itasc-experiment: {path} needs a 'nodes' mapping (name -> executable, params)")
    return cfg


def child_specs(cfg: dict[str, Any], args: argparse.Namespace, config_dir: Path, out: Path) -> list[ChildSpec]:
    """The node processes of the run, the recorder first so it hears everything from the start."""
    specs = []
    if not args.no_record:
        rec = cfg.get("record", {})
        specs.append(ChildSpec("record", ["itasc-record", "-o", str(out / "bag"), *rec.get("args", ["--all"])]))
    for name, node in cfg["nodes"].items():
        overrides = dict(node.get("parameters", {}))
        if name == cfg.get("sim_node", "sim_bridge"):
            if args.duration is not None:
                overrides["duration"] = args.duration
            if args.rtf is not None:
                overrides["real_time_factor"] = args.rtf
            if args.lockstep:
                overrides["lockstep"] = True
            # time 0 waits for the nodes (and the recorder, which then hears the run from its start)
            overrides.setdefault("wait_for_subscribers", 1 if args.no_record else 2)
        if name == cfg.get("solver_node", "solver") and args.lockstep:
            overrides["step_on_joint_states"] = True  # one command per sim control period
        params = [config_dir / f for f in node.get("params_files", [])]
        for f in params:
            if not f.is_file():
                raise SystemExit(f"itasc-experiment: node {name}: parameter file {f} does not exist")
        specs.append(ChildSpec(name, [node["executable"], *ros_args(params, overrides)]))
    return specs


def node_parameters(cfg: dict[str, Any], role: str, default: str, config_dir: Path) -> dict[str, Any] | None:
    """The parameters the experiment starts its node ``cfg[role]`` (default name ``default``) with: those of
    its parameter files in order, then its overrides, by dotted name (``ft.stiffness``); None without such a
    node. SystemExit naming a file that is not a parameter file."""
    node = cfg["nodes"].get(cfg.get(role, default))
    return None if node is None else _parameters_of(node, config_dir)


def _parameters_of(node: dict[str, Any], config_dir: Path) -> dict[str, Any]:
    prm: dict[str, Any] = {}
    for f in node.get("params_files", []):
        try:
            doc = read_file(config_dir / f)
        except ParameterFileError as e:
            raise SystemExit(f"itasc-experiment: {e}") from None
        for section in doc.values():
            prm.update(flatten(section[PARAMETERS_KEY]))
    prm.update(node.get("parameters", {}))
    return prm


def check_parameter_files(cfg: dict[str, Any], config_dir: Path) -> None:
    """Read every node's parameter files before anything starts (SystemExit naming a file that is not
    YAML of ``node: {ros__parameters: ...}``); each node checks its keys, types and ranges itself."""
    for node in cfg["nodes"].values():
        _parameters_of(node, config_dir)


def check_task(cfg: dict[str, Any], config_dir: Path) -> None:
    """Load the solver's task with its configuration (from the solver node's parameter files and
    overrides) before anything starts: SystemExit naming the file, the key and what is expected."""
    from itasc_core import tasks

    prm = node_parameters(cfg, "solver_node", "solver", config_dir)
    if prm is None:
        return
    task_config = str(prm.get("task_config", "") or "")
    if task_config and not Path(task_config).is_absolute():
        task_config = str(config_dir / task_config)
    try:
        tasks.load(str(prm.get("task", "contour_following")), task_config or None)
    except ValueError as e:
        raise SystemExit(f"itasc-experiment: the solver's task: {e}") from None


def true_stiffness(cfg: dict[str, Any], config_dir: Path) -> float:
    """The sim's contact stiffness [N/m] (its ``ft.stiffness``; the report's default without one): what
    scales the true penetration to the true force."""
    from itasc_core.analysis.report import DEFAULT_STIFFNESS

    prm = node_parameters(cfg, "sim_node", "sim_bridge", config_dir) or {}
    return float(prm.get("ft.stiffness", DEFAULT_STIFFNESS))


def keep_previous_bag(out: Path) -> Path | None:
    """Make room for this run's bag in its output folder ``out``: the last run's ``bag`` becomes
    ``bag.previous`` (replacing an older one), so that running an experiment again neither fails on the
    recorder's refusal to overwrite nor loses the last run. Returns where it went, or None."""
    bag, kept = out / "bag", out / "bag.previous"
    if not bag.exists():
        return None
    if kept.is_dir():
        shutil.rmtree(kept)
    elif kept.exists():
        kept.unlink()
    bag.rename(kept)
    return kept


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    config_dir = args.config_dir or find_config_dir()
    cfg = load_experiment(config_dir, args.experiment)
    # every node finds its files in the same config folder; the task's checked before anything starts
    os.environ["ITASC_CONFIG_DIR"] = str(Path(config_dir).resolve())
    check_parameter_files(cfg, Path(config_dir))
    check_task(cfg, Path(config_dir))
    out = args.output or Path("output") / args.experiment
    out.mkdir(parents=True, exist_ok=True)
    if not args.no_record and (kept := keep_previous_bag(out)) is not None:
        print(f"[experiment] the last run's bag is now {kept}", flush=True)
    duration = args.duration if args.duration is not None else float(cfg.get("duration", 160.0))
    args.duration = duration

    group = ProcessGroup(out / "logs")
    stop = {"reason": None}

    def _on_signal(signum, _frame):  # noqa: ANN001 - signal handler signature
        stop["reason"] = signal.Signals(signum).name

    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)

    from itasc_core.nodes.progress import ProgressMonitor  # rclpy only once we really run

    code = 0
    monitor = ProgressMonitor(cfg.get("ready_topics", []))
    try:
        for spec in child_specs(cfg, args, config_dir, out):
            group.start(spec)
            print(f"[experiment] started {spec.name}: {' '.join(spec.cmd)}", flush=True)
        ready_timeout = float(cfg.get("ready_timeout", 60.0))
        deadline = time.monotonic() + ready_timeout
        while not monitor.ready() and stop["reason"] is None:
            monitor.spin_once(0.1)
            if group.dead() or time.monotonic() > deadline:
                break
        if not monitor.ready() and stop["reason"] is None and not group.dead():
            print(f"[experiment] not ready after {ready_timeout:.0f} s: missing topics "
                  f"{monitor.missing()}", file=sys.stderr)
            code = 1
        last_print = 0.0
        while code == 0 and stop["reason"] is None:
            monitor.poll(0.1)
            dead = group.dead()
            if dead:
                for c in dead:
                    print(f"[experiment] {c.name} died (exit {c.proc.returncode}); last log lines:\n"
                          f"{c.log_tail()}", file=sys.stderr)
                code = 1
                break
            if monitor.sim_time is not None and monitor.sim_time >= duration:
                stop["reason"] = "duration"
            if time.monotonic() - last_print > 1.0:
                print(f"[experiment] {monitor.status_line()}", flush=True)
                last_print = time.monotonic()
    finally:
        monitor.close()
        codes = group.stop_all()
        print(f"[experiment] stopped ({stop['reason'] or 'error'}); exit codes {codes}", flush=True)
    if code == 0 and not args.no_record:
        from itasc_core.analysis.report import write_report

        write_report(out / "bag", out, experiment=args.experiment, stiffness=true_stiffness(cfg, Path(config_dir)))
        print(f"[experiment] plots and metrics.json in {out}", flush=True)
    return code


if __name__ == "__main__":
    sys.exit(main())
