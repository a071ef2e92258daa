"""Synthetic camera-2 images of a known curve (cv2-drawn, anti-aliased by 8x supersampling).

A workpiece disc of radius ``radius_px`` touching the contact pixel from
below, with the tangent line at ``angle_deg``; a grey probe above the contact.
Used by the unit tests that must not depend on the sim.
"""

from __future__ import annotations

import cv2
import numpy as np

PLATE = (40, 80, 220)
BACKGROUND = (150, 150, 140)
PROBE = (200, 200, 200)


def disc_image(contact: np.ndarray, radius_px: float, angle_deg: float, size=(320, 240),
               probe_radius_px: float = 12.0, ss: int = 8) -> np.ndarray:
    w, h = size
    img = np.zeros((h * ss, w * ss, 3), np.uint8)
    img[:] = BACKGROUND
    a = np.radians(angle_deg)
    n = np.array([-np.sin(a), np.cos(a)])  # towards +v at angle 0: the material side
    c = np.asarray(contact, dtype=float) + radius_px * n

    def sp(p):  # pixel centre (u, v) -> supersampled integer coordinates
        return int(round((p[0] + 0.5) * ss - 0.5)), int(round((p[1] + 0.5) * ss - 0.5))

    cv2.circle(img, sp(c), int(round(radius_px * ss)), PLATE, -1)
    if probe_radius_px > 0:
        pc = np.asarray(contact, dtype=float) - n * probe_radius_px
        cv2.circle(img, sp(pc), int(round(probe_radius_px * ss)), PROBE, -1)
        top = pc - n * 3 * h
        cv2.line(img, sp(pc), sp(top), PROBE, int(2 * probe_radius_px * ss))
    return cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
