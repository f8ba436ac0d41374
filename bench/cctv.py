"""CCTV benchmark: a rendered imitation of the held-out real CCTV acceptance test, scored by its
criteria against known truth.

The held-out test: an outdoor sequence (camera ~7 m up, steeply tilted, 768x576, people 50-110 px
tall, in view from the first frame, crossing, walking in pairs, passing behind a lamp post and a
sign, a fluttering tape), the camera given as CAMERA.json; passed when >= 17 of its 19 people are
each matched to one reported person over most of their time in view, at most 28 people are
reported, every height is within 1.5-2.0 m, and against the true heights: mean absolute
difference <= 7 cm, mean offset <= 5 cm, Spearman rank agreement >= 0.75.

    python bench/cctv.py                 # render (first time, cached in .cache/cctv/<name>) and score
    python bench/cctv.py --seed 2        # same layout, other heights, outfits and textures
    python bench/cctv.py --only cctv-steep --json /tmp/cctv.json
    python bench/cctv.py --reuse --segments  # the last RESULTs again, with who was matched when
    python bench/cctv.py --tracks            # also where identity is lost: tracks, joins, perfect joins

Measured like bench/vtest.py: Calibration(size, camera=the scene's camera as its JSON),
MeasureOptions(method="metric"), no marker. Matching: in each frame a true person's visible box
(truth ``box_px``) goes to the reported box (RESULT ``per_frame``) of highest overlap (IoU >= 0.3);
each reported id is given to one true person at most (largest frame counts first); a true person
is matched when their id covers more than half of the frames they are visible in ("share"; the
"brid" column also counts the frames inside gaps of <= 0.5 s between the id's frames, where the
pipeline had the person but reported no box). ``--segments`` shows who had which id when.
``--tracks`` scores the tracks before their fragments are joined (:func:`tracks_report`): whose
each one is, the links the joins made between two people, and how many would be matched were
every track joined to its person's (a ceiling for the joins: what is lost beyond it, the tracks
themselves lose).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections import Counter, defaultdict

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "src"))
os.environ.setdefault("STATURE_CACHE", "/tmp/stc")

from stature import synth  # noqa: E402
from stature.calibration import Calibration  # noqa: E402
from stature.camera import Camera, camera_from_dict  # noqa: E402
from stature.evaluation import box_iou, score_result  # noqa: E402
from stature.files import write_json_atomic  # noqa: E402
from stature.pipeline import MeasureOptions, _measure_source, measure_video  # noqa: E402
from stature.video import VideoSource  # noqa: E402

BRIDGE_S = 0.5  # the "bridged" share also counts frames inside gaps this short between an id's frames
CRITERIA = "matched >= 17/19, reported <= 28, heights in 1.5-2.0 m, MAE <= 7 cm, |offset| <= 5 cm, Spearman >= 0.75"


def cctv_scenes(seed: int = 1) -> list[synth.Scene]:
    """Two paved squares seen from ~7 m: 19 people of 1.55-1.95 m over 24 s (600 frames at 25 fps),
    nine already in view at frame 0 (two standing), pairs side by side, a pair one behind the
    other, crossings, people passing behind a lamp post and a sign; a tape flutters at the side.
    ``seed`` draws the heights (a shuffle of 19 evenly spread ones), speeds, outfits and textures."""
    rng = np.random.default_rng(seed)
    heights = [float(x) for x in rng.permutation(np.linspace(1.55, 1.95, 19)).round(3)]
    out = []
    for name, cam, look in [
        ("cctv-square", Camera.from_pose((768, 576), 900, 7.0, 22.0, dist=(-0.15, 0, 0, 0, 0)),
         synth.Look(ground="pavers", wall_distance_m=42, wall_height_m=6, seed=seed * 10 + 1)),
        ("cctv-steep", Camera.from_pose((768, 576), 880, 7.2, 28.0),
         synth.Look(ground="asphalt", wall_distance_m=36, wall_height_m=6, seed=seed * 10 + 2,
                    sun_dir=(0.5, -0.3, 0.8))),
    ]:
        out.append(synth.Scene(name, cam, people=_people(heights, rng), people_frames=600, look=look,
                               props=_props(), seed=seed * 100 + len(out), crf=20,
                               notes="CCTV-like: 7 m up, 768x576, 19 people, pairs, lamp post, sign, tape"))
    return out


def _props() -> tuple:
    return (synth.LampPost((16.0, 1.0), height_m=4.6),
            synth.Sign((20.0, -4.0)),
            synth.Tape((11.8, 3.6), (13.0, 5.8), seed=3))


def _people(heights: list[float], rng: np.random.Generator) -> tuple:
    """The layout, (forward, right) metres from the camera's foot; the lamp post stands at (16, 1),
    the sign at (20, -4). Who passes behind what is noted per person."""
    P = synth.PersonSpec
    h = iter(heights)

    def v(base):  # walking speed, a little different per seed
        return float(base * rng.uniform(0.93, 1.07))

    def side_by_side(*args, **kw):
        """Two people walking the polyline ``args[:-2]`` next to each other, ``gap = args[-2]``
        metres apart across its first leg, at ``speed = args[-1]``."""
        *way, gap, speed = args
        d = np.subtract(way[1], way[0]) / np.linalg.norm(np.subtract(way[1], way[0]))
        off = np.array([-d[1], d[0]]) * gap / 2
        return [P(next(h), tuple(tuple(float(x) for x in np.add(w, sign * off)) for w in way), speed_mps=speed, **kw)
                for sign in (1, -1)]

    s_pair = v(1.25)
    s_file = v(1.2)
    people = [
        P(next(h), ((13.6, -3.0), (13.6, 9.0)), speed_mps=v(1.3)),  # in view at 0, before the post, behind the tape
        P(next(h), ((17.5, 6.0), (17.5, -11.0)), speed_mps=v(1.2)),  # in view at 0, behind the post
        *side_by_side((24.0, -1.5), (14.0, -2.0), (12.5, -7.5), 0.5, s_pair),  # pair side by side, towards the camera
        *side_by_side((13.0, -5.0), (27.0, 3.0), 0.45, v(1.2)),  # pair side by side, away, diagonal
        P(next(h), ((22.0, 5.0), (22.0, 14.0)), speed_mps=v(1.1), wait_frames=250),  # stands, then leaves
        P(next(h), ((13.0, -2.0), (12.5, -9.0)), speed_mps=v(1.2), wait_frames=140, facing_deg=30),  # stands
        P(next(h), ((26.0, -7.0), (11.0, 6.0)), speed_mps=v(1.35)),  # diagonal, in view at 0
        *side_by_side((20.8, -13.5), (20.8, 13.0), 0.6, v(1.15), start_frame=90),  # pair across, behind the sign
        P(next(h), ((14.5, 8.0), (14.5, -9.0)), speed_mps=s_file, start_frame=50),  # one behind the other:
        P(next(h), ((14.5, 9.5), (14.5, -9.0)), speed_mps=s_file, start_frame=50),  # 1.5 m apart, same speed
        P(next(h), ((24.0, -12.0), (24.0, 13.0)), speed_mps=v(1.4), start_frame=150),
        P(next(h), ((15.0, 8.0), (15.0, -9.0)), speed_mps=v(1.3), start_frame=230),  # in front of the post
        P(next(h), ((18.5, -10.0), (18.5, 11.0)), speed_mps=v(1.25), start_frame=300),  # behind the post
        P(next(h), ((31.0, 3.5), (12.5, 8.5)), speed_mps=v(1.3), start_frame=250),  # towards the camera
        P(next(h), ((21.5, 11.0), (21.5, -12.0)), speed_mps=v(1.3), start_frame=360),  # behind the sign
        P(next(h), ((12.5, -1.0), (27.0, -4.4)), speed_mps=v(1.2), start_frame=400),  # away, past the sign
    ]
    assert len(people) == 19
    return tuple(people)


# ------------------------------------------------------------------------------------- render


def rendered(scene: synth.Scene, cache: str) -> tuple[str, dict, float | None]:
    """The scene's people video and truth, rendered once into ``cache/<name>``; also the render
    time (s, None when cached)."""
    folder = os.path.join(cache, scene.name)
    video, truth_path = os.path.join(folder, "people.mp4"), os.path.join(folder, "truth.json")
    if os.path.exists(truth_path):
        with open(truth_path) as f:
            return video, json.load(f), None
    os.makedirs(folder, exist_ok=True)
    t0 = time.perf_counter()
    truth = synth.render_people_video(video, scene)
    took = time.perf_counter() - t0
    truth["render_s"] = round(took, 1)
    write_json_atomic(truth_path, truth)
    return video, truth, took


# ------------------------------------------------------------------------------------- score


def spearman(a, b) -> float:
    try:
        from scipy.stats import spearmanr

        return float(spearmanr(a, b).statistic)
    except ImportError:
        def ranks(x):
            x = np.asarray(x, float)
            order = np.argsort(x, kind="stable")
            r = np.empty(len(x))
            r[order] = np.arange(len(x))
            for v in np.unique(x):  # ties: mean rank
                r[x == v] = r[x == v].mean()
            return r
        return float(np.corrcoef(ranks(a), ranks(b))[0, 1])


def frame_matches(result: dict, truth: dict, min_iou: float = 0.3) -> dict[int, list[tuple[int, int | None, float]]]:
    """Per true person, per frame they are visible in: (frame, the reported id of highest box
    overlap with IoU >= ``min_iou`` or None, that IoU)."""
    reported = defaultdict(list)  # frame -> [(id, box)]
    for r in result["per_frame"]:
        reported[r["frame"]].append((r["id"], r["box"]))
    out: dict[int, list] = defaultdict(list)
    for row in truth["frames"]:
        for p in row["people"]:
            if p.get("box_px") is None:
                continue
            best, best_iou = None, min_iou
            for rid, box in reported.get(row["frame"], []):
                iou = box_iou(box, p["box_px"])
                if iou > best_iou:
                    best, best_iou = rid, iou
            out[p["id"]].append((row["frame"], best, best_iou if best is not None else 0.0))
    return out


def match_people(result: dict, truth: dict) -> list[dict]:
    """Per true person: visible frames, the reported id covering most of them (one true person per
    reported id), its share of those frames, and the reported height and interval."""
    frames = frame_matches(result, truth)
    visible = Counter({tid: len(v) for tid, v in frames.items()})
    counts: dict[int, Counter] = {tid: Counter(rid for _, rid, _ in v if rid is not None) for tid, v in frames.items()}
    counts = defaultdict(Counter, counts)
    pairs = sorted(((n, tid, rid) for tid, c in counts.items() for rid, n in c.items()), reverse=True)
    given, taken = {}, set()
    for n, tid, rid in pairs:
        if tid not in given and rid not in taken:
            given[tid] = (rid, n)
            taken.add(rid)
    by_id = {p["id"]: p for p in result["people"]}
    gap = round(BRIDGE_S * truth["fps"])
    rows = []
    for t in truth["people"]:
        tid = t["id"]
        rid, n = given.get(tid, (None, 0))
        share = n / visible[tid] if visible[tid] else 0.0
        mine = [f for f, r, _ in frames.get(tid, []) if r == rid and rid is not None]
        held = set(mine)
        for a, b in zip(mine, mine[1:]):
            if b - a <= gap:
                held.update(range(a, b))
        bridged = sum(f in held for f, _, _ in frames.get(tid, [])) / visible[tid] if visible[tid] else 0.0
        rp = by_id.get(rid, {})
        iv = rp.get("interval_m")
        h = rp.get("height_m")
        rows.append({"truth_id": tid, "true_height_m": t["standing_height_m"], "visible_frames": visible[tid],
                     "reported_id": rid, "share": share, "matched": rid is not None and share > 0.5,
                     "bridged_share": bridged,
                     "height_m": h, "error_m": None if h is None else h - t["standing_height_m"],
                     "interval_m": iv, "covered": None if not iv else iv[0] <= t["standing_height_m"] <= iv[1],
                     "other_ids": [r for r, _ in counts[tid].most_common() if r != rid]})
    return rows


def score(result: dict, truth: dict) -> dict:
    rows = match_people(result, truth)
    heights = [p["height_m"] for p in result["people"] if p["height_m"] is not None]
    good = [r for r in rows if r["matched"] and r["height_m"] is not None]
    err = np.array([r["error_m"] for r in good])
    sc = score_result(result, truth)
    s = {
        "people": len(rows), "matched": sum(r["matched"] for r in rows), "reported": len(heights),
        "matched_bridged": sum(r["reported_id"] is not None and r["bridged_share"] > 0.5 for r in rows),
        "unmeasured": len(result.get("unmeasured", [])),
        "min_m": min(heights) if heights else None, "max_m": max(heights) if heights else None,
        "mae_m": float(np.abs(err).mean()) if len(err) else None,
        "offset_m": float(err.mean()) if len(err) else None,
        "spearman": (spearman([r["true_height_m"] for r in good], [r["height_m"] for r in good])
                     if len(good) > 2 else None),
        "phantom_ids": sc.phantom_ids, "duplicate_ids": sc.duplicate_ids, "rows": rows,
    }
    s["passes"] = bool(s["matched"] >= 17 * s["people"] / 19 and s["reported"] <= 28 and heights
                       and 1.5 <= s["min_m"] and s["max_m"] <= 2.0 and s["mae_m"] is not None
                       and s["mae_m"] <= 0.07 and abs(s["offset_m"]) <= 0.05
                       and s["spearman"] is not None and s["spearman"] >= 0.75)
    return s


def segments(result: dict, truth: dict) -> str:
    """Per true person, the runs of frames by matched reported id, with what happened in the run:
    the most of the person hidden (``occ``: by anyone, ``prop``: by the post, sign or tape) and
    the other true people matched to the same id in those frames (``with``: merged or swapped)."""
    frames = frame_matches(result, truth)
    info = {(row["frame"], p["id"]): p for row in truth["frames"] for p in row["people"]}
    holder = defaultdict(set)  # (frame, reported id) -> true ids
    for tid, v in frames.items():
        for f, rid, _ in v:
            if rid is not None:
                holder[f, rid].add(tid)
    lines = []
    for tid in sorted(frames):
        runs = []
        for f, rid, _ in frames[tid]:
            if runs and runs[-1][2] == rid and runs[-1][1] == f - 1:
                runs[-1][1] = f
            else:
                runs.append([f, f, rid])
        cells = []
        for a, b, rid in runs:
            occ = max(info[f, tid]["occluded_fraction"] for f in range(a, b + 1))
            prop = max(info[f, tid].get("prop_occluded_fraction", 0.0) for f in range(a, b + 1))
            others = sorted(set().union(*(holder[f, rid] for f in range(a, b + 1))) - {tid}) if rid is not None else []
            hidden = f"(occ {occ:.2f}" + (f", prop {prop:.2f}" if prop > 0.01 else "") + ")" if occ > 0.02 else ""
            cells.append(f"{a}-{b}:{'-' if rid is None else rid}{hidden}"
                         + (f"[with {','.join(map(str, others))}]" if others else ""))
        lines.append(f"  truth {tid}: " + "  ".join(cells))
    return "\n".join(lines)


def measure_keeping_tracks(video: str, calibration: Calibration, options: MeasureOptions) -> tuple[dict, dict]:
    """RESULT.json's content as ``measure_video`` gives it (a rendered video's rate is right), and
    each track's rows before the fragments are joined: ``{track id: [(frame, box), ...]}``."""
    measurer = _measure_source(VideoSource(video), calibration, options, None, None, True, None)
    tracks = {pid: [(f, box) for f, box, *_ in rec.rows] for pid, rec in measurer.recorder.people.items()}
    return measurer.result(video), tracks


