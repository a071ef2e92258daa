"""ROS 2 node of the vision contour estimator (docs/design.md).

In: ``/camera2/image_raw`` (rgb8, bgr8; mono8 degraded), ``/camera2/camera_info``,
``/itasc/contact`` (latched Bool: initialise on the first image received after
its rising edge, stop on its falling edge), ``/contour/seed`` (PointStamped,
x = u, y = v: initialise there).
Out: ``/contour/tangent`` (Vector3Stamped: x angle, y curvature 1/m, z
confidence; the image's stamp), ``/contour/path`` (the spline in pixels),
``/contour/debug_image``, ``/diagnostics``.

Only the newest image is kept (depth-1 subscription, processed from a timer):
when processing is slower than the camera the node drops stale frames rather
than queueing them. All the vision is in :mod:`.estimator`; this file converts
messages and parameters.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from itasc_core.nodes.shell import COUNT, NON_NEGATIVE, POSITIVE, UNIT_INTERVAL, stamp_fault
from itasc_core.nodes.shell import parameter_help as shell_parameter_help

from .estimator import CameraModel, ContourEstimate, ContourEstimator, EstimatorParams, ProbeOcclusion

ENCODINGS = {"rgb8": 3, "bgr8": 3, "mono8": 1}


class ImageError(ValueError):
    """An image message that cannot be used: ``key`` names the kind of fault, the text says what to fix."""

    def __init__(self, key: str, text: str):
        """``key``: the fault's name on /diagnostics (``image_encoding``, ``image_size``, ``image_data``)."""
        super().__init__(text)
        self.key = key


class ParameterError(ValueError):
    """A parameter the node cannot start with (the text says what to fix)."""


def check_parameters(contact_pixel: list[float], seed_pixel: list[float], working_distance: float,
                     probe_axis: list[float], probe_radius: float, probe_depth_range: list[float]) -> None:
    """Raise :class:`ParameterError` for values the estimator cannot work with."""
    for name, px in (("contact_pixel", contact_pixel), ("seed_pixel", seed_pixel)):
        if len(px) != 2 or not all(np.isfinite(px)):
            raise ParameterError(f"{name} must be [u, v] in pixels ([-1, -1] for the default), got {list(px)}")
    if not (np.isfinite(working_distance) and working_distance > 0):
        raise ParameterError(f"working_distance must be > 0 m (camera 2 to the front plane), got {working_distance}")
    if probe_radius > 0:
        if len(probe_axis) != 2 or not all(np.isfinite(probe_axis)):
            raise ParameterError(f"probe_axis must be [x, y] in m in camera2_optical_frame, got {list(probe_axis)}")
        if len(probe_depth_range) != 2 or not 0 < probe_depth_range[0] < probe_depth_range[1]:
            raise ParameterError(f"probe_depth_range must be [near, far] with 0 < near < far (m), "
                                 f"got {list(probe_depth_range)}")


def check_image(encoding: str, height: int, width: int, step: int, n_bytes: int) -> None:
    """Raise :class:`ImageError` unless an image's fields (``n_bytes``: the data's length) describe a usable
    image."""
    if encoding not in ENCODINGS:
        raise ImageError("image_encoding", f"unsupported encoding {encoding!r}: publish rgb8, bgr8 or mono8")
    ch = ENCODINGS[encoding]
    if height <= 0 or width <= 0:
        raise ImageError("image_size", f"empty image {width}x{height}")
    if step < width * ch:
        raise ImageError("image_size", f"step {step} < width {width} x {ch} bytes per pixel")
    if n_bytes != height * step:
        raise ImageError("image_data", f"data length {n_bytes} != height {height} x step {step}")


