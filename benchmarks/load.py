"""Load bursts against the real nodes over DDS: their memory and the solver's command latency (not a test).

Runs the solver (``step_on_joint_states:=true``), the people tracker and the vision node as processes of
their own, with ``config/{solver,tracker,vision}.yaml``, and drives them from two more processes:

* this one, the player: experiment 1's recorded ``/joint_states``, ``/ft_sensor/wrench`` and
  ``/laser_distance/range`` (a bag as ``benchmarks/solver_node.py`` records it), one control period at a
  time at 250 Hz of wall time, restamped with the wall clock; it waits for each period's command (as a
  lockstep cell does) and takes its latency: from just before the joint state is published to the
  command's reception (DDS's stamp). It also publishes the cell's URDF (latched ``/robot_description``),
  as the sim does, for the tracker's robot mask;
* a flooder (this script with ``--flood``): ``/scan`` (the sim's scans of experiment 1's people,
  ``itasc_sim_bridge.people.simulate_scans`` at 250 Hz, the one of the present wall time published),
  ``/camera2/image_raw`` and ``/camera2/camera_info`` (camera 2 rendered by the sim,
  ``CameraTwoScene``, at the phase's size, with that size's intrinsics), a ``/contour/seed`` a second into
  each phase, and ``/people/closest`` (the first person's true position), at each phase's rates.

The tracker and the vision node feed the solver as in the cell (``/people/closest``,
``/contour/tangent``). The phases, one after the other on the same processes:

=============  =====================================================================================
baseline       scans 25 Hz, images 320x240 at 10 Hz: the cell's rates
scans x10      scans 250 Hz
images x3      images 960x720 (3 x the width and the height) at 30 Hz, with their camera_info
persons        ``/people/closest`` at 2 kHz, stamped with the wall clock
persons ahead  ``/people/closest`` at 2 kHz stamped 1000 s ahead (a publisher on another clock): in
               ``step_on_joint_states`` mode they wait for a joint state that late
after          the baseline again: what a burst left behind
=============  =====================================================================================

Printed per phase: each node's RSS at its start, middle and end, the solver's command latency (median,
p99) and command rate, the rates the flooder reached, the nodes' drops and warnings from
``/diagnostics``; the last line is JSON with the figures.

    .venv/bin/python benchmarks/load.py [--bag DIR] [--phase-seconds S] [--solver-cmd "CMD ..."]

Without ``--bag`` the first run records ``--record-duration`` sim seconds of experiment 1 in lockstep into
``output/benchmarks/load_inputs/`` (minutes), and later runs reuse it.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import select
import shlex
import struct
import subprocess
import sys
import tempfile
import time
from array import array
from pathlib import Path

import numpy as np

from itasc_core.nodes.shell import qos, to_stamp

ROOT = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent
INPUTS = ROOT / "output" / "benchmarks" / "load_inputs"
CONFIG = ROOT / "config"
#: the bag's topics the player sends; the tracker and the vision node make the solver's other inputs
PLAYED = ("/joint_states", "/ft_sensor/wrench", "/laser_distance/range")
SCAN_RATE = 250.0  # Hz of the simulated scans: the fastest phase's rate
PERIOD = 1.0 / 250.0  # s: the control period the player keeps
CELL_SIZE = (320, 240)  # camera 2's image in config/sim.yaml [px]
SEED_PIXEL = (159.5, 110.0)  # config/vision.yaml's seed_pixel at CELL_SIZE [px]

PHASES: list[dict] = [
    {"name": "baseline", "scan_hz": 25.0, "image_hz": 10.0, "image_scale": 1},
    {"name": "scans x10", "scan_hz": 250.0, "image_hz": 10.0, "image_scale": 1},
    {"name": "images x3", "scan_hz": 25.0, "image_hz": 30.0, "image_scale": 3},
    {"name": "persons", "scan_hz": 25.0, "image_hz": 10.0, "image_scale": 1, "person_hz": 2000.0},
    {"name": "persons ahead", "scan_hz": 25.0, "image_hz": 10.0, "image_scale": 1, "person_hz": 2000.0,
     "person_ahead": 1000.0},
    {"name": "after", "scan_hz": 25.0, "image_hz": 10.0, "image_scale": 1},
]

sys.path.insert(0, str(Path(__file__).resolve().parent))


# ---------------------------------------------------------------------------------------------- the flooder
def _scans(seconds: float) -> tuple[np.ndarray, dict, list]:
    """Experiment 1's people in the sim's scanner for ``seconds``, at :data:`SCAN_RATE`: ``(ranges (T, n),
    the LaserScan fields, the true positions per scan)``; kept in ``INPUTS`` for the next run."""
    from itasc_sim_bridge.people import simulate_scans

    cache = INPUTS / f"scans_{SCAN_RATE:.0f}hz_{seconds:.0f}s.npz"
    if cache.exists():
        z = np.load(cache, allow_pickle=True)
        return z["ranges"], z["params"].item(), list(z["truth"])
    _, ranges, params, truth = simulate_scans("experiment1", seconds, rate=SCAN_RATE)
    params = {k: v for k, v in params.items() if k != "T_world_scanner"}
    cache.parent.mkdir(parents=True, exist_ok=True)
    np.savez(cache, ranges=ranges.astype(np.float32), params=np.array(params, dtype=object),
             truth=np.array(truth, dtype=object))
    return ranges.astype(np.float32), params, truth


def _images(scale: int, n: int) -> tuple[list[np.ndarray], dict]:
    """``n`` camera-2 frames along the contour at ``scale`` x :data:`CELL_SIZE` and their intrinsics."""
    from itasc_contour_vision.evaluation import CameraTwoScene, render_sequence

    w, h = CELL_SIZE[0] * scale, CELL_SIZE[1] * scale
    with CameraTwoScene({"camera.width": w, "camera.height": h}) as scene:
        frames = [f.image for f in render_sequence(scene, 0.8, n, 0.002)]
        return frames, scene.scene.cameras["camera2"].intrinsics()


class Flooder:
    """Publishes the phases' streams; a phase is a line of JSON on stdin (one of :data:`PHASES`)."""

    def __init__(self, seconds: float, frames: int) -> None:
        import rclpy
        from geometry_msgs.msg import PointStamped
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import CameraInfo, Image, LaserScan

        self.ranges, self.scan_params, self.truth = _scans(seconds)
        self.images = {s: _images(s, frames) for s in sorted({p["image_scale"] for p in PHASES})}
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("load_flooder", context=self.context)
        sensor, reliable = qos("sensor"), qos("reliable")
        self.pub_scan = self.node.create_publisher(LaserScan, "/scan", sensor)
        self.pub_image = self.node.create_publisher(Image, "/camera2/image_raw", sensor)
        self.pub_info = self.node.create_publisher(CameraInfo, "/camera2/camera_info", sensor)
        self.pub_seed = self.node.create_publisher(PointStamped, "/contour/seed", reliable)
        self.pub_person = self.node.create_publisher(Odometry, "/people/closest", reliable)
        self._msgs = {"LaserScan": LaserScan, "Image": Image, "CameraInfo": CameraInfo, "Odometry": Odometry}
        self.t0 = time.time()
        self.counts: dict[str, int] = {}
        self._frame = 0
        self._image_msgs: dict[int, list] = {}

    def _elapsed_index(self) -> int:
        return min(int((time.time() - self.t0) * SCAN_RATE), len(self.ranges) - 1)

    def scan(self, _phase: dict) -> None:
        p = self.scan_params
        msg = self._msgs["LaserScan"](angle_min=float(p["angle_min"]), angle_max=float(p["angle_max"]),
                                      angle_increment=float(p["angle_increment"]), range_min=float(p["range_min"]),
                                      range_max=float(p["range_max"]))
        msg.ranges = array("f", self.ranges[self._elapsed_index()].tobytes())
        msg.header.stamp = to_stamp(time.time())
        msg.header.frame_id = str(p["frame_id"])
        self.pub_scan.publish(msg)

    def _image_messages(self, scale: int) -> list:
        """The phase's images as messages, made once (their stamps are set when sent)."""
        if scale not in self._image_msgs:
            frames, K = self.images[scale]
            msgs = []
            for img in frames:
                m = self._msgs["Image"](height=img.shape[0], width=img.shape[1], encoding="rgb8", step=img.shape[1] * 3)
                m.data = img.tobytes()
                m.header.frame_id = "camera2_optical_frame"
                msgs.append(m)
            info = self._msgs["CameraInfo"](width=int(K["width"]), height=int(K["height"]),
                                            distortion_model=K["distortion_model"])
            info.k = np.asarray(K["K"], dtype=float).reshape(-1).tolist()
            info.p = np.asarray(K["P"], dtype=float).reshape(-1).tolist()
            self._image_msgs[scale] = [msgs, info]
        return self._image_msgs[scale]

    def image(self, phase: dict) -> None:
        msgs, info = self._image_messages(phase["image_scale"])
        m = msgs[self._frame % len(msgs)]
        self._frame += 1
        m.header.stamp = info.header.stamp = to_stamp(time.time())
        info.header.frame_id = m.header.frame_id
        self.pub_info.publish(info)
        self.pub_image.publish(m)

    def seed(self, phase: dict) -> None:
        from geometry_msgs.msg import PointStamped

        s = phase["image_scale"]
        msg = PointStamped()
        msg.header.stamp = to_stamp(time.time())
        msg.header.frame_id = "camera2_optical_frame"
        msg.point.x, msg.point.y = SEED_PIXEL[0] * s, SEED_PIXEL[1] * s
        self.pub_seed.publish(msg)

    def person(self, phase: dict) -> None:
        truth = self.truth[self._elapsed_index()]
        x, y = next(iter(truth.values())) if truth else (1.0, -1.5)
        msg = self._msgs["Odometry"]()
        msg.header.stamp = to_stamp(time.time() + phase.get("person_ahead", 0.0))
        msg.header.frame_id = "world"
        msg.child_frame_id = "person_flood"
        msg.pose.pose.position.x, msg.pose.pose.position.y = float(x), float(y)
        msg.pose.pose.orientation.w = 1.0
        cov = np.diag([0.01, 0.01, 1e6, 1e6, 1e6, 1e6]).reshape(-1)
        msg.pose.covariance = cov
        msg.twist.covariance = cov
        self.pub_person.publish(msg)

    def run(self) -> None:
        """Phases from stdin until EOF; after each, a line ``{"counts": {stream: messages sent}}``."""
        phase = None
        streams: list[list] = []
        started = 0.0
        print("ready", flush=True)
        while True:
            now = time.monotonic()
            if select.select([sys.stdin], [], [], 0.0)[0]:
                line = sys.stdin.readline()
                if phase is not None:
                    print(json.dumps({"counts": self.counts, "seconds": now - started}), flush=True)
                if not line.strip():
                    return
                phase = json.loads(line)
                self.counts, started = {}, now
                rates = {"scan": phase["scan_hz"], "image": phase["image_hz"], "person": phase.get("person_hz", 0.0)}
                streams = [[now, 1.0 / hz, name] for name, hz in rates.items() if hz > 0]
                streams.append([now + 1.0, math.inf, "seed"])
            if phase is None:
                time.sleep(0.01)
                continue
            for s in streams:
                sent = 0
                while s[0] <= now and sent < 50:  # catch up a late stream, but not without end
                    getattr(self, s[2])(phase)
                    self.counts[s[2]] = self.counts.get(s[2], 0) + 1
                    s[0] += s[1]
                    sent += 1
                if s[0] <= now:
                    s[0] = now
            wake = min(s[0] for s in streams)
            time.sleep(max(0.0, min(wake - time.monotonic(), 0.01)))

    def close(self) -> None:
        self.node.destroy_node()
        self.context.try_shutdown()


