"""Person detectors behind one protocol: ``detector(frame_bgr) -> Detections``.

``SSDLitePersonDetector`` runs the SSDLite-MobileNetV2 person graph (see models.py) in OpenVINO,
which reads the TensorFlow .pb directly (no tensorflow). Input: raw 0-255 RGB; the graph scales
and resizes itself. Output boxes are only coarse: the head top and sole are found later from the
foreground mask (silhouette.py).
"""

from __future__ import annotations

import os
from typing import Protocol

import cv2
import numpy as np

from .detections import Detections


class PersonDetector(Protocol):
    def __call__(self, frame_bgr: np.ndarray) -> Detections: ...


class SSDLitePersonDetector:
    def __init__(self, model_path: str | None = None, min_score: float = 0.2,
                 precision: str = "f32", threads: int | None = 1, input_size: int | None = None):
        import openvino as ov

        from .models import ssdlite_graph_path

        self.min_score = float(min_score)
        path = model_path or ssdlite_graph_path(fetch=True)
        core = ov.Core()
        model = core.read_model(path)
        self.input_size = input_size
        if input_size:
            model.reshape({model.inputs[0]: [1, input_size, input_size, 3]})
        config = {"INFERENCE_PRECISION_HINT": precision, "PERFORMANCE_HINT": "LATENCY"}
        if threads:
            config["INFERENCE_NUM_THREADS"] = int(threads)
        self.compiled = core.compile_model(model, "CPU", config)
        self.request = self.compiled.create_infer_request()
        names = {}
        for out in self.compiled.outputs:
            for n in out.get_names():
                names[n] = out
        self._boxes = names["detection_boxes:0"]
        self._scores = names["detection_scores:0"]
        self._classes = names["detection_classes:0"]
        self._count = names["num_detections:0"]

    def __call__(self, frame_bgr: np.ndarray) -> Detections:
        h, w = frame_bgr.shape[:2]
        rgb = cv2.cvtColor(frame_bgr, cv2.COLOR_BGR2RGB)
        if self.input_size:
            rgb = cv2.resize(rgb, (self.input_size, self.input_size), interpolation=cv2.INTER_AREA)
        self.request.infer({0: rgb[None]})
        n = int(self.request.get_tensor(self._count).data[0])
        boxes = self.request.get_tensor(self._boxes).data[0, :n]
        scores = self.request.get_tensor(self._scores).data[0, :n]
        classes = self.request.get_tensor(self._classes).data[0, :n]
        return Detections.from_ssd(np.array(boxes), np.array(scores), np.array(classes), (w, h), self.min_score)
