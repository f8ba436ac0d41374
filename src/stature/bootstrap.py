"""The empty scene from the first seconds of a video: which frames to sample, and where in each
sample a person stands (their boxes are left out of the background's temporal median, so people in
view from the first frame leave no ghost; :func:`motion.background_and_unseen` takes the median).

- :func:`bootstrap_plan` / :func:`bootstrap_samples`: frames sampled evenly over the first
  ``bootstrap_seconds`` (MeasureOptions);
- :func:`still_boxes_everywhere`: a person who stands still is left out of every sample they stand
  in, also those where the detector missed them or someone passed in front.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .tracker import box_iou
from .video import VideoSource

if TYPE_CHECKING:
    from .pipeline import MeasureOptions


def bootstrap_samples(source: VideoSource, opts: "MeasureOptions"):
    """Frames sampled evenly over the first seconds of a video, for the background (yielded as
    they are decoded)."""
    span, every = bootstrap_plan(source.info.fps, source.info.frame_count, opts)
    taken = 0
    for index, frame in source.frames(quiet=True, stride=every):
        if index >= span or taken >= opts.bootstrap_samples:
            break
        taken += 1
        yield frame


def detected_boxes(candidates) -> np.ndarray:
    """xyxy boxes of a detection started by :func:`start_detecting`."""
    return np.array([c.box for c in candidates()], float).reshape(-1, 4)


STILL_PASSERS = 0.2  # the share of the background's samples in which someone may pass in front of a still person
# a sample before the first or after the last that show a still person sees their place empty
# where it changed this many times ``max_change`` (CCTV stand-in, seed 2 square: a still woman in
# view from frame 0, boxed in 9 of 15 samples, changed by 6.2 in the last one; that sample, given
# no box, put her in the background, she was never measured nor tracked until she walked)
EMPTY_CHANGE = 2.0


STILL_MAX_CHANGE = 6.0  # grey levels: a still person's box changes less than this between samples ...
NOISE_CHANGE_FACTOR = 4.0  # ... or than this many times the samples' noise (sample_noise), if more


def sample_noise(frames) -> float:
    """The pixel noise of the samples (1-sigma, grey levels): between each two in a row, the
    robust spread of their difference once the first is scaled to the second's brightness (light
    that fades is no noise; people who move are few of the pixels), over the square root of 2;
    the median over the pairs. Rendered and real videos here: 0.4-1.2; with sensor noise of
    sigma 4-6 added: 2.9-4.2."""
    if len(frames) < 2:
        return 0.0
    small = [np.asarray(f[::2, ::2], np.float32) for f in frames]
    spread = []
    for a, b in zip(small, small[1:]):
        d = (b - np.median(b) / max(float(np.median(a)), 1.0) * a).ravel()
        spread.append(1.4826 * float(np.median(np.abs(d - np.median(d)))) / np.sqrt(2))
    return float(np.median(spread))


def still_boxes_everywhere(frames, boxes, max_change: float | None = None,
                           passers: float = STILL_PASSERS) -> list[np.ndarray]:
    """Each sample's boxes plus those of the other samples whose pixels do not change (a person who
    does not move, missed by the detector in some samples, must still be left out of every
    sample they stand in: else the median keeps them in the background). ``max_change``: mean
    absolute difference (grey levels) of a box's pixels from their median over the samples
    (default STILL_MAX_CHANGE, or NOISE_CHANGE_FACTOR times :func:`sample_noise` where that is
    more: with sensor noise of sigma 5 added a woman standing from the first frame to the last
    changed by more than 6 in every sample, stayed in the background and was never measured). In up
    to ``passers`` of the samples they may differ more, but not in the box's own sample (a walker's
    box shows them only there): someone passing in front (the CCTV stand-in's still man, boxed in
    8 of 15 samples and passed in one, stayed in the background and was never measured), or the
    place empty before the person came or after they left: the samples before the first and after
    the last that show them get no box (they see the place empty: changed over EMPTY_CHANGE times
    ``max_change``; a still person's sway may change their box a little over ``max_change``, and
    the one sample that would be left to see the place puts them in the background). A sample's
    box on a still person that stops short of their still box is grown to it (:func:`_reach_still`)."""
    boxes = [np.asarray(b, float).reshape(-1, 4) for b in boxes]
    if len(frames) < 2 or not any(len(b) for b in boxes):
        return boxes
    if max_change is None:
        max_change = max(STILL_MAX_CHANGE, NOISE_CHANGE_FACTOR * sample_noise(frames))
    h, w = frames[0].shape[:2]
    still, shown = [], []  # still boxes; per still box, the samples from the first to the last that show the person
    for k, b in ((k, b) for k, sample in enumerate(boxes) for b in sample):
        x0, y0, x1, y1 = (int(round(v)) for v in (max(0, b[0]), max(0, b[1]), min(w, b[2]), min(h, b[3])))
        if x1 - x0 < 2 or y1 - y0 < 2 or (still and box_iou(b[None], np.array(still))[0].max() > 0.5):
            continue
        crops = np.stack([f[y0:y1:2, x0:x1:2] for f in frames]).astype(np.float32)
        change = np.abs(crops - np.median(crops, axis=0)).mean(axis=(1, 2, 3))
        changed = change > max_change
        if not changed[k] and changed.sum() <= int(passers * len(frames)):
            there = np.flatnonzero(change <= EMPTY_CHANGE * max_change)  # (the place empty: much changed)
            still.append(b)
            shown.append((np.arange(len(frames)) >= there[0]) & (np.arange(len(frames)) <= there[-1]))
    if not still:
        return boxes
    still, shown = np.array(still), np.array(shown)
    out = []
    for i, b in enumerate(boxes):
        missing = shown[:, i] if not len(b) else shown[:, i] & (box_iou(still, b).max(axis=1) <= 0.5)
        out.append(np.vstack([_reach_still(b, still[shown[:, i]]), still[missing]]))
    return out


STILL_CUT_SHORT = 0.1  # a box on a still person that ends this much (of its height) short of their still box


def _reach_still(boxes: np.ndarray, still: np.ndarray, cut_short: float = STILL_CUT_SHORT) -> np.ndarray:
    """``boxes`` each grown to the still box it overlaps where it stops short of it, top or bottom (a
    box cut at the shins by someone passing in front, fresh seed 79-2: the rows under the still
    man's shoes were then seen in that one sample only, and the median took the passer-by's
    legs there, which joined his shoes in every frame: +10.3 cm)."""
    if not len(boxes) or not len(still):
        return boxes
    out = boxes.copy()
    iou = box_iou(still, boxes)  # (still, boxes)
    for j in range(len(boxes)):
        s = int(np.argmax(iou[:, j]))
        if iou[s, j] <= 0.5:
            continue
        x0, y0, x1, y1 = boxes[j]
        if max(y0 - still[s, 1], still[s, 3] - y1) > cut_short * (y1 - y0):
            out[j] = [min(x0, still[s, 0]), min(y0, still[s, 1]), max(x1, still[s, 2]), max(y1, still[s, 3])]
    return out


def bootstrap_plan(fps: float, frame_count: int, opts: "MeasureOptions") -> tuple[int, int]:
    """(frames the background's samples come from, one sample every so many frames)."""
    span = max(1, int(opts.bootstrap_seconds * max(fps, opts.min_span_fps)))
    if frame_count:
        span = min(span, frame_count)
    return span, max(1, span // opts.bootstrap_samples)
