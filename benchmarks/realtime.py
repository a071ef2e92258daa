"""The whole node graph at real time: ``itasc-experiment experiment1 --rtf 1`` (no lockstep, recorder on).

Runs the experiment launcher for ``--duration`` sim seconds on a DDS domain of its own with localhost
discovery, and while it runs samples each node process's CPU time from ``/proc`` (the launcher's
children and their own children, e.g. the sim's camera render workers: user + system time). From the
run's bag and ``metrics.json`` it then prints, over the steady part of the run (from ``--skip`` sim
seconds after the solver's first command and the tracker's first poses, to the last ``/clock``):

* per node (``sim_bridge``, ``solver``, ``people_tracker``, ``contour_estimator``, ``record`` and the
  launcher itself): CPU seconds per wall second (1.0 = one core);
* the solver's command rate: commands per wall second (the bag's receive times) and per sim second,
  the least over windows of ``--window`` wall seconds, the share of 4 ms control periods of sim time
  without a command, and its step time (median of its ``/diagnostics``' per-second medians);
* the sim's real-time factor: sim time (``/clock``) over wall time (its receive times), overall and the
  least over the windows;
* the inputs as the sim published them (scans and camera frames per sim second, against the rates
  asked for in ``config/sim.yaml``) and the share the tracker and the vision node processed: the
  ``/scan`` stamps with a ``/people/poses`` of the same stamp, the ``/camera2/image_raw`` stamps with
  a ``/contour/tangent`` of the same stamp (from the vision's first tangent on: it tracks only in
  contact), both up to ``--tail`` sim seconds before the last message;
* experiment 1's figures (``metrics.json``, the launcher's report) against their goals
  (``scripts/results.py``), beside those of a lockstep run: ``--lockstep-reference`` runs one of the
  same duration after it (the figures of a shorter run cover less of the contour), ``--reference`` names
  a lockstep run's ``metrics.json``.

The last line is JSON: ``{"solver_steps_per_s", "sim_rtf", "scans_processed_share",
"images_processed_share", "cpu": {node: share}, "figures": {...}, ...}``. A run that fails (the launcher
exits non-zero, no bag, no metrics) ends with a message naming it and exit code 1.

    .venv/bin/python benchmarks/realtime.py [--duration 40] [--domain N] [--output DIR] [--rate HZ]
        [--lockstep-reference | --reference FILE]

``--rate 1000`` runs the solver at 1 kHz against the sim's 1 kHz physics, with the joint states and the
clock at that rate too (a copy of ``config/`` in the run's folder): the goal is then 990 steps a second.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from config_copy import copy_config

ROOT = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent
#: the launcher's children by the executable they run
NODES = {"itasc-sim-bridge": "sim_bridge", "itasc-solver": "solver", "itasc-people-tracker": "people_tracker",
         "itasc-contour-estimator": "contour_estimator", "itasc-record": "record"}
TOPICS = ["/clock", "/joint_velocity_controller/commands", "/scan", "/people/poses", "/camera1/image_raw",
          "/camera2/image_raw", "/contour/tangent", "/diagnostics"]
CLK_TCK = os.sysconf("SC_CLK_TCK")
#: the solver's control rate [Hz] in config/solver.yaml, for which GOALS are given
DEFAULT_RATE = 250.0
#: real time's goals: solver commands per wall second, the sim's real-time factor, the processed shares
GOALS = {"solver_steps_per_s": 245.0, "sim_rtf": 0.98, "scans_processed_share": 1.0, "images_processed_share": 1.0}
#: the solver's steps per second asked for at other control rates [Hz]
STEP_GOALS = {1000.0: 990.0}

sys.path.insert(0, str(ROOT / "scripts"))


class Failed(Exception):
    """The run or its outputs are not there: the message says which."""


# ------------------------------------------------------------------------------------------- /proc sampling
def _stat(pid: int) -> tuple[int, float] | None:
    """``(parent pid, user + system CPU seconds)`` of ``pid`` from ``/proc/<pid>/stat``; None once gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2:].split()  # after "pid (comm) ": state is fields[0]
    return int(fields[1]), (int(fields[11]) + int(fields[12])) / CLK_TCK


