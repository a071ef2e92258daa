"""Unit tests of the tracker's pure modules: VBC vs scikit-learn, joint association, background, count."""

from __future__ import annotations

import itertools
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from tracker_synthetic import Scene, Walker, room, simulate  # noqa: E402

from itasc_people_tracker.association import association_probabilities, gate_groups  # noqa: E402
from itasc_people_tracker.background import (  # noqa: E402
    BackgroundConfig,
    BackgroundModel,
    looks_like_leg_pair,
    person_shaped_objects,
)
from itasc_people_tracker.evaluation import clear_mot, gospa  # noqa: E402
from itasc_people_tracker.person_count import PersonCount  # noqa: E402
from itasc_people_tracker.tracker import (  # noqa: E402
    PeopleTracker,
    TrackerConfig,
    outside_regions,
    regions_from_flat,
)
from itasc_people_tracker.vbc import VariationalClustering, VBCConfig  # noqa: E402


# --------------------------------------------------------------------------- VBC
def _people_points(centres, rng, per_leg=6):
    """Two legs (arcs of radius 0.06 facing a scanner at the origin) per person centre."""
    pts = []
    for c in centres:
        c = np.asarray(c, dtype=float)
        toward = -c / np.linalg.norm(c)
        side = np.array([-toward[1], toward[0]])
        for s in (-0.11, 0.11):
            leg = c + s * side
            a = np.arctan2(toward[1], toward[0]) + np.linspace(-1.0, 1.0, per_leg)
            pts.append(leg + 0.06 * np.stack([np.cos(a), np.sin(a)], axis=1) + rng.normal(0, 0.005, (per_leg, 2)))
    pts = np.vstack(pts)
    order = np.argsort(np.arctan2(pts[:, 1], pts[:, 0]))  # beam order, as from a scan
    return pts[order]


@pytest.mark.parametrize("seed", range(5))
def test_vbc_matches_sklearn_on_well_separated_people(seed):
    from sklearn.mixture import BayesianGaussianMixture

    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 6))
    centres = []
    while len(centres) < n:
        c = rng.uniform([1.0, -3.0], [6.0, 3.0])
        if all(np.linalg.norm(c - d) > 1.2 for d in centres):
            centres.append(c)
    X = _people_points(centres, rng)
    cfg = VBCConfig()
    ours = VariationalClustering(cfg).fit(X)
    vbc = VariationalClustering(cfg)
    sk = BayesianGaussianMixture(
        n_components=10,
        weight_concentration_prior_type="dirichlet_distribution",
        weight_concentration_prior=cfg.alpha0,
        mean_precision_prior=cfg.beta0,
        covariance_prior=vbc.W0_inv,
        degrees_of_freedom_prior=cfg.nu0,
        mean_prior=X.mean(axis=0),
        max_iter=500,
        n_init=3,
        random_state=seed,
    ).fit(X)
    sk_means = sk.means_[sk.weights_ * len(X) >= cfg.min_weight]
    assert ours.n == n, f"ours found {ours.n} clusters for {n} people"
    assert len(sk_means) == n, f"sklearn found {len(sk_means)} clusters for {n} people"
    for m in ours.means:
        assert np.min(np.linalg.norm(sk_means - m, axis=1)) < 0.03
    # each person (two legs) is one cluster near its centre (the legs' front surfaces: within 0.1 m)
    for c in centres:
        assert np.min(np.linalg.norm(ours.means - c, axis=1)) < 0.1


def test_vbc_warm_start_converges_faster_and_prunes_stale_centres():
    rng = np.random.default_rng(3)
    X = _people_points([(2.0, -1.0), (3.0, 1.5), (4.5, 0.0)], rng)
    vbc = VariationalClustering()
    cold = vbc.fit(X)
    warm = vbc.fit(X + 0.02, init_means=np.vstack([cold.means, [[7.0, 7.0]]]))
    assert warm.n == 3 and warm.iterations <= cold.iterations
    assert VariationalClustering().fit(np.zeros((0, 2))).n == 0


