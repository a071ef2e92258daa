"""Evaluation maths on curves with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from itasc_core.analysis.metrics import (
    Polyline,
    heading_curvature,
    path_curvature,
    rigid_align_2d,
    slewed_axis_offsets,
    time_since_change,
    unwrap_arc,
    window_speeds,
)


def _ellipse(n: int = 2000, a: float = 0.3, b: float = 0.2) -> np.ndarray:
    th = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.column_stack([a * np.cos(th), b * np.sin(th)])


def test_closest_point_on_a_circle() -> None:
    th = np.linspace(0, 2 * np.pi, 3000, endpoint=False)
    circle = Polyline(0.25 * np.column_stack([np.cos(th), np.sin(th)]))
    q = np.array([[0.3, 0.0], [0.0, 0.2], [-0.26, 0.0]])
    s, d, t = circle.closest(q)
    np.testing.assert_allclose(d, [0.05, 0.05, 0.01], atol=1e-6)
    np.testing.assert_allclose(s, [0.0, 0.25 * np.pi / 2, 0.25 * np.pi], atol=1e-4)
    np.testing.assert_allclose(np.abs(t[1]), [1.0, 0.0], atol=2e-3)
    assert circle.length == pytest.approx(2 * np.pi * 0.25, rel=1e-5)


def test_curvature_of_a_circle() -> None:
    th = np.linspace(0, 2 * np.pi, 1500)
    s, k = path_curvature(0.1 * np.column_stack([np.cos(th), np.sin(th)]), window=0.02)
    assert np.nanmedian(k) == pytest.approx(10.0, rel=1e-3)


def test_curvature_of_a_circle_from_its_headings() -> None:
    th = np.linspace(0, 2 * np.pi, 1500)
    s, k = heading_curvature(0.1 * np.column_stack([np.cos(th), np.sin(th)]), th + np.pi / 2, window=0.02)
    assert s[-1] == pytest.approx(0.2 * np.pi, rel=1e-5)
    assert np.nanmedian(k) == pytest.approx(10.0, rel=1e-3)


def test_tangent_curvature_of_an_estimate_whose_points_step_sideways() -> None:
    """The solver's contour estimate carries its tangent; folding in a contour error moves its points
    sideways without turning it. Steps of 0.5 mm out and back every 5 cm make the points' curvature err (the same
    window of 2 cm sees each step as a kink), the tangent's does not."""
    from itasc_core.analysis.report import Series, _contour_metrics

    curve = Polyline(_ellipse())
    th = np.linspace(0, np.pi, 1500)
    est = np.column_stack([0.3 * np.cos(th), 0.2 * np.sin(th)])
    tangent = np.column_stack([-0.3 * np.sin(th), 0.2 * np.cos(th)])
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]]) / np.linalg.norm(tangent, axis=1)[:, None]
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(est, axis=0), axis=1))])
    stepped = est + 5e-4 * (np.floor(arc / 0.05) % 2)[:, None] * normal
    s = Series(contour_est=stepped, contour_heading=np.arctan2(tangent[:, 1], tangent[:, 0]))
    m = _contour_metrics(s, curve)
    assert m["curvature_rms_error_pct"] > 10.0
    assert m["tangent_curvature_rms_error_pct"] < 1.0
    assert "tangent_curvature_rms_error_pct" not in _contour_metrics(Series(contour_est=stepped), curve)


def test_the_contour_figures_need_a_curvature_window_of_estimate_not_a_number_of_points() -> None:
    """The published estimate has a point every 5 mm: 3.5 cm of it (8 points, what a 15 s run holds from
    5 s after the contact) gets its figures, 1.5 cm does not."""
    from itasc_core.analysis.report import Series, _contour_metrics

    curve = Polyline(_ellipse())
    th = np.linspace(0.0, np.pi, 2000)
    ellipse = np.column_stack([0.3 * np.cos(th), 0.2 * np.sin(th)])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(ellipse, axis=0), axis=1))])
    every_5mm = ellipse[np.searchsorted(arc, np.arange(0.0, 0.036, 0.005))]
    m = _contour_metrics(Series(contour_est=every_5mm), curve)
    assert len(every_5mm) == 8 and m["contour_max_error_mm"] < 0.1 and "curvature_rms_error_pct" in m
    assert _contour_metrics(Series(contour_est=every_5mm[:4]), curve) == {}


