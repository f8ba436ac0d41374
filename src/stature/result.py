"""What a measurement run produces: per-frame rows (streamed to the CSV as they come), per-person
summaries, RESULT.json, the summary table and the annotated video.

RESULT.json (keys other tools rely on; more may be added)::

    {"video", "frames", "fps", "image_size", "method", "rule", "motion",
     "people": [{"id", "height_m", "interval_m": [lo, hi], "sigma_m", "first_frame", "last_frame",
                 "frames" (frames used: where some were located against a guess and enough to
                 measure by against background seen empty, these alone, see seen_empty_only;
                 less those against a guess without a detector box that disagree with the boxed
                 ones, see without_unboxed_guesses),
                 "frames_seen", "frames_not_used": {reason: count},
                 "mode", "step_frames", "gait_dip_m", "components_m"}],
     "per_frame": [{"frame", "id", "box": [x0, y0, x1, y1], "height_m" (null when not used),
                    "used", "reason"}]  (the unmeasured people's rows too: where they were),
     "unmeasured": [tracks of people seen but never measurable: as people, height_m null;
                    "inconsistent_m" where their frames disagreed too much (1-sigma, m);
                    "box_ratio" where their pixels spanned far more or less than the detector's
                    boxes (median head-to-sole length / box height): not their own pixels;
                    "implausible_m" where the height read over MAX_STANDING_M: merged people],
     "frames_not_used": {reason: count}, "timing_ms": {stage: mean ms per frame},
     "fps_source" ("given", "container", "assumed": a folder of images, 25 fps, or "walkers": the
                   rate read was far from the walkers' and the video was measured again at theirs),
     "fps_read" (the rate given, the container's or the one assumed),
     "fps_from_walkers" (the rate at which the walking people walk 1.3 m/s; null without a camera
                         or a walker; see frame_rate.py)}  (these three from measure_video)

Reasons a person's frame is not used: ``cut by edge``, ``out of calibrated range``,
``occluded``, ``not upright``, ``implausible`` (a failed measurement); and in ``per_frame`` only,
``not seen``: a frame of a gap (up to ``max_gap_s``, the tracker's patience, or between two
fragments of one person joined after the video, up to ``join_gap_s``) in which the person was not
found (hidden, missed by the detector), their box interpolated between the frames around it, so
that each person's rows cover their time in view.
"""

from __future__ import annotations

import copy
import csv
import os
from array import array
from dataclasses import dataclass, field

import numpy as np

from .files import temporary_beside

CSV_COLUMNS = ("frame", "id", "x0", "y0", "x1", "y1", "head_x", "head_y", "sole_x", "sole_y", "height_m", "used", "reason")
REASONS = ("cut by edge", "out of calibrated range", "occluded", "not upright", "implausible")


@dataclass
class FrameRow:
    frame: int
    box: np.ndarray
    head: np.ndarray
    sole: np.ndarray
    height_m: float
    used: bool
    reason: str
    m_per_px: float
    calibration_sigma_m: float
    score: float = 0.0  # the detector's confidence (0: found by motion or prediction only)
    speed_mps: float = 0.0  # walking speed on the ground (0 when unknown or standing)
    ground_m: float = float("nan")  # the sole's ground distance from the camera (metric)
    dh_per_m: float = float("nan")  # the height's change per metre of moving the sole away from the camera
    along: float = float("nan")  # |cos| between the walking direction and the line of sight (0: standing)
    box_ratio: float = float("nan")  # head-to-sole length of the person's pixels / the detector box's height
    cut_top: bool = False  # cut by the frame's top edge (the head above it)
    guessed: bool = False  # the head top or the sole located against background never seen empty (a guess)


# PersonRecord's arrays with one value per used frame (kept, dropped and split together)
PER_USED_FRAME = ("frames", "heights", "m_per_px", "calibration_sigma", "speeds", "ground_m", "dh_per_m", "along",
                  "box_ratios", "guessed")
RECENT_FRAMES = 15  # PersonRecord.check's window


