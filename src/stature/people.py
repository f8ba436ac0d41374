"""Who is a person, and how tall, from the tracks' records after the video (``pipeline`` runs these
at the end, in this order):

- tracks that are no one: phantoms (never a detector's person, or a still person's ghost) and
  fragments (a piece of someone tracked under another id: :func:`is_fragment`);
- tracks that are one person: fragments joined (:func:`join_fragments`), someone who came out from
  behind another (:func:`came_out_from_behind`, :func:`without_the_one_behind`), people walking side
  by side keeping their sides (:func:`untangle_pairs`);
- frames that are no one's own: merged with a neighbour's pixels (:func:`without_merged_frames`),
  located against a guess (:func:`seen_empty_only`, :func:`without_unboxed_guesses`);
- :func:`summarise_people`: one standing height and 95 % interval per person (``stats``), or
  none with the reason (too few usable frames, inconsistent, implausible).
"""

from __future__ import annotations

import copy
from array import array
from dataclasses import replace

import numpy as np

from .heights import WALKING_MPS
from .motion import enlarge_boxes
from .result import PER_USED_FRAME, PersonRecord
from .stats import stride_free_heights, summarise_height, with_censored_peaks, with_unresolved_gait
from .tracker import at_image_side, box_iou
def is_phantom(record: PersonRecord, min_seen: int, min_score: float) -> bool:
    """A confirmed track that still is not a person: seen too briefly, or never recognised as a
    person by the detector (a moving blob only)."""
    return record.seen < min_seen or record.max_score < min_score


def is_still_phantom(record, min_score: float) -> bool:
    """A track that stood in one place and was never recognised as a person by the detector: the
    ghost a person who stood still leaves in the background when they set off, no one's
    continuation (joined to a passer-by's fragment, the ghost's constant 1.11 m got reported)."""
    return record is not None and record.max_score < min_score and len(record.speeds) > 0 \
        and float(np.median(record.speeds)) < WALKING_MPS


# A standing height over this is hardly any person's (about one man in 10,000 among the tallest
# nations, fewer elsewhere): it is the pixels of people one behind the other, merged into one tall
# silhouette throughout (the CCTV stand-in drawn with seed 2: 2.32 and 2.56 m, +-0.03 m, for people
# of 1.59 and 1.75 m; the 2.56 m ran from the head of a walker behind two others to their soles;
# fresh rendered seed 61: 2.121 m from the soles of a 1.683 m walker and the head of a 1.843 m one
# a step behind, in 51 frames that agreed, read as one person by the detector). No height; the
# reading is kept as ``implausible_m``.
MAX_STANDING_M = 2.10
# Someone unusable (occluded, merged with others) in most of their frames (see measurable) who
# reads taller than this is taken for merged people too: their few clean frames are as likely
# moments when two silhouettes looked like one (CCTV stand-in, seed 3 square: 2.078 +- 0.069 m
# from 18 of 90 frames, 57 occluded, for a 1.617 m walker among others).
MOSTLY_HIDDEN_MAX_M = 2.00
MAX_SIGMA_M = 0.15  # a height this uncertain (1 sigma) is none: its frames disagree by decimetres
# (vtest.avi re-encoded at 7 fps: a merged pair read 2.43 +- 0.47 m from 2 frames at 1.7 m and 7 at
# 2.2-2.6 m; every other person there, and on vtest at 10 fps, 0.02-0.08 m)


PAIR_TOGETHER_S = 3.0  # two people side by side for this long walk together ...
PAIR_SIDE_SHARE = 0.6  # ... when one is on the same side of the other in this share of those frames


