"""Accuracy on people videos worse than our renders: each standard rendered scene's people video
(H.264 as rendered) re-encoded as MPEG-4 part 2 (mp4v), Motion JPEG and JPEG frames at quality 50
and 25, with only every 2nd or 3rd frame kept (12.5 and 8.3 fps: CCTV often records at 6-12),
shrunk to 0.5 and 0.35 of its size (its marker video too: people 60-125 px tall, as on CCTV), with
sensor noise (sigma 6 grey levels) or a 1 px blur added, or both videos blurred in linear light
through a tone curve, measured with the calibration of its own marker video and scored against
the truth. Prints one
line per scene and variant: size, each person's error (cm), intervals covering the truth, people
reported.

    python bench/degraded.py [SCENE ...]        # default: tilt18-720 two-crossing barrel present-from-frame-0 (~20 min)

Session 32 (errors cm, as rendered / mp4v / MJPG / JPEG q50 / q25): tilt18-720 -0.33 +0.40 /
-0.10 +0.41 / -0.19 +0.42 / +0.21 +0.48 / +0.61 +0.43; two-crossing -0.56 +0.08 / -0.39 +0.14 /
-0.28 +0.05 / +0.11 +0.10 / +1.16 +0.15; barrel +0.12 +0.17 / +0.14 +0.19 / +0.19 +0.20 / +0.39
+0.23 / +0.49 +0.34; present-from-frame-0 +0.07 +0.06 / +0.05 +0.11 / +0.07 +0.12 / +0.13 +0.21 /
+0.21 +2.45 (its walker at quality 25: blocks and ringing fitted as a 6.4 cm gait dip, the peaks
high, not covered); every other interval covering, 2 of 2 reported everywhere. 12.5 / 8.3 fps:
tilt18-720 -0.44 +0.00 / +0.28 +0.16, two-crossing -0.21 +0.04 / +0.57 +0.09, barrel +0.33 +0.23 /
+0.10 +0.22, present-from-frame-0 -0.01 +0.17 / +0.52 -0.00, all covering. 0.5x / 0.35x size:
tilt18-720 +0.02 +0.01 / +1.00 +0.66, two-crossing -0.17 +0.84 / +0.88 +2.18, barrel +0.53 +0.45 /
+3.03 +3.84, present-from-frame-0 +0.25 +0.67 / +1.89 +3.17, all covering (barrel and
present-from-frame-0 at 0.35x read +13.7 +22.7 and +8.6 +20.8, none covering, until the marker
frames whose edge fit failed were left out where 10 others were fitted). With the true camera instead
(scaled): 0.5x / 0.35x barrel +0.34 -0.22 / +0.46 +0.39, present-from-frame-0 +0.06 +0.17 / +0.02
+0.83, two-crossing -0.44 +0.07 / +0.01 +0.70: people 60-90 px tall are measured within 0.9 cm;
the rest is the calibration from 8-11 px markers. Noise of sigma 6 grey levels
/ a 1 px Gaussian blur: tilt18-720 -0.22 +0.43 / +0.15 +0.80, two-crossing -0.63 +0.06 / +0.08 +0.79,
barrel +0.16 +0.19 / +0.62 +0.19, present-from-frame-0 +0.06 +0.02 / +0.74 +0.85, all covering (a
blur spreads the outline: heights up by up to 0.8 cm). At 8.3 fps a walker
seen in 13 usable frames (about 5 a step) had no step rhythm to fit and read half a gait dip
short, -1.9 cm, not covered (present-from-frame-0; tilt18-720 -1.5): `stats.with_unresolved_gait`
since (-0.0 and +0.3).

Session 33 (the marker's edges kept to its white border, `markers._white_reach`): every figure the
same within 0.1 cm but tilt18-720 at 0.35x (+1.09 -0.05, was +1.00 +0.66) and two-crossing at
0.35x (+0.89 +2.24); present-from-frame-0's walker at quality 25 +2.43, still not covered.

Session 34: both videos blurred 0.8 px in linear light through gamma 2.2 ("linear blur"; the
marker's tone curve found and taken back, ``tone``, gamma 1.52-1.67): tilt18-720 +0.22 +0.93,
two-crossing +0.36 +1.00, barrel +0.92 +0.71, present-from-frame-0 +0.99 +1.10, all covering
(without taking the curve back: +3.23 +4.92, +3.80 +6.04, +4.04 +3.83, +4.47 +4.97; the people
video's blur alone adds ~+0.3 cm, as the grey-level blur above).
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile

import cv2
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(HERE, "..", "src"))

import accuracy  # noqa: E402
from stature import pipeline, synth  # noqa: E402
from stature.calibration import Calibration, MarkerSpec, calibrate_video  # noqa: E402
from stature.camera import Camera  # noqa: E402
from stature.evaluation import score_result  # noqa: E402
from stature.video import VideoSource  # noqa: E402

CACHE = os.path.join(HERE, "..", ".cache", "bench")
DEFAULT_SCENES = ("tilt18-720", "two-crossing", "barrel", "present-from-frame-0")


SCALES = (0.5, 0.35)  # frames shrunk so (the marker video too): people 60-125 px tall, as on CCTV
NOISE_SIGMA = 6.0  # grey levels of sensor noise added (the renders have 2)
BLUR_SIGMA = 1.0  # px of Gaussian blur (defocus, a soft lens)
LINEAR_BLUR_SIGMA, TONE_GAMMA = 0.8, 2.2  # a blur in linear light through a tone curve: marker and people videos


def linear_light_blur(frame: np.ndarray) -> np.ndarray:
    """``frame`` blurred by LINEAR_BLUR_SIGMA px in linear light, as a lens blurs, then through the
    tone curve ``linear ** (1 / TONE_GAMMA)``."""
    linear = cv2.GaussianBlur((frame.astype(np.float32) / 255) ** TONE_GAMMA, (0, 0), LINEAR_BLUR_SIGMA)
    return np.clip(255 * linear ** (1 / TONE_GAMMA) + 0.5, 0, 255).astype(np.uint8)


def changed(src: str, path: str, change) -> float:
    """``src`` with ``change`` applied to every frame, as MJPG at ``path``; returns its frame rate."""
    source, writer = VideoSource(src), None
    for _, frame in source.frames(quiet=True):
        frame = change(frame)
        if writer is None:
            writer = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"MJPG"), source.info.fps, (frame.shape[1], frame.shape[0]))
        writer.write(frame)
    writer.release()
    return source.info.fps


def shrunk(src: str, path: str, scale: float) -> float:
    """``src`` with its frames ``scale`` times the size (area interpolation), as MJPG at ``path``;
    returns its frame rate."""
    return changed(src, path, lambda f: cv2.resize(f, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA))


def degraded(src: str, folder: str) -> list[tuple[str, str, float, int, float]]:
    """``(name, path, fps, step, scale)`` of ``src`` re-encoded each way into ``folder`` (the
    original first), with every ``step``-th frame only (the frame ``k * step`` of ``src`` is
    ``k``), and shrunk ``scale`` times (SCALES)."""
    source = VideoSource(src)
    fps = source.info.fps
    frames = [frame for _, frame in source.frames(quiet=True)]
    out = [("rendered (H.264)", src, fps, 1, 1.0)]
    for fourcc, ext in (("mp4v", ".mp4"), ("MJPG", ".avi")):
        path = os.path.join(folder, fourcc + ext)
        writer = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*fourcc), fps, (frames[0].shape[1], frames[0].shape[0]))
        for frame in frames:
            writer.write(frame)
        writer.release()
        out.append((fourcc, path, fps, 1, 1.0))
    for quality in (50, 25):
        path = os.path.join(folder, f"jpeg{quality}")
        os.makedirs(path)
        for k, frame in enumerate(frames):
            cv2.imwrite(os.path.join(path, f"frame_{k:04d}.jpg"), frame, [cv2.IMWRITE_JPEG_QUALITY, quality])
        out.append((f"JPEG q{quality}", path, fps, 1, 1.0))
    for step in (2, 3):
        path = os.path.join(folder, f"every{step}.avi")
        writer = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"MJPG"), fps / step, (frames[0].shape[1], frames[0].shape[0]))
        for frame in frames[::step]:
            writer.write(frame)
        writer.release()
        out.append((f"{fps / step:.1f} fps (MJPG)", path, fps / step, step, 1.0))
    for scale in SCALES:
        path = os.path.join(folder, f"x{scale}.avi")
        out.append((f"{scale:g}x size (MJPG)", path, shrunk(src, path, scale), 1, scale))
    rng = np.random.default_rng(0)
    for how, change in ((f"noise sigma {NOISE_SIGMA:g}", lambda f: np.clip(f + rng.normal(0, NOISE_SIGMA, f.shape), 0, 255)),
                        (f"blur sigma {BLUR_SIGMA:g} px", lambda f: cv2.GaussianBlur(f, (0, 0), BLUR_SIGMA))):
        path = os.path.join(folder, how.replace(" ", "_") + ".avi")
        writer = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"MJPG"), fps, (frames[0].shape[1], frames[0].shape[0]))
        for frame in frames:
            writer.write(change(frame.astype(np.float32)).astype(np.uint8))
        writer.release()
        out.append((how, path, fps, 1, 1.0))
    return out


def _truth_of(truth: dict, step: int, scale: float) -> dict:
    """The truth of a video of every ``step``-th frame, shrunk ``scale`` times (boxes scaled)."""
    def person(p):
        return dict(p, box_px=[v * scale for v in p["box_px"]]) if p.get("box_px") is not None else p

    frames = [dict(f, frame=f["frame"] // step, people=[person(p) for p in f["people"]])
              for f in truth["frames"] if f["frame"] % step == 0]
    return dict(truth, frames=frames, fps=truth.get("fps", 25.0) / step)


def scaled_camera(camera: Camera, scale: float) -> Camera:
    """``camera`` seeing the frames shrunk ``scale`` times (pixel centres: x' = (x + 0.5) s - 0.5)."""
    K = camera.K.copy()
    K[0, 0] *= scale
    K[1, 1] *= scale
    K[0, 2] = (K[0, 2] + 0.5) * scale - 0.5
    K[1, 2] = (K[1, 2] + 0.5) * scale - 0.5
    size = (round(camera.image_size[0] * scale), round(camera.image_size[1] * scale))
    return Camera(size, K, camera.dist, camera.rvec, camera.tvec)


def _size_kb(path: str) -> int:
    if os.path.isdir(path):
        return sum(os.path.getsize(os.path.join(path, n)) for n in os.listdir(path)) // 1024
    return os.path.getsize(path) // 1024


def main(argv=None) -> int:
    names = (argv if argv is not None else sys.argv[1:]) or list(DEFAULT_SCENES)
    scenes = {sc.name: sc for sc in synth.standard_scenes()}
    for name in names:
        media = accuracy.rendered(scenes[name], CACHE)
        folder = tempfile.mkdtemp(prefix="stature-degraded-")
        calibrations = {1.0: calibrate_video(media["calibration"], MarkerSpec(0.236, 0.034))}
        for scale in SCALES:  # the marker video shrunk as the people video is
            path = os.path.join(folder, f"marker-x{scale}.avi")
            shrunk(media["calibration"], path, scale)
            calibrations[scale] = calibrate_video(path, MarkerSpec(0.236, 0.034))
        try:
            variants = degraded(media["people"], folder)
            # a lens's blur in linear light through a tone curve, in both videos (the marker's taken back: ``tone``)
            changed(media["calibration"], os.path.join(folder, "marker-linear.avi"), linear_light_blur)
            calibrations["linear"] = calibrate_video(os.path.join(folder, "marker-linear.avi"), MarkerSpec(0.236, 0.034))
            path = os.path.join(folder, "linear.avi")
            variants.append((f"linear blur {LINEAR_BLUR_SIGMA:g} px", path, changed(media["people"], path, linear_light_blur),
                             1, "linear"))
            for how, path, fps, step, scale in variants:
                ways = [("", calibrations[scale])]
                if scale not in (1.0, "linear"):  # and with the true camera: the calibration's part apart from the measuring's
                    camera = scaled_camera(scenes[name].camera, scale)
                    ways.append((", true camera", Calibration(camera.image_size, camera=camera)))
                for also, calibration in ways:
                    result = pipeline.measure_video(path, calibration, pipeline.MeasureOptions(method="metric"), fps=fps)
                    score = score_result(result, _truth_of(media["truth_data"]["people"], step,
                                                           1.0 if scale == "linear" else scale))
                    errors = " ".join("missed" if p.error_m is None else f"{100 * p.error_m:+.2f}" for p in score.people)
                    covered = sum(bool(p.covered) for p in score.people if p.error_m is not None)
                    print(f"{name:14s} {how + also:17s} {_size_kb(path):6d} KB  errors cm {errors}  covered {covered}/"
                          f"{len(score.people)}  reported {len(result['people'])}", flush=True)
        finally:
            shutil.rmtree(folder, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
