"""Rendered people videos for the measurement tests (cached per session) and calibrations made from
their known cameras: metric from the camera itself, rules from a virtual marker's projected heights."""

from __future__ import annotations

import json
import os

import numpy as np

from stature import synth
from stature.calibration import Calibration, roll_from_verticals, rule_distance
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


def still_scene() -> synth.Scene:
    """Two people who never move, in view from the first frame: one before the wall of a camera
    1 m up (the head against the wall), one grey-haired turned away (640x480)."""
    cam = Camera.from_pose((640, 480), 620, 1.0, 3.0)
    return synth.Scene("still-test", cam, people=(
        synth.PersonSpec(1.61, ((4.5, 0.9),), speed_mps=0, facing_deg=-20),
        synth.PersonSpec(1.70, ((6.0, -1.3),), speed_mps=0, grey_hair=True, facing_deg=25),
    ), people_frames=40, look=synth.Look(ground="grass", seed=4), seed=4)


def couple_scene() -> synth.Scene:
    """A couple walking side by side towards a camera 3 m up, tilted 14 deg, 0.6 m apart (centre
    to centre): the detector boxes both as one, and each less surely; daylight between them in
    most frames (640x480)."""
    cam = Camera.from_pose((640, 480), 600, 3.0, 14.0)
    return synth.Scene("couple-test", cam, people=(
        synth.PersonSpec(1.78, ((12.0, -0.3), (4.0, -0.3)), speed_mps=1.3, start_frame=30),
        synth.PersonSpec(1.64, ((12.0, 0.3), (4.0, 0.3)), speed_mps=1.3, start_frame=30),
    ), people_frames=190, look=synth.Look(ground="asphalt", seed=8), seed=8)


def rolled_scene() -> synth.Scene:
    """A camera rolled 5 degrees and tilted 8: a walker crossing the whole view (640x480)."""
    cam = Camera.from_pose((640, 480), 600, 1.8, 8.0, roll_deg=5.0)
    return synth.Scene("rolled-test", cam, people=(
        synth.crossing(cam, 1.81, 6.0, left_to_right=False, start_frame=0, speed_mps=1.8),
    ), people_frames=60, look=synth.Look(ground="asphalt", seed=6), seed=6)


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
    """What a marker sweep over the ground in front of the camera would give the paper's rules: Cf
    against the ground-contact distance from the frame's bottom (of the frame turned level by the
    roll its sides show), from 2 m to where the marker is 14 px, zig-zagging 1 m either side."""
    w, h = camera.image_size
    fwd = camera.R.T @ np.array([0, 0, 1.0])
    fwd = np.array([fwd[0], fwd[1], 0]) / np.hypot(fwd[0], fwd[1])
    side = np.array([fwd[1], -fwd[0], 0.0])
    bases, sides = [], []
    for k, dist in enumerate(np.linspace(2.0, 20.0, n)):
        base = camera.center * np.array([1, 1, 0]) + dist * fwd + (k % 3 - 1) * side
        lo, hi = camera.project(np.stack([base + [0, 0, MARGIN_M], base + [0, 0, MARGIN_M + MARKER_M]]))
        ground = camera.project(base[None])[0]
        if np.linalg.norm(hi - lo) < 14 or not (0 <= ground[1] < h) or not (0 <= ground[0] < w):
            continue
        bases.append(base)
        sides.append((hi, lo))
    tops, bottoms = np.array([s[0] for s in sides]), np.array([s[1] for s in sides])
    roll = roll_from_verticals(tops, bottoms, (w, h))
    size_px = np.linalg.norm(tops - bottoms, axis=1)
    d_px = rule_distance(camera.project(np.array(bases)), (w, h), roll)
    cf = MARKER_M / size_px
    rules = fit_all_rules(d_px, cf, size_m=MARKER_M)
    return Calibration((w, h), rules=rules, chosen_rule=choose_rule(rules),
                       valid_range_px=(float(d_px.min()), float(d_px.max())), rule_roll_deg=roll)
