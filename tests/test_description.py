"""The cell description: one URDF for the sim and the solver."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

from itasc_core.description.cell import (
    CellErrors,
    build_cell_urdf,
    error_matrix,
    joint_names,
    load_cell_config,
    nominal_posture,
    pose_matrix,
)

CONTRACT_FRAMES = [
    "world", "robot1_base_link", "robot1_tool0", "workpiece", "camera1_optical_frame",
    "robot2_base_link", "robot2_tool0", "ft_sensor", "probe", "camera2_optical_frame",
    "laser_distance", "laser_scanner",
]


def _model(errors: CellErrors | None = None) -> tuple[pin.Model, pin.Data]:
    model = pin.buildModelFromXML(build_cell_urdf(load_cell_config(), errors))
    return model, model.createData()


def _frame(model: pin.Model, data: pin.Data, q: np.ndarray, name: str) -> np.ndarray:
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[model.getFrameId(name)].homogeneous


def test_cell_has_contract_joints_and_frames() -> None:
    model, _ = _model()
    assert [model.names[i] for i in range(1, model.njoints)] == joint_names()
    assert joint_names() == [f"robot{r}_joint_{i}" for r in (1, 2) for i in range(1, 7)]
    for name in CONTRACT_FRAMES:
        assert model.existFrame(name), name


def test_joint_limits_are_realistic() -> None:
    model, _ = _model()
    assert np.all(model.upperPositionLimit > model.lowerPositionLimit)
    # industrial arms of this class: 1.5..6 rad/s per axis, wrist axes faster than the base
    assert np.all((model.velocityLimit > 1.0) & (model.velocityLimit < 7.0))
    root = ET.fromstring(build_cell_urdf())
    masses = [float(m.get("value")) for m in root.iter("mass")]
    assert 300 < sum(masses) < 2000


def test_nominal_posture_is_inside_limits_and_off_the_wrist_singularity() -> None:
    model, _ = _model()
    q = nominal_posture()
    assert np.all(q > model.lowerPositionLimit) and np.all(q < model.upperPositionLimit)
    assert abs(q[4]) > 0.2 and abs(q[10]) > 0.2  # joint 5 away from 0: axes 4 and 6 not aligned


def test_nominal_geometry_matches_the_task() -> None:
    """Front plane vertical and facing robot 2, probe perpendicular to it, beams parallel."""
    model, data = _model()
    q = nominal_posture()
    wp = _frame(model, data, q, "workpiece")
    probe = _frame(model, data, q, "probe")
    laser = _frame(model, data, q, "laser_distance")
    assert abs(wp[2, 2]) < 1e-9  # normal horizontal
    np.testing.assert_allclose(probe[:3, 2], -wp[:3, 2], atol=1e-3)  # into the plate
    np.testing.assert_allclose(laser[:3, 2], probe[:3, 2], atol=1e-9)  # beam parallel to the probe
    tip_in_wp = np.linalg.solve(wp, probe[:, 3])
    assert tip_in_wp[2] == pytest.approx(-0.01, abs=1e-3)  # 10 mm below the front plane


@pytest.mark.parametrize(
    "errors",
    [
        CellErrors(robot2_base=(0.02, -0.01, 0.005, 0.01, -0.02, 0.03)),
        CellErrors(workpiece=(0.0, 0.0, 0.004, 0.02, -0.015, 0.0)),
    ],
)
def test_calibration_errors_move_exactly_the_erroneous_frames(errors: CellErrors) -> None:
    nominal, nd = _model()
    true, td = _model(errors)
    q = nominal_posture()
    cfg = load_cell_config()
    base = pose_matrix(cfg["robots"]["robot2"]["base"]["xyz"], cfg["robots"]["robot2"]["base"]["rpy"])
    np.testing.assert_allclose(
        _frame(true, td, q, "robot2_base_link"), base @ error_matrix(errors.robot2_base), atol=1e-9
    )
    np.testing.assert_allclose(
        _frame(true, td, q, "workpiece"),
        _frame(nominal, nd, q, "workpiece") @ error_matrix(errors.workpiece),
        atol=1e-9,
    )
    np.testing.assert_allclose(_frame(true, td, q, "robot1_tool0"), _frame(nominal, nd, q, "robot1_tool0"))


def test_bad_error_vector_is_rejected() -> None:
    with pytest.raises(ValueError, match="6 values"):
        error_matrix([0.0, 1.0])
