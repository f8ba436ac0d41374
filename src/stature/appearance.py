"""What a person looks like, to tell fragments of one person's track from someone else's.

A descriptor is two colour histograms, of the torso (15-50 % of the person's height from the
top) and of the legs (55-90 %), over the person's own pixels: the foreground inside the central
part of their tight box (the box's sides are background or a neighbour). Each histogram has
``HUE_BINS`` hue bins for coloured pixels (saturation and value high enough for hue to mean
something) and ``GREY_BINS`` lightness bins for the rest (black, grey, white clothes: most people
here), and sums to one. With the background image, a pixel counts only where its colour is
farther than ``BACKGROUND_DISTANCE`` from the background's at its place and at every place a pixel
away: a static object that moved a little (a sign on a pole in the wind, a shaken camera) leaves
its edges and print in the foreground mask, and a person standing behind it would look like it
(vtest.avi: a man behind a teal sign had a teal torso and was not joined across his stand).
Two descriptors are compared part by part with the Hellinger distance
(0: the same colours, 1: nothing in common); a track's look is the mean of its descriptors over
frames where the person stands apart from others (:class:`Looks`).
"""

from __future__ import annotations

import cv2
import numpy as np

HUE_BINS = 12
GREY_BINS = 5
MIN_SATURATION = 60  # of 255: less is grey (hue is noise)
MIN_VALUE = 50  # of 255: darker is black whatever the hue
PARTS = ((0.15, 0.5), (0.55, 0.9))  # torso and legs: fractions of the box height from its top
CENTRE = 0.6  # the central share of the box width that is searched for the person's pixels
MIN_PIXELS = 12  # per part; fewer: no descriptor (NaN)
BACKGROUND_DISTANCE = 20.0  # colour distance (grey levels, RGB) from the background nearby that a person's pixel has
BINS = HUE_BINS + GREY_BINS
SIZE = len(PARTS) * BINS


def describe(frame: np.ndarray, boxes: np.ndarray, mask: np.ndarray | None = None, usable=None,
             background: np.ndarray | None = None) -> np.ndarray:
    """Descriptors (N, SIZE) of the people in ``boxes`` (xyxy, tight around each person's
    pixels); ``mask``: the foreground (non-zero: person) or None for every pixel; ``background``:
    the scene without people (same size as ``frame``) or None; rows of boxes not ``usable``
    (people overlapping others) and of parts with too few pixels are NaN."""
    boxes = np.asarray(boxes, float).reshape(-1, 4)
    out = np.full((len(boxes), SIZE), np.nan)
    for k, box in enumerate(boxes):
        if usable is None or usable[k]:
            parts = [_part_histogram(frame, mask, box, top, bottom, background) for top, bottom in PARTS]
            if all(h is not None for h in parts):
                out[k] = np.concatenate(parts)
    return out


def _part_histogram(frame, mask, box, top: float, bottom: float, background=None) -> np.ndarray | None:
    """The histogram of the person's pixels in the central columns of a band of their box
    (``top``-``bottom``: fractions of its height from its top); None with too few pixels."""
    h_img, w_img = frame.shape[:2]
    x0, y0, x1, y1 = box
    side = 0.5 * (1 - CENTRE) * (x1 - x0)
    a, b = int(max(0, round(x0 + side))), int(min(w_img, round(x1 - side)))
    c, d = int(max(0, round(y0 + top * (y1 - y0)))), int(min(h_img, round(y0 + bottom * (y1 - y0))))
    if b - a < 2 or d - c < 2:
        return None
    keep = None if mask is None else mask[c:d, a:b] > 0
    if background is not None:
        apart = unlike_background_nearby(frame, background, (a, c, b, d))
        keep = apart if keep is None else keep & apart
    return colour_histogram(frame[c:d, a:b], keep)


