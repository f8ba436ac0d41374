"""Multi-person tracking: a stable id per person through crossings and brief occlusions.

Each frame's person candidates come with a box and a position (ground-plane metres when the
camera is known, else the sole pixel) and a gate (how far, in the same units, a person may be
from where their track predicts). Tracks predict with constant velocity (an alpha-beta filter on
position and box); detections are matched to tracks by the Hungarian method
(``scipy.optimize.linear_sum_assignment``) on ``distance / gate + (1 - IoU)`` plus, when given, an
appearance distance (the colour of the torso: it tells two people apart where they cross). A
detection without a position (NaN) is matched by box overlap alone.

A new track is tentative until it has ``min_hits`` hits, and dies at its first miss while
tentative (flicker never becomes a person). A confirmed track coasts on its prediction through
``max_gap`` missed frames (an occlusion), then ends. Public ids are given at confirmation:
1, 2, 3, ... in order of confirmation.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

UNMATCHED = -1
JOIN_GATE = 1.0  # fragments: the smallest gate (position units) between an end and a start
MAX_JOIN_OVERLAP = 30  # frames a later fragment may start before the earlier one was last seen
_INFEASIBLE = 1e6


@dataclass
class Track:
    key: int  # internal, unique per track
    box: np.ndarray  # (4,) last box, xyxy
    pos: np.ndarray  # (2,) filtered position
    first_frame: int
    last_frame: int
    vel: np.ndarray = field(default_factory=lambda: np.zeros(2))  # per frame
    box_vel: np.ndarray = field(default_factory=lambda: np.zeros(4))  # per frame
    hits: int = 1
    misses: int = 0  # consecutive missed frames
    id: int = UNMATCHED  # public id, given at confirmation
    gate: float = 1.0
    start_pos: np.ndarray | None = None  # where it began (for joining fragments)
    feature: np.ndarray | None = None  # running mean appearance (e.g. the torso's colour)

    @property
    def confirmed(self) -> bool:
        return self.id != UNMATCHED

    def predict(self, frame: int) -> tuple[np.ndarray, np.ndarray]:
        dt = frame - self.last_frame
        return self.pos + self.vel * dt, self.box + self.box_vel * dt


class Tracker:
    def __init__(self, min_hits: int = 3, max_gap: int = 25, alpha: float = 0.5, beta: float = 0.15,
                 gate_growth: float = 0.04, duplicate_iou: float = 0.5, feature_scale: float = 12.0,
                 max_feature_distance: float = 4.0):
        self.min_hits = int(min_hits)
        self.max_gap = int(max_gap)
        self.alpha, self.beta = float(alpha), float(beta)
        self.gate_growth = float(gate_growth)  # the gate widens by this fraction per missed frame
        self.duplicate_iou = float(duplicate_iou)
        self.feature_scale = float(feature_scale)
        self.max_feature_distance = float(max_feature_distance)
        self.tracks: list[Track] = []
        self.ended: list[Track] = []
        self._next_key = 0
        self._next_id = 1

    # ------------------------------------------------------------------ per frame
    def update(self, frame: int, boxes: np.ndarray, positions: np.ndarray, gates, reliable=None,
               features=None) -> np.ndarray:
        """Match this frame's detections; returns the track key of each detection (every
        detection gets one: a matched track or a new tentative one), ``UNMATCHED`` for suppressed
        duplicates. Use :meth:`public_id` to turn keys into reported ids. Detections not
        ``reliable`` (e.g. people overlapping: rough positions and boxes) are matched but do not
        move their track, which keeps to its prediction, and start none. ``features`` (N, k):
        appearance vectors, compared (Euclidean, in units of ``feature_scale``) with each track's
        running mean."""
        boxes = np.asarray(boxes, float).reshape(-1, 4)
        positions = np.asarray(positions, float).reshape(-1, 2)
        gates = np.broadcast_to(np.asarray(gates, float), (len(boxes),))
        reliable = np.ones(len(boxes), bool) if reliable is None else np.asarray(reliable, bool)
        feats = None if features is None else np.asarray(features, float).reshape(len(boxes), -1)
        keys = np.full(len(boxes), UNMATCHED, dtype=int)
        rows, cols = self._assign(frame, boxes, positions, gates, feats)
        for r, c in zip(rows, cols):
            t = self.tracks[r]
            if reliable[c] and self._same_size(t, boxes[c]) and self._plausible_step(t, frame, positions[c], gates[c]):
                self._correct(t, frame, boxes[c], positions[c], gates[c])
                if feats is not None:
                    t.feature = feats[c].copy() if t.feature is None else 0.9 * t.feature + 0.1 * feats[c]
            else:
                self._coast_matched(t, frame)
            keys[c] = t.key
        matched_boxes = boxes[cols] if len(cols) else np.zeros((0, 4))
        for c in np.setdiff1d(np.arange(len(boxes)), cols):
            if len(matched_boxes) and overlap_ratio(boxes[c:c + 1], matched_boxes).max() > self.duplicate_iou:
                continue  # a second box on someone already matched
            if not reliable[c] or not np.all(np.isfinite(positions[c])):
                continue  # no trustworthy position to start a person from
            t = self._start(frame, boxes[c], positions[c], gates[c])
            t.feature = None if feats is None else feats[c].copy()
            keys[c] = t.key
            matched_boxes = np.vstack([matched_boxes, boxes[c]])
        self._age(frame, set(keys[keys != UNMATCHED].tolist()))
        return keys

    def public_id(self, key: int) -> int:
        for t in self.tracks:
            if t.key == key:
                return t.id
        for t in self.ended:
            if t.key == key:
                return t.id
        return UNMATCHED

    def velocity(self, key: int) -> np.ndarray:
        """Filtered velocity (position units per frame) of a live track; zeros if unknown."""
        for t in self.tracks:
            if t.key == key:
                return t.vel.copy()
        return np.zeros(2)

    def alive_keys(self) -> set[int]:
        return {t.key for t in self.tracks}

    def predicted_boxes(self, frame: int, max_misses: int = 2) -> np.ndarray:
        """Where the live tracks (recently seen) expect their person's box in ``frame``: the
        candidates of frames on which the detector does not run."""
        boxes = [t.predict(frame)[1] for t in self.tracks if t.misses <= max_misses]
        return np.array(boxes).reshape(-1, 4)

    def crowded(self, frame: int, boxes: np.ndarray, pad: float = 0.1) -> np.ndarray:
        """For each box (N, 4): does it touch the predicted boxes of two or more confirmed tracks?
        (People close together in the image, even where the detector sees only one box.)"""
        boxes = np.asarray(boxes, float).reshape(-1, 4)
        live = [t.predict(frame)[1] for t in self.tracks if t.confirmed and t.misses <= self.max_gap]
        if len(live) < 2 or not len(boxes):
            return np.zeros(len(boxes), bool)
        pred = np.array(live)
        w, h = (pred[:, 2] - pred[:, 0])[:, None], (pred[:, 3] - pred[:, 1])[:, None]
        grown = pred + pad * np.hstack([-w, -h, w, h])
        return (overlap_ratio(boxes, grown) > 0.05).sum(axis=1) >= 2

    def finish(self) -> list[Track]:
        """End every track; returns all confirmed tracks ever seen, by id."""
        self.ended.extend(self.tracks)
        self.tracks = []
        return sorted((t for t in self.ended if t.confirmed), key=lambda t: t.id)

    def fragments(self, max_gap: int, max_step: float | None = None, heights: dict | None = None,
                  max_height_difference: float = 0.06) -> dict[int, int]:
        """After :meth:`finish`: ``{id: earlier id}`` for confirmed tracks that continue an earlier
        one (a person lost for longer than ``max_gap`` frames of the tracker, e.g. a long
        occlusion or a group, or picked up afresh while their old track still coasted: up to
        MAX_JOIN_OVERLAP frames of overlap): the later one starts within reach of where the earlier
        one was (or was heading), looks alike and, where ``heights`` (``{id: metres}``) knows both,
        is as tall. Reach: the earlier track's gate, widened per frame of the gap, or, with
        ``max_step`` (position units a person covers per frame at most), what a walker covers in the
        gap. Ends and starts are paired by one global assignment (Hungarian, least total distance
        in reach units plus appearance distance); chains resolve to the first."""
        done = sorted((t for t in self.ended if t.confirmed), key=lambda t: t.first_frame)
        heights = heights or {}
        cost = np.full((len(done), len(done)), _INFEASIBLE)
        for i, a in enumerate(done):
            for j, b in enumerate(done):
                gap = b.first_frame - a.last_frame
                if gap < -MAX_JOIN_OVERLAP or gap > max_gap or b.first_frame <= a.first_frame:
                    continue
                looks = 0.0
                if a.feature is not None and b.feature is not None:
                    looks = np.linalg.norm(a.feature - b.feature) / self.feature_scale / self.max_feature_distance
                if looks > 1.0:
                    continue  # looks like someone else
                ha, hb = heights.get(a.id), heights.get(b.id)
                if ha is not None and hb is not None and abs(ha - hb) > max_height_difference:
                    continue  # someone of another height
                # from where it was heading, or from where it was (a velocity spoilt by an occlusion)
                miss = min(np.linalg.norm(a.pos + a.vel * gap - b.start_pos), np.linalg.norm(a.pos - b.start_pos))
                reach = max(a.gate, b.gate, JOIN_GATE) * (1 + self.gate_growth * abs(gap))
                if max_step is not None:
                    reach = max(reach, JOIN_GATE + max_step * max(gap, 0))
                d = float(miss) / reach
                if d < 1.0:
                    cost[i, j] = d + looks
        rows, cols = linear_sum_assignment(cost)
        later_of = {int(c): int(r) for r, c in zip(rows, cols) if cost[r, c] < _INFEASIBLE}
        joined: dict[int, int] = {}
        chain_height = dict(heights)  # first id -> the first known height along its chain
        for j, b in enumerate(done):  # by first frame: an earlier track's own join is known
            if j not in later_of:
                continue
            a = done[later_of[j]]
            first = joined.get(a.id, a.id)
            hc, hb = chain_height.get(first), heights.get(b.id)
            if hc is not None and hb is not None and abs(hc - hb) > max_height_difference:
                continue  # unmeasured fragments between would bridge people of other heights
            joined[b.id] = first
            if hc is None and hb is not None:
                chain_height[first] = hb
        return joined

    # ------------------------------------------------------------------ internals
    def _assign(self, frame, boxes, positions, gates, feats=None):
        if not self.tracks or not len(boxes):
            return np.zeros(0, int), np.zeros(0, int)
        pred = [t.predict(frame) for t in self.tracks]
        pred_pos = np.array([p for p, _ in pred])
        pred_box = np.array([b for _, b in pred])
        widen = np.array([1.0 + self.gate_growth * t.misses for t in self.tracks])
        track_gate = np.array([t.gate for t in self.tracks]) * widen
        gate = np.maximum(track_gate[:, None], gates[None, :])
        dist = np.linalg.norm(pred_pos[:, None, :] - positions[None, :, :], axis=2) / gate
        iou = box_iou(pred_box, boxes)
        no_pos = ~np.all(np.isfinite(positions), axis=1)
        cost = np.where(no_pos[None, :], 2.0 * (1.0 - iou), dist + (1.0 - iou))
        feasible = np.where(no_pos[None, :], iou > 0.3, dist <= 1.0)
        if feats is not None:
            have = [k for k, t in enumerate(self.tracks) if t.feature is not None]
            if have:
                tf = np.array([self.tracks[k].feature for k in have])
                app = np.linalg.norm(tf[:, None, :] - feats[None, :, :], axis=2) / self.feature_scale
                cost[have] += app
                feasible[have] &= app <= self.max_feature_distance
        cost = np.where(feasible, cost, _INFEASIBLE)
        rows, cols = linear_sum_assignment(cost)
        ok = cost[rows, cols] < _INFEASIBLE
        return rows[ok], cols[ok]

    def _correct(self, t: Track, frame, box, pos, gate):
        dt = max(1, frame - t.last_frame)
        pred_pos, pred_box = t.predict(frame)
        if np.all(np.isfinite(pos)):
            r = pos - pred_pos
            t.pos = pred_pos + self.alpha * r
            t.vel = t.vel + self.beta * r / dt
        else:
            t.pos = pred_pos
        rb = box - pred_box
        t.box_vel = t.box_vel + self.beta * rb / dt
        t.box = box.copy()
        if np.all(np.isfinite(pos)):
            t.gate = 0.7 * t.gate + 0.3 * float(gate)
        t.last_frame = frame
        t.hits += 1
        t.misses = 0
        if not t.confirmed and t.hits >= self.min_hits:
            t.id = self._next_id
            self._next_id += 1

    def _same_size(self, t: Track, box: np.ndarray, tolerance: float = 0.25) -> bool:
        """Is the box about as tall as the track's last one? (Two people merged into one box,
        or a box cut short, is not.)"""
        if t.hits < self.min_hits:
            return True
        h_track, h_box = t.box[3] - t.box[1], box[3] - box[1]
        return abs(h_box - h_track) <= tolerance * max(h_track, 1e-6)

    def _plausible_step(self, t: Track, frame: int, pos: np.ndarray, gate: float) -> bool:
        """Is the measured position within half a gate of the prediction? (A jump further, still
        inside the gate, moves an established track only if it persists.)"""
        if t.hits < 2 * self.min_hits or not np.all(np.isfinite(pos)):
            return True
        pred, _ = t.predict(frame)
        return float(np.linalg.norm(pos - pred)) <= 0.5 * max(gate, t.gate) or t.misses > 0

    def _coast_matched(self, t: Track, frame: int) -> None:
        """Matched to a detection that cannot be trusted: stay on the prediction, count a hit."""
        t.pos, t.box = t.predict(frame)
        t.last_frame = frame
        t.hits += 1
        t.misses = 0

    def _start(self, frame, box, pos, gate) -> Track:
        t = Track(self._next_key, box.copy(), pos.copy(), frame, frame, gate=float(gate), start_pos=pos.copy())
        self._next_key += 1
        self.tracks.append(t)
        if self.min_hits <= 1:
            t.id = self._next_id
            self._next_id += 1
        return t

    def _age(self, frame, seen: set[int]):
        alive = []
        for t in self.tracks:
            if t.key not in seen:
                t.misses += 1
            if t.misses == 0 or (t.confirmed and t.misses <= self.max_gap):
                alive.append(t)
            else:
                self.ended.append(t)
        self.tracks = alive
        # tentative tracks that died are of no further interest
        self.ended = [t for t in self.ended if t.confirmed]


# ---------------------------------------------------------------------- box geometry (pure)
def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU matrix (len(a), len(b)) of xyxy boxes."""
    inter, area_a, area_b = _intersection_and_areas(a, b)
    return _safe_ratio(inter, area_a[:, None] + area_b[None, :] - inter)


