"""The measurement pipeline, frame by frame:

1. background: the empty scene bootstrapped from a masked temporal median of early frames
   (people in view from the first frame leave no ghost) -> ``motion`` model;
2. per frame: normalise the light, foreground mask (``motion``), person boxes (``detector``,
   every ``detector_every`` frames; the tracks' predictions in between);
3. per person box: head top and sole from the person's own pixels (``silhouette``), checks
   (cut by the edge, occluded, upright), height by the method (``heights``); a box over people
   walking side by side, split into one candidate per head (``crowding``);
4. identities (``tracker``), rows to the CSV and memory (``result.Recorder``), protected learning
   of the background;
5. at the end: one standing height and 95 % interval per person (``stats``), RESULT.json.

One pipeline for files and live sources: :class:`HeightMeasurer` (``measure_video`` and
``live`` both drive it). Speed without changing what is computed: frames are decoded on their own
thread, the detector runs one frame ahead on OpenVINO's thread and the background model on a
worker thread, each in the same order as one by one; only ``detector_every`` (auto: every 2nd
frame for wide frames, which the detector sees in three tiles) and ``detector_precision`` change
results, and ``paper_like`` turns both back.
"""

from __future__ import annotations

import sys
import time
from collections import defaultdict, deque
from contextlib import contextmanager
from dataclasses import dataclass, replace

import numpy as np

from . import frame_rate
from .appearance import describe
from .calibration import Calibration
from .candidates import Candidate, detector_tiles, motion_blobs, start_detecting
from .crowding import (PAIR_MEMORY, clear_in_front, one_per_silhouette, split_pairs, walking_together,
                       without_boxes_over_pairs)
from .errors import UserError
from .heights import PLAUSIBLE_M, WALKING_MPS, HeightMeter
from .motion import background_and_unseen, enlarge_boxes, is_ghost, make_motion, noise_variance, same_light
from .result import (FrameRow, Recorder, build_result, came_out_from_behind, fragment_heights, is_fragment,
                     is_still_phantom, join_fragments, measured_against_a_guess, summarise_people, untangle_pairs,
                     without_merged_frames, without_the_one_behind)
from .silhouette import EDGE_MARGIN_PX, locate_person, seen_apart  # (cut at the top: a box within the edge margin of the top row)
from .tracker import Tracker, box_iou, overlap_ratio, torso_colours
from .video import VideoSource


