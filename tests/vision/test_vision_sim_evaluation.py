"""Camera-2 images rendered by the sim along the contour: accuracy of the estimator, and the node over DDS.

The sequences are rendered once (the sim's IK takes ~0.3 s a frame) and shared
by the accuracy tests (clean and degraded images) and the node test.

The goals: tangent angle RMS <= 1 deg on clean images and <= 2 deg on
degraded ones (noise, blur, lighting change, probe occlusion); curvature median
relative error <= 25 % where |curvature| > 2 1/m and absolute error <= 0.5 1/m
elsewhere; an output for >= 95 % of the frames after initialisation.

In the node test the test process plays the camera (rendered images,
camera_info) and the solver (latched /itasc/contact), and also sends bad
images (wrong encoding, wrong data length, before camera_info) which must only
produce log errors.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from conftest import CONFIG, VENV_BIN, wait_for

# start points on the sim's workpiece (config/workpiece.yaml, 1.6 m of arc): high convex
# curvature (s = 0, 0.55, 1.1), the shallow concave stretch (~0.3) and nearly straight parts
SEQUENCE_STARTS = (0.0, 0.3, 0.55, 0.8, 1.1, 1.4)
FRAMES_PER_SEQUENCE = 12
FRAME_SPACING = 0.003  # m of arc between frames (3 x the paper's 1 mm per frame at 0.01 m/s, 10 Hz)


@pytest.fixture(scope="module")
def sim_scene():
    from itasc_contour_vision.evaluation import CameraTwoScene

    scene = CameraTwoScene()
    yield scene
    scene.close()


@pytest.fixture(scope="module")
def sim_sequences(sim_scene):
    """{s0: [Frame, ...]}: probe pressed 6 mm in (30 N at K = 5000 N/m), yaw swinging +-6 deg."""
    from itasc_contour_vision.evaluation import render_sequence

    return {s0: render_sequence(sim_scene, s0, FRAMES_PER_SEQUENCE, FRAME_SPACING) for s0 in SEQUENCE_STARTS}


def _run(scene, sequences, degrade=None):
    """Initialise on each sequence's first frame, track the rest; the scores over all of them."""
    from itasc_contour_vision.estimator import ContourEstimator, EstimatorParams
    from itasc_contour_vision.evaluation import score

    degrade = degrade or (lambda img, i: img)
    estimates, frames = [], []
    for s0, seq in sequences.items():
        est = ContourEstimator(scene.camera, EstimatorParams(contact_pixel=tuple(scene.contact_pixel()),
                                                             working_distance=scene.working_distance))
        assert est.initialise(degrade(seq[0].image, 0)), f"initialisation failed at s0 = {s0}"
        for i, f in enumerate(seq[1:], start=1):
            estimates.append(est.update(degrade(f.image, i)))
            frames.append(f)
    return score(estimates, frames)


def _check(sc, angle_rms_deg: float) -> None:
    assert sc.output_fraction >= 0.95, sc
    assert sc.angle_rms_deg <= angle_rms_deg, sc
    assert sc.curvature_median_rel <= 0.25, sc
    assert sc.curvature_median_abs_low <= 0.5, sc


def test_config_contact_pixel_matches_the_cell_geometry(sim_scene):
    import yaml

    prm = yaml.safe_load((CONFIG / "vision.yaml").read_text())["contour_estimator"]["ros__parameters"]
    assert np.allclose(prm["contact_pixel"], sim_scene.contact_pixel(), atol=0.05)
    assert prm["working_distance"] == pytest.approx(sim_scene.working_distance, abs=1e-4)