def untangle_pairs(people: dict[int, PersonRecord], ids, fps: float) -> int:
    """People walking side by side keep their sides: for two people beside each other (box centres
    within 1.5 box widths, feet level) for PAIR_TOGETHER_S or more, mostly one on the left, the
    frames where the boxes say the other way round (the detector's boxes on a pair straddle them,
    and the two tracks trade them) get their boxes swapped - rows that measured nobody only
    (occluded, not seen: a used row's height stays with its person). Returns the rows swapped."""
    ids = [i for i in ids if i in people and len(people[i].rows)]
    at = {i: {f: k for k, f in enumerate(people[i].rows.frames)} for i in ids}
    need, swapped = PAIR_TOGETHER_S * fps, 0
    for n, p in enumerate(ids):
        for q in ids[n + 1:]:
            common = sorted(at[p].keys() & at[q].keys())
            if len(common) < need:
                continue
            rp, rq = people[p].rows, people[q].rows
            kp = np.array([at[p][f] for f in common])
            kq = np.array([at[q][f] for f in common])
            bp = np.array([rp.boxes[4 * k:4 * k + 4] for k in kp], float)
            bq = np.array([rq.boxes[4 * k:4 * k + 4] for k in kq], float)
            width = 0.5 * (bp[:, 2] - bp[:, 0] + bq[:, 2] - bq[:, 0])
            tall = 0.5 * (bp[:, 3] - bp[:, 1] + bq[:, 3] - bq[:, 1])
            dx = 0.5 * (bp[:, 0] + bp[:, 2] - bq[:, 0] - bq[:, 2])
            beside = (np.abs(dx) < 1.5 * width) & (np.abs(bp[:, 3] - bq[:, 3]) < 0.15 * tall)
            sided = beside & (np.abs(dx) >= 0.3 * width)
            if beside.sum() < need or not sided.any():
                continue
            side = np.sign(dx[sided].sum())
            if np.mean(np.sign(dx[sided]) == side) < PAIR_SIDE_SHARE:
                continue  # they change sides: not walking together (or crossing)
            for j in np.flatnonzero(sided & (np.sign(dx) == -side)):
                a, b = int(kp[j]), int(kq[j])
                if rp.used[a] or rq.used[b]:
                    continue
                box_a, box_b = rp.boxes[4 * a:4 * a + 4], rq.boxes[4 * b:4 * b + 4]
                rp.boxes[4 * a:4 * a + 4], rq.boxes[4 * b:4 * b + 4] = box_b, box_a
                swapped += 1
    return swapped


EDGE_FRAMES = 2  # a track starting or ending this close to the video's start or end was there all along


def is_fragment(record: PersonRecord, min_seen: int, frame_size, last_frame: int,
                others: list[PersonRecord] = (), min_used: int = 6) -> bool:
    """A track seen in fewer than ``min_seen`` frames that appears or vanishes in the middle of the
    view, away from the image's sides (``frame_size`` (w, h)) and from the video's start and end
    (``last_frame``): people come into view and leave it at the sides, so this is a piece of
    someone tracked under another id (lost in a crowd for a moment), not a person of its own.
    (A short visit at the side of the view, or someone there from the first frame, is a person;
    so is one who comes out from behind someone in ``others``, does not vanish mid-view, and is
    measurable as someone mostly hidden is (MOSTLY_HIDDEN_MIN_USED times ``min_used`` used
    frames): see :func:`came_out_from_behind`. One who vanishes behind someone is not: they are
    mostly a piece of someone tracked again under another id when they come out.)"""
    if record.seen >= min_seen or not len(record.rows):
        return False
    rows = sorted(record.rows, key=lambda r: r[0])
    (first, first_box, *_), (last, last_box, *_) = rows[0], rows[-1]
    appears = first > EDGE_FRAMES and not _near_side(first_box, frame_size)
    vanishes = last < last_frame - EDGE_FRAMES and not _near_side(last_box, frame_size)
    if appears and not vanishes and len(record.frames) >= MOSTLY_HIDDEN_MIN_USED * min_used \
            and came_out_from_behind(record, dict(enumerate(others)), frame_size, min_seen) is not None:
        return False
    return appears or vanishes