@pytest.mark.parametrize("max_iter", range(1, 7))
def test_vbc_component_pruned_in_the_last_iteration(max_iter):
    # a warm centre 0.3 m off one person's points loses its support at once; when that happened in the
    # last iteration the final pruning indexed means a step behind the responsibilities (a crash seen on a
    # recorded run's scans)
    pts = np.random.default_rng(0).normal([1.0, 2.0], 0.03, (30, 2))
    cl = VariationalClustering(VBCConfig(max_iter=max_iter)).fit(pts, init_means=np.array([[1.0, 2.0], [1.0, 2.3]]))
    assert cl.n == 1 and np.allclose(cl.means[0], pts.mean(axis=0), atol=0.01)


# --------------------------------------------------------------------------- association
def _brute_force(L):
    T, M = L.shape
    beta = np.zeros((T, M + 1))
    total = 0.0
    for assign in itertools.product(*[[-1, *range(M)] for _ in range(T)]):
        used = [a for a in assign if a >= 0]
        if len(used) != len(set(used)) or any(a >= 0 and L[t, a] == 0 for t, a in enumerate(assign)):
            continue
        w = np.prod([L[t, a] for t, a in enumerate(assign) if a >= 0])
        total += w
        for t, a in enumerate(assign):
            beta[t, a + 1] += w
    return beta / total


@pytest.mark.parametrize("seed", range(4))
def test_joint_association_exact_and_murty_agree_with_brute_force(seed):
    rng = np.random.default_rng(seed)
    T, M = 4, 5
    g = rng.uniform(0.1, 5.0, (T, M)) * (rng.random((T, M)) < 0.7)
    pd = np.full(T, 0.9)
    exact, st = association_probabilities(g, pd, 0.99, 0.05)
    assert st["murty_groups"] == 0
    L = pd[:, None] * g / (0.05 * (1 - pd * 0.99))[:, None]
    np.testing.assert_allclose(exact, _brute_force(L), atol=1e-12)
    np.testing.assert_allclose(exact.sum(axis=1), 1.0)
    # Murty's k best with k large enough to enumerate everything is exact too
    murty, st = association_probabilities(g, pd, 0.99, 0.05, max_exact_events=1, k_best=100000)
    assert st["murty_groups"] >= 1
    np.testing.assert_allclose(murty, exact, atol=1e-9)
    # and with few events it stays close (the neglected events are the improbable ones)
    approx, _ = association_probabilities(g, pd, 0.99, 0.05, max_exact_events=1, k_best=60)
    assert np.max(np.abs(approx - exact)) < 0.05


def test_gate_groups_split_independent_tracks():
    gated = np.array([[1, 0, 0], [1, 1, 0], [0, 0, 0], [0, 0, 1]], dtype=bool)
    groups = sorted((tuple(t), tuple(j)) for t, j in gate_groups(gated))
    assert groups == [((0, 1), (0, 1)), ((2,), ()), ((3,), (2,))]


def test_many_people_close_together_use_murty_and_stay_normalised():
    rng = np.random.default_rng(0)
    T = M = 12
    g = rng.uniform(0.5, 2.0, (T, M))
    beta, st = association_probabilities(g, np.full(T, 0.9), 0.99, 0.05, max_exact_events=2000, k_best=64)
    assert st["murty_groups"] == 1
    np.testing.assert_allclose(beta.sum(axis=1), 1.0)
    assert np.all(beta[:, 1:].sum(axis=0) <= 1.0 + 1e-9)  # a measurement is shared out at most once


# --------------------------------------------------------------------------- background
def _scan_points(r, angles):
    fin = np.isfinite(r)
    return np.stack([r[fin] * np.cos(angles[fin]), r[fin] * np.sin(angles[fin])], axis=1)