# ---------------------------------------------------------------------------------------------- the player
def rss_mb(pid: int) -> float:
    """Resident memory of process ``pid`` [MB] (``VmRSS``); NaN once it has gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return math.nan


def restamp(data: bytes, t: float) -> bytes:
    """A CDR message whose first field is a std_msgs/Header, stamped ``t`` [s] instead."""
    out = bytearray(data)
    sec = math.floor(t)
    struct.pack_into("<iI", out, 4, int(sec), int((t - sec) * 1e9))
    return bytes(out)


class NodeProcess:
    """A node process with its output in a temporary file."""

    def __init__(self, name: str, cmd: list[str], env: dict[str, str]) -> None:
        self.name = name
        self.log = tempfile.TemporaryFile()
        self.proc = subprocess.Popen(cmd, env=env, stdout=self.log, stderr=subprocess.STDOUT,
                                     start_new_session=True)

    def output(self) -> str:
        self.log.seek(0)
        return self.log.read().decode(errors="replace")


def start_nodes(env: dict[str, str], solver_cmd: list[str]) -> list[NodeProcess]:
    nodes = [
        NodeProcess("solver", [*solver_cmd, "--ros-args", "--params-file", str(CONFIG / "solver.yaml"),
                        "-p", "step_on_joint_states:=true"], env),
        NodeProcess("tracker", [str(VENV_BIN / "itasc-people-tracker"), "--ros-args", "--params-file",
                         str(CONFIG / "tracker.yaml")], env),
        NodeProcess("vision", [str(VENV_BIN / "itasc-contour-estimator"), "--ros-args", "--params-file",
                        str(CONFIG / "vision.yaml")], env),
    ]
    ready = {"solver": "solver ready", "tracker": "people tracker", "vision": "contour estimator ready"}
    deadline = time.monotonic() + 120
    for n in nodes:
        while ready[n.name] not in n.output():
            if n.proc.poll() is not None or time.monotonic() > deadline:
                raise SystemExit(f"{n.name} did not start:\n{n.output()[-2000:]}")
            time.sleep(0.1)
    return nodes


def play_phase(driver, periods: list, k: int, seconds: float, pids: dict[str, int]) -> tuple[int, dict]:
    """Play control periods from ``periods[k]`` for ``seconds`` of wall time at :data:`PERIOD`, waiting for
    each command; returns the next period's index and the phase's figures."""
    from replay_inputs import stamp

    latencies, missing = [], 0
    rss = {name: [rss_mb(pid)] for name, pid in pids.items()}
    t0 = time.monotonic()
    due = t0
    sent = 0
    while time.monotonic() - t0 < seconds:
        if len(rss["solver"]) == 1 and time.monotonic() - t0 >= seconds / 2:
            for name, pid in pids.items():
                rss[name].append(rss_mb(pid))
        state, batch = periods[k % len(periods)]
        k += 1
        now = time.time()
        t_bag = stamp(state)
        batch = [(topic, restamp(data, now - (t_bag - stamp(data)))) for topic, data in batch if topic in PLAYED]
        lat = driver.period(restamp(state, now), batch, timeout=0.25)
        sent += 1
        if lat is None:
            missing += 1
        else:
            latencies.append(lat)
        due += PERIOD
        while (pause := due - time.monotonic()) > 0:
            driver.executor.spin_once(timeout_sec=pause)
        if pause < -PERIOD:
            due = time.monotonic()  # behind: on from now, without sending a burst to catch up
    wall = time.monotonic() - t0
    for name, pid in pids.items():
        rss[name].append(rss_mb(pid))
    lat = np.array(latencies) * 1e6
    return k, {"seconds": round(wall, 2), "joint_states": sent, "commands": len(latencies),
               "missing_commands": missing, "command_rate_hz": round(len(latencies) / wall, 1),
               "latency_median_us": round(float(np.median(lat)), 1) if lat.size else None,
               "latency_p99_us": round(float(np.percentile(lat, 99)), 1) if lat.size else None,
               "latency_max_us": round(float(np.max(lat)), 1) if lat.size else None,
               "rss_mb": {name: [round(v, 1) for v in r] for name, r in rss.items()}}


def run(args: argparse.Namespace) -> dict:
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile
    from replay_inputs import _env, input_bag, load_periods
    from solver_node import Driver
    from std_msgs.msg import String

    from itasc_core.description import cell

    bag = input_bag(args, INPUTS)
    types, periods = load_periods(bag)
    types = {t: ty for t, ty in types.items() if t in PLAYED}
    by_name = {p["name"]: p for p in PHASES}
    try:
        phases = [by_name[n.strip()] for n in args.phases.split(",")]
    except KeyError as e:
        raise SystemExit(f"no phase {e}: one of {', '.join(by_name)}") from None
    total = len(phases) * args.phase_seconds + args.warmup
    if len(periods) * PERIOD < total:
        print(f"note: the bag's {len(periods) * PERIOD:.0f} s are played again from the start after they "
              f"run out ({total:.0f} s needed)", flush=True)
    env = _env()
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    flooder = subprocess.Popen([sys.executable, __file__, "--flood", "--seconds", str(total + 30),
                                "--frames", str(args.frames)], env=env, stdin=subprocess.PIPE,
                               stdout=subprocess.PIPE, text=True, start_new_session=True)
    nodes = start_nodes(env, shlex.split(args.solver_cmd))
    pids = {n.name: n.proc.pid for n in nodes}
    driver = Driver(types)
    diagnostics: dict[str, dict[str, str]] = {}

    def on_diagnostics(msg) -> None:
        for st in msg.status:
            diagnostics[st.name] = {kv.key: kv.value for kv in st.values}

    driver.node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, QoSProfile(depth=20))
    urdf_pub = driver.node.create_publisher(String, "/robot_description", qos("latched"))
    urdf_pub.publish(String(data=cell.build_cell_urdf(cell.load_cell_config())))
    results: dict[str, dict] = {}

    def finish(name: str, res: dict) -> None:
        sent = json.loads(_line(flooder, "{"))
        res["flood_hz"] = {s: round(n / sent["seconds"], 1) for s, n in sent["counts"].items() if s != "seed"}
        results[name] = res
        _print_phase(name, res)

    try:
        _line(flooder, "ready")
        deadline = time.monotonic() + 30
        while not driver.matched():
            if time.monotonic() > deadline:
                raise SystemExit("the solver's subscriptions did not match")
        driver.spin(1.0)
        # the warm-up: the task starts, the nodes take their first scans and images at the cell's rates
        flooder.stdin.write(json.dumps(PHASES[0]) + "\n")
        flooder.stdin.flush()
        k, _ = play_phase(driver, periods, 0, args.warmup, pids)
        last = None
        for phase in phases:
            flooder.stdin.write(json.dumps(phase) + "\n")
            flooder.stdin.flush()
            if last is None:
                _line(flooder, "{")  # the warm-up's counts
            else:
                finish(*last)
            k, res = play_phase(driver, periods, k, args.phase_seconds, pids)
            res["diagnostics"] = _figures(diagnostics)  # the last ones of the phase (1 Hz)
            res["load_average"] = round(os.getloadavg()[0], 2)
            dead = [n.name for n in nodes if n.proc.poll() is not None]
            if dead:
                raise SystemExit(f"{dead} exited:\n" + "\n".join(n.output()[-1500:] for n in nodes))
            last = (phase["name"], res)
        flooder.stdin.close()
        finish(*last)
    finally:
        if not flooder.stdin.closed:
            flooder.stdin.close()
        flooder.wait(timeout=30)
        driver.close()
        from bags import _stop

        for n in nodes:
            _stop(n.proc)
    return results


def _line(flooder: subprocess.Popen, prefix: str) -> str:
    """The flooder's next line that starts with ``prefix`` (PyBullet prints to its stdout too)."""
    while True:
        line = flooder.stdout.readline()
        if not line:
            raise SystemExit(f"the flooder exited (code {flooder.wait()})")
        if line.startswith(prefix):
            return line