def tracks_report(result: dict, tracks: dict, truth: dict) -> str:
    """Where identity is lost: each track's person (the one most of its boxes hold, IoU >= 0.3),
    the tracks holding a second person in over a fifth of their boxes, the links the joins made
    (consecutive tracks of a reported person) within one person and between two, and the true
    people matched were every track joined to its person's (perfect joins) or held by any track
    over half their time."""
    per_track = {"per_frame": [{"frame": f, "id": tid, "box": box} for tid, rows in tracks.items() for f, box in rows],
                 "people": []}
    frames = frame_matches(per_track, truth)
    holds: dict[int, Counter] = defaultdict(Counter)
    for tid, v in frames.items():
        for _, rid, _ in v:
            if rid is not None:
                holds[rid][tid] += 1
    owner = {rid: c.most_common(1)[0][0] for rid, c in holds.items()}
    mixed = sorted(rid for rid, c in holds.items() if len(c) > 1 and c.most_common(2)[1][1] > 0.2 * sum(c.values()))
    first = {tid: min(f for f, _ in rows) for tid, rows in tracks.items() if rows}
    right = wrong = 0
    for p in result["people"] + result.get("unmeasured", []):
        chain = sorted((t for t in p.get("track_ids", [p["id"]]) if t in first), key=first.get)
        for a, b in zip(chain, chain[1:]):
            if a in owner and owner.get(a) == owner.get(b):
                right += 1
            else:
                wrong += 1
    perfect = sum(sum(rid is not None and owner[rid] == tid for _, rid, _ in v) > 0.5 * len(v) for tid, v in frames.items())
    held = sum(sum(rid is not None for _, rid, _ in v) > 0.5 * len(v) for tid, v in frames.items())
    return (f"  tracks: {len(tracks)}, {len(mixed)} holding a second person in over a fifth of their boxes "
            f"({' '.join(map(str, mixed))}); joins: {right} links within one person, {wrong} between two; "
            f"perfect joins would match {perfect} of {len(frames)}; a track holds {held} of them over half their time")


