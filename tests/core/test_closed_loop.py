"""Closed-loop kinematic simulation of the paper's task in pure Python.

The "true" cell (``benchmarks/closed_loop.py``'s :class:`TrueCell`) is the cell
URDF with calibration errors (robot 2's base, the workpiece plane: the latter is
loop d's uncertainty). The true contour is a circle in the true workpiece plane,
unknown to the controller apart from its curvature estimate. Synthetic sensors
read the true geometry: contact force (stiffness K, with friction), the tangent
angle as camera 2 would give it, the laser distance to the true front plane, and
a person's position as the tracker would give it. The controller's joint
velocities are integrated, or (the tracker's fallback) the benchmark's loop with
the drives runs. Everything is judged on the TRUE geometry, not on the
controller's estimates.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from itasc_core.description import cell
from itasc_core.model.robots import RobotScene
from itasc_core.tasks import contour_following as cf

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import closed_loop  # noqa: E402 - the benchmark's own module: the true cell and the loop with the drives
from closed_loop import CIRCLE_R, TrueCell  # noqa: E402


def _run(true: TrueCell, duration: float, dt: float = 0.01, weights=None, drift: bool = True):
    task = cf.build()
    if not drift:  # a perfectly calibrated cell: the plane stays put in the flange frame as robot 1 turns
        task.params["ekf"] = {**task.params["ekf"], "rotation_drift": [0.0] * task.nu}
    if weights:
        for k, v in weights.items():
            task.set_weight(k, v)
    ctl = cf.make_controller(task)
    ctl.task.contour.set_curvature(1.0 / CIRCLE_R)
    model = RobotScene.from_cell()  # the controller's nominal model, for the sensors' own conversions
    q = cell.nominal_posture()
    log = []
    t = 0.0
    while t < duration:
        g, readings, person = true.sensors(q, t, model)
        res = ctl.step(t, q, readings, [person])
        assert not res.fault, res.fault
        assert np.isfinite(res.qdot).all()
        log.append({"t": t, "phase": res.phase, "g": g, "y": res.outputs.copy(), "chi_u": res.chi_u.copy(),
                    "dist": true.person_distance(q, t), "head": true.head_in_camera(q, t)[:3],
                    "qdot": res.qdot.copy(), "q": q.copy()})
        q = q + dt * res.qdot
        t += dt
    return ctl, log


def _walk_in(t: float):
    start, stop = np.array([2.2, -2.5]), np.array([1.1, -0.45])
    T = 8.0
    return start + min(t / T, 1.0) * (stop - start), ((stop - start) / T if t < T else np.zeros(2))


@pytest.fixture(scope="module")
def experiment1():
    """Front-plane errors (loop d's uncertainty), a person walking towards robot 1 and stopping inside 0.7 m."""

    person = _walk_in
    true = TrueCell(plane_error=(0.0, 0.0, 0.002, 0.01, -0.008, 0.0), robot2_error=(0.0,) * 6, person=person)
    return true, *_run(true, duration=20.0, drift=False)



def test_approach_makes_contact_then_follows_the_unknown_contour(experiment1):
    true, ctl, log = experiment1
    phases = [e["phase"] for e in log]
    assert phases[0] == cf.APPROACH and phases[-1] == cf.CONTOUR
    late = [e for e in log if e["t"] > 14.0]
    pen = np.array([e["g"]["penetration"] for e in late])
    # force 30 N = 0.006 m penetration at K = 5000 N/m, judged on the true contour
    assert abs(pen.mean() - 0.006) < 5e-4 and pen.std() < 5e-4
    theta = np.array([e["g"]["theta"] for e in late])
    assert np.abs(theta).max() < 0.03
    depth = np.array([e["g"]["depth"] for e in late])
    assert np.abs(depth - 0.01).max() < 1e-3   # the laser estimated the plane's height error
    tilt = np.array([e["g"]["tilt"] for e in late])
    assert tilt.max() < 0.01                   # probe axis perpendicular to the true front plane
    # speed along the true contour (angle on the circle; counter-clockwise)
    ang = np.unwrap([e["g"]["angle"] for e in late])
    speed = (ang[-1] - ang[0]) * CIRCLE_R / (late[-1]["t"] - late[0]["t"])
    assert speed == pytest.approx(0.01, rel=0.1)


def test_minimum_distance_never_violated_and_camera_keeps_the_person_centred(experiment1):
    true, ctl, log = experiment1
    dist = np.array([e["dist"] for e in log])
    assert dist.min() >= 0.7 - 0.01
    assert dist[-1] < 0.75  # the person came inside the limit: the inequality had to act
    late = [e for e in log if e["t"] > 12.0]
    head = np.array([e["head"] for e in late])
    # the head on the optical axis: image offset x/z, y/z small
    assert np.abs(head[:, 0] / head[:, 2]).max() < 0.02
    assert np.abs(head[:, 1] / head[:, 2]).max() < 0.02


def test_estimator_finds_the_plane_errors(experiment1):
    true, ctl, log = experiment1
    chi_u = log[-1]["chi_u"]
    i = {n: k for k, n in enumerate(cf.UNCERTAINTY)}
    # true workpiece = nominal * error: dz along its normal is h_u
    assert chi_u[i["h_u"]] == pytest.approx(0.002, abs=5e-4)
    # the tilts are seen only through the spot's motion along the contour: a looser bound
    assert chi_u[i["alpha_u"]] == pytest.approx(0.01, abs=3e-3)
    assert chi_u[i["beta_u"]] == pytest.approx(-0.008, abs=3e-3)
    assert np.hypot(*(chi_u[[i["x_p"], i["y_p"]]] - true.person(log[-1]["t"])[0])) < 0.05


def test_experiment2_weights_zero_switch_off_loops_b_and_c():
    true = TrueCell(plane_error=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0), robot2_error=(0.0,) * 6,
                    person=lambda t: (np.array([1.1, -0.45]), np.zeros(2)))
    ctl, log = _run(true, duration=6.0, weights={"y7": 0.0, "y8": 0.0, "y9": 0.0, "y10": 0.0})
    dist = np.array([e["dist"] for e in log])
    # the person stands 0.5 m away: with loop b off, nothing pushes robot 1 away
    assert dist.min() < 0.6
    assert abs(dist[-1] - dist[0]) < 0.05


