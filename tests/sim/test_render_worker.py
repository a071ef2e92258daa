"""The render process draws what the sim's own scene would: same cell, same people at the same time."""

from __future__ import annotations

import time

import numpy as np
import pytest

from itasc_sim_bridge.render_worker import RenderWorker
from itasc_sim_bridge.scene import Scene

pytestmark = pytest.mark.exclusive  # a stop within seconds of wall time

PARAMS = {"camera.noise_std": 0.0, "calibration.robot2_base": [0.004, -0.012, 0.006, 0.0, 0.0, 0.008]}


def _wait(worker: RenderWorker, timeout: float = 60.0) -> tuple[int, np.ndarray]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        done = worker.poll(0.05)
        if done is not None:
            return done
    raise AssertionError("no frame")


def test_a_frame_from_the_render_process_equals_the_scenes_own_render() -> None:
    with Scene(PARAMS) as scene, RenderWorker(scene.params, "camera1") as worker:
        deadline = time.monotonic() + 60.0
        while not worker.ready:
            assert time.monotonic() < deadline, "render process did not start"
            time.sleep(0.05)
        q = scene.joints.q.copy()
        q[0] += 0.3  # robot 1 turned: camera 1 looks elsewhere
        for step_count in (4000, 9000):  # people at two times: they walk
            scene.step_count = step_count
            scene.set_joint_positions(q)
            expected = scene.render("camera1")
            assert worker.submit(step_count, q)
            assert not worker.submit(step_count + 1, q)  # the last frame is still being rendered: dropped
            got_step, img = _wait(worker)
            assert got_step == step_count
            np.testing.assert_array_equal(img, expected)
        assert worker.dropped == 2
        assert not np.array_equal(*(_render_at(scene, q, k) for k in (4000, 9000)))  # the frames differ


def _render_at(scene: Scene, q: np.ndarray, step_count: int) -> np.ndarray:
    scene.step_count = step_count
    scene.set_joint_positions(q)
    return scene.render("camera1")


def test_a_bad_camera_is_reported() -> None:
    with RenderWorker({}, "camera9") as worker:
        with pytest.raises(RuntimeError, match="camera9"):
            deadline = time.monotonic() + 60.0
            while not worker.ready and time.monotonic() < deadline:
                time.sleep(0.05)


def test_it_stops_promptly_with_a_frame_still_in_flight() -> None:
    worker = RenderWorker({"camera.noise_std": 0.0}, "camera2")
    deadline = time.monotonic() + 60.0
    while not worker.ready:
        assert time.monotonic() < deadline, "render process did not start"
        time.sleep(0.05)
    assert worker.submit(100, np.zeros(12))  # never polled: the frame waits in the pipe
    time.sleep(0.5)
    t0 = time.monotonic()
    worker.close(timeout=5.0)
    assert time.monotonic() - t0 < 3.0 and not worker.alive