def _node_name(pid: int) -> str | None:
    """The node a launcher child runs (:data:`NODES`), from its command line."""
    try:
        argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return None
    for a in argv[:3]:
        name = NODES.get(Path(a.decode(errors="replace")).name)
        if name:
            return name
    return None


def sample_cpu(launcher: int) -> dict[str, float]:
    """CPU seconds used so far per node: each child of ``launcher`` with its descendants, and the launcher."""
    stats = {}
    for entry in os.scandir("/proc"):
        if entry.name.isdigit():
            s = _stat(int(entry.name))
            if s is not None:
                stats[int(entry.name)] = s
    kids: dict[int, list[int]] = {}
    for pid, (ppid, _) in stats.items():
        kids.setdefault(ppid, []).append(pid)

    def tree(pid: int) -> float:
        return stats[pid][1] + sum(tree(k) for k in kids.get(pid, []))

    out = {"launcher": stats[launcher][1]} if launcher in stats else {}
    for pid in kids.get(launcher, []):
        name = _node_name(pid)
        if name:
            out[name] = tree(pid)
    return out


def cpu_shares(samples: list[tuple[float, dict[str, float]]], t0: float, t1: float) -> dict[str, float]:
    """CPU seconds per wall second of each node between the wall times ``t0`` and ``t1`` [s, epoch], from
    the samples ``(wall time, {node: CPU s})`` that have the node (linear between samples)."""
    shares = {}
    for name in sorted({n for _, s in samples for n in s}):
        pts = [(w, s[name]) for w, s in samples if name in s]
        if len(pts) < 2:
            continue
        w, c = np.array(pts).T
        a, b = max(t0, w[0]), min(t1, w[-1])
        if b > a:
            shares[name] = float((np.interp(b, w, c) - np.interp(a, w, c)) / (b - a))
    return shares


