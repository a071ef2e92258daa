"""camera_pointing closed in-process in the simulated camera cell, without ROS.

The sim bridge's :class:`Scene` of the camera cell (``config/sim_camera_cell.yaml``) with a people
scenario; the people tracker on the scene's laser scans (``config/tracker_camera_cell.yaml``), its
closest person fed to the controller as the external estimate of ``x_t, y_t`` one control period
after its scan; :meth:`Controller.step` at 250 Hz within the joint velocity limits and the drives'
acceleration box (``config/solver.yaml``: ``acceleration_share``, the joint-limit horizon and
margin, as the solver node), the commands applied to the sim's joints. Everything is judged on the
sim's ground truth: the true head in the true camera frame.

Run as a script it prints the figures of a scenario (``--scenario``, ``--truth`` for the true
person instead of the tracker's), which is how the task's gains were tuned on ``camera_tune``.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from itasc_core.control.drive_limits import DriveLimits
from itasc_core.controller import ExternalEstimate
from itasc_core.description.cell import find_config_dir, pose_matrix
from itasc_core.tasks import camera_pointing as cp
from itasc_people_tracker.tracker import PeopleTracker, TrackerConfig, regions_from_flat
from itasc_sim_bridge.config import load_sim_config
from itasc_sim_bridge.scene import Scene

CONFIG = find_config_dir()
SETTLE = 3.0  # s: the figures are taken after it
PERIOD = 0.004  # s: the control period (the sim's /joint_states)
LAG = 1  # control periods between a scan and the step that uses its estimate


def tracker_config(path: Path = CONFIG / "tracker_camera_cell.yaml") -> TrackerConfig:
    """The tracker node's parameters of ``path`` that shape the estimate, as a :class:`TrackerConfig`."""
    p = yaml.safe_load(path.read_text())["people_tracker"]["ros__parameters"]
    return TrackerConfig(scanner_pose=tuple(float(v) for v in p["scanner_pose"]),
                         process_noise=float(p["process_noise"]), measurement_std=float(p["measurement_std"]),
                         detection_probability=float(p["detection_probability"]),
                         clutter_density=float(p["clutter_density"]), max_coast=float(p["max_coast"]),
                         ignore_regions=regions_from_flat(p["ignore_regions"]))


@dataclass
class Run:
    """Per control step: ``t`` [s], the true head's distance from the optical axis ``axis`` [m], its distance
    from the camera ``distance`` [m] and depth along the axis ``depth`` [m]; per scan with an estimate after
    ``SETTLE``, the tracker's position error ``tracker_error`` [m]; the box recoveries (steps whose box could
    not meet the top level, :attr:`StepResult.box_recovery`) and when the first estimate was used [s]."""

    t: np.ndarray
    axis: np.ndarray
    distance: np.ndarray
    depth: np.ndarray
    tracker_error: np.ndarray
    box_recoveries: int
    first_estimate: float | None

    def settled(self, values: np.ndarray) -> np.ndarray:
        return values[self.t >= SETTLE]

    @property
    def axis_rms(self) -> float:
        """RMS distance [m] of the true head from the optical axis after ``SETTLE``."""
        return float(np.sqrt(np.mean(self.settled(self.axis) ** 2)))