def unlike_background_nearby(frame: np.ndarray, background: np.ndarray, window) -> np.ndarray:
    """Pixels of ``frame[y0:y1, x0:x1]`` (``window`` = (x0, y0, x1, y1)) whose colour is farther
    than BACKGROUND_DISTANCE from the background's at their place and at the 8 places around it."""
    x0, y0, x1, y1 = window
    h_img, w_img = frame.shape[:2]
    patch = frame[y0:y1, x0:x1].astype(np.int32)
    # the background one pixel wider on every side (edge pixels repeated at the image's border)
    rows = np.clip(np.arange(y0 - 1, y1 + 1), 0, h_img - 1)
    cols = np.clip(np.arange(x0 - 1, x1 + 1), 0, w_img - 1)
    around = background[rows[:, None], cols[None, :]].astype(np.int32)
    nearest = None
    for dy in range(3):
        for dx in range(3):
            diff = patch - around[dy:dy + y1 - y0, dx:dx + x1 - x0]
            d2 = np.einsum("ijk,ijk->ij", diff, diff)
            nearest = d2 if nearest is None else np.minimum(nearest, d2)
    return nearest > BACKGROUND_DISTANCE ** 2


def colour_histogram(patch_bgr: np.ndarray, keep: np.ndarray | None = None) -> np.ndarray | None:
    """The hue / grey-level histogram (BINS,) of a patch's pixels (where ``keep``), summing to one;
    None with fewer than MIN_PIXELS pixels."""
    hsv = cv2.cvtColor(np.ascontiguousarray(patch_bgr), cv2.COLOR_BGR2HSV).reshape(-1, 3).astype(int)
    if keep is not None:
        hsv = hsv[keep.reshape(-1)]
    if len(hsv) < MIN_PIXELS:
        return None
    coloured = (hsv[:, 1] >= MIN_SATURATION) & (hsv[:, 2] >= MIN_VALUE)
    hue = np.bincount(hsv[coloured, 0] * HUE_BINS // 180, minlength=HUE_BINS)
    grey = np.bincount(np.minimum(hsv[~coloured, 2] * GREY_BINS // 256, GREY_BINS - 1), minlength=GREY_BINS)
    hist = np.concatenate([hue, grey]).astype(float)
    return hist / hist.sum()


def colourfulness(descriptor: np.ndarray, part: int = 0) -> float:
    """The share of coloured pixels (not black, grey or white) in a part (0: torso, 1: legs)."""
    return float(np.sum(np.asarray(descriptor, float)[part * BINS:part * BINS + HUE_BINS]))


def distance(a: np.ndarray, b: np.ndarray) -> float:
    """Hellinger distance between two descriptors, the mean over the parts (0-1); NaN when either
    is unknown."""
    return float(distances(np.asarray(a, float)[None], np.asarray(b, float)[None])[0, 0])


def distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """:func:`distance` between every row of ``a`` (M, SIZE) and of ``b`` (N, SIZE): (M, N)."""
    ra = np.sqrt(np.clip(np.asarray(a, float).reshape(-1, SIZE), 0, None))
    rb = np.sqrt(np.clip(np.asarray(b, float).reshape(-1, SIZE), 0, None))
    out = np.zeros((len(ra), len(rb)))
    for p in range(len(PARTS)):
        part = slice(p * BINS, (p + 1) * BINS)
        out += np.sqrt(np.clip(1.0 - ra[:, part] @ rb[:, part].T, 0.0, 1.0))
    return out / len(PARTS)


class Looks:
    """A track's appearance at its start and at its end: the mean descriptor of its first and of
    its last ``n`` usable frames (a person walking into or out of a group)."""

    def __init__(self, n: int = 10):
        self.n = int(n)
        self._first: list[np.ndarray] = []
        self._last: list[np.ndarray] = []

    def add(self, descriptor: np.ndarray) -> None:
        if not np.all(np.isfinite(descriptor)):
            return
        if len(self._first) < self.n:
            self._first.append(np.asarray(descriptor, float))
        self._last.append(np.asarray(descriptor, float))
        if len(self._last) > self.n:
            self._last.pop(0)

    @property
    def count(self) -> int:
        return len(self._first)

    @property
    def first(self) -> np.ndarray | None:
        return np.mean(self._first, axis=0) if self._first else None

    @property
    def last(self) -> np.ndarray | None:
        return np.mean(self._last, axis=0) if self._last else None
