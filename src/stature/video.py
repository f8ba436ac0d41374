"""Video files and streams as iterators of frames, with a progress bar on stderr.

``VideoSource`` opens a file, checks it is a readable video, and yields ``(frame_index,
bgr_frame)``; a folder of images (JPEG, PNG, BMP, TIFF: a sequence's frames, as datasets ship
them) is read as a video of its images in natural name order (``frame_2`` before ``frame_10``).
``StreamSource`` does the same for a live source (a camera index or an RTSP/HTTP URL; a file is
read once, as it is): it keeps only the newest frame when the reader falls behind, and reopens a
stream that drops. Bad input raises :class:`UserError` with one line.
"""

from __future__ import annotations

import os
import queue
import re
import sys
import threading
import time
from dataclasses import dataclass
from typing import Callable, Iterator

import cv2
import numpy as np
from tqdm import tqdm

from .errors import UserError

ProgressCallback = Callable[[float], None]


@dataclass(frozen=True)
class VideoInfo:
    path: str
    width: int
    height: int
    fps: float
    frame_count: int  # as reported by the container; may be 0 or approximate

    @property
    def size(self) -> tuple[int, int]:
        return (self.width, self.height)


IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff")
FOLDER_FPS = 25.0  # the frame rate of a folder of images when none is given


