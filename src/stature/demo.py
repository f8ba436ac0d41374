"""`stature demo`: render a calibration video and a people video of known geometry, calibrate,
measure with both methods, and print each person's height next to the truth."""

from __future__ import annotations

import os
import sys
import time

from . import synth
from .calibration import MarkerSpec, calibrate_video
from .camera import Camera
from .evaluation import score_result
from .pipeline import MeasureOptions, measure_video


def demo_scene() -> synth.Scene:
    """A camera 2.3 m up, tilted 12 deg down: one person walks across, one walks in and stands."""
    cam = Camera.from_pose((640, 480), 600, 2.3, 12.0)
    return synth.Scene(
        "demo", cam,
        people=(synth.crossing(cam, 1.83, 6.0, start_frame=0, speed_mps=1.3),
                synth.PersonSpec(1.66, ((8.0, -4.0), (5.0, -0.8)), speed_mps=1.1, start_frame=15, stay_at_end=True)),
        people_frames=160, look=synth.Look(ground="pavers", seed=21), seed=21,
        notes="demo: 12 deg tilt, a walker and a person who walks in and stands")


def run_demo(out_dir: str, quiet: bool = False) -> int:
    os.makedirs(out_dir, exist_ok=True)
    say = (lambda *a: None) if quiet else (lambda *a: print(*a, file=sys.stderr))
    scene = demo_scene()
    say(f"stature demo: rendering {scene.name} (calibration + people videos) into {out_dir} ...")
    media = synth.render_scene(scene, out_dir)
    marker = MarkerSpec(size_m=scene.marker.size_m, margin_m=scene.marker.margin_m,
                        dictionary=scene.marker.dictionary)
    say("calibrating from the marker video ...")
    t0 = time.perf_counter()
    cal = calibrate_video(media["calibration"], marker, quiet=quiet)
    cal_path = os.path.join(out_dir, "CAL.json")
    cal.save(cal_path)
    say(f"  wrote {cal_path} ({time.perf_counter() - t0:.1f} s)")
    truth = media["truth_data"]["people"]
    scores = {}
    for method in ("rule", "metric"):
        say(f"measuring with the {method} method ...")
        t0 = time.perf_counter()
        result = measure_video(media["people"], cal, MeasureOptions(method=method), quiet=quiet,
                               csv_path=os.path.join(out_dir, f"frames-{method}.csv"))
        from .files import write_json_atomic

        write_json_atomic(os.path.join(out_dir, f"RESULT-{method}.json"), result)
        say(f"  {result['frames']} frames in {time.perf_counter() - t0:.1f} s")
        scores[method] = score_result(result, truth)

    cam = cal.camera
    if cam is not None:
        a = cam.angles_deg()
        print(f"camera from the marker: height {cam.height_m:.3f} m (true {scene.camera.height_m:.3f}), "
              f"pitch {a['pitch_deg']:.2f} deg (true {scene.camera.angles_deg()['pitch_deg']:.2f}), "
              f"focal {cam.focal_px:.1f} px (true {scene.camera.focal_px:.1f})")
    print(f"{'person':>6s} {'true m':>7s} | {'rule m':>7s} {'err cm':>7s} | {'metric m':>8s} {'95% interval':>15s} {'err cm':>7s}")
    for i, t in enumerate(truth["people"]):
        r, m = scores["rule"].people[i], scores["metric"].people[i]
        rule = f"{r.height_m:7.3f} {100 * r.error_m:+7.1f}" if r.height_m is not None else f"{'missed':>15s}"
        metric = (f"{m.height_m:8.3f} [{m.interval_m[0]:.3f}, {m.interval_m[1]:.3f}] {100 * m.error_m:+7.1f}"
                  if m.height_m is not None else f"{'missed':>32s}")
        print(f"{t['id']:6d} {t['standing_height_m']:7.3f} | {rule} | {metric}")
    extra = sum(len(s.phantom_ids) for s in scores.values())
    if extra:
        print(f"({extra} reported people matched no true person)")
    return 0
