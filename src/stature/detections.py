"""The currency between detectors, trackers and sinks: one validated dataclass (as in supervision).

``Detections`` holds N person candidates of one frame. Detector adapters build it with a
``from_*`` constructor; later stages fill ``tracker_id`` and the head-top / sole pixels.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np


@dataclass
class Detections:
    xyxy: np.ndarray  # (N, 4) float pixels x0, y0, x1, y1
    confidence: np.ndarray  # (N,) in 0..1
    tracker_id: np.ndarray | None = None  # (N,) int, -1 = unassigned
    head_xy: np.ndarray | None = None  # (N, 2) head-top pixel, NaN when unknown
    sole_xy: np.ndarray | None = None  # (N, 2) sole (ground contact) pixel, NaN when unknown
    data: dict = field(default_factory=dict)  # extra per-detection arrays, each of length N

    def __post_init__(self):
        self.xyxy = np.asarray(self.xyxy, dtype=float).reshape(-1, 4)
        n = len(self.xyxy)
        self.confidence = np.asarray(self.confidence, dtype=float).reshape(n)
        if self.tracker_id is not None:
            self.tracker_id = np.asarray(self.tracker_id, dtype=int).reshape(n)
        for name in ("head_xy", "sole_xy"):
            v = getattr(self, name)
            if v is not None:
                setattr(self, name, np.asarray(v, dtype=float).reshape(n, 2))
        for k, v in self.data.items():
            if len(v) != n:
                raise ValueError(f"Detections.data[{k!r}] has {len(v)} rows, expected {n}")

    def __len__(self) -> int:
        return len(self.xyxy)

    @classmethod
    def empty(cls) -> "Detections":
        return cls(np.zeros((0, 4)), np.zeros(0))

    @classmethod
    def from_ssd(cls, boxes_yxyx_norm: np.ndarray, scores: np.ndarray, classes: np.ndarray,
                 image_size: tuple[int, int], min_score: float, person_class: int = 1) -> "Detections":
        """TensorFlow Object Detection API outputs (normalised ymin, xmin, ymax, xmax) -> pixels."""
        w, h = image_size
        keep = (scores >= min_score) & (np.round(classes).astype(int) == person_class)
        b = boxes_yxyx_norm[keep]
        xyxy = np.stack([b[:, 1] * w, b[:, 0] * h, b[:, 3] * w, b[:, 2] * h], axis=1) if len(b) else np.zeros((0, 4))
        return cls(xyxy, scores[keep])

    def __getitem__(self, index) -> "Detections":
        idx = np.atleast_1d(np.arange(len(self))[index])
        return Detections(
            self.xyxy[idx], self.confidence[idx],
            None if self.tracker_id is None else self.tracker_id[idx],
            None if self.head_xy is None else self.head_xy[idx],
            None if self.sole_xy is None else self.sole_xy[idx],
            {k: np.asarray(v)[idx] for k, v in self.data.items()},
        )

    def with_(self, **changes) -> "Detections":
        return replace(self, **changes)

    @property
    def heights_px(self) -> np.ndarray:
        return self.xyxy[:, 3] - self.xyxy[:, 1]
