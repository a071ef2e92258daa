"""Visual cues and their integration (docs/reference_task.md, step 1).

The paper gathers information on the foreground (the workpiece, given by a seed
pixel) and the background through *cue integration* of motion, defocus, hue
and saturation. Here each cue ``c`` gives, per pixel, a similarity to the
foreground model learned around the seed,

.. math::  s_c(x) = \\exp\\left(-\\tfrac12\\, (d_c(x) / \\sigma_c)^2\\right),

and the integrated map is the reliability-weighted mean
``M(x) = sum_c w_c s_c(x) / sum_c w_c`` (democratic integration: a cue that
calls the whole image "foreground" discriminates nothing and gets
``w_c = 1 - mean_x s_c -> 0``). Motion and defocus are therefore switched off
automatically when the camera is still or the scene has no texture, and hue
does not vote where saturation is too low for hue to be defined.

Images are RGB (HxWx3 uint8) or intensity only (HxW uint8); intensity-only
images use intensity, defocus and motion (a degraded mode: lighting changes
then move the foreground model).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

CUE_NAMES_COLOUR = ("hue", "saturation", "defocus", "motion")
CUE_NAMES_MONO = ("intensity", "defocus", "motion")

# below this saturation hue is noise (grey pixels have no hue)
_MIN_SATURATION_FOR_HUE = 0.12


@dataclass
class CueImages:
    """Per-pixel cue values of one frame, float32 HxW each."""

    intensity: np.ndarray  # [0, 1]
    hue: np.ndarray | None  # [0, 1) cyclic, None for intensity-only images
    saturation: np.ndarray | None  # [0, 1]
    defocus: np.ndarray  # local sharpness (mean |Laplacian|), in-focus = large
    motion: np.ndarray  # |intensity - previous intensity|, zeros without a previous frame

    @property
    def has_colour(self) -> bool:
        return self.hue is not None

    @property
    def shape(self) -> tuple[int, int]:
        return self.intensity.shape

    def crop(self, y0: int, y1: int, x0: int, x1: int) -> CueImages:
        """The cues of the window ``[y0:y1, x0:x1]`` (views, no copy)."""
        def c(a):
            return None if a is None else a[y0:y1, x0:x1]
        return CueImages(c(self.intensity), c(self.hue), c(self.saturation), c(self.defocus), c(self.motion))


def compute_cues(image: np.ndarray, previous_intensity: np.ndarray | None = None,
                 appearance_only: bool = False) -> CueImages:
    """Cue images of an RGB (HxWx3) or intensity (HxW) uint8 image.

    ``appearance_only``: skip defocus and motion (zeros), which the knot
    tracker does not use, to save time on every tracked frame.
    """
    img = np.asarray(image)
    if img.dtype != np.uint8 or img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] != 3):
        raise ValueError(f"expected an HxW or HxWx3 uint8 image, got {img.dtype} {img.shape}")
    if img.ndim == 3:
        hsv = cv2.cvtColor(img, cv2.COLOR_RGB2HSV_FULL)
        hue = hsv[..., 0].astype(np.float32) / 256.0
        sat = hsv[..., 1].astype(np.float32) / 255.0
        inten = hsv[..., 2].astype(np.float32) / 255.0
    else:
        hue = sat = None
        inten = img.astype(np.float32) / 255.0
    if appearance_only:
        zeros = np.zeros_like(inten)
        return CueImages(intensity=inten, hue=hue, saturation=sat, defocus=zeros, motion=zeros)
    lap = np.abs(cv2.Laplacian(inten, cv2.CV_32F, ksize=3))
    defocus = cv2.blur(lap, (7, 7))
    if previous_intensity is not None and previous_intensity.shape == inten.shape:
        motion = cv2.blur(np.abs(inten - previous_intensity), (5, 5))
    else:
        motion = np.zeros_like(inten)
    return CueImages(intensity=inten, hue=hue, saturation=sat, defocus=defocus, motion=motion)


@dataclass
class CueModel:
    """Foreground model of each cue: ``centre`` and ``sigma`` (the d_c scale) and weight ``w_c``."""

    centre: dict[str, float] = field(default_factory=dict)
    sigma: dict[str, float] = field(default_factory=dict)
    weight: dict[str, float] = field(default_factory=dict)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.centre)


def _hue_distance(h: np.ndarray, centre: float) -> np.ndarray:
    d = np.abs(h - centre)
    return np.minimum(d, 1.0 - d)


def _cue_distance(cues: CueImages, name: str, centre: float) -> np.ndarray:
    if name == "hue":
        return _hue_distance(cues.hue, centre)
    return np.abs(getattr(cues, name) - centre)


# floors on sigma: sensor noise and rendering quantisation, so a perfectly flat
# patch does not give a model that rejects its own noisy pixels
_SIGMA_FLOOR = {"hue": 0.02, "saturation": 0.04, "intensity": 0.05, "defocus": 0.01, "motion": 0.01}


def _patch(shape: tuple[int, int], seed: tuple[float, float], radius: int) -> tuple[slice, slice]:
    h, w = shape
    u, v = int(round(seed[0])), int(round(seed[1]))
    return slice(max(0, v - radius), min(h, v + radius + 1)), slice(max(0, u - radius), min(w, u + radius + 1))


def learn_cue_model(cues: CueImages, seed: tuple[float, float], radius: int = 6,
                    sigma_scale: float = 3.0) -> CueModel:
    """Foreground statistics in a (2 radius + 1)^2 patch around ``seed`` = (u, v) and cue weights.

    ``sigma_c = sigma_scale * robust spread`` of the patch (floored); ``w_c``
    = discriminability of the cue over the whole image (see module docstring).
    """
    names = CUE_NAMES_COLOUR if cues.has_colour else CUE_NAMES_MONO
    rows, cols = _patch(cues.shape, seed, radius)
    model = CueModel()
    for name in names:
        values = getattr(cues, name)[rows, cols].ravel()
        if name == "hue":
            # circular mean, weighted by saturation (hue of grey pixels is noise)
            wgt = np.maximum(cues.saturation[rows, cols].ravel(), 1e-3)
            ang = values * 2.0 * np.pi
            centre = float(np.mod(np.arctan2((wgt * np.sin(ang)).sum(), (wgt * np.cos(ang)).sum())
                                  / (2.0 * np.pi), 1.0))
            spread = float(np.median(_hue_distance(values, centre)))
        else:
            centre = float(np.median(values))
            spread = float(np.median(np.abs(values - centre)))
        model.centre[name] = centre
        model.sigma[name] = max(sigma_scale * 1.4826 * spread, _SIGMA_FLOOR[name])
    for name in names:
        sim = cue_similarity(cues, model, name)
        conf = cue_confidence(cues, name)
        w = 1.0 - float(np.sum(sim * conf) / max(float(np.sum(conf * np.ones_like(sim))), 1e-9))
        if name == "hue":
            # a grey workpiece has no usable hue
            w *= min(1.0, float(np.median(cues.saturation[rows, cols])) / _MIN_SATURATION_FOR_HUE)
        model.weight[name] = max(w, 0.0)
    return model


def cue_similarity(cues: CueImages, model: CueModel, name: str) -> np.ndarray:
    """``s_c`` in [0, 1] for one cue."""
    d = _cue_distance(cues, name, model.centre[name]) / model.sigma[name]
    return np.exp(-0.5 * d * d).astype(np.float32)


def cue_confidence(cues: CueImages, name: str) -> np.ndarray | float:
    """Per-pixel confidence of a cue's vote: hue is undefined where saturation is low, the rest always count."""
    if name == "hue":
        return np.clip(cues.saturation / _MIN_SATURATION_FOR_HUE, 0.0, 1.0)
    return 1.0


def integrate_cues(cues: CueImages, model: CueModel, names: tuple[str, ...] | None = None) -> np.ndarray:
    """Integrated foreground map ``M`` in [0, 1] (float32 HxW); ``names`` restricts the cues used.

    ``M = sum_c w_c a_c s_c / sum_c w_c a_c`` with the per-pixel confidence
    ``a_c`` (:func:`cue_confidence`): a grey pixel's hue neither supports nor
    rejects the workpiece.
    """
    names = names or model.names
    total = np.zeros(cues.shape, dtype=np.float32)
    wsum = np.zeros(cues.shape, dtype=np.float32)
    used = [n for n in names if model.weight.get(n, 0.0) > 1e-3]
    if not used:
        # no cue discriminates anything: fall back to the plain appearance cues
        used = [n for n in names if n in ("hue", "saturation", "intensity")]
    for name in used:
        w = max(model.weight.get(name, 0.0), 1e-3) * cue_confidence(cues, name)
        total += w * cue_similarity(cues, model, name)
        wsum += w
    return total / np.maximum(wsum, 1e-9)
