"""People tracker benchmark: speed and accuracy figures, printed; not a test.

    .venv/bin/python benchmarks/tracker.py [--duration 30] [--no-plots]

1. Per-scan time (median, p99) of the whole pipeline (background, VBC, JPDAF) for
   1, 3, 5 and 8 people: the first N persons of config/people/many.yaml in the
   sim bridge's PyBullet scans, plus the sample-based JPDAF.
2. Stone Soup's JPDA (PDAHypothesiser + JPDA, Kalman, the same constant-velocity
   model, P_D, clutter density and gate) on the *same detections* (our VBC
   cluster centres of every scan), with the same birth rule (a detection no
   track explains), confirmation (5 detections) and death (0.6 s unseen), and
   GOSPA (c = 1 m, p = 2) of the confirmed tracks of both against the truth.
   Our time is compared twice: its tracking stage alone (association, update,
   track management: what Stone Soup does) and the whole pipeline.
3. scikit-learn's BayesianGaussianMixture against our VBC on the same
   foreground points (same priors, 10 components for scikit-learn).
4. A real scanner's recording kept outside the repository (1265 scans,
   --recording DIR): processing speed, confirmed tracks, and a plot of the tracks in
   docs/results/tracker_real_recording.png; a plot of the experiment-1 tracks against
   the truth in docs/results/tracker_experiment1.png.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from itasc_people_tracker.evaluation import clear_mot, gospa
from itasc_people_tracker.tracker import PeopleTracker, TrackerConfig
from itasc_people_tracker.vbc import VariationalClustering, VBCConfig

ROOT = Path(__file__).resolve().parents[1]
# kept outside the repository, found as in tests/conftest.py; ITASC_SHARED_DIR or --recording override it
RECORDING = (
    Path(os.environ.get("ITASC_SHARED_DIR", ROOT.parent / "shared"))
    / "data" / "leg_tracker_demo" / "stationary_simple_environment.mcap"
)


def visible(gt: dict, pose, range_max: float) -> dict:
    x, y, _, yaw = pose
    c, s = np.cos(yaw), np.sin(yaw)
    out = {}
    for i, (px, py) in gt.items():
        xs, ys = c * (px - x) + s * (py - y), -s * (px - x) + c * (py - y)
        if xs > 0.0 and np.hypot(xs, ys) < range_max:
            out[i] = (px, py)
    return out


def scenario(n: int, duration: float, tmp: Path) -> Path:
    """The first n persons of many.yaml as a scenario file."""
    spec = yaml.safe_load((ROOT / "config/people/many.yaml").read_text())
    spec["persons"] = spec["persons"][:n]
    spec["duration"] = duration
    path = tmp / f"bench_{n}.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


def run_ours(times, ranges, params, truth, method="jpdaf"):
    trk = PeopleTracker(TrackerConfig(method=method, scanner_pose=tuple(params["scanner_pose"])))
    steps, track_times, detections, gos, T, H = [], [], [], [], [], []
    points = []
    for k, t in enumerate(times):
        out = trk.step(float(t), ranges[k], params["angle_min"], params["angle_increment"], params["range_min"],
                       params["range_max"], params["angle_max"])
        if t < 2.0:
            continue
        steps.append(out.step_time)
        track_times.append(out.stats.get("time_tracking", np.nan))
        detections.append(out.clusters.copy())
        gt = visible(truth[k], params["scanner_pose"], params["range_max"])
        est = np.array([tr.position for tr in out.tracks]).reshape(-1, 2)
        gos.append(gospa(np.array(list(gt.values())).reshape(-1, 2), est))
        T.append(gt)
        H.append({tr.track_id: tuple(tr.position) for tr in out.tracks})
        if k % 10 == 0:
            points.append(_foreground_points(trk, ranges[k], params))
    return dict(step=np.array(steps), tracking=np.array(track_times), detections=detections,
                gospa=float(np.mean(gos)), mot=clear_mot(T, H), points=points)


def _foreground_points(trk: PeopleTracker, r: np.ndarray, params) -> np.ndarray:
    bg = trk.background
    rr = np.where(r > params["range_max"], np.inf, r)
    fg = bg.foreground(rr)
    a = params["angle_min"] + params["angle_increment"] * np.arange(len(r))
    return np.stack([rr[fg] * np.cos(a[fg]), rr[fg] * np.sin(a[fg])], axis=1)


def run_stonesoup(times, detections, truth, params, cfg: TrackerConfig):
    """Stone Soup's JPDA on our detections, with our birth/confirmation/death rules."""
    from stonesoup.dataassociator.probability import JPDA
    from stonesoup.functions import gm_reduce_single
    from stonesoup.hypothesiser.probability import PDAHypothesiser
    from stonesoup.models.measurement.linear import LinearGaussian
    from stonesoup.models.transition.linear import CombinedLinearGaussianTransitionModel, ConstantVelocity
    from stonesoup.predictor.kalman import KalmanPredictor
    from stonesoup.types.array import StateVectors
    from stonesoup.types.detection import Detection
    from stonesoup.types.state import GaussianState
    from stonesoup.types.track import Track
    from stonesoup.types.update import GaussianStateUpdate
    from stonesoup.updater.kalman import KalmanUpdater

    transition = CombinedLinearGaussianTransitionModel([ConstantVelocity(cfg.process_noise)] * 2)
    measurement = LinearGaussian(ndim_state=4, mapping=(0, 2), noise_covar=np.eye(2) * cfg.measurement_std**2)
    predictor = KalmanPredictor(transition)
    updater = KalmanUpdater(measurement)
    hyp = PDAHypothesiser(predictor=predictor, updater=updater, clutter_spatial_density=cfg.clutter_density,
                          prob_detect=cfg.detection_probability, prob_gate=cfg.gate_probability)
    jpda = JPDA(hypothesiser=hyp)
    t0 = dt.datetime(2026, 1, 1)
    tracks: set = set()
    info: dict = {}
    steps, gos = [], []
    eval_times = [t for t in times if t >= 2.0]
    for t, Z, k in zip(eval_times, detections, [int(round(t * 25)) for t in eval_times], strict=True):
        stamp = t0 + dt.timedelta(seconds=float(t))
        s0 = time.perf_counter()
        dets = {Detection(np.array([[z[0]], [z[1]]]), timestamp=stamp, measurement_model=measurement) for z in Z}
        explained = {d: 0.0 for d in dets}
        if tracks:
            hypotheses = jpda.associate(tracks, dets, stamp)
            for track in tracks:
                means, covs, weights = [], [], []
                detected = 0.0
                for h in hypotheses[track]:
                    if h:
                        post = updater.update(h)
                        explained[h.measurement] += float(h.probability)
                        detected += float(h.probability)
                    else:
                        post = h.prediction
                    means.append(post.state_vector)
                    covs.append(post.covar)
                    weights.append(float(h.probability))
                m, P = gm_reduce_single(StateVectors(means), np.stack(covs, axis=2), np.array(weights))
                track.append(GaussianStateUpdate(m, P, hypotheses[track], stamp))
                if detected > 0.5:
                    info[track]["hits"] += 1
                    info[track]["last"] = t
        for track in [tr for tr in tracks if t - info[tr]["last"] > cfg.delete_visible_miss]:
            tracks.discard(track)
        for d, e in explained.items():
            if e < 0.2:
                x = d.state_vector
                prior = GaussianState(np.array([[x[0, 0]], [0.0], [x[1, 0]], [0.0]]),
                                      np.diag([cfg.measurement_std**2, 1.0, cfg.measurement_std**2, 1.0]),
                                      timestamp=stamp)
                tr = Track([prior])
                tracks.add(tr)
                info[tr] = {"hits": 1, "last": t}
        steps.append(time.perf_counter() - s0)
        gt = visible(truth[k], params["scanner_pose"], params["range_max"])
        est = np.array([[tr.state_vector[0, 0], tr.state_vector[2, 0]] for tr in tracks
                        if info[tr]["hits"] >= cfg.confirm_hits]).reshape(-1, 2)
        gos.append(gospa(np.array(list(gt.values())).reshape(-1, 2), est))
    return dict(step=np.array(steps), gospa=float(np.mean(gos)))


