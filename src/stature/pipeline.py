"""The measurement pipeline, frame by frame:

1. background: the empty scene bootstrapped from a masked temporal median of early frames
   (people in view from the first frame leave no ghost) -> ``motion`` model;
2. per frame: normalise the light, foreground mask (``motion``), person boxes (``detector``,
   every ``detector_every`` frames; the tracks' predictions in between);
3. per person box: head top and sole from the person's own pixels (``silhouette``), checks
   (cut by the edge, occluded, upright), height by the method (``heights``);
4. identities (``tracker``), rows to the CSV and memory (``result.Recorder``), protected learning
   of the background;
5. at the end: one standing height and 95 % interval per person (``stats``), RESULT.json.
"""

from __future__ import annotations

import time
from collections import defaultdict
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from .calibration import Calibration
from .candidates import Candidate, detect_people, motion_blobs
from .errors import UserError
from .heights import PLAUSIBLE_M, WALKING_MPS, HeightMeter
from .motion import bootstrap_background, enlarge_boxes, make_motion, noise_variance
from .result import FrameRow, Recorder, build_result, join_fragments, summarise_people
from .silhouette import locate_person
from .tracker import Tracker, overlap_ratio
from .video import VideoSource


@dataclass(frozen=True)
class MeasureOptions:
    motion: str = "mog2"
    method: str | None = None  # None: the calibration's default (metric when it has a camera)
    rule: str | None = None  # None: the calibration's chosen rule
    detector_every: int = 1
    min_score: float = 0.2  # detector: low scores kept, gated by foreground
    confident_score: float = 0.5
    confirm_score: float = 0.3  # a person must reach this detector score at least once
    min_foreground: float = 0.35  # share of the box core that must be person pixels (low scores)
    min_foreground_confident: float = 0.15
    bootstrap_samples: int = 15
    bootstrap_seconds: float = 8.0
    learn_every: int = 5
    min_hits: int = 3
    max_gap_s: float = 1.0
    min_seen_s: float = 0.5  # a track seen for less time is no person
    join_gap_s: float = 2.5  # a track starting this soon where an ended one was heading continues it


def measure_video(video_path: str, calibration: Calibration, options: MeasureOptions | None = None,
                  csv_path: str | None = None, annotated_path: str | None = None, quiet: bool = True,
                  progress=None) -> dict:
    """Measure every person in the video; returns RESULT.json's content (see result.py)."""
    opts = options or MeasureOptions()
    source = VideoSource(video_path)
    if tuple(source.info.size) != tuple(calibration.image_size):
        w, h = source.info.size
        cw, ch = calibration.image_size
        raise UserError(f"the video is {w}x{h} but the calibration is for {cw}x{ch}: calibrate with this camera setting")
    meter = HeightMeter(calibration, opts.method, opts.rule)
    from .detector import SSDLitePersonDetector

    detector = SSDLitePersonDetector(min_score=opts.min_score)
    motion = make_motion(opts.motion)
    fps = source.info.fps
    tracker = Tracker(min_hits=opts.min_hits, max_gap=max(1, round(opts.max_gap_s * fps)))
    recorder = Recorder(csv_path)
    timer = StageTimer()
    annotator = _annotator(annotated_path, source.info.size, fps)
    n_frames, ok = 0, False
    try:
        if motion.has_mask:
            with timer("bootstrap"):
                motion.seed(*_bootstrap(source, detector, opts))
        for index, frame in source.frames(quiet=quiet, desc="measure", progress=progress):
            with timer("motion"):
                normal = motion.normalise(frame)
                mask = motion.apply(normal)
                background = motion.background()
            with timer("detector"):
                candidates = _candidates(frame, mask, index, detector, tracker, meter, opts)
            with timer("silhouette"):
                candidates = _measure_silhouettes(normal, mask, background, candidates, meter, opts)
            with timer("tracker"):
                rows = _track_and_record(index, candidates, meter, tracker, recorder, fps)
            with timer("learn"):
                if index % opts.learn_every == 0:
                    protect = enlarge_boxes(np.array([c.box for c in candidates]).reshape(-1, 4), 0.2)
                    motion.learn(normal, protect=protect, rate_scale=opts.learn_every)
            if annotator:
                annotator.write(frame, rows)
            n_frames += 1
        ok = True
    finally:
        recorder.close(ok)
        if annotator:
            annotator.close(ok)
    tracker.finish()
    records, tracks = join_fragments(recorder.people, tracker.fragments(max_gap=round(opts.join_gap_s * fps)))
    people = summarise_people(records, tracks, fps, min_seen=max(opts.min_hits + 1, round(opts.min_seen_s * fps)),
                              min_score=opts.confirm_score)
    return build_result(str(video_path), n_frames, fps, source.info.size, meter.method,
                        meter.rule if meter.method == "rule" else None, opts.motion, people, records,
                        timer.per_frame_ms(n_frames))


