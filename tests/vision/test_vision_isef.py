"""ISEF (Shen-Castan) edge detector: the filter, the band-limited Laplacian, zero crossings, thresholds."""

from __future__ import annotations

import numpy as np
import pytest

from itasc_contour_vision.isef import band_limited_laplacian, isef_edges, isef_smooth, zero_crossings_1d


def test_isef_impulse_response_is_the_symmetric_exponential():
    b = 0.6
    x = np.zeros(101)
    x[50] = 1.0
    y = isef_smooth(x, b)
    n = np.arange(101) - 50
    expected = (1 - b) / (1 + b) * b ** np.abs(n)
    assert np.allclose(y, expected, atol=1e-6)
    assert y.sum() == pytest.approx(1.0, abs=1e-5)


def test_isef_keeps_a_constant_image_constant_and_is_separable():
    img = np.full((30, 40), 0.7, dtype=np.float32)
    assert np.allclose(isef_smooth(img, 0.5), 0.7, atol=1e-5)
    rng = np.random.default_rng(0)
    a = rng.random((25, 35)).astype(np.float32)
    # the 2D filter of a rank-1 image is the product of the 1D filters
    u, v = rng.random(25), rng.random(35)
    r1 = np.outer(u, v)
    pad_free = isef_smooth(r1, 0.4)[5:-5, 5:-5]
    assert np.allclose(pad_free, np.outer(isef_smooth(u, 0.4), isef_smooth(v, 0.4))[5:-5, 5:-5], atol=1e-5)
    with pytest.raises(ValueError):
        isef_smooth(a, 1.0)


def test_bll_of_a_step_is_positive_on_the_dark_side_and_crosses_zero_at_the_edge():
    img = np.zeros((20, 60), dtype=np.float32)
    img[:, 30:] = 1.0
    smoothed, bll = band_limited_laplacian(img, 0.6)
    assert np.all(bll[:, 27:30] > 0) and np.all(bll[:, 30:33] < 0)
    pos, step = zero_crossings_1d(bll[10], img[10], min_step=0.3)
    assert len(pos) == 1
    assert pos[0] == pytest.approx(29.5, abs=0.5)
    assert step[0] > 0.5


def test_zero_crossings_reject_weak_and_wrong_polarity_steps():
    x = np.zeros(80)
    x[20:] = 0.05  # weak step: below the gradient threshold
    x[50:] = 1.0  # strong step
    _, bll = band_limited_laplacian(x, 0.6)
    pos, _ = zero_crossings_1d(bll, x, min_step=0.2)
    assert len(pos) == 1 and abs(pos[0] - 49.5) < 0.6


def test_isef_edges_finds_the_boundary_of_a_disc_and_nothing_in_flat_noise():
    yy, xx = np.mgrid[0:80, 0:80]
    disc = ((xx - 40) ** 2 + (yy - 40) ** 2 < 20 ** 2).astype(np.float32)
    rng = np.random.default_rng(1)
    noisy = disc + rng.normal(0, 0.03, disc.shape).astype(np.float32)
    em = isef_edges(noisy, b=0.6)
    r = np.hypot(xx[em.edges] - 40, yy[em.edges] - 40)
    assert em.edges.sum() > 100
    assert np.all(np.abs(r - 20) < 2.0)
    flat = rng.normal(0.5, 0.03, disc.shape).astype(np.float32)
    # thresholds are relative to the image's range: pure noise gives few, isolated responses at most
    assert isef_edges(flat, b=0.6, high_ratio=0.6, low_ratio=0.4).edges.sum() < 20