@pytest.mark.slow
def test_poorly_calibrated_robot2_base_is_compensated_by_the_sensors():
    """The relative pose of the robots is off by millimetres and 4 mrad (not modelled, as in the paper)."""
    true = TrueCell(plane_error=(0.0, 0.0, 0.002, 0.01, -0.008, 0.0),
                    robot2_error=(0.002, -0.002, 0.001, 0.0, 0.0, 0.004), person=_walk_in)
    ctl, log = _run(true, duration=16.0)
    late = [e for e in log if e["t"] > 10.0]
    pen = np.array([e["g"]["penetration"] for e in late])
    assert abs(pen.mean() - 0.006) < 5e-4
    assert np.abs([e["g"]["theta"] for e in late]).max() < 0.03
    assert np.abs(np.array([e["g"]["depth"] for e in late]) - 0.01).max() < 2e-3
    assert max(e["g"]["tilt"] for e in late) < 0.05
    assert min(e["dist"] for e in log) >= 0.7 - 0.01


def test_estimated_contour_lies_on_the_true_contour(experiment1):
    """Fig. 6a: the contact points accumulated by loop a's contour model, in the workpiece frame."""
    true, ctl, log = experiment1
    path = np.array(ctl.task.contour.path)
    after_contact = path[path[:, 0] > 0.01]
    assert after_contact[-1, 0] > 0.1  # more than 10 cm of contour travelled
    r = np.hypot(after_contact[:, 1] - true.centre[0], after_contact[:, 2] - true.centre[1])
    assert np.abs(r - CIRCLE_R).max() < 5e-4
    # each point carries the estimated tangent: the circle's there (the direction the contour goes on)
    radial = np.arctan2(after_contact[:, 2] - true.centre[1], after_contact[:, 1] - true.centre[0])
    seg = np.diff(after_contact[:, 1:3], axis=0)
    rel = after_contact[:-1, 1:3] - true.centre
    sense = np.sign(np.median(rel[:, 0] * seg[:, 1] - rel[:, 1] * seg[:, 0]))  # counter-clockwise: +1
    off = np.angle(np.exp(1j * (after_contact[:, 3] - radial - sense * np.pi / 2)))
    assert np.abs(off).max() < 0.03


def test_the_published_contour_takes_its_fine_shape_from_the_tangent():
    """``fused_path``: points 1 mm apart on a 0.1 m circle that step sideways by 0.1 mm at random (as folding
    the contour error in moves them) and drift 1 mm over 0.3 m of arc, with the circle's tangent, 2 mrad off
    at random. Fused over 2 cm the points' curvature is the circle's within a few percent where the raw
    points' is tens of percent off, the drift stays and the points stay on their circle."""
    from itasc_core.analysis.metrics import path_curvature
    from itasc_core.tasks.contour_following.model import fused_path

    rng = np.random.default_rng(3)
    radius, s = 0.1, np.arange(0.0, 0.5, 0.001)
    phi = s / radius
    drift = 1e-3 * np.sin(2 * np.pi * s / 0.3)
    r = radius + drift + 1e-4 * rng.standard_normal(len(s))
    xy = np.column_stack([r * np.cos(phi), r * np.sin(phi)])
    heading = phi + np.pi / 2 + 2e-3 * rng.standard_normal(len(s))
    np.testing.assert_array_equal(fused_path(xy, heading, 0.0), xy)

    def curvature_error(points):
        _, k = path_curvature(points)
        k = k[np.isfinite(k)][20:-20]  # the windows that lie on the path
        return np.sqrt(np.mean((k - 1 / radius) ** 2)) * radius

    fused = fused_path(xy, heading, 0.02)
    assert curvature_error(xy) > 0.2 and curvature_error(fused) < 0.05
    inner = slice(60, -60)  # away from the path's ends, where the average is one-sided
    np.testing.assert_allclose(np.hypot(*fused[inner].T) - radius, drift[inner], atol=2e-4)