def _continues_someone(frame: int, box, others, window: int) -> bool:
    """Was someone in ``others`` last seen within ``window`` frames before ``frame`` (or up to
    BEHIND_FRAMES after it) near ``box``, as far from it as a walker goes in that time (a box
    width and a tenth of one a frame)? A track begun then may be theirs again (lost while someone
    crossed in front of them, their fragments not joined), not someone who was hidden all along."""
    b = np.asarray(box, float)
    for other in others:
        if not frame - window <= other.last_frame <= frame + BEHIND_FRAMES or not len(other.rows):
            continue
        last, ob = max(other.rows, key=lambda r: r[0])[:2]
        ob = np.asarray(ob, float)
        width = max(b[2] - b[0], ob[2] - ob[0])
        reach = width * (1.0 + 0.1 * max(0, frame - last))
        if abs((b[0] + b[2]) - (ob[0] + ob[2])) / 2 <= reach and min(b[3], ob[3]) > max(b[1], ob[1]):
            return True
    return False


BEHIND_FRAMES = 5  # someone a track came out from behind is seen this many frames around that moment ...
BEHIND_APART = 0.3  # ... and later apart from it: their boxes' median IoU over the frames both are seen under this
BEHIND_PAD = 0.1  # boxes grown by this share of their size that overlap touch


def _behind_someone(frame: int, box, own: dict, others) -> "PersonRecord | None":
    """Did the track come out from behind someone at ``frame``? Someone in ``others`` is seen from
    BEHIND_FRAMES before that frame to BEHIND_FRAMES after it, their box there touches ``box``, and
    over the frames both are seen after it they are apart (not a double of the track, whose boxes
    by frame are ``own``). A person who walked one step behind another,
    hidden in one silhouette with theirs, then came out and stayed to the video's end (rendered:
    1.825 m, 28 clean frames at 1.818 m) was dropped as a piece of someone before this. Returns
    that someone (None if no one)."""
    b = np.asarray(box, float)[None]
    for other in others:
        if other.first_frame > frame - BEHIND_FRAMES or other.last_frame < frame + BEHIND_FRAMES:
            continue  # (not seen around then: no rows to look through)
        seen = {f: ob for f, ob, *_ in other.rows}
        if not any(f in seen for f in range(frame - 2 * BEHIND_FRAMES, frame - BEHIND_FRAMES + 1)) or \
                not any(f in seen for f in range(frame + BEHIND_FRAMES, frame + 2 * BEHIND_FRAMES + 1)):
            continue
        close = [f for f in range(frame - BEHIND_FRAMES, frame + BEHIND_FRAMES + 1) if f in seen]
        if not close:
            continue
        nearest = min(close, key=lambda f: abs(f - frame))
        if box_iou(enlarge_boxes(b, BEHIND_PAD), enlarge_boxes(np.asarray(seen[nearest], float), BEHIND_PAD))[0, 0] <= 0:
            continue
        both = [(own[f], seen[f]) for f in own if f in seen and f >= frame]
        if both and np.median([box_iou(np.asarray(p, float)[None], np.asarray(q, float)[None])[0, 0] for p, q in both]) < BEHIND_APART:
            return other
    return None


def came_out_from_behind(record: PersonRecord, others: dict, frame_size, window: int) -> "tuple[int, int] | None":
    """``(frame, id)``: the track's first frame, in the middle of the view, where it came out from
    behind the person ``id`` of ``others`` (id -> record; :func:`_behind_someone`) and did not
    take up someone lost near there within ``window`` frames before (:func:`_continues_someone`);
    None if it did not."""
    if not len(record.rows):
        return None
    rows = sorted(record.rows, key=lambda r: r[0])
    first, first_box = rows[0][0], rows[0][1]
    if first <= EDGE_FRAMES or at_image_side(first_box, frame_size) \
            or at_image_side(first_box, frame_size, top=False, reach_px=first_box[2] - first_box[0]):
        return None  # (the top only within the margin: a tall person near the camera has their head near it)
    by_record = {id(rec): pid for pid, rec in others.items() if rec is not record}
    rest = [rec for rec in others.values() if rec is not record]
    if _continues_someone(first, first_box, rest, window):
        return None
    other = _behind_someone(first, first_box, {f: b for f, b, *_ in rows}, rest)
    return None if other is None else (int(first), by_record[id(other)])