def _figures(diagnostics: dict[str, dict[str, str]]) -> dict[str, dict[str, str]]:
    """The diagnostics' figures the phases are compared on: the solver's warnings, the tracker's scans and the
    vision's frames."""
    keep = {"itasc/solver": ("step_time_median_us",), "people_tracker": ("scan_rate_hz", "scans_total"),
            "contour_estimator": ("received", "processed", "dropped", "bad_images", "state")}
    out = {}
    for name, values in diagnostics.items():
        if name in keep:
            out[name] = {k: v for k, v in values.items() if k in keep[name] or k.startswith("warnings.")}
    return out


def _print_phase(name: str, res: dict) -> None:
    rss = "; ".join(f"{n} {r[0]:.0f} -> {r[1]:.0f} -> {r[-1]:.0f} MB ({r[-1] - r[0]:+.1f})"
                    for n, r in res["rss_mb"].items())
    print(f"\n[{name}] {res['seconds']:.1f} s, load average {res['load_average']}: flood "
          f"{res['flood_hz']} Hz")
    print(f"  solver commands: {res['command_rate_hz']:.0f} Hz ({res['missing_commands']} joint states without "
          f"one), latency median {res['latency_median_us']} us, p99 {res['latency_p99_us']} us, max "
          f"{res['latency_max_us']} us")
    print(f"  RSS start -> middle -> end: {rss}")
    for node, values in res["diagnostics"].items():
        print(f"  {node}: {', '.join(f'{k} {v}' for k, v in values.items())}")
    sys.stdout.flush()


