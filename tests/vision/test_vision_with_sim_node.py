"""End to end with the real sim bridge: its camera 2 messages feed the contour estimator node.

The cell starts in its nominal posture (the probe ~30 mm off the contour's
start, before the guarded approach), so the contour is seen below the contact
pixel: the estimate must come with the sim's image stamps, the sim's
curvature at the start of the contour, and a low confidence (the contact pixel
is not on the contour yet).
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from conftest import CONFIG, VENV_BIN, wait_for

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_contour_estimator_on_the_sim_bridge_camera(launch):
    import rclpy
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Image
    from std_msgs.msg import Bool

    from itasc_sim_bridge.workpiece import Workpiece

    sim = launch([str(VENV_BIN / "itasc-sim-bridge"), "--duration", "60", "--ros-args", "--params-file",
                  str(CONFIG / "sim.yaml"), "-p", "people_scenario:=none", "-p", "rates.camera1:=0.0",
                  "-p", "rates.scan:=0.0"], name="sim_bridge")
    vision = launch([str(VENV_BIN / "itasc-contour-estimator"), "--ros-args", "--params-file",
                     str(CONFIG / "vision.yaml"), "-p", "use_sim_time:=true"], name="contour_estimator")
    # a private context: other tests in this pytest process may use rclpy too
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("vision_sim_test", context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    try:
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        pub = node.create_publisher(Bool, "/itasc/contact", latched)
        tangents: list[Vector3Stamped] = []
        image_stamps: set[tuple[int, int]] = set()
        node.create_subscription(Vector3Stamped, "/contour/tangent", tangents.append, 10)
        node.create_subscription(
            Image, "/camera2/image_raw",
            lambda m: image_stamps.add((m.header.stamp.sec, m.header.stamp.nanosec)),
            QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT))

        def spin_until(pred, timeout, what):
            def step():
                executor.spin_once(timeout_sec=0.05)
                return pred()
            wait_for(step, timeout, period=0.0,
                     what=f"{what}\nsim:\n{sim.log()[-1500:]}\nvision:\n{vision.log()[-1500:]}")

        spin_until(lambda: len(image_stamps) >= 3, 90.0, "camera 2 images from the sim")
        msg = Bool()
        msg.data = True
        pub.publish(msg)
        spin_until(lambda: len(tangents) >= 10, 60.0, "tangents from the estimator")
        time.sleep(0.2)
        for _ in range(10):
            executor.spin_once(timeout_sec=0.02)
        assert sim.alive() and vision.alive()
        stamps = [(t.header.stamp.sec, t.header.stamp.nanosec) for t in tangents]
        assert all(s in image_stamps for s in stamps[-5:]), "tangents must carry the images' stamps"
        k_start = float(Workpiece.from_yaml(CONFIG / "workpiece.yaml").contour.curvature(0.0))
        k = np.median([t.vector.y for t in tangents[-10:]])
        assert k == pytest.approx(k_start, rel=0.25)
        assert abs(np.median([t.vector.x for t in tangents[-10:]])) < np.radians(10.0)
        assert max(t.vector.z for t in tangents[-10:]) < 0.2  # the contact pixel is ~45 px off the contour
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
