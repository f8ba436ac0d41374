"""The camera's tone curve, read off the marker's own black border, so that soft edges carry no bias.

A lens (and a physically based renderer) blurs in linear light; the camera's tone curve then
bends the grey levels, and the half-level of a blurred black edge moves into the black: the
fitted marker looks small and every height reads too tall (tilt10-640's marker video blurred
0.8 px in linear light, gamma 2.2: the marker 3.4 % small, heights +6.2 cm). A symmetric blur in
the grey levels themselves moves no edge.

The marker tells the two apart. Wherever a white cell touches its black border, the border is a
bar one cell wide, whose centre lies half a cell inside the true side
(:func:`markers.border_shifts`). In linear light every fitted edge is where it should be, and
the bar's centre lies half a cell inside the fitted side; through the wrong curve the fitted side
has moved in by ``s`` and the bar's centre has not. So the grey levels are taken back through
``level ** gamma`` (:func:`linearised`), and ``gamma`` is the root of the median shift
(:func:`fit_gamma`); then the corners are fitted again in those levels, and the video is scanned
again through the curve (``calibration``: the detector misses soft far markers in the video's own
levels: 44 of 180 frames at 1.1 px in linear light, 142 through the curve). The renders (edges
blended in grey levels, shift -0.007 .. +0.015 px) are left as they are.

The same holds for whites clipped by overexposure (sharp edges, the marker 1.5x too bright: shift
+0.13 .. +0.19 px, heights +2.2 .. +5.8 cm) and for a curve that darkens the mid-tones of edges
blended in grey levels (the sides outside the true ones: shift -0.10 px, heights -3.0 cm), taken
back through a gamma under 1 where the edges are sharp.

The video above: shift 0.30 px at gamma 1, root gamma 1.7, heights +0.51 cm (+6.17 before).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import markers

MIN_SHIFT_PX = 0.04  # the median border shift (gamma 1) from which the levels are taken back
# (the 91 rendered marker videos: -0.007 .. +0.015; H.264 at crf 30 +0.019, shrunk to half -0.021;
# a blur in grey levels of 0.8 px -0.025, of 1.5 px -0.064; 0.8 px in linear light +0.30; whites
# clipped by 1.25x / 1.5x overexposure +0.05 / +0.13 .. +0.19)
SHARP_PX = 0.5  # a negative shift is taken back only on edges sharper than this (median fitted blur)
MIN_SAMPLES = 40  # bars (white cells touching the border, over all frames) needed to judge
MAX_GAMMA = 6.0  # the steepest curve looked for (sRGB is ~2.2; whites clipped by overexposure read steeper)
MIN_GAMMA = 0.3
GAMMA_TOL = 0.02
MAX_FRAMES = 48  # frames spread over the video that the root is found on


@dataclass(frozen=True)
class MarkerPatch:
    """One sighting of the marker, kept for fitting again: the grey levels around it (uint8), where
    they sit in the frame, the detector's corners in the patch, and the marker's cells as printed."""

    gray: np.ndarray
    origin: tuple[int, int]  # (x, y) of the patch's top-left pixel in the frame
    corners: np.ndarray  # (4, 2) TL TR BR BL, patch pixels
    cells: np.ndarray  # (n, n) bool, True white (markers.marker_cells)


@dataclass(frozen=True)
class ToneFit:
    gamma: float  # the levels are taken back through (level / 255) ** gamma
    shift_px: float  # the median border shift before (gamma 1)
    shift_after_px: float  # ... and at gamma
    bars: int  # bars measured at gamma 1


def patch_around(gray: np.ndarray, corners: np.ndarray, cells: np.ndarray) -> MarkerPatch:
    """The grey levels around a sighting: the marker and a margin of a fifth of its size + 6 px (the
    edge fit reaches 0.8 of a cell and 3 px beyond the sides)."""
    c = np.asarray(corners, float).reshape(4, 2)
    size = float(np.ptp(c, axis=0).max())
    pad = size / 5 + 6
    h, w = gray.shape
    x0, y0 = (max(int(np.floor(v - pad)), 0) for v in c.min(axis=0))
    x1, y1 = int(min(np.ceil(c[:, 0].max() + pad), w - 1)), int(min(np.ceil(c[:, 1].max() + pad), h - 1))
    return MarkerPatch(np.ascontiguousarray(gray[y0:y1 + 1, x0:x1 + 1]), (x0, y0), c - (x0, y0), cells)


def linearised(gray: np.ndarray, gamma: float) -> np.ndarray:
    """Grey levels 0..255 taken back through the curve ``level ** (1 / gamma)``: float, 0..255."""
    if gamma == 1.0:
        return np.asarray(gray, np.float64)
    return 255.0 * (np.asarray(gray, np.float64) / 255.0) ** gamma


def refit(patch: MarkerPatch, gamma: float):
    """:func:`markers.refine_corners` on the patch's levels taken back through ``gamma``: (corners in
    the frame, edges), edges None when the sides could not be fitted."""
    cells_across = patch.cells.shape[0]
    corners, edges = markers.refine_corners(linearised(patch.gray, gamma), patch.corners, cells_across)
    return corners + patch.origin, edges


def border_shift(patches: list[MarkerPatch], gamma: float) -> tuple[float, int]:
    """The median of :func:`markers.border_shifts` over the patches' bars at ``gamma``, and their count."""
    shifts = []
    for p in patches:
        g = linearised(p.gray, gamma)
        quad, edges = markers.refine_corners(g, p.corners, p.cells.shape[0])
        if edges is None:
            continue
        cells = markers.oriented_cells(g, quad, p.cells)
        if cells is not None:
            shifts.append(markers.border_shifts(g, quad, edges, cells))
    s = np.concatenate(shifts) if shifts else np.zeros(0)
    return (float(np.median(s)) if len(s) else float("nan")), int(len(s))


