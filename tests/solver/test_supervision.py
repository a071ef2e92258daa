"""Safety decisions of the solver, without ROS: the joint-state watchdog, the drives' limits, and the paper's
task's own rules (F/T, force limit, the people tracker's outage, camera pointing's priority)."""

from __future__ import annotations

import numpy as np
import pytest

from itasc_core.control.drive_limits import (
    acceleration_box,
    command_interval,
    commanded_acceleration,
    joint_velocity_bounds,
    lower_level_reach,
    share_of,
)
from itasc_core.supervision import JointStateWatchdog
from itasc_core.tasks.contour_following.safety import Supervisor, SupervisorConfig


def _sup() -> Supervisor:
    return Supervisor(SupervisorConfig(ft_timeout=0.1, force_limit=100.0, person_predict=1.0, fallback_speed=0.1,
                                       max_inflation=1.0), 0.7)


def test_stale_joint_states_zero_the_commands() -> None:
    w = JointStateWatchdog(0.004, 3.0)
    assert w.fault(0.0) == "no joint states yet"
    w.joint_state(1.000)
    assert w.fault(1.0119) is None  # within 3 periods
    w.joint_state(27.404)
    assert w.fault(27.416) is None  # exactly 3 periods old (27.416 - 27.404 > 0.012 in floats)
    w.joint_state(1.000)
    assert "joint states stale (12 ms old, limit 12 ms)" in w.fault(1.0121)


def test_joint_states_the_clock_went_back_behind_zero_the_commands_without_a_negative_age() -> None:
    w = JointStateWatchdog(0.004, 3.0)
    w.joint_state(6.616)
    assert w.fault(6.610) is None  # a clock a little behind (within the limit): the state is current
    text = w.fault(0.004)  # a restarted cell's clock, the old cell's state
    assert text is not None and "clock 6.612 s behind the last joint state" in text and "-" not in text


def test_contour_holds_without_ft_or_above_the_force_limit() -> None:
    s = _sup()
    s.ft(5.0, 30.0)
    assert not s.decide(5.0).contour_hold
    assert s.decide(5.11).contour_hold  # silent F/T
    s.ft(5.2, 150.0)
    d = s.decide(5.2)
    assert d.contour_hold and any("limit" in text for _, text in d.faults)


def test_lost_person_inflates_the_minimum_distance_then_recovers() -> None:
    """After the prediction the fallback keeps the distance then in force, from where the person was carried
    to, growing at fallback_speed from 0 (continuous), capped, never below the minimum distance."""
    s = _sup()
    s.ft(10.0, 30.0)
    s.person(10.0, np.array([1.0, -1.0]), np.array([0.0, 0.5]))  # walking up at 0.5 m/s
    assert not s.decide(10.9).person_lost  # within the prediction window
    d = s.decide(11.0 + 1e-9)
    assert d.person_lost and d.min_distance == pytest.approx(0.7)  # no jump when the prediction ends
    np.testing.assert_allclose(d.person_position, [1.0, -0.5])  # carried 1 s along its velocity
    d = s.decide(13.0)
    assert d.min_distance == pytest.approx(0.7 + 0.1 * 2.0)
    np.testing.assert_allclose(d.person_position, [1.0, -0.5])  # and kept there
    assert "fallback keeps 0.90 m" in d.faults[-1][1]
    assert s.decide(100.0).min_distance == pytest.approx(1.7)  # capped
    s.min_distance = 0.9  # the minimum distance raised while lost: never less than the normal rule keeps
    assert s.decide(11.5).min_distance == pytest.approx(0.9 + 0.05)
    s.person(100.1, np.array([1.0, -1.2]))
    d = s.decide(100.2)
    assert not d.person_lost and d.person_position is None
    s.person(200.0, np.array([2.0, -2.0]))  # no velocity: standing
    np.testing.assert_allclose(s.decide(202.0).person_position, [2.0, -2.0])


