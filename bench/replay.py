"""The result stage (joins, summaries, phantoms) again on saved passes: seconds, not minutes.

Everything after the last frame (``HeightMeasurer.result``) is replayed on the measurer saved
after its pass over each video (``vtest.save``: tracks, records, meter; no detector or models),
with the working tree's code, so a change to the joins or the summaries is scored over all runs
at once. The saved passes hold the tracker's state: a change to tracking needs ``save`` again.

    python bench/replay.py save DIR     # vtest.avi 6 encodings x 4 cameras + the CCTV stand-in (~15 min)
    python bench/replay.py run DIR      # matched / reported / Spearman / offset / spread over visits / height range / who is unmatched, per run and sums (~40 s)
    python bench/replay.py run DIR --set 'R(join_gap_s=15.0)'   # the same with a setting changed first
    python bench/replay.py oracle DIR   # every track joined to the one its labelled person had before
    python bench/replay.py save DIR --rendered --jobs 2   # also the 91 rendered scenes (+ ~20 min)

``--rendered``: the standard catalogue and 8 fresh scenes of each of RENDERED_SEEDS (as
``bench/accuracy.py`` renders them, metric method), saved as ``rendered_<scene>.pkl``; ``run``
then also prints, per group (standard, fresh), people found, MAE, worst and intervals covering
(session 30: standard 23/23, MAE 0.19 cm, worst 1.1, 23/23; fresh 114/155, MAE 0.36 cm, worst
6.5, 113/114), and each person's error with ``--people``. ``--jobs``: passes run in that many
processes (each pass already keeps two cores busy part of the time: 2 jobs save ~25 %).

``oracle``: each track goes to the labelled person its boxes overlap most (IoU > 0.5); what the
joins could give with the tracks as they are (session 29: vtest.avi 448 of 456, the stand-in 99
of 114; the joins gave 480 of 570 in all).
"""

from __future__ import annotations

import argparse
import collections
import glob
import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(HERE, "..", "tests"))

import cctv  # noqa: E402
import vtest  # noqa: E402
from stature.evaluation import box_iou  # noqa: E402

LABELS = os.path.join(HERE, "..", "tests", "data", "vtest_people.json")
STAND_IN = [(seed, name) for seed in (1, 2, 3) for name in ("cctv-square", "cctv-steep")]
RENDERED_SEEDS = (43, 47, 79, 83, 89, 97, 101, 103, 107, 109)  # fresh scenes, 8 each
RENDERED_CACHE = os.path.join(HERE, "..", ".cache", "bench")


def _cameras() -> dict[str, str]:
    """``{name: CAMERA.json}``: ours and three others as wrong as a given one may be."""
    return {name.replace(" ", "-"): path for name, path in vtest.alternative_cameras()}


def _passes(rendered: bool) -> list[tuple]:
    """Every pass ``save`` makes: (kind, arguments)."""
    out = [("vtest", cam, k) for cam in _cameras() for k in range(6)]
    out += [("stand-in", seed, name) for seed, name in STAND_IN]
    if rendered:
        from stature import synth

        out += [("rendered", "standard", scene.name) for scene in synth.standard_scenes()]
        out += [("rendered", seed, k) for seed in RENDERED_SEEDS for k in range(8)]
    return out


