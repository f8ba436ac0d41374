"""Real footage benchmark: ``measure`` (metric) on OpenCV's vtest.avi with our camera estimate
(tests/data/vtest_camera.json), printing the people reported, how many have a height, the
heights' min / median / max and a per-person table (id, frames used / seen, first and last
frame, height, the track ids joined into them).

    python bench/vtest.py                        # the whole video (~1-2 min)
    python bench/vtest.py --frames 400           # the first 400 frames (as tests/test_real_footage.py)
    python bench/vtest.py --save /tmp/vt.pkl     # also keep the run's tracks for --load
    python bench/vtest.py --load /tmp/vt.pkl     # only the end of the run again (fragment joining)
    python bench/vtest.py --load /tmp/vt.pkl --draw /tmp/vt --every 25   # annotated frames

``--encodings`` runs the whole video six ways (the identity count is fragile: the same frames
re-encoded or read at another frame rate move it by several people) and prints one line each:
the fetched file at its container's 10 fps and at the scene's real 7 fps, re-encoded as MJPG at
10 and 7 fps and as MPEG-4 (mp4v) at 10 fps, and as a folder of JPEG frames (quality 90) at 7
fps; the re-encodings are made once with OpenCV into ``.cache/vtest`` (~5 min in all)::

    python bench/vtest.py --truth tests/data/vtest_people.json --encodings

``--cameras`` measures with our camera and with three others as wrong as a CAMERA.json one is
given may be (the held-out test gives its own): refitted with the focal length held at 760 and
1196 px (ours 918), and ours scaled 0.8x; with ``--encodings`` all six ways each (~25 min)::

    python bench/vtest.py --truth tests/data/vtest_people.json --cameras
    python bench/vtest.py --truth tests/data/vtest_people.json --cameras --encodings
    python bench/vtest.py --truth tests/data/vtest_people.json --camera CAMERA.json   # any camera

``--draw`` writes every ``--every``-th frame with each reported person's box and id to the
folder (PNG), for checking by eye that each person is one person.

``--truth tests/data/vtest_people.json`` scores identity against people labelled by eye on every
10th frame (their boxes, who is who judged by clothes through crossings; see tests/data/README.md)
by the held-out test's rule: in each labelled frame a person's box goes to the reported box of
highest overlap (IoU >= 0.3), each reported id to one person at most (largest counts first), and a
person is matched when one id holds more than half of their labelled frames.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import pickle
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "src"))
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))
os.environ.setdefault("STATURE_CACHE", "/tmp/stc")

from stature import frame_rate  # noqa: E402
from stature.calibration import Calibration  # noqa: E402
from stature.camera import camera_from_dict  # noqa: E402
from stature.bootstrap import bootstrap_samples  # noqa: E402
from stature.pipeline import HeightMeasurer, MeasureOptions, rate_source  # noqa: E402
from stature.result import RowLog  # noqa: E402
from stature.video import VideoSource  # noqa: E402

CAMERA_JSON = os.path.join(os.path.dirname(__file__), "..", "tests", "data", "vtest_camera.json")


def run(video: str, n_frames: int | None, fps: float | None = None, camera_json: str = CAMERA_JSON) -> HeightMeasurer:
    """The measurer after a pass over the video; as ``stature measure`` does, a rate not given is
    checked against the walkers' (stature.frame_rate) and the video measured again if far off."""
    source = VideoSource(video, fps=fps)
    measurer = _run_once(source, n_frames, camera_json)
    rate = frame_rate.to_measure_at(measurer.fps, rate_source(source, fps), measurer.frame_rate_from_walkers())
    if rate is not None:
        print(f"frame rate {measurer.fps:g} is far from the walkers' {rate:g}: measured again at {rate:g}", flush=True)
        measurer = _run_once(VideoSource(video, fps=rate), n_frames, camera_json)
    return measurer


def _camera(path: str):
    """The camera of a CAMERA.json (or CAL.json) for vtest.avi's 768x576 frames."""
    with open(path, encoding="utf-8") as f:
        return camera_from_dict(json.load(f), expect_size=(768, 576))