def test_joint_bounds_respect_position_and_velocity_limits() -> None:
    lower, upper, v = np.array([-1.0, -1.0, -1.0]), np.array([1.0, 1.0, 1.0]), np.array([2.0, 2.0, 2.0])
    q = np.array([0.0, 0.975, -1.01])
    lo, hi = joint_velocity_bounds(q, lower, upper, v, horizon=0.1, margin=0.02)
    np.testing.assert_allclose(lo, [-2.0, -2.0, 0.0])
    np.testing.assert_allclose(hi, [2.0, 0.05, 2.0])  # (1 - 0.02 - 0.975) / 0.1; past the lower margin: back in only
    # integrating the bound never crosses the margin
    for _ in range(100):
        q = q + 0.004 * joint_velocity_bounds(q, lower, upper, v, 0.1, 0.02)[1]
    assert np.all(q <= upper - 0.02 + 1e-12)


def test_joint_bounds_with_a_deceleration_never_fall_faster_than_the_drives_follow() -> None:
    """A joint running at its velocity limit towards its position limit, each period commanded the fastest
    its bounds and the acceleration box allow: with a deceleration of half the box's acceleration the
    bounds stay within one period's reach of the present velocity (braking at the drives' limit always
    meets them) and the joint stops inside the margin; with the horizon's bound alone, the bound falls
    faster than the drives can brake and the present velocity ends up more than a period's reach beyond it."""
    lower, upper, v = np.array([-3.0]), np.array([3.0]), np.array([2.0])
    accel, dt = np.array([2.8]), 0.004

    def approach(deceleration):
        q, qdot, beyond = np.array([0.0]), v.copy(), 0.0
        for _ in range(2000):
            lo, hi = joint_velocity_bounds(q, lower, upper, v, 0.2, 0.02, deceleration)
            beyond = max(beyond, float(qdot[0] - hi[0]))
            qdot = acceleration_box(lo, hi, qdot, accel, dt)[1]
            q = q + dt * qdot
        return beyond, float(q[0]), float(qdot[0])

    beyond, q, qdot = approach(0.5 * accel)
    reach = float(accel[0]) * dt
    assert beyond <= reach + 1e-12 and q <= upper[0] - 0.02 + 1e-9 and abs(qdot) < 1e-3
    assert approach(None)[0] > 10 * reach  # the horizon's bound alone falls faster than the drives brake


def test_acceleration_limit_blends_all_joints_by_one_fraction() -> None:
    from itasc_core.control.drive_limits import limit_acceleration

    now = np.array([0.1, -0.2, 0.0])
    cmd = np.array([0.5, -0.2, -0.1])
    out, alpha = limit_acceleration(cmd, now, np.array([10.0, 10.0, 10.0]), 0.004)  # 0.04 rad/s per step
    assert alpha == pytest.approx(0.1)
    np.testing.assert_allclose(out, now + 0.1 * (cmd - now))
    assert np.all(np.abs(out - now) <= 0.04 + 1e-12)
    same, alpha = limit_acceleration(now + 0.01, now, np.array([10.0, 10.0, 10.0]), 0.004)
    assert alpha == 1.0


def test_acceleration_box_is_one_period_of_reach_within_the_joint_bounds() -> None:
    lo, hi = np.array([-1.0, -1.0, 0.0]), np.array([1.0, 1.0, 0.0])  # joint 2 must stop (a position limit)
    now = np.array([0.5, -0.99, 0.3])
    blo, bhi = acceleration_box(lo, hi, now, np.array([10.0, 10.0, 10.0]), 0.004)  # 0.04 rad/s per period
    np.testing.assert_allclose(blo, [0.46, -1.0, 0.26])
    # joint 2 cannot stop within one period: it brakes as hard as its drive can
    np.testing.assert_allclose(bhi, [0.54, -0.95, 0.26])
    assert np.all(blo <= bhi)


