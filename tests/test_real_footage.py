"""`measure` (metric) on real CCTV footage: OpenCV's vtest.avi (768x576, 10 fps, an outdoor scene
from ~6.5 m up: people 50-110 px tall, in view from the first frame, walking in pairs and
crossing, behind a lamp post and a sign, a fluttering red-white tape). The camera is our own
estimate (tests/data/README.md: every person assumed 1.75 m), so the checks are about counting,
plausibility and consistency, not absolute heights. The first 400 frames only (time)."""

import itertools
import os

import numpy as np
import pytest

from _real_media import vtest_path
from stature.calibration import Calibration
from stature.camera import camera_from_dict
from stature.bootstrap import bootstrap_samples
from stature.pipeline import HeightMeasurer, MeasureOptions
from stature.video import VideoSource

os.environ.setdefault("STATURE_CACHE", "/tmp/stc")

CAMERA_JSON = os.path.join(os.path.dirname(__file__), "data", "vtest_camera.json")
N_FRAMES = 400
# People in frames 0-399 as labelled by eye on every 10th frame (tests/data/vtest_people.json):
# 11 visits (someone leaving the view and coming back counts again), 10 of people 50-110 px tall
# and one far walker on the grass. (A first rough count by eye, every 25th frame, had said 15.)
LABELLED_VISITS = 11
# Static things in the view (x ranges of their columns; the tape runs across y 140-200)
LAMP_POST_X = (418, 442)
SIGN_BOX = (412, 200, 446, 245)
STATIC_BOXES = np.array([(418, 20, 442, 395), SIGN_BOX, (458, 340, 525, 482)])  # lamp post, sign, tripod
# Two people marked by eye on frames every 20th frame (their boxes): the woman in the light blue
# hooded jacket walking from the right edge to the left one, and the man in the striped navy
# jumper crossing the same way behind her
MARKED = {
    "light blue jacket": {120: (687, 216, 729, 306), 140: (512, 190, 555, 271), 160: (344, 172, 391, 246),
                          180: (200, 160, 229, 231), 200: (80, 151, 111, 216)},
    "striped jumper": {141: (661, 221, 726, 337), 159: (516, 220, 549, 307), 180: (362, 210, 398, 289),
                       200: (214, 189, 261, 268)},
}


@pytest.fixture(scope="session")
def vtest_run():
    import json

    with open(CAMERA_JSON, encoding="utf-8") as f:
        camera = camera_from_dict(json.load(f), expect_size=(768, 576))
    source = VideoSource(vtest_path())
    measurer = HeightMeasurer(Calibration((768, 576), camera=camera), source.info.size, source.info.fps,
                              MeasureOptions(method="metric"))
    measurer.start(bootstrap_samples(source, measurer.opts))
    for _ in measurer.push_all(itertools.islice(source.frames(quiet=True), N_FRAMES)):
        pass
    measurer.close(True)
    return measurer.result("vtest.avi")


def _measured(result):
    return [p for p in result["people"] if p["height_m"] is not None]


def _rows(result, pid):
    return [r for r in result["per_frame"] if r["id"] == pid]


@pytest.mark.slow
def test_vtest_counts_a_plausible_number_of_people(vtest_run):
    """Tracks broken where people gather or cross are joined again (by position, looks and
    height): about one reported person per labelled visit. Reported with a height and unmeasured:
    10 + 2 since the 3 m join gate (session 7; 12 + 2 before it, 20 measured before looks joined
    fragments)."""
    measured = _measured(vtest_run)
    reported = measured + vtest_run["unmeasured"]
    assert 0.8 * LABELLED_VISITS <= len(reported) <= 1.4 * LABELLED_VISITS, [p["id"] for p in reported]
    assert len(measured) >= 0.7 * LABELLED_VISITS, [p["id"] for p in measured]


@pytest.mark.slow
def test_vtest_heights_are_plausible(vtest_run):
    heights = {p["id"]: round(p["height_m"], 3) for p in _measured(vtest_run)}
    assert all(1.45 <= h <= 2.05 for h in heights.values()), {k: h for k, h in heights.items() if not 1.45 <= h <= 2.05}
    # the camera's scale assumes 1.75 m people: the crowd's median is near it
    assert abs(np.median(list(heights.values())) - 1.75) < 0.08, heights