def test_rigid_alignment_recovers_a_known_offset() -> None:
    curve = Polyline(_ellipse())
    ang = np.radians(2.0)
    R = np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
    est = (_ellipse(400)[:300] - [0.004, -0.003]) @ R  # a 3/4 arc, rotated and shifted
    Rf, tf, angf = rigid_align_2d(est, curve)
    _, d, _ = curve.closest(est @ Rf.T + tf)
    assert d.max() < 1e-4
    assert np.degrees(angf) == pytest.approx(2.0, abs=0.05)


def test_speed_along_an_unwrapped_arc() -> None:
    L = 1.6
    t = np.linspace(0, 20, 2001)
    s = (1.5 + 0.01 * t) % L  # crosses the start point
    speeds = window_speeds(t, unwrap_arc(s, L))
    np.testing.assert_allclose(speeds, 0.01, atol=1e-9)


def test_true_penetration_is_the_cell_contact_models_for_a_tilted_probe() -> None:
    """The evaluated contact force is the one the simulated workpiece exerts, also when the probe tilts.

    The sim's contact model takes the probe axis at the middle of its immersed length; the tip
    differs by ``depth / 2 * tan(tilt)`` (0.44 mm, 2.2 N, at 10 mm and 5 deg).
    """
    yaml = pytest.importorskip("yaml")
    from scipy.spatial.transform import Rotation

    from itasc_core.analysis.report import true_penetration
    from itasc_core.description.cell import find_config_dir

    ft = pytest.importorskip("itasc_sim_bridge.sensors.ft_sensor")
    from itasc_sim_bridge.workpiece import Contour

    cfg = yaml.safe_load((find_config_dir() / "workpiece.yaml").read_text())
    contour = Contour.from_config(cfg["contour"])
    curve = Polyline(contour.polyline(2e-4))
    rng = np.random.default_rng(3)
    tips, axes, expected = [], [], []
    for s in rng.uniform(0.0, contour.length, 40):
        foot, (nx, ny) = contour.point(s), contour.normal(s)
        T = np.eye(4)
        # probe axis into the plate, tilted by up to 6 deg; tip 10 mm deep, 5 mm into the contour
        T[:3, :3] = Rotation.from_rotvec(rng.uniform(-0.1, 0.1, 3)).as_matrix() @ np.diag([1.0, -1.0, -1.0])
        T[:3, 3] = [foot[0] + 0.005 * nx, foot[1] + 0.005 * ny, -0.01]
        c = ft.probe_contact(T, contour, float(cfg["thickness"]), 0.01, 5000.0)
        tips.append(T[:3, 3])
        axes.append(T[:3, 2])
        expected.append(0.0 if c is None else c.penetration)
    got = true_penetration(curve, np.array(tips), 0.01, np.array(axes), float(cfg["thickness"]))
    at_tip = true_penetration(curve, np.array(tips), 0.01)
    assert np.abs(got - np.array(expected)).max() < 2e-5  # the polyline's sampling
    assert np.abs(at_tip - np.array(expected)).max() > 2e-4  # the tip alone would be wrong by tenths of a mm