HIDDEN_STEP_M = 0.08  # a track whose used frames before someone came out from behind it read this much over those after (medians) ...
HIDDEN_ABOVE_M = 0.05  # ... loses those before that read this much over the median after


def without_the_one_behind(record: PersonRecord, frame: int, min_used: int, step_m: float = HIDDEN_STEP_M,
                           above_m: float = HIDDEN_ABOVE_M) -> PersonRecord:
    """Where someone came out from behind the record's person at ``frame`` and its used frames
    before then read over ``step_m`` above those after (medians), the record without the frames
    before that read over ``above_m`` above the median after: the one behind was in its
    silhouette, their head above its head (rendered: a 1.818 m walker with a 1.825 m one a step
    behind read 1.92-1.94 m for 54 frames, 1.79-1.82 m once they were apart; reported 1.942 m).
    Left as it is without ``min_used`` used frames after ``frame``. (Without the step test, on
    vtest.avi a man whom a short track passed at the video's end lost 20 of his 55 frames to it:
    1.826 -> 1.762 m; the offset against the labels' box heights went -7.4 -> -7.9 cm.)"""
    frames = np.asarray(record.frames)
    heights = np.asarray(record.heights, float)
    after = frames >= frame
    if after.sum() < min_used or after.all():
        return record
    below = float(np.median(heights[after]))
    if float(np.median(heights[~after])) <= below + step_m:
        return record
    drop = ~after & (heights > below + above_m)
    if not drop.any():
        return record
    return _with_used_frames(record, np.flatnonzero(~drop), "occluded")


def _near_side(box, frame_size) -> bool:
    """Within a box width of the image's side: a person there may be lost by the detector while
    walking out (cut by the edge; a 1.9 m walker near a 1280x720 camera was lost 66 px, half a box
    width, before the side)."""
    return at_image_side(box, frame_size, reach_px=box[2] - box[0])


STEP_PER_HEIGHT = 0.38  # a walker's step length over their height (0.36-0.45 in gait studies)


WALKER_MPS = 0.6  # a person whose median speed is this or more walked (people stroll at 1.0-1.5 m/s)


def step_frames(speed_mps: float, height_m: float, fps: float) -> float | None:
    """Expected step period (frames) of someone of this height walking at this speed."""
    if not speed_mps > 0.3:
        return None
    return STEP_PER_HEIGHT * height_m / speed_mps * fps


MIN_USED_SHARE = 0.25  # a person usable in fewer of the frames they were seen in ...
MOSTLY_HIDDEN_MIN_USED = 3  # ... needs this many times min_used usable frames


def measurable(used: int, seen: int, min_used: int) -> bool:
    """Enough usable frames for a height: ``min_used``, or three times that for someone unusable
    (occluded, merged with others) in over 75 % of the frames they were seen in: their few clean
    frames are as likely moments where two people's merged pixels looked like one (rendered CCTV
    pairs read 2.44 and 2.53 m from 17 of 108 and 8 of 149 frames; vtest.avi loses one person
    so, of 8 usable frames in 255; as 7 fps JPEG frames, a pair walking side by side read 2.07 m
    from 6 of 27)."""
    return used >= min_used and (used >= MOSTLY_HIDDEN_MIN_USED * min_used or used >= MIN_USED_SHARE * seen)


END_USED = 10  # used frames at each end of a track whose median is its height there (joining fragments)


def fragment_heights(people: dict[int, PersonRecord], min_used: int = 5) -> dict[int, float]:
    """Each track's median height, where it has ``min_used`` used frames (for joining fragments)."""
    return {pid: float(np.median(rec.heights)) for pid, rec in people.items() if len(rec.heights) >= min_used}