# ---------------------------------------------------------------------- stages
def _bootstrap(source: VideoSource, detector, opts: MeasureOptions) -> tuple[np.ndarray, float]:
    """The empty scene (median of frames sampled over the first seconds, people's boxes left out)
    and how much its pixels vary by themselves."""
    span = max(1, int(opts.bootstrap_seconds * source.info.fps))
    if source.info.frame_count:
        span = min(span, source.info.frame_count)
    every = max(1, span // opts.bootstrap_samples)
    frames, boxes = [], []
    for index, frame in source.frames(quiet=True, stride=every):
        if index >= span or len(frames) >= opts.bootstrap_samples:
            break
        frames.append(frame)
        boxes.append(detector(frame).xyxy)
    background = bootstrap_background(frames, boxes)
    return background, noise_variance(frames, background, boxes)


def _candidates(frame, mask, index, detector, tracker: Tracker, meter: HeightMeter, opts) -> list[Candidate]:
    """Person boxes: the detector's on its frames (the live tracks' predictions in between), and
    person-like moving blobs that none of those cover."""
    if index % opts.detector_every == 0:
        found = detect_people(detector, frame)
    else:
        found = [Candidate(box, 1.0, "track") for box in tracker.predicted_boxes(index)]
    return found + motion_blobs(mask, found, meter.plausible_box)


def _measure_silhouettes(frame, mask, background, candidates, meter: HeightMeter, opts) -> list[Candidate]:
    """Head top and sole of each candidate; drops those without enough person pixels and marks
    the frames that cannot be used."""
    kept = []
    for c in candidates:
        up = meter.up([(c.box[0] + c.box[2]) / 2, c.box[3]])
        s = locate_person(frame, mask, background, c.box, up)
        need = opts.min_foreground_confident if c.score >= opts.confident_score else opts.min_foreground
        if s is None or (mask is not None and s.foreground < need):
            continue
        c.silhouette = s
        c.reason = "cut by edge" if s.touches_edge else ("not upright" if not s.upright else "")
        kept.append(c)
    if len(kept) > 1:  # people whose regions overlap: their pixels may merge, use neither
        regions = enlarge_boxes(np.array([c.silhouette.box for c in kept]), 0.05)
        overlap = overlap_ratio(regions, regions)
        np.fill_diagonal(overlap, 0)
        for c, hit in zip(kept, overlap.max(axis=1) > 0):
            if hit and not c.reason:
                c.reason = "occluded"
    return kept


def _track_and_record(index, candidates, meter: HeightMeter, tracker: Tracker, recorder: Recorder, fps: float) -> list:
    if not candidates:
        tracker.update(index, np.zeros((0, 4)), np.zeros((0, 2)), 1.0)
        recorder.forget(tracker.alive_keys())
        return []
    head = np.array([c.silhouette.head for c in candidates])
    lowest = np.array([c.silhouette.sole for c in candidates])
    boxes = np.array([c.box for c in candidates])
    occluded = np.array([c.reason == "occluded" for c in candidates])
    # people overlapping: their pixels merge, so each is tracked from its own detector box
    feet = np.where(occluded[:, None], np.c_[(boxes[:, 0] + boxes[:, 2]) / 2, boxes[:, 3]], lowest)
    positions, gates = meter.positions(feet)
    gates = np.where(occluded, 1.5 * gates, gates)
    keys = tracker.update(index, boxes, positions, gates, reliable=~occluded)
    sole = meter.sole_under_head(lowest, _headings(tracker, keys, meter, fps), meter.measure(head, lowest)[0])
    heights, in_range, m_per_px = meter.measure(head, sole)
    cal_sigma = meter.calibration_sigma(head, sole, heights)
    rows = []
    for k, c in enumerate(candidates):
        if keys[k] < 0:
            continue
        reason = c.reason
        if not reason and not in_range[k]:
            reason = "out of calibrated range"
        if not reason and not (PLAUSIBLE_M[0] <= heights[k] <= PLAUSIBLE_M[1]):
            reason = "implausible"
        row = FrameRow(index, c.silhouette.box, c.silhouette.head, sole[k], float(heights[k]),
                       not reason, reason, float(m_per_px[k]), float(cal_sigma[k]), c.score if c.source == "detector" else 0.0)
        pid = tracker.public_id(int(keys[k]))
        recorder.add(int(keys[k]), pid, row)
        rows.append((pid, row))
    recorder.forget(tracker.alive_keys())
    return rows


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
