"""Video files and streams as iterators of frames, with a progress bar on stderr.

``VideoSource`` opens a file (or camera index / URL), checks it is a readable video, and yields
``(frame_index, bgr_frame)``. Bad input raises :class:`UserError` with one line.
"""

from __future__ import annotations

import os
import queue
import sys
import threading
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


class VideoSource:
    """A video file as an iterator of ``(index, frame)``; ``len()`` is the container's count."""

    def __init__(self, path: str, *, what: str = "video"):
        self.path = str(path)
        self.what = what
        if not os.path.exists(self.path):
            raise UserError(f"{what} file not found: {self.path}")
        if os.path.isdir(self.path):
            raise UserError(f"{what} path is a directory, not a video file: {self.path}")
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
        fps = cap.get(cv2.CAP_PROP_FPS) or 0.0
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        cap.release()
        self.info = VideoInfo(self.path, w, h, float(fps) if fps and fps < 1000 else 25.0, max(n, 0))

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
        source = _prefetched(self.path, stride) if threaded else _decoded(self.path, stride)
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


def _prefetched(path: str, stride: int, depth: int = 4) -> Iterator[tuple[int, np.ndarray]]:
    """``_decoded`` run on its own thread, handing frames over through a small queue."""
    q: queue.Queue = queue.Queue(maxsize=depth)
    stop = threading.Event()
    end = object()

    def work():
        gen = _decoded(path, stride)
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
        finally:
            gen.close()
            q.put(end)

    thread = threading.Thread(target=work, name="stature-decode", daemon=True)
    thread.start()
    try:
        while True:
            item = q.get()
            if item is end:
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
