"""One frame's stages, between the detector and the tracks' rows (``pipeline.HeightMeasurer`` runs
them in this order):

1. :func:`frame_candidates`: the detector's person boxes (the tracks' predictions on frames it
   skips) and person-shaped moving blobs no box covers;
2. :func:`measure_silhouettes`: head top and sole from each one's own pixels (``silhouette``),
   people side by side split (``crowding``), and what keeps a frame from being used (cut by the
   edge, occluded, not upright);
3. :func:`track_and_record`: identities (``tracker``), each box's height by the method
   (``heights``) and its row to the recorder (``result.Recorder``).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from .appearance import describe
from .candidates import Candidate, motion_blobs
from .crowding import (PAIR_MEMORY, clear_in_front, one_per_silhouette, split_pairs, without_boxes_over_pairs)
from .heights import PLAUSIBLE_M, WALKING_MPS, HeightMeter
from .motion import enlarge_boxes, is_ghost
from .result import FrameRow, Recorder
from .silhouette import EDGE_MARGIN_PX, locate_person, seen_apart
from .tracker import Tracker, box_iou, overlap_ratio, torso_colours


def frame_candidates(found, frame, mask, background, index, tracker: Tracker, meter: HeightMeter) -> list[Candidate]:
    """Person boxes: the detector's (``found``) on its frames, the live tracks' predictions on the
    others (``found`` None), and person-like moving blobs that none of those cover and that are
    no ghost (:func:`motion.is_ghost`: left out, they are also left to the background's learning)."""
    if found is None:
        found = [Candidate(box, 1.0, "track") for box in tracker.predicted_boxes(index)]
    blobs = motion_blobs(mask, found, meter.plausible_box)
    return found + [c for c in blobs if not is_ghost(frame, background, mask, c.box)]


def measure_silhouettes(frame, mask, background, candidates, meter: HeightMeter, opts,
                         coarse_mask: bool = False, unseen=None, together=None) -> list[Candidate]:
    """Head top and sole of each candidate; drops those without enough person pixels and marks
    the frames that cannot be used."""
    kept = []
    for c in candidates:
        up = meter.up([(c.box[0] + c.box[2]) / 2, c.box[3]])
        s = locate_person(frame, mask, background, c.box, up, coarse_mask=coarse_mask, unseen=unseen)
        need = opts.min_foreground_confident if c.score >= opts.confident_score else opts.min_foreground
        if s is None or (mask is not None and s.foreground < need):
            continue
        c.silhouette = s
        c.reason = "cut by edge" if s.touches_edge else ("not upright" if not s.upright else "")
        if not c.reason and s.heads > 1:  # people side by side in one silhouette: whose head, whose sole?
            c.reason = "occluded"
        kept.append(c)
    kept = split_pairs(frame, mask, background, kept, meter, coarse_mask, unseen, together)
    kept = one_per_silhouette(kept)
    kept = without_boxes_over_pairs(kept)
    if len(kept) == 1:
        _whole_if_only_the_box_cuts(kept[0])
    if len(kept) > 1:  # people whose regions overlap: their pixels may merge, use neither ...
        regions = enlarge_boxes(np.array([c.silhouette.box for c in kept]), 0.05)
        overlap = overlap_ratio(regions, regions)
        np.fill_diagonal(overlap, 0)
        boxes = np.array([c.box for c in kept])
        near = overlap_ratio(enlarge_boxes(boxes, NEAR_PAD), enlarge_boxes(boxes, NEAR_PAD)) > 0.05
        np.fill_diagonal(near, False)
        for k, c in enumerate(kept):
            hits = np.flatnonzero(overlap[k] > 0)
            close = np.flatnonzero(near[k] | (overlap[k] > 0))
            if not len(close):
                _whole_if_only_the_box_cuts(c)
            apart = [j for j in close if not c.reason and c.silhouette.heads == 1
                     and seen_apart(c.silhouette, kept[j].silhouette)]
            if len(hits) and not c.reason and not clear_in_front(c.silhouette, boxes[hits]):
                c.reason = "occluded"  # ... unless one stands in front and beyond the other's reach
                if set(hits) <= set(apart):  # ... or (to measure by, not to track by) their pixels are apart
                    c.apart = boxes[apart]
            elif not c.reason:
                c.apart = boxes[apart]
    return kept


def _whole_if_only_the_box_cuts(c: Candidate) -> None:
    """A candidate no one is near whose only cut is the detector's box reaching the frame's bottom
    just under their shoes (``Silhouette.box_cut_only``) is seen whole."""
    s = c.silhouette
    if c.reason == "cut by edge" and s.box_cut_only:
        c.reason = "not upright" if not s.upright else ("occluded" if s.heads > 1 else "")


NEAR_PAD = 0.1  # boxes grown by this share that overlap are near each other (as in Tracker.touched)
APART_TRACK_IOU = 0.3  # a track predicted over a neighbour seen apart (IoU over this) is that neighbour's
# A track missed for more frames in a row than this keeps no one seen apart from being measured:
# its predicted box has drifted from its person, or it is a stale double of someone now tracked
# afresh (rendered couple walking towards the camera: the smaller one's old track, its box the
# size it had 2 m farther, coasted beside her new one and kept her "occluded" for 20 frames on
# end; she was not measured). Tracking still counts it (crowding anyone it touches as before:
# counted there too, vtest.avi lost 2 of its 101 matched people, the CCTV stand-in 2 of 82)
APART_MAX_MISSES = 5


def track_and_record(frame, index, candidates, meter: HeightMeter, tracker: Tracker, recorder: Recorder,
                      fps: float, mask=None, unseen=None, two_headed=None, background=None) -> list:
    if not candidates:
        tracker.update(index, np.zeros((0, 4)), np.zeros((0, 2)), 1.0)
        recorder.forget(tracker.alive_keys())
        return []
    head = np.array([c.silhouette.head for c in candidates])
    lowest = np.array([c.silhouette.sole for c in candidates])
    boxes = np.array([c.box for c in candidates])
    tight = np.array([c.silhouette.box for c in candidates])
    beside = np.array([c.beside > 0 for c in candidates])
    paired = beside | np.array([c.silhouette.heads > 1 for c in candidates])
    touched = tracker.touched(index, boxes)[0]
    touching = touched.sum(axis=1)
    starts = ~(beside & (touching >= 2))  # the second of a pair tracked as two starts no third
    crowd = np.where(beside, 3, 2)  # people side by side touch their own track and the other's
    by_tight = tracker.touched(index, tight)[0]
    # measured apart: frames "occluded" only by neighbours whose pixels are apart from theirs
    # (seen_apart: their own tracks do not crowd them either). They are tracked as the others
    # ("occluded": from the detector's box, wide gates) and measured
    apart = np.array([c.reason in ("", "occluded") and len(c.apart) > 0 for c in candidates])
    if apart.any():
        recent, recent_pred = tracker.touched(index, boxes, max_misses=APART_MAX_MISSES)
        recent_tight = tracker.touched(index, tight, max_misses=APART_MAX_MISSES)[0]
    for k, c in enumerate(candidates):
        if apart[k] and len(recent_pred):
            theirs = box_iou(recent_pred, c.apart).max(axis=1) > APART_TRACK_IOU
            apart[k] = max((recent[k] & ~theirs).sum(), (recent_tight[k] & ~theirs).sum()) < crowd[k]
    for c, crowded in zip(candidates, np.maximum(touching, by_tight.sum(axis=1)) >= crowd):
        if crowded and c.reason != "cut by edge":
            c.reason = "occluded"  # two tracked people meet here: their pixels may merge
            c.beside = 0  # (people side by side meeting a third: as any crowd)
    occluded = np.array([c.reason in ("occluded", "not upright") and not c.beside for c in candidates])
    # people overlapping (or pixels bent by a neighbour): each is tracked from its own detector box
    feet = np.where(occluded[:, None], np.c_[(boxes[:, 0] + boxes[:, 2]) / 2, boxes[:, 3]], lowest)
    positions, gates = meter.positions(feet)
    gates = np.where(occluded, 1.5 * gates, gates)
    # overlapping, cut or bent: rough, unless the detector is sure of a box shaped like one person
    # (people walking in pairs overlap all the time and must still be tracked)
    reliable = np.array([not c.reason or c.beside or _one_confident_person(c) for c in candidates])
    looks = describe(frame, tight, mask, usable=[not c.reason and not c.beside for c in candidates],  # people standing apart
                     background=background)
    keys = tracker.update(index, boxes, positions, gates, reliable=reliable, features=torso_colours(frame, boxes),
                          looks=looks, crowded=occluded, starts=starts, groups=[c.beside for c in candidates])
    for person_id, new_id, since in tracker.splits:  # a track that went on with someone else since then
        recorder.split(person_id, new_id, since)
    tracker.splits.clear()
    if two_headed is not None:
        for key, two in zip(keys, paired):
            if key >= 0:
                two_headed.setdefault(int(key), deque(maxlen=PAIR_MEMORY)).append(bool(two))
    headings = _headings(tracker, keys, meter, fps)
    sole = meter.sole_under_head(lowest, headings, meter.measure(head, lowest)[0])
    heights, in_range, m_per_px = meter.measure(head, sole)
    ground_m, dh_per_m, along = meter.ground_slope(head, sole, headings)
    cal_sigma = meter.systematic_sigma(head, sole, heights, headings)  # calibration and sole model
    guessed = np.array([_on_unseen(unseen, c.silhouette) for c in candidates])  # located against a guess
    for k, c in enumerate(candidates):
        if apart[k] and c.reason == "occluded":
            c.reason = ""
        if not c.reason and _head_far_above_box(unseen, c):
            c.reason = "implausible"  # a painted-in guess that differs from the scene passed as the head
    cal_sigma = np.hypot(cal_sigma, np.where(guessed, UNSEEN_SIGMA_FRAC * np.nan_to_num(heights), 0.0))
    # the person's pixels' head-to-sole length over the detector's box height (people.BOX_RATIO_RANGE)
    box_ratio = [c.silhouette.height_px / max(c.box[3] - c.box[1], 1.0) if c.source == "detector" else float("nan")
                 for c in candidates]
    rows = []
    for k, c in enumerate(candidates):
        if keys[k] < 0:
            continue
        reason = c.reason
        if not reason and not in_range[k]:
            reason = "out of calibrated range"
        if not reason and not (PLAUSIBLE_M[0] <= heights[k] <= PLAUSIBLE_M[1]):
            reason = "implausible"
        # the person's own pixels' box; the detector's where they merge with a neighbour's
        box = c.box if reason == "occluded" and c.source == "detector" else c.silhouette.box
        row = FrameRow(index, box, c.silhouette.head, sole[k], float(heights[k]),
                       not reason, reason, float(m_per_px[k]), float(cal_sigma[k]),
                       c.score if c.source == "detector" else 0.0, float(np.linalg.norm(headings[k])),
                       float(ground_m[k]), float(dh_per_m[k]), float(along[k]),
                       box_ratio[k], reason == "cut by edge" and min(c.box[1], c.silhouette.box[1]) <= EDGE_MARGIN_PX,
                       bool(guessed[k]))
        pid = tracker.public_id(int(keys[k]))
        recorder.add(int(keys[k]), pid, row)
        rows.append((pid, row))
    recorder.forget(tracker.alive_keys())
    return rows


# A head top or sole located against background that was never seen empty (painted in behind a
# person who did not move during the bootstrap) is located against a guess: grey hair that
# matches it is lost (rendered scenes drawn at random: -3.9 and -4.2 cm for 1.90-1.98 m people
# standing still from the first frame to the last): 1 sigma of the height, the same in every frame
UNSEEN_SIGMA_FRAC = 0.013


def _on_unseen(unseen, silhouette, reach: int = 3) -> bool:
    """Is the silhouette's head top or sole within ``reach`` pixels of background never seen empty?"""
    return _near_unseen(unseen, silhouette.head, reach) or _near_unseen(unseen, silhouette.sole, reach)


def _near_unseen(unseen, point, reach: int = 3) -> bool:
    if unseen is None:
        return False
    h, w = unseen.shape
    xi, yi = int(round(point[0])), int(round(point[1]))
    return bool(unseen[max(0, yi - reach):min(h, yi + reach + 1), max(0, xi - reach):min(w, xi + reach + 1)].any())


# The detector's box top on rendered people seen whole (1057 frames of 25 scenes): within 7.5 % of
# the box's height below the head top in 99 % of frames, 11 % at most. Against background never
# seen empty a head top farther above the box is no head: the painted-in guess behind a person who
# stood still throughout differs from the scene there (a dark window painted as the wall around it:
# a 1.90 m man standing in front of it read 2.16 m in every frame, +-0.05 m)
UNSEEN_HEAD_ABOVE_BOX = 0.10


def _head_far_above_box(unseen, candidate: Candidate) -> bool:
    """Does the head top of a candidate boxed by the detector (or by a track's prediction of its
    box) lie on never-seen background, more than UNSEEN_HEAD_ABOVE_BOX of the box's height above
    the box's top?"""
    if unseen is None or candidate.source not in ("detector", "track"):
        return False
    x0, y0, x1, y1 = candidate.box
    head = candidate.silhouette.head
    return head[1] < y0 - UNSEEN_HEAD_ABOVE_BOX * (y1 - y0) and _near_unseen(unseen, head)


def _one_confident_person(c: Candidate, min_score: float = 0.5, min_aspect: float = 1.6) -> bool:
    """A detector box the detector is sure of and as tall and narrow as one person: its bottom is
    a trustworthy position even where the person's pixels merge with a neighbour's."""
    w, h = c.box[2] - c.box[0], c.box[3] - c.box[1]
    return c.source == "detector" and c.score >= min_score and c.reason != "cut by edge" and h >= min_aspect * w


def _headings(tracker: Tracker, keys, meter: HeightMeter, fps: float) -> np.ndarray:
    """Walking velocity on the ground of each detection's track; zero when slower than walking
    (or when positions are pixels)."""
    out = np.zeros((len(keys), 2))
    if meter.camera is None:
        return out
    for k, key in enumerate(keys):
        v = tracker.velocity(int(key)) * fps if key >= 0 else np.zeros(2)
        out[k] = v if np.linalg.norm(v) >= WALKING_MPS else 0.0
    return out