def fragment_end_heights(people: dict[int, PersonRecord], min_used: int = 5,
                         end_used: int = END_USED) -> dict[int, tuple[float, float]]:
    """Each track's height at its start and at its end: medians of its first and last ``end_used``
    used frames, where it has ``min_used`` used frames. Fragments of one person are compared where
    one ended and the other started, nearly the same place and pose: a given camera that is off
    reads a person some centimetres taller far away than near (vtest.avi with a camera refitted at
    focal 760 px: one man 1.69 m over frames 400-515, 1.57 m standing near from 516), which their
    whole-track medians would hold against a join."""
    out = {}
    for pid, rec in people.items():
        h = np.asarray(rec.heights, float)
        if len(h) >= min_used:
            out[pid] = (float(np.median(h[:end_used])), float(np.median(h[-end_used:])))
    return out


def measured_against_a_guess(people: dict[int, PersonRecord]) -> set[int]:
    """The tracks whose every used frame was located against a painted-in guess (see
    :func:`seen_empty_only`): their heights keep no one away who sets off from where they stood."""
    return {pid for pid, rec in people.items() if len(rec.frames) and rec.against_a_guess.all()}


def join_fragments(people: dict[int, PersonRecord], joined: dict[int, int]) -> tuple[dict, dict]:
    """Records with later fragments folded into the first (``joined``: later id -> first id, see
    :meth:`Tracker.fragments`); also returns each person's track ids. ``people`` is left as it
    was (a person's record that absorbs fragments is a copy)."""
    merged = {pid: rec for pid, rec in people.items() if pid not in joined}
    tracks = {pid: [pid] for pid in merged}
    for later, first in sorted(joined.items()):
        if later in people and first in merged:
            if set(people[later].frames) & set(merged[first].frames):
                merged[later], tracks[later] = people[later], [later]  # both measured at once: two people
                continue
            if merged[first] is people.get(first):
                merged[first] = copy.deepcopy(merged[first])
            merged[first].absorb(people[later])
            tracks[first].append(later)
    return merged, tracks


# The person's pixels span, head top to sole, about the detector's box (CCTV stand-in, vtest.avi:
# a person's median over their used frames 0.83-1.21). Far less or more is someone else's pixels
# or part of the person's: a man standing from frame 0 whose dark hair and beige trousers matched
# the pavers was measured from his shirt (0.60, 1.05 m), a walker merged with two passing (1.35,
# 2.16 m). Their height is not told.
BOX_RATIO_RANGE = (0.72, 1.3)
MIN_BOX_RATIOS = 5  # used frames with a detector box needed to judge


SWAP_STEP_M = 0.20  # a record's used frames before and after a stretch unmeasured reading this far apart (medians) ...
SWAP_MIN_USED = 3  # ... with this many used frames on each side at least, are two people's


def split_at_height_steps(records: dict[int, PersonRecord], tracks: dict[int, list[int]], min_gap: int,
                          spans: dict[int, tuple[int, int]], next_id: int, step_m: float = SWAP_STEP_M,
                          end_used: int = END_USED, min_used: int = SWAP_MIN_USED) -> tuple[dict, dict]:
    """Records (and their track ids) with each one whose person changed while unmeasured split in
    two: where ``min_gap`` frames or more pass between two used frames and the medians of the
    ``end_used`` used frames before and after read over ``step_m`` apart (``min_used`` used frames
    on each side at least), the rows from the first frame after the last used one are a new
    record's, id ``next_id`` on. (vtest.avi, JPEG frames at 7 fps: a track held the bald man,
    2.02 m on our camera, then went on, in the crowd where nobody was measured for 18 s, with
    the blonde woman beside him and later her partner, 1.77 m; her labelled frames went to that
    id, which reported his height: Spearman 0.77.) Where in the stretch the person changed is not
    known: its start is taken, as a track that loses its person in a crowd takes up another
    there. 0.20 m is well over what one person's frames spread; at 0.12-0.16 m couples walking
    side by side, whose frames read 0.13-0.15 m apart across a stretch, were split and lost.
    ``spans``: each track id's first and last frame, to share a record's track ids between its
    parts. Records split are copies."""
    out, out_tracks = {}, {}
    for pid, rec in records.items():
        parts = [(pid, rec)]
        while True:
            part_id, part = parts[-1]
            frames = np.asarray(part.frames)
            order = np.argsort(frames, kind="stable")
            frames, heights = frames[order], np.asarray(part.heights, float)[order]
            cut = None
            for k in np.flatnonzero(np.diff(frames) >= max(int(min_gap), 1)):
                before, after = heights[max(0, k + 1 - end_used):k + 1], heights[k + 1:k + 1 + end_used]
                if min(len(before), len(after)) >= min_used \
                        and abs(float(np.median(before)) - float(np.median(after))) > step_m:
                    cut = int(frames[k]) + 1
                    break
            if cut is None:
                break
            part = copy.deepcopy(part) if part is rec else part
            later = part.split_off(cut)
            parts[-1] = (part_id, part)
            parts.append((next_id, later))
            next_id += 1
        ids = tracks.get(pid, [pid])
        for n, (part_id, part) in enumerate(parts):
            out[part_id] = part
            lo = part.first_frame if n else -1
            hi = parts[n + 1][1].first_frame if n + 1 < len(parts) else None
            out_tracks[part_id] = [t for t in ids if (hi is None or spans.get(t, (0, 0))[0] < hi)
                                   and spans.get(t, (0, 1 << 30))[1] >= lo] or list(ids)
    return out, out_tracks


