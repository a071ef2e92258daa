"""Malformed inputs reach a real contour_estimator process over DDS: each is refused on arrival, counted
under its key on ``/diagnostics`` and logged once, and the node keeps taking good images.

A player in this process streams camera 2 (good images and camera_info at 10 Hz, stamped with the wall
clock, the node's clock) and, the stream paused, sends each malformed image, camera_info and seed three
times. ``/itasc/contact`` is a Bool: nothing in it can be malformed (a repeated value is no edge).
"""

from __future__ import annotations

import math
import time

import pytest
from conftest import CONFIG, VENV_BIN, wait_for
from fault_player import FaultPlayer, Row, point, stamp_msg

pytestmark = [pytest.mark.ros, pytest.mark.slow]
W, H = 320, 240


def _image(stamp: float, width: int = W, height: int = H, encoding: str = "rgb8", step: int | None = None,
           n_bytes: int | None = None):
    from sensor_msgs.msg import Image

    m = Image()
    m.header.stamp = stamp_msg(stamp)
    m.header.frame_id = "camera2_optical_frame"
    m.width, m.height, m.encoding = width, height, encoding
    m.step = width * 3 if step is None else step
    m.data = bytes(m.step * height if n_bytes is None else n_bytes)
    return m


def _info(k0: float = 257.34, k4: float = 257.34):
    from sensor_msgs.msg import CameraInfo

    m = CameraInfo()
    m.header.stamp = stamp_msg(time.time())
    m.header.frame_id = "camera2_optical_frame"
    m.width, m.height = W, H
    m.k = [k0, 0.0, 159.5, 0.0, k4, 119.5, 0.0, 0.0, 1.0]
    return m


def test_every_malformed_input_is_refused_counted_and_logged_once(launch) -> None:
    from geometry_msgs.msg import PointStamped
    from sensor_msgs.msg import CameraInfo, Image

    vision = launch([str(VENV_BIN / "itasc-contour-estimator"), "--ros-args", "--params-file",
                     str(CONFIG / "vision.yaml")], name="contour_estimator")
    player = FaultPlayer("contour_estimator", {"/camera2/image_raw": (Image, "sensor"),
                                               "/camera2/camera_info": (CameraInfo, "sensor"),
                                               "/contour/seed": (PointStamped, "reliable")})
    try:
        wait_for(lambda: player.node.count_subscribers("/camera2/image_raw") > 0
                 and player.node.count_subscribers("/contour/seed") > 0, 30,
                 what="the node's subscriptions", needs=(vision,))
        # camera 2 at 10 Hz
        player.stream(lambda: (player.send("/camera2/camera_info", _info()),
                               player.send("/camera2/image_raw", _image(time.time()))), 0.1)
        wait_for(lambda: int(player.diagnostics.get("processed", 0)) > 0, 30, what="a good image processed",
                 needs=(vision,))
        t_last = {}

        def last_good() -> None:  # a good image the node takes; the duplicates and the old ones follow it
            t_last["t"] = time.time()
            player.send("/camera2/image_raw", _image(t_last["t"]))
            time.sleep(0.2)

        nan = math.nan
        image = "/camera2/image_raw"
        rows = [
            Row("image_encoding", image, lambda: _image(time.time(), encoding="yuv422")),
            Row("image_size", image, lambda: _image(time.time(), step=10)),
            Row("image_data", image, lambda: _image(time.time(), n_bytes=W * H * 3 - 7)),
            Row("camera_info_size", image, lambda: _image(time.time(), width=160, height=120)),
            Row("image_stamp_ahead", image, lambda: _image(time.time() + 5.0)),
            Row("image_stamp_duplicate", image, lambda: _image(t_last["t"])),
            Row("image_stamp_old", image, lambda: _image(t_last["t"] - 0.3)),
            Row("camera_info_bad", "/camera2/camera_info", lambda: _info(k0=nan)),
            Row("camera_info_bad", "/camera2/camera_info", lambda: _info(k4=0.0)),
            Row("seed_not_finite", "/contour/seed", lambda: point(nan, 110.0, "camera2_optical_frame")),
            Row("seed_frame", "/contour/seed", lambda: point(159.5, 110.0, "world")),
        ]

        player.play(rows, before=lambda row: row.key in ("image_stamp_duplicate", "image_stamp_old") and last_good())
        player.wait_counted(rows, needs=(vision,))
        log = vision.log()
        for text in ("unsupported encoding 'yuv422'", "step 10 < width 320", "data length 230393",
                     "image is 160x120 but camera_info is 320x240", "ahead of the clock", "(a duplicate)",
                     "before the last one taken", "camera_info non-finite k[0] = nan", "/contour/seed x = nan",
                     "/contour/seed frame 'world'"):
            assert log.count(text) == 1, (text, log.count(text), log[-3000:])
        assert "seed (" not in log  # no refused seed initialised anything
        assert vision.alive()
        processed = int(player.diagnostics["processed"])
        wait_for(lambda: int(player.diagnostics["processed"]) > processed, 5, what="more images taken")
    finally:
        player.close()
