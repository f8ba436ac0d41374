"""Person descriptors from the person detector's own network: the SSDLite graph's MobileNetV2
feature maps, pooled over the person's mask (a study: would a learnt feature tell people apart
better than the colour histograms? No re-identification model comes from a package registry).

Each crop is scaled to 96 % of the network's 300x300 input, its aspect kept, on grey; the chosen
layer's activations are averaged over the mask (per horizontal band with ``parts`` > 1), square-
rooted and L2-normalised; distance 1 - cosine. Names for separation.py: ``backbone L`` or
``backbone L/P`` (layer index L among the graph's ReLU6 outputs in topological order, P bands):

    python bench/looks/separation.py baseline "backbone 12" "backbone 21" "backbone 27" "backbone 36"

Session 31 (352 boxes of 12 people; single-box ROC AUC, all / dark tops; the 10-frame means'):
    baseline (stature.appearance)     0.925 / 0.901   10f 0.944   0.14 ms a box
    backbone 12  (192 ch, 38x38)      0.837 / 0.832   10f 0.863   5.9 ms
    backbone 21  (384 ch, 19x19)      0.792 / 0.792   10f 0.830   7.3 ms
    backbone 27  (576 ch, 19x19)      0.732 / 0.755   10f 0.780   10.4 ms
    backbone 27/2                     0.762 / 0.783   10f 0.808   9.8 ms
    backbone 36  (1280 ch, 10x10)     0.624 / 0.647   10f 0.663   10.5 ms
The deeper the layer the worse: a detector's features are made to see "a person", the same for
everyone; even on dark tops the histograms do better. Not used.
"""
from __future__ import annotations

import cv2
import numpy as np

SIDE = 300  # the graph's input
FILL = 0.96  # share of the input's height a crop is scaled to
_CACHE: dict = {}


def _layers():
    """The graph reshaped to SIDE x SIDE and its ReLU6 (Clamp) ops in topological order."""
    if "model" not in _CACHE:
        import openvino as ov

        from stature.models import ssdlite_graph_path

        core = ov.Core()
        model = core.read_model(ssdlite_graph_path(fetch=True))
        model.reshape({model.inputs[0]: [1, SIDE, SIDE, 3]})
        _CACHE.update(core=core, model=model,
                      clamps=[op for op in model.get_ordered_ops() if op.get_type_name() == "Clamp"])
    return _CACHE["core"], _CACHE["model"], _CACHE["clamps"]


class Backbone:
    def __init__(self, layer: int, parts: int = 1):
        import openvino as ov

        core, model, clamps = _layers()
        self.parts = parts
        self.channels = int(clamps[layer].outputs()[0].get_partial_shape()[1].get_length())
        sub = ov.Model([clamps[layer].output(0)], model.get_parameters(), f"layer{layer}")
        self.compiled = core.compile_model(sub, "CPU", {"INFERENCE_PRECISION_HINT": "f32", "INFERENCE_NUM_THREADS": 1})

    def describe(self, crop: np.ndarray, mask: np.ndarray) -> np.ndarray:
        h, w = crop.shape[:2]
        if h < 8 or w < 4 or mask.sum() < 20:
            return np.full(self.channels * self.parts, np.nan)
        th = int(SIDE * FILL)
        tw = max(4, min(SIDE, int(round(w * th / h))))
        x0, y0 = (SIDE - tw) // 2, (SIDE - th) // 2
        canvas = np.full((SIDE, SIDE, 3), 124, np.uint8)
        canvas[y0:y0 + th, x0:x0 + tw] = cv2.resize(crop, (tw, th), interpolation=cv2.INTER_LINEAR)
        feats = self.compiled({0: cv2.cvtColor(canvas, cv2.COLOR_BGR2RGB)[None]})[0][0]  # (C, gh, gw)
        _, gh, gw = feats.shape
        weight = np.zeros((SIDE, SIDE), np.float32)
        weight[y0:y0 + th, x0:x0 + tw] = cv2.resize(mask.astype(np.float32), (tw, th), interpolation=cv2.INTER_AREA)
        weight = cv2.resize(weight, (gw, gh), interpolation=cv2.INTER_AREA)
        edges = np.linspace(y0 * gh / SIDE, (y0 + th) * gh / SIDE, self.parts + 1)
        centres = np.arange(gh) + 0.5
        out = []
        for lo, hi in zip(edges, edges[1:]):
            band = weight * ((centres >= lo) & (centres < hi))[:, None]
            if band.sum() < 1e-3:
                band = weight
            v = np.sqrt(np.clip((feats * band[None]).sum(axis=(1, 2)) / max(float(band.sum()), 1e-6), 0, None))
            out.append(v / (np.linalg.norm(v) + 1e-9))
        return np.concatenate(out) / np.sqrt(self.parts)

    @staticmethod
    def dist(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        D = np.clip(1.0 - np.nan_to_num(X) @ np.nan_to_num(Y).T, 0.0, 2.0)
        D[~np.all(np.isfinite(X), 1)[:, None] | ~np.all(np.isfinite(Y), 1)[None, :]] = np.nan
        return D

    def spec(self):
        return self.describe, self.dist


def spec_for(name: str):
    """``backbone L`` or ``backbone L/P`` -> (describe, dist)."""
    layer, _, parts = name.split()[1].partition("/")
    return Backbone(int(layer), int(parts or 1)).spec()
