"""People close together in the image: each person box becomes one candidate per person.

- A detector box over two people walking side by side whose pixels merged becomes one candidate
  per head (:func:`split_pairs`, for tracks that walk beside someone: :func:`walking_together`).
- Two boxes that found the same one-headed silhouette are one person (:func:`one_per_silhouette`).
- A box over a couple each of whom another box holds, seen apart, is dropped
  (:func:`without_boxes_over_pairs`).
- Someone whose pixels merge with people standing well behind them is still measured where their
  head top and sole stay theirs (:func:`clear_in_front`).
"""

from __future__ import annotations

import numpy as np

from .candidates import Candidate
from .heights import HeightMeter
from .silhouette import locate_person, seen_apart
from .tracker import Tracker, box_iou

PAIR_MEMORY = 25  # a track whose last so many candidates ...
PAIR_TWO_HEADED = 12  # ... were two-headed this often walks beside someone (not a crossing)


def walking_together(tracker: Tracker, two_headed: dict, index: int) -> np.ndarray:
    """Predicted boxes of the live tracks that walk beside someone: two-headed candidates in
    PAIR_TWO_HEADED of their last PAIR_MEMORY."""
    for key in set(two_headed) - tracker.alive_keys():
        del two_headed[key]
    boxes = [t.predict(index)[1] for t in tracker.tracks if sum(two_headed.get(t.key, ())) >= PAIR_TWO_HEADED]
    return np.array(boxes, float).reshape(-1, 4)


def split_pairs(frame, mask, background, candidates: list[Candidate], meter: HeightMeter,
                coarse_mask: bool = False, unseen=None, together=None) -> list[Candidate]:
    """Each detector box over people walking side by side whose pixels merged (a silhouette with
    several heads, over one of the ``together`` boxes: see :func:`walking_together`) becomes one
    candidate per head: the pixels between the dips beside its head, located alone and boxed by
    them. They are tracked from their own soles, each on its side (``Candidate.beside``: their
    group), and not measured: which leg is whose is not known (measured where their soles were
    level, they read +4 to +9 cm on the CCTV stand-in's pairs)."""
    out, group = [], 1
    for c in candidates:
        s = c.silhouette
        if s.heads < 2 or c.source != "detector" or s.touches_edge or mask is None or together is None \
                or not len(together) or box_iou(c.box[None], together).max() < 0.3:
            out.append(c)
            continue
        cuts = [s.box[0]] + list(s.splits) + [s.box[2]]
        parts = []
        for a, b in zip(cuts, cuts[1:]):
            alone = mask.copy()
            alone[:, :max(0, int(round(a)))] = 0
            alone[:, int(round(b)):] = 0
            box = np.array([max(a, c.box[0]), c.box[1], min(b, c.box[2]), c.box[3]], float)
            up = meter.up([(box[0] + box[2]) / 2, box[3]])
            p = locate_person(frame, alone, background, box, up, coarse_mask=coarse_mask, unseen=unseen)
            if p is None or p.heads > 1 or p.touches_edge:
                break
            parts.append(Candidate(np.array(p.box, float), c.score, c.source, p, "occluded", beside=group))
        if len(parts) < s.heads:
            out.append(c)
            continue
        out.extend(parts)
        group += 1
    return out

SAME_SILHOUETTE = 0.05  # two candidates whose head tops and soles lie this close (of the height) found one person


def one_per_silhouette(candidates: list[Candidate]) -> list[Candidate]:
    """The candidates less those that found the same one-headed silhouette as a better one (the
    detector's second box on one person, shifted half a body sideways, which NMS keeps: the two
    then crowded each other into "occluded" and split the person between two tracks, frame by
    frame - rendered CCTV walkers lost most of their frames so). A silhouette with two heads (a
    pair merged) keeps every candidate: each is one of the two people."""
    kept: list[Candidate] = []
    for c in sorted(candidates, key=lambda c: -c.score):
        s = c.silhouette
        reach = SAME_SILHOUETTE * max(s.height_px, 1.0)
        if s.heads <= 1 and any(o.silhouette.heads <= 1 and np.linalg.norm(o.silhouette.head - s.head) <= reach
                                and np.linalg.norm(o.silhouette.sole - s.sole) <= reach for o in kept):
            continue
        kept.append(c)
    chosen = {id(c) for c in kept}
    return [c for c in candidates if id(c) in chosen]  # in their order: the tracker's input as before


def without_boxes_over_pairs(candidates: list[Candidate], reach: float = 0.1) -> list[Candidate]:
    """The candidates less the detector's boxes over two or more people (a silhouette with
    several heads) each of whose heads another candidate's one-headed silhouette holds, those
    side by side seen apart (``seen_apart``): the detector boxes a couple walking side by side
    both as one, surely, and each, less surely. Left in, the box over both crowded each into
    "occluded" (a rendered couple 0.6 m apart walking towards the camera: neither measured);
    without it each is measured where their pixels are apart. ``reach``: of the silhouette's
    width, how far outside it their heads may lie."""
    singles = [c for c in candidates if c.silhouette.heads == 1]
    out = []
    for c in candidates:
        s = c.silhouette
        if s.heads < 2 or c.source != "detector":
            out.append(c)
            continue
        grow = reach * (s.box[2] - s.box[0])
        inside = [o.silhouette for o in singles if s.box[1] - grow <= o.silhouette.head[1] <= s.box[1] + 0.25 * s.height_px]
        cuts = [s.box[0] - grow] + list(s.splits) + [s.box[2] + grow]
        holders = [[o for o in inside if a <= o.head[0] < b] for a, b in zip(cuts, cuts[1:])]
        held = all(holders) and all(any(seen_apart(p, q) for p in left for q in right)
                                    for left, right in zip(holders, holders[1:]))
        if not held:
            out.append(c)
    return out


def clear_in_front(silhouette, others: np.ndarray, head_margin: float = 0.03, behind: float = 0.1) -> bool:
    """Can the people in ``others`` (their boxes, xyxy) not spoil this silhouette's head top and
    sole, although their pixels may merge with its? So when each stands well behind it (box
    bottom ``behind`` of its height above its sole: not a pair walking side by side) and within
    its reach (box top ``head_margin`` below its head top): the head top is the highest pixel and
    the sole the lowest line, and theirs are neither. Two walking one behind the other are both
    seen whole much of the time."""
    if not len(others):
        return True
    others = np.asarray(others, float).reshape(-1, 4)
    h = silhouette.height_px
    return bool(np.all(others[:, 1] > silhouette.head[1] + head_margin * h)
                and np.all(others[:, 3] < silhouette.sole[1] - behind * h))