def box_ratio(rec: PersonRecord) -> float:
    """The median over a person's used frames of their pixels' head-to-sole length over the
    detector box's height (1.0 when fewer than MIN_BOX_RATIOS frames had a detector box)."""
    r = np.asarray(rec.box_ratios, float)
    r = r[np.isfinite(r)]
    return float(np.median(r)) if len(r) >= MIN_BOX_RATIOS else 1.0


TOP_CUT_SHARE = 0.25  # a walker cut by the frame's top in this share of their frames between used ones ...


def peaks_cut_by_top(rec: PersonRecord, share: float = TOP_CUT_SHARE) -> bool:
    """Was a walker's tallest phase cut off? Their head left the frame's top at mid-stance and came
    back at double support: the frames cut by the top edge lie among the used ones, ``share`` or
    more of both together (fresh seed 31: a 1.768 m walker used only at 1.728-1.742 m read -3.5 cm)."""
    if not len(rec.frames) or not len(rec.top_cut) or float(np.median(rec.speeds)) < WALKING_MPS:
        return False
    lo, hi = min(rec.frames), max(rec.frames)
    among = sum(lo < f < hi for f in rec.top_cut)
    return among >= share * (among + len(rec.frames))


def summarise_people(people: dict[int, PersonRecord], tracks: dict[int, list[int]], fps: float, min_seen: int,
                     min_score: float = 0.3, min_used: int = 5) -> list[dict]:
    """One entry per real person (tracks seen at least ``min_seen`` frames), by first appearance;
    a person's id is their first track's id (the CSV's ids are track ids: see ``track_ids``)."""
    out = []
    for pid, rec in sorted(people.items(), key=lambda kv: kv[1].first_frame):
        if is_phantom(rec, min_seen, min_score):
            continue
        rec = height_basis(rec, min_used)
        entry = {"id": pid, "track_ids": tracks.get(pid, [pid]), "first_frame": rec.first_frame,
                 "last_frame": rec.last_frame, "frames": len(rec.frames), "frames_seen": rec.seen,
                 "frames_not_used": dict(rec.not_used)}
        if measurable(len(rec.frames), rec.seen, min_used):
            speed = float(np.median(rec.speeds))
            common = dict(m_per_px=float(np.median(rec.m_per_px)),
                          calibration_sigma_m=float(np.median(rec.calibration_sigma)))
            s = summarise_height(rec.frames, rec.heights, fps, **common,
                                 step_frames_hint=step_frames(speed, float(np.median(rec.heights)), fps))
            if s.mode == "walking":  # again, with the stride's pull on the sole taken out
                heights = stride_free_heights(rec.frames, rec.heights, rec.ground_m, rec.dh_per_m, s.step_frames,
                                              along=rec.along)
                s = summarise_height(rec.frames, heights, fps, **common, step_frames_hint=s.step_frames)
            if peaks_cut_by_top(rec):
                s = with_censored_peaks(s)
            elif s.mode != "walking" and speed >= WALKER_MPS:  # walked, but no step rhythm to fit
                s = with_unresolved_gait(s)
            ratio = box_ratio(rec)
            if not BOX_RATIO_RANGE[0] <= ratio <= BOX_RATIO_RANGE[1]:  # not the person's pixels: no height
                entry.update(height_m=None, interval_m=None, sigma_m=None, mode=None, box_ratio=ratio)
            elif not s.sigma_m <= MAX_SIGMA_M:  # frames that disagree by decimetres: some were two people merged
                entry.update(height_m=None, interval_m=None, sigma_m=None, mode=None, inconsistent_m=s.sigma_m)
            elif s.height_m > MAX_STANDING_M or (s.height_m > MOSTLY_HIDDEN_MAX_M
                                                 and len(rec.frames) < MIN_USED_SHARE * rec.seen):
                # taller than people are, or than people mostly hidden are: two people's pixels merged
                entry.update(height_m=None, interval_m=None, sigma_m=None, mode=None, implausible_m=s.height_m)
            else:
                entry.update(height_m=s.height_m, interval_m=list(s.interval_m), sigma_m=s.sigma_m, mode=s.mode,
                             step_frames=s.step_frames, gait_dip_m=s.gait_dip_m, components_m=s.components_m)
        else:
            entry.update(height_m=None, interval_m=None, sigma_m=None, mode=None)
        out.append(entry)
    return out


