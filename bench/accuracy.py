"""Accuracy benchmark: render scenes of known geometry, calibrate from the marker video, measure
the people video with both methods (the paper's rule and the metric camera), print a table.

    python bench/accuracy.py                       # the standard catalogue (stature.synth)
    python bench/accuracy.py --set fresh --seed 7  # scenes drawn at random, never tuned on
    python bench/accuracy.py --only tilt18-720 --methods metric

Rendered videos are cached in --cache (default .cache/bench). Prints per person: truth, the
frames in which they are seen whole (inside the image, not hidden: drawn at random, some people
never are), each method's estimate and error, whether the 95 % interval covers the truth; per
scene: found, phantoms, duplicates, measuring speed (frames per second of the whole
measure_video call); in the summary, how many of the people seen whole in 10 frames or more
each method missed.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "src"))

from stature import synth  # noqa: E402
from stature.calibration import MarkerSpec, calibrate_video  # noqa: E402
from stature.camera import Camera  # noqa: E402
from stature.errors import UserError  # noqa: E402
from stature.evaluation import score_result, summarize  # noqa: E402
from stature.pipeline import MeasureOptions, measure_video  # noqa: E402


def fresh_scenes(seed: int, n: int) -> list[synth.Scene]:
    """Scenes drawn at random over the ranges the issues name: 640x480 / 1280x720, camera
    1.0-3.2 m high, tilt 0-18 deg, sometimes rolled, distorted or fading; people 1.58-1.98 m,
    standing or walking, one to three at once."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        size = (640, 480) if rng.random() < 0.6 else (1280, 720)
        focal = float(rng.uniform(0.85, 1.05) * size[0])
        height = float(rng.uniform(1.0, 3.2))
        tilt = float(rng.uniform(0, 18))
        roll = float(rng.choice([0.0, 0.0, 0.0, rng.uniform(-6, 6)]))
        dist = (float(rng.uniform(-0.28, -0.12)), 0.03, 0, 0, 0) if rng.random() < 0.25 else (0, 0, 0, 0, 0)
        cam = Camera.from_pose(size, focal, height, tilt, roll, dist=dist)
        fade = rng.random() < 0.25
        look = synth.Look(ground=str(rng.choice(["grass", "asphalt", "pavers"])), seed=int(rng.integers(1 << 30)),
                          light_start=1.0, light_end=float(rng.uniform(0.45, 0.7)) if fade else 1.0)
        people = []
        n_people = int(rng.choice([1, 2, 2, 3]))
        for j in range(n_people):
            h = float(rng.uniform(1.58, 1.98))
            fwd = float(rng.uniform(4.5, 8.0))
            if rng.random() < 0.3:
                lo, hi = synth.visible_half_width_m(cam, fwd)
                x = float(rng.uniform(lo + 0.8, hi - 0.8))
                people.append(synth.PersonSpec(h, ((fwd, x),), speed_mps=0, grey_hair=bool(rng.random() < 0.3),
                                               facing_deg=float(rng.uniform(-30, 30))))
            else:
                people.append(synth.crossing(cam, h, fwd, left_to_right=bool(rng.random() < 0.5),
                                             start_frame=int(rng.integers(0, 25)), speed_mps=float(rng.uniform(1.0, 1.5)),
                                             drift_m=float(rng.uniform(-1.5, 1.5))))
        name = f"fresh{seed}-{k}-{size[0]}-h{height:.1f}-t{tilt:.0f}" + (f"-r{roll:.0f}" if roll else "") + \
            ("-dist" if dist[0] else "") + ("-fade" if fade else "")
        out.append(synth.Scene(name, cam, people=tuple(people), people_frames=170, look=look,
                               seed=int(rng.integers(1 << 30))))
    return out


WHOLE_FRAMES = 10  # a person seen whole (not cut by the frame, not hidden) in fewer frames is not expected to be found


def frames_seen_whole(truth: dict) -> dict[int, int]:
    """Per true person id, the frames in which they are wholly inside the image and not hidden
    (the renderer's ``cut_by_edge`` and ``occluded``)."""
    out = {p["id"]: 0 for p in truth["people"]}
    for frame in truth["frames"]:
        for q in frame["people"]:
            if q.get("box_px") is not None and not q["cut_by_edge"] and not q["occluded"]:
                out[q["id"]] += 1
    return out


