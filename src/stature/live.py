"""`stature live SOURCE --calibration CAL.json [--show] [--motion M]`: heights as people walk by.

SOURCE is a camera index, a video file or an RTSP/HTTP URL (``video.StreamSource``: a live
stream is read on its own thread, only its newest frame is measured, and it is reopened when it
drops). The background is learnt from the first seconds (a file: as `stature measure` does;
a stream: its first ``STREAM_BOOTSTRAP_S`` seconds, not measured), then every frame goes through
the same pipeline as `stature measure` (``pipeline.HeightMeasurer``).

stdout, one JSON object per line:

- ``{"event": "person", "id", "frame", "time_s", "height_m", "interval_m": [lo, hi], "sigma_m",
  "frames" (used so far), "mode"}``: a person's running height, at most every ``update_s`` seconds
  of the source while they are in view (only once they are surely a person);
- ``{"event": "summary", "end": "end of stream" | "interrupted" | "stream lost" | "window closed",
  "frames", "people": [{"id", "height_m", "interval_m", "sigma_m", "frames", "first_frame",
  "last_frame", "mode"}]}``: the last line, also after Ctrl-C.

Long sessions stay small: a person out of view for longer than the fragment-joining gap is
summarised and their per-frame record dropped.
"""

from __future__ import annotations

import json
import os
import sys

import numpy as np

from .calibration import load_calibration
from .errors import UserError
from .bootstrap import bootstrap_plan, bootstrap_samples
from .pipeline import HeightMeasurer, MeasureOptions
from .video import StreamSource, VideoSource

UPDATE_S = 1.0
STREAM_BOOTSTRAP_S = 4.0
WINDOW = "stature live"
SUMMARY_KEYS = ("id", "height_m", "interval_m", "sigma_m", "frames", "first_frame", "last_frame", "mode")


def cmd_live(args) -> int:
    calibration = load_calibration(args.calibration)
    show = open_window() if args.show else None
    source = StreamSource(args.source)
    print(f"stature: live from {args.source} ({source.info.width}x{source.info.height}, {source.info.fps:g} fps); "
          "Ctrl-C ends", file=sys.stderr, flush=True)
    return run_live(source, calibration, MeasureOptions(motion=args.motion), show=show)


def run_live(source: StreamSource, calibration, options: MeasureOptions | None = None, out=None, show=None,
             update_s: float = UPDATE_S, bootstrap_s: float = STREAM_BOOTSTRAP_S) -> int:
    """Measure a live source until it ends, is lost, the window is closed or Ctrl-C; JSON lines to
    ``out`` (stdout). ``show(frame, rows) -> bool`` draws a frame (False: the user closed it).
    Returns the exit code: 0, or 1 when the stream was lost."""
    out = out or sys.stdout
    measurer = HeightMeasurer(calibration, source.info.size, source.info.fps, options)
    reporter = LiveReporter(measurer, out, update_s, name=source.source)
    frames = source.frames()
    end = "end of stream"
    try:
        try:
            measurer.start(_samples(source, frames, measurer.opts, bootstrap_s))
            for index, frame, rows in measurer.push_all(frames):
                reporter.frame(index, rows)
                if show is not None and not show(frame, rows):
                    end = "window closed"
                    break
        except KeyboardInterrupt:
            end = "interrupted"
        finally:
            frames.close()
            measurer.close(True)
        if source.lost:
            end = "stream lost"
        reporter.summary(end)
    finally:
        if show is not None:
            close_window()
    return 1 if source.lost else 0


