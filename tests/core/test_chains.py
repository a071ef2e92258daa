"""Virtual kinematic chains: analytic pose and J_f against finite differences and closed forms."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from itasc_core.model import chains as ch


def _fd_columns(items, names, values, h=1e-6):
    base = ch.chain_pose(items, values)
    cols = []
    for n in names:
        vp, vm = dict(values), dict(values)
        vp[n] += h
        vm[n] -= h
        Tp, Tm = ch.chain_pose(items, vp), ch.chain_pose(items, vm)
        # spatial twist: T(x + h) = exp(xi h) T(x)
        cols.append((pin.log6(Tp @ ch.invert(base)).vector - pin.log6(Tm @ ch.invert(base)).vector) / (2 * h))
    return np.array(cols).T


@pytest.mark.parametrize("order", ["ZXY", "ZXZ", "XYZ", "ZYX"])
def test_euler_sets_are_orderings_of_elementary_rotations(order):
    rng = np.random.default_rng(1)
    angles = rng.uniform(-1.0, 1.0, 3)
    T = ch.chain_pose(ch.euler(order, ("a", "b", "c")), dict(zip("abc", angles, strict=True)))
    expected = Rotation.from_euler(order, angles).as_matrix()  # upper case: intrinsic (moving axes)
    np.testing.assert_allclose(T[:3, :3], expected, atol=1e-12)


def test_six_motion_feature_chain_jacobian_matches_finite_differences():
    rng = np.random.default_rng(2)
    names = ["x", "y", "z", "a", "b", "c"]
    items = [ch.Fixed(ch.invert(np.eye(4))), ch.T("x", "x"), ch.T("y", "y", -1.0), ch.T("z", "z"),
             *ch.euler("ZXY", ("a", "b", "c"))]
    for _ in range(20):
        vals = dict(zip(names, rng.uniform(-1.0, 1.0, 6), strict=True))
        T0 = pin.SE3.Random().homogeneous
        T_end, J = ch.chain_jacobian(items, names, vals, T0)
        np.testing.assert_allclose(T_end, T0 @ ch.chain_pose(items, vals), atol=1e-12)
        fd = _fd_columns([ch.Fixed(T0), *items], names, vals)
        assert np.linalg.norm(J - fd) <= 1e-6 * np.linalg.norm(J)
        assert abs(np.linalg.det(J)) > 1e-3  # away from the ZXY singularity phi = +-pi/2


def test_shared_coordinate_columns_add_and_inverse_chain_is_the_inverse():
    rng = np.random.default_rng(3)
    items = [ch.R("z", "p"), ch.T("x", "r"), ch.R("z", "p", -1.0)]
    vals = {"p": 0.7, "r": 1.3}
    _, J = ch.chain_jacobian(items, ["p", "r"], vals)
    np.testing.assert_allclose(J, _fd_columns(items, ["p", "r"], vals), rtol=1e-6, atol=1e-9)
    forward = [ch.T("z", "h"), *ch.euler("ZXZ", ("a", "b", "c"))]
    v = dict(zip("habc", rng.uniform(-1, 1, 4), strict=True))
    np.testing.assert_allclose(ch.chain_pose(ch.inverse(forward), v), ch.invert(ch.chain_pose(forward, v)),
                               atol=1e-12)


@pytest.mark.parametrize("kappa", [0.0, 1e-9, 2.5, -8.0])
def test_arc_is_exact_circle_and_its_column_matches_finite_differences(kappa):
    s = 0.4
    T = ch.arc_pose(s, kappa)
    if abs(kappa) > 1e-6:
        # start at the origin heading +x: the centre is at (0, 1/kappa)
        assert math.hypot(T[0, 3], T[1, 3] - 1 / kappa) == pytest.approx(abs(1 / kappa), rel=1e-12)
    np.testing.assert_allclose(T[:2, :2], Rotation.from_euler("z", kappa * s).as_matrix()[:2, :2], atol=1e-12)
    base = ch.Fixed(pin.SE3.Random().homogeneous)
    items = [base, ch.Arc("s", kappa), ch.R("x", "w")]
    vals = {"s": s, "w": 0.3}
    _, J = ch.chain_jacobian(items, ["s", "w"], vals)
    fd = _fd_columns(items, ["s", "w"], vals)
    assert np.linalg.norm(J - fd) <= 1e-6 * np.linalg.norm(J)