def rendered(scene: synth.Scene, cache: str) -> dict:
    folder = os.path.join(cache, scene.name)
    truth_path = os.path.join(folder, "truth.json")
    if os.path.exists(truth_path):
        with open(truth_path) as f:
            truth = json.load(f)
        return {"calibration": os.path.join(folder, "calibration.mp4"),
                "people": os.path.join(folder, "people.mp4"), "truth_data": truth}
    return synth.render_scene(scene, folder)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--set", choices=["standard", "fresh"], default="standard")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--n", type=int, default=8, help="number of fresh scenes")
    ap.add_argument("--only", nargs="*", default=None, help="scene names")
    ap.add_argument("--methods", nargs="*", default=["rule", "metric"], choices=["rule", "metric"])
    ap.add_argument("--cache", default=os.path.join(os.path.dirname(__file__), "..", ".cache", "bench"))
    ap.add_argument("--json", default=None, help="also write the rows here")
    args = ap.parse_args(argv)

    scenes = synth.standard_scenes() if args.set == "standard" else fresh_scenes(args.seed, args.n)
    if args.only:
        scenes = [s for s in scenes if s.name in args.only]
    marker = MarkerSpec(size_m=0.236, margin_m=0.034)
    scores = {m: [] for m in args.methods}
    rows = []
    whole_missed = {m: 0 for m in args.methods}
    n_whole = 0
    print(f"{'scene':34s} {'person':>6s} {'truth':>6s} {'whole':>5s} " + " ".join(f"{m + ' est':>10s} {'err cm':>7s} {'in95':>4s}" for m in args.methods))
    for scene in scenes:
        media = rendered(scene, args.cache)
        t0 = time.perf_counter()
        try:
            cal = calibrate_video(media["calibration"], marker)
        except UserError as err:  # a sweep the tool rightly refuses (the renderer's, not a person's fault)
            print(f"{scene.name:34s} calibration refused: {err}")
            continue
        t_cal = time.perf_counter() - t0
        truth = media["truth_data"]["people"]
        per_method, speed = {}, {}
        for m in args.methods:
            t0 = time.perf_counter()
            result = measure_video(media["people"], cal, MeasureOptions(method=m))
            speed[m] = result["frames"] / (time.perf_counter() - t0)
            if result.get("fps_source") == "walkers":  # measured twice: the rendered rate was taken for wrong
                print(f"{scene.name:34s} {m}: measured again at the walkers' {result['fps']:g} fps "
                      f"(rendered at {result['fps_read']:g})")
            per_method[m] = score_result(result, truth)
            scores[m].append(per_method[m])
        whole = frames_seen_whole(truth)
        for i, t in enumerate(truth["people"]):
            cells = []
            n_whole += whole[t["id"]] >= WHOLE_FRAMES
            for m in args.methods:
                p = per_method[m].people[i]
                if p.height_m is None:
                    whole_missed[m] += whole[t["id"]] >= WHOLE_FRAMES
                    cells.append(f"{'missed':>10s} {'':>7s} {'':>4s}")
                else:
                    cells.append(f"{p.height_m:10.3f} {100 * p.error_m:+7.1f} {('yes' if p.covered else 'NO'):>4s}")
                rows.append({"scene": scene.name, "person": t["id"], "truth_m": t["standing_height_m"], "method": m,
                             "height_m": p.height_m, "interval_m": p.interval_m, "covered": p.covered})
            print(f"{scene.name:34s} {t['id']:6d} {t['standing_height_m']:6.3f} {whole[t['id']]:5d} " + " ".join(cells))
        extras = "  ".join(f"{m}: {len(per_method[m].phantom_ids)} phantom, {len(per_method[m].duplicate_ids)} dup, "
                           f"{speed[m]:.1f} fps" for m in args.methods)
        print(f"{'':34s} calibration {t_cal:.1f} s; {extras}")
    print()
    for m in args.methods:
        s = summarize(scores[m])
        print(f"{m:7s}: found {s['found']}/{s['people']}, phantoms {s['phantoms']}, duplicates {s['duplicates']}, "
              f"MAE {100 * s['mae_m']:.2f} cm, worst {100 * s['worst_m']:.2f} cm, bias {100 * s['bias_m']:+.2f} cm, "
              f"95% interval covers {s['covered']}/{s['with_interval']}; "
              f"of the {n_whole} seen whole in {WHOLE_FRAMES}+ frames, missed {whole_missed[m]}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
