"""The result stage (joins, summaries, phantoms) again on saved passes: seconds, not minutes.

Everything after the last frame (``HeightMeasurer.result``) is replayed on the measurer saved
after its pass over each video (``vtest.save``: tracks, records, meter; no detector or models),
with the working tree's code, so a change to the joins or the summaries is scored over all runs
at once. The saved passes hold the tracker's state: a change to tracking needs ``save`` again.

    python bench/replay.py save DIR     # vtest.avi 6 encodings x 4 cameras + the CCTV stand-in (~15 min)
    python bench/replay.py run DIR      # matched / reported / Spearman / offset per run and sums (~40 s)
    python bench/replay.py oracle DIR   # every track joined to the one its labelled person had before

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

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(HERE, "..", "tests"))

import cctv  # noqa: E402
import vtest  # noqa: E402
from stature.evaluation import box_iou  # noqa: E402

LABELS = os.path.join(HERE, "..", "tests", "data", "vtest_people.json")
STAND_IN = [(seed, name) for seed in (1, 2, 3) for name in ("cctv-square", "cctv-steep")]


def _cameras() -> dict[str, str]:
    """``{name: CAMERA.json}``: ours and three others as wrong as a given one may be."""
    return {name.replace(" ", "-"): path for name, path in vtest.alternative_cameras()}


def save_all(folder: str) -> None:
    from _real_media import vtest_path
    from stature.calibration import Calibration
    from stature.camera import camera_from_dict
    from stature import pipeline

    os.makedirs(folder, exist_ok=True)
    for cam, path in _cameras().items():
        for k, (enc, video, fps) in enumerate(vtest.encodings(vtest_path())):
            vtest.save(vtest.run(video, None, fps, path), os.path.join(folder, f"vtest_{cam}_{k}.pkl"))
            print("saved", cam, enc, flush=True)
    kept = {}
    result = pipeline.HeightMeasurer.result

    def keep(self, video):
        kept["m"] = self
        return result(self, video)

    pipeline.HeightMeasurer.result = keep
    for seed, name in STAND_IN:
        scene = [s for s in cctv.cctv_scenes(seed) if s.name == name][0]
        video, truth, _ = cctv.rendered(scene, os.path.join(HERE, "..", ".cache", "cctv", f"s{seed}"))
        cam = camera_from_dict(truth["camera"], expect_size=tuple(truth["image_size"]))
        pipeline.measure_video(video, Calibration(tuple(truth["image_size"]), camera=cam),
                               pipeline.MeasureOptions(method="metric"))
        kept["m"].meter._height_sigma = None  # a cached closure: built again when needed
        vtest.save(kept["m"], os.path.join(folder, f"cctv_{seed}-{name}.pkl"))
        with open(os.path.join(folder, f"cctv_{seed}-{name}.truth.json"), "w", encoding="utf-8") as f:
            json.dump(truth, f)
        print("saved stand-in", seed, name, flush=True)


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


def replay(folder: str, oracle: bool = False) -> None:
    with open(LABELS, encoding="utf-8") as f:
        labels = json.load(f)
    cams, sums = _cameras(), collections.defaultdict(list)
    for path in sorted(glob.glob(os.path.join(folder, "*.pkl"))):
        tag = os.path.basename(path)[:-4]
        measurer = vtest.load(path)
        if tag.startswith("cctv"):
            with open(path[:-4] + ".truth.json", encoding="utf-8") as f:
                truth = json.load(f)
        else:
            truth = vtest.truth_as_rendered(labels, split_exits=True)
        if oracle:  # after result() has finished the tracks
            measurer.tracker.fragments = lambda *a, m=measurer, t=truth, **kw: _oracle_joins(m, t)
        res = measurer.result(tag)
        if tag.startswith("cctv"):
            s = cctv.score(res, truth)
            matched, reported = s["matched"], s["reported"]
            line = f"MAE {100 * (s['mae_m'] or 0):.1f} cm, Spearman {s['spearman']:.2f}"
            group = "stand-in"
        else:
            group = tag.split("_")[1]
            rep = vtest.identity_report(res, labels).splitlines()[1]
            matched = int(rep.split(" of the 19")[0].rsplit(", ", 1)[1])
            reported = int(rep.split(" people reported")[0].rsplit("; ", 1)[1])
            line = vtest.box_height_report(res, labels, cams[group]).split(": ", 1)[-1]
        sums[group].append((matched, reported))
        print(f"{tag:28s} matched {matched:2d}, reported {reported:2d}; {line}", flush=True)
    for group, runs in sums.items():
        print(f"{group}: matched {sum(m for m, _ in runs)} ({' '.join(str(m) for m, _ in runs)}), "
              f"runs with 17 or more {sum(m >= 17 for m, _ in runs)}, reported at most {max(r for _, r in runs)}")
    print("all: matched", sum(m for runs in sums.values() for m, _ in runs))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("what", choices=("save", "run", "oracle"))
    ap.add_argument("folder")
    args = ap.parse_args(argv)
    if args.what == "save":
        save_all(args.folder)
    else:
        replay(args.folder, oracle=args.what == "oracle")
    return 0


if __name__ == "__main__":
    sys.exit(main())