def overlap_ratio(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Intersection over the smaller box's area (len(a), len(b)): 1 when one box contains the other."""
    inter, area_a, area_b = _intersection_and_areas(a, b)
    return _safe_ratio(inter, np.minimum(area_a[:, None], area_b[None, :]))


def _intersection_and_areas(a, b):
    a = np.asarray(a, float).reshape(-1, 4)
    b = np.asarray(b, float).reshape(-1, 4)
    w = np.minimum(a[:, None, 2], b[None, :, 2]) - np.maximum(a[:, None, 0], b[None, :, 0])
    h = np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1])
    inter = np.clip(w, 0, None) * np.clip(h, 0, None)
    return inter, (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1]), (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])


def _safe_ratio(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    return np.where(den > 0, num / np.where(den > 0, den, 1), 0.0)


def torso_colours(frame: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Appearance of each boxed person (N, 3): the mean CIELAB colour of the box's torso part
    (central 40 % of its width, 15-50 % of its height), lightness halved (light changes)."""
    import cv2

    out = np.zeros((len(boxes), 3))
    h, w = frame.shape[:2]
    for k, (x0, y0, x1, y1) in enumerate(np.asarray(boxes, float).reshape(-1, 4)):
        bw, bh = x1 - x0, y1 - y0
        a, b = int(np.clip(x0 + 0.3 * bw, 0, w - 1)), int(np.clip(x1 - 0.3 * bw, 1, w))
        c, d = int(np.clip(y0 + 0.15 * bh, 0, h - 1)), int(np.clip(y0 + 0.5 * bh, 1, h))
        patch = frame[c:max(d, c + 1), a:max(b, a + 1)]
        small = cv2.resize(patch, (4, 6), interpolation=cv2.INTER_AREA)
        lab = cv2.cvtColor(small, cv2.COLOR_BGR2LAB).reshape(-1, 3).astype(float).mean(axis=0)
        out[k] = lab * np.array([0.5, 1.0, 1.0])
    return out
