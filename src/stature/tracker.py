"""Multi-person tracking: a stable id per person through crossings and brief occlusions.

Each frame's person candidates come with a box and a position (ground-plane metres when the
camera is known, else the sole pixel) and a gate (how far, in the same units, a person may be
from where their track predicts). Tracks predict with constant velocity (an alpha-beta filter on
position and box); detections are matched to tracks by the Hungarian method
(``scipy.optimize.linear_sum_assignment``) on ``distance / gate + (1 - IoU)`` plus, when given,
appearance distances (the torso's mean colour, and the colour histograms of ``appearance``: they
tell two people apart where they cross). A detection is within reach inside its gate, or up to
BOX_MATCH_REACH gates off where its box overlaps the predicted one (far away a pixel of the foot
row is a lot of ground). A crowded detection whose box ends well above the predicted bottom (the
feet hidden behind someone) is matched but does not move its track. A detection without a
position (NaN) is matched by box overlap alone. A matched detection a jump from the prediction
(over half a gate) or of another size does not move its track, unless lone detections so keep
coming JUMP_FRAMES frames in a row, consistent with each other and not shorter than its box: then
the track lags its person and follows them (:meth:`Tracker._jump_persists`). A track whose
detections stop looking like it (SPLIT_STRIKES usable frames in a row) went on with someone
else after a crowd: it is split back to the first of those frames that looks like the one it
went on with, and the rest is a new person (``Tracker.splits`` says so, for the frames already
recorded). A track that has stood in one place is held there while its detection is crowded
(someone walking past in front or behind: the box and the sole are theirs), so it does not go off
with the passer-by.

A new track is tentative until it has ``min_hits`` hits, and dies at its first miss while
tentative (flicker never becomes a person). A confirmed track coasts on its prediction through
``max_gap`` missed frames (an occlusion), then ends. Public ids are given at confirmation:
1, 2, 3, ... in order of confirmation. After the video, :meth:`Tracker.fragments` says which
tracks continue which (one person lost in a group or behind something for longer).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from .appearance import Looks, colourfulness, distance, distances

UNMATCHED = -1
JOIN_GATE = 4.0  # fragments: the smallest gate (position units) between an end and a start
# (2.0 at first: vtest.avi measured with our camera and three others as wrong as a given one may be,
# 4 encodings each, 238 of 16 x 19 people matched and 3 runs over 28 reported; 3.0: 245 and none;
# 4.0 with heights compared at the ends, JOIN_HEIGHT_DIFFERENCE: see that)
JOIN_HEIGHT_DIFFERENCE = 0.12  # fragments: the most (metres) an end's height and a start's may differ
# (0.08 before, whole tracks' medians. vtest.avi six encodings times four cameras, 24 x 19 people:
# 386 matched, 11 runs with 17 or more, 2 over 28 reported; ends at 0.08: 384; ends at 0.12 and
# JOIN_GATE 4: 399, 17 runs, none over 28. Real tracks' ends read some centimetres off: a foot
# hidden as the crowd that ended one closes in, a camera that is off reads far and near apart)
MAX_JOIN_OVERLAP = 10  # frames a later fragment may start before the earlier one was last seen
BOX_MATCH_IOU = 0.4  # a detection overlapping a track's predicted box this much ...
BOX_MATCH_REACH = 2.0  # ... may be this many gates from its predicted position
BOX_JOIN_GAP = 3  # fragments: a track starting within so many frames of an end ...
BOX_JOIN_IOU = 0.3  # ... over the end's last box this much (IoU) is within reach
MIN_LOOKS = 5  # usable frames a track needs before its look is trusted (matching, splitting)
SPLIT_LOOK_DISTANCE = 0.4  # a detection further from a track's recent or first look (appearance.distance) ...
# (0.5 let vtest.avi's jeans man's track go on with the man beside him, 0.37-0.46 apart)
SPLIT_STRIKES = 5  # ... on so many usable frames in a row is someone else: the track is split
# back to the first of those frames from which on all look like the last one (this close: the one
# it went on with; vtest.avi: a walker's strikes 0.08-0.12 from each other, 0.25 from the first,
# 11 frames before them, on a passer-by's box)
SAME_LOOK_DISTANCE = 0.2
MAX_LOOK_DISTANCE = 0.45  # fragments: colour histograms further apart (appearance.distance) are other people
# (vtest.avi: one person's looks across a gap 0.20-0.33 apart, and up to 0.43 where one end was in a group)
MAX_JOIN_COST = 2.0  # fragments: the most a join may cost (squared reach, look, height shares + gap share)
UNSEEN_LOOK = 0.5  # fragments: the appearance cost of a track never seen apart from others
EXIT_MARGIN = 0.02  # fragments: a track last seen this close to the image's side (share of its width) ...
EXIT_GAP = 3  # ... and not picked up again within so many frames left the view: someone coming back is a new person
STILL_FRAMES = 25  # a track whose last so many positions ...
STILL_SPREAD = 0.25  # ... lie within this share of its gate of their mean stands still: a crowded
# detection (someone passing in front or behind) does not move it (it would follow the passer-by)
FEET_HIDDEN_SHARE = 0.2  # a crowded box ending this share of its height above the predicted bottom: feet hidden
JUMP_FRAMES = 5  # lone detections a jump from the prediction in so many frames in a row move the track ...
JUMP_MIN_HEIGHT = 0.95  # ... unless their boxes are shorter than its last one by more than this share (cut by something in front)
RETURN_REACH = 0.25  # fragments: a start this share of the join gate from an end at the side: back in view where lost
COLOURED_TOP = 0.25  # fragments: a torso with this share of coloured pixels is told apart by its histogram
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
    start_box: np.ndarray | None = None  # its first box
    feature: np.ndarray | None = None  # running mean appearance (e.g. the torso's colour)
    looks: Looks = field(default_factory=Looks)  # colour histograms at its start and end (appearance.py)
    look_strikes: int = 0  # usable frames in a row that look unlike the track's recent ones
    # the track's state before those strikes (last frame, position, box, velocities) and each
    # strike's (frame, box, position, look): a split goes back to them (Tracker._split)
    strike_state: tuple | None = None
    strikes: list = field(default_factory=list)
    recent: deque = field(default_factory=lambda: deque(maxlen=STILL_FRAMES))  # its last filtered positions
    side: tuple | None = None  # (frame, image x) where it was last one of people side by side
    jumps: list = field(default_factory=list)  # (frame, position, box) of lone detections a jump away in a row

    @property
    def still(self) -> bool:
        """Has it stood in one place over its last STILL_FRAMES positions?"""
        if len(self.recent) < STILL_FRAMES:
            return False
        pts = np.array(self.recent)
        return bool(np.linalg.norm(pts - pts.mean(axis=0), axis=1).max() <= STILL_SPREAD * self.gate)

    @property
    def confirmed(self) -> bool:
        return self.id != UNMATCHED

    def predict(self, frame: int) -> tuple[np.ndarray, np.ndarray]:
        """Position and box expected in ``frame``: the box moves with its centre's velocity and
        keeps its size (a size extrapolated over an occlusion degenerates)."""
        dt = frame - self.last_frame
        shift = 0.5 * (self.box_vel[:2] + self.box_vel[2:])
        return self.pos + self.vel * dt, self.box + np.tile(shift, 2) * dt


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
        self.splits: list[tuple[int, int, int]] = []  # (id, new id, from frame) of the tracks split (see _split)
        self._next_key = 0
        self._next_id = 1

    # ------------------------------------------------------------------ per frame
    def update(self, frame: int, boxes: np.ndarray, positions: np.ndarray, gates, reliable=None,
               features=None, looks=None, crowded=None, starts=None, groups=None) -> np.ndarray:
        """Match this frame's detections; returns the track key of each detection (every
        detection gets one: a matched track or a new tentative one), ``UNMATCHED`` for suppressed
        duplicates. Use :meth:`public_id` to turn keys into reported ids. Detections not
        ``reliable`` (e.g. people overlapping: rough positions and boxes) are matched but do not
        move their track, which keeps to its prediction, and start none. ``features`` (N, k):
        appearance vectors, compared (Euclidean, in units of ``feature_scale``) with each track's
        running mean. ``looks`` (N, appearance.SIZE): descriptors (NaN rows: not usable, e.g.
        people overlapping) kept per track for joining its fragments (:meth:`fragments`).
        ``crowded``: detections touching two or more tracks; one matched to a track that stands
        still (:attr:`Track.still`) keeps that track where it stands, and none changes the torso
        colour its track remembers (the box holds several people: their colours mixed)."""
        boxes = np.asarray(boxes, float).reshape(-1, 4)
        positions = np.asarray(positions, float).reshape(-1, 2)
        gates = np.broadcast_to(np.asarray(gates, float), (len(boxes),))
        reliable = np.ones(len(boxes), bool) if reliable is None else np.asarray(reliable, bool)
        crowded = np.zeros(len(boxes), bool) if crowded is None else np.asarray(crowded, bool)
        feats = None if features is None else np.asarray(features, float).reshape(len(boxes), -1)
        keys = np.full(len(boxes), UNMATCHED, dtype=int)
        looks = None if looks is None else np.asarray(looks, float).reshape(len(boxes), -1)
        rows, cols = self._assign(frame, boxes, positions, gates, feats, looks)
        if groups is not None:
            cols = self._keep_sides(frame, rows, cols, boxes, np.asarray(groups))
        changed = []
        for r, c in zip(rows, cols):
            t = self.tracks[r]
            if looks is not None and reliable[c] and self._looks_changed(t, looks[c], frame, boxes[c], positions[c]):
                changed.append((t, c))  # someone else now: the track switched people in a crowd
                continue
            if crowded[c] and t.still:
                self._hold(t, frame)  # someone passing: the box and the sole may be theirs
            elif reliable[c] and not (crowded[c] and self._feet_hidden(t, frame, boxes[c])) \
                    and ((self._same_size(t, boxes[c]) and self._plausible_step(t, frame, positions[c], gates[c], boxes[c]))
                         or self._jump_persists(t, frame, boxes[c], positions[c], gates[c], crowded[c])):
                t.jumps = []
                self._correct(t, frame, boxes[c], positions[c], gates[c])
                if feats is not None and not crowded[c]:  # (a crowded box's colours are several people's)
                    t.feature = feats[c].copy() if t.feature is None else 0.9 * t.feature + 0.1 * feats[c]
                if looks is not None and not t.look_strikes:  # (unlike its look: kept out of it)
                    t.looks.add(looks[c])
            else:
                self._coast_matched(t, frame)
            keys[c] = t.key
        for t, c in changed:
            keys[c] = self._split(t, frame, boxes[c], positions[c], gates[c],
                                  None if feats is None else feats[c], looks[c]).key
        matched_boxes = boxes[cols] if len(cols) else np.zeros((0, 4))
        for c in np.setdiff1d(np.arange(len(boxes)), cols):
            if len(matched_boxes) and overlap_ratio(boxes[c:c + 1], matched_boxes).max() > self.duplicate_iou:
                continue  # a second box on someone already matched
            if not reliable[c] or not np.all(np.isfinite(positions[c])) or (starts is not None and not starts[c]):
                continue  # no trustworthy position to start a person from
            t = self._start(frame, boxes[c], positions[c], gates[c])
            t.feature = None if feats is None else feats[c].copy()
            if looks is not None:
                t.looks.add(looks[c])
            keys[c] = t.key
            matched_boxes = np.vstack([matched_boxes, boxes[c]])
        self._age(frame, set(keys[keys != UNMATCHED].tolist()))
        return keys

    def _keep_sides(self, frame, rows, cols, boxes, groups, within: int = 50):
        """People side by side keep their sides: two detections of one group (the parts of people
        whose pixels merged) matched to two tracks that were last seen side by side (within
        ``within`` frames) go to them in the same left-right order."""
        cols = np.array(cols)
        where = {int(c): k for k, c in enumerate(cols)}
        for g in set(groups[groups > 0].tolist()):
            members = [int(c) for c in np.flatnonzero(groups == g) if int(c) in where]
            if len(members) != 2:
                continue
            (a, b), tracks = members, [self.tracks[rows[where[m]]] for m in members]
            if any(t.side is None or frame - t.side[0] > within for t in tracks):
                continue
            x = [(boxes[m][0] + boxes[m][2]) / 2 for m in members]
            if (x[0] - x[1]) * (tracks[0].side[1] - tracks[1].side[1]) < 0:  # sides swapped: swap back
                cols[where[a]], cols[where[b]] = b, a
        for r, c in zip(rows, cols):
            if groups[c] > 0:
                self.tracks[r].side = (frame, float((boxes[c][0] + boxes[c][2]) / 2))
        return cols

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

    def touched(self, frame: int, boxes: np.ndarray, pad: float = 0.1,
                max_misses: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Which confirmed tracks' predicted boxes (grown by ``pad``) each box (N, 4) touches: (N, T)
        bool, and those T predicted boxes (T, 4). Touching two or more: people close together in
        the image, even where the detector sees only one box. Only tracks missed at most
        ``max_misses`` frames in a row count (default: all that coast)."""
        boxes = np.asarray(boxes, float).reshape(-1, 4)
        most = self.max_gap if max_misses is None else min(self.max_gap, max_misses)
        live = [t.predict(frame)[1] for t in self.tracks if t.confirmed and t.misses <= most]
        pred = np.array(live, float).reshape(-1, 4)
        if not len(pred) or not len(boxes):
            return np.zeros((len(boxes), len(pred)), bool), pred
        w, h = (pred[:, 2] - pred[:, 0])[:, None], (pred[:, 3] - pred[:, 1])[:, None]
        grown = pred + pad * np.hstack([-w, -h, w, h])
        return overlap_ratio(boxes, grown) > 0.05, pred

    def finish(self) -> list[Track]:
        """End every track; returns all confirmed tracks ever seen, by id."""
        self.ended.extend(self.tracks)
        self.tracks = []
        return sorted((t for t in self.ended if t.confirmed), key=lambda t: t.id)

    def fragments(self, max_gap: int, max_step: float | None = None, heights: dict | None = None,
                  max_height_difference: float = JOIN_HEIGHT_DIFFERENCE,
                  max_look_distance: float = MAX_LOOK_DISTANCE,
                  blind_gap: int | None = None, dark_gap: int | None = None,
                  frame_size: tuple[int, int] | None = None, guessed: set | None = None,
                  end_heights: dict | None = None, return_gap: int | None = None) -> dict[int, int]:
        """After :meth:`finish`: ``{id: earlier id}`` for confirmed tracks that continue an earlier
        one (a person lost for longer than the tracker's ``max_gap``, e.g. a long occlusion or a
        group, or picked up afresh while their old track still coasted: up to MAX_JOIN_OVERLAP
        frames of overlap), at most ``max_gap`` frames later. A continuation

        - starts within reach of where the earlier one was (or was heading): with ``max_step``
          (position units a person covers per frame at most), the larger gate (JOIN_GATE at
          least: where the ends' positions may err) plus what a walker covers in the gap; without
          it, that gate widened per frame of the gap (the tracker's ``gate_growth``: 4 % a frame,
          3 m grew to 9 m over 2 s, which let the CCTV stand-in's walkers' ids go to others 6-10 m away);
        - looks alike: the colour histograms of the earlier one's last usable frames and the later
          one's first (appearance.py) are less than ``max_look_distance`` apart; where both wear
          dark or grey tops (histograms tell those apart poorly) the gap must be at most
          ``dark_gap`` frames, and where either was never seen apart from others, the torso
          colours must agree and the gap be at most ``blind_gap`` frames (defaults ``max_gap``);
        - is as tall, where ``heights`` (``{id: metres}``) knows both: within
          ``max_height_difference``, the earlier one's height at its end against the later one's
          at its start where ``end_heights`` (``{id: (start, end) metres}``) has them (nearly the
          same place: a camera that is off reads one person taller far away than near, which
          whole-track heights would hold against the join); but a height in ``guessed`` (ids
          whose every height was read against a painted-in guess: a still person's head or shoes
          left in it) keeps no track away that starts where it was (within its gate, JOIN_GATE at
          least): the person setting off;
        - does not follow a track that left the view: with ``frame_size`` (w, h), one last seen
          within EXIT_MARGIN of the image's left, right or bottom side and not picked up within
          EXIT_GAP frames walked out (someone who comes back is counted as a new person, as
          tracking ground truths count them; telling them apart from a look-alike is guesswork);
          nor, the other way round, is one first seen there more than EXIT_GAP frames after the
          earlier one's end: someone walking into the view (on vtest.avi a walker's first frames at
          the right side went to the chain of someone lost 44 frames before, 4 m away). Except
          within ``return_gap`` frames for someone who stayed in view (:func:`_stayed_in_view`:
          picked up again within RETURN_REACH of their gate, their colour histograms seen on both
          ends and alike, both ends measured; on vtest.avi a woman on the grass by the bottom
          edge, cut by it, was missed for 20 frames).

        Ends and starts are paired by one global assignment (Hungarian) on the sum of the squares
        of the reach used and of the appearance and height differences (each a share of its
        limit: one difference near its limit costs more than several small ones) plus the gap (a
        share of ``max_gap``), at most MAX_JOIN_COST; an end or a start may also stay unpaired at
        half that each, so that one close pair is not given up for two far ones. Chains resolve
        to their first track, and a link is dropped where the later track differs in height from
        the chain's median (with ``end_heights``: from the chain's last known end height) or in
        look from the chain's last look (unmeasured or unseen fragments in between would otherwise
        bridge two people)."""
        done = sorted((t for t in self.ended if t.confirmed), key=lambda t: t.first_frame)
        heights = heights or {}
        ends = end_heights or {}
        guessed = guessed or set()
        blind_gap = max_gap if blind_gap is None else int(blind_gap)
        dark_gap = max_gap if dark_gap is None else int(dark_gap)
        cost = np.full((len(done), len(done)), _INFEASIBLE)
        entered = [_entered(b, frame_size) for b in done]
        for i, a in enumerate(done):
            exited = frame_size is not None and at_image_side(a.box, frame_size, top=False)
            for j, b in enumerate(done):
                gap = b.first_frame - a.last_frame
                if gap < -MAX_JOIN_OVERLAP or gap > max_gap or b.first_frame <= a.first_frame:
                    continue
                looks, seen = self._look_difference(a, b, max_look_distance)
                if (exited or entered[j]) and gap > EXIT_GAP and not (
                        return_gap is not None and gap <= return_gap and _stayed_in_view(a, b, seen, ends)):
                    continue
                if looks is None or gap > {"seen": max_gap, "dark": dark_gap, "unseen": blind_gap}[seen]:
                    continue  # looks like someone else, or lost for too long to tell
                ha, hb = heights.get(a.id), heights.get(b.id)
                if a.id in ends and b.id in ends:
                    ha, hb = ends[a.id][1], ends[b.id][0]
                if a.id in guessed and np.linalg.norm(a.pos - b.start_pos) <= max(a.gate, JOIN_GATE):
                    ha = None  # where a still person stood, measured against a guess, they set off
                tall = 0.0 if ha is None or hb is None else abs(ha - hb) / max_height_difference
                if tall > 1.0:
                    continue  # someone of another height
                # from where it was heading, or from where it was (a velocity spoilt by an occlusion)
                miss = min(np.linalg.norm(a.pos + a.vel * gap - b.start_pos), np.linalg.norm(a.pos - b.start_pos))
                if max_step is not None:  # as far as a walker gets in the gap, past where the ends' positions may err
                    reach = max(a.gate, b.gate, JOIN_GATE) + max_step * max(gap, 0)
                else:
                    reach = max(a.gate, b.gate, JOIN_GATE) * (1 + self.gate_growth * abs(gap))
                d = float(miss) / reach
                if abs(gap) <= BOX_JOIN_GAP and b.start_box is not None:
                    # or picked up where its box was: a sole's jump far away is metres of ground
                    d = min(d, max(0.0, 1.0 - box_iou(a.box[None], b.start_box[None])[0, 0]) / (1.0 - BOX_JOIN_IOU))
                total = d ** 2 + looks ** 2 + tall ** 2 + max(gap, 0) / max(max_gap, 1)
                if d < 1.0 and total <= MAX_JOIN_COST:  # each within its limit, and not all near it
                    cost[i, j] = total
        rows, cols = linear_sum_assignment(_with_unjoined(cost, MAX_JOIN_COST / 2))
        later_of = {int(c): int(r) for r, c in zip(rows, cols) if r < len(done) and c < len(done) and cost[r, c] < _INFEASIBLE}
        joined: dict[int, int] = {}
        chain_heights: dict[int, list[float]] = {}  # first id -> the known heights along its chain
        chain_look: dict[int, np.ndarray] = {}  # first id -> the latest known look along its chain
        chain_end: dict[int, float] = {}  # first id -> the end height of its latest measured track (end_heights)
        for j, b in enumerate(done):  # by first frame: an earlier track's own join is known
            if j not in later_of:
                continue
            a = done[later_of[j]]
            first = joined.get(a.id, a.id)
            hs = chain_heights.setdefault(first, [heights[first]] if first in heights and first not in guessed else [])
            if a.looks.last is not None:
                chain_look[first] = a.looks.last
            hb, look_b = heights.get(b.id), b.looks.first
            if ends:
                if first not in chain_end and first in ends and first not in guessed:
                    chain_end[first] = ends[first][1]
                if first in chain_end and b.id in ends and abs(chain_end[first] - ends[b.id][0]) > max_height_difference:
                    continue
            elif hs and hb is not None and abs(float(np.median(hs)) - hb) > max_height_difference:
                continue
            if first in chain_look and look_b is not None and distance(chain_look[first], look_b) > max_look_distance:
                continue
            joined[b.id] = first
            if b.id in ends and b.id not in guessed:
                chain_end[first] = ends[b.id][1]
            if hb is not None:
                hs.append(hb)
        return joined

    def _look_difference(self, a: Track, b: Track, max_look_distance: float) -> tuple[float | None, str]:
        """How unlike the end of ``a`` the start of ``b`` looks, as a share of the limit (None: over
        it), and how well that is known: ``seen`` (colour histograms of both), ``dark`` (both wear
        an uncoloured top, dark or grey like most people, which histograms tell apart poorly: at
        least UNSEEN_LOOK) or ``unseen`` (either never seen apart from others: the torso colours
        must agree; UNSEEN_LOOK)."""
        end, start = a.looks.last, b.looks.first
        if end is not None and start is not None:
            d = distance(end, start) / max_look_distance
            if d > 1.0:
                return None, "seen"
            if max(colourfulness(end), colourfulness(start)) >= COLOURED_TOP:
                return d, "seen"
            return max(d, UNSEEN_LOOK), "dark"
        if a.feature is not None and b.feature is not None:
            if np.linalg.norm(a.feature - b.feature) / self.feature_scale > self.max_feature_distance:
                return None, "unseen"
        return UNSEEN_LOOK, "unseen"

    # ------------------------------------------------------------------ internals
    def _assign(self, frame, boxes, positions, gates, feats=None, looks=None):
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
        # within the gate, or the box where predicted and the position a little beyond (a sole
        # that jumped: far away a pixel of the foot row is a lot of ground)
        near = (dist <= 1.0) | ((iou >= BOX_MATCH_IOU) & (dist <= BOX_MATCH_REACH))
        feasible = np.where(no_pos[None, :], iou > 0.3, near)
        if feats is not None:
            have = [k for k, t in enumerate(self.tracks) if t.feature is not None]
            if have:
                tf = np.array([self.tracks[k].feature for k in have])
                app = np.linalg.norm(tf[:, None, :] - feats[None, :, :], axis=2) / self.feature_scale
                cost[have] += app
                feasible[have] &= app <= self.max_feature_distance
        if looks is not None:  # colour histograms, where both the track and the detection have them
            have = [k for k, t in enumerate(self.tracks) if t.looks.count >= MIN_LOOKS]
            if have:
                d = distances(np.array([self.tracks[k].looks.last for k in have]), np.nan_to_num(looks, nan=0.0))
                seen = np.all(np.isfinite(looks), axis=1)
                cost[have] += np.where(seen[None, :], d, 0.0)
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
            t.recent.append(t.pos.copy())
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

    def _feet_hidden(self, t: Track, frame: int, box: np.ndarray, tolerance: float = FEET_HIDDEN_SHARE) -> bool:
        """Does a crowded detection's box end above where the track expects its bottom, by more
        than ``tolerance`` of its height? Then someone in front hides the feet: the box stops at
        the knees, and the position taken from its bottom lies metres too far. (A rendered walker
        passing behind two others: his box's bottom jumped from 502 to 434 px in one frame, within
        the size test; his track took the position 1.2 m further, then ran off at 0.3 m a frame
        and lost him.) A bottom that creeps up a little each frame is still followed."""
        if t.hits < self.min_hits:
            return False
        pred_box = t.predict(frame)[1]
        return float(pred_box[3] - box[3]) > tolerance * float(pred_box[3] - pred_box[1])

    def _plausible_step(self, t: Track, frame: int, pos: np.ndarray, gate: float, box=None) -> bool:
        """Is the measured position within half a gate of the prediction, or the ``box`` where
        the track expects it? (A jump further moves an established track only if it persists.)"""
        if t.hits < 2 * self.min_hits or not np.all(np.isfinite(pos)):
            return True
        pred, pred_box = t.predict(frame)
        if box is not None and box_iou(pred_box[None], box[None])[0, 0] >= BOX_MATCH_IOU:
            return True  # the box is where predicted: the position's jump is the sole's noise
        return float(np.linalg.norm(pos - pred)) <= 0.5 * max(gate, t.gate) or t.misses > 0

    def _jump_persists(self, t: Track, frame: int, box, pos, gate: float, crowded: bool) -> bool:
        """Has the track been matched to lone detections (not crowded) a jump from its prediction,
        or taller than its last box, for JUMP_FRAMES frames in a row, each within a plausible step
        of the one before and as tall? Then its person is there and the track lags: it coasted on
        a velocity or kept a box that a crowd had bent, and a track matched but not moved never
        catches up (vtest.avi's bald man turning back past the couple: his track 1.8 m behind him
        and its box 57 px tall against his 80 for 7 frames, then a new id). The track is moved back
        to the first of them and on from there (``t.jumps``). A box shorter than the track's (cut
        by something in front) never moves it so: its bottom is not the person's."""
        h_track, h_box = t.box[3] - t.box[1], box[3] - box[1]
        if crowded or not np.all(np.isfinite(pos)) or h_box < JUMP_MIN_HEIGHT * h_track:
            t.jumps = []
            return False
        if t.jumps:
            f0, p0, b0 = t.jumps[-1]
            step = float(np.linalg.norm(np.asarray(pos) - p0)) / max(1, frame - f0)
            h_last = b0[3] - b0[1]
            if frame - f0 > 2 or step > 0.5 * max(gate, t.gate) or abs(h_box - h_last) > 0.25 * max(h_last, 1e-6):
                t.jumps = []
        t.jumps.append((frame, np.array(pos, float), np.array(box, float)))
        if len(t.jumps) < JUMP_FRAMES:
            return False
        (f0, p0, b0), (f1, p1, b1) = t.jumps[0], t.jumps[-2]
        dt = max(1, f1 - f0)
        t.pos, t.box, t.last_frame = p1.copy(), b1.copy(), f1
        t.vel = (p1 - p0) / dt
        t.box_vel = (b1 - b0) / dt
        return True

    def _looks_changed(self, t: Track, descriptor: np.ndarray, frame: int = -1, box=None, pos=None) -> bool:
        """Does a detection matched to ``t`` look unlike the track's recent frames, for the
        SPLIT_STRIKES-th usable frame in a row? (Counts the strikes, and keeps where they began:
        each strike's ``frame``, the detection's ``box`` and ``pos``, and the track's state before them.)"""
        if t.looks.count < MIN_LOOKS or not np.all(np.isfinite(descriptor)):
            return False
        if max(distance(t.looks.last, descriptor), distance(t.looks.first, descriptor)) <= SPLIT_LOOK_DISTANCE:
            t.look_strikes, t.strike_state, t.strikes = 0, None, []
            return False
        if box is not None:
            if not t.look_strikes:
                t.strike_state = (t.last_frame, t.pos.copy(), t.box.copy(), t.vel.copy(), t.box_vel.copy())
                t.strikes = []
            t.strikes.append((frame, np.array(box, float), np.array(pos, float), np.array(descriptor, float)))
        t.look_strikes += 1
        return t.look_strikes >= SPLIT_STRIKES

    def _split(self, t: Track, frame: int, box, pos, gate, feature, descriptor) -> Track:
        """End ``t`` (its person was lost in a crowd and it went on with someone else) and go on
        with a new confirmed track from this detection. Both go back to where the strikes began
        (:meth:`_looks_changed`): ``t`` ends as it was before them, the new track begins at the
        first of them that looks like the person it goes on with, and ``splits`` gets ``(t's id,
        the new id, that frame)``: the frames from then on are the other person's
        (:meth:`result.Recorder.split` moves them)."""
        self.tracks.remove(t)
        self.ended.append(t)
        new = self._start(frame, box, pos, gate)
        new.vel, new.box_vel, new.hits = t.vel.copy(), t.box_vel.copy(), max(t.hits, self.min_hits)
        if not new.confirmed:
            new.id = self._next_id
            self._next_id += 1
        new.feature = None if feature is None else np.asarray(feature, float).copy()
        new.looks.add(descriptor)
        if t.strike_state is not None and t.strikes:
            t.last_frame, t.pos, t.box, t.vel, t.box_vel = t.strike_state
            now = t.strikes[-1][3]
            k = len(t.strikes) - 1  # the first strike from which on all look like the last one
            while k > 0 and distance(t.strikes[k - 1][3], now) <= SAME_LOOK_DISTANCE:
                k -= 1
            since, first_box, first_pos, _ = t.strikes[k]
            new.first_frame, new.start_box = since, first_box
            new.start_pos = first_pos if np.all(np.isfinite(first_pos)) else new.start_pos
            if t.confirmed:
                self.splits.append((t.id, new.id, since))
        return new

    def _hold(self, t: Track, frame: int) -> None:
        """Matched where it stands still, but in a crowd: stay in place, count a hit."""
        t.vel = np.zeros(2)
        t.box_vel = np.zeros(4)
        t.last_frame = frame
        t.hits += 1
        t.misses = 0

    def _coast_matched(self, t: Track, frame: int) -> None:
        """Matched to a detection that cannot be trusted: stay on the prediction, count a hit."""
        t.pos, t.box = t.predict(frame)
        t.last_frame = frame
        t.hits += 1
        t.misses = 0

    def _start(self, frame, box, pos, gate) -> Track:
        t = Track(self._next_key, box.copy(), pos.copy(), frame, frame, gate=float(gate), start_pos=pos.copy(),
                  start_box=box.copy())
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