def bench_vbc(points: list[np.ndarray]) -> tuple[float, float]:
    from sklearn.mixture import BayesianGaussianMixture

    cfg = VBCConfig()
    ours, theirs = [], []
    for X in points:
        if len(X) < 12:
            continue
        v = VariationalClustering(cfg)
        s0 = time.perf_counter()
        v.fit(X)
        ours.append(time.perf_counter() - s0)
        sk = BayesianGaussianMixture(n_components=10, weight_concentration_prior_type="dirichlet_distribution",
                                     weight_concentration_prior=cfg.alpha0, mean_precision_prior=cfg.beta0,
                                     covariance_prior=v.W0_inv, degrees_of_freedom_prior=cfg.nu0,
                                     mean_prior=X.mean(axis=0), max_iter=200, random_state=0)
        s0 = time.perf_counter()
        sk.fit(X)
        theirs.append(time.perf_counter() - s0)
    return float(np.median(ours)), float(np.median(theirs))


def real_recording(path: Path, plot: bool) -> None:
    from rosbags.highlevel import AnyReader

    if not path.exists():
        print(f"real recording: {path} not found, skipped (give --recording)")
        return
    scans = []
    with AnyReader([path]) as reader:
        for con, _, raw in reader.messages():
            m = reader.deserialize(raw, con.msgtype)
            scans.append((m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec, np.asarray(m.ranges, dtype=float),
                          m.angle_min, m.angle_max, m.angle_increment, m.range_min, m.range_max))
    trk = PeopleTracker(TrackerConfig(scanner_pose=(0.0, 0.0, 0.0, 0.0)))
    n_conf, steps, paths = [], [], {}
    s0 = time.perf_counter()
    for s in scans:
        out = trk.step(s[0], s[1], s[2], s[4], s[5], s[6], s[3])
        n_conf.append(len(out.tracks))
        steps.append(out.step_time)
        for tr in out.tracks:
            paths.setdefault(tr.track_id, []).append((s[0] - scans[0][0], *tr.position))
    wall = time.perf_counter() - s0
    span = scans[-1][0] - scans[0][0]
    n_conf = np.array(n_conf)
    life = np.array([p[-1][0] - p[0][0] for p in paths.values()])
    print(f"\nreal recording: {len(scans)} scans ({len(scans[0][1])} beams, {span:.0f} s) in {wall:.1f} s "
          f"= {span / wall:.0f}x real time; per scan median {np.median(steps) * 1e3:.2f} ms, "
          f"p99 {np.percentile(steps, 99) * 1e3:.2f} ms")
    print(f"  confirmed tracks per scan: median {np.median(n_conf):.0f}, max {n_conf.max()}, "
          f"histogram {np.bincount(n_conf).tolist()}; {len(paths)} confirmed ids, "
          f"median life {np.median(life):.1f} s, {np.sum(life > 5.0)} lived > 5 s")
    if plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, (a0, a1) = plt.subplots(1, 2, figsize=(13, 5.5), gridspec_kw={"width_ratios": [1.1, 1]})
        s = scans[len(scans) // 2]
        ang = s[2] + s[4] * np.arange(len(s[1]))
        a0.plot(s[1] * np.cos(ang), s[1] * np.sin(ang), ".", ms=2, color="0.6", label="one scan")
        for tid, p in paths.items():
            p = np.array(p)
            a0.plot(p[:, 1], p[:, 2], "-", lw=1)
            a1.plot(p[:, 0], np.full(len(p), tid), "-", lw=3)
        a0.plot(0, 0, "k^", ms=8, label="scanner")
        a0.set(aspect="equal", xlim=(-0.5, 6), ylim=(-5, 5), xlabel="x [m] (scanner frame)", ylabel="y [m]",
               title="tracks on the real recording (leg_tracker demo)")
        a0.legend(loc="lower right")
        a1.set(xlabel="time [s]", ylabel="track id", title=f"{len(paths)} confirmed tracks over {span:.0f} s")
        fig.tight_layout()
        out = ROOT / "docs" / "results" / "tracker_real_recording.png"
        out.parent.mkdir(exist_ok=True)
        fig.savefig(out, dpi=90)
        print(f"  plot: {out.relative_to(ROOT)}")


def experiment1_plot(duration: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from itasc_sim_bridge.people import simulate_scans

    times, ranges, params, truth = simulate_scans(ROOT / "config/people/experiment1.yaml", duration)
    trk = PeopleTracker(TrackerConfig(scanner_pose=tuple(params["scanner_pose"])))
    paths, gts = {}, {}
    for k, t in enumerate(times):
        out = trk.step(float(t), ranges[k], params["angle_min"], params["angle_increment"], params["range_min"],
                       params["range_max"], params["angle_max"])
        for tr in out.tracks:
            paths.setdefault(tr.track_id, []).append((t, *tr.position))
        for i, p in truth[k].items():
            gts.setdefault(i, []).append((t, *p))
    fig, ax = plt.subplots(figsize=(8, 5))
    for i, p in gts.items():
        p = np.array(p)
        ax.plot(p[:, 1], p[:, 2], "-", color="0.75", lw=6, label="truth" if i == min(gts) else None)
    for tid, p in paths.items():
        p = np.array(p)
        ax.plot(p[:, 1], p[:, 2], "-", lw=1.2, label=f"person_{tid}")
    ax.plot(*params["scanner_pose"][:2], "k^", ms=9, label="laser_scanner")
    ax.set(aspect="equal", xlabel="world x [m]", ylabel="world y [m]",
           title=f"experiment 1: tracks (JPDAF) vs truth, {duration:.0f} s")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    out = ROOT / "docs" / "results" / "tracker_experiment1.png"
    fig.savefig(out, dpi=90)
    print(f"  plot: {out.relative_to(ROOT)}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=30.0, help="simulated seconds per scene (default 30)")
    ap.add_argument("--no-plots", action="store_true", help="do not write docs/results/tracker_*.png")
    ap.add_argument("--recording", type=Path, default=RECORDING, help=f"real scans (default {RECORDING})")
    args = ap.parse_args(argv)
    try:
        from itasc_sim_bridge.people import simulate_scans
    except ImportError as e:
        print(f"needs the sim bridge (itasc_sim_bridge.people): {e}", file=sys.stderr)
        return 1
    cfg = TrackerConfig()
    print(f"{'people':>6} | {'ours median':>11} {'p99':>7} {'tracking':>8} | {'SJPDAF med':>10} {'p99':>7} | "
          f"{'StoneSoup':>9} {'p99':>7} | {'GOSPA ours':>10} {'SS':>6} | {'MOTA':>5} {'IDSW':>4} | "
          f"{'SS/ours-trk':>11} {'SS/ours-all':>11}")
    all_points = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in (1, 3, 5, 8):
            times, ranges, params, truth = simulate_scans(scenario(n, args.duration, Path(tmp)), args.duration)
            ours = run_ours(times, ranges, params, truth)
            sj = run_ours(times, ranges, params, truth, method="sjpdaf")
            ss = run_stonesoup(times, ours["detections"], truth, params, cfg)
            all_points += ours["points"]
            med, p99 = np.median(ours["step"]) * 1e3, np.percentile(ours["step"], 99) * 1e3
            trk = np.median(ours["tracking"]) * 1e3
            ssm, ssp = np.median(ss["step"]) * 1e3, np.percentile(ss["step"], 99) * 1e3
            print(f"{n:>6} | {med:>9.2f}ms {p99:>5.2f}ms {trk:>6.2f}ms | {np.median(sj['step']) * 1e3:>8.2f}ms "
                  f"{np.percentile(sj['step'], 99) * 1e3:>5.2f}ms | {ssm:>7.2f}ms {ssp:>5.2f}ms | "
                  f"{ours['gospa']:>10.3f} {ss['gospa']:>6.3f} | {ours['mot'].mota:>5.3f} "
                  f"{ours['mot'].id_switches:>4d} | {ssm / trk:>10.1f}x {ssm / med:>10.1f}x", flush=True)
    vo, vs = bench_vbc(all_points)
    print(f"\nVBC on {len(all_points)} foreground point sets: ours median {vo * 1e3:.2f} ms, scikit-learn BGMM "
          f"{vs * 1e3:.2f} ms, ours/sklearn = 1/{vs / vo:.1f}")
    real_recording(args.recording, not args.no_plots)
    if not args.no_plots:
        experiment1_plot(90.0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
