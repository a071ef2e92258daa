"""The sim bridge with another cell description: the camera cell (config/cells/camera_cell.yaml).

Each part of the paper's cell is there only if the cell describes it: this cell has one 7-DOF arm, a
camera on its flange and a laser scanner, and no workpiece, probe, F/T or laser distance sensor.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import wait_for

from itasc_core.description.cell import joint_names, load_cell_config, nominal_posture
from itasc_sim_bridge.config import camera_rates, cell_cameras, load_sim_config, merge
from itasc_sim_bridge.scene import Scene

ROOT = Path(__file__).resolve().parents[2]
CELL = ROOT / "config" / "cells" / "camera_cell.yaml"
SIM_PARAMS = ROOT / "config" / "sim_camera_cell.yaml"


def test_the_cells_cameras_are_named_by_their_optical_frames():
    assert cell_cameras(load_cell_config()) == ["camera1", "camera2"]
    cfg = load_cell_config(CELL)
    assert cell_cameras(cfg) == ["camera"]
    assert camera_rates(load_cell_config()) == {}  # the paper's cameras have their rates in DEFAULTS
    assert list(camera_rates(cfg)) == ["rates.camera"]
    assert joint_names(cfg) == [f"arm_joint_{i}" for i in range(1, 8)]
    assert nominal_posture(cfg).shape == (7,)


def test_sim_params_of_the_camera_cell_load_with_its_camera_rate():
    prm = load_sim_config(SIM_PARAMS)
    assert prm["rates.camera"] == 0.0 and prm["people_scenario"] == "camera_walk"
    assert len(prm["acceleration_limits"]) == 7
    with pytest.raises(ValueError, match="unknown sim parameter"):
        merge({"rates.camera": 5.0})  # not a camera of the paper's cell


def test_the_scene_has_only_the_parts_the_cell_describes():
    with Scene(load_sim_config(SIM_PARAMS), environment=False) as scene:
        assert scene.joint_names == joint_names(load_cell_config(CELL))
        assert scene.workpiece is None and scene.ft is None and scene.laser is None
        assert scene.scanner is not None and list(scene.cameras) == ["camera"]
        for read in (scene.ft_wrench, scene.laser_range):
            with pytest.raises(LookupError, match="has no"):
                read()
        # the camera looks along -y at the walker, who is in its image while passing in front of the arm
        scene.step(2600)
        cam = scene.frame_pose("camera_optical_frame")
        assert cam[:3, 2] @ [0.0, -1.0, 0.0] > 0.99
        head = scene.head_positions()[0]
        u, v = scene.cameras["camera"].project(cam, head)
        assert 0 <= u < 320 and 0 <= v < 240
        # the scanner sees the walker's legs in front of it
        ranges = scene.scan()
        scanner = scene.frame_pose("laser_scanner")
        d = np.hypot(*(head[:2] - scanner[:2, 3]))
        assert np.sum(np.abs(ranges - d) < 0.3) >= 4
        scene.command(np.full(7, 0.1))
        scene.step(100)
        assert np.allclose(scene.joints.q - nominal_posture(load_cell_config(CELL)), 0.01, atol=2e-3)


def test_calibration_errors_for_parts_the_cell_lacks_are_refused():
    prm = load_sim_config(SIM_PARAMS)
    with pytest.raises(ValueError, match="no robot 2"):
        Scene({**prm, "calibration.robot2_base": [0.01, 0, 0, 0, 0, 0]}, environment=False, people=False)
    with pytest.raises(ValueError, match="no workpiece"):
        Scene({**prm, "calibration.workpiece": [0, 0, 0.002, 0, 0, 0]}, environment=False, people=False)


@pytest.mark.ros
def test_the_node_publishes_no_topic_of_an_absent_part(launch):
    """The camera cell's sim bridge: joint states, scan, /camera/*, no F/T, laser distance or contour."""
    import rclpy
    from rclpy.node import Node

    sim = launch([str(Path(sys.executable).parent / "itasc-sim-bridge"), "--ros-args", "--params-file",
                  str(SIM_PARAMS), "-p", "rates.camera:=2.0"], name="sim_camera_cell")
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = Node("camera_cell_probe", context=ctx)
    try:
        def topics() -> set[str]:
            return {name for name, _ in node.get_topic_names_and_types()}

        wait_for(lambda: {"/joint_states", "/scan", "/camera/image_raw", "/camera/camera_info"} <= topics(),
                 60.0, what="the camera cell's topics", needs=(sim,))
        time.sleep(1.0)  # discovery of the rest
        absent = {"/ft_sensor/wrench", "/laser_distance/range", "/sim/ground_truth/contour", "/camera1/image_raw",
                  "/camera2/image_raw"}
        assert not absent & topics()
        assert sim.alive(), sim.log()
    finally:
        node.destroy_node()
        ctx.try_shutdown()