def _with_unjoined(cost: np.ndarray, unjoined: float) -> np.ndarray:
    """The (N, M) cost of pairing ends with starts, grown to (N + M, M + N) so that an end or a
    start may stay unpaired at ``unjoined`` each: the assignment then weighs one close pair against
    two far ones instead of making as many pairs as it can (on vtest.avi it gave a fragment of one
    walker to another's chain so that a second far pair could be made)."""
    n, m = cost.shape
    out = np.full((n + m, m + n), _INFEASIBLE)
    out[:n, :m] = cost
    out[np.arange(n), m + np.arange(n)] = unjoined
    out[n + np.arange(m), np.arange(m)] = unjoined
    out[n:, m:] = 0.0
    return out


# ---------------------------------------------------------------------- box geometry (pure)
def _stayed_in_view(a: Track, b: Track, seen: str, end_heights: dict) -> bool:
    """Did ``a``, lost at the image's side, stay in view until ``b`` picked them up again? ``b``
    starts within RETURN_REACH of the join gate of where ``a`` was on the ground, both looks were
    seen (coloured tops, told apart by their histograms: dark or unseen ones are anyone's) and
    both ends have a height (compared as for any join). Which way the lost box was moving does
    not tell: a box cut by the frame's edge grows and shifts as the cut moves (vtest.avi: a woman
    walking away from the bottom edge, her cut box's bottom moving down 7 px a frame)."""
    if seen != "seen" or a.id not in end_heights or b.id not in end_heights:
        return False
    return bool(np.linalg.norm(a.pos - b.start_pos) <= RETURN_REACH * max(a.gate, b.gate, JOIN_GATE))


def _entered(track: Track, frame_size) -> bool:
    """Was ``track`` first seen at the image's left, right or bottom side (walking into view)?"""
    return frame_size is not None and track.start_box is not None and at_image_side(track.start_box, frame_size, top=False)


def at_image_side(box, frame_size, top: bool = True, margin: float = EXIT_MARGIN, reach_px: float = 0.0) -> bool:
    """Does a box (xyxy) touch a side of the image (within ``margin`` of its width, or ``reach_px``
    if more)? ``top``: the top side counts too (where people walk out of view it does not: it is
    the far distance, where they shrink away rather than leave)."""
    w, h = frame_size
    pad = max(margin * w, float(reach_px))
    return bool(box[0] <= pad or box[2] >= w - pad or box[3] >= h - pad or (top and box[1] <= pad))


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
