"""The estimator on synthetic images of known curves, the tracker and the node's pure helpers."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from vision_synthetic import BACKGROUND, PLATE, disc_image

from itasc_contour_vision.estimator import CameraModel, ContourEstimator, EstimatorParams, ProbeOcclusion
from itasc_contour_vision.node import ImageError, camera_from_info, image_to_array

CAM = CameraModel.from_fov(320, 240, 50.0)
CONTACT = CAM.project(np.array([0.0, -0.045, 0.175]))
WD = 0.175


def _estimator(**kw) -> ContourEstimator:
    return ContourEstimator(CAM, EstimatorParams(contact_pixel=tuple(CONTACT), working_distance=WD, **kw))


@pytest.mark.parametrize("radius_px,angle_deg", [(250.0, 0.0), (150.0, 12.0), (600.0, -8.0), (4000.0, 5.0)])
def test_tangent_and_curvature_of_a_disc(radius_px, angle_deg):
    img = disc_image(CONTACT, radius_px, angle_deg)
    est = _estimator()
    assert est.initialise(img)
    e = est.update(img)
    assert e is not None
    assert np.degrees(e.angle) == pytest.approx(angle_deg, abs=0.5)
    kappa = (1.0 / radius_px) * CAM.focal / WD  # a disc is convex everywhere
    assert e.curvature == pytest.approx(kappa, abs=max(0.1 * kappa, 0.3))
    assert 0.3 < e.confidence <= 1.0
    assert np.linalg.norm(e.contact_point - CONTACT) < 2.0


def test_concave_contour_gives_negative_curvature():
    # the plate everywhere except a background disc above the contact: the edge bends away
    # from the material there (concave)
    ss = 8
    big = np.zeros((240 * ss, 320 * ss, 3), np.uint8)
    big[:] = PLATE
    c = CONTACT - np.array([0.0, 300.0])
    cv2.circle(big, (int(round((c[0] + 0.5) * ss - 0.5)), int(round((c[1] + 0.5) * ss - 0.5))), 300 * ss,
               BACKGROUND, -1)
    img = cv2.resize(big, (320, 240), interpolation=cv2.INTER_AREA)
    est = _estimator()
    assert est.initialise(img)
    e = est.update(img)
    kappa = (1.0 / 300.0) * CAM.focal / WD
    assert e.curvature == pytest.approx(-kappa, abs=0.15 * kappa)


def test_tracking_follows_a_moving_contour_without_reinitialising():
    est = _estimator()
    assert est.initialise(disc_image(CONTACT, 300.0, 0.0))
    for k in range(1, 15):
        angle = 0.8 * k  # the contour turns in the image by 0.8 deg a frame
        e = est.update(disc_image(CONTACT, 300.0, angle))
        assert e is not None
        assert np.degrees(e.angle) == pytest.approx(angle, abs=0.6)
    assert est.reinit_count == 0


def test_reinitialises_when_the_contour_jumps():
    est = _estimator()
    assert est.initialise(disc_image(CONTACT, 300.0, 0.0))
    # a very different view: the old spline finds no edge, the estimator segments again
    outputs = [est.update(disc_image(CONTACT, 120.0, 25.0)) for _ in range(6)]
    assert est.reinit_count >= 1
    assert outputs[-1] is not None and np.degrees(outputs[-1].angle) == pytest.approx(25.0, abs=1.0)


def test_no_output_before_initialisation_and_wrong_sizes_are_rejected():
    est = _estimator()
    assert est.update(disc_image(CONTACT, 300.0, 0.0)) is None
    with pytest.raises(ValueError):
        est.initialise(np.zeros((100, 100, 3), np.uint8))


def test_probe_mask_covers_the_probe_and_not_the_plate():
    occ = ProbeOcclusion().mask(CAM)
    axis_px = CAM.project(np.array([0.0, -0.055, 0.175]))
    assert occ[int(axis_px[1]), int(axis_px[0])]
    assert occ[0, int(axis_px[0])]  # the probe runs out of the top of the image
    assert not occ[int(CONTACT[1]) + 10, int(CONTACT[0])]  # the plate below the contact is free


def test_image_conversion_encodings_and_errors():
    rgb = np.random.default_rng(0).integers(0, 255, (4, 5, 3), dtype=np.uint8)
    assert np.array_equal(image_to_array("rgb8", 4, 5, 15, rgb.tobytes()), rgb)
    assert np.array_equal(image_to_array("bgr8", 4, 5, 15, rgb[..., ::-1].tobytes()), rgb)
    # row padding (step > width * 3) is dropped
    padded = np.concatenate([rgb.reshape(4, 15), np.zeros((4, 1), np.uint8)], axis=1)
    assert np.array_equal(image_to_array("rgb8", 4, 5, 16, padded.tobytes()), rgb)
    mono = rgb[..., 0].copy()
    assert np.array_equal(image_to_array("mono8", 4, 5, 5, mono.tobytes()), mono)
    with pytest.raises(ImageError, match="encoding"):
        image_to_array("rgba8", 4, 5, 20, bytes(80))
    with pytest.raises(ImageError, match="data length"):
        image_to_array("rgb8", 4, 5, 15, bytes(59))
    with pytest.raises(ImageError, match="step"):
        image_to_array("rgb8", 4, 5, 10, bytes(40))
    with pytest.raises(ValueError):
        camera_from_info([0.0] * 9, 320, 240)
    cam = camera_from_info([257.3, 0, 159.5, 0, 257.3, 119.5, 0, 0, 1], 320, 240)
    assert (cam.fx, cam.cy) == (257.3, 119.5)