def _save_one(job: tuple, folder: str) -> str:
    """One pass, saved into ``folder``; returns what was saved."""
    from _real_media import vtest_path
    from stature.calibration import Calibration, MarkerSpec, calibrate_video
    from stature.camera import camera_from_dict
    from stature import pipeline

    kind = job[0]
    if kind == "vtest":
        _, cam, k = job
        enc, video, fps = vtest.encodings(vtest_path())[k]
        vtest.save(vtest.run(video, None, fps, _cameras()[cam]), os.path.join(folder, f"vtest_{cam}_{k}.pkl"))
        return f"vtest.avi {cam} {enc}"
    kept = {}
    result = pipeline.HeightMeasurer.result

    def keep(self, video):
        kept["m"] = self
        return result(self, video)

    pipeline.HeightMeasurer.result = keep
    try:
        if kind == "stand-in":
            _, seed, name = job
            scene = [sc for sc in cctv.cctv_scenes(seed) if sc.name == name][0]
            video, truth, _ = cctv.rendered(scene, os.path.join(HERE, "..", ".cache", "cctv", f"s{seed}"))
            cam = camera_from_dict(truth["camera"], expect_size=tuple(truth["image_size"]))
            pipeline.measure_video(video, Calibration(tuple(truth["image_size"]), camera=cam),
                                   pipeline.MeasureOptions(method="metric"))
            tag = f"cctv_{seed}-{name}"
        else:
            import accuracy
            from stature import synth

            _, seed, which = job
            if seed == "standard":
                scene, tag = [sc for sc in synth.standard_scenes() if sc.name == which][0], f"rendered_{which}"
            else:
                scene, tag = accuracy.fresh_scenes(seed, 8)[which], f"rendered_f{seed}-{which}"
            media = accuracy.rendered(scene, RENDERED_CACHE)
            calibration = calibrate_video(media["calibration"], MarkerSpec(0.236, 0.034))
            pipeline.measure_video(media["people"], calibration, pipeline.MeasureOptions(method="metric"))
            truth = media["truth_data"]["people"]
    finally:
        pipeline.HeightMeasurer.result = result
    kept["m"].meter._height_sigma = None  # a cached closure: built again when needed
    vtest.save(kept["m"], os.path.join(folder, tag + ".pkl"))
    with open(os.path.join(folder, tag + ".truth.json"), "w", encoding="utf-8") as f:
        json.dump(truth, f)
    return tag


def save_all(folder: str, rendered: bool = False, jobs: int = 1) -> None:
    os.makedirs(folder, exist_ok=True)
    todo = _passes(rendered)
    if jobs <= 1:
        for job in todo:
            print("saved", _save_one(job, folder), flush=True)
        return
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=jobs) as pool:
        for done in pool.map(_save_one, todo, [folder] * len(todo)):
            print("saved", done, flush=True)


def _oracle_joins(measurer, truth: dict) -> dict[int, int]:
    frames = {fr["frame"]: fr["people"] for fr in truth["frames"]}
    owner = {}
    for tid, rec in measurer.recorder.people.items():
        votes = collections.Counter(p["id"] for frame, box, *_ in rec.rows for p in frames.get(frame, [])
                                    if p.get("box_px") is not None and box_iou(box, p["box_px"]) > 0.5)
        if votes:
            owner[tid] = votes.most_common(1)[0][0]
    first, joined = {}, {}
    for t in sorted((t for t in measurer.tracker.ended if t.confirmed), key=lambda t: t.first_frame):
        if t.id in owner:
            joined[t.id] = first.setdefault(owner[t.id], t.id)
    return {later: f for later, f in joined.items() if later != f}


def replay_rendered(folder: str, people: bool = False, setting: str | None = None) -> None:
    """The rendered scenes saved with ``save --rendered``: per group (standard, fresh) people
    found, MAE, worst error, intervals covering; with ``people`` each person's error."""
    from stature.evaluation import score_result

    groups = collections.defaultdict(list)  # group -> [(tag, person id, true m, error m or None, covered)]
    for path in sorted(glob.glob(os.path.join(folder, "rendered_*.pkl"))):
        tag = os.path.basename(path)[len("rendered_"):-4]
        with open(path[:-4] + ".truth.json", encoding="utf-8") as f:
            truth = json.load(f)
        measurer = vtest.load(path)
        apply_setting(measurer, setting)
        score = score_result(measurer.result(tag), truth)
        for p in score.people:
            groups["fresh" if tag.startswith("f") and tag[1].isdigit() else "standard"].append(
                (tag, p.truth_id, p.true_height_m, p.error_m, p.covered))
    for group, rows in groups.items():
        errors = [abs(e) for _, _, _, e, _ in rows if e is not None]
        if people:
            for tag, pid, true_m, e, covered in rows:
                print(f"{tag:24s} {pid} {true_m:.3f} " + ("not found" if e is None else f"{100 * e:+.2f} cm, covered {covered}"))
        if errors:
            print(f"rendered {group}: found {len(errors)}/{len(rows)}, MAE {100 * np.mean(errors):.2f} cm, worst "
                  f"{100 * max(errors):.1f} cm, intervals cover {sum(bool(c) for *_, e, c in rows if e is not None)}/{len(errors)}")


