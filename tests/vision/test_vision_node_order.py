"""The contour estimator node initialises on the first image received after contact, however late it looks
at the images: the same images and contact give the same first estimate whether the executor looked at the
image received before contact before or after the contact itself (live and replay differ only in such
timing). The images are stamped by a clock of their own (a camera's), not the node's.

The node is made in this process and its callbacks are called directly, in the two orders.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import node_in_own_context
from fault_player import stamp_msg
from vision_synthetic import disc_image

W, H = 320, 240


def _stamped(msg, stamp: float):
    msg.header.stamp = stamp_msg(stamp)
    msg.header.frame_id = "camera2_optical_frame"
    return msg


def _image(angle_deg: float, stamp: float):
    from sensor_msgs.msg import Image

    m = Image()
    m.width, m.height, m.encoding, m.step = W, H, "rgb8", 3 * W
    m.data = disc_image(np.array([W / 2, H / 2]), 150.0, angle_deg, size=(W, H)).tobytes()
    return _stamped(m, stamp)


def _info(stamp: float):
    from sensor_msgs.msg import CameraInfo

    m = CameraInfo()
    m.width, m.height = W, H
    m.k = [257.34, 0.0, 159.5, 0.0, 257.34, 119.5, 0.0, 0.0, 1.0]
    return _stamped(m, stamp)


def _first_estimate(contact_before_looking: bool) -> tuple[float, tuple[float, float, float]]:
    """Image A is looked at before contact; image B is received before contact and looked at before it
    (``contact_before_looking`` false) or after it; image C is received after contact. Returns the first
    published estimate's image stamp [s] and (angle, curvature, confidence)."""
    from std_msgs.msg import Bool

    from itasc_contour_vision import node as vision_node

    with node_in_own_context(vision_node._make_node) as node:
        out = []
        node._publish = lambda msg, _image, e: out.append(
            (msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec, (e.angle, e.curvature, e.confidence)))
        t = 100.0  # the camera's clock, far behind the node's
        node._on_info(_info(t))
        node._on_image(_image(0.0, t))
        node._process()
        node._on_image(_image(4.0, t + 0.1))
        if not contact_before_looking:
            node._process()
        node._on_contact(Bool(data=True))
        node._process()
        assert not out, "initialised on an image received before contact"
        later = t + 0.2
        node._on_image(_image(8.0, later))
        node._process()
        assert node.estimator.initialised, node._last_error
        assert len(out) == 1
        return out[0][0] - later, out[0][1]


@pytest.mark.ros
def test_first_estimate_is_the_same_whenever_the_image_before_contact_is_looked_at() -> None:
    in_time = _first_estimate(contact_before_looking=False)
    late = _first_estimate(contact_before_looking=True)
    assert abs(in_time[0]) < 1e-6 and abs(late[0]) < 1e-6  # both on image C
    assert late[1] == in_time[1]