@dataclass(frozen=True)
class MeasureOptions:
    motion: str = "mog2"
    method: str | None = None  # None: the calibration's default (metric when it has a camera)
    rule: str | None = None  # None: the calibration's chosen rule
    # the detector on every frame (1), or every n-th with the tracks' predictions in between;
    # 0: 1 for frames it sees whole, 2 for wide frames it sees in tiles (three for 16:9)
    detector_every: int = 0
    detector_precision: str = "f32"  # "bf16": a third faster where the CPU has it (else f32); boxes move < 1 px
    min_score: float = 0.2  # detector: low scores kept, gated by foreground
    confident_score: float = 0.5
    confirm_score: float = 0.3  # a person must reach this detector score at least once
    min_foreground: float = 0.35  # share of the box core that must be person pixels (low scores)
    min_foreground_confident: float = 0.15
    bootstrap_samples: int = 15
    bootstrap_seconds: float = 8.0
    learn_every: int = 5
    # background subtraction on frames shrunk to this share of their size (0: auto, half size for
    # frames wider than MOTION_FULL_WIDTH; 1: full size); the background stays full size
    motion_scale: float = 0.0
    min_hits: int = 3
    max_gap_s: float = 1.0  # a track coasts this long through missed frames ...
    # ... and over at least so many: the detector misses a person a few frames in a row whatever
    # the frame rate (vtest.avi at 7 fps, 7 frames: 14 of 19 people one id, 33 reported; 10: 17, 26)
    min_gap_frames: int = 10
    min_seen_s: float = 1.0  # a track seen for less time is no person (flicker, a part of someone)
    # ... nor one seen for less than this that appears or vanishes in the middle of the view
    # (people come in and go out at the image's sides): a piece of someone tracked under another id
    # (vtest.avi: 3 s 29 people reported, 3.5 s 27, 4 s 24 but a rendered walker crossing a 7 s
    # video was lost, picked up mid-view after a crossing)
    fragment_s: float = 3.5
    # someone never measurable is listed (as `unmeasured`) when seen this long: less is as likely
    # a piece of a person tracked under another id (vtest.avi at 7 fps: 3-4 s unmeasured pieces)
    min_seen_unmeasured_s: float = 5.0
    # a person usable in fewer frames than this gets no height: a few frames of someone mostly
    # hidden or in a crowd are as likely a piece of a neighbour (vtest.avi at 10 fps: the people
    # of 5 frames or fewer were pieces of others, one read 2.07 m; 1 s, i.e. 25 frames at 25 fps,
    # lost a rendered person measured within 1.5 cm from 8)
    min_used: int = 6
    join_gap_s: float = 12.0  # a track starting this soon where an ended one was (heading) may continue it ...
    join_dark_gap_s: float = 8.0  # ... this soon where both wear dark or grey tops (looks tell little) ...
    join_blind_gap_s: float = 3.0  # ... this soon where either was never seen apart from others
    join_walk_mps: float = 1.0  # ... this far per second of the gap off (a group, an occluder), if as tall
    # Below this frame rate the spans above that tell people from pieces (min_seen_s, fragment_s,
    # min_seen_unmeasured_s, the join gaps and walk, the pairs' time together) and the background's
    # bootstrap are counted in frames, as at this rate: the tracker's id switches and coasting last
    # about as many frames whatever the rate (it coasts over min_gap_frames at least). vtest.avi's
    # frames read at their real 7 fps instead of the container's 10: 13 of 19 people one id and 32
    # reported; with the floor 19 and 26, as at 10 fps.
    min_span_fps: float = 10.0


def paper_like(options: MeasureOptions) -> MeasureOptions:
    """``options`` with people found the paper's way, for comparison: the detector on every whole
    frame at full precision, the background subtracted at full size (the rest of the pipeline
    unchanged)."""
    return replace(options, detector_every=1, detector_precision="f32", motion_scale=1.0)


def measure_video(video_path: str, calibration: Calibration, options: MeasureOptions | None = None,
                  csv_path: str | None = None, annotated_path: str | None = None, quiet: bool = True,
                  progress=None, fps: float | None = None) -> dict:
    """Measure every person in the video (a file, or a folder of its frames as images); returns
    RESULT.json's content (see result.py). ``fps``: the frame rate, where the container's is wrong
    or missing (a folder of images: 25 unless given). A rate not given is checked against how fast
    the people walk (``frame_rate``): far off, the video is measured again at the walkers' rate
    (``fps_source`` "walkers" in the result)."""
    opts = options or MeasureOptions()
    source = VideoSource(video_path, fps=fps)
    how = rate_source(source, fps)
    if how == "assumed" and not quiet:
        print(f"stature: {video_path} is a folder of images: assuming {source.info.fps:g} frames per second "
              "(give the real rate with --fps)", file=sys.stderr)
    measurer = _measure_source(source, calibration, opts, csv_path, annotated_path, quiet, progress)
    estimate = measurer.frame_rate_from_walkers()
    rate = frame_rate.to_measure_at(measurer.fps, how, estimate)
    if rate is not None:
        if not quiet:
            print(f"stature: at {source.info.fps:g} frames per second the people walk {estimate.median_speed_mps:.2f} m/s: "
                  f"measuring again at {rate:g}, where they walk {frame_rate.TYPICAL_WALK_MPS:g} m/s "
                  "(give the real rate with --fps)", file=sys.stderr)
        measurer = _measure_source(VideoSource(video_path, fps=rate), calibration, opts, csv_path, annotated_path,
                                   quiet, progress)
        how = "walkers"
    result = measurer.result(str(video_path))
    result["fps_source"] = how
    result["fps_read"] = source.info.fps
    result["fps_from_walkers"] = None if estimate is None else round(estimate.fps, 2)
    return result