def summary(results: dict[str, dict]) -> dict[str, float]:
    """Per phase the figures to compare at a glance: the command latency's median and p99 [us], the command
    rate [Hz] and the largest growth of a node's RSS over the phase [MB]."""
    out: dict[str, float] = {}
    for name, res in results.items():
        key = name.replace(" ", "_")
        out[f"{key}_latency_median_us"] = res["latency_median_us"]
        out[f"{key}_latency_p99_us"] = res["latency_p99_us"]
        out[f"{key}_command_rate_hz"] = res["command_rate_hz"]
        out[f"{key}_rss_growth_mb"] = round(max(r[-1] - r[0] for r in res["rss_mb"].values()), 1)
    return out


def main() -> None:
    from replay_inputs import input_options

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    input_options(parser, 60.0)
    parser.add_argument("--phase-seconds", type=float, default=8.0, help="wall seconds of each phase")
    parser.add_argument("--warmup", type=float, default=4.0, help="wall seconds before the first phase")
    parser.add_argument("--frames", type=int, default=20, help="camera-2 frames rendered per image size")
    parser.add_argument("--phases", default=",".join(p["name"] for p in PHASES),
                        help="the phases to run, comma separated, in this order")
    parser.add_argument("--flood", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--seconds", type=float, default=120.0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.flood:
        flooder = Flooder(args.seconds, args.frames)
        try:
            flooder.run()
        finally:
            flooder.close()
        return
    results = run(args)
    print(json.dumps({**summary(results), "phases": results}))


if __name__ == "__main__":
    main()