def test_ground_truth_conventions(sim_scene):
    # the probe's x axis along -tangent of the contour (see evaluation.probe_pose): at yaw 0 the
    # contour line is horizontal in the image at the contact pixel, a yaw turns it by that angle
    s = 0.8
    f0 = sim_scene.frame(s, penetration=0.0, yaw=0.0)
    assert abs(f0.angle) < np.radians(0.5)
    f1 = sim_scene.frame(s, penetration=0.0, yaw=np.radians(10.0))
    assert abs(abs(f1.angle) - np.radians(10.0)) < np.radians(1.0)
    assert f0.curvature == pytest.approx(float(sim_scene.contour.curvature(f0.s)))


def test_clean_sim_images(sim_scene, sim_sequences):
    sc = _run(sim_scene, sim_sequences)
    _check(sc, angle_rms_deg=1.0)


@pytest.mark.parametrize("kind", ["noise", "blur", "lighting", "combined"])
def test_degraded_sim_images(sim_scene, sim_sequences, kind):
    from itasc_contour_vision.evaluation import add_noise, blur, lighting

    rng = np.random.default_rng(7)
    degrade = {
        "noise": lambda img, i: add_noise(img, 8.0, rng),
        "blur": lambda img, i: blur(img, 1.2),
        # the light changing from frame to frame, with a ramp across the image
        "lighting": lambda img, i: lighting(img, 0.7 + 0.25 * np.sin(i / 2.0), 0.4),
        "combined": lambda img, i: add_noise(blur(lighting(img, 0.6, 0.4), 1.0), 6.0, rng),
    }[kind]
    _check(_run(sim_scene, sim_sequences, degrade), angle_rms_deg=2.0)


def test_probe_pressed_deeper_occludes_more_of_the_edge(sim_scene):
    from itasc_contour_vision.evaluation import render_sequence

    # 9 mm of penetration and a larger yaw: the probe covers the contour over ~2 R around the contact
    seqs = {s0: render_sequence(sim_scene, s0, 8, FRAME_SPACING, penetration=0.009, yaw_amplitude_deg=10.0)
            for s0 in (0.0, 0.8)}
    _check(_run(sim_scene, seqs), angle_rms_deg=2.0)


def test_mono8_intensity_only_still_tracks(sim_scene, sim_sequences):
    import cv2

    seqs = {s0: sim_sequences[s0] for s0 in (0.3, 1.1)}
    sc = _run(sim_scene, seqs, lambda img, i: cv2.cvtColor(img, cv2.COLOR_RGB2GRAY))
    # degraded mode: no accuracy promise beyond "usable"
    assert sc.output_fraction >= 0.95, sc
    assert sc.angle_rms_deg <= 3.0, sc


@pytest.mark.slow
def test_tracking_once_round_the_whole_contour(sim_scene):
    """One initialisation, then tracking every 6 mm of arc round the contour (twice the paper's 10 Hz x
    1 mm step would need); stretches robot 2 cannot reach (IK fails) are gaps after which the
    estimator is initialised again, as the node would be on a new contact."""
    from itasc_contour_vision.estimator import ContourEstimator, EstimatorParams
    from itasc_contour_vision.evaluation import score

    est = ContourEstimator(sim_scene.camera, EstimatorParams(contact_pixel=tuple(sim_scene.contact_pixel()),
                                                             working_distance=sim_scene.working_distance))
    ds = 0.006
    estimates, frames, gap, inits = [], [], True, 0
    for i in range(int(sim_scene.contour.length / ds)):
        try:
            f = sim_scene.frame(i * ds, 0.006, np.radians(5.0 * np.sin(i / 5.0)))
        except ValueError:  # out of robot 2's reach with robot 1 in its nominal posture
            gap = True
            continue
        if gap:
            est.reset()
            assert est.initialise(f.image)
            gap, inits = False, inits + 1
            continue
        estimates.append(est.update(f.image))
        frames.append(f)
    assert len(frames) > 150 and inits <= 10
    sc = score(estimates, frames)
    _check(sc, angle_rms_deg=1.0)
    assert est.reinit_count <= 2, "tracking should not need to segment again on clean images"