def _run_once(source: VideoSource, n_frames: int | None, camera_json: str) -> HeightMeasurer:
    camera = _camera(camera_json)
    measurer = HeightMeasurer(Calibration(source.info.size, camera=camera), source.info.size, source.info.fps,
                              MeasureOptions(method="metric"))
    measurer.start(bootstrap_samples(source, measurer.opts))
    frames = source.frames(quiet=True)
    for _ in measurer.push_all(itertools.islice(frames, n_frames) if n_frames else frames):
        pass
    measurer.close(True)
    return measurer


def save(measurer: HeightMeasurer, path: str) -> None:
    """The run's tracks and records (what ``result`` needs), without the detector and the models."""
    measurer.detector = measurer.motion = measurer._worker = None
    measurer.recorder._csv = None
    with open(path, "wb") as f:
        pickle.dump((measurer, RowLog._reasons), f)  # the reason texts are shared by the class


def load(path: str) -> HeightMeasurer:
    with open(path, "rb") as f:
        measurer, reasons = pickle.load(f)
    RowLog._reasons[:] = reasons
    return measurer


def report(result: dict) -> str:
    people = result["people"] + result["unmeasured"]
    heights = np.array([p["height_m"] for p in result["people"]])
    lines = [f"{result['video']}: {result['frames']} frames",
             f"people reported: {len(result['people'])} with a height"
             + (f", {len(result['unmeasured'])} more never measurable" if result["unmeasured"] else ""),
             ("heights: min {:.3f}  median {:.3f}  max {:.3f} m".format(heights.min(), np.median(heights), heights.max())
              if len(heights) else "heights: none"),
             f"{'id':>4} {'used':>5} {'seen':>5} {'first':>6} {'last':>6} {'height':>7}  tracks"]
    for p in sorted(people, key=lambda p: p["first_frame"]):
        h = f"{p['height_m']:.3f}" if p["height_m"] is not None else "-"
        lines.append(f"{p['id']:>4} {p['frames']:>5} {p['frames_seen']:>5} {p['first_frame']:>6} {p['last_frame']:>6} "
                     f"{h:>7}  {' '.join(map(str, p['track_ids']))}")
    return "\n".join(lines)


def draw(result: dict, video: str, folder: str, every: int) -> None:
    import cv2

    os.makedirs(folder, exist_ok=True)
    rows: dict[int, list] = {}
    for r in result["per_frame"]:
        if r["frame"] % every == 0:
            rows.setdefault(r["frame"], []).append(r)
    palette = [tuple(int(c) for c in np.random.default_rng(k).integers(60, 256, 3)) for k in range(512)]
    for index, frame in VideoSource(video).frames(quiet=True, stride=every):
        for r in rows.get(index, []):
            x0, y0, x1, y1 = (int(round(v)) for v in r["box"])
            colour = palette[r["id"] % len(palette)]
            cv2.rectangle(frame, (x0, y0), (x1, y1), colour, 1)
            label = f"{r['id']}" + (f" {r['height_m']:.2f}" if r["height_m"] is not None else "")
            cv2.putText(frame, label, (x0, max(10, y0 - 3)), cv2.FONT_HERSHEY_SIMPLEX, 0.45, colour, 1, cv2.LINE_AA)
        cv2.putText(frame, f"frame {index}", (8, 570), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 1, cv2.LINE_AA)
        cv2.imwrite(os.path.join(folder, f"{index:04d}.png"), frame)


MIN_PERSON_PX = 50  # the held-out real test's people are 50-110 px tall (median box height)