def test_contour_figures_start_where_the_evaluation_starts() -> None:
    """Like every other figure, the contour's shape and curvature count from 5 s after first contact:
    the estimate's first millimetres, laid while the probe settled, are left out (by the solver's arc
    length y2 at that time), and nothing after them."""
    from itasc_core.analysis.report import Series, _arc_at, _contour_metrics

    true = _ellipse()
    curve = Polyline(true)
    est = _ellipse(4000)[:1500] + [0.003, -0.002]  # half the ellipse, shifted as a whole
    est_kinked = est.copy()
    est_kinked[:20] += np.linspace(0.004, 0.0, 20)[:, None] * [1.0, 0.0]  # a settling kink in the first 8 mm
    s = Series(labels=["y1", "y2"], out_t=list(np.linspace(0.0, 20.0, 201)), clock_log=[0.0, 20.0],
               clock_sim=[100.0, 120.0])
    s.outputs = [np.array([0.01, 0.01 * max(0.0, t - 102.0)]) for t in np.linspace(100.0, 120.0, 201)]
    assert _arc_at(s, 107.0) == pytest.approx(0.05)  # contact at 102 s + 5 s
    s.contour_est = est_kinked
    whole = _contour_metrics(s, curve)
    late = _contour_metrics(s, curve, _arc_at(s, 107.0))
    s.contour_est = est
    clean = _contour_metrics(s, curve, _arc_at(s, 107.0))
    assert whole["contour_max_error_mm"] > 1.0  # the kink counted
    assert late["contour_max_error_mm"] < 0.05 and clean["contour_max_error_mm"] < 0.05
    assert late["curvature_rms_error_pct"] == pytest.approx(clean["curvature_rms_error_pct"], abs=0.1)
    assert whole["curvature_rms_error_pct"] > 10 * late["curvature_rms_error_pct"]
    assert late["contour_offset"]["x_mm"] == pytest.approx(-3.0, abs=0.05)


def test_curvature_at_the_contact_point_against_the_true_contours_there() -> None:
    """camera 2's curvature at the contact point is judged against the true contour's curvature where the
    probe truly is at that instant; estimates below the solver's confidence threshold and those before
    the evaluation starts are left out."""
    from itasc_core.analysis.report import Series, _contact_curvature_metrics

    curve = Polyline(_ellipse())
    t = np.linspace(100.0, 110.0, 1001)
    arc = np.linspace(0.1, 0.6, 1001)  # where the probe truly is
    s_true, k_true = path_curvature(curve.points)
    s = Series()
    for ti in t[::10]:
        k = np.interp(np.interp(ti, t, arc), s_true, np.nan_to_num(k_true))
        s.tangent_t += [ti, ti]
        s.tangent_curvature += [1.1 * k if ti >= 102.0 else 50.0, 80.0]  # 10 % off; junk before 102 s ...
        s.tangent_confidence += [0.9, 0.1]  # ... and at low confidence
    m = _contact_curvature_metrics(s, curve, t, arc, 102.0)
    assert m["contact_curvature_rms_error_pct"] == pytest.approx(10.0, abs=0.2)
    assert m["contact_curvature_samples"] == 81
    assert _contact_curvature_metrics(Series(), curve, t, arc, 102.0) == {}


def test_an_ideal_camera_turns_to_a_new_target_at_its_slew_rate() -> None:
    # the target 2 m away jumps by 90 deg at t = 1 s; a camera turning 1 rad/s needs pi/2 s to arrive
    t = np.arange(0.0, 4.0, 0.01)
    eye = np.zeros((len(t), 3))
    target = np.where((t < 1.0)[:, None], [2.0, 0.0, 0.0], [0.0, 2.0, 0.0])
    off = slewed_axis_offsets(t, eye, target, omega=1.0)
    assert np.all(off[t < 1.0] == 0.0)
    for tk in (1.2, 1.5, 2.0, 2.5):
        k = int(np.argmin(np.abs(t - tk)))
        assert off[k] == pytest.approx(2.0 * np.sin(np.pi / 2 - (t[k] - 0.99)), abs=1e-9)
    assert np.all(off[t > 1.0 + np.pi / 2 + 0.02] < 1e-9)
    # fast enough, it is on the target at the next sample; a target moving slower than it is followed
    assert slewed_axis_offsets(t, eye, target, omega=1e3).max() == pytest.approx(0.0, abs=1e-9)
    walk = np.column_stack([2.0 * np.cos(0.3 * t), 2.0 * np.sin(0.3 * t), np.zeros(len(t))])
    assert slewed_axis_offsets(t, eye, walk, omega=0.5).max() < 1e-9
    # straight behind: it turns either way round, never stuck
    t = np.arange(0.0, 5.0, 0.01)
    back = np.where((t < 1.0)[:, None], [2.0, 0.0, 0.0], [-2.0, 0.0, 0.0])
    off = slewed_axis_offsets(t, np.zeros((len(t), 3)), back, omega=1.0)
    assert off[int(np.argmin(np.abs(t - 2.5)))] > 1.9 and off[-1] < 1e-9


