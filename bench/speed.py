"""Speed benchmark: whole `stature measure` processes, timed from outside (start-up included), on
long rendered videos with a dozen people crossing one or two at a time.

    python bench/speed.py                      # 640x480 (1500 frames) and 1280x720 (750 frames)
    python bench/speed.py --sizes 640 --repeat 3
    python bench/speed.py --configs default    # only the default configuration

For each size, one process per configuration on the same video:

- ``decode``: this script's ``--decode VIDEO`` mode, a process that only decodes every frame (the
  ceiling: no measuring pipeline is faster than reading the video);
- ``paper``: ``stature measure --paper`` (the detector on every full frame, as in the paper);
- ``default``: ``stature measure`` as a user runs it.

Prints frames per second of the whole process, the ratio to decode-only, peak resident memory of
the process (``os.wait4``'s rusage), and the heights against the rendered truth (people found,
MAE, worst error; then each person's true and estimated heights). Renders and calibrations are cached under --cache (default .cache/speed); the
marker calibration video of each scene is rendered and calibrated once with `stature calibrate`.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
SRC = os.path.join(HERE, "..", "src")
sys.path.insert(0, SRC)

from stature import synth  # noqa: E402
from stature.camera import Camera  # noqa: E402

HEIGHTS = (1.62, 1.78, 1.91, 1.55, 1.70, 1.84, 1.66, 1.97, 1.73, 1.59, 1.88, 1.75)
MARKER_ARGS = ("--marker-size", "0.236", "--marker-margin", "0.034")


# ---------------------------------------------------------------------- the long scenes
def _leaves_at(camera: Camera, spec: synth.PersonSpec, fps: float) -> int:
    """The frame after which a walker has finished their path (and is gone)."""
    fwd_right = np.asarray(spec.waypoints, float)
    length = float(np.sum(np.linalg.norm(np.diff(fwd_right, axis=0), axis=1)))
    return spec.start_frame + int(np.ceil(length / spec.speed_mps * fps))


def speed_scene(width: int) -> synth.Scene:
    """640: 1500 frames, 12 people in 8 groups (singles and crossing pairs) one group after the
    other; 1280: 750 frames, the same 12 people in 6 crossing pairs."""
    if width == 640:
        cam = Camera.from_pose((640, 480), 600, 2.2, 8.0)
        n_frames, groups = 1500, (1, 2, 1, 2, 1, 2, 1, 2)
        depths, overlap, fastest = (5.0, 7.0), -30, 1.5
    elif width == 1280:
        cam = Camera.from_pose((1280, 720), 1500, 2.6, 17.0)
        n_frames, groups = 750, (2, 2, 2, 2, 2, 2)
        depths, overlap, fastest = (5.5, 7.0), 20, 1.6
    else:
        raise ValueError(f"no speed scene for width {width} (640 or 1280)")
    fps, people, start, k = 25.0, [], 0, 0
    for g, size in enumerate(groups):
        ends = []
        for j in range(size):
            spec = synth.crossing(cam, HEIGHTS[k], depths[j], left_to_right=(g + j) % 2 == 0,
                                  start_frame=start + 6 * j, speed_mps=fastest - 0.1 * ((k * 7) % 4),
                                  drift_m=(0.8, -0.6, 0.0)[k % 3], margin_m=0.5, grey_hair=k == 5)
            people.append(spec)
            ends.append(_leaves_at(cam, spec, fps))
            k += 1
        start = max(ends) - overlap
    if start + overlap > n_frames:
        raise AssertionError(f"the {width} speed scene's people need {start + overlap} frames, it has {n_frames}")
    name = f"speed-{width}x{cam.image_size[1]}-{n_frames}"
    return synth.Scene(name, cam, fps=fps, people=tuple(people), people_frames=n_frames,
                       look=synth.Look(ground="pavers" if width == 640 else "asphalt", seed=21 + width), seed=21 + width,
                       notes="a dozen people crossing one or two at a time")


def prepare(scene: synth.Scene, cache: str) -> dict:
    """The scene's people video, truth and CAL.json (rendered and calibrated once, then cached)."""
    folder = os.path.join(cache, scene.name)
    truth_path = os.path.join(folder, "truth.json")
    if not os.path.exists(truth_path):
        print(f"rendering {scene.name} ({scene.people_frames} frames) into {folder} ...", file=sys.stderr)
        synth.render_scene(scene, folder)
    cal_path = os.path.join(folder, "cal.json")
    if not os.path.exists(cal_path):
        subprocess.run(_stature("calibrate", os.path.join(folder, "calibration.mp4"), *MARKER_ARGS,
                                "--output", cal_path, "--quiet"), check=True, env=_env(), stdout=subprocess.DEVNULL)
    with open(truth_path) as f:
        truth = json.load(f)
    return {"video": os.path.join(folder, "people.mp4"), "calibration": cal_path, "truth": truth["people"],
            "folder": folder}


# ---------------------------------------------------------------------- timed processes
def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.path.abspath(SRC) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    return env


def _stature(*args: str) -> list[str]:
    return [sys.executable, "-m", "stature", *args]


