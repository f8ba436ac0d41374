"""Rendered calibration videos (session-cached) and their truth, for the calibration tests."""

from __future__ import annotations

import numpy as np
import pytest

from stature import synth
from stature.camera import Camera, camera_from_dict

SIZE_M, MARGIN_M = 0.236, 0.034

# name -> (camera, on_floor, frames); the tilts the calibration must handle (issue 3), roll, barrel
# distortion, a marker lying on the floor (seen wholly and large enough in fewer frames)
SCENES = {
    "level": (dict(image_size=(640, 480), focal_px=560, camera_height_m=1.6, pitch_deg=0.0), False, 50),
    "tilt10": (dict(image_size=(640, 480), focal_px=600, camera_height_m=2.5, pitch_deg=10.0, roll_deg=2.0), False, 50),
    "tilt18": (dict(image_size=(640, 480), focal_px=600, camera_height_m=3.0, pitch_deg=18.0, roll_deg=-3.0,
                    dist=(-0.25, 0.06, 0, 0, 0)), False, 50),
    "floor": (dict(image_size=(640, 480), focal_px=600, camera_height_m=2.5, pitch_deg=25.0), True, 70),
}


class MediaCache:
    def __init__(self, folder):
        self.folder = folder
        self.cache = {}

    def scene(self, name: str):
        """(video path, truth dict, true Camera) of a rendered marker sweep."""
        key = name
        if key not in self.cache:
            spec, on_floor, n_frames = SCENES[name]
            cam = Camera.from_pose(**spec)
            path = self.folder / f"{name}-{n_frames}.mp4"
            truth = synth.render_marker_video(str(path), cam, SIZE_M, MARGIN_M, n_frames=n_frames,
                                              on_floor=on_floor, seed=3)
            self.cache[key] = (path, truth, cam)
        return self.cache[key]

    def frames_video(self, name: str, frames, fps: float = 25.0):
        """Write BGR frames to an H.264 video; returns its path."""
        path = self.folder / f"{name}.mp4"
        h, w = frames[0].shape[:2]
        with synth.VideoWriter(str(path), (w, h), fps) as vw:
            for f in frames:
                vw.write(np.ascontiguousarray(f))
        return path


@pytest.fixture(scope="session")
def media(tmp_path_factory):
    return MediaCache(tmp_path_factory.mktemp("calib-media"))


def true_corners(truth: dict) -> dict[int, np.ndarray]:
    return {r["frame"]: np.array(r["corners_px"], float) for r in truth["frames"] if r["in_frame"]}


def person_height_errors(truth_cam: Camera, solved: Camera, dmin: float, dmax: float, height: float = 1.8,
                         n: int = 800) -> np.ndarray:
    """Height errors (m) of people of ``height`` standing anywhere in view within the swept ground
    distances: true head/sole pixels (truth camera) measured with the solved camera."""
    w, h = truth_cam.image_size
    rng = np.random.default_rng(5)
    sole = np.c_[rng.uniform(0, w - 1, n), rng.uniform(0, h - 1, n)]
    feet = truth_cam.ground_points(sole)
    dist = np.hypot(*(feet[:, :2] - truth_cam.center[:2]).T)
    ok = np.isfinite(dist) & (dist >= dmin) & (dist <= dmax)
    head = truth_cam.project(feet[ok] + [0, 0, height])
    inside = np.all((head >= 0) & (head <= [w - 1, h - 1]), axis=1)
    return solved.heights(head[inside], sole[ok][inside]) - height


def swept_range_m(truth: dict) -> tuple[float, float]:
    d = [r["ground_distance_m"] for r in truth["frames"] if r["in_frame"]]
    return min(d), max(d)


__all__ = ["media", "MediaCache", "SCENES", "SIZE_M", "MARGIN_M", "true_corners", "person_height_errors",
           "swept_range_m", "camera_from_dict"]