def test_loops_b_and_c_wait_for_the_first_person_estimate() -> None:
    s = _sup()
    s.ft(1.0, 0.0)
    d = s.decide(1.0)
    assert d.no_person and not d.person_lost and not d.faults  # nothing to keep away from: not a fault
    s.person(1.5, np.array([2.0, -2.0]))
    assert not s.decide(1.5).no_person
    assert not s.decide(3.0).no_person  # lost later is a fallback (person_lost), not "no person"
    assert s.decide(3.0).person_lost


def test_nobody_in_view_is_no_outage_but_a_silent_tracker_is() -> None:
    s = _sup()
    s.person(1.0, np.array([2.0, -2.0]))
    s.people(1.0, 1)  # the same scan: its closest person and its people
    s.people(1.1, 0)  # the person left the view; the tracker scans on
    s.people(2.4, 0)
    d = s.decide(2.5)
    assert d.no_person and not d.person_lost and "person_lost" not in dict(d.faults)
    s.person(3.0, np.array([1.5, -1.0]))
    s.people(3.0, 1)
    assert not s.decide(3.1).no_person  # back in view
    d = s.decide(4.5)  # neither scans nor estimates since 3.0: the tracker is silent
    assert d.person_lost and not d.no_person
    s.people(4.4, 0)
    assert s.decide(4.5).no_person  # its scans again, empty: nobody, not an outage
    d = s.decide(5.9)  # and silent again: the fallback counts from its last scan, not from the estimate at 3.0
    assert d.person_lost and d.min_distance == pytest.approx(0.7 + 0.1 * (5.9 - 4.4 - 1.0))


def test_camera_pointing_resumes_below_the_contact_when_demoted_and_returns_by_its_rule() -> None:
    """The people tracker back after the fallback: camera 1 may point far off the person, so its rows start
    one level down and come back only once met in full there for the hold time."""
    from itasc_core.tasks.contour_following import CameraPriority

    c = CameraPriority(hold=1.0)
    assert c.demote() and c.demoted
    assert not c.demote()  # already down
    assert c.update(0.0, 1.0, [1.0, 0.4], True) is None  # not met one level down yet
    assert c.update(0.5, 1.0, [1.0, 1.0], True) is None
    assert c.update(1.5, 1.0, [1.0, 1.0], True) is False and not c.demoted


def test_force_direction_without_the_friction_turn() -> None:
    """The solver's z2: a contact force with Coulomb friction against the sliding gives back theta once the
    friction angle is removed."""
    import math

    from itasc_core.tasks.contour_following import FrictionAngle, force_measurements

    mu, fn = 0.05, 30.0
    for theta in (-0.3, 0.0, 0.2):
        # workpiece force on the probe in f1a: normal -y, friction -x (probe sliding along +x); o2a is f1a
        # turned by theta about z, the probe frame is o2a turned by pi about y (x flips)
        f1a = np.array([-mu * fn, -fn])
        c, s = math.cos(theta), math.sin(theta)
        o2a = np.array([c * f1a[0] + s * f1a[1], -s * f1a[0] + c * f1a[1]])
        probe = np.array([-o2a[0], o2a[1], 0.0])
        z1, z2 = force_measurements(probe)
        assert z2 == pytest.approx(theta + math.atan(mu), abs=1e-12)  # as measured
        assert z1 == pytest.approx(fn * math.hypot(1.0, mu))
        friction = FrictionAngle(mu, prior_std=0.0, drift=0.0, var_force=1e-4)
        assert friction.correct(0.0, z2, sliding=1.0) == pytest.approx(theta, abs=1e-12)
        assert friction.correct(0.0, z2, sliding=0.0) == z2  # not sliding: no known turn


