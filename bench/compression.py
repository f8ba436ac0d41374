"""Accuracy when the people video is compressed harder than our renders are: each standard
rendered scene's people video (H.264 as rendered) re-encoded as MPEG-4 part 2 (mp4v), Motion JPEG
and JPEG frames at quality 50 and 25, measured with the calibration of its own marker video, and
scored against the truth. Prints one line per scene and encoding: size, each person's error (cm),
whether the 95 % interval covers the truth, people reported.

    python bench/compression.py [SCENE ...]        # default: tilt18-720 two-crossing barrel

Session 32 (errors cm, rendered H.264 / mp4v / MJPG / JPEG q50 / q25): tilt18-720 -0.33 +0.40 /
-0.10 +0.41 / -0.19 +0.42 / +0.21 +0.48 / +0.61 +0.43; two-crossing -0.56 +0.08 / -0.39 +0.14 /
-0.28 +0.05 / +0.11 +0.10 / +1.16 +0.15; barrel +0.12 +0.17 / +0.14 +0.19 / +0.19 +0.20 / +0.39
+0.23 / +0.49 +0.34; every interval covering, 2 of 2 reported everywhere.
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile

import cv2

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(HERE, "..", "src"))

import accuracy  # noqa: E402
from stature import pipeline, synth  # noqa: E402
from stature.calibration import MarkerSpec, calibrate_video  # noqa: E402
from stature.evaluation import score_result  # noqa: E402
from stature.video import VideoSource  # noqa: E402

CACHE = os.path.join(HERE, "..", ".cache", "bench")
DEFAULT_SCENES = ("tilt18-720", "two-crossing", "barrel")


def reencoded(src: str, folder: str) -> list[tuple[str, str, float]]:
    """``(name, path, fps)`` of ``src`` re-encoded each way into ``folder`` (the original first)."""
    source = VideoSource(src)
    fps = source.info.fps
    frames = [frame for _, frame in source.frames(quiet=True)]
    out = [("rendered (H.264)", src, fps)]
    for fourcc, ext in (("mp4v", ".mp4"), ("MJPG", ".avi")):
        path = os.path.join(folder, fourcc + ext)
        writer = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*fourcc), fps, (frames[0].shape[1], frames[0].shape[0]))
        for frame in frames:
            writer.write(frame)
        writer.release()
        out.append((fourcc, path, fps))
    for quality in (50, 25):
        path = os.path.join(folder, f"jpeg{quality}")
        os.makedirs(path)
        for k, frame in enumerate(frames):
            cv2.imwrite(os.path.join(path, f"frame_{k:04d}.jpg"), frame, [cv2.IMWRITE_JPEG_QUALITY, quality])
        out.append((f"JPEG q{quality}", path, fps))
    return out


def _size_kb(path: str) -> int:
    if os.path.isdir(path):
        return sum(os.path.getsize(os.path.join(path, n)) for n in os.listdir(path)) // 1024
    return os.path.getsize(path) // 1024


def main(argv=None) -> int:
    names = (argv if argv is not None else sys.argv[1:]) or list(DEFAULT_SCENES)
    scenes = {sc.name: sc for sc in synth.standard_scenes()}
    for name in names:
        media = accuracy.rendered(scenes[name], CACHE)
        calibration = calibrate_video(media["calibration"], MarkerSpec(0.236, 0.034))
        folder = tempfile.mkdtemp(prefix="stature-compression-")
        try:
            for how, path, fps in reencoded(media["people"], folder):
                result = pipeline.measure_video(path, calibration, pipeline.MeasureOptions(method="metric"), fps=fps)
                score = score_result(result, media["truth_data"]["people"])
                errors = " ".join("missed" if p.error_m is None else f"{100 * p.error_m:+.2f}" for p in score.people)
                covered = sum(bool(p.covered) for p in score.people if p.error_m is not None)
                print(f"{name:14s} {how:17s} {_size_kb(path):6d} KB  errors cm {errors}  covered {covered}/"
                      f"{len(score.people)}  reported {len(result['people'])}", flush=True)
        finally:
            shutil.rmtree(folder, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