def rate_source(source: VideoSource, fps: float | None) -> str:
    """Where the frame rate of ``source`` opened with ``fps`` comes from, as ``frame_rate.to_measure_at``
    takes it: "given", "assumed" (a folder of images) or "container"."""
    return "given" if fps is not None else "assumed" if source.fps_assumed else "container"


def _measure_source(source: VideoSource, calibration: Calibration, opts: MeasureOptions, csv_path: str | None,
                    annotated_path: str | None, quiet: bool, progress) -> "HeightMeasurer":
    """One pass over the video: the measurer with every frame pushed through it, outputs closed."""
    measurer = HeightMeasurer(calibration, source.info.size, source.info.fps, opts, csv_path=csv_path)
    annotator = _annotator(annotated_path, source.info.size, source.info.fps)
    ok = False
    try:
        measurer.start(bootstrap_samples(source, opts))
        done = measurer.push_all(source.frames(quiet=quiet, desc="measure", progress=progress, threaded=True))
        for _, frame, rows in done:
            if annotator:
                annotator.write(frame, rows)
        ok = True
    finally:
        measurer.close(ok)
        if annotator:
            annotator.close(ok)
    return measurer


class HeightMeasurer:
    """The pipeline over a stream of frames, from a file or a live source (one pipeline for both).

    ``start(samples)`` learns the empty scene from frames sampled over the first seconds (see
    :func:`bootstrap_samples`); ``update(index, frame)`` measures one frame and returns its rows
    ``[(person id, FrameRow)]`` (id -1 while a track is not yet confirmed); ``close(ok)`` ends the
    CSV; ``result(name)`` is RESULT.json's content. ``push(index, frame)`` is ``update`` one frame
    ahead: it starts detecting people in this frame (on the detector's own thread) and its
    background subtraction (on a worker thread, unless the frame before teaches the background
    model, which must come first), measures the frame before (its background learning goes to
    the worker too), and returns ``[(index, frame, rows)]`` of the frames done; ``flush()``
    finishes the last one. Both give the same rows: the background model sees the same calls in
    the same order. Use one of the two ways for a whole run."""

    def __init__(self, calibration: Calibration, size, fps: float, options: MeasureOptions | None = None,
                 csv_path: str | None = None, detector=None):
        self.opts = opts = options or MeasureOptions()
        if tuple(size) != tuple(calibration.image_size):
            (w, h), (cw, ch) = size, calibration.image_size
            raise UserError(f"the video is {w}x{h} but the calibration is for {cw}x{ch}: calibrate with this camera setting")
        self.size, self.fps = tuple(size), float(fps)
        self.meter = HeightMeter(calibration, opts.method, opts.rule)
        if detector is None:
            from .detector import SSDLitePersonDetector

            detector = SSDLitePersonDetector(min_score=opts.min_score, precision=opts.detector_precision)
        self.detector = detector
        self.motion = make_motion(opts.motion, scale=motion_scale(self.size, opts))
        self.tracker = Tracker(min_hits=opts.min_hits, max_gap=max(opts.min_gap_frames, round(opts.max_gap_s * fps)))
        self.recorder = Recorder(csv_path)
        self.timer = StageTimer()
        self.n_frames = 0
        self._given = 0  # frames given to update / push
        self.detector_every = opts.detector_every or (2 if detector_tiles(self.size) > 1 else 1)
        self._ahead: tuple | None = None  # (index, frame, detection, motion) in flight, of push()
        self._worker = None  # the thread pool that push() runs background subtraction on
        self._learning = None  # the background model learning from a frame, in the worker
        self.unseen = None  # pixels the background never saw empty (bool), from start()
        self.two_headed: dict = {}  # track key -> its last candidates: two-headed (people side by side) or not

    def start(self, samples) -> None:
        """Seed the background model from sample frames of the first seconds (an iterable; people's
        boxes left out); without samples the first frame becomes the background (the paper's way).
        People are detected in each sample while the next one is read."""
        if not self.motion.has_mask:
            return
        with self.timer("bootstrap"):
            frames, found, boxes = [], [], []
            for frame in samples:  # people found as in the measuring (tiles for wide frames)
                frames.append(frame)
                found.append(start_detecting(self.detector, frame))
                if len(found) > 1:  # at most two in flight
                    boxes.append(_boxes_of(found.pop(0)))
            boxes += [_boxes_of(f) for f in found]
            if not frames:
                return
            frames = same_light(frames)  # a light that fades over the samples is no noise
            background, self.unseen = background_and_unseen(frames, still_boxes_everywhere(frames, boxes))
            self.motion.seed(background, noise_variance(frames, background, boxes))

    def update(self, index: int, frame: np.ndarray) -> list:
        return self._measure(index, frame, self._detect(index, frame), self._motion(frame))

    def push(self, index: int, frame: np.ndarray) -> list[tuple[int, np.ndarray, list]]:
        detection = self._detect(index, frame)  # runs while the frame before is measured
        before = self._ahead
        motion = None
        if before is not None and not self._learns(before[0]):
            motion = self._in_worker(self._motion, frame)  # ... and so does this
        done = self.flush()
        if motion is None:  # after the background model has learnt from the frame before
            motion = self._in_worker(self._motion, frame)
        self._ahead = (index, frame, detection, motion)
        return done

    def flush(self) -> list[tuple[int, np.ndarray, list]]:
        if self._ahead is None:
            return []
        index, frame, detection, motion = self._ahead
        self._ahead = None
        if self._learning is not None:  # done by now (this frame's subtraction came after it)
            self._learning.result()
            self._learning = None
        return [(index, frame, self._measure(index, frame, detection, motion.result(), in_worker=True))]

    def push_all(self, frames):
        """``push`` every ``(index, frame)`` of an iterable, then ``flush``: yields what is done."""
        for index, frame in frames:
            yield from self.push(index, frame)
        yield from self.flush()

    def close(self, ok: bool = True) -> None:
        self.recorder.close(ok)
        if self._worker is not None:
            self._worker.shutdown(wait=True)
            self._worker = None

    @property
    def span_fps(self) -> float:
        """The frame rate at which spans of time are counted in frames (MeasureOptions.min_span_fps)."""
        return max(self.fps, self.opts.min_span_fps)

    def result(self, video: str) -> dict:
        opts, fps, span = self.opts, self.fps, self.span_fps
        self.tracker.finish()
        max_step = opts.join_walk_mps / span if self.meter.camera is not None else None  # ground metres
        joined = self.tracker.fragments(max_gap=round(opts.join_gap_s * span), max_step=max_step,
                                        heights=fragment_heights(self.recorder.people),
                                        blind_gap=round(opts.join_blind_gap_s * span),
                                        dark_gap=round(opts.join_dark_gap_s * span), frame_size=self.size,
                                        guessed=measured_against_a_guess(self.recorder.people))
        joined = {later: first for later, first in joined.items()
                  if not is_still_phantom(self.recorder.people.get(later), opts.confirm_score)}
        records, tracks = join_fragments(self.recorder.people, joined)
        records = {pid: without_merged_frames(rec, opts.min_used) for pid, rec in records.items()}
        people = summarise_people(records, tracks, fps, min_seen=self.min_seen, min_score=opts.confirm_score,
                                  min_used=opts.min_used)
        again = still_duplicates(people, records, self.meter, max_gap=round(opts.join_gap_s * span))
        if again:  # the same person standing still, tracked twice: one record, summarised again
            track_ids = {p["id"]: p["track_ids"] for p in people}
            records, merged = join_fragments(records, again)
            records = {pid: without_merged_frames(rec, opts.min_used) for pid, rec in records.items()}
            tracks = {pid: [t for k in ids for t in track_ids.get(k, [k])] for pid, ids in merged.items()}
            people = summarise_people(records, tracks, fps, min_seen=self.min_seen, min_score=opts.confirm_score,
                                      min_used=opts.min_used)
        fragment = round(opts.fragment_s * span)
        kept = [records[p["id"]] for p in people]
        people = [p for p in people if not is_fragment(records[p["id"]], fragment, self.size, self.n_frames - 1, kept,
                                                        opts.min_used)]
        people = self._without_those_behind(people, records, tracks, fragment)
        untangle_pairs(records, [p["id"] for p in people], span)  # people walking side by side keep their sides
        # a track never measurable (always occluded, cut by the edge...) is no height to report:
        # listed apart, so `people` holds only people with a height
        measured = [p for p in people if p["height_m"] is not None]
        unmeasured = [p for p in people if p["height_m"] is None
                      and p["frames_seen"] >= round(opts.min_seen_unmeasured_s * span)]
        return build_result(video, self.n_frames, fps, self.size, self.meter.method,
                            self.meter.rule if self.meter.method == "rule" else None, opts.motion, measured, records,
                            self.timer.per_frame_ms(self.n_frames), unmeasured=unmeasured,
                            max_gap=max(self.tracker.max_gap, round(opts.join_gap_s * span)))

    def _without_those_behind(self, people: list[dict], records: dict, tracks: dict, window: int) -> list[dict]:
        """``people`` (summaries), each one whom someone came out from behind summarised again
        without the frames before that which held the one behind (:func:`result.without_the_one_behind`;
        ``window``: frames in which a track begun may take up someone lost, the fragment time)."""
        kept = {p["id"]: records[p["id"]] for p in people}
        redo = {}
        for p in people:
            out = came_out_from_behind(records[p["id"]], kept, self.size, window)
            if out is not None and out[1] not in redo:
                redo[out[1]] = out[0]
        if not redo:
            return people
        for pid, frame in redo.items():
            records[pid] = without_the_one_behind(records[pid], frame, self.opts.min_used)
        again = summarise_people({pid: records[pid] for pid in redo}, tracks, self.fps, min_seen=self.min_seen,
                                 min_score=self.opts.confirm_score, min_used=self.opts.min_used)
        again = {p["id"]: p for p in again}
        return [again.get(p["id"], p) if p["id"] in redo else p for p in people]

    def frame_rate_from_walkers(self) -> "frame_rate.WalkersRate | None":
        """The frame rate at which the tracks that walk walk typically fast (``frame_rate``);
        None without a camera (speeds need ground metres) or a walking track."""
        if self.meter.camera is None:
            return None
        return frame_rate.from_walkers([rec.speeds for rec in self.recorder.people.values()], self.fps)

    def person_now(self, person_id: int) -> dict | None:
        """A confirmed person's summary so far (as in RESULT.json's people, this track alone);
        None while they may still be a phantom or have too few usable frames."""
        record = self.recorder.people.get(person_id)
        if record is None:
            return None
        record = without_merged_frames(record, self.opts.min_used, mark_rows=False)
        entries = summarise_people({person_id: record}, {person_id: [person_id]}, self.fps, min_seen=self.min_seen,
                                   min_used=self.opts.min_used, min_score=self.opts.confirm_score)
        return entries[0] if entries and entries[0]["height_m"] is not None else None

    @property
    def min_seen(self) -> int:
        """Frames a track must be seen in to be a person."""
        return max(self.opts.min_hits + 1, round(self.opts.min_seen_s * self.span_fps))

    # ------------------------------------------------------------------ one frame
    def _detect(self, index: int, frame: np.ndarray):
        """The detector started on every ``detector_every``-th frame given (None on the others;
        counted, not by index: a live source skips frames)."""
        self._given += 1
        if (self._given - 1) % self.detector_every:
            return None
        with self.timer("detector"):
            return start_detecting(self.detector, frame)

    def _motion(self, frame: np.ndarray) -> tuple:
        """The frame scaled to the background's light, its foreground mask, the background."""
        with self.timer("motion"):
            normal = self.motion.normalise(frame)
            return normal, self.motion.apply(normal), self.motion.background()

    def _learns(self, index: int) -> bool:
        return index % self.opts.learn_every == 0

    def _in_worker(self, fn, *args):
        if self._worker is None:
            from concurrent.futures import ThreadPoolExecutor

            self._worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="stature-motion")
        return self._worker.submit(fn, *args)

    def _measure(self, index: int, frame: np.ndarray, detection, motion_out: tuple, in_worker: bool = False) -> list:
        timer, opts = self.timer, self.opts
        normal, mask, background = motion_out
        with timer("detector"):
            found = detection() if detection is not None else None
            candidates = _candidates(found, normal, mask, background, index, self.tracker, self.meter)
        with timer("silhouette"):
            candidates = _measure_silhouettes(normal, mask, background, candidates, self.meter, opts,
                                              self.motion.coarse_mask, self.unseen,
                                              walking_together(self.tracker, self.two_headed, index))
        with timer("tracker"):
            rows = _track_and_record(normal, index, candidates, self.meter, self.tracker, self.recorder, self.fps, mask,
                                     self.unseen, self.two_headed)
        if self._learns(index):
            protect = enlarge_boxes(np.array([c.box for c in candidates]).reshape(-1, 4), 0.2)
            if in_worker:  # before the next frame's subtraction, which is queued behind it
                self._learning = self._in_worker(self._learn, normal, protect)
            else:
                self._learn(normal, protect)
        self.n_frames += 1
        return rows

    def _learn(self, normal: np.ndarray, protect: np.ndarray) -> None:
        with self.timer("learn"):
            self.motion.learn(normal, protect=protect, rate_scale=self.opts.learn_every)