def fit_gamma(patches: list[MarkerPatch], blur_px: float = 0.0) -> ToneFit | None:
    """The tone curve that puts the marker's fitted sides where its border says they are, from up
    to MAX_FRAMES patches spread over the video; None where the edges need nothing (a shift under
    MIN_SHIFT_PX either way), too few bars were seen, or no curve within MIN_GAMMA .. MAX_GAMMA
    takes the shift away. Sides found outside the true ones (a curve that darkens the mid-tones
    of edges blended in grey levels) are taken back only where the edges are sharp (``blur_px``,
    the median fitted blur, under SHARP_PX): a heavy blur on a small marker moves them so too."""
    if len(patches) > MAX_FRAMES:
        patches = [patches[i] for i in np.linspace(0, len(patches) - 1, MAX_FRAMES).round().astype(int)]
    s1, bars = border_shift(patches, 1.0)
    if not (bars >= MIN_SAMPLES and (s1 >= MIN_SHIFT_PX or (s1 <= -MIN_SHIFT_PX and blur_px < SHARP_PX))):
        return None
    sign = 1.0 if s1 > 0 else -1.0  # the shift falls as gamma rises
    ladder = (1.5, 2.0, 2.6, 3.5, 4.5, MAX_GAMMA) if sign > 0 else (0.8, 0.65, 0.5, 0.4, MIN_GAMMA)
    near, f_near = 1.0, s1 * sign  # f = the shift towards 0: > 0 on the near side of the root
    far = None
    for g in ladder:
        s, n = border_shift(patches, g)
        if not np.isfinite(s) or n < MIN_SAMPLES // 2:
            return None
        if s * sign <= 0:
            far, f_far = g, s * sign
            break
        near, f_near = g, s * sign
    if far is None:
        return None
    while abs(far - near) > GAMMA_TOL:  # regula falsi, kept from stalling by halving when it does
        t = min(max(f_near / (f_near - f_far), 0.1), 0.9)
        g = near + (far - near) * t
        s, _ = border_shift(patches, g)
        if not np.isfinite(s):
            return None
        if s * sign > 0:
            near, f_near = g, s * sign
        else:
            far, f_far = g, s * sign
    gamma = near + (far - near) * f_near / (f_near - f_far)
    return ToneFit(float(gamma), s1, border_shift(patches, gamma)[0], bars)