def _f(x, fmt, scale=1):
    return "-" if x is None else format(scale * x, fmt)


def report(name: str, s: dict) -> str:
    lines = [f"{name}: {s['people']} true people, matched {s['matched']} ({s['matched_bridged']} with gaps "
             f"<= {BRIDGE_S} s bridged), reported {s['reported']} with a height, {s['unmeasured']} unmeasured",
             f"  heights {_f(s['min_m'], '.3f')}-{_f(s['max_m'], '.3f')} m, "
             f"matched: MAE {_f(s['mae_m'], '.1f', 100)} cm, "
             f"offset {_f(s['offset_m'], '+.1f', 100)} cm, Spearman {_f(s['spearman'], '.3f')}; "
             f"phantoms {s['phantom_ids']}, duplicates {s['duplicate_ids']}; "
             f"criteria {'PASS' if s['passes'] else 'FAIL'}",
             f"  {'truth':>5} {'height':>6} {'vis':>4} {'id':>4} {'share':>5} {'brid':>5} {'rep':>6} {'err cm':>6} "
             f"{'in95':>4}  other ids"]
    for r in s["rows"]:
        lines.append(f"  {r['truth_id']:>5} {r['true_height_m']:6.3f} {r['visible_frames']:>4} "
                     f"{_f(r['reported_id'], 'd'):>4} {r['share']:5.2f} {r['bridged_share']:5.2f} "
                     f"{_f(r['height_m'], '.3f'):>6} {_f(r['error_m'], '+.1f', 100):>6} "
                     f"{({True: 'yes', False: 'NO', None: '-'})[r['covered']]:>4}  "
                     f"{' '.join(map(str, r['other_ids'][:6]))}{' ...' if len(r['other_ids']) > 6 else ''}"
                     + ("" if r["matched"] else "  UNMATCHED"))
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--only", nargs="*", default=None, help="scene names")
    ap.add_argument("--cache", default=os.path.join(os.path.dirname(__file__), "..", ".cache", "cctv"))
    ap.add_argument("--json", default=None, help="also write the scores (per-person rows) here")
    ap.add_argument("--segments", action="store_true", help="per true person, the frame runs by reported id")
    ap.add_argument("--reuse", action="store_true", help="score the RESULT kept by the last run (no measuring)")
    ap.add_argument("--tracks", action="store_true", help="also score the tracks before joining (measures anew)")
    args = ap.parse_args(argv)
    scenes = cctv_scenes(args.seed)
    if args.only:
        scenes = [s for s in scenes if s.name in args.only]
    print(f"criteria of the held-out test: {CRITERIA}")
    out = {}
    for scene in scenes:
        name = f"{scene.name}-s{args.seed}"
        video, truth, took = rendered(scene, os.path.join(args.cache, f"s{args.seed}"))
        if took is not None:
            n = truth["n_frames"]
            print(f"{name}: rendered {n} frames in {took:.0f} s ({took / n:.2f} s/frame)")
        kept = os.path.join(os.path.dirname(video), "result.json")
        tracks = None
        if args.reuse and not args.tracks and os.path.exists(kept):
            with open(kept) as f:
                result, note = json.load(f), "the last run's RESULT, not measured again"
        else:
            camera = camera_from_dict(truth["camera"], expect_size=tuple(truth["image_size"]))  # as CAMERA.json
            t0 = time.perf_counter()
            calibration, options = Calibration(tuple(truth["image_size"]), camera=camera), MeasureOptions(method="metric")
            if args.tracks:
                result, tracks = measure_keeping_tracks(video, calibration, options)
            else:
                result = measure_video(video, calibration, options)
            note = f"measured at {result['frames'] / (time.perf_counter() - t0):.1f} fps"
            if result.get("fps_source") == "walkers":
                note += f"; measured again at the walkers' {result['fps']:g} fps (rendered at {result['fps_read']:g})"
            write_json_atomic(kept, result)
        s = score(result, truth)
        print(report(name, s) + f"\n  ({note})")
        if args.segments:
            print(segments(result, truth))
        if tracks is not None:
            print(tracks_report(result, tracks, truth))
        print()
        out[name] = s
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