def apply_setting(measurer, setting: str | None) -> None:
    """Run ``setting`` (Python statements) on a loaded pass before its result stage: ``R(**kw)``
    replaces MeasureOptions fields, ``T`` is stature.tracker, ``P`` stature.people (their
    constants are read at call time), e.g. ``"R(join_gap_s=15.0)"`` or ``"T.JOIN_GATE = 5.0"``."""
    if not setting:
        return
    import dataclasses

    from stature import people, tracker

    def R(**kw):
        measurer.opts = dataclasses.replace(measurer.opts, **kw)

    exec(setting, {"R": R, "T": tracker, "P": people, "m": measurer, "np": np})


def replay(folder: str, oracle: bool = False, setting: str | None = None) -> None:
    with open(LABELS, encoding="utf-8") as f:
        labels = json.load(f)
    cams, sums = _cameras(), collections.defaultdict(list)
    for path in sorted(glob.glob(os.path.join(folder, "*.pkl"))):
        tag = os.path.basename(path)[:-4]
        if tag.startswith("rendered_"):
            continue
        measurer = vtest.load(path)
        apply_setting(measurer, setting)
        if tag.startswith("cctv"):
            with open(path[:-4] + ".truth.json", encoding="utf-8") as f:
                truth = json.load(f)
        else:
            truth = vtest.truth_as_rendered(labels, split_exits=True)
        if oracle:  # after result() has finished the tracks
            measurer.tracker.fragments = lambda *a, m=measurer, t=truth, **kw: _oracle_joins(m, t)
        res = measurer.result(tag)
        heights = [p["height_m"] for p in res["people"] if p["height_m"] is not None]
        span = f"heights {min(heights):.3f}-{max(heights):.3f} m" if heights else "no heights"
        if tag.startswith("cctv"):
            s = cctv.score(res, truth)
            matched, reported = s["matched"], s["reported"]
            line = f"MAE {100 * (s['mae_m'] or 0):.1f} cm, Spearman {s['spearman']:.2f}; {span}"
            group = "stand-in"
        else:
            group = tag.split("_")[1]
            rep = vtest.identity_report(res, labels).splitlines()
            matched = int(rep[1].split(" of the 19")[0].rsplit(", ", 1)[1])
            reported = int(rep[1].split(" people reported")[0].rsplit("; ", 1)[1])
            missed = [r.split()[0] for r in rep[3:] if r.endswith("UNMATCHED")]
            visits = vtest.visits_report(res, labels, cams[group]).split(": ", 1)[-1]
            line = (vtest.box_height_report(res, labels, cams[group]).split(": ", 1)[-1]
                    + f"; over visits {visits.split(' about their mean ')[-1]}; {span}; unmatched {' '.join(missed) or 'none'}")
        sums[group].append((matched, reported, bool(heights) and 1.5 <= min(heights) and max(heights) <= 2.0))
        print(f"{tag:28s} matched {matched:2d}, reported {reported:2d}; {line}", flush=True)
    for group, runs in sums.items():
        print(f"{group}: matched {sum(m for m, _, _ in runs)} ({' '.join(str(m) for m, _, _ in runs)}), "
              f"runs with 17 or more {sum(m >= 17 for m, _, _ in runs)}, reported at most {max(r for _, r, _ in runs)}, "
              f"runs with every height in 1.5-2.0 m {sum(ok for *_, ok in runs)} of {len(runs)}")
    print("all: matched", sum(m for runs in sums.values() for m, _, _ in runs))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("what", choices=("save", "run", "oracle"))
    ap.add_argument("folder")
    ap.add_argument("--rendered", action="store_true", help="save: also the 91 rendered scenes")
    ap.add_argument("--jobs", type=int, default=1, help="save: passes in this many processes")
    ap.add_argument("--people", action="store_true", help="run: each rendered person's error")
    ap.add_argument("--set", dest="setting", metavar="STATEMENTS",
                    help="run: Python run on each pass first, e.g. 'R(join_gap_s=15.0)' or 'T.JOIN_GATE = 5.0' "
                         "(R: MeasureOptions fields, T: stature.tracker, P: stature.people)")
    args = ap.parse_args(argv)
    if args.what == "save":
        save_all(args.folder, rendered=args.rendered, jobs=args.jobs)
    else:
        replay(args.folder, oracle=args.what == "oracle", setting=args.setting)
        if args.what == "run":
            replay_rendered(args.folder, people=args.people, setting=args.setting)
    return 0


if __name__ == "__main__":
    sys.exit(main())