def _image_msg(Image, img: np.ndarray, stamp_sec: int, encoding: str = "rgb8"):
    m = Image()
    m.header.stamp.sec = stamp_sec
    m.header.frame_id = "camera2_optical_frame"
    m.height, m.width = img.shape[:2]
    m.encoding = encoding
    ch = 1 if img.ndim == 2 else img.shape[2]
    m.step = m.width * ch
    m.data = np.ascontiguousarray(img).tobytes()
    return m


@pytest.mark.ros
def test_node_publishes_tangent_with_image_stamp_and_survives_bad_images(launch, sim_scene, sim_sequences):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PointStamped, Vector3Stamped
    from nav_msgs.msg import Path
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import CameraInfo, Image
    from std_msgs.msg import Bool

    proc = launch([str(VENV_BIN / "itasc-contour-estimator"), "--ros-args", "--params-file",
                   str(CONFIG / "vision.yaml")], name="contour_estimator")
    frames = sim_sequences[0.8]
    cam = sim_scene.camera
    # a private context: other tests in this pytest process may use rclpy too
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("vision_test_client", context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    try:
        sensor = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        pub_img = node.create_publisher(Image, "/camera2/image_raw", sensor)
        pub_info = node.create_publisher(CameraInfo, "/camera2/camera_info", sensor)
        pub_contact = node.create_publisher(Bool, "/itasc/contact", latched)
        tangents: list[Vector3Stamped] = []
        paths: list[Path] = []
        diags: list[DiagnosticArray] = []
        node.create_subscription(Vector3Stamped, "/contour/tangent", tangents.append, 10)
        node.create_subscription(Path, "/contour/path", paths.append, 10)
        node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)

        def spin_until(pred, timeout, what, publish=None):
            """Spin; ``publish`` is repeated every 0.2 s (best-effort messages right after discovery can be lost)."""
            last = [0.0]

            def step():
                if publish is not None and time.monotonic() - last[0] > 0.2:
                    publish()
                    last[0] = time.monotonic()
                executor.spin_once(timeout_sec=0.02)
                return pred()
            wait_for(step, timeout, period=0.0, what=f"{what}; node log:\n{proc.log()[-2000:]}")

        spin_until(lambda: pub_img.get_subscription_count() > 0 and pub_contact.get_subscription_count() > 0,
                   30.0, "the node's subscriptions")
        # an image before any camera_info: an error, no crash
        first = _image_msg(Image, frames[0].image, 1)
        spin_until(lambda: "camera_info" in proc.log(), 10.0, "the missing camera_info error",
                   lambda: pub_img.publish(first))

        info = CameraInfo()
        info.width, info.height = cam.width, cam.height
        info.k = [cam.fx, 0.0, cam.cx, 0.0, cam.fy, cam.cy, 0.0, 0.0, 1.0]
        info.header.frame_id = "camera2_optical_frame"
        contact = Bool()
        contact.data = True
        pub_contact.publish(contact)

        # bad images: unknown encoding and a truncated buffer
        bad = _image_msg(Image, frames[0].image, 2)
        bad.encoding = "yuv422"
        spin_until(lambda: "unsupported encoding" in proc.log(), 10.0, "the encoding error",
                   lambda: (pub_info.publish(info), pub_img.publish(bad)))
        short = _image_msg(Image, frames[0].image, 3)
        short.data = bytes(short.data)[:-7]
        spin_until(lambda: "data length" in proc.log(), 10.0, "the data length error",
                   lambda: pub_img.publish(short))
        assert proc.alive(), proc.log()

        stamps = {}
        for i, f in enumerate(frames):
            stamp = 100 + i
            stamps[stamp] = f
            pub_info.publish(info)
            pub_img.publish(_image_msg(Image, f.image, stamp))
            # ~10 Hz, as the sim's camera; the node keeps only the newest frame
            t_next = time.monotonic() + 0.1
            while time.monotonic() < t_next:
                executor.spin_once(timeout_sec=0.02)
        spin_until(lambda: len(tangents) >= len(frames) // 2, 30.0, "tangents")
        # a burst far faster than the node works: it keeps only the newest frame, so the last
        # image of the burst is the one that gets answered (stale ones are dropped, not queued)
        for k in range(20):
            pub_img.publish(_image_msg(Image, frames[-1 - k % 3].image, 200 + k))
        spin_until(lambda: any(t.header.stamp.sec == 219 for t in tangents), 30.0, "the burst's last image")
        spin_until(lambda: any(d.status and d.status[0].name == "contour_estimator" for d in diags), 10.0,
                   "diagnostics")
        assert proc.alive(), proc.log()
        got = [t for t in tangents if t.header.stamp.sec in stamps]
        assert all(t.header.stamp.sec in stamps or 200 <= t.header.stamp.sec < 220 for t in tangents)
        assert got, f"no tangent carried an image stamp: {[t.header.stamp.sec for t in tangents]}"
        for t in got:
            f = stamps[t.header.stamp.sec]
            assert t.header.frame_id == "camera2_optical_frame"
            assert -np.pi / 2 <= t.vector.x < np.pi / 2
            assert abs(np.degrees(t.vector.x - f.angle)) < 2.0, (t.vector, f.angle)
            assert abs(t.vector.y - f.curvature) < 1.0, (t.vector, f.curvature)
            assert 0.0 < t.vector.z <= 1.0
        assert paths and len(paths[-1].poses) > 10
        st = [d.status[0] for d in diags if d.status and d.status[0].name == "contour_estimator"][-1]
        values = {kv.key: kv.value for kv in st.values}
        assert int(values["bad_images"]) >= 2, values
        # every bad image counted, though the log is throttled
        assert int(values["warnings.image_encoding"]) >= 1 and int(values["warnings.image_data"]) >= 1, values
        assert values["state"] == "tracking", values

        # the falling edge of contact stops the output
        contact.data = False
        pub_contact.publish(contact)
        spin_until(lambda: "contact lost" in proc.log(), 10.0, "contact lost")
        for _ in range(20):
            executor.spin_once(timeout_sec=0.02)
        n = len(tangents)
        for _ in range(5):
            pub_img.publish(_image_msg(Image, frames[-1].image, 500))
            for _ in range(10):
                executor.spin_once(timeout_sec=0.02)
        assert len(tangents) == n
        assert proc.alive(), proc.log()

        # a seed on the workpiece (like a clicked point) initialises without contact
        pub_seed = node.create_publisher(PointStamped, "/contour/seed", 10)
        seed = PointStamped()
        seed.point.x, seed.point.y = 159.5, 120.0
        spin_until(lambda: pub_seed.get_subscription_count() > 0, 10.0, "the seed subscription")
        pub_seed.publish(seed)
        spin_until(lambda: "seed (159.5, 120.0)" in proc.log(), 10.0, "the seed")
        spin_until(lambda: any(t.header.stamp.sec >= 600 for t in tangents), 20.0, "tangents after the seed",
                   lambda: pub_img.publish(_image_msg(Image, frames[-1].image, 600 + len(tangents))))
        assert proc.alive(), proc.log()
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def test_help_exits_zero_without_ros(ros_env):
    import subprocess

    out = subprocess.run([str(VENV_BIN / "itasc-contour-estimator"), "--help"], env=ros_env,
                         capture_output=True, text=True, timeout=30)
    assert out.returncode == 0
    assert "contact_pixel" in out.stdout


def test_bad_parameter_exits_non_zero_with_a_message(ros_env):
    import subprocess

    out = subprocess.run([str(VENV_BIN / "itasc-contour-estimator"), "--ros-args", "-p", "working_distance:=-1.0"],
                         env=ros_env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert "-p working_distance:=-1.0: working_distance must be > 0, got -1.0" in out.stderr