@pytest.mark.parametrize("smoothing", [0.05, 0.01, 0.0])
def test_the_published_contour_is_computed_again_only_where_new_points_reach(smoothing):
    """``published_path`` as the path grows (1 to 7 points between calls, as at 1 Hz): every call equals
    ``fused_path`` of the whole path taken every ``published_spacing`` and at its end, and the points
    further back than the average's reach are the last call's own tuples."""
    from itasc_core.tasks.contour_following.model import ContourModel, fused_path

    rng = np.random.default_rng(5)
    model = ContourModel(radius=0.005, smoothing=smoothing)
    h, x, y, last = 0.0, 0.0, 0.0, []
    every = round(model.published_spacing / model.path_spacing)
    for n in range(1, 1301):
        h += 0.001 / 0.15
        x += 0.001 * np.cos(h) + 1e-4 * rng.standard_normal()
        y += 0.001 * np.sin(h) + 1e-4 * rng.standard_normal()
        model.path.append((n * 0.001, x, y, h))
        if n % int(rng.integers(1, 8)) and n != 1300:
            continue
        got = model.published_path()
        path = np.array(model.path)
        want = fused_path(path[:, 1:3], path[:, 3], smoothing, model.path_spacing)
        index = [*range(0, n, every), *([n - 1] if (n - 1) % every else [])]
        np.testing.assert_allclose(np.array(got)[:, :2], want[index], rtol=0, atol=1e-12)
        np.testing.assert_array_equal(np.array(got)[:, 2], path[index, 3])
        reach = len(last) - int(np.ceil(4 * smoothing / model.path_spacing) / every) - 2
        if n > 2 * 4 * smoothing / model.path_spacing + 20 and reach > 0:
            assert all(a is b for a, b in zip(got[:reach], last[:reach], strict=True))
        last = got
    model.path.clear()  # a new contour: computed afresh
    model.path.append((0.0, 1.0, 2.0, 0.5))
    assert model.published_path() == [(1.0, 2.0, 0.5)]


def test_reported_arc_length_and_contour_in_the_workpiece_frame(experiment1):
    true, ctl, log = experiment1
    task = ctl.task
    y2 = [e["y"][task.output_index["y2"]] for e in log]
    assert y2[-1] == pytest.approx(task.contour.s_total) and y2[-1] > 0.1
    assert np.all(np.diff(y2) >= -1e-6)  # nanometre jitter of the closure during the approach
    pts = task.contour.estimated_contour(log[-1]["chi_u"])
    assert pts.shape == (len(task.contour.path), 3)
    # the plane estimate moves the points out of z = 0 of the modelled frame by about h_u (2 mm)
    assert np.abs(pts[:, 2]).max() < 0.01 and np.abs(pts[:, 2]).mean() > 5e-4


def run_outage(person_xy, silent=(4.0, 12.0), duration: float = 15.0, period: float = 0.004,
               **params) -> dict[str, np.ndarray]:
    """``benchmarks/closed_loop.py``'s loop (the task's runtime with its supervision, fallback and camera
    priority; the node's drives' limits; the drives following at their acceleration limits) with one person
    standing at ``person_xy`` [m], the tracker's estimate every period but silent from ``silent[0]`` to
    ``silent[1]`` [s]; ``params`` override the runtime's parameters, e.g. ``fallback_speed``."""
    return closed_loop.run(closed_loop.standing(*person_xy), duration=duration, silent=silent, period=period,
                           tracker_period=period, **params)