def truth_as_rendered(labels: dict, split_exits: bool = True) -> dict:
    """The by-eye labels in bench/cctv.py's truth shape (people, frames with box_px), for its
    matching; heights unknown (NaN). ``split_exits``: a person who leaves the view and comes back
    is a new person (``A01#2``), as a tracking ground truth counts them."""
    every = int(labels.get("every", 10))
    seen: dict[str, list[int]] = {}
    for f, people in labels["frames"].items():
        for p in people:
            seen.setdefault(p["person"], []).append(int(f))
    segment: dict[tuple[str, int], str] = {}
    for name, frames in seen.items():
        part = 1
        for k, f in enumerate(sorted(frames)):
            if k and f - prev > every and split_exits:
                part += 1
            segment[name, f] = name if part == 1 else f"{name}#{part}"
            prev = f
    names = sorted(set(segment.values()))
    ids = {name: k for k, name in enumerate(names)}
    frames = [{"frame": int(f), "people": [{"id": ids[segment[p["person"], int(f)]], "box_px": p["box"]} for p in people]}
              for f, people in sorted(labels["frames"].items(), key=lambda kv: int(kv[0]))]
    tall: dict[str, list[float]] = {}
    for f, people in labels["frames"].items():
        for p in people:
            tall.setdefault(segment[p["person"], int(f)], []).append(p["box"][3] - p["box"][1])
    return {"people": [{"id": ids[n], "standing_height_m": float("nan"), "name": n,
                        "median_px": float(np.median(tall[n]))} for n in names],
            "frames": frames, "fps": 1.0 / every}


def identity_report(result: dict, labels: dict) -> str:
    from cctv import match_people

    reported = len(result["people"]) + len(result.get("unmeasured", []))
    labels = dict(labels, frames={f: v for f, v in labels["frames"].items() if int(f) < result["frames"]})
    lines = []
    for split in (False, True):
        truth = truth_as_rendered(labels, split_exits=split)
        rows = match_people(result, truth)
        names = {p["id"]: p["name"] for p in truth["people"]}
        matched = sum(r["matched"] for r in rows)
        big = [r for r in rows if truth["people"][r["truth_id"]]["median_px"] >= MIN_PERSON_PX]
        lines.append(f"identity vs by-eye labels ({'a person leaving and coming back is a new one' if split else 'people'}): "
                     f"matched {matched} of {len(rows)} (one id over > half of their labelled frames), "
                     f"{sum(r['matched'] for r in big)} of the {len(big)} at least {MIN_PERSON_PX} px tall; "
                     f"{reported} people reported")
    lines.append(f"{'person':>7} {'frames':>6} {'id':>4} {'share':>5} {'height':>7}  {'other ids':<14} description")
    for r in rows:
        name = names[r["truth_id"]]
        h = "-" if r["height_m"] is None else f"{r['height_m']:.3f}"
        rid = "-" if r["reported_id"] is None else str(r["reported_id"])
        lines.append(f"{name:>7} {r['visible_frames']:>6} {rid:>4} {r['share']:5.2f} {h:>7}  "
                     f"{' '.join(map(str, r['other_ids'][:5])):<14} {labels['persons'][name.split('#')[0]][:50]}"
                     + ("" if r["matched"] else "  UNMATCHED"))
    return "\n".join(lines)


def _label_box_heights(truth: dict, camera, image_size) -> dict[int, list[float]]:
    """``{person: heights}``: each labelled box not cut by the frame, its top and bottom centre
    through ``camera``."""
    w, h = image_size
    per: dict[int, list[float]] = {}
    for frame in truth["frames"]:
        for p in frame["people"]:
            x0, y0, x1, y1 = p["box_px"]
            if x0 > 1 and x1 < w - 2 and y1 < h - 2:
                per.setdefault(p["id"], []).append(camera.height(((x0 + x1) / 2, y0), ((x0 + x1) / 2, y1)))
    return per