# Two people one a step behind the other, seen as one silhouette (the head of the one behind, the
# soles of the one in front), read decimetres taller than either; while they enter together the
# online check (PersonRecord.check) has no good frames yet to hold them against. Fresh rendered
# seed 43: a 1.661 m walker's first 6 used frames read 1.98-2.17 m, his 21 others 1.62-1.68 m,
# and his standing height came out 1.825 m. Decimetres above the rest alone do not tell a merge:
# a person read short in most frames (head or legs lost to the background) reads right in the
# few others, as much above (CCTV stand-in: 1.72-1.80 m frames of a 1.817 m man over 1.52 m
# ones). So a run of frames (one after another among the used ones) over MERGED_ABOVE_M above the
# person's median is dropped where some of it reads taller than people are (MAX_STANDING_M), or
# where the person's pixels reach far beyond the detector's box on them: their head-to-sole length
# over the box's height (box_ratio) is, over the run, MERGED_BOX_RATIO times the person's (median).
# Fresh seed 47: a 1.598 m walker, her silhouette joined with the legs of one cut by the frame's
# bottom in front of her, read 1.79-1.85 m in 6 of her 43 used frames (ratio 1.27-1.37 there,
# 0.95-1.05 elsewhere), and 1.676 m in all. The stand-in's man read right in his few tall frames,
# where his pixels matched the box.
MERGED_ABOVE_M = 0.15
MERGED_MAX_SHARE = 0.4
MERGED_BOX_RATIO = 1.2


def without_merged_frames(record: PersonRecord, min_used: int, above_m: float = MERGED_ABOVE_M,
                          max_share: float = MERGED_MAX_SHARE, mark_rows: bool = True) -> PersonRecord:
    """The record without runs of used frames that read over ``above_m`` above the person's median
    height, some of them over MAX_STANDING_M or with a box_ratio MERGED_BOX_RATIO times the
    person's (median over the run and the person), where those are at most ``max_share`` of the used
    frames (two people merged, see above); their rows are marked not used ("implausible") with
    ``mark_rows`` (a running summary needs no rows). The frames judged are those the height will
    come from (:func:`height_basis`): a person standing from the start, read short against the
    painted-in background, is right only where they walk."""
    basis = height_basis(record, min_used)
    order = np.argsort(np.asarray(basis.frames), kind="stable")
    heights = np.asarray(basis.heights, float)[order]
    if not len(heights):
        return record
    high = heights > float(np.median(heights)) + above_m
    ratios = np.asarray(basis.box_ratios, float)[order]
    typical = box_ratio(basis)
    merged = np.zeros(len(heights), bool)
    edges = np.flatnonzero(np.diff(np.r_[0, high.astype(int), 0]))
    for a, b in zip(edges[::2], edges[1::2]):  # runs of high frames, one after another
        boxed = ratios[a:b][np.isfinite(ratios[a:b])]
        if heights[a:b].max() > MAX_STANDING_M or (len(boxed) and np.median(boxed) > MERGED_BOX_RATIO * typical):
            merged[a:b] = True
    if not merged.any() or merged.sum() > max_share * len(heights):
        return record
    drop = {basis.frames[k] for k in order[merged]}
    return _with_used_frames(record, np.array([k for k, f in enumerate(record.frames) if f not in drop], int),
                             "implausible", mark_rows)