@pytest.mark.slow
def test_vtest_no_static_phantoms(vtest_run):
    """Every reported person moves or, standing (a man stands by the sign talking for frames
    25-100), stands beside the static things (the lamp post, the sign, the tripod, the cones and
    the tape stay where they are); none lives on the lamp post or the sign."""
    from stature.tracker import overlap_ratio

    for p in vtest_run["people"]:
        boxes = np.array([r["box"] for r in _rows(vtest_run, p["id"])])
        centres = np.c_[(boxes[:, 0] + boxes[:, 2]) / 2, boxes[:, 3]]
        travel = np.linalg.norm(np.percentile(centres, 90, axis=0) - np.percentile(centres, 10, axis=0))
        on_static = overlap_ratio(np.median(boxes, axis=0)[None], STATIC_BOXES).max()
        assert travel > 15 or on_static < 0.5, (p["id"], travel, on_static)
        cx = np.median(centres[:, 0])
        on_post = LAMP_POST_X[0] <= cx <= LAMP_POST_X[1] and (boxes[:, 2] - boxes[:, 0]).max() < 25
        assert not on_post, p["id"]


@pytest.mark.slow
def test_vtest_marked_people_are_one_person_each(vtest_run):
    """The two people marked by eye are each reported as one person (one id on all their marked
    frames: the fragments of their tracks joined by their looks), two different ones."""
    from stature.tracker import box_iou

    reported = {p["id"] for p in vtest_run["people"]}
    ids = {}
    for who, marks in MARKED.items():
        for frame, box in marks.items():
            rows = [r for r in vtest_run["per_frame"] if r["frame"] == frame and r["id"] in reported]
            iou = box_iou(np.array([box], float), np.array([r["box"] for r in rows]).reshape(-1, 4))[0]
            assert len(rows) and iou.max() > 0.5, (who, frame)
            ids.setdefault(who, set()).add(rows[int(np.argmax(iou))]["id"])
    assert all(len(v) == 1 for v in ids.values()), ids
    assert ids["light blue jacket"] != ids["striped jumper"]


@pytest.mark.slow
def test_vtest_each_person_agrees_with_themselves(vtest_run):
    """The same person's heights in the first and second half of their track agree. (Tracks
    drift by a few cm across the view: the camera is an estimate, and an identity switch in a
    crossing mixes two people; see tests/data/README.md.)"""
    differences = {}
    for p in _measured(vtest_run):
        h = np.array([r["height_m"] for r in _rows(vtest_run, p["id"]) if r["used"]])
        if len(h) >= 30:
            half = len(h) // 2
            differences[p["id"]] = round(float(np.median(h[:half]) - np.median(h[half:])), 3)
    assert len(differences) >= 5, differences
    assert max(abs(d) for d in differences.values()) < 0.09, differences
    assert np.median(np.abs(list(differences.values()))) < 0.05, differences


@pytest.mark.slow
def test_vtest_people_labelled_by_eye_keep_one_id(vtest_run):
    """Against who-is-who labelled by eye (tests/data/vtest_people.json, every 10th frame; someone
    who leaves the view and comes back is a new person), by the held-out real test's rule: one id
    over more than half of each person's labelled frames. The first 400 frames hold 11 visits: 10
    were matched on 2026-12-15 (15 of 21 over the whole video before that session's changes), 11
    since the 3 m join gate (session 7)."""
    import json
    import sys

    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "bench"))
    from cctv import match_people
    from vtest import truth_as_rendered

    with open(os.path.join(os.path.dirname(__file__), "data", "vtest_people.json"), encoding="utf-8") as f:
        labels = json.load(f)
    labels["frames"] = {k: v for k, v in labels["frames"].items() if int(k) < N_FRAMES}
    rows = match_people(vtest_run, truth_as_rendered(labels))
    assert len(rows) == LABELLED_VISITS
    assert sum(r["matched"] for r in rows) >= 8, [(r["truth_id"], r["reported_id"], round(r["share"], 2)) for r in rows]