def image_files(folder: str) -> list[str]:
    """The images in ``folder`` in natural name order (digits compared as numbers)."""
    names = [n for n in os.listdir(folder) if n.lower().endswith(IMAGE_SUFFIXES) and not n.startswith(".")]
    key = lambda n: [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", n)]  # noqa: E731
    return [os.path.join(folder, n) for n in sorted(names, key=key)]


class VideoSource:
    """A video file, or a folder of images, as an iterator of ``(index, frame)``; ``len()`` is the
    container's count (the folder's images). ``fps`` overrides the container's frame rate (a
    folder of images has none: FOLDER_FPS unless given; ``fps_assumed`` says so)."""

    def __init__(self, path: str, *, what: str = "video", fps: float | None = None):
        self.path = str(path)
        self.what = what
        if fps is not None and not (np.isfinite(fps) and 0 < fps <= 1000):
            raise UserError(f"frame rate must be between 0 and 1000 frames per second, got {fps}")
        if not os.path.exists(self.path):
            raise UserError(f"{what} file not found: {self.path}")
        self.images: list[str] | None = None
        self.fps_assumed = False
        if os.path.isdir(self.path):
            self._open_folder(fps)
            return
        if os.path.getsize(self.path) == 0:
            raise UserError(f"{what} file is empty: {self.path}")
        cap = cv2.VideoCapture(self.path)
        ok, frame = (cap.read() if cap.isOpened() else (False, None))
        if not cap.isOpened():
            raise UserError(f"{what} file is not a video OpenCV can read: {self.path}")
        if not ok or frame is None:
            cap.release()
            raise UserError(f"{what} file has no readable frames: {self.path}")
        h, w = frame.shape[:2]
        cap_fps = cap.get(cv2.CAP_PROP_FPS) or 0.0
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        cap.release()
        rate = fps if fps is not None else cap_fps
        self.info = VideoInfo(self.path, w, h, float(rate) if rate and rate < 1000 else 25.0, max(n, 0))

    def _open_folder(self, fps: float | None) -> None:
        self.images = image_files(self.path)
        if not self.images:
            raise UserError(f"{self.what} path is a folder without images ({', '.join(IMAGE_SUFFIXES)}): {self.path}")
        first = cv2.imread(self.images[0], cv2.IMREAD_COLOR)
        if first is None:
            raise UserError(f"{self.what} folder's first image is not an image OpenCV can read: {self.images[0]}")
        h, w = first.shape[:2]
        self.fps_assumed = fps is None
        self.info = VideoInfo(self.path, w, h, float(fps or FOLDER_FPS), len(self.images))

    def __len__(self) -> int:
        return self.info.frame_count

    def frames(self, *, quiet: bool = True, desc: str | None = None,
               progress: ProgressCallback | None = None, stride: int = 1,
               threaded: bool = False) -> Iterator[tuple[int, np.ndarray]]:
        """Yield ``(index, frame)`` for every ``stride``-th frame, with a progress bar unless quiet.
        ``threaded`` decodes on a background thread (a few frames ahead) so decoding overlaps the
        caller's work; OpenCV releases the GIL while it decodes."""
        total = self.info.frame_count or None
        bar = tqdm(total=total, desc=desc or os.path.basename(self.path), unit="frame",
                   disable=quiet, file=sys.stderr, leave=False, dynamic_ncols=True)
        def read():
            return _read_images(self.images, self.info.size, stride) if self.images else _decoded(self.path, stride)

        source = _prefetched(read) if threaded else read()
        done = 0
        try:
            for index, frame in source:
                yield index, frame
                bar.update(index + 1 - done)
                done = index + 1
                if progress is not None and total:
                    progress(min(1.0, done / total))
        finally:
            source.close()
            bar.close()
        if progress is not None:
            progress(1.0)


def _decoded(path: str, stride: int) -> Iterator[tuple[int, np.ndarray]]:
    cap = cv2.VideoCapture(path)
    index = 0
    try:
        while True:
            if stride > 1 and index % stride:
                if not cap.grab():
                    return
            else:
                ok, frame = cap.read()
                if not ok:
                    return
                yield index, frame
            index += 1
    finally:
        cap.release()


def _read_images(paths: list[str], size: tuple[int, int], stride: int) -> Iterator[tuple[int, np.ndarray]]:
    """A folder's images as frames; one that is unreadable or of another size is a UserError."""
    for index in range(0, len(paths), stride):
        frame = cv2.imread(paths[index], cv2.IMREAD_COLOR)
        if frame is None:
            raise UserError(f"image {paths[index]} is not an image OpenCV can read")
        if (frame.shape[1], frame.shape[0]) != tuple(size):
            raise UserError(f"image {paths[index]} is {frame.shape[1]}x{frame.shape[0]}, "
                            f"the folder's first is {size[0]}x{size[1]}")
        yield index, frame


def _prefetched(read: Callable[[], Iterator], depth: int = 4) -> Iterator[tuple[int, np.ndarray]]:
    """The frames of ``read()`` decoded on their own thread, handed over through a small queue
    (an error there is raised here)."""
    q: queue.Queue = queue.Queue(maxsize=depth)
    stop = threading.Event()
    end = object()

    failed: list[BaseException] = []

    def work():
        gen = read()
        try:
            for item in gen:
                while not stop.is_set():
                    try:
                        q.put(item, timeout=0.1)
                        break
                    except queue.Full:
                        continue
                if stop.is_set():
                    return
        except Exception as err:  # noqa: BLE001 - handed to the reader
            failed.append(err)
        finally:
            gen.close()
            q.put(end)

    thread = threading.Thread(target=work, name="stature-decode", daemon=True)
    thread.start()
    try:
        while True:
            item = q.get()
            if item is end:
                if failed:
                    raise failed[0]
                return
            yield item
    finally:
        stop.set()
        while thread.is_alive():
            try:
                q.get(timeout=0.05)
            except queue.Empty:
                pass
        thread.join()


# ---------------------------------------------------------------------- live sources
_URL = re.compile(r"^[a-zA-Z][a-zA-Z0-9+.-]*://")
OPEN_TIMEOUT_MS = 10000  # how long opening or reading a stream may hang before it counts as dropped


def is_stream(source: str) -> bool:
    """A camera index ("0") or a URL (rtsp://, http://, ...), rather than a file."""
    return str(source).isdigit() or bool(_URL.match(str(source)))


def _log(message: str) -> None:
    print(f"stature: {message}", file=sys.stderr, flush=True)


class StreamSource:
    """A live source as an iterator of ``(index, frame)``: a camera index, an RTSP/HTTP URL, or a
    video file (read once, every frame).

    Streams are read on a background thread that keeps only the newest frame, so a slow reader
    sees the present, not a growing backlog; ``index`` counts the stream's frames (skipped ones
    leave gaps). A stream that drops is reopened up to ``retries`` times in a row, waiting
    ``backoff_s`` and doubling up to ``max_backoff_s``, with a line on stderr each time; the
    frames lost meanwhile are counted in ``index`` at the stream's rate, so that tracks end across
    the gap. ``lost`` tells whether the stream was given up."""

    def __init__(self, source: str, *, retries: int = 5, backoff_s: float = 0.5, max_backoff_s: float = 8.0,
                 log=_log):
        self.source = str(source)
        self.stream = is_stream(self.source)
        self.retries, self.backoff_s, self.max_backoff_s = int(retries), float(backoff_s), float(max_backoff_s)
        self.log = log
        self.lost = False
        if not self.stream:
            self.info = VideoSource(self.source).info
            return
        cap = self._open()
        if cap is None:
            raise UserError(f"could not open the stream {self.source}")
        ok, frame = cap.read()
        if not ok or frame is None:
            cap.release()
            raise UserError(f"the stream {self.source} gives no frames")
        h, w = frame.shape[:2]
        fps = cap.get(cv2.CAP_PROP_FPS) or 0.0
        self.info = VideoInfo(self.source, w, h, float(fps) if 0 < fps < 1000 else 25.0, 0)
        self._cap, self._first = cap, frame

    def _open(self):
        if self.source.isdigit():
            cap = cv2.VideoCapture(int(self.source))
        else:
            cap = cv2.VideoCapture(self.source, cv2.CAP_FFMPEG,
                                   [cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, OPEN_TIMEOUT_MS,
                                    cv2.CAP_PROP_READ_TIMEOUT_MSEC, OPEN_TIMEOUT_MS])
        if cap.isOpened():
            return cap
        cap.release()
        return None

    def frames(self) -> Iterator[tuple[int, np.ndarray]]:
        if not self.stream:
            yield from _prefetched(lambda: _decoded(self.source, 1))
            return
        latest = _Latest()
        stop = threading.Event()
        thread = threading.Thread(target=self._read, args=(latest, stop), name="stature-stream", daemon=True)
        thread.start()
        try:
            while True:
                item = latest.take()
                if item is None:
                    return
                yield item
        finally:
            stop.set()
            thread.join(timeout=2 * OPEN_TIMEOUT_MS / 1000)

    def _read(self, latest: "_Latest", stop: threading.Event) -> None:
        """The reader thread: frames into ``latest``, reconnecting when the stream drops."""
        cap, frame, index = self._cap, self._first, 0
        self._cap = self._first = None
        failures, dropped_at = 0, 0.0
        try:
            while not stop.is_set():
                if frame is not None:
                    if failures:
                        self.log("stream reconnected")
                        index += int(round((time.monotonic() - dropped_at) * self.info.fps))
                        failures = 0
                    latest.put((index, frame))
                    index += 1
                    ok, frame = cap.read()
                    if ok and frame is not None:
                        continue
                    frame = None
                if cap is not None:
                    cap.release()
                    cap = None
                if failures >= self.retries:
                    self.log(f"stream lost: no frames after {self.retries} attempts to reconnect")
                    self.lost = True
                    return
                if not failures:
                    dropped_at = time.monotonic()
                wait = min(self.max_backoff_s, self.backoff_s * 2 ** failures)
                failures += 1
                self.log(f"stream dropped; reconnecting in {wait:.1f} s (attempt {failures} of {self.retries})")
                if stop.wait(wait):
                    return
                cap = self._open()
                if cap is not None:
                    ok, frame = cap.read()
                    frame = frame if ok else None
        finally:
            if cap is not None:
                cap.release()
            latest.close()


class _Latest:
    """A one-frame mailbox: ``put`` replaces what the reader has not taken yet."""

    def __init__(self):
        self._cond = threading.Condition()
        self._item = None
        self._closed = False

    def put(self, item) -> None:
        with self._cond:
            self._item = item
            self._cond.notify()

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify()

    def take(self):
        """The newest item, waiting for one; None once closed and empty."""
        with self._cond:
            while self._item is None and not self._closed:
                self._cond.wait()
            item, self._item = self._item, None
            return item