def test_posts_and_table_legs_are_background_and_a_walker_is_foreground():
    scene = room()
    scene.walkers = [Walker([(2.0, -3.0), (2.0, 3.0)], speed=1.0, start=2.0)]
    times, R, angles, truth = simulate(scene, duration=5.0)
    bg = BackgroundModel(len(angles), 8.0)
    bg.angles = angles
    for k in range(len(times)):
        fg = bg.foreground(R[k])
        if times[k] > 2.5:
            pts = _scan_points(np.where(fg, R[k], np.inf), angles)
            assert len(pts) >= 3
            # every foreground point is on the walker's legs, none on the post or the table legs
            assert np.all(np.linalg.norm(pts - np.array(truth[k][0]), axis=1) < 0.4)
        bg.update(R[k], 0.04)


def test_standing_person_in_startup_is_released_but_a_post_is_not():
    scene = room()
    scene.walkers = [Walker([(3.0, -1.5), (3.0, -1.5001)], speed=1e-6)]
    times, R, angles, _ = simulate(scene, duration=1.2)
    cfg = BackgroundConfig()
    objects = person_shaped_objects(R[0], angles, cfg)
    assert len(objects) == 1
    a, b, rng = objects[0]
    assert abs(rng - np.hypot(3.0, -1.5)) < 0.2
    legs = _scan_points(R[0][a : b + 1], angles[a : b + 1])
    assert looks_like_leg_pair(legs[np.abs(np.hypot(*legs.T) - rng) < 0.3], cfg)
    post = np.array([[5.0, -1.0 + y] for y in np.linspace(-0.07, 0.07, 5)])
    assert not looks_like_leg_pair(post, cfg)


def test_tracked_person_standing_still_is_not_absorbed():
    scene = room()
    # walks in after the start-up phase, then stands still for 40 s (adaptation_time is shortened to 20 s)
    scene.walkers = [Walker([(2.0, -3.5), (2.0, 0.0)], speed=1.0, start=1.5)]
    times, R, angles, truth = simulate(scene, duration=45.0, rate=10.0)
    cfg = TrackerConfig()
    cfg.background.adaptation_time = 20.0
    trk = PeopleTracker(cfg)
    for k, t in enumerate(times):
        out = trk.step(t, R[k], angles[0], angles[1] - angles[0], 0.05, 8.0, angles[-1])
    assert len(out.tracks) == 1
    assert np.linalg.norm(out.tracks[0].position - np.array([2.0, 0.0])) < 0.15
    # without a track the same standing object is learned: the model really adapts
    bg = BackgroundModel(len(angles), 8.0, BackgroundConfig(adaptation_time=20.0))
    for k, _ in enumerate(times):
        bg.update(R[k], 0.1)
    assert not bg.foreground(R[-1]).any()


# --------------------------------------------------------------------------- count and bad input
def test_person_count_follows_the_number_of_clusters_and_tolerates_occlusion():
    pc = PersonCount()
    for _ in range(50):
        pc.predict(0.04)
        pc.update(3, np.array([0.9, 0.9, 0.9]))
    assert pc.estimate == 3
    for _ in range(10):  # one of them occluded for 0.4 s: its P_D is small
        pc.predict(0.04)
        pc.update(2, np.array([0.9, 0.9, 0.05]))
    assert pc.estimate == 3
    for _ in range(50):  # gone for good, and visible: the count drops
        pc.predict(0.04)
        pc.update(2, np.array([0.9, 0.9, 0.9]))
    assert pc.estimate == 2


def _step(trk, t, r, angles, **kw):
    args = dict(angle_min=angles[0], angle_increment=angles[1] - angles[0], range_min=0.05, range_max=8.0,
                angle_max=angles[-1])
    args.update(kw)
    return trk.step(t, r, **args)