def image_to_array(encoding: str, height: int, width: int, step: int, data: bytes) -> np.ndarray:
    """A sensor_msgs/Image's fields -> RGB (HxWx3) or intensity (HxW) uint8 array; :class:`ImageError` when
    :func:`check_image` refuses them."""
    check_image(encoding, height, width, step, len(data))
    ch = ENCODINGS[encoding]
    buf = np.frombuffer(data, dtype=np.uint8).reshape(height, step)[:, : width * ch]
    if ch == 1:
        return np.ascontiguousarray(buf)
    img = buf.reshape(height, width, 3)
    return np.ascontiguousarray(img[..., ::-1] if encoding == "bgr8" else img)


def camera_from_info(k: list[float] | np.ndarray, width: int, height: int) -> CameraModel:
    """The camera model of a camera_info's ``k`` (row-major 3x3 intrinsics, px) and image size [px];
    ``ValueError`` naming the field and value when they are unusable."""
    k = np.asarray(k, dtype=np.float64).reshape(-1)
    if k.size != 9:
        raise ValueError(f"camera_info k has {k.size} values, not 9")
    bad = [f"k[{i}] = {v}" for i, v in enumerate(k) if not np.isfinite(v)]
    if bad:
        raise ValueError(f"camera_info non-finite {', '.join(bad)}")
    if k[0] <= 0 or k[4] <= 0:
        raise ValueError(f"camera_info focal lengths fx = k[0] = {k[0]}, fy = k[4] = {k[4]}: both must be > 0 px")
    if width <= 0 or height <= 0:
        raise ValueError(f"camera_info image size {width}x{height}")
    return CameraModel(int(width), int(height), float(k[0]), float(k[4]), float(k[2]), float(k[5]))


#: every ROS parameter the node declares: name -> (default, unit, what it is); ``--help`` prints this table
#: and config/vision.yaml lists every name (a test checks both)
PARAMETERS: dict[str, tuple[object, str, str]] = {
    "contact_pixel": ([-1.0, -1.0], "px", "[u, v] of the contact point in camera 2's image ([-1, -1]: the centre)"),
    "seed_pixel": ([-1.0, -1.0], "px", "[u, v] of a point on the workpiece to initialise from "
                   "([-1, -1]: below the contact pixel)"),
    "working_distance": (0.175, "m", "camera 2 to the front plane: the curvature's metric scale"),
    "probe_axis": ([0.0, -0.055], "m", "[x, y] where the probe axis crosses the front plane, optical frame"),
    "probe_radius": (0.01, "m", "the probe's radius for its image mask (0: no probe mask)"),
    "probe_depth_range": ([0.02, 0.175], "m", "[near, far] depths over which the probe is seen"),
    "knot_spacing_fraction": (0.1, "image widths", "spacing of the tracking knots"),
    "curvature_knot_fraction": (0.2, "image widths", "spacing of the curvature spline's knots"),
    "min_quality": (0.35, "0..1", "tracking quality below which a frame counts as lost (3 lost: re-initialise)"),
    "publish_debug_image": (True, "bool", "draw /contour/debug_image while someone subscribes"),
    "process_period": (0.01, "s", "how often the newest image is looked at (older ones are dropped)"),
    "retry_frames": (10, "frames", "in contact without a contour: try to initialise again this often"),
    "image_timeout": (1.0, "s", "without an image this long /diagnostics warns"),
    "max_stamp_ahead": (0.5, "s", "an image stamped further ahead of the node's clock is refused"),
}
#: the values the node's numbers may take (:func:`~itasc_core.nodes.shell.descriptor`; ints for integers)
BOUNDS: dict[str, tuple] = {
    "working_distance": POSITIVE, "probe_radius": NON_NEGATIVE, "knot_spacing_fraction": (POSITIVE[0], 1.0),
    "curvature_knot_fraction": (POSITIVE[0], 1.0), "min_quality": UNIT_INTERVAL, "process_period": POSITIVE,
    "retry_frames": COUNT, "image_timeout": POSITIVE, "max_stamp_ahead": NON_NEGATIVE,
}


