"""Video files and streams as iterators of frames, with a progress bar on stderr.

``VideoSource`` opens a file (or camera index / URL), checks it is a readable video, and yields
``(frame_index, bgr_frame)``. Bad input raises :class:`UserError` with one line.
"""

from __future__ import annotations

import os
import sys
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
               progress: ProgressCallback | None = None, stride: int = 1) -> Iterator[tuple[int, np.ndarray]]:
        """Yield ``(index, frame)`` for every ``stride``-th frame, with a progress bar unless quiet."""
        cap = cv2.VideoCapture(self.path)
        total = self.info.frame_count or None
        bar = tqdm(total=total, desc=desc or os.path.basename(self.path), unit="frame",
                   disable=quiet, file=sys.stderr, leave=False, dynamic_ncols=True)
        index = 0
        try:
            while True:
                if stride > 1 and index % stride:
                    ok = cap.grab()
                    frame = None
                else:
                    ok, frame = cap.read()
                if not ok:
                    break
                if frame is not None:
                    yield index, frame
                index += 1
                bar.update(1)
                if progress is not None and total:
                    progress(min(1.0, index / total))
        finally:
            cap.release()
            bar.close()
        if progress is not None:
            progress(1.0)