@pytest.mark.parametrize("method", ["jpdaf", "sjpdaf"])
def test_bad_scans_give_warnings_and_no_phantom_tracks(method):
    scene = room()
    times, R, angles, _ = simulate(scene, duration=4.0)  # nobody there
    trk = PeopleTracker(TrackerConfig(method=method))
    rng = np.random.default_rng(1)
    seen = set()
    for k, t in enumerate(times):
        r = R[k].copy()
        kind = k % 7 if k > 30 else -1
        if kind == 0:
            r[rng.random(len(r)) < 0.3] = np.nan
            out = _step(trk, t, r, angles)
        elif kind == 1:
            r[rng.random(len(r)) < 0.3] = -1.0
            out = _step(trk, t, r, angles)
        elif kind == 2:
            out = _step(trk, t, r[:200], angles)
        elif kind == 3:
            out = _step(trk, t, r, angles, angle_increment=0.0)
        elif kind == 4:
            out = _step(trk, t, np.zeros(0), angles)
        elif kind == 5:
            out = _step(trk, t, r, angles, range_max=float("nan"))
        else:
            out = _step(trk, t, r, angles)
        seen.update(w.split(":")[0] for w in out.warnings)
        assert not out.tracks, f"phantom track at scan {k} ({kind})"
    assert {"unusable ranges", "ranges do not match the angles", "unusable scan angles", "empty scan",
            "unusable range_max"} <= seen
    # a geometry change restarts the background (with a warning), still no phantoms
    a2 = np.linspace(-np.pi / 3, np.pi / 3, 241)
    times2, R2, _, _ = simulate(scene, duration=2.0, n_beams=241, fov=2 * np.pi / 3)
    outs = [_step(trk, 10.0 + t, R2[k], a2) for k, t in enumerate(times2)]
    assert any("scan geometry changed" in w for w in outs[0].warnings)
    assert all(not o.tracks for o in outs)
    # time going backwards a little is ignored, a big jump back (a bag looping) restarts
    last = 10.0 + times2[-1]
    assert not _step(trk, last - 0.5, R2[0], a2).processed
    assert any("time jumped back" in w for w in _step(trk, 1.0, R2[0], a2).warnings)


def test_metrics():
    truth = [{1: (0.0, 0.0), 2: (5.0, 0.0)}] * 3
    hyp = [{7: (0.1, 0.0), 8: (5.0, 0.1)}, {7: (0.1, 0.0)}, {9: (0.0, 0.1), 8: (5.0, 0.1), 3: (9.0, 9.0)}]
    m = clear_mot(truth, hyp)
    assert (m.misses, m.false_positives, m.id_switches, m.ground_truth) == (1, 1, 1, 6)
    assert m.mota == pytest.approx(1 - 3 / 6) and m.motp == pytest.approx(0.1)
    assert gospa(np.array([[0.0, 0.0]]), np.array([[0.0, 0.5], [9.0, 9.0]]), c=1.0) == pytest.approx(
        np.sqrt(0.25 + 0.5)
    )


def test_pointwise_environment_density_equals_the_full_model():
    rng = np.random.default_rng(0)
    bg = BackgroundModel(50, 8.0)
    for _ in range(40):
        r = rng.uniform(0.5, 7.9, 50)
        r[rng.random(50) < 0.1] = np.inf
        bg.update(r, 0.04)
    beams, bins = np.arange(50), rng.integers(0, bg.n_bins, 50)
    np.testing.assert_allclose(bg._density_at(beams, bins), bg._environment_density()[beams, bins], atol=1e-12)


# --------------------------------------------------------------------------- ignore regions
def _zigzag(a, b, n):
    return [a if i % 2 == 0 else b for i in range(n)]


def _run_regions(regions):
    """A person-like mover that never leaves a circle (a robot's links) and a walker passing 0.95 m from it."""
    scene = room()
    scene.walkers = [
        Walker(_zigzag((4.0, 1.3), (4.0, 1.7), 40), speed=0.8, start=1.5),
        Walker([(2.0, 0.55), (7.0, 0.55)], speed=1.0, start=1.5),
    ]
    times, R, angles, truth = simulate(scene, duration=7.0)
    trk = PeopleTracker(TrackerConfig(ignore_regions=regions))
    born, errors = [], []
    for k, t in enumerate(times):
        out = _step(trk, t, R[k], angles)
        born += [tr.position for tr in out.tracks]
        if t > 3.0 and 1 in truth[k]:
            d = [np.linalg.norm(tr.position - np.array(truth[k][1])) for tr in out.tracks]
            errors.append(min(d, default=np.inf))
    return np.array(born).reshape(-1, 2), np.array(errors)


