"""Plots and ``metrics.json`` of a recorded experiment, measured against the sim's ground truth.

Figures (paper numbering, docs/reference_task.md): Fig. 6a estimated
contour against the true one (both experiments when both are in the output
root), Fig. 6b curvature along the arc length, Fig. 7 estimated people
positions against ground truth, Fig. 8 outputs y2..y10 against their desired
values, and the contact force.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from itasc_core.analysis.bag_reader import read_messages
from itasc_core.analysis.metrics import (
    CURVATURE_WINDOW,
    Polyline,
    arc_length,
    heading_curvature,
    path_curvature,
    rigid_align_2d,
    rms,
    slewed_axis_offsets,
    time_since_change,
    unwrap_arc,
    window_speeds,
)
from itasc_core.analysis.tf_tree import TfTree
from itasc_core.description.cell import find_config_dir, load_cell_config

GT_CONTOUR = "/sim/ground_truth/contour"
GT_PEOPLE = "/sim/ground_truth/people"
COMMANDS = "/joint_velocity_controller/commands"  # the contract's one 12-joint controller
TOPICS = [
    "/tf", "/tf_static", GT_CONTOUR, GT_PEOPLE, "/itasc/outputs", "/itasc/desired",
    "/itasc/contour_estimate", "/people/poses", "/ft_sensor/wrench", "/clock", "/contour/tangent", COMMANDS,
]
# o2a = probe frame turned by pi about its y axis: x along the contour, z out of the front plane
R_PROBE_TO_O2A = Rotation.from_euler("y", np.pi).as_matrix()


@dataclass
class Series:
    """Time series gathered while replaying the bag."""

    t: list[float] = field(default_factory=list)
    tip_wp: list[np.ndarray] = field(default_factory=list)  # probe tip in the true workpiece frame
    R_wp_o2a: list[np.ndarray] = field(default_factory=list)
    flange_xy: list[np.ndarray] = field(default_factory=list)  # robot 1's flange, world
    T_cam1: list[np.ndarray] = field(default_factory=list)  # camera 1 optical frame in world
    people_t: list[float] = field(default_factory=list)
    people: list[np.ndarray] = field(default_factory=list)  # (N, 3) heads, world
    est_people_t: list[float] = field(default_factory=list)
    est_people: list[np.ndarray] = field(default_factory=list)
    out_t: list[float] = field(default_factory=list)
    outputs: list[np.ndarray] = field(default_factory=list)
    des_t: list[float] = field(default_factory=list)
    desired: list[np.ndarray] = field(default_factory=list)
    labels: list[str] = field(default_factory=list)
    contour_true: np.ndarray | None = None
    contour_est: np.ndarray | None = None
    contour_heading: np.ndarray | None = None  # the estimate's tangent angle at each point (None: not in the bag)
    tangent_t: list[float] = field(default_factory=list)  # camera 2's estimate at the contact point:
    tangent_curvature: list[float] = field(default_factory=list)  # curvature [1/m] ...
    tangent_confidence: list[float] = field(default_factory=list)  # ... and its confidence
    command_t: list[float] = field(default_factory=list)  # receive time of each joint velocity command ...
    commands: list[np.ndarray] = field(default_factory=list)  # ... and its velocities [rad/s]
    clock_log: list[float] = field(default_factory=list)  # receive time of each /clock ...
    clock_sim: list[float] = field(default_factory=list)  # ... and the sim time it carried

    def sim_time(self, log_times: list[float]) -> np.ndarray:
        """Sim time of messages without a header (Float64MultiArray) from their receive times."""
        if len(self.clock_log) < 2:
            return np.asarray(log_times)
        return np.interp(log_times, self.clock_log, self.clock_sim)


def gather(bag: Path) -> Series:
    tf = TfTree()
    s = Series()
    for m in read_messages(bag, TOPICS):
        if m.topic in ("/tf", "/tf_static"):
            tf.add_message(m.msg)
            if m.topic == "/tf" and tf.knows("probe") and tf.knows("workpiece"):
                T_wp_probe = tf.pose("probe", "workpiece")
                s.t.append(m.stamp)
                s.tip_wp.append(T_wp_probe[:3, 3].copy())
                s.R_wp_o2a.append(T_wp_probe[:3, :3] @ R_PROBE_TO_O2A)
                s.flange_xy.append(tf.pose("robot1_tool0")[:2, 3].copy())
                s.T_cam1.append(tf.pose("camera1_optical_frame"))
        elif m.topic == "/clock":
            s.clock_log.append(m.log_time)
            s.clock_sim.append(m.msg.clock.sec + 1e-9 * m.msg.clock.nanosec)
        elif m.topic == GT_CONTOUR:
            s.contour_true = np.array([[p.pose.position.x, p.pose.position.y] for p in m.msg.poses])
        elif m.topic == GT_PEOPLE:
            s.people_t.append(m.stamp)
            s.people.append(np.array([[p.position.x, p.position.y, p.position.z] for p in m.msg.poses]).reshape(-1, 3))
        elif m.topic == "/people/poses":
            s.est_people_t.append(m.stamp)
            s.est_people.append(np.array([[p.position.x, p.position.y] for p in m.msg.poses]).reshape(-1, 2))
        elif m.topic in ("/itasc/outputs", "/itasc/desired"):
            if not s.labels and m.msg.layout.dim:
                s.labels = m.msg.layout.dim[0].label.split(",")
            target_t, target = (s.out_t, s.outputs) if m.topic == "/itasc/outputs" else (s.des_t, s.desired)
            target_t.append(m.log_time)
            target.append(np.asarray(m.msg.data, dtype=float))
        elif m.topic == COMMANDS:
            s.command_t.append(m.log_time)
            s.commands.append(np.asarray(m.msg.data, dtype=float))
        elif m.topic == "/contour/tangent":
            s.tangent_t.append(m.stamp)
            s.tangent_curvature.append(m.msg.vector.y)
            s.tangent_confidence.append(m.msg.vector.z)
        elif m.topic == "/itasc/contour_estimate":
            s.contour_est = np.array([[p.pose.position.x, p.pose.position.y] for p in m.msg.poses]).reshape(-1, 2)
            q = np.array([[p.pose.orientation.z, p.pose.orientation.w] for p in m.msg.poses]).reshape(-1, 2)
            # bags from before the solver published the tangent hold identity orientations
            s.contour_heading = 2 * np.arctan2(q[:, 0], q[:, 1]) if np.any(q[:, 0] != 0.0) else None
    return s


@dataclass
class TrueContact:
    """The probe against the true contour at each ``/tf`` sample of a run (:func:`true_contact`)."""

    t: np.ndarray  # s of sim time
    force: np.ndarray  # N: the contact stiffness x the true penetration
    arc: np.ndarray  # m: the contact point's arc length along the true contour, unwrapped
    depth: np.ndarray  # m: the probe tip below the front plane
    angles: np.ndarray  # (N, 3) rad: o2a's ZXY angles (theta, phi, psi) relative to the true contour frame
    raw_arc: np.ndarray  # m: the arc length in [0, contour length) (for the curve's own look-ups)

    @property
    def touching(self) -> np.ndarray:
        """Indices of the samples with a true penetration."""
        return np.flatnonzero(self.force > 0)


#: N/m: the cell's contact stiffness (config/sim.yaml's ft.stiffness) when a run does not say otherwise
DEFAULT_STIFFNESS = 5000.0


def true_contact(s: Series, stiffness: float, radius: float, thickness: float = np.inf) -> TrueContact:
    """The contact force, the arc length, the depth and the orientation of the probe against the true
    contour (``s.contour_true``) from the true poses, per sample: ``F = K (R - d)`` with ``K`` =
    ``stiffness`` [N/m], ``R`` = the probe's ``radius`` [m] and ``d`` the distance from the probe's axis to
    the contour (:func:`true_penetration`; ``thickness`` [m] of the plate); the angles of ``o2a`` in the
    contour frame (x along the tangent, y into the material, z the plate's normal)."""
    if s.contour_true is None or not s.t:
        raise ValueError("the bag lacks /tf with the probe and workpiece or the true contour")
    curve = Polyline(s.contour_true)
    t = np.asarray(s.t)
    tip = np.asarray(s.tip_wp)
    arc, _, tangent = curve.closest(tip[:, :2])
    penetration = true_penetration(curve, tip, radius, probe_axes(s), thickness)
    n_in = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    R_c = np.zeros((len(t), 3, 3))
    R_c[:, :2, 0] = tangent
    R_c[:, :2, 1] = n_in
    R_c[:, 2, 2] = 1.0
    R_rel = np.einsum("nji,njk->nik", R_c, np.asarray(s.R_wp_o2a))
    return TrueContact(t, stiffness * penetration, unwrap_arc(arc, curve.length), -tip[:, 2],
                       Rotation.from_matrix(R_rel).as_euler("ZXY"), arc)


def evaluate(s: Series, stiffness: float, radius: float, settle: float = 5.0, speed: float = 0.01,
             force: float = 30.0, depth: float = 0.01, thickness: float = np.inf) -> dict[str, Any]:
    """The run's figures (docs/reference_task.md, the two experiments) from ``settle`` [s] after first contact."""
    tc = true_contact(s, stiffness, radius, thickness)
    curve = Polyline(s.contour_true)
    t = tc.t
    touching = tc.touching
    m: dict[str, Any] = {"samples": len(t), "duration_s": float(t[-1] - t[0])}
    if touching.size == 0:
        m["contact"] = False
        return m
    t_contact = t[touching[0]]
    ev = t >= t_contact + settle
    m.update(contact=True, first_contact_s=float(t_contact - t[0]), evaluated_from_s=float(t_contact + settle - t[0]))
    if not ev.any():
        return m
    m["contact_force_mean_N"] = float(tc.force[ev].mean())
    m["contact_force_rms_error_N"] = rms(tc.force[ev] - force)
    m["depth_rms_error_mm"] = 1e3 * rms(tc.depth[ev] - depth)
    angles = tc.angles[ev]
    m["orientation_rms_deg"] = {k: float(np.degrees(rms(angles[:, i]))) for i, k in enumerate(("theta", "phi", "psi"))}
    s_cont = tc.arc
    arc = tc.raw_arc
    m["arc_length_m"] = float(abs(s_cont[ev][-1] - s_cont[ev][0]))
    # the speed is a figure of following the contour: it ends where the probe stopped at the contour's end
    t_end = following_end(s)
    following = ev & (t <= t_end)
    if np.isfinite(t_end):
        m["following_until_s"] = float(t_end - t[0])
    # contact never lost: the time without it once settled (as every figure here) to the contour's end (the
    # run's end if the probe never got that far)
    lost = ev & (t <= t_end) if np.isfinite(t_end) and t_end > t_contact + settle else ev.copy()
    lost[touching] = False
    m["contact_lost_s"] = float(np.count_nonzero(lost) * np.median(np.diff(t))) if t.size > 1 else 0.0
    m.update(speed_metrics(t[following], s_cont[following], speed))
    m.update(command_metrics(s, t_contact + settle))
    m.update(_people_metrics(s, t, t_contact + settle))
    m.update(_contour_metrics(s, curve, _arc_at(s, t_contact + settle)))
    m.update(_contact_curvature_metrics(s, curve, t, arc, t_contact + settle))
    return m


def speed_metrics(t: np.ndarray, arc: np.ndarray, speed: float) -> dict[str, Any]:
    """Speed along the contour from the arc length ``arc`` at times ``t``: the mean, and the 1 s windows'
    least, greatest and share within 5 % of ``speed`` (the goal: 0.01 m/s +-5 %)."""
    speeds = np.abs(window_speeds(t, arc))
    if not speeds.size:
        return {}
    mean = float(np.mean(speeds))
    return {"speed_mean_mps": mean, "speed_1s_min_mps": float(np.min(speeds)),
            "speed_1s_max_mps": float(np.max(speeds)), "speed_within_5pct": bool(abs(mean - speed) <= 0.05 * speed),
            "speed_1s_within_5pct_share": float(np.mean(np.abs(speeds - speed) <= 0.05 * speed))}


def command_metrics(s: Series, t_from: float = -np.inf, reversal: float = 0.5) -> dict[str, Any]:
    """How smooth the joint velocity commands of a run are from ``t_from`` [s of sim time] on
    (:func:`smoothness` of the commands at their sim times)."""
    if len(s.commands) < 3 or len({c.shape for c in s.commands}) != 1:
        return {}
    t = s.sim_time(s.command_t)
    keep = t >= t_from
    return smoothness(np.asarray(s.commands)[keep], t[keep], reversal)


def smoothness(C: np.ndarray, t: np.ndarray, reversal: float = 0.5) -> dict[str, Any]:
    """How smooth joint velocity commands ``C`` (``(k, n)`` [rad/s], sent at times ``t`` [s]) are: the RMS
    of each joint's change from one command to the next over the commands' median interval (receive times
    jitter too much for each interval of its own), the largest over the joints and which joint that is;
    and the share of the periods in which some joint's command reverses its change, both changes faster
    than ``reversal`` [rad/s^2] (``command_reversal_share``: a command alternating between two values is
    1, sensor noise on a smooth one counts below that rate). A command that reverses at the drives'
    acceleration limit every period is as far from a smooth one as the drives allow, and each drive's
    ramp to it leaves the joints' motion off the commanded one. Empty for fewer than 3 commands."""
    if C.shape[0] < 3:
        return {}
    period = float(np.median(np.diff(t)))
    if period <= 0.0:
        return {}
    rate = np.diff(C, axis=0) / period
    per_joint = np.sqrt(np.mean(rate ** 2, axis=0))
    j = int(np.argmax(per_joint))
    fast = np.abs(rate) > reversal
    reverses = (rate[1:] * rate[:-1] < 0.0) & fast[1:] & fast[:-1]
    return {"command_acceleration_rms_rad_s2": float(per_joint[j]), "command_acceleration_rms_joint_index": j,
            "command_period_s": period, "command_reversal_share": float(np.mean(reverses.any(axis=1)))}


def following_end(s: Series, still: float = 1e-4, after: float = 1.0) -> float:
    """Sim time from which the solver's arc length ``y2`` no longer grew (within ``still`` metres) when that
    is at least ``after`` seconds before its last sample: the clean stop at the end of the
    contour. ``inf`` for a run that ended while following. Only the end of the evaluation comes from the
    solver's own output; the speed itself is measured along the true contour."""
    if "y2" not in s.labels or len(s.outputs) < 2:
        return np.inf
    i2 = s.labels.index("y2")
    arc = np.array([o[i2] for o in s.outputs])
    t_out = s.sim_time(s.out_t)
    if arc[-1] < arc.max() - still:
        return np.inf  # it went back along the contour: no clean stop at its end
    k = int(np.argmax(arc >= arc[-1] - still))
    return float(t_out[k]) if t_out[-1] - t_out[k] >= after else np.inf


def _contact_curvature_metrics(s: Series, curve: Polyline, t: np.ndarray, arc: np.ndarray, t_from: float,
                               min_confidence: float = 0.3) -> dict[str, Any]:
    """The curvature estimated at the contact point (camera 2's, which the solver feeds forward when its
    confidence reaches the solver's default ``vision_min_confidence``) against the true contour's at the
    true contact point of the same instant. ``curvature_rms_error_pct`` differentiates the estimated
    contour's shape instead, where every millimetre the contour estimate moves shows."""
    samples = _contact_curvature(s, curve, t, arc, t_from, min_confidence)
    if samples is None or len(samples[0]) < 10:
        return {}
    _, k, k_ref = samples
    return {"contact_curvature_rms_error_pct": 100 * rms(k - k_ref) / max(rms(k_ref), 1e-9),
            "contact_curvature_samples": len(k)}


def _contact_curvature(s: Series, curve: Polyline, t: np.ndarray, arc: np.ndarray, t_from: float = -np.inf,
                       min_confidence: float = 0.3) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(true arc length, estimated curvature, true curvature) of each confident camera 2 estimate from
    ``t_from`` on; ``arc`` is the true contact point's arc length at the times ``t``."""
    if not s.tangent_t or not len(t):
        return None
    tt, k, c = (np.asarray(v, dtype=float) for v in (s.tangent_t, s.tangent_curvature, s.tangent_confidence))
    use = (tt >= t_from) & (c >= min_confidence) & np.isfinite(k)
    i = np.clip(np.searchsorted(t, tt[use]), 0, len(t) - 1)
    s_true, k_true = path_curvature(curve.points)
    return arc[i], k[use], np.interp(arc[i], s_true, np.nan_to_num(k_true), period=curve.length)


def _arc_at(s: Series, t_eval: float) -> float:
    """The solver's arc length y2 (the contour it has traversed) at sim time ``t_eval``."""
    if not s.outputs or "y2" not in s.labels:
        return 0.0
    y2 = np.asarray(s.outputs)[:, s.labels.index("y2")]
    return float(np.interp(t_eval, s.sim_time(s.out_t), y2))


def probe_axes(s: Series) -> np.ndarray:
    """The probe's axis (the ``probe`` frame's z, into the plate) in the true workpiece frame, per sample."""
    return -np.asarray(s.R_wp_o2a)[:, :, 2]  # o2a = probe rotated by pi about y


def true_penetration(curve: Polyline, tip: np.ndarray, radius: float, axis: np.ndarray | None = None,
                     thickness: float = np.inf) -> np.ndarray:
    """Penetration ``R - d`` of the probe into the true contour (0 when clear of it or above the plane).

    ``tip``: probe tip positions in the true workpiece frame; ``d`` is the signed
    distance from the probe axis to the contour (negative inside the plate).
    With ``axis`` (the ``probe`` frames' z in the workpiece frame, pointing into
    the plate), ``d`` is taken where the cell's contact model takes it:
    on the axis at the middle of the immersed length (plate ``thickness``), so a
    tilted probe's force is the one the workpiece really exerts, not the tip's.
    """
    from matplotlib.path import Path as MplPath

    at = tip
    if axis is not None:
        z_c = 0.5 * np.maximum(tip[:, 2], -thickness)
        down = axis[:, 2] < -0.1  # otherwise the probe lies in the plane: keep the tip
        step = np.where(down, (z_c - tip[:, 2]) / np.where(down, axis[:, 2], 1.0), 0.0)
        at = tip + axis * step[:, None]
    _, dist, _ = curve.closest(at[:, :2])
    signed = np.where(MplPath(curve.points).contains_points(at[:, :2]), -dist, dist)
    return np.where(tip[:, 2] < 0, np.maximum(0.0, radius - signed), 0.0)


# camera 1's figure apart from the closest person's changes: from this long after the last one
CAMERA_SETTLED_S = 3.0
# slew rates of the ideal camera (metrics.slewed_axis_offsets) whose head offset the report gives beside camera 1's
CAMERA_IDEAL_SLEW = (0.5, 1.0, 2.0, 5.0)


def _people_metrics(s: Series, t: np.ndarray, t_from: float = -np.inf) -> dict[str, Any]:
    """The minimum horizontal distance from robot 1's flange to anyone over the whole run, and from ``t_from``
    on camera 1's offset from the closest person's head: all of it, the part at least ``CAMERA_SETTLED_S``
    after the closest person changed, and what an ideal camera at camera 1's place, turning at the
    ``CAMERA_IDEAL_SLEW`` rates, would get (the scenario's own cost: each change of the closest person)."""
    if not s.people:
        return {}
    flange = np.asarray(s.flange_xy)
    min_d = np.inf
    rows = []  # time, which head (index among how many), its offset in camera 1, camera 1's position, the head
    for tp, heads in zip(s.people_t, s.people, strict=True):
        if heads.size == 0:
            continue
        i = min(int(np.searchsorted(t, tp)), len(t) - 1)
        d = np.linalg.norm(heads[:, :2] - flange[i], axis=1)
        min_d = min(min_d, float(d.min()))
        k = int(np.argmin(d))
        p_cam = np.linalg.solve(s.T_cam1[i], np.append(heads[k], 1.0))[:3]
        rows.append((tp, (k, len(heads)), np.hypot(p_cam[0], p_cam[1]), s.T_cam1[i][:3, 3], heads[k]))
    m: dict[str, Any] = {"min_person_distance_m": min_d}
    tc = np.array([r[0] for r in rows])
    since = time_since_change(tc, [r[1] for r in rows])  # over the whole run: changes before t_from count
    ev = tc >= t_from
    if not ev.any():
        return m
    rows = [r for r, e in zip(rows, ev, strict=True) if e]
    tc, settled = tc[ev], since[ev] >= CAMERA_SETTLED_S
    offset = np.array([r[2] for r in rows])
    eye, head = np.array([r[3] for r in rows]), np.array([r[4] for r in rows])
    m["camera1_head_offset_rms_m"] = rms(offset)
    m["camera1_head_offset_settled_rms_m"] = rms(offset[settled])
    m["camera1_settled_share"] = float(settled.mean())
    m["camera_ideal_head_offset_rms_m"] = {f"{w:g}_rad_s": rms(slewed_axis_offsets(tc, eye, head, w))
                                           for w in CAMERA_IDEAL_SLEW}
    return m


#: the fewest points of the estimate the contour's figures are taken over (and at least a curvature window)
CONTOUR_MIN_POINTS = 4


def _contour_metrics(s: Series, curve: Polyline, from_arc: float = 0.0) -> dict[str, Any]:
    """Contour shape and curvature over the estimate from arc length ``from_arc`` on: like every other
    figure, from 5 s after first contact (the first millimetres are laid while the probe settles)."""
    if s.contour_est is None:
        return {}
    keep = arc_length(s.contour_est) >= from_arc
    est = s.contour_est[keep]
    if len(est) < CONTOUR_MIN_POINTS or arc_length(est)[-1] < CURVATURE_WINDOW:
        return {}
    R, tr, ang = rigid_align_2d(est, curve)
    aligned = est @ R.T + tr
    arc, dist, _ = curve.closest(aligned)
    s_true, k_true = path_curvature(curve.points)
    out = {
        "contour_max_error_mm": 1e3 * float(dist.max()),
        "contour_rms_error_mm": 1e3 * rms(dist),
        "contour_offset": {"x_mm": 1e3 * float(tr[0]), "y_mm": 1e3 * float(tr[1]), "angle_deg": float(np.degrees(ang))},
    }
    if s.contour_heading is not None:
        # the estimate's own tangent (rotated like its points) differentiated once: the curvature of its shape
        # without the sideways steps its points take when the contour error (y_u) is folded in
        _, k_est = heading_curvature(aligned, s.contour_heading[keep] + ang)
        k_ref = np.interp(arc, s_true, np.nan_to_num(k_true), period=curve.length)
        ok = np.isfinite(k_est)
        if ok.any():
            out["tangent_curvature_rms_error_pct"] = 100 * rms(k_est[ok] - k_ref[ok]) / max(rms(k_ref[ok]), 1e-9)
    s_est, k_est = path_curvature(aligned)
    s_aligned = arc_length(aligned)
    arc_mid, _, _ = curve.closest(np.column_stack([np.interp(s_est, s_aligned, aligned[:, 0]),
                                                   np.interp(s_est, s_aligned, aligned[:, 1])]))
    k_ref = np.interp(arc_mid, s_true, np.nan_to_num(k_true), period=curve.length)
    ok = np.isfinite(k_est)
    if ok.any():
        out["curvature_rms_error_pct"] = 100 * rms(k_est[ok] - k_ref[ok]) / max(rms(k_ref[ok]), 1e-9)
    return out


def write_report(bag: Path, out: Path, experiment: str, stiffness: float = DEFAULT_STIFFNESS) -> dict[str, Any]:
    """Read the bag, write ``metrics.json`` and the PNG figures into ``out`` (made if missing)."""
    import matplotlib

    matplotlib.use("Agg")  # plots must not need a screen
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    s = gather(bag)
    radius = float(load_cell_config()["probe"]["radius"])
    thickness = _workpiece_thickness()
    metrics = evaluate(s, stiffness, radius, thickness=thickness)
    metrics["experiment"] = experiment
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2))
    if s.contour_true is not None and s.contour_est is not None:
        np.savez(out / "contour.npz", true=s.contour_true, estimate=s.contour_est)
    _plot_contours(plt, out)
    if s.contour_true is not None and s.contour_est is not None and len(s.contour_est) >= 10:
        curve = Polyline(s.contour_true)
        R, tr, ang = rigid_align_2d(s.contour_est, curve)
        aligned = s.contour_est @ R.T + tr
        se, ke = path_curvature(aligned)
        st, kt = path_curvature(curve.points)
        fig, ax = plt.subplots(figsize=(8, 4))
        ax.plot(st, kt, "k-", label="true")
        ax.plot(se, ke, "r-", lw=0.8, label="estimated contour's points")
        if s.contour_heading is not None:
            sh, kh = heading_curvature(aligned, s.contour_heading + ang)
            ax.plot(sh, kh, "g-", label="estimated contour's tangent")
        if s.t:
            contact = _contact_curvature(s, curve, np.asarray(s.t), curve.closest(np.asarray(s.tip_wp)[:, :2])[0])
            if contact is not None and len(contact[0]):
                ax.plot(contact[0], contact[1], "b.", ms=1.5, label="estimated at the contact point (camera 2)")
        ax.set(xlabel="arc length s [m]", ylabel="curvature [1/m]", title=f"Fig. 6b: curvature ({experiment})")
        ax.legend()
        fig.savefig(out / "fig6b_curvature.png", dpi=120, bbox_inches="tight")
        plt.close(fig)
    if s.people:
        fig, ax = plt.subplots(figsize=(7, 6))
        for heads in s.people[::5]:
            ax.plot(heads[:, 0], heads[:, 1], "k.", ms=1)
        for est in s.est_people[::2]:
            ax.plot(est[:, 0], est[:, 1], "r.", ms=1)
        ax.plot([], [], "k.", label="ground truth")
        ax.plot([], [], "r.", label="tracker estimate")
        ax.set(xlabel="x [m]", ylabel="y [m]", title="Fig. 7: people positions", aspect="equal")
        ax.legend()
        fig.savefig(out / "fig7_people.png", dpi=120, bbox_inches="tight")
        plt.close(fig)
    if s.outputs and s.desired:
        _plot_outputs(plt, s, out)
    if s.t:
        t = np.asarray(s.t)
        tip = np.asarray(s.tip_wp)
        curve = Polyline(s.contour_true) if s.contour_true is not None else None
        if curve is not None:
            force = stiffness * true_penetration(curve, tip, radius, probe_axes(s), thickness)
            fig, ax = plt.subplots(figsize=(8, 3))
            ax.plot(t - t[0], force)
            ax.axhline(30.0, color="k", ls="--", lw=0.8)
            ax.set(xlabel="t [s]", ylabel="contact force [N]", title="Contact force (true geometry)")
            fig.savefig(out / "contact_force.png", dpi=120, bbox_inches="tight")
            plt.close(fig)
    return metrics


