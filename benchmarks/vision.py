"""Speed of the vision contour estimator on camera-2 images rendered by the sim (not a test).

Prints, for 320x240 and 640x480: the tracking-step time (one frame of knot
tracking: cues, ISEF, votes, spline fits, output) against the goals
(>= 30 fps and >= 15 fps), and the initialisation time (cue integration,
flood-fill threshold vote, mask, spline, first refinement). The machine is
shared: the load average is printed with the figures, and CPU time of this
process is given beside wall time.

    .venv/bin/python benchmarks/vision.py [--frames N] [--repeats R]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from itasc_contour_vision.estimator import ContourEstimator, EstimatorParams
from itasc_contour_vision.evaluation import CameraTwoScene, render_sequence, score

GOALS_FPS = {320: 30.0, 640: 15.0}


def bench(width: int, height: int, frames: int, repeats: int) -> None:
    with CameraTwoScene({"camera.width": width, "camera.height": height}) as scene:
        t0 = time.perf_counter()
        seq = render_sequence(scene, 0.8, frames, 0.002)
        render_s = (time.perf_counter() - t0) / frames
        cp = tuple(scene.contact_pixel())
        init_wall, init_cpu, step_wall, step_cpu = [], [], [], []
        estimates = []
        for _ in range(repeats):
            est = ContourEstimator(scene.camera, EstimatorParams(contact_pixel=cp,
                                                                 working_distance=scene.working_distance))
            w0, c0 = time.perf_counter(), time.process_time()
            if not est.initialise(seq[0].image):
                print(f"{width}x{height}: initialisation failed", file=sys.stderr)
                sys.exit(1)
            init_wall.append(time.perf_counter() - w0)
            init_cpu.append(time.process_time() - c0)
            estimates = []
            for f in seq[1:]:
                w0, c0 = time.perf_counter(), time.process_time()
                estimates.append(est.update(f.image))
                step_wall.append(time.perf_counter() - w0)
                step_cpu.append(time.process_time() - c0)
        sc = score(estimates, seq[1:])
    sw, sc_cpu = np.median(step_wall) * 1e3, np.median(step_cpu) * 1e3
    fps = 1e3 / sw
    goal = GOALS_FPS.get(width, 0.0)
    p90 = np.percentile(step_wall, 90) * 1e3
    print(f"{width}x{height}: tracking step median {sw:6.1f} ms wall ({fps:5.1f} fps, goal >= {goal:.0f} fps: "
          f"{'met' if fps >= goal else 'NOT met'}), {sc_cpu:6.1f} ms CPU, p90 {p90:.1f} ms")
    print(f"{width}x{height}: initialisation median {np.median(init_wall) * 1e3:6.1f} ms wall, "
          f"{np.median(init_cpu) * 1e3:6.1f} ms CPU")
    print(f"{width}x{height}: accuracy on these {len(seq) - 1} frames: angle RMS {sc.angle_rms_deg:.2f} deg, "
          f"output {sc.output_fraction * 100:.0f} %  (render + IK {render_s * 1e3:.0f} ms a frame, not counted)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=12)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    for w, h in ((320, 240), (640, 480)):
        bench(w, h, args.frames, args.repeats)
    print(f"load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