def test_points_in_an_ignore_region_never_become_a_track_and_a_walker_beside_it_is_tracked():
    centre, radius = np.array([4.0, 1.5]), 0.7
    # without the region the mover is a person to the tracker: the test scene really has a phantom
    born, _ = _run_regions(())
    assert np.any(np.linalg.norm(born - centre, axis=1) < radius)
    born, errors = _run_regions(((4.0, 1.5, radius),))
    assert not np.any(np.linalg.norm(born - centre, axis=1) < radius + 0.1)
    assert len(errors) > 50 and np.all(errors < 0.2), f"walker beside the region lost: max error {errors.max()}"


def test_ignore_regions_parameter_form():
    assert regions_from_flat([0.0, 0.0, 0.65, 2.3, 0.0, 0.65]) == ((0.0, 0.0, 0.65), (2.3, 0.0, 0.65))
    assert regions_from_flat([]) == ()
    for bad in ([1.0, 2.0], [0.0, 0.0, -1.0], [0.0, float("nan"), 1.0], ["a", 0.0, 1.0], 3.0):
        with pytest.raises(ValueError, match="ignore_regions"):
            regions_from_flat(bad)
    with pytest.raises(ValueError, match="r > 0"):
        PeopleTracker(TrackerConfig(ignore_regions=((0.0, 0.0, 0.0),)))
    pts = np.array([[0.0, 0.0], [0.5, 0.0], [0.51, 0.0], [3.0, 3.0]])
    assert outside_regions(pts, ((0.0, 0.0, 0.5),)).tolist() == [False, False, True, True]
    assert outside_regions(pts, ()).all()


def test_a_track_that_walks_into_an_ignore_region_ends_and_is_not_reborn_there():
    scene = room()
    scene.walkers = [Walker([(2.0, -1.5), (4.0, 1.5)], speed=1.0, start=1.5)]  # stops inside, at the centre
    times, R, angles, _ = simulate(scene, duration=12.0)
    trk = PeopleTracker(TrackerConfig(ignore_regions=((4.0, 1.5, 0.7),)))
    tracked_before = False
    t_inside = 1.5 + (np.hypot(2.0, 3.0) - 0.7 - 0.25) / 1.0  # the legs are all in the circle from here
    for k, t in enumerate(times):
        out = _step(trk, t, R[k], angles)
        if t < t_inside - 0.5:
            tracked_before |= len(out.tracks) == 1
        elif t > t_inside + trk.config.max_coast + 0.5:
            assert not out.tracks, f"track still alive at {t:.1f} s inside the region"
    assert tracked_before


@pytest.mark.parametrize("method", ["jpdaf", "sjpdaf"])
def test_a_track_that_loses_its_walker_in_view_slows_down_instead_of_walking_on(method):
    """A walker at 1.5 m/s vanishes in the open (as a track does that loses its legs to a duplicate when
    the walker stops). Missed while visible, the track mixes in a stop each scan (``stop_time``): until
    it is dropped it stays within about ``1.5 m/s x stop_time`` of where it lost him and reports his
    speed times ``exp(-dt / stop_time)``. Coasting on at 1.5 m/s (``stop_time = 0``) it goes 0.9 m
    further towards whatever is there."""
    scene = room()
    stop = 6.0
    scene.walkers = [Walker([(2.0, -3.5), (2.0, 3.5)], speed=1.5, start=1.5, stop=stop)]
    times, R, angles, truth = simulate(scene, duration=stop + 1.0)
    lost_at = np.array(scene.walkers[0].position(stop)[0])
    ran_on = {}
    for stop_time in (0.3, 0.0):
        trk = PeopleTracker(TrackerConfig(method=method, stop_time=stop_time))
        far, speed = 0.0, []
        for k, t in enumerate(times):
            out = _step(trk, t, R[k], angles)
            if t > stop and out.tracks:
                (tr,) = out.tracks
                far = max(far, float(np.linalg.norm(tr.position - lost_at)))
                speed.append((t - stop, float(np.linalg.norm(tr.velocity))))
            elif t <= stop:
                assert len(out.tracks) == 1 or t < stop - 2.0
        ran_on[stop_time] = far
        if stop_time > 0.0:
            assert far < 1.5 * 1.5 * stop_time
            # the walker's speed times the chance he still walks, within the filter's own spread
            assert all(v < 1.5 * np.exp(-dt / stop_time) + 0.15 for dt, v in speed)
    assert ran_on[0.0] > 0.8