@dataclass
class PersonRecord:
    """Everything kept in memory for one track: compact arrays of its used frames and counts."""

    frames: array = field(default_factory=lambda: array("l"))
    heights: array = field(default_factory=lambda: array("d"))
    m_per_px: array = field(default_factory=lambda: array("d"))
    calibration_sigma: array = field(default_factory=lambda: array("d"))
    speeds: array = field(default_factory=lambda: array("d"))
    ground_m: array = field(default_factory=lambda: array("d"))
    dh_per_m: array = field(default_factory=lambda: array("d"))
    along: array = field(default_factory=lambda: array("d"))
    box_ratios: array = field(default_factory=lambda: array("d"))
    top_cut: array = field(default_factory=lambda: array("l"))  # frames cut by the frame's top edge
    guessed: array = field(default_factory=lambda: array("b"))  # per used frame: located against a guess (1)
    seen: int = 0
    max_score: float = 0.0
    first_frame: int = -1
    last_frame: int = -1
    not_used: dict = field(default_factory=dict)
    rows: "RowLog" = field(default_factory=lambda: RowLog())  # compact per-frame rows for RESULT.json
    recent: list = field(default_factory=list)  # heights of the last frames that could be used (see check)

    def check(self, row: FrameRow, tolerance_m: float = 0.08, warm_up: int = 5, window: int = RECENT_FRAMES) -> None:
        """A frame whose height is far from this person's recent heights is a failed measurement
        (e.g. two people's pixels merged into one silhouette): not used. "Recent" are the last
        ``window`` frames that could be used, kept or not: a few bad frames first (a box that cut
        the head off while the person came in) do not lock the person's good frames out."""
        if not row.used:
            return
        self.recent.append(row.height_m)
        del self.recent[:-window]
        if len(self.recent) > warm_up and abs(row.height_m - float(np.median(self.recent))) > tolerance_m:
            row.used, row.reason = False, "implausible"

    @property
    def against_a_guess(self) -> np.ndarray:
        """Per used frame (bool): located against background never seen empty (FrameRow.guessed)."""
        return np.frombuffer(self.guessed, np.int8).astype(bool)

    def add(self, row: FrameRow) -> None:
        if self.first_frame < 0:
            self.first_frame = row.frame
        self.last_frame = row.frame
        self.seen += 1
        self.max_score = max(self.max_score, row.score)
        if row.used:
            self.frames.append(row.frame)
            self.heights.append(row.height_m)
            self.m_per_px.append(row.m_per_px)
            self.calibration_sigma.append(row.calibration_sigma_m)
            self.speeds.append(row.speed_mps)
            self.ground_m.append(row.ground_m)
            self.dh_per_m.append(row.dh_per_m)
            self.along.append(row.along)
            self.box_ratios.append(row.box_ratio)
            self.guessed.append(int(row.guessed))
        else:
            self.not_used[row.reason] = self.not_used.get(row.reason, 0) + 1
            if row.cut_top:
                self.top_cut.append(row.frame)
        self.rows.append(row.frame, row.box, row.height_m if row.used else None, row.used, row.reason)

    def split_off(self, frame: int) -> "PersonRecord":
        """Take this record's rows from ``frame`` on out of it, into a new record returned (a
        track that went on with someone else: those frames are theirs)."""
        later = PersonRecord()
        keep = np.array([f < frame for f in self.frames], bool)
        for name in PER_USED_FRAME:
            values = getattr(self, name)
            setattr(later, name, array(values.typecode, (v for v, k in zip(values, keep) if not k)))
            setattr(self, name, array(values.typecode, (v for v, k in zip(values, keep) if k)))
        later.top_cut = array("l", (f for f in self.top_cut if f >= frame))
        self.top_cut = array("l", (f for f in self.top_cut if f < frame))
        self.rows, later.rows = self.rows.split(frame)
        for rec in (self, later):
            rows = list(rec.rows)
            rec.seen = len(rows)
            rec.first_frame = rows[0][0] if rows else -1
            rec.last_frame = rows[-1][0] if rows else -1
            rec.not_used = {}
            for _, _, _, used, reason in rows:
                if not used:
                    rec.not_used[reason] = rec.not_used.get(reason, 0) + 1
            rec.recent = list(rec.heights)[-RECENT_FRAMES:]
        later.max_score = self.max_score  # (not kept per frame)
        return later

    def absorb(self, other: "PersonRecord") -> None:
        """Add a later fragment of the same person."""
        for name in PER_USED_FRAME:
            getattr(self, name).extend(getattr(other, name))
        self.top_cut += other.top_cut
        self.seen += other.seen
        self.max_score = max(self.max_score, other.max_score)
        self.first_frame = min(self.first_frame, other.first_frame)
        self.last_frame = max(self.last_frame, other.last_frame)
        for reason, n in other.not_used.items():
            self.not_used[reason] = self.not_used.get(reason, 0) + n
        self.rows += other.rows