def _with_used_frames(record: PersonRecord, keep: np.ndarray, reason: str | None = None,
                      mark_rows: bool = True) -> PersonRecord:
    """A copy of ``record`` with only its used frames at positions ``keep``; with a ``reason`` the
    others are counted in ``not_used`` for it, and their rows marked so (with ``mark_rows``)."""
    out = replace(record)
    dropped = sorted(set(record.frames) - {record.frames[k] for k in keep})
    for name in PER_USED_FRAME:
        values = getattr(record, name)
        setattr(out, name, array(values.typecode, (values[k] for k in keep)))
    if reason and dropped:
        out.not_used = dict(record.not_used)
        out.not_used[reason] = out.not_used.get(reason, 0) + len(dropped)
        if mark_rows:
            out.rows = record.rows.with_not_used(dropped, reason)
    return out


def height_basis(record: PersonRecord, min_used: int) -> PersonRecord:
    """The record with only the used frames a height comes from: :func:`seen_empty_only`, then
    :func:`without_unboxed_guesses`."""
    return without_unboxed_guesses(seen_empty_only(record, min_used))


def seen_empty_only(record: PersonRecord, min_used: int) -> PersonRecord:
    """The record with only its used frames located against background that was seen empty,
    where it also has frames located against a guess and enough of the former to measure by
    (:func:`measurable`): a person who stood still from the start and then walked off is measured
    as they walked (their place was painted in with their legs left in it: a 1.82 m man read
    1.39 m over his 250 standing frames)."""
    guessed = record.against_a_guess
    if not guessed.any() or not measurable(int((~guessed).sum()), record.seen, min_used):
        return record
    return _with_used_frames(record, np.flatnonzero(~guessed))


UNBOXED_APART_M = 0.08  # frames without a detector box reading this far from the boxed ones ...
MIN_BOXED = 3  # ... of which there are at least so many


def without_unboxed_guesses(record: PersonRecord, apart_m: float = UNBOXED_APART_M,
                            min_boxed: int = MIN_BOXED) -> PersonRecord:
    """The record without its used frames located against a guess (background never seen empty)
    on which no detector box was on the person, where those read over ``apart_m`` (median) from
    the frames against a guess the detector boxed (``min_boxed`` at least): there neither the
    scene behind nor the detector says where the person ends, and the detector's boxes disagree.
    CCTV stand-in: a 1.817 m man standing from the first frame, whose beige trousers GrabCut left
    to the beige pavers, read 1.29 m in 146 such frames (his track there never had a detector
    box) and 1.73 m in the 5 the detector boxed: now too few frames for a height. Fresh rendered
    seed 47: a 1.838 m man standing at the frame's edge, boxed in 3 of his 63 frames, reads
    1.842 m in the others and 1.840 m in those: all kept."""
    guessed = record.against_a_guess
    if not guessed.any():
        return record
    boxed = np.isfinite(np.asarray(record.box_ratios, float))
    weak, vouched = guessed & ~boxed, guessed & boxed
    if not weak.any() or vouched.sum() < min_boxed:
        return record
    heights = np.asarray(record.heights, float)
    if abs(float(np.median(heights[weak])) - float(np.median(heights[vouched]))) <= apart_m:
        return record
    return _with_used_frames(record, np.flatnonzero(~weak))