# ---------------------------------------------------------------------- stages
MOTION_FULL_WIDTH = 960  # wider frames get their background subtraction at half size by default


def motion_scale(size, opts: MeasureOptions) -> float:
    if opts.motion_scale:
        return float(opts.motion_scale)
    return 0.5 if size[0] > MOTION_FULL_WIDTH else 1.0


def bootstrap_samples(source: VideoSource, opts: MeasureOptions):
    """Frames sampled evenly over the first seconds of a video, for the background (yielded as
    they are decoded)."""
    span, every = bootstrap_plan(source.info.fps, source.info.frame_count, opts)
    taken = 0
    for index, frame in source.frames(quiet=True, stride=every):
        if index >= span or taken >= opts.bootstrap_samples:
            break
        taken += 1
        yield frame


def _boxes_of(candidates) -> np.ndarray:
    """xyxy boxes of a detection started by :func:`start_detecting`."""
    return np.array([c.box for c in candidates()], float).reshape(-1, 4)


STILL_PASSERS = 0.2  # the share of the background's samples in which someone may pass in front of a still person
# a sample before the first or after the last that show a still person sees their place empty
# where it changed this many times ``max_change`` (CCTV stand-in, seed 2 square: a still woman in
# view from frame 0, boxed in 9 of 15 samples, changed by 6.2 in the last one; that sample, given
# no box, put her in the background, she was never measured nor tracked until she walked)
EMPTY_CHANGE = 2.0