def _samples(source: StreamSource, frames, opts: MeasureOptions, bootstrap_s: float) -> list[np.ndarray]:
    """Frames for the background: a file's first seconds (read apart, as `measure` does), or the
    stream's first ``bootstrap_s`` seconds (taken from ``frames``, so not measured)."""
    if not source.stream:
        return bootstrap_samples(VideoSource(source.source), opts)
    span, every = bootstrap_plan(source.info.fps, 0, MeasureOptions(bootstrap_seconds=bootstrap_s,
                                                                    bootstrap_samples=opts.bootstrap_samples))
    print(f"stature: learning the empty scene ({bootstrap_s:g} s) ...", file=sys.stderr, flush=True)
    samples, next_at = [], 0
    for index, frame in frames:
        if index >= next_at:
            samples.append(frame)
            next_at = index + every
        if index >= span - 1 or len(samples) >= opts.bootstrap_samples:
            break
    return samples


class LiveReporter:
    """Turns the measurer's rows into JSON lines: running heights, then the summary."""

    def __init__(self, measurer: HeightMeasurer, out, update_s: float = UPDATE_S, name: str = "live"):
        self.measurer, self.out, self.name = measurer, out, name
        self.every = max(1, int(round(update_s * measurer.fps)))
        self.last_line: dict[int, int] = {}  # person id -> frame of their last line
        self.retired: dict[int, dict] = {}  # people gone for good: their summary
        self._next_tidy = 0

    def frame(self, index: int, rows) -> None:
        for pid, _ in rows:
            if pid < 0 or index - self.last_line.get(pid, -self.every) < self.every:
                continue
            person = self.measurer.person_now(pid)
            if person is None:
                continue
            self.last_line[pid] = index
            self._write({"event": "person", "id": pid, "frame": index,
                         "time_s": round(index / self.measurer.fps, 2), "height_m": _round(person["height_m"]),
                         "interval_m": [_round(v) for v in person["interval_m"]], "sigma_m": _round(person["sigma_m"]),
                         "frames": person["frames"], "mode": person["mode"]})
        if index >= self._next_tidy:
            self._retire(index)
            self._next_tidy = index + 10 * self.every

    def _retire(self, index: int) -> None:
        """Summarise and forget people out of view for longer than the fragment-joining gap."""
        m = self.measurer
        gone = index - round(m.opts.join_gap_s * m.fps)
        alive = {m.tracker.public_id(k) for k in m.tracker.alive_keys()}
        for pid, record in list(m.recorder.people.items()):
            if record.last_frame < gone and pid not in alive:
                person = m.person_now(pid)
                if person is not None:
                    self.retired[pid] = person
                del m.recorder.people[pid]

    def summary(self, end: str) -> None:
        m = self.measurer
        people = {p["id"]: p for p in m.result(self.name)["people"] if p["height_m"] is not None}
        people.update(self.retired)
        listed = [{k: _round(p.get(k)) for k in SUMMARY_KEYS} for _, p in sorted(people.items())]
        self._write({"event": "summary", "end": end, "frames": m.n_frames, "people": listed})

    def _write(self, obj: dict) -> None:
        self.out.write(json.dumps(obj) + "\n")
        self.out.flush()


def _round(v, digits: int = 4):
    if isinstance(v, float):
        return round(v, digits)
    if isinstance(v, (list, tuple)):
        return [_round(x, digits) for x in v]
    return v


# ---------------------------------------------------------------------- the window
def open_window():
    """A window for ``--show``; UserError when this OpenCV or this session has no GUI."""
    import cv2

    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise UserError("--show needs a display (no DISPLAY or WAYLAND_DISPLAY is set); run without --show")
    try:
        cv2.namedWindow(WINDOW, cv2.WINDOW_NORMAL)
    except cv2.error:
        raise UserError("--show needs OpenCV with a GUI; this one has none (opencv-python-headless): "
                        "install opencv-python instead, or run without --show") from None
    from .result import draw_rows

    def show(frame, rows) -> bool:
        cv2.imshow(WINDOW, draw_rows(frame, rows))
        key = cv2.waitKey(1) & 0xFF
        return key not in (ord("q"), 27) and cv2.getWindowProperty(WINDOW, cv2.WND_PROP_VISIBLE) >= 1

    return show


def close_window() -> None:
    import cv2

    try:
        cv2.destroyWindow(WINDOW)
    except cv2.error:
        pass