def test_a_walker_passing_just_behind_a_standing_person_keeps_his_own_track():
    """A walker passes 0.35 m behind a standing person (front to back: a body is about 0.25 m deep) at
    0.3 m/s, so their tracks are closer than ``merge_distance`` for about a second, longer than
    ``merge_time``. The scans show two clusters all along: both tracks live on, and the walker's keeps
    his id. With the tracks merged whenever close (``merge_separation`` = inf) the walker's is dropped."""
    scene = room()
    scene.walkers = [Walker([(3.0, 0.0), (3.0, 0.0001)], speed=1e-6),
                     Walker([(3.35, -1.5), (3.35, 1.5)], speed=0.3, start=1.5)]
    times, R, angles, truth = simulate(scene, duration=11.0)
    for separation, kept in ((TrackerConfig.merge_separation, True), (np.inf, False)):
        trk = PeopleTracker(TrackerConfig(merge_separation=separation))
        walker_ids = set()
        for k, t in enumerate(times):
            out = _step(trk, t, R[k], angles)
            if 4.0 <= t <= 10.5:  # from 0.75 m before the pass to 1.2 m after it
                w = np.array(scene.walkers[1].position(t)[0])
                near = [tr.track_id for tr in out.tracks if np.linalg.norm(tr.position - w) < 0.25]
                walker_ids.update(near)
                if kept:
                    assert near and len(out.tracks) == 2, (t, [tr.position for tr in out.tracks])
        assert (len(walker_ids) == 1) == kept, walker_ids


def test_a_walker_setting_off_in_long_strides_keeps_one_track_between_his_legs():
    """A person stands 4 s, then walks off at 1.25 m/s in strides that take his legs up to 0.59 m apart
    (the sim's gait at that speed): mid-stride the scan shows two clusters. The track stays on the person
    (within 0.15 m) and its velocity within 0.3 m/s RMS of his, from 0.5 s after he set off; with every
    cluster taken as it is (``stride_length`` 0) the track follows one leg, 0.25 m off."""
    scene = room()
    scene.walkers = [Walker([(4.0, 1.0), (1.0, -1.0)], speed=1.25, wait=4.0, stride=0.55)]
    times, R, angles, truth = simulate(scene, duration=7.0)
    for stride_length in (TrackerConfig.stride_length, 0.0):
        trk = PeopleTracker(TrackerConfig(stride_length=stride_length))
        position_error, velocity_error = [], []
        for k, t in enumerate(times):
            out = _step(trk, t, R[k], angles)
            if t >= 4.5:
                w, u = scene.walkers[0].position(t)
                assert len(out.tracks) == 1, (t, [tr.position for tr in out.tracks])
                position_error.append(np.linalg.norm(out.tracks[0].position - w))
                velocity_error.append(np.linalg.norm(out.tracks[0].velocity - 1.25 * u))
        if stride_length > 0.0:
            assert max(position_error) <= 0.15, max(position_error)
            assert np.sqrt(np.mean(np.square(velocity_error))) <= 0.3, velocity_error
        else:
            assert max(position_error) > 0.25, max(position_error)