def box_height_report(result: dict, labels: dict, camera_json: str = CAMERA_JSON) -> str:
    """Reported heights against heights from the labels' boxes (as the held-out test derives
    heights from its annotators' boxes): each box's top and bottom centre through the camera
    measured with (``camera_json``, default ours: tests/data/vtest_camera.json), the median over a person's labelled frames not cut by the
    frame, for the people >= MIN_PERSON_PX tall matched to a reported id with a height. Most label
    boxes are our own runs' silhouette boxes (head top to the lowest shoe pixel); a box's bottom
    is the front shoe's toe, nearer the camera than the point under the head, so box heights read
    tall on a steep view (the CCTV stand-in's exact boxes: +3.5 cm over the true heights)."""
    from cctv import match_people, spearman

    camera = _camera(camera_json)
    labels = dict(labels, frames={f: v for f, v in labels["frames"].items() if int(f) < result["frames"]})
    truth = truth_as_rendered(labels, split_exits=True)
    per = _label_box_heights(truth, camera, result["image_size"])
    pairs = [(float(np.median(per[r["truth_id"]])), r["height_m"]) for r in match_people(result, truth)
             if r["matched"] and r["height_m"] is not None and r["truth_id"] in per
             and truth["people"][r["truth_id"]]["median_px"] >= MIN_PERSON_PX]
    if len(pairs) < 3:
        return "heights vs the labels' boxes: too few matched people with a height"
    box, ours = np.array(pairs).T
    d = ours - box
    return (f"heights vs the labels' boxes ({len(d)} matched people with a height): mean absolute difference "
            f"{100 * np.abs(d).mean():.1f} cm, offset {100 * d.mean():+.1f} cm, Spearman {spearman(box, ours):.2f}")


def visits_report(result: dict, labels: dict, camera_json: str = CAMERA_JSON) -> str:
    """How alike one person's heights are over their visits (A01 comes into view four times: each
    visit is a person of its own to the labels), without knowing anyone's true height: for the
    people matched on two visits or more, the RMS of each visit's reported height about their
    mean over visits, and the same for the labels' box heights (as :func:`box_height_report`).
    Each visit is another stretch of ground, so this holds the camera's error across the view
    too (session 32, every run: ours 1.5-3.2 cm, the labels' boxes 1.6-3.1 cm)."""
    from cctv import match_people

    camera = _camera(camera_json)
    labels = dict(labels, frames={f: v for f, v in labels["frames"].items() if int(f) < result["frames"]})
    truth = truth_as_rendered(labels, split_exits=True)
    per = _label_box_heights(truth, camera, result["image_size"])
    visits: dict[str, list[tuple[float, float]]] = {}
    for r in match_people(result, truth):
        if r["matched"] and r["height_m"] is not None and r["truth_id"] in per \
                and truth["people"][r["truth_id"]]["median_px"] >= MIN_PERSON_PX:
            name = truth["people"][r["truth_id"]]["name"].split("#")[0]
            visits.setdefault(name, []).append((r["height_m"], float(np.median(per[r["truth_id"]]))))
    ours, boxes = [], []
    for pairs in visits.values():
        if len(pairs) > 1:
            o, b = np.array(pairs).T
            ours += list(o - o.mean())
            boxes += list(b - b.mean())
    if not ours:
        return "same person over visits: no one matched on two visits"
    people = sum(len(v) > 1 for v in visits.values())
    return (f"same person over visits ({people} people, {len(ours)} visits): RMS about their mean "
            f"{100 * np.sqrt(np.mean(np.square(ours))):.1f} cm, the labels' boxes {100 * np.sqrt(np.mean(np.square(boxes))):.1f} cm")


def own_box_report(result: dict, camera_json: str = CAMERA_JSON) -> str:
    """Each used frame's height against the height of its own silhouette box (top and bottom
    centre through the camera): how much of the offset against box heights lies in a frame, before
    the person's summary (README, *Where the 7 cm goes*: the shoe model and where a box's edges lie
    against the head top and the sole)."""
    camera = _camera(camera_json)
    w, h = result["image_size"]
    d = np.array([r["height_m"] - camera.height(((r["box"][0] + r["box"][2]) / 2, r["box"][1]),
                                                ((r["box"][0] + r["box"][2]) / 2, r["box"][3]))
                  for r in result["per_frame"] if r["used"] and r["height_m"]
                  and r["box"][0] > 1 and r["box"][2] < w - 2 and r["box"][3] < h - 2])
    if not len(d):
        return "used frames against their own boxes: none"
    p10, p50, p90 = 100 * np.percentile(d, [10, 50, 90])
    return (f"used frames against their own boxes ({len(d)} frames): median {p50:+.1f} cm "
            f"(p10 {p10:+.1f}, p90 {p90:+.1f})")