# ----------------------------------------------------------------------------------------------- the run
def run_experiment(args: argparse.Namespace, out: Path, mode: tuple[str, ...] = ("--rtf", "1")
                   ) -> list[tuple[float, dict[str, float]]]:
    """Run the launcher in ``mode`` (its options) into ``out`` (its last bag and metrics removed first) to
    its end, sampling CPU every ``args.sample`` s; Failed with its log's tail if it fails."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(args.domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONUNBUFFERED="1")
    cmd = [str(VENV_BIN / "itasc-experiment"), "experiment1", *mode, "--duration", str(args.duration),
           "--output", str(out)]
    if args.rate != DEFAULT_RATE:
        cmd += ["--config-dir", str(rate_config(args.rate, out / "config"))]
    print(f"running: {' '.join(cmd)}  (ROS_DOMAIN_ID={args.domain})", flush=True)
    log_path = out / "launcher.log"
    out.mkdir(parents=True, exist_ok=True)
    # the folder is this benchmark's: the last run's bag would stop the recorder, its metrics mislead
    shutil.rmtree(out / "bag", ignore_errors=True)
    (out / "metrics.json").unlink(missing_ok=True)
    samples: list[tuple[float, dict[str, float]]] = []
    with open(log_path, "wb") as log:
        proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                start_new_session=True)
        deadline = time.monotonic() + 300.0 + 5.0 * args.duration
        try:
            while proc.poll() is None:
                if time.monotonic() > deadline:
                    proc.terminate()
                    proc.wait(30.0)
                    raise Failed(f"the experiment did not end within {deadline:.0f} s")
                samples.append((time.time(), sample_cpu(proc.pid)))
                time.sleep(args.sample)
        except KeyboardInterrupt:
            proc.terminate()
            proc.wait(30.0)
            raise
    if proc.returncode != 0:
        tail = "\n".join(log_path.read_text(errors="replace").splitlines()[-25:])
        raise Failed(f"itasc-experiment exited with {proc.returncode}; its last lines:\n{tail}\n"
                     f"(the nodes' logs are in {out / 'logs'})")
    return samples


# ------------------------------------------------------------------------------------------- the bag's side
def read_bag(bag: Path) -> dict[str, Any]:
    """Per topic of :data:`TOPICS`: receive times and header stamps; ``/clock``'s sim times; the solver's
    ``/diagnostics`` values with their receive times."""
    from itasc_core.analysis.bag_reader import read_messages

    if not bag.is_dir():
        raise Failed(f"no bag at {bag}: the recorder wrote nothing")
    got: dict[str, dict[str, list[float]]] = {t: {"log": [], "stamp": []} for t in TOPICS}
    clock: list[float] = []
    diag: list[tuple[float, dict[str, str]]] = []
    try:
        for m in read_messages(bag, TOPICS):
            got[m.topic]["log"].append(m.log_time)
            got[m.topic]["stamp"].append(m.stamp)
            if m.topic == "/clock":
                clock.append(m.msg.clock.sec + 1e-9 * m.msg.clock.nanosec)
            elif m.topic == "/diagnostics":
                for st in m.msg.status:
                    if st.name == "itasc/solver":
                        diag.append((m.log_time, {kv.key: kv.value for kv in st.values}))
    except Exception as e:  # a bag cut short by a dying recorder: any of the reader's errors
        raise Failed(f"{bag}: cannot read the bag ({type(e).__name__}: {e})") from None
    if len(clock) < 10:
        raise Failed(f"{bag}: {len(clock)} /clock messages: the sim did not run")
    return {"topics": {t: {k: np.asarray(v) for k, v in d.items()} for t, d in got.items()},
            "clock_log": np.asarray(got["/clock"]["log"]), "clock_sim": np.asarray(clock), "solver_diag": diag}


def windows_min(t: np.ndarray, y: np.ndarray, width: float) -> float:
    """The least slope ``dy / dt`` over consecutive windows of ``width`` along ``t`` (both sorted)."""
    edges = np.arange(t[0], t[-1] - width + 1e-9, width)
    if not edges.size:
        return float("nan")
    y0, y1 = np.interp(edges, t, y), np.interp(edges + width, t, y)
    return float(np.min((y1 - y0) / width))


def steady_start(bag: dict[str, Any], skip: float) -> float:
    """Sim time [s] ``skip`` seconds after the solver's first command and the tracker's first poses (the
    last nodes up; the vision node publishes only in contact)."""
    first = []
    for topic in ("/joint_velocity_controller/commands", "/people/poses"):
        log = bag["topics"][topic]["log"]
        if not log.size:
            raise Failed(f"no {topic} in the bag: that node never published")
        first.append(float(np.interp(log[0], bag["clock_log"], bag["clock_sim"])))
    return max(first) + skip


def rate_config(rate: float, folder: Path) -> Path:
    """``config/`` copied to ``folder`` with the solver stepping at ``rate`` [Hz] and the sim's joint states
    and clock at that rate (the sim's physics runs at 1 kHz)."""

    def sim(doc: dict[str, Any]) -> None:
        doc["sim_bridge"]["ros__parameters"]["rates"].update(joint_states=rate, clock=rate)

    return copy_config(folder, {"solver.yaml": lambda doc: doc["solver"]["ros__parameters"].update(rate=rate),
                                "sim.yaml": sim})


def solver_rate(bag: dict[str, Any], sim_from: float, window: float, period: float) -> dict[str, float]:
    """The solver's commands from the sim time ``sim_from`` on: per wall and sim second, the least per
    wall second over ``window``-second windows, and the share of control periods without one,
    ``1 - commands / periods`` (``period`` [s]: the solver steps at most once a period; the commands carry
    no stamp, and
    their receive times jitter by more than a period, so no command is placed in a period of its own)."""
    log = bag["topics"]["/joint_velocity_controller/commands"]["log"]
    sim = np.interp(log, bag["clock_log"], bag["clock_sim"])
    keep = sim >= sim_from
    log, sim = log[keep], sim[keep]
    if log.size < 3:
        raise Failed(f"{log.size} solver commands after sim time {sim_from:.1f} s in the bag")
    n = np.arange(log.size, dtype=float)
    periods = max(1.0, round((sim[-1] - sim[0]) / period))
    return {"per_wall_s": float((log.size - 1) / (log[-1] - log[0])),
            "per_sim_s": float((log.size - 1) / (sim[-1] - sim[0])),
            "per_wall_s_min_window": windows_min(log, n, window),
            "missed_period_share": float(max(0.0, 1.0 - (log.size - 1) / periods)),
            "commands": int(log.size), "step_ms_median": _step_ms(bag["solver_diag"], log[0], log[-1])}


def _step_ms(diag: list[tuple[float, dict[str, str]]], t0: float, t1: float) -> float:
    """The median of the solver's per-second median step times [ms] received between the wall times
    ``t0`` and ``t1``; NaN without any."""
    vals = []
    for t, v in diag:
        try:
            if t0 <= t <= t1:
                vals.append(1e-3 * float(v["step_time_median_us"]))
        except (KeyError, ValueError):
            continue
    vals = [x for x in vals if np.isfinite(x)]
    return float(np.median(vals)) if vals else float("nan")


def sim_rtf(bag: dict[str, Any], sim_from: float, window: float) -> dict[str, float]:
    """Sim seconds per wall second from ``/clock`` (its sim times against its receive times)."""
    log, sim = bag["clock_log"], bag["clock_sim"]
    keep = sim >= sim_from
    log, sim = log[keep], sim[keep]
    if log.size < 3:
        raise Failed(f"the run ended before sim time {sim_from:.1f} s")
    return {"rtf": float((sim[-1] - sim[0]) / (log[-1] - log[0])), "rtf_min_window": windows_min(log, sim, window),
            "sim_s": float(sim[-1] - sim[0]), "wall_s": float(log[-1] - log[0]),
            "wall_from": float(log[0]), "wall_to": float(log[-1])}


def processed(bag: dict[str, Any], inp: str, outp: str, sim_from: float, tail: float,
              from_first_output: bool = False) -> dict[str, float]:
    """The share of ``inp``'s stamps between ``sim_from`` (or the first output's stamp) and ``tail`` s
    before its last one that have an ``outp`` of the same stamp; ``inp``'s messages per sim second."""
    si, so = bag["topics"][inp]["stamp"], bag["topics"][outp]["stamp"]
    if si.size < 2:
        return {"inputs": int(si.size), "outputs": 0, "share": float("nan"), "per_sim_s": float("nan")}
    start = max(sim_from, so.min()) if from_first_output and so.size else sim_from
    sel = si[(si >= start) & (si <= si.max() - tail)]
    done = np.isin(np.round(sel, 6), np.round(so, 6))
    return {"inputs": int(sel.size), "outputs": int(done.sum()),
            "share": float(done.mean()) if sel.size else float("nan"), "per_sim_s": per_sim_s(si, sim_from),
            "from_s": float(start)}


def per_sim_s(stamps: np.ndarray, sim_from: float) -> float:
    """Messages per sim second from the stamps [s] from ``sim_from`` on (NaN with fewer than two)."""
    s = np.sort(stamps[stamps >= sim_from])
    return float((s.size - 1) / (s[-1] - s[0])) if s.size > 1 and s[-1] > s[0] else float("nan")


def steps_goal(rate: float) -> float:
    """The solver's commands per wall second asked for at ``rate`` [Hz]."""
    return STEP_GOALS.get(rate, GOALS["solver_steps_per_s"] * rate / DEFAULT_RATE)


def asked_rates() -> dict[str, float]:
    """The sim's rates in ``config/sim.yaml`` [Hz of sim time]."""
    doc = yaml.safe_load((ROOT / "config" / "sim.yaml").read_text(encoding="utf-8"))
    return dict(doc["sim_bridge"]["ros__parameters"]["rates"])


# ------------------------------------------------------------------------------------------------- figures
def figures(metrics: dict[str, Any], reference: dict[str, Any] | None) -> tuple[list[str], dict[str, Any]]:
    """Experiment 1's figures (``scripts/results.py``'s table) as printed lines, and ``{metrics key: value}``."""
    from results import FIGURES, _cell, _get

    lines, values = [], {}
    head = f"  {'figure':56s} {'goal':16s} {'real time':>20s}" + (f" {'lockstep':>20s}" if reference else "")
    lines.append(head)
    for name, goal, keys, digits, scale, _only_1 in FIGURES:
        values.update({k: _get(metrics, k) for k in keys})
        line = f"  {name:56s} {goal:16s} {_cell(metrics, keys, digits, scale):>20s}"
        if reference:
            line += f" {_cell(reference, keys, digits, scale):>20s}"
        lines.append(line)
    return lines, values


def report(args: argparse.Namespace, out: Path, samples: list[tuple[float, dict[str, float]]]) -> dict[str, Any]:
    bag = read_bag(out / "bag")
    metrics_path = out / "metrics.json"
    if not metrics_path.is_file():
        raise Failed(f"no {metrics_path}: the launcher wrote no report")
    metrics = json.loads(metrics_path.read_text(encoding="utf-8"))
    reference = json.loads(args.reference.read_text(encoding="utf-8")) if args.reference else None
    t0 = steady_start(bag, args.skip)
    rtf = sim_rtf(bag, t0, args.window)
    cmd = solver_rate(bag, t0, args.window, 1.0 / args.rate)
    scans = processed(bag, "/scan", "/people/poses", t0, args.tail)
    images = processed(bag, "/camera2/image_raw", "/contour/tangent", t0, args.tail, from_first_output=True)
    cam1 = per_sim_s(bag["topics"]["/camera1/image_raw"]["stamp"], t0)
    cpu = cpu_shares(samples, rtf["wall_from"], rtf["wall_to"])
    rates = asked_rates()

    print(f"machine: {os.cpu_count()} cores, load average before the run {args.load_before:.2f}")
    print(f"steady part: from sim {t0:.1f} s (the last node's first output + {args.skip:.1f} s): "
          f"{rtf['sim_s']:.1f} sim s in {rtf['wall_s']:.1f} wall s")
    print(f"sim real-time factor: {rtf['rtf']:.3f} "
          f"(least over {args.window:.0f} s windows {rtf['rtf_min_window']:.3f})")
    print(f"solver commands: {cmd['per_wall_s']:.1f} per wall s (least over {args.window:.0f} s windows "
          f"{cmd['per_wall_s_min_window']:.1f}), {cmd['per_sim_s']:.1f} per sim s; "
          f"control periods without a command {100 * cmd['missed_period_share']:.2f} %; "
          f"step time median {cmd['step_ms_median']:.2f} ms")
    print("inputs as published (in the bag) and processed:")
    print(f"  /scan               {scans['per_sim_s']:6.2f} per sim s (asked {rates['scan']:.0f}); "
          f"with a /people/poses {scans['outputs']} of {scans['inputs']} "
          f"({100 * scans['share']:.1f} %)")
    print(f"  /camera2/image_raw  {images['per_sim_s']:6.2f} per sim s (asked {rates['camera2']:.0f}); "
          f"with a /contour/tangent {images['outputs']} of {images['inputs']} "
          f"({100 * images['share']:.1f} %, from sim {images.get('from_s', float('nan')):.1f} s)")
    print(f"  /camera1/image_raw  {cam1:6.2f} per sim s (asked {rates['camera1']:.0f})")
    print("CPU per node [CPU s per wall s; 1.0 = one core]:")
    for name, share in sorted(cpu.items(), key=lambda kv: -kv[1]):
        print(f"  {name:20s} {share:6.3f}")
    print(f"  {'total':20s} {sum(cpu.values()):6.3f} of {os.cpu_count()}")
    lines, values = figures(metrics, reference)
    print(f"experiment 1's figures ({args.duration:.0f} sim s at real time"
          + (f"; lockstep: {args.reference}" if reference else "") + "):")
    print("\n".join(lines))
    got = {"solver_steps_per_s": cmd["per_wall_s_min_window"], "sim_rtf": rtf["rtf_min_window"],
           "scans_processed_share": scans["share"], "images_processed_share": images["share"]}
    goals = dict(GOALS, solver_steps_per_s=steps_goal(args.rate))
    print(f"real time's goals at {args.rate:g} Hz (the rates: their least window): " + "; ".join(
        f"{k} >= {g:g}: {'met' if got[k] >= g else 'NOT met'} ({got[k]:.4g})" for k, g in goals.items()))
    return {"solver_steps_per_s": round(cmd["per_wall_s"], 2),
            "solver_steps_per_s_min_window": round(cmd["per_wall_s_min_window"], 2),
            "solver_steps_per_sim_s": round(cmd["per_sim_s"], 2),
            "solver_missed_period_share": round(cmd["missed_period_share"], 5),
            "solver_step_ms_median": round(cmd["step_ms_median"], 3),
            "sim_rtf": round(rtf["rtf"], 4), "sim_rtf_min_window": round(rtf["rtf_min_window"], 4),
            "scans_per_sim_s": round(scans["per_sim_s"], 2), "scans_processed_share": round(scans["share"], 4),
            "images_per_sim_s": round(images["per_sim_s"], 2), "images_processed_share": round(images["share"], 4),
            "camera1_per_sim_s": round(cam1, 2),
            "cpu": {k: round(v, 3) for k, v in cpu.items()},
            "duration_s": args.duration, "figures": values}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=40.0, help="sim seconds of experiment 1 (default 40)")
    ap.add_argument("--domain", type=int, default=None,
                    help="ROS_DOMAIN_ID of the run (default: $ROS_DOMAIN_ID, else 100 + pid %% 100)")
    ap.add_argument("--output", type=Path, default=ROOT / "output" / "benchmarks" / "realtime_run",
                    help="the run's folder: bag, logs, metrics.json (default output/benchmarks/realtime_run)")
    ap.add_argument("--reference", type=Path, default=None,
                    help="a lockstep run's metrics.json to print beside the figures")
    ap.add_argument("--lockstep-reference", action="store_true",
                    help="then run the same duration in lockstep (--lockstep --rtf 0, into OUTPUT_lockstep) "
                         "and print its figures beside the real-time run's")
    ap.add_argument("--rate", type=float, default=DEFAULT_RATE,
                    help=f"the solver's control rate [Hz], also the sim's joint states and clock (default "
                         f"{DEFAULT_RATE:g}, config/solver.yaml's)")
    ap.add_argument("--skip", type=float, default=2.0,
                    help="sim seconds left out after the last node's first output (default 2)")
    ap.add_argument("--tail", type=float, default=1.0,
                    help="sim seconds before the last input left out of the processed shares (default 1)")
    ap.add_argument("--window", type=float, default=5.0, help="wall seconds of the rate windows (default 5)")
    ap.add_argument("--sample", type=float, default=0.5, help="wall seconds between CPU samples (default 0.5)")
    args = ap.parse_args()
    if args.domain is None:
        args.domain = int(os.environ.get("ROS_DOMAIN_ID") or 100 + os.getpid() % 100)
    if args.reference is not None and not args.reference.is_file():
        print(f"realtime: --reference {args.reference}: no such file", file=sys.stderr)
        return 2
    try:
        args.load_before = os.getloadavg()[0]
        samples = run_experiment(args, args.output)
        if args.lockstep_reference:  # after the real-time run, which the machine's load would disturb
            ref_out = args.output.with_name(args.output.name + "_lockstep")
            run_experiment(args, ref_out, ("--lockstep", "--rtf", "0"))
            args.reference = ref_out / "metrics.json"
            if not args.reference.is_file():
                raise Failed(f"the lockstep run wrote no {args.reference}")
        result = report(args, args.output, samples)
    except Failed as e:
        print(f"realtime: the run failed: {e}", file=sys.stderr)
        return 1
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
