"""Where the people may be in a frame: person boxes from the detector, plus moving blobs it missed.

- The detector sees a frame squeezed to its square input; a wide frame (more than 1.5:1) is cut
  into overlapping square tiles first, so that people are not squeezed thin, and the tiles'
  boxes are merged (non-maximum suppression on overlap).
- SSDLite misses some people in some poses and colours (a white shirt over black trousers on
  dark asphalt scores nothing in many frames). A foreground blob that no detection covers, is
  shaped like a person and would be a person's height where it stands (``plausible``) becomes a
  candidate too (score 0); the tracker decides whether it persists, and a person is only
  reported if the detector confirmed them at least once (see ``result``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import cv2
import numpy as np

from .motion import FOREGROUND
from .tracker import overlap_ratio

MAX_TILE_ASPECT = 1.5


@dataclass
class Candidate:
    box: np.ndarray  # (4,) xyxy
    score: float  # detector confidence; 0 for a motion blob; 1 for a track's prediction
    source: str = "detector"  # "detector" | "motion" | "track"
    silhouette: object | None = None  # silhouette.Silhouette, once located
    reason: str = ""  # why this frame of the person cannot be used ("" = usable)
    beside: int = 0  # people side by side whose pixels merged, located alone: their group (crowding.split_pairs)
    # the boxes (M, 4) of people near it whose pixels are apart from its (frame_stages.measure_silhouettes)
    apart: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))


def detect_people(detector, frame: np.ndarray) -> list[Candidate]:
    """The detector's person boxes, on square tiles when the frame is wide."""
    return start_detecting(detector, frame)()


def detector_tiles(size) -> int:
    """How many square tiles the detector sees a frame of ``size`` (w, h) in (1: whole)."""
    w, h = size
    if w <= MAX_TILE_ASPECT * h and h <= MAX_TILE_ASPECT * w:
        return 1
    return int(np.ceil(max(w, h) / min(w, h) - 0.25)) + 1


def start_detecting(detector, frame: np.ndarray) -> Callable[[], list[Candidate]]:
    """:func:`detect_people` started now, its candidates when the returned function is called: a
    detector with ``submit`` (see detector.py) works on its own thread meanwhile."""
    submit = getattr(detector, "submit", None)
    h, w = frame.shape[:2]
    n = detector_tiles((w, h))
    if n == 1:
        tiles = [(np.zeros(4), frame)]
    else:
        side = min(w, h)
        starts = np.linspace(0, max(w, h) - side, n).round().astype(int)
        tiles = [(np.array([s, 0, s, 0]) if w > h else np.array([0, s, 0, s]),
                  frame[:, s:s + side] if w > h else frame[s:s + side]) for s in starts]  # views: no copies
    running = [(shift, submit(tile) if submit else detector(tile)) for shift, tile in tiles]

    def candidates() -> list[Candidate]:
        found = [(shift, d.result() if submit else d) for shift, d in running]
        if len(found) == 1:
            det = found[0][1]
            return [Candidate(b, float(s)) for b, s in zip(det.xyxy, det.confidence)]
        boxes = [b for shift, det in found for b in det.xyxy + shift]
        scores = [float(s) for _, det in found for s in det.confidence]
        keep = suppress(np.array(boxes).reshape(-1, 4), np.array(scores))
        return [Candidate(boxes[k], scores[k]) for k in keep]

    return candidates


def suppress(boxes: np.ndarray, scores: np.ndarray, overlap: float = 0.6) -> list[int]:
    """Indices of the boxes kept by greedy non-maximum suppression on intersection-over-smaller
    (a tile's box cut by the tile's edge lies inside the whole one from the next tile)."""
    order = list(np.argsort(-scores))
    keep: list[int] = []
    for i in order:
        if keep and overlap_ratio(boxes[i:i + 1], boxes[keep]).max() > overlap:
            continue
        keep.append(int(i))
    return keep


def motion_blobs(mask: np.ndarray | None, taken: list[Candidate], plausible: Callable[[np.ndarray], bool],
                 min_height_px: float = 40.0, scale: int = 2) -> list[Candidate]:
    """Person-shaped foreground blobs that no candidate in ``taken`` covers (found on a mask
    shrunk ``scale`` times, for speed)."""
    if mask is None:
        return []
    small = (mask[::scale, ::scale] == FOREGROUND).astype(np.uint8)
    small = cv2.morphologyEx(small, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
    n, _, stats, _ = cv2.connectedComponentsWithStats(small, connectivity=8)
    taken_boxes = np.array([c.box for c in taken]).reshape(-1, 4)
    out = []
    for x, y, w, h, area in stats[1:]:
        if h * scale < min_height_px or h < 1.2 * w or area < 0.25 * w * h:
            continue
        box = np.array([x, y, x + w, y + h], float) * scale
        if len(taken_boxes) and overlap_ratio(box[None], taken_boxes).max() > 0.3:
            continue
        if plausible(box):
            out.append(Candidate(box, 0.0, "motion"))
    return out