ENCODINGS_DIR = os.path.join(os.path.dirname(__file__), "..", ".cache", "vtest")


def encodings(video: str, folder: str = ENCODINGS_DIR) -> list[tuple[str, str, float | None]]:
    """``(name, path, fps or None for the container's)`` of the six ways ``--encodings`` reads
    vtest.avi, made once into ``folder`` (OpenCV's encoders give the same bytes each time)."""
    import cv2

    os.makedirs(folder, exist_ok=True)
    mjpg, mp4v, jpegs = (os.path.join(folder, n) for n in ("vtest-mjpg10.avi", "vtest-mp4v10.mp4", "jpeg90"))
    for path, fourcc in ((mjpg, "MJPG"), (mp4v, "mp4v")):
        if not os.path.exists(path):
            writer = cv2.VideoWriter(path + ".part" + os.path.splitext(path)[1], cv2.VideoWriter_fourcc(*fourcc),
                                     10.0, (768, 576))
            for _, frame in VideoSource(video).frames(quiet=True):
                writer.write(frame)
            writer.release()
            os.replace(path + ".part" + os.path.splitext(path)[1], path)
    if not os.path.isdir(jpegs):
        os.makedirs(jpegs + ".part", exist_ok=True)
        for index, frame in VideoSource(video).frames(quiet=True):
            cv2.imwrite(os.path.join(jpegs + ".part", f"frame_{index + 1:04d}.jpg"), frame, [cv2.IMWRITE_JPEG_QUALITY, 90])
        os.replace(jpegs + ".part", jpegs)
    return [("fetched (MP43), 10 fps", video, None), ("fetched, read at 7 fps", video, 7.0),
            ("MJPG, 10 fps", mjpg, None), ("MJPG, read at 7 fps", mjpg, 7.0),
            ("mp4v, 10 fps", mp4v, None), ("JPEG frames (q 90), 7 fps", jpegs, 7.0)]


def alternative_cameras(folder: str = ENCODINGS_DIR) -> list[tuple[str, str]]:
    """``(name, CAMERA.json path)`` of our camera and three others as wrong as a real CAMERA.json
    may be (written once into ``folder``): the held-out test gives its own camera, not ours.
    ``focal 760`` and ``focal 1196`` are refitted (stature.walkers.fit_walkers) to 1.75 m people
    standing where vtest.avi's people walk as our camera sees them, with the focal length held
    there (ours 918 px): heights agree within +-7 cm across the view, ground distances are
    0.78-0.90x and 1.23-1.41x ours. ``scaled 0.8``: ours 0.8x as high (everything 0.8x)."""
    from stature.points import PointTable
    from stature.walkers import fit_walkers

    os.makedirs(folder, exist_ok=True)
    ours = _camera(CAMERA_JSON)
    out = [("ours", CAMERA_JSON)]
    xs, ys = np.meshgrid(np.linspace(20, 748, 12), np.linspace(170, 570, 10))
    foot = np.c_[xs.ravel(), ys.ravel()]
    head = np.array([ours.head_pixel_for(p, 1.75) for p in foot])
    n = len(foot)
    table = PointTable(np.array([f"p{k // 4}" for k in range(n)]), np.arange(n), head, foot, np.zeros(n, bool),
                       np.full(n, 1.75), np.arange(n))
    for name, make in (("focal 760", lambda: fit_walkers(table, (768, 576), camera_priors={"focal_px": (760.0, 1e-3)})[0]),
                       ("focal 1196", lambda: fit_walkers(table, (768, 576), camera_priors={"focal_px": (1196.0, 1e-3)})[0]),
                       ("scaled 0.8", lambda: ours.with_parameters({"camera_height_m": 0.8 * ours.height_m}))):
        path = os.path.join(folder, "camera-" + name.replace(" ", "") + ".json")
        if not os.path.exists(path):
            with open(path + ".part", "w", encoding="utf-8") as f:
                json.dump(make().to_dict(), f)
            os.replace(path + ".part", path)
        out.append((name, path))
    return out