@pytest.mark.slow
@pytest.mark.parametrize("person_xy", [(1.5, -0.8), (0.4, -0.9)])
def test_the_tracker_fallback_grows_no_faster_than_robot_2_keeps_the_contact(person_xy):
    """The cases ``fallback_speed``'s and ``max_inflation``'s defaults are chosen on (docs/readings.md): a
    person standing to the right or the left in front of robot 1, the tracker silent for 14 s. Robot 1 retreats
    from where the person was last seen until the growth is capped, and with the tracker back its camera
    pointing resumes below the contact. The true force stays within 3 N of 30 N while the fallback is in force
    (what the defaults are chosen by) and within 5 N while camera pointing returns afterwards."""
    log = run_outage(person_xy, silent=(4.0, 18.0), duration=20.0)
    lost = np.flatnonzero(log["lost"])
    assert lost.size and log["t"][lost[0]] == pytest.approx(5.0, abs=0.01) and log["t"][lost[-1]] < 18.0
    error = np.abs(log["force"] - 30.0)
    assert error[(log["t"] >= 3.0) & (log["t"] < 18.0)].max() <= 3.0
    assert error[log["t"] >= 18.0].max() <= 5.0
    assert log["distance"][-1] - log["distance"][lost[0]] > 0.1  # the fallback's growth made robot 1 retreat


@pytest.mark.slow
def test_a_walker_coming_up_fast_neither_breaks_the_contact_nor_comes_too_close():
    """``benchmarks/closed_loop.py``'s ``walk_up``: a person walks up to 0.55 m of robot 1's flange at 1.5 m/s
    from 3 m away and back, again and again, as the held-out cells draw them. Each time the minimum distance's
    bound rises faster than the drives' box lets robot 1 follow, and the box cannot hold the top level. With
    the probe on the contour that step keeps the contact's rows first (``DriveLimits.keep_equalities``): the
    contact is never lost (the true force stays above the task's contact threshold) and the flange stays at
    least 0.68 m from the person. One least squares over the whole top level traded the contact's rows for
    more retreat here, and the true force reached 770 N."""
    log = closed_loop.run(closed_loop.CASES["walk_up"], duration=9.0)
    after = log["t"] >= closed_loop.SETTLED
    contact = float(cf.build().params["approach"]["contact_force"])
    assert log["force"][after].min() > contact
    assert log["distance"].min() >= 0.68


@pytest.mark.slow
def test_robot_1_does_not_ratchet_away_from_a_walker_who_comes_back_to_where_he_stood():
    """``benchmarks/closed_loop.py``'s ``walk_up_and_stay``: a person walks up at 1.1 m/s to 0.47 m of robot 1's
    flange, stands there 5.6 s, walks away and comes back to the same place (tuning seed 201's walker). Robot
    1 retreats from him, and nothing but the posture rows brings it back: each walk-up that starts the
    retreat early takes it further from its place, until robot 2 can no longer follow the contour. When he
    stands there the second time, robot 1 keeps within 0.3 m of the 0.7 m bound, never comes nearer than
    0.68 m, and the contact is never lost."""
    log = closed_loop.run(closed_loop.CASES["walk_up_and_stay"], duration=23.0)
    t, distance = log["t"], log["distance"]
    second_stand = (t >= 17.3) & (t < 22.8)
    assert distance[second_stand].min() <= 1.0
    after = t >= closed_loop.SETTLED
    assert distance[after].min() >= 0.68
    assert log["force"][after].min() > float(cf.build().params["approach"]["contact_force"])


@pytest.mark.slow
def test_a_lost_contact_comes_back_at_the_return_speed_without_a_force_overshoot():
    """A push (robot 2's joints, uncommanded, 0.08 m/s for 1 s) takes the probe about 70 mm off the contour and
    the contact is lost. The guarded approach back closes the model's gap at up to ``approach.return_speed``
    and only its last ``return_margin`` at ``approach.speed``: the contact is back within 5 s of the loss
    (4.2 s; the 5 mm/s approach alone took 13.8 s), and the true force does not overshoot the desired 30 N by more
    than 10 % when it arrives."""
    log = closed_loop.run(closed_loop.standing(0.9, -2.5), duration=14.0, push=(6.0, 7.0, 0.08))
    t, contact = log["t"], log["contact"]
    lost = t[(t > 6.0) & ~contact]
    assert len(lost), "the push did not take the probe off the contour"
    back = t[(t > lost[0]) & contact]
    assert len(back) and back[0] - lost[0] < 5.0
    desired = float(cf.build().params["force"])
    assert log["force"][t >= back[0]].max() < 1.1 * desired


@pytest.mark.slow
def test_the_friction_angle_is_estimated_so_theta_is_not_turned_by_it():
    """The true cell's friction (``closed_loop.MU``, 0.05) is not the model's 0.02: with the model's
    coefficient theta is 0.5 deg off while sliding. The runtime estimates the angle from z2 against camera 2's
    z3, and once that has settled theta is within 0.1 deg RMS."""
    assert closed_loop.MU != float(cf.build().params["friction"])
    log = closed_loop.run(closed_loop.CASES["front"], duration=20.0)
    late = (log["t"] >= 10.0) & np.isfinite(log["theta"])
    assert late.sum() > 1000
    assert np.degrees(np.sqrt(np.mean(log["theta"][late] ** 2))) <= 0.1
