"""Cue integration and the flood fill with the voting threshold, on synthetic images."""

from __future__ import annotations

import numpy as np
from vision_synthetic import disc_image

from itasc_contour_vision.cues import compute_cues, integrate_cues, learn_cue_model
from itasc_contour_vision.floodfill import flood_fill, segment, smooth_mask


def test_cue_map_separates_the_coloured_plate_from_a_grey_background():
    img = disc_image(np.array([160.0, 60.0]), 400.0, 0.0)
    cues = compute_cues(img)
    model = learn_cue_model(cues, (160, 150))
    m = integrate_cues(cues, model)
    assert m[150:, :].mean() > 0.9  # plate
    assert m[:40, :100].mean() < 0.3  # background
    # a still camera and a flat scene: motion and defocus discriminate nothing
    assert model.weight["motion"] < 0.05
    assert model.weight["hue"] > 0.1 and model.weight["saturation"] > 0.1


def test_motion_cue_sees_what_moved():
    a = disc_image(np.array([160.0, 60.0]), 400.0, 0.0)
    b = disc_image(np.array([160.0, 70.0]), 400.0, 0.0)
    prev = compute_cues(a).intensity
    cues = compute_cues(b, prev)
    assert cues.motion[:, 150:170].max() > 0.1
    assert cues.motion[200:, :].max() < 0.02


def test_mono_images_use_intensity_only():
    img = disc_image(np.array([160.0, 60.0]), 400.0, 0.0)
    grey = img.mean(axis=2).astype(np.uint8)
    cues = compute_cues(grey)
    assert not cues.has_colour
    model = learn_cue_model(cues, (160, 150))
    assert "hue" not in model.weight and "intensity" in model.weight


def test_flood_fill_threshold_is_chosen_before_the_fill_leaks():
    # a plate whose map value is 0.9, a "ridge" of 0.5 pixels, then a large background valley at 0.3
    m = np.full((120, 160), 0.3, dtype=np.float32)
    m[60:, :] = 0.9
    m[55:60, :] = 0.5
    seg = segment(m, (80, 100))
    assert seg.mask[60:, :].all()
    assert not seg.mask[:55, :].any()  # never into the valley
    assert 0.3 < seg.threshold <= 0.9
    # the vote: the thresholds that leak into the valley lose on border, mean value and jump
    leaked = [s for s in seg.ladder if s.threshold <= 0.3]
    assert all(s.quality < seg.quality for s in leaked)


def test_flood_fill_respects_the_excluded_pixels_and_bad_seeds():
    m = np.ones((50, 50), dtype=np.float32)
    excl = np.zeros((50, 50), dtype=bool)
    excl[:, 25] = True
    assert flood_fill(m, (10, 10), 0.5, excl)[:, 26:].sum() == 0
    try:
        flood_fill(m, (60, 10), 0.5)
    except ValueError as e:
        assert "outside" in str(e)
    else:
        raise AssertionError("a seed outside the image must be rejected")


def test_smooth_mask_fills_holes_and_keeps_the_seed_component():
    mask = np.zeros((80, 80), dtype=bool)
    mask[20:60, 20:60] = True
    mask[35:38, 35:38] = False  # a hole
    mask[5:8, 70:73] = True  # a speck elsewhere
    out = smooth_mask(mask, (40, 40))
    assert out[36, 36] and not out[6, 71]