def test_camera_pointing_drops_a_level_while_the_primaries_do_not_fit_and_comes_back() -> None:
    from itasc_core.tasks.contour_following import CameraPriority

    c = CameraPriority(hold=1.0)
    assert c.update(0.0, 1.0, [1.0, 1.0], True) is None and not c.demoted  # everything fits
    assert c.update(0.1, 0.6, [0.6, 1.0], False) is None  # no person tracked: nothing to demote
    assert c.update(0.2, 0.6, [0.6, 1.0], True) is True and c.demoted
    assert c.update(0.3, 0.4, [0.4, 0.0, 0.0], True) is None  # stays down while it does not fit
    # back only once met in full one level down for the whole hold time
    assert c.update(1.0, 1.0, [1.0, 1.0, 1.0], True) is None
    assert c.update(1.5, 1.0, [1.0, 0.8, 0.0], True) is None  # cut again: the hold starts over
    assert c.update(1.6, 1.0, [1.0, 1.0, 1.0], True) is None
    assert c.update(2.5, 1.0, [1.0, 1.0, 1.0], True) is None
    assert c.update(2.6, 1.0, [1.0, 1.0, 1.0], True) is False and not c.demoted
    assert c.update(2.7, 0.9, [0.9, 1.0], True) is True  # and down again at the next misfit


def test_drive_command_clips_to_the_solved_limits_blends_and_keeps_the_joint_limits() -> None:
    from itasc_core.control.drive_limits import drive_command

    now = np.zeros(3)
    accel, period = np.full(3, 10.0), 0.01  # the drives change by at most 0.1 rad/s per period
    lo, hi = np.full(3, -0.05), np.full(3, 1.0)
    solved = (np.full(3, -1.0), np.full(3, 0.08))
    cmd, fraction = drive_command(np.array([0.08 + 1e-12, 0.04, -0.09]), solved, now, accel, period, lo, hi)
    # clipped to what it was solved within, reachable in one period (fraction 1), then the joint limit wins
    np.testing.assert_allclose(cmd, [0.08, 0.04, -0.05])
    assert fraction == 1.0
    cmd, fraction = drive_command(np.array([0.0, 0.0, 0.4]), (np.full(3, -1.0), np.full(3, 1.0)), now, accel,
                                  period, np.full(3, -1.0), hi)
    assert fraction == pytest.approx(0.25) and cmd[2] == pytest.approx(0.1)  # the blend towards it


def test_the_command_stands_from_one_step_to_the_next_within_the_watchdogs_limit() -> None:
    """The drives' reach is taken over the interval between steps: one period on time (and at the first
    step), the real interval when the node is late, three periods at most (then the watchdog zeroes)."""
    assert command_interval(10.0, None, 0.004) == 0.004
    assert command_interval(10.004, 10.0, 0.004) == 0.004
    assert command_interval(10.002, 10.0, 0.004) == 0.004  # early (a burst): never less than a period
    assert command_interval(10.007, 10.0, 0.004) == pytest.approx(0.007)
    assert command_interval(10.1, 10.0, 0.004) == pytest.approx(0.012)
    lo, hi = acceleration_box(np.full(2, -2.0), np.full(2, 2.0), np.zeros(2), np.array([4.0, 8.0]),
                              command_interval(10.007, 10.0, 0.004))
    np.testing.assert_allclose(hi, [0.028, 0.056])