class RowLog:
    """A track's per-frame rows for RESULT.json, packed in arrays (some 35 bytes a row, not 300 as
    Python objects): iterating gives ``(frame, box rounded to 0.1 px, height rounded to 0.1 mm or
    None, used, reason)`` tuples."""

    _reasons: list[str] = [""]  # reason texts by code, shared (there are only a handful)

    def __init__(self):
        self.frames, self.boxes, self.heights = array("l"), array("f"), array("d")
        self.used, self.codes = bytearray(), bytearray()

    def append(self, frame: int, box, height_m: float | None, used: bool, reason: str) -> None:
        if reason not in self._reasons:
            self._reasons.append(reason)
        self.frames.append(int(frame))
        self.boxes.extend(round(float(v), 1) for v in box)
        self.heights.append(float("nan") if height_m is None else round(float(height_m), 4))
        self.used.append(bool(used))
        self.codes.append(self._reasons.index(reason))

    def __len__(self) -> int:
        return len(self.frames)

    def __iter__(self):
        for k, frame in enumerate(self.frames):
            h = self.heights[k]
            yield (frame, [round(v, 1) for v in self.boxes[4 * k:4 * k + 4]], None if h != h else h,
                   bool(self.used[k]), self._reasons[self.codes[k]])

    def with_not_used(self, frames, reason: str) -> "RowLog":
        """A copy with the rows of ``frames`` marked not used, for ``reason``, their height cleared."""
        if reason not in self._reasons:
            self._reasons.append(reason)
        out = copy.deepcopy(self)
        marked = set(int(f) for f in frames)
        for k, frame in enumerate(out.frames):
            if frame in marked and out.used[k]:
                out.used[k], out.heights[k], out.codes[k] = False, float("nan"), self._reasons.index(reason)
        return out

    def split(self, frame: int) -> "tuple[RowLog, RowLog]":
        """The rows before ``frame`` and those from it on, as two logs."""
        before, after = RowLog(), RowLog()
        for k, f in enumerate(self.frames):
            out = before if f < frame else after
            out.frames.append(f)
            out.boxes.extend(self.boxes[4 * k:4 * k + 4])
            out.heights.append(self.heights[k])
            out.used.append(self.used[k])
            out.codes.append(self.codes[k])
        return before, after

    def __iadd__(self, other: "RowLog") -> "RowLog":
        self.frames += other.frames
        self.boxes += other.boxes
        self.heights += other.heights
        self.used += other.used
        self.codes += other.codes
        return self


class Recorder:
    """Collects rows per track id; rows of tracks not yet confirmed wait (a few frames) until the
    tracker confirms or drops them. Streams every confirmed row to the CSV."""

    def __init__(self, csv_path: str | None = None):
        self.people: dict[int, PersonRecord] = {}
        self._pending: dict[int, list[FrameRow]] = {}
        self._csv = _AtomicCSV(csv_path) if csv_path else None

    def add(self, key: int, person_id: int, row: FrameRow) -> None:
        if person_id < 0:
            self._pending.setdefault(key, []).append(row)
            return
        for early in self._pending.pop(key, []):
            self._write(person_id, early)
        self._write(person_id, row)

    def split(self, person_id: int, new_id: int, frame: int) -> None:
        """The rows of ``person_id`` from ``frame`` on are ``new_id``'s (its track went on with
        someone else: ``Tracker.splits``). The CSV keeps them under the id they were written with."""
        if person_id in self.people and new_id not in self.people:
            self.people[new_id] = self.people[person_id].split_off(frame)

    def forget(self, alive_keys: set[int]) -> None:
        """Drop the waiting rows of tracks that died unconfirmed (flicker, not people)."""
        for key in [k for k in self._pending if k not in alive_keys]:
            del self._pending[key]

    def _write(self, person_id: int, row: FrameRow) -> None:
        record = self.people.setdefault(person_id, PersonRecord())
        record.check(row)
        record.add(row)
        if self._csv:
            self._csv.write(row, person_id)

    def close(self, ok: bool) -> None:
        if self._csv:
            self._csv.close(ok)