def _workpiece_thickness() -> float:
    """The plate's thickness from ``config/workpiece.yaml`` (inf when not given: only shallow contacts then)."""
    try:
        doc = yaml.safe_load((find_config_dir() / "workpiece.yaml").read_text(encoding="utf-8")) or {}
        return float(doc.get("thickness", np.inf))
    except (OSError, yaml.YAMLError, TypeError, ValueError, AttributeError):
        return np.inf


def _plot_contours(plt: Any, out: Path) -> None:
    """Fig. 6a from every experiment folder beside ``out`` that has a contour."""
    runs = {p.parent.name: np.load(p) for p in sorted(out.parent.glob("*/contour.npz"))}
    if not runs:
        return
    fig, ax = plt.subplots(figsize=(6, 6))
    first = next(iter(runs.values()))
    ax.plot(first["true"][:, 0], first["true"][:, 1], "k-", lw=2, label="true contour")
    for name, run in runs.items():
        ax.plot(run["estimate"][:, 0], run["estimate"][:, 1], lw=1, label=f"estimated ({name})")
    ax.set(xlabel="x [m]", ylabel="y [m]", title="Fig. 6a: estimated contour (workpiece frame)", aspect="equal")
    ax.legend()
    fig.savefig(out / "fig6a_contour.png", dpi=120, bbox_inches="tight")
    plt.close(fig)


def _plot_outputs(plt: Any, s: Series, out: Path) -> None:
    y = np.asarray(s.outputs)
    yd = np.asarray(s.desired)
    t_out, t_des = s.sim_time(s.out_t), s.sim_time(s.des_t)
    t0 = t_out[0]
    names = s.labels or [f"y{i + 1}" for i in range(y.shape[1])]
    idx = list(range(1, min(10, y.shape[1])))  # y2..y10
    fig, axes = plt.subplots(len(idx), 1, figsize=(8, 1.6 * len(idx)), sharex=True)
    for ax, i in zip(np.atleast_1d(axes), idx, strict=True):
        ax.plot(t_out - t0, y[:, i], label="output")
        ax.plot(t_des - t0, yd[:, i], "--", label="desired")
        ax.set_ylabel(names[i] if i < len(names) else f"y{i + 1}")
    np.atleast_1d(axes)[-1].set_xlabel("sim time t [s]")
    np.atleast_1d(axes)[0].legend(loc="upper right")
    fig.suptitle("Fig. 8: outputs y2..y10 against desired")
    fig.savefig(out / "fig8_outputs.png", dpi=120, bbox_inches="tight")
    plt.close(fig)