def parameter_help() -> str:
    """The ``--help`` table of :data:`PARAMETERS`: name, default, unit, meaning."""
    return shell_parameter_help(
        PARAMETERS, "ROS parameters (--ros-args -p NAME:=VALUE, or --params-file config/vision.yaml):")


def _parser() -> argparse.ArgumentParser:
    """The node's own options: ``--help`` only; the rest is ROS parameters."""
    return argparse.ArgumentParser(
        prog="contour_estimator",
        allow_abbrev=False,
        description="iTASC vision contour estimator (camera 2): tangent and curvature of the workpiece "
        "contour at the contact pixel, from cue integration, flood fill, a natural cubic spline and "
        "knot tracking with an ISEF edge detector.",
        epilog=parameter_help(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``contour_estimator``: run the node until Ctrl-C; ``argv`` default ``sys.argv[1:]``.

    Returns the exit status: 0, or 2 for an unknown option or a parameter the
    estimator cannot start with (the message says what to fix).
    """
    from itasc_core.nodes.shell import run

    return run(_make_node, argv, _parser())


def _make_node():
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import PointStamped, PoseStamped, Vector3Stamped
    from nav_msgs.msg import Path
    from rclpy.node import Node
    from sensor_msgs.msg import CameraInfo, Image
    from std_msgs.msg import Bool

    from itasc_core.nodes.shell import OVERRIDABLE, Throttle, descriptor, qos

    sensor_in = qos("sensor", depth=1)  # only the newest image is kept
    sensor_out = qos("sensor")
    reliable = qos("reliable")
    latched = qos("latched")

    class ContourEstimatorNode(Node):
        def __init__(self) -> None:
            super().__init__("contour_estimator")
            def d(name: str):  # every one read at start-up: a change while it runs is refused
                return self.declare_parameter(name, PARAMETERS[name][0], descriptor(bounds=BOUNDS.get(name)))

            self.p_contact = d("contact_pixel").value
            self.p_seed = d("seed_pixel").value
            self.p_wd = float(d("working_distance").value)
            self.p_axis = d("probe_axis").value
            self.p_radius = float(d("probe_radius").value)
            self.p_depths = d("probe_depth_range").value
            self.p_knots = float(d("knot_spacing_fraction").value)
            self.p_curv = float(d("curvature_knot_fraction").value)
            self.p_minq = float(d("min_quality").value)
            self.p_debug = bool(d("publish_debug_image").value)
            period = float(d("process_period").value)
            self.p_retry = max(1, int(d("retry_frames").value))
            self.p_timeout = float(d("image_timeout").value)
            self.p_ahead = float(d("max_stamp_ahead").value)
            try:
                check_parameters(self.p_contact, self.p_seed, self.p_wd, self.p_axis, self.p_radius, self.p_depths)
            except ParameterError as exc:
                raise SystemExit(f"contour_estimator: {exc}") from None
            # ROS 2's standard qos_overrides.<topic>.<publisher|subscription>.* parameters, e.g. a
            # transient-local /contour/tangent that a recorder discovered late still receives in full
            overridable = OVERRIDABLE
            self.pub_tangent = self.create_publisher(Vector3Stamped, "/contour/tangent", reliable,
                                                     qos_overriding_options=overridable)
            self.pub_path = self.create_publisher(Path, "/contour/path", reliable)
            self.pub_debug = self.create_publisher(Image, "/contour/debug_image", sensor_out)
            self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", reliable)
            self.create_subscription(Image, "/camera2/image_raw", self._on_image, sensor_in,
                                     qos_overriding_options=overridable)
            self.create_subscription(CameraInfo, "/camera2/camera_info", self._on_info, sensor_in,
                                     qos_overriding_options=overridable)
            self.create_subscription(Bool, "/itasc/contact", self._on_contact, latched)
            self.create_subscription(PointStamped, "/contour/seed", self._on_seed, reliable)
            self.create_timer(max(period, 1e-3), self._process)
            self.create_timer(1.0, self._publish_diagnostics)
            self._latest: Image | None = None
            self._info: CameraInfo | None = None
            self._camera: CameraModel | None = None
            self.estimator: ContourEstimator | None = None
            self._contact = False
            # the image received before contact but not looked at when contact came: a frame seen while idle
            self._before_contact: Image | None = None
            # False: nothing pending; None: initialise from the configured seed; (u, v): from that pixel
            self._pending_init: tuple[float, float] | None | bool = False
            self.stats = dict(received=0, processed=0, dropped=0, published=0, bad_images=0, reinit=0)
            self._step_times: list[float] = []
            self._last_error = ""
            self._last_quality = 0.0
            self._last_image_wall = None
            self._last_image_stamp: float | None = None  # of the last image taken [s]
            self._image_frame = "camera2_optical_frame"  # of the last image taken: a seed's frame
            self._idle_frames = 0
            self.throttle = Throttle(self.get_logger(), period=2.0)

        def start(self) -> None:
            """Called by the node shell once the parameters are checked."""
            self.get_logger().info("contour estimator ready: waiting for /itasc/contact or /contour/seed")

        # -- inputs --------------------------------------------------------------------
        def _on_image(self, msg: Image) -> None:
            self.stats["received"] += 1
            try:
                check_image(msg.encoding, msg.height, msg.width, msg.step, len(msg.data))
            except ImageError as exc:
                self._refuse_image(exc.key, str(exc))
                return
            info = self._camera_info_size()
            if info is not None and info != (msg.width, msg.height):
                self._refuse_image("camera_info_size", f"image is {msg.width}x{msg.height} but camera_info is "
                                   f"{info[0]}x{info[1]}")
                return
            stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            fault = stamp_fault(stamp, self._last_image_stamp, self.get_clock().now().nanoseconds * 1e-9,
                                self.p_ahead)
            if fault is not None:
                self._refuse_image(f"image_{fault[0]}", fault[1])
                return
            self._last_image_stamp = stamp
            if msg.header.frame_id:
                self._image_frame = msg.header.frame_id
            if self._latest is not None:
                # never processed: a newer frame replaced it (frames the depth-1 DDS reader itself
                # overwrote while a callback ran are not seen here at all)
                self.stats["dropped"] += 1
            self._latest = msg
            self._last_image_wall = time.monotonic()

        def _refuse_image(self, key: str, text: str) -> None:
            """Count and log (throttled per ``key``) an image that is not taken."""
            self.stats["bad_images"] += 1
            self._error(key, f"/camera2/image_raw: {text}: ignored")

        def _camera_info_size(self) -> tuple[int, int] | None:
            """``(width, height)`` [px] of the last camera_info taken, if it gives one."""
            if self._info is None or not (self._info.width and self._info.height):
                return None
            return int(self._info.width), int(self._info.height)

        def _on_info(self, msg: CameraInfo) -> None:
            try:
                camera_from_info(msg.k, msg.width or 1, msg.height or 1)  # 0 x 0: the images' own size
            except ValueError as exc:
                self._error("camera_info_bad", f"/camera2/camera_info: {exc}: ignored, the last good one stays")
                return
            self._info = msg

        def _on_contact(self, msg: Bool) -> None:
            value = bool(msg.data)
            if value and not self._contact:
                self.get_logger().info("contact established: initialising the contour on the next image")
                self._pending_init = None  # initialise from the configured seed
                self._before_contact = self._latest
            elif not value and self._contact:
                self.get_logger().info("contact lost: contour estimate stopped")
                self._pending_init = False
                if self.estimator is not None:
                    self.estimator.reset()
            self._contact = value

        def _on_seed(self, msg: PointStamped) -> None:
            u, v = float(msg.point.x), float(msg.point.y)
            if not (np.isfinite(u) and np.isfinite(v)):
                self._error("seed_not_finite", f"/contour/seed x = {u}, y = {v}: not finite; ignored (send x = u, "
                            "y = v in pixels)")
                return
            if msg.header.frame_id not in ("", self._image_frame):
                self._error("seed_frame", f"/contour/seed frame '{msg.header.frame_id}': pixels of "
                            f"'{self._image_frame}' expected; ignored")
                return
            cam = self._camera
            if cam is not None and not (0 <= u < cam.width and 0 <= v < cam.height):
                self._error("seed_outside_image",
                            f"seed ({u:.1f}, {v:.1f}) is outside the {cam.width}x{cam.height} image")
                return
            self.get_logger().info(f"seed ({u:.1f}, {v:.1f}): initialising on the next image")
            self._pending_init = (u, v)

        def _error(self, key: str, text: str) -> None:
            """Log ``text`` throttled per ``key`` (a kind of problem); it is the diagnostics' last error."""
            self._last_error = text
            self.throttle.error(key, text)

        # -- processing --------------------------------------------------------------
        def _params_for(self, cam: CameraModel) -> EstimatorParams:
            def pixel(p):
                p = [float(x) for x in p]
                return (p[0], p[1]) if len(p) == 2 and p[0] >= 0 and p[1] >= 0 else None

            occ = None
            if self.p_radius > 0 and len(self.p_axis) == 2 and len(self.p_depths) == 2:
                occ = ProbeOcclusion(axis_xy=(float(self.p_axis[0]), float(self.p_axis[1])),
                                     radius=self.p_radius,
                                     depth_range=(float(self.p_depths[0]), float(self.p_depths[1])))
            return EstimatorParams(working_distance=self.p_wd, contact_pixel=pixel(self.p_contact),
                                   seed_pixel=pixel(self.p_seed), occlusion=occ,
                                   knot_spacing_fraction=self.p_knots, curvature_knot_fraction=self.p_curv,
                                   min_quality=self.p_minq)

        def _ensure_estimator(self, msg: Image) -> bool:
            if self._info is None:
                self._error("no_camera_info",
                            "no /camera2/camera_info received yet: the curvature needs the intrinsics")
                return False
            try:
                cam = camera_from_info(self._info.k, self._info.width or msg.width,
                                       self._info.height or msg.height)
            except ValueError as exc:
                self._error("bad_camera_info", str(exc))
                return False
            if (cam.width, cam.height) != (msg.width, msg.height):
                self._error("camera_info_size",
                            f"camera_info is {cam.width}x{cam.height} but the image is {msg.width}x{msg.height}")
                return False
            if self._camera != cam or self.estimator is None:
                keep = self.estimator is not None and self.estimator.initialised
                self._camera = cam
                self.estimator = ContourEstimator(cam, self._params_for(cam))
                if keep:
                    self._pending_init = None  # new intrinsics: segment again
            return True

        def _process(self) -> None:
            msg = self._latest
            if msg is None:
                return
            self._latest = None
            try:
                image = image_to_array(msg.encoding, msg.height, msg.width, msg.step, bytes(msg.data))
            except ImageError as exc:  # checked on arrival already
                self._refuse_image(exc.key, str(exc))
                return
            if not self._ensure_estimator(msg):
                return
            est = self.estimator
            t0 = time.perf_counter()
            estimate: ContourEstimate | None = None
            before_contact, self._before_contact = msg is self._before_contact, None
            try:
                if before_contact and self._pending_init is None:
                    # received before contact but looked at after it (a busy executor): the motion cue's
                    # reference, so that live and replay initialise on the same image
                    est.observe(image)
                elif self._pending_init is not False:
                    seed = self._pending_init
                    self._pending_init = False
                    self._idle_frames = 0
                    if est.initialise(image, seed if isinstance(seed, tuple) else None):
                        self.get_logger().info(
                            f"contour initialised (threshold {est.segmentation.threshold:.2f}, "
                            f"{len(est.spline.knots)} knots)")
                        estimate = est.current_estimate(reinitialised=True)
                    else:
                        self._error("init_failed", "initialisation failed (no segment from the seed pixel); "
                                    "send a seed on the workpiece to /contour/seed")
                elif est.initialised:
                    before = est.reinit_count
                    estimate = est.update(image)
                    self.stats["reinit"] += est.reinit_count - before
                else:
                    est.observe(image)
                    # in contact but lost (a failed segmentation): try again every few frames
                    self._idle_frames += 1
                    if self._contact and self._idle_frames % self.p_retry == 0:
                        self._pending_init = None
            except Exception as exc:  # noqa: BLE001 - a bad frame must never take the node down
                self._error("estimator_failed",
                            f"contour estimator failed on this frame ({type(exc).__name__}: {exc}); "
                            "segmenting again on the next one")
                self._pending_init = None if est.initialised else False
                est.reset()
                return
            self._step_times.append(time.perf_counter() - t0)
            self.stats["processed"] += 1
            if estimate is None:
                return
            if not np.all(np.isfinite([estimate.angle, estimate.curvature, estimate.confidence])):
                self._error("non_finite_estimate", "non-finite contour estimate dropped")
                return
            self._last_quality = estimate.quality
            self._publish(msg, image, estimate)

        def _publish(self, msg: Image, image: np.ndarray, e: ContourEstimate) -> None:
            frame = msg.header.frame_id or "camera2_optical_frame"
            out = Vector3Stamped()
            out.header.stamp = msg.header.stamp
            out.header.frame_id = frame
            out.vector.x, out.vector.y, out.vector.z = float(e.angle), float(e.curvature), float(e.confidence)
            self.pub_tangent.publish(out)
            self.stats["published"] += 1
            path = Path()
            path.header = out.header
            for u, v in e.path:
                ps = PoseStamped()
                ps.header = out.header
                ps.pose.position.x, ps.pose.position.y = float(u), float(v)
                ps.pose.orientation.w = 1.0
                path.poses.append(ps)
            self.pub_path.publish(path)
            if self.p_debug and self.pub_debug.get_subscription_count() > 0:
                dbg = self.estimator.debug_image(image, e)
                im = Image()
                im.header = out.header
                im.height, im.width = dbg.shape[:2]
                im.encoding = "rgb8"
                im.step = im.width * 3
                im.data = dbg.tobytes()
                self.pub_debug.publish(im)

        def _publish_diagnostics(self) -> None:
            arr = DiagnosticArray()
            arr.header.stamp = self.get_clock().now().to_msg()
            st = DiagnosticStatus()
            st.name = "contour_estimator"
            st.hardware_id = "camera2"
            est = self.estimator
            tracking = est is not None and est.initialised
            stale = self._last_image_wall is None or time.monotonic() - self._last_image_wall > self.p_timeout
            if self._last_error and not tracking:
                st.level, st.message = DiagnosticStatus.ERROR, self._last_error
            elif stale:
                st.level, st.message = DiagnosticStatus.WARN, "no recent image on /camera2/image_raw"
            elif not tracking:
                st.level, st.message = DiagnosticStatus.WARN, "waiting for contact or a seed"
            else:
                st.level, st.message = DiagnosticStatus.OK, "tracking"
            times = np.array(self._step_times[-100:]) * 1e3 if self._step_times else np.zeros(1)
            values = dict(self.stats)
            values.update(state="tracking" if tracking else "idle", quality=f"{self._last_quality:.3f}",
                          step_ms_mean=f"{times.mean():.1f}", step_ms_max=f"{times.max():.1f}",
                          last_error=self._last_error)
            values.update(self.throttle.diagnostics())
            st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
            arr.status = [st]
            self.pub_diag.publish(arr)
            self._step_times = self._step_times[-100:]

    return ContourEstimatorNode()


if __name__ == "__main__":
    sys.exit(main())