class _AtomicCSV:
    """A CSV written row by row to a temporary file, moved into place only when the run succeeds."""

    def __init__(self, path: str):
        self.path = path
        fd, self.tmp = temporary_beside(path, ".csv.tmp")
        self.file = os.fdopen(fd, "w", newline="", encoding="utf-8")
        self.writer = csv.writer(self.file)
        self.writer.writerow(CSV_COLUMNS)

    def write(self, r: FrameRow, person_id: int) -> None:
        f = lambda v: "" if not np.isfinite(v) else f"{v:.2f}"  # noqa: E731
        self.writer.writerow([r.frame, person_id, *(f(v) for v in r.box), f(r.head[0]), f(r.head[1]),
                              f(r.sole[0]), f(r.sole[1]), "" if not np.isfinite(r.height_m) else f"{r.height_m:.4f}",
                              int(r.used), r.reason])

    def close(self, ok: bool) -> None:
        self.file.close()
        _finish_temporary(self.tmp, self.path, ok)


# ---------------------------------------------------------------------- the result
def build_result(video: str, frames: int, fps: float, image_size, method: str, rule: str | None, motion: str,
                 people: list[dict], records: dict[int, PersonRecord], timing_ms: dict,
                 unmeasured: list[dict] | None = None, max_gap: int = 0) -> dict:
    per_frame = []
    totals: dict[str, int] = {}
    for person in people + (unmeasured or []):  # where everyone was, with a height or not
        rec = records[person["id"]]
        for reason, n in rec.not_used.items():
            totals[reason] = totals.get(reason, 0) + n
        for frame, box, height, used, reason in with_gaps_filled(rec.rows, max_gap):
            per_frame.append({"frame": frame, "id": person["id"], "box": box, "height_m": height,
                              "used": used, "reason": reason})
    per_frame.sort(key=lambda r: (r["frame"], r["id"]))
    return {"video": video, "frames": frames, "fps": fps, "image_size": list(image_size), "method": method,
            "rule": rule, "motion": motion, "people": people, "per_frame": per_frame,
            "unmeasured": unmeasured or [], "frames_not_used": totals, "timing_ms": timing_ms}


def with_gaps_filled(rows, max_gap: int, ends: int = 5):
    """A track's rows ``(frame, box, height, used, reason)`` in frame order, with a ``not seen`` row
    (box interpolated, no height) for each frame of a gap of at most ``max_gap`` frames.

    The boxes are interpolated between the median box of the last ``ends`` rows before the gap and
    that of the first ``ends`` rows after it (those within ``2 * ends`` frames of the gap), each
    placed at its rows' median frame (right for steady motion): one odd box at a gap's end (a
    detector's box stretched below a sign) would tilt every box of a long gap (vtest.avi: a man
    standing 9 s behind a sign, whose interpolated boxes then grew 25 px below his feet)."""
    rows = sorted(rows, key=lambda r: r[0])
    out = rows[:1]
    for k, (row, nxt) in enumerate(zip(rows, rows[1:])):
        missing = nxt[0] - row[0] - 1
        if 0 < missing <= max_gap:
            before = [r for r in rows[max(0, k + 1 - ends):k + 1] if r[0] >= row[0] - 2 * ends]
            after = [r for r in rows[k + 1:k + 1 + ends] if r[0] <= nxt[0] + 2 * ends]
            ta, tb = (float(np.median([r[0] for r in part])) for part in (before, after))
            a, b = (np.median([np.asarray(r[1], float) for r in part], axis=0) for part in (before, after))
            for j in range(1, missing + 1):
                box = a + (b - a) * (row[0] + j - ta) / (tb - ta)
                out.append((row[0] + j, [round(float(v), 1) for v in box], None, False, "not seen"))
        out.append(nxt)
    return out


