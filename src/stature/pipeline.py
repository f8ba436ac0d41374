"""The measurement pipeline, frame by frame:

1. background: the empty scene bootstrapped from a masked temporal median of early frames
   (``bootstrap``: people in view from the first frame leave no ghost) -> ``motion`` model;
2. per frame: normalise the light, foreground mask (``motion``), person boxes (``detector``,
   every ``detector_every`` frames; the tracks' predictions in between);
3. per person box (``frame_stages``): head top and sole from the person's own pixels
   (``silhouette``), checks (cut by the edge, occluded, upright), height by the method
   (``heights``); a box over people walking side by side, split into one candidate per head
   (``crowding``);
4. identities (``tracker``), rows to the CSV and memory (``result.Recorder``), protected learning
   of the background;
5. at the end: who is a person (phantoms, fragments, joins: ``people``), one standing height and
   95 % interval per person (``stats``), RESULT.json (``result``).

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
from collections import defaultdict
from contextlib import contextmanager
from dataclasses import dataclass, replace

import numpy as np

from . import frame_rate
from .bootstrap import bootstrap_samples, detected_boxes, still_boxes_everywhere
from .calibration import Calibration
from .candidates import detector_tiles, start_detecting
from .crowding import walking_together
from .errors import UserError
from .frame_stages import frame_candidates, measure_silhouettes, track_and_record
from .heights import WALKING_MPS, HeightMeter
from .motion import background_and_unseen, enlarge_boxes, make_motion, noise_variance, same_light
from .people import (came_out_from_behind, fragment_end_heights, fragment_heights, is_fragment, is_still_phantom,
                     join_fragments, measured_against_a_guess, summarise_people, untangle_pairs,
                     split_at_height_steps, without_merged_frames, without_the_one_behind)
from .result import Recorder, build_result
from .tracker import Tracker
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
    join_return_gap_s: float = 3.0  # ... this soon where lost at the image's side and found again where they were (not walked out)
    join_walk_mps: float = 1.0  # ... this far per second of the gap off (a group, an occluder), if as tall
    swap_gap_s: float = 3.0  # a person unmeasured this long whose heights before and after differ: two people (people.split_at_height_steps)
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
                    boxes.append(detected_boxes(found.pop(0)))
            boxes += [detected_boxes(f) for f in found]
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
                                        end_heights=fragment_end_heights(self.recorder.people),
                                        blind_gap=round(opts.join_blind_gap_s * span),
                                        dark_gap=round(opts.join_dark_gap_s * span),
                                        return_gap=round(opts.join_return_gap_s * span), frame_size=self.size,
                                        guessed=measured_against_a_guess(self.recorder.people))
        joined = {later: first for later, first in joined.items()
                  if not is_still_phantom(self.recorder.people.get(later), opts.confirm_score)}
        records, tracks = join_fragments(self.recorder.people, joined)
        records = {pid: without_merged_frames(rec, opts.min_used) for pid, rec in records.items()}
        if opts.swap_gap_s > 0:
            records, tracks = split_at_height_steps(
                records, tracks, round(opts.swap_gap_s * span),
                {tid: (rec.first_frame, rec.last_frame) for tid, rec in self.recorder.people.items()},
                next_id=max([*self.recorder.people, *(t.id for t in self.tracker.ended), 0]) + 1)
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
        without the frames before that which held the one behind (:func:`people.without_the_one_behind`;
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
            candidates = frame_candidates(found, normal, mask, background, index, self.tracker, self.meter)
        with timer("silhouette"):
            candidates = measure_silhouettes(normal, mask, background, candidates, self.meter, opts,
                                              self.motion.coarse_mask, self.unseen,
                                              walking_together(self.tracker, self.two_headed, index))
        with timer("tracker"):
            rows = track_and_record(normal, index, candidates, self.meter, self.tracker, self.recorder, self.fps, mask,
                                     self.unseen, self.two_headed, background)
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