def timed(cmd: list[str]) -> tuple[float, float]:
    """Run a process to its end; (wall seconds, peak resident MB of that process)."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    err = proc.stderr.read().decode(errors="replace")
    proc.stderr.close()
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {proc.returncode}: {err.strip()[-2000:]}")
    return wall, usage.ru_maxrss / 1024.0  # ru_maxrss is in KiB on Linux


def decode_only(path: str) -> int:
    """Decode every frame of the video (the ``decode`` configuration's process)."""
    from stature.video import VideoSource

    n = 0
    for _ in VideoSource(path).frames(quiet=True):
        n += 1
    return n


CONFIGS = {
    "decode": lambda media, out: [sys.executable, os.path.abspath(__file__), "--decode", media["video"]],
    "paper": lambda media, out: _stature("measure", media["video"], "-c", media["calibration"], "-o", out,
                                         "--method", "metric", "--paper", "--quiet"),
    "default": lambda media, out: _stature("measure", media["video"], "-c", media["calibration"], "-o", out,
                                           "--method", "metric", "--quiet"),
}


def accuracy(result_path: str, truth: dict) -> dict:
    from stature.evaluation import score_result

    with open(result_path) as f:
        result = json.load(f)
    score = score_result(result, truth)
    errors = np.array(score.abs_errors_m)
    return {"people": len(score.people), "found": score.found, "phantoms": len(score.phantom_ids),
            "duplicates": len(score.duplicate_ids), "mae_cm": 100 * float(errors.mean()) if len(errors) else None,
            "worst_cm": 100 * float(errors.max()) if len(errors) else None,
            "errors_cm": [None if p.error_m is None else round(100 * p.error_m, 2) for p in score.people],
            "heights_m": [p.height_m for p in score.people], "truth_m": [p.true_height_m for p in score.people],
            "frames": result["frames"]}


def heights_table(rows: list[dict]) -> str:
    """Per person of each video: the true height and each configuration's estimate (cm)."""
    lines = []
    for video in dict.fromkeys(r["video"] for r in rows):
        measured = [r for r in rows if r["video"] == video and r["accuracy"]]
        if not measured:
            continue
        lines.append(f"{video}: height cm, truth / " + " / ".join(r["config"] for r in measured))
        for k, truth in enumerate(measured[0]["accuracy"]["truth_m"]):
            cells = ["missed" if r["accuracy"]["heights_m"][k] is None else f"{100 * r['accuracy']['heights_m'][k]:.1f}"
                     for r in measured]
            lines.append(f"  person {k:2d}: {100 * truth:.1f} / " + " / ".join(cells))
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--decode", metavar="VIDEO", help=argparse.SUPPRESS)
    ap.add_argument("--sizes", nargs="*", type=int, default=[640, 1280], help="frame widths: 640 and/or 1280")
    ap.add_argument("--configs", nargs="*", default=list(CONFIGS), choices=list(CONFIGS))
    ap.add_argument("--repeat", type=int, default=1, help="runs of each configuration (the best is shown)")
    ap.add_argument("--cache", default=os.path.join(HERE, "..", ".cache", "speed"))
    ap.add_argument("--json", default=None, help="also write the rows here")
    args = ap.parse_args(argv)
    if args.decode:
        decode_only(args.decode)
        return 0

    rows = []
    print(f"load average at start: {os.getloadavg()[0]:.2f} (on {os.cpu_count()} CPUs)")
    print(f"{'video':22s} {'config':8s} {'frames':>6s} {'wall s':>7s} {'FPS':>6s} {'x decode':>8s} "
          f"{'peak MB':>8s} {'found':>6s} {'MAE cm':>7s} {'worst':>6s}")
    for width in args.sizes:
        scene = speed_scene(width)
        media = prepare(scene, args.cache)
        decode_fps = None
        for name in args.configs:
            out = os.path.join(media["folder"], f"result-{name}.json")
            best = None
            for _ in range(max(1, args.repeat)):
                wall, rss = timed(CONFIGS[name](media, out))
                if best is None or wall < best[0]:
                    best = (wall, rss)
            wall, rss = best
            fps = scene.people_frames / wall
            if name == "decode":
                decode_fps = fps
            acc = accuracy(out, media["truth"]) if name != "decode" else None
            ratio = f"{fps / decode_fps:8.2f}" if decode_fps else f"{'':8s}"
            cells = (f"{acc['found']:>3d}/{acc['people']:<2d} {acc['mae_cm']:7.2f} {acc['worst_cm']:6.2f}"
                     if acc and acc["mae_cm"] is not None else "")
            print(f"{scene.name:22s} {name:8s} {scene.people_frames:6d} {wall:7.1f} {fps:6.1f} {ratio} {rss:8.0f} {cells}",
                  flush=True)
            rows.append({"video": scene.name, "config": name, "frames": scene.people_frames, "wall_s": wall,
                         "fps": fps, "ratio_to_decode": fps / decode_fps if decode_fps else None, "peak_rss_mb": rss,
                         "load_avg_1m": os.getloadavg()[0], "accuracy": acc})
    print(f"load average at end: {os.getloadavg()[0]:.2f}")
    print(heights_table(rows))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
