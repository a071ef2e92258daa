"""Real-time factor of the simulated cell with every sensor at its default rate.

Two figures:
  1. the Scene alone (no ROS): physics at 1 kHz, F/T 250 Hz, laser distance
     50 Hz, scan 25 Hz, two 320x240 cameras at 10 Hz, people: what the
     simulation itself costs, and how it splits over the sensors;
  2. the sim bridge node as a process at real_time_factor 0 (as fast as it
     can), measured from /clock in this process: the cost including message
     conversion and DDS; with the cameras rendered in the sim thread (as in
     lockstep) and each in a process of its own (the default out of lockstep),
     with the camera frames that arrive.
A real-time factor above 1 means the cell can run in real time on this machine.

    .venv/bin/python benchmarks/sim_rtf.py [--seconds 10] [--skip-node]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def bench_scene(seconds: float) -> None:
    from itasc_sim_bridge.config import load_sim_config
    from itasc_sim_bridge.scene import Scene

    prm = load_sim_config(ROOT / "config" / "sim.yaml")
    scene = Scene(prm)
    pr = int(prm["physics_rate"])
    every = {k[6:]: int(round(pr / prm[k])) for k in prm if k.startswith("rates.") and prm[k] > 0}
    cost: dict[str, float] = defaultdict(float)
    work = {
        "ft_sensor": scene.ft_wrench,
        "laser_distance": scene.laser_range,
        "scan": scene.scan,
        "camera1": lambda: scene.render("camera1"),
        "camera2": lambda: scene.render("camera2"),
        "ground_truth_people": scene.head_positions,
        "tf": lambda: [scene.relative_pose(a, b) for a, b, fixed in scene.frames() if not fixed],
    }
    n_steps = int(seconds * pr)
    t0 = time.perf_counter()
    for k in range(1, n_steps + 1):
        a = time.perf_counter()
        scene.step()
        cost["physics (joint integration)"] += time.perf_counter() - a
        for name, fn in work.items():
            if name in every and k % every[name] == 0:
                a = time.perf_counter()
                fn()
                cost[name] += time.perf_counter() - a
    wall = time.perf_counter() - t0
    scene.close()
    print(f"Scene alone: {seconds:.1f} s of sim time in {wall:.2f} s wall -> real-time factor {seconds / wall:.2f}")
    for name, c in sorted(cost.items(), key=lambda kv: -kv[1]):
        print(f"  {name:28s} {1e3 * c / seconds:8.1f} ms per sim second")


def bench_node(seconds: float, async_cameras: bool) -> None:
    os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Image

    rclpy.init()
    node = Node("sim_rtf_benchmark")
    samples: list[tuple[float, float]] = []
    frames: dict[str, list[float]] = defaultdict(list)  # sim stamps of the frames received
    node.create_subscription(
        Clock, "/clock", lambda m: samples.append((time.perf_counter(), m.clock.sec + 1e-9 * m.clock.nanosec)),
        QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT),
    )
    for cam in ("camera1", "camera2"):
        node.create_subscription(
            Image, f"/{cam}/image_raw",
            lambda m, cam=cam: frames[cam].append(m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec),
            QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT),
        )
    exe = str(Path(sys.executable).parent / "itasc-sim-bridge")
    proc = subprocess.Popen(
        [exe, "--duration", str(seconds + 2.0), "--ros-args", "--params-file", str(ROOT / "config" / "sim.yaml"),
         "-p", "real_time_factor:=0.0", "-p", "lazy_cameras:=false",
         "-p", f"async_cameras:={str(async_cameras).lower()}"],
        stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT, start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 60.0 + 10.0 * seconds
        while proc.poll() is None and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        node.destroy_node()
        rclpy.shutdown()
    # skip the first second of sim time: discovery and start-up
    steady = [(w, s) for w, s in samples if s >= 1.0]
    mode = "each camera in a process of its own" if async_cameras else "cameras in the sim thread"
    if len(steady) < 2:
        print(f"sim bridge node ({mode}): not enough /clock messages received (is the node starting?)")
        return
    (w0, s0), (w1, s1) = steady[0], steady[-1]
    rates = ", ".join(f"{cam} {sum(s0 <= t <= s1 for t in frames[cam]) / (s1 - s0):.1f}"
                      for cam in ("camera1", "camera2"))
    print(f"sim bridge node (real_time_factor 0, all sensors, default rates, {mode}): "
          f"{s1 - s0:.1f} s of sim time in {w1 - w0:.2f} s wall -> real-time factor {(s1 - s0) / (w1 - w0):.2f}; "
          f"camera frames per sim second: {rates} (10 asked; a frame due while the last renders is dropped)")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=10.0, help="sim seconds to run (default 10)")
    ap.add_argument("--skip-node", action="store_true", help="only the Scene, no ROS process")
    args = ap.parse_args()
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}")
    bench_scene(args.seconds)
    if not args.skip_node:
        for async_cameras in (False, True):
            bench_node(args.seconds, async_cameras)
    return 0


if __name__ == "__main__":
    sys.exit(main())