def run_closed_loop(scenario: str, duration: float, truth: bool = False, task_cfg: dict | None = None) -> Run:
    """The closed loop of ``scenario`` for ``duration`` sim seconds (see the module docstring).

    ``truth``: the controller gets the true person (position, and its velocity from the scans' interval)
    instead of the tracker's estimate. ``task_cfg`` overrides ``config/task_camera_pointing.yaml``.
    """
    task = cp.build(task_cfg)
    ctl = cp.make_controller(task)
    camera = task.params["camera_frame"]
    solver_prm = yaml.safe_load((CONFIG / "solver.yaml").read_text())["solver"]["ros__parameters"]
    sim_prm = {**load_sim_config(CONFIG / "sim_camera_cell.yaml"), "people_scenario": scenario}
    tracker = PeopleTracker(tracker_config())
    # the node's drives' limits, with the camera cell's drives (config/sim_camera_cell.yaml)
    drive = ctl.drive_limits = DriveLimits.from_parameters(
        task.scene, {**solver_prm, "acceleration_limits": sim_prm["acceleration_limits"]}, PERIOD)
    log, errors, pending = [], [], []
    recoveries, first = 0, None
    with Scene(sim_prm, cameras=False) as sim:
        scan_steps = round(1.0 / (float(sim_prm["rates.scan"]) * sim.dt))
        ctl_steps = round(PERIOD / sim.dt)
        seen = np.zeros(2)
        for k in range(int(round(duration / PERIOD))):
            t = sim.time
            head = sim.head_positions()[0]
            if sim.step_count % scan_steps == 0:
                scanner = sim.scanner
                out = tracker.step(t, sim.scan(), scanner.angle_min, scanner.angle_increment, scanner.range_min,
                                   scanner.range_max, scanner.angle_max)
                if truth:
                    v = (head[:2] - seen) / (scan_steps * sim.dt) if k else np.zeros(2)
                    seen = head[:2].copy()
                    pending.append((k + LAG, ExternalEstimate(["x_t", "y_t"], head[:2].copy(), v,
                                                              np.eye(2) * 1e-4, np.eye(2) * 1e-2, t)))
                elif out.closest is not None:
                    c = out.closest
                    pending.append((k + LAG, ExternalEstimate(["x_t", "y_t"], np.array(c.position, dtype=float),
                                                              np.array(c.velocity, dtype=float),
                                                              np.array(c.position_covariance),
                                                              np.array(c.velocity_covariance), t)))
                if out.closest is not None and t >= SETTLE:
                    errors.append(float(np.hypot(*(np.asarray(out.closest.position) - head[:2]))))
            externals = [e for due, e in pending if due <= k]
            pending = [(due, e) for due, e in pending if due > k]
            q, qdot_now = sim.joints.q.copy(), sim.joints.qdot.copy()
            drive.prepare(q, qdot_now, t)
            res = ctl.step(t, q, (), externals)
            assert not res.fault, res.fault
            recoveries += res.box_recovery
            cmd = drive.command(res.qdot, res.solved)
            sim.command(cmd)
            if first is None and externals:
                first = t
            p = np.linalg.solve(sim.frame_pose(camera), np.array([*head, 1.0]))[:3]
            log.append((t, math.hypot(p[0], p[1]), float(np.linalg.norm(p)), p[2]))
            sim.step(ctl_steps)
    L = np.array(log)
    return Run(L[:, 0], L[:, 1], L[:, 2], L[:, 3], np.array(errors), recoveries, first)


def test_the_tracker_is_configured_for_the_camera_cells_scanner():
    cell = cp.load_cell(cp.load_config())
    spec = cell["fixed_frames"]["laser_scanner"]
    T = pose_matrix(spec["xyz"], spec["rpy"])
    x, y, z, yaw = tracker_config().scanner_pose
    assert spec["parent"] == "world"
    assert np.allclose([x, y, z, yaw], [*T[:3, 3], math.atan2(T[1, 0], T[0, 0])], atol=1e-9)


def test_the_camera_keeps_the_walkers_head_on_its_axis_beyond_the_minimum_distance():
    """camera_walk, 40 s, the tracker's estimate: the head within 0.05 m RMS of the optical axis after 3 s,
    the minimum distance never violated."""
    run = run_closed_loop("camera_walk", 40.0)
    d_min = float(cp.load_config()["min_distance"])
    tracker_rms = float(np.sqrt(np.mean(run.tracker_error**2)))
    print(f"\ncamera_walk: head {run.axis_rms:.4f} m RMS from the optical axis after {SETTLE} s (max "
          f"{run.settled(run.axis).max():.3f}), camera-head distance >= {run.distance.min():.3f} m, depth >= "
          f"{run.depth.min():.3f} m; tracker error {tracker_rms:.4f} m RMS, max {run.tracker_error.max():.3f} m; "
          f"{run.box_recoveries} box recoveries")
    assert run.first_estimate is not None and run.first_estimate < 1.5  # confirmed within the tracker's start-up
    assert run.axis_rms <= 0.05
    assert run.depth.min() >= d_min and run.distance.min() >= d_min
    assert tracker_rms <= 0.05


def main() -> None:
    ap = argparse.ArgumentParser(description="camera_pointing's closed loop in the simulated camera cell")
    ap.add_argument("--scenario", default="camera_tune", help="a scenario of config/people (default camera_tune)")
    ap.add_argument("--duration", type=float, default=40.0, help="sim seconds (default 40)")
    ap.add_argument("--truth", action="store_true", help="feed the true person instead of the tracker's estimate")
    ap.add_argument("--gain", type=float, help="centre_x and centre_y's gain [1/s] instead of the config's")
    a = ap.parse_args()
    cfg = cp.load_config()
    if a.gain is not None:
        cfg["gains"] = {**cfg["gains"], "centre_x": a.gain, "centre_y": a.gain}
    run = run_closed_loop(a.scenario, a.duration, a.truth, cfg)
    print(f"{a.scenario}: axis {run.axis_rms:.4f} m RMS after {SETTLE} s, max {run.settled(run.axis).max():.4f} m; "
          f"distance >= {run.distance.min():.3f} m, depth >= {run.depth.min():.3f} m; tracker "
          f"{np.sqrt(np.mean(run.tracker_error**2)):.4f} m RMS, max {run.tracker_error.max():.4f} m; "
          f"box recoveries {run.box_recoveries}")


if __name__ == "__main__":
    main()