def encodings_report(video: str, labels: dict, camera_json: str = CAMERA_JSON, every_camera: bool = False,
                     only_fetched: bool = False) -> str:
    """One line per way of reading vtest.avi (``only_fetched``: the fetched file only) and camera
    (``every_camera``: ours and :func:`alternative_cameras`, else ``camera_json``); the total."""
    lines, total, runs = [], 0, 0
    cameras = alternative_cameras() if every_camera else [("", camera_json)]
    ways = encodings(video)[:1] if only_fetched else encodings(video)
    for camera_name, camera_path in cameras:
        for name, path, fps in ways:
            result = run(path, None, fps, camera_path).result("vtest.avi")
            identity = identity_report(result, labels).splitlines()[1].split(": ", 1)[1]
            matched = int(identity.split(" of the 19")[0].rsplit(", ", 1)[1])
            total, runs = total + matched, runs + 1
            heights = [p["height_m"] for p in result["people"]]
            offset = box_height_report(result, labels, camera_path).split("offset ")[-1].split(",")[0]
            lines.append(f"{camera_name + ': ' if camera_name else ''}{name:28s} {identity}; heights "
                         f"{min(heights):.2f}-{max(heights):.2f} m; vs box heights {offset}")
            print(lines[-1], flush=True)
    lines.append(f"total matched of the 19: {total} over {runs} runs (mean {total / max(runs, 1):.1f})")
    print(lines[-1], flush=True)
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--video", default=None, help="default: vtest.avi as fetched by tests/_real_media.py")
    ap.add_argument("--frames", type=int, default=None, help="only the first so many frames")
    ap.add_argument("--fps", type=float, default=None, help="frame rate (a folder of the frames as images: 25 unless given)")
    ap.add_argument("--save", default=None, help="pickle the run here (for --load)")
    ap.add_argument("--load", default=None, help="a run pickled by --save: only its end again")
    ap.add_argument("--draw", default=None, help="folder for annotated frames")
    ap.add_argument("--every", type=int, default=25, help="frames between annotated frames")
    ap.add_argument("--json", default=None, help="also write the result here")
    ap.add_argument("--truth", default=None, help="by-eye identity labels (tests/data/vtest_people.json) to score")
    ap.add_argument("--encodings", action="store_true", help="with --truth: identity over six encodings and rates")
    ap.add_argument("--cameras", action="store_true", help="with --truth: the fetched file (all six ways with "
                    "--encodings) measured with our camera and three others as wrong as a given one may be")
    ap.add_argument("--camera", default=CAMERA_JSON, help="CAMERA.json to measure with (default: our estimate, "
                    "tests/data/vtest_camera.json)")
    args = ap.parse_args(argv)
    if args.video is None:
        from _real_media import vtest_path

        args.video = vtest_path()
    if args.encodings or args.cameras:
        if not args.truth:
            ap.error("--encodings and --cameras need --truth")
        with open(args.truth, encoding="utf-8") as f:
            encodings_report(args.video, json.load(f), args.camera, every_camera=args.cameras,
                             only_fetched=not args.encodings)
        return 0
    if args.load:
        measurer = load(args.load)
    else:
        measurer = run(args.video, args.frames, args.fps, args.camera)
        if args.save:
            save(measurer, args.save)
    result = measurer.result("vtest.avi")
    print(report(result))
    if args.truth:
        with open(args.truth, encoding="utf-8") as f:
            labels = json.load(f)
        print(identity_report(result, labels))
        print(box_height_report(result, labels, args.camera))
        print(visits_report(result, labels, args.camera))
    print(own_box_report(result, args.camera))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f)
    if args.draw:
        draw(result, args.video, args.draw, args.every)
    return 0


if __name__ == "__main__":
    sys.exit(main())
