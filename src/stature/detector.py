"""Person detectors behind one protocol: ``detector(frame_bgr) -> Detections``.

``SSDLitePersonDetector`` runs the SSDLite-MobileNetV2 person graph (see models.py) in OpenVINO,
which reads the TensorFlow .pb directly (no tensorflow). Input: raw 0-255 RGB; the graph scales
and resizes itself. Output boxes are only coarse: the head top and sole are found later from the
foreground mask (silhouette.py).

Speed: the graph is compiled for the exact input size it is given (a static shape: about a sixth
faster than the graph's dynamic one, with identical boxes), once per size, and reads its input
in place (no copy); the converted model and OpenVINO's compiled blob are cached under the
weights cache (``openvino/``), so that a new process starts in a fraction of a second.
``submit(frame)`` starts an inference and returns at once (OpenVINO runs it on its own thread,
leaving the caller free); ``.result()`` waits for it. One inference thread: with more, they spin
and slow down when the other core is busy.
"""

from __future__ import annotations

import os
import tempfile
from typing import Protocol

import cv2
import numpy as np

from .detections import Detections

PRECISIONS = ("f32", "bf16")


class PersonDetector(Protocol):
    def __call__(self, frame_bgr: np.ndarray) -> Detections: ...


class PendingDetections:
    """An inference in flight; ``result()`` waits for it and returns its Detections."""

    def __init__(self, request, outputs, size, min_score: float, free: list, image: np.ndarray):
        self._request, self._outputs, self._size, self._min_score = request, outputs, size, min_score
        self._free = free  # where the request goes back once read
        self._image = image  # read in place by the inference: kept alive (and unchanged) until done
        self._result: Detections | None = None

    def result(self) -> Detections:
        if self._result is None:
            r = self._request
            r.wait()
            boxes, scores, classes, count = self._outputs
            n = int(r.get_tensor(count).data[0])
            self._result = Detections.from_ssd(np.array(r.get_tensor(boxes).data[0, :n]),
                                               np.array(r.get_tensor(scores).data[0, :n]),
                                               np.array(r.get_tensor(classes).data[0, :n]), self._size,
                                               self._min_score)
            self._free.append(r)
            self._image = None
        return self._result


class SSDLitePersonDetector:
    def __init__(self, model_path: str | None = None, min_score: float = 0.2,
                 precision: str = "f32", threads: int | None = 1, input_size: int | None = None):
        """``precision`` "bf16" runs about a third faster where the CPU has native bf16 (boxes
        move by under a pixel); elsewhere it falls back to "f32". ``input_size``: squeeze every
        frame to this square first (faster, boxes move more)."""
        import openvino as ov

        from .models import cache_dir, ssdlite_graph_path

        if precision not in PRECISIONS:
            raise ValueError(f"unknown precision {precision!r} (choose from {', '.join(PRECISIONS)})")
        self.min_score = float(min_score)
        self._core = ov.Core()
        self._graph = model_path or ssdlite_graph_path(fetch=True)
        self._folder = os.path.join(cache_dir(), "openvino")
        try:
            os.makedirs(self._folder, exist_ok=True)
            self._core.set_property({"CACHE_DIR": os.path.join(self._folder, "compiled")})
        except OSError:
            self._folder = None  # a read-only cache: convert in memory every time
        if precision == "bf16" and "BF16" not in self._core.get_property("CPU", "OPTIMIZATION_CAPABILITIES"):
            precision = "f32"
        self.precision = precision
        self.input_size = input_size
        self._config = {"INFERENCE_PRECISION_HINT": precision, "PERFORMANCE_HINT": "LATENCY"}
        if threads:
            self._config["INFERENCE_NUM_THREADS"] = int(threads)
        self._compiled: dict[tuple[int, int], tuple] = {}  # (h, w) -> (compiled, outputs, free requests)

    # ------------------------------------------------------------------ inference
    def __call__(self, frame_bgr: np.ndarray) -> Detections:
        return self.submit(frame_bgr).result()

    def submit(self, frame_bgr: np.ndarray) -> PendingDetections:
        """Start detecting people in ``frame_bgr``; returns at once."""
        h, w = frame_bgr.shape[:2]
        # (a channel swap inside the compiled model costs the inference thread more than this)
        image = cv2.cvtColor(frame_bgr, cv2.COLOR_BGR2RGB)
        if self.input_size:
            image = cv2.resize(image, (self.input_size, self.input_size), interpolation=cv2.INTER_AREA)
        compiled, outputs, free = self._for_shape(image.shape[:2])
        request = free.pop() if free else compiled.create_infer_request()
        request.start_async({0: image[None]}, share_inputs=True)
        return PendingDetections(request, outputs, (w, h), self.min_score, free, image)

    def warm_up(self, size: tuple[int, int]) -> None:
        """Compile for frames of ``size`` (w, h) now rather than on the first frame."""
        w, h = size
        self._for_shape((self.input_size, self.input_size) if self.input_size else (h, w))

    # ------------------------------------------------------------------ models per input shape
    def _for_shape(self, hw: tuple[int, int]):
        hw = (int(hw[0]), int(hw[1]))
        if hw not in self._compiled:
            compiled = self._core.compile_model(self._model_for(hw), "CPU", self._config)
            names = {}
            for out in compiled.outputs:
                for n in out.get_names():
                    names[n] = out
            outputs = tuple(names[k] for k in ("detection_boxes:0", "detection_scores:0", "detection_classes:0",
                                               "num_detections:0"))
            self._compiled[hw] = (compiled, outputs, [compiled.create_infer_request()])
        return self._compiled[hw]

    def _model_for(self, hw: tuple[int, int]):
        """The graph with a static input of ``hw``: a path to its converted model in the cache
        (written the first time), or the model itself when the cache cannot be written."""
        import openvino as ov

        if self._folder:
            path = os.path.join(self._folder, f"ssdlite_person_{hw[0]}x{hw[1]}.xml")
            if os.path.exists(path) and os.path.exists(path[:-4] + ".bin"):
                return path
        model = self._core.read_model(self._graph)
        model.reshape({model.inputs[0]: [1, hw[0], hw[1], 3]})
        if not self._folder:
            return model
        try:
            tmp = tempfile.mkdtemp(prefix=".convert-", dir=self._folder)
            ov.save_model(model, os.path.join(tmp, "m.xml"), compress_to_fp16=False)
            os.replace(os.path.join(tmp, "m.bin"), path[:-4] + ".bin")  # the weights first, then the graph
            os.replace(os.path.join(tmp, "m.xml"), path)
            os.rmdir(tmp)
        except OSError:
            return model
        return path