def test_stride_pairs_join_only_clusters_that_straddle_their_track():
    from itasc_people_tracker.tracker import pair_strides

    # a walker's legs 0.6 m apart around his prediction (1, 0); a standing person at (3, 0) 0.5 m from a
    # walker's cluster at (3.5, 0), each on his own prediction
    Z = np.array([[0.7, 0.0], [1.3, 0.0], [3.0, 0.0], [3.5, 0.0]])
    counts, wide = np.array([4.0, 5.0, 8.0, 6.0]), np.array([False, False, True, False])
    pred = np.array([[1.02, 0.0], [3.0, 0.0], [3.5, 0.0]])
    Z2, c2, w2 = pair_strides(Z, counts, wide, pred, 0.8)
    assert Z2.tolist() == [[3.0, 0.0], [3.5, 0.0], [1.0, 0.0]]
    assert c2.tolist() == [8.0, 6.0, 9.0] and w2.tolist() == [True, False, True]
    # legs further apart than a stride, or a prediction on one of them: left as they are
    assert len(pair_strides(Z[:2] * [2.0, 1.0], counts[:2], wide[:2], pred[:1] * [2.0, 1.0], 0.8)[0]) == 2
    assert len(pair_strides(Z[:2], counts[:2], wide[:2], Z[:1], 0.8)[0]) == 2
    assert pair_strides(Z, counts, wide, pred, 0.0)[0] is Z


# --------------------------------------------------------------------------- spurious returns
def _with_spurious_returns(R: np.ndarray, rate: float, seed: int, range_max: float) -> np.ndarray:
    """``rate`` isolated false returns a scan (Poisson), on uniform beams, in front of what each beam hits."""
    rng = np.random.default_rng(seed)
    out = R.copy()
    for r in out:
        b = rng.choice(len(r), rng.poisson(rate), replace=False)
        r[b] = 0.05 + rng.random(len(b)) * (np.minimum(r[b], range_max) - 0.05)
    return out


def test_isolated_points_are_found_at_any_spacing():
    from itasc_people_tracker.tracker import accompanied

    pts = np.array([[0.0, 0.0], [0.3, 0.0], [5.0, 5.0], [9.0, 0.0]])
    assert accompanied(pts, 0.4).tolist() == [True, True, False, False]
    assert accompanied(pts, 0.0).all()
    assert accompanied(pts[:1], 0.4).tolist() == [False]
    assert accompanied(np.zeros((0, 2)), 0.4).shape == (0,)


@pytest.mark.parametrize("distance", [3.0, 7.0, 11.0])
def test_spurious_returns_make_no_track_and_a_far_walker_is_still_tracked(distance):
    """Two isolated false returns a scan: no phantom, and a walker is tracked out to 11 m (one beam a leg)."""
    walls = [((-0.5, -6.5), (13.5, -6.5)), ((13.5, -6.5), (13.5, 6.5)), ((13.5, 6.5), (-0.5, 6.5))]
    scene = Scene(walls=walls, walkers=[Walker([(distance, -4.0), (distance, 4.0)], speed=1.0, start=1.5)])
    times, R, angles, truth = simulate(scene, duration=9.0, range_max=14.0)
    R = _with_spurious_returns(R, 2.0, seed=int(distance), range_max=14.0)

    def mot(cfg: TrackerConfig):
        trk = PeopleTracker(cfg)
        T, H = [], []
        for k, t in enumerate(times):
            out = _step(trk, float(t), R[k], angles, range_max=14.0)
            if t >= 3.0:
                T.append(truth[k])
                H.append({tr.track_id: tuple(tr.position) for tr in out.tracks})
        return clear_mot(T, H)

    m = mot(TrackerConfig())
    assert m.false_positives == 0 and m.id_switches == 0
    assert m.mota >= 0.95, m
    # without the rule the same scans make phantoms or lose the walker: the test has teeth
    assert mot(TrackerConfig(isolation_radius=0.0)).mota < 0.9