def test_time_since_the_closest_person_changed() -> None:
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0])
    since = time_since_change(t, np.array([1, 1, 2, 2, 2, 1]))
    assert since.tolist() == [0.0, 1.0, 0.0, 1.0, 2.0, 0.0]
    # rows: (which person, among how many): the same index among more people is another person
    rows = [(0, 2), (0, 2), (0, 3), (1, 3), (1, 3), (1, 3)]
    assert time_since_change(t, rows).tolist() == [0.0, 1.0, 0.0, 0.0, 1.0, 2.0]
    assert time_since_change(np.zeros(0), []).size == 0


def test_camera_figures_from_the_evaluation_start_and_apart_from_changes_of_the_closest_person() -> None:
    """Camera 1 looks along world x from the origin. Person A stands 2 m ahead on its axis; person B walks
    past closer from t = 104 s to 106 s, so the closest person changes twice. The camera figure counts from
    the evaluation start (102 s) on, the settled one only 3 s after a change, the ideal cameras turn to B
    and back at their rate; the minimum distance counts the whole run (B passes at 1.0 m)."""
    from itasc_core.analysis.report import Series, _people_metrics

    t = np.round(np.arange(100.0, 112.0, 0.04), 6)
    cam = np.eye(4)
    cam[:3, :3] = [[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]  # optical z along world x
    s = Series()
    s.flange_xy = [np.zeros(2)] * len(t)
    s.T_cam1 = [cam] * len(t)
    for ti in t:
        a = [2.0, 0.0, 0.0]
        b = [1.0, 1.0, 0.0] if 104.0 <= ti < 106.0 else [1.0, 3.0, 0.0]
        s.people_t.append(float(ti))
        s.people.append(np.array([a, b]) if ti >= 101.0 else np.array([[0.3, 0.0, 0.0], b]))  # junk early
    m = _people_metrics(s, t, 102.0)
    ev = t >= 102.0
    on_b = (t >= 104.0) & (t < 106.0)
    assert m["min_person_distance_m"] == pytest.approx(0.3)  # the whole run: before the evaluation too
    # B is 1 m off camera 1's axis while it is the closest, A is on it
    assert m["camera1_head_offset_rms_m"] == pytest.approx(np.sqrt(on_b.sum() / ev.sum()), rel=1e-6)
    settled = ((t >= 103.0) & (t < 104.0)) | (t >= 109.0)  # 3 s after each change (and the run's start)
    assert m["camera1_settled_share"] == pytest.approx(settled.sum() / ev.sum(), abs=1e-9)
    assert m["camera1_head_offset_settled_rms_m"] == pytest.approx(0.0, abs=1e-9)
    ideal = m["camera_ideal_head_offset_rms_m"]
    assert list(ideal) == ["0.5_rad_s", "1_rad_s", "2_rad_s", "5_rad_s"]
    assert ideal["5_rad_s"] < ideal["2_rad_s"] < ideal["1_rad_s"] < ideal["0.5_rad_s"] < m["camera1_head_offset_rms_m"]


def test_speed_counts_while_following_and_its_windows_within_5_percent() -> None:
    """The speed is a figure of following: it ends where the solver's arc length y2 stopped growing (the
    clean stop at the contour's end), and each 1 s window counts against the 5 % band, not only the mean."""
    from itasc_core.analysis.report import Series, following_end, speed_metrics

    t_out = np.linspace(100.0, 120.0, 2001)
    s = Series(labels=["y1", "y2"], out_t=list(t_out - 100.0), clock_log=[0.0, 20.0], clock_sim=[100.0, 120.0])
    s.outputs = [np.array([0.01, 0.01 * min(max(0.0, t - 102.0), 15.0)]) for t in t_out]
    assert following_end(s) == pytest.approx(117.0, abs=0.02)
    s.outputs = [np.array([0.01, 0.01 * max(0.0, t - 102.0)]) for t in t_out]
    assert following_end(s) == np.inf  # the run ended while following
    s.outputs = [np.array([0.01, 0.01 * min(max(0.0, t - 102.0), 5.0) - 0.02 * max(0.0, t - 110.0)])
                 for t in t_out]
    assert following_end(s) == np.inf  # it went back along the contour: no stop at the contour's end
    assert following_end(Series()) == np.inf

    t = np.linspace(0.0, 10.0, 1001)
    rate = np.where((t >= 4.0) & (t < 5.0), 0.009, 0.0101)  # one second 10 % slow, the rest 1 % fast
    arc = np.concatenate([[0.0], np.cumsum(rate[:-1] * np.diff(t))])
    m = speed_metrics(t, arc, 0.01)
    assert m["speed_within_5pct"]  # the mean is within the band ...
    assert m["speed_1s_within_5pct_share"] == pytest.approx(0.9)  # ... one window in ten is not
    assert m["speed_1s_min_mps"] == pytest.approx(0.009, rel=1e-3)
    assert speed_metrics(t[:1], arc[:1], 0.01) == {}


def test_command_smoothness_finds_the_joint_whose_command_alternates() -> None:
    """A command that reverses at 0.016 rad/s every 4 ms period is 4 rad/s^2 RMS; a steady ramp beside it
    is its own acceleration. Counted from the evaluation's start, over the commands' median interval (their
    receive times jitter)."""
    from itasc_core.analysis.report import Series, command_metrics

    n = 1001
    log_t = np.arange(n) * 0.004 + np.random.default_rng(3).uniform(-0.001, 0.001, n)  # jittered receive times
    k = np.arange(n)
    cmds = [np.array([0.0001 * i, 0.016 * (i % 2), 0.0]) for i in k]
    s = Series(command_t=list(log_t), commands=cmds, clock_log=[0.0, 4.0], clock_sim=[10.0, 14.0])
    m = command_metrics(s)
    assert m["command_acceleration_rms_joint_index"] == 1
    assert m["command_acceleration_rms_rad_s2"] == pytest.approx(4.0, rel=0.01)
    assert m["command_period_s"] == pytest.approx(0.004, rel=0.02)
    assert m["command_reversal_share"] == pytest.approx(1.0, abs=0.002)  # every period but the first two
    s.commands = [np.array([0.0001 * i, 0.0, 0.0]) for i in k]
    steady = command_metrics(s, t_from=12.0)
    assert steady["command_acceleration_rms_rad_s2"] == pytest.approx(0.025, rel=0.01)
    assert steady["command_reversal_share"] == 0.0
    # sensor noise on a smooth command (0.1 rad/s^2 RMS) reverses often, but slower than 0.5 rad/s^2
    noise = np.random.default_rng(4).normal(0.0, 0.0004 / np.sqrt(2.0), n)
    s.commands = [np.array([0.0001 * i + noise[i], 0.0, 0.0]) for i in k]
    assert command_metrics(s)["command_reversal_share"] < 0.01
    assert command_metrics(Series()) == {}