def test_commanded_acceleration_is_the_share_of_the_drives_limits_and_refuses_bad_values():
    """The solver node's and the benchmark's box: acceleration_share of acceleration_limits; the node's
    lower_level_reach is a share the same way."""
    limits = [4.0, 4.0, 4.0, 8.0, 8.0, 10.0, 3.0, 3.0, 3.0, 6.0, 6.0, 8.0]
    np.testing.assert_allclose(commanded_acceleration(limits, 0.7, 12), 0.7 * np.asarray(limits))
    np.testing.assert_allclose(commanded_acceleration(limits, 1, 12), limits)
    for bad_limits in (limits[:6], [0.0] + limits[1:], [float("nan")] + limits[1:]):
        with pytest.raises(ValueError, match="acceleration_limits"):
            commanded_acceleration(bad_limits, 0.7, 12)
    for bad_share in (0.0, 1.5, -0.1, True, "0.7", float("nan")):
        with pytest.raises(ValueError, match="acceleration_share"):
            commanded_acceleration(limits, bad_share, 12)
        with pytest.raises(ValueError, match="lower_level_reach"):
            share_of("lower_level_reach", bad_share)
    assert share_of("lower_level_reach", 1) == 1.0 and share_of("lower_level_reach", 0.5) == 0.5
    # the bound the node may switch off: 0 is off, the rest as before
    assert share_of("lower_level_reach", 0, off=True) is None
    assert lower_level_reach(None, np.array(limits), 0.004) is None
    np.testing.assert_allclose(lower_level_reach(0.5, np.array(limits), 0.004), 0.002 * np.array(limits))
    assert share_of("lower_level_reach", 0.5, off=True) == 0.5
    for bad_share in (1.5, -0.1, False, "0"):
        with pytest.raises(ValueError, match=r"lower_level_reach must be a number in \(0, 1\] or 0 \(off\)"):
            share_of("lower_level_reach", bad_share, off=True)


def test_the_ft_bias_is_kept_in_a_file_and_a_bad_file_is_named(tmp_path) -> None:
    from itasc_core.tasks.contour_following.sensors import bias_file, load_bias, save_bias

    path = bias_file(str(tmp_path / "kept" / "ft_bias.yaml"))
    assert load_bias(path) is None  # nothing kept yet
    save_bias(path, np.array([0.5, -1.0, 2.0]))
    np.testing.assert_allclose(load_bias(path), [0.5, -1.0, 2.0])
    for text in ("bias: [1, 2]\n", "bias: [1, .nan, 2]\n", "nothing: 1\n", "bias: [1, 2, x]\n", ": :\n"):
        path.write_text(text)
        with pytest.raises(ValueError, match="ft_bias.yaml"):
            load_bias(path)


def test_the_friction_angle_is_found_from_the_force_direction_against_the_camera() -> None:
    """z2 turned by atan(0.08) at 250 Hz, z3 unbiased and noisier at 10 Hz, theta moving: the estimate
    starts at the model's 0.02 and ends within 0.1 deg of atan(0.08); a misread tangent is refused."""
    import math

    from itasc_core.tasks.contour_following import FrictionAngle

    rng = np.random.default_rng(5)
    beta = math.atan(0.08)
    f = FrictionAngle(0.02, prior_std=0.1, drift=0.001, var_force=0.05**2)
    errors = []
    for k in range(250 * 60):
        t = k / 250.0
        theta = 0.05 * math.sin(0.3 * t)
        z2 = f.correct(t, theta + beta + rng.normal(0.0, 0.01), sliding=1.0)
        errors.append(z2 - theta)
        if k % 25 == 0 and k >= 25:
            t3 = t - 0.1  # the image's stamp: 100 ms before it arrives
            assert f.observe(t3, 0.05 * math.sin(0.3 * t3) + rng.normal(0.0, 0.03), 0.03**2)
    assert abs(f.angle - beta) < math.radians(0.1)
    assert f.mu == pytest.approx(0.08, abs=0.002)
    assert abs(np.mean(errors[-250 * 10:])) < math.radians(0.1)  # z2 unbiased once found
    assert not f.observe(t - 0.1, 1.0, 0.03**2) and f.refused == 1  # 55 deg off: refused
    assert not f.observe(t + 1.0, 0.0, 0.03**2)  # no F/T reading at that stamp
    # sliding the other way the turn changes sign
    g = FrictionAngle(0.08, prior_std=0.0, drift=0.0, var_force=1e-4)
    assert g.correct(0.0, -beta, sliding=-1.0) == pytest.approx(0.0, abs=1e-12)