def still_boxes_everywhere(frames, boxes, max_change: float = 6.0, passers: float = STILL_PASSERS) -> list[np.ndarray]:
    """Each sample's boxes plus those of the other samples whose pixels do not change (a person who
    does not move, missed by the detector in some samples, must still be left out of every
    sample they stand in: else the median keeps them in the background). ``max_change``: mean
    absolute difference (grey levels) of a box's pixels from their median over the samples. In up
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


def bootstrap_plan(fps: float, frame_count: int, opts: MeasureOptions) -> tuple[int, int]:
    """(frames the background's samples come from, one sample every so many frames)."""
    span = max(1, int(opts.bootstrap_seconds * max(fps, opts.min_span_fps)))
    if frame_count:
        span = min(span, frame_count)
    return span, max(1, span // opts.bootstrap_samples)


def _candidates(found, frame, mask, background, index, tracker: Tracker, meter: HeightMeter) -> list[Candidate]:
    """Person boxes: the detector's (``found``) on its frames, the live tracks' predictions on the
    others (``found`` None), and person-like moving blobs that none of those cover and that are
    no ghost (:func:`motion.is_ghost`: left out, they are also left to the background's learning)."""
    if found is None:
        found = [Candidate(box, 1.0, "track") for box in tracker.predicted_boxes(index)]
    blobs = motion_blobs(mask, found, meter.plausible_box)
    return found + [c for c in blobs if not is_ghost(frame, background, mask, c.box)]


def _measure_silhouettes(frame, mask, background, candidates, meter: HeightMeter, opts,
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


def _track_and_record(frame, index, candidates, meter: HeightMeter, tracker: Tracker, recorder: Recorder,
                      fps: float, mask=None, unseen=None, two_headed=None) -> list:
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
    looks = describe(frame, tight, mask, usable=[not c.reason and not c.beside for c in candidates])  # people standing apart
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
    # the person's pixels' head-to-sole length over the detector's box height (result.BOX_RATIO_RANGE)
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


def still_duplicates(people: list[dict], records: dict, meter: HeightMeter, max_gap: int,
                     max_height_difference: float = 0.03) -> dict[int, int]:
    """``{later id: earlier id}`` for two reported people who are one person standing still: both
    slower than walking over their used frames, as tall (within ``max_height_difference``), at one place (the median box bottoms of
    their used frames within a tracking gate) and measured at different times, less than
    ``max_gap`` frames apart. (A still person's track can follow someone who passes in front of
    them for a while, and a new track picks them up meanwhile: the two tracks overlap in time, so
    fragment joining cannot see them as one.)"""
    still = [p for p in people if p["height_m"] is not None and float(np.median(records[p["id"]].speeds)) < WALKING_MPS]
    place = {}
    for p in still:
        bottoms = [((b[0] + b[2]) / 2, b[3]) for _, b, _, used, _ in records[p["id"]].rows if used]
        used = [f for f, _, _, ok, _ in records[p["id"]].rows if ok]
        pos, gate = meter.positions(np.median(np.array(bottoms), axis=0)[None])
        place[p["id"]] = (pos[0], float(gate[0]), min(used), max(used))
    out: dict[int, int] = {}
    for a in still:
        for b in still:
            pa, ga, a0, a1 = place[a["id"]]
            pb, gb, b0, b1 = place[b["id"]]
            if a["id"] == b["id"] or b["id"] in out or a["id"] in out or not (a1 < b0 <= a1 + max_gap):
                continue
            if abs(a["height_m"] - b["height_m"]) <= max_height_difference and np.linalg.norm(pa - pb) <= min(ga, gb):
                out[b["id"]] = a["id"]
    return out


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


# ---------------------------------------------------------------------- timing and video out
class StageTimer:
    def __init__(self):
        self.total = defaultdict(float)

    @contextmanager
    def __call__(self, stage: str):
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.total[stage] += time.perf_counter() - t0

    def per_frame_ms(self, n_frames: int) -> dict:
        out = {k: round(1000 * v / max(1, n_frames), 3) for k, v in self.total.items() if k != "bootstrap"}
        out["total"] = round(sum(out.values()), 3)
        out["bootstrap_total"] = round(1000 * self.total.get("bootstrap", 0.0), 1)
        return out


def _annotator(path, size, fps):
    if not path:
        return None
    from .result import Annotator

    return Annotator(path, size, fps)
