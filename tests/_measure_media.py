"""Rendered people videos for the measurement tests (cached per session) and calibrations made from
their known cameras: metric from the camera itself, rules from a virtual marker's projected heights."""

from __future__ import annotations

import json
import os

import numpy as np

from stature import synth
from stature.calibration import Calibration, distance_from_bottom
from stature.camera import Camera
from stature.rules import choose_rule, fit_all_rules

MARKER_M, MARGIN_M = 0.236, 0.034


def walker_scene() -> synth.Scene:
    """One walker crossing at 5.5 m and one standing in view from the first frame (640x480)."""
    cam = Camera.from_pose((640, 480), 600, 2.0, 8.0)
    return synth.Scene("measure-test", cam, people=(
        synth.crossing(cam, 1.76, 5.5, start_frame=0, speed_mps=1.6),
        synth.PersonSpec(1.63, ((7.0, 1.6),), speed_mps=0),
    ), people_frames=75, look=synth.Look(ground="pavers", seed=21), seed=21)


def render(scene: synth.Scene, folder: str) -> tuple[str, dict]:
    path = os.path.join(folder, f"{scene.name}.mp4")
    truth_path = path + ".json"
    if not os.path.exists(truth_path):
        truth = synth.render_people_video(path, scene)
        with open(truth_path, "w", encoding="utf-8") as f:
            json.dump(truth, f)
    with open(truth_path, encoding="utf-8") as f:
        return path, json.load(f)


def rule_calibration(camera: Camera, n: int = 40) -> Calibration:
    """What a marker sweep straight ahead of the camera would give the paper's rules: Cf against
    the ground-contact distance from the frame's bottom, from 2 m to where the marker is 14 px."""
    w, h = camera.image_size
    d_px, cf = [], []
    fwd = camera.R.T @ np.array([0, 0, 1.0])
    fwd = np.array([fwd[0], fwd[1], 0]) / np.hypot(fwd[0], fwd[1])
    for dist in np.linspace(2.0, 20.0, n):
        base = camera.center * np.array([1, 1, 0]) + dist * fwd
        lo, hi = camera.project(np.stack([base + [0, 0, MARGIN_M], base + [0, 0, MARGIN_M + MARKER_M]]))
        ground = camera.project(base[None])[0]
        size_px = float(np.linalg.norm(hi - lo))
        if size_px < 14 or not (0 <= ground[1] < h):
            continue
        d_px.append(float(distance_from_bottom(ground[1], h)))
        cf.append(MARKER_M / size_px)
    d_px, cf = np.array(d_px), np.array(cf)
    rules = fit_all_rules(d_px, cf, size_m=MARKER_M)
    return Calibration((w, h), rules=rules, chosen_rule=choose_rule(rules),
                       valid_range_px=(float(d_px.min()), float(d_px.max())))