def format_table(result: dict) -> str:
    lines = [f"{result['video']}: {result['frames']} frames, method {result['method']}"
             + (f" ({result['rule']})" if result["method"] == "rule" else ""),
             f"{'id':>3}  {'height':>8}  {'95% interval':>17}  {'used':>5}  {'seen':>5}  frames    not used"]
    for p in result["people"]:
        h = f"{p['height_m']:.3f} m" if p["height_m"] is not None else "   -    "
        iv = f"{p['interval_m'][0]:.3f}-{p['interval_m'][1]:.3f} m" if p["interval_m"] else " " * 17
        why = ", ".join(f"{k} {v}" for k, v in sorted(p["frames_not_used"].items())) or "-"
        lines.append(f"{p['id']:>3}  {h:>8}  {iv:>17}  {p['frames']:>5}  {p['frames_seen']:>5}  "
                     f"{p['first_frame']}-{p['last_frame']:<6} {why}")
    if not result["people"]:
        lines.append("  (no people measured)")
    if result.get("unmeasured"):
        lines.append(f"  and {len(result['unmeasured'])} more seen but not measurable (occluded, cut by the edge or "
                     "out of range in nearly every frame, frames that disagree, or pixels not their own): "
                     "RESULT.json 'unmeasured'")
    return "\n".join(lines)


ANNOTATED_EXTENSIONS = (".mp4", ".m4v", ".mkv", ".mov", ".avi", ".ts")  # containers that take H.264 (not .webm, .gif)


def check_annotated_path(path: str) -> None:
    """A :class:`UserError` in one line when the annotated video cannot be written as ``path``
    names it (no extension: MP4)."""
    ext = os.path.splitext(path)[1].lower()
    if ext and ext not in ANNOTATED_EXTENSIONS:
        from .errors import UserError

        raise UserError(f"annotated video {path}: it is H.264, which {ext} files cannot hold; "
                        f"name it {', '.join(ANNOTATED_EXTENSIONS[:-1])} or {ANNOTATED_EXTENSIONS[-1]}")


class Annotator:
    """The video with each person's box, id and per-frame height drawn on it (H.264)."""

    def __init__(self, path: str, size, fps: float):
        from .synth import VideoWriter

        check_annotated_path(path)
        self.path = path
        fd, self.tmp = temporary_beside(path, os.path.splitext(path)[1] or ".mp4")
        os.close(fd)
        self.writer = VideoWriter(self.tmp, tuple(size), fps)

    def write(self, frame: np.ndarray, rows: list[tuple[int, FrameRow]]) -> None:
        self.writer.write(draw_rows(frame, rows))

    def close(self, ok: bool) -> None:
        self.writer.close()
        _finish_temporary(self.tmp, self.path, ok)


def draw_rows(frame: np.ndarray, rows: list[tuple[int, FrameRow]]) -> np.ndarray:
    """A copy of ``frame`` with each row's box, head-to-sole line, id and height (or the reason
    the frame is not used) drawn on it."""
    import cv2

    out = frame.copy()
    for pid, r in rows:
        colour = (60, 220, 60) if r.used else (0, 160, 255)
        x0, y0, x1, y1 = (int(round(v)) for v in r.box)
        cv2.rectangle(out, (x0, y0), (x1, y1), colour, 1)
        cv2.line(out, tuple(int(round(v)) for v in r.head), tuple(int(round(v)) for v in r.sole), colour, 1)
        label = f"{pid} {r.height_m:.2f} m" if r.used else f"{pid} {r.reason}"
        cv2.putText(out, label, (x0, max(10, y0 - 4)), cv2.FONT_HERSHEY_SIMPLEX, 0.4, colour, 1, cv2.LINE_AA)
    return out


def _finish_temporary(tmp: str, path: str, ok: bool) -> None:
    """Move a finished temporary output into place, or remove it when the run failed."""
    if ok:
        os.replace(tmp, path)
    elif os.path.exists(tmp):
        os.unlink(tmp)
