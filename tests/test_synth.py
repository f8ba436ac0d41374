"""The synthetic test-video renderer: its truth must match what it draws."""

import cv2
import numpy as np
import pytest

from _synth_media import read_frames, refine_square_corners
from stature import synth
from stature.camera import Camera


@pytest.fixture(scope="session")
def marker_video(tmp_path_factory):
    cam = Camera.from_pose((640, 480), 600, 1.6, 8.0)
    path = tmp_path_factory.mktemp("synth") / "calibration.mp4"
    truth = synth.render_marker_video(str(path), cam, 0.236, 0.034, n_frames=50, seed=3, crf=18)
    return path, truth, cam


def _corner_errors(frames, rows):
    errs = []
    for img, row in zip(frames, rows):
        if not row["in_frame"]:
            continue
        truth = np.array(row["corners_px"], float)
        rough = truth + np.random.default_rng(row["frame"]).uniform(-1, 1, truth.shape)
        gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        errs.append(np.linalg.norm(refine_square_corners(gray, rough) - truth, axis=1))
    return np.array(errs)


def test_marker_corners_exact_on_rendered_frames():
    """Before encoding (no noise): rendering is geometrically exact to a few hundredths of a px."""
    cam = Camera.from_pose((640, 480), 600, 1.4, 12.0, roll_deg=4.0)
    stage = synth.build_stage(cam, synth.Look(noise_sigma=0.0, ground="pavers"))
    sweep = synth.MarkerSweep(n_frames=12, far_m=5.0, enter_from_outside=False)
    frames, rows = zip(*synth.render_marker_frames(stage, sweep, seed=1))
    err = _corner_errors(frames, rows)
    assert len(err) >= 10
    assert err.mean() < 0.05, err.mean()


@pytest.mark.slow
def test_marker_video_truth_matches_decoded_corners(marker_video):
    path, truth, cam = marker_video
    frames = read_frames(path)
    assert len(frames) == truth["n_frames"] == 50
    assert frames[0].shape == (480, 640, 3)
    err = _corner_errors(frames, truth["frames"])
    assert len(err) >= 35
    assert err.mean() <= 0.15, err.mean()
    # the real ArUco detector finds the marker wholly in view, with the right id
    det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50))
    found = 0
    inside = [r for r in truth["frames"] if r["in_frame"]]
    for r in inside:
        corners, ids, _ = det.detectMarkers(frames[r["frame"]])
        if ids is not None and 1 in ids.ravel():
            c = corners[list(ids.ravel()).index(1)].reshape(4, 2)
            assert np.abs(c - np.array(r["corners_px"])).max() < 1.5
            found += 1
    assert found >= 0.9 * len(inside)


def test_marker_truth_structure(marker_video):
    _, truth, cam = marker_video
    rows = truth["frames"]
    assert truth["marker"] == {"size_m": 0.236, "margin_m": 0.034, "dictionary": "DICT_4X4_50",
                               "marker_id": 1, "on_floor": False}
    assert not rows[0]["in_frame"]  # enters from outside the view
    assert sum(r["in_frame"] for r in rows) > 35
    for r in rows:
        c = np.array(r["corners_world"])
        assert np.allclose(c[2:, 2], 0.034) and np.allclose(c[:2, 2], 0.034 + 0.236)  # upright, margin
        assert np.isclose(np.linalg.norm(c[0] - c[1]), 0.236)
    d = [r["ground_distance_m"] for r in rows]
    assert d[-1] > d[0] + 2  # sweeps near to far
    xs = np.array([r["corners_px"][0][0] for r in rows if r["in_frame"]])
    assert xs.max() - xs.min() > 250  # and across


def test_flat_marker_corners_and_order():
    cam = Camera.from_pose((640, 480), 600, 2.0, 25.0)
    stage = synth.build_stage(cam, synth.Look(noise_sigma=0.0, ground="asphalt"))
    sweep = synth.MarkerSweep(on_floor=True, n_frames=6, far_m=4.0, enter_from_outside=False, lateral_frac=0.3)
    frames, rows = zip(*synth.render_marker_frames(stage, sweep))
    for r in rows:
        c = np.array(r["corners_world"])
        assert np.allclose(c[:, 2], 0.0)
        px = np.array(r["corners_px"])
        assert px[0, 1] < px[3, 1] and px[0, 0] < px[1, 0]  # TL is far-left: seen upright
    det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50))
    corners, ids, _ = det.detectMarkers(frames[2])
    assert ids is not None and ids.ravel()[0] == 1
    assert np.abs(corners[0].reshape(4, 2) - np.array(rows[2]["corners_px"])).max() < 1.0
    err = _corner_errors(frames, rows)
    assert err.mean() < 0.05


def test_distortion_map_matches_camera_project():
    """Pixel p of the output shows the canvas at the ideal pixel of the ray Camera.project maps to p."""
    cam = Camera.from_pose((640, 480), 520, 1.5, 10.0, dist=(-0.25, 0.05, 0, 0, 0))
    stage = synth.build_stage(cam, synth.Look(noise_sigma=0.0))
    rng = np.random.default_rng(0)
    X = np.c_[rng.uniform(-3, 3, 300), rng.uniform(2, 9, 300), rng.uniform(0, 2, 300)]
    px = synth.true_pixels(stage, X)
    inside = np.all((px >= 0) & (px <= np.array(cam.image_size) - 1), axis=1)
    assert inside.sum() > 150
    X, px = X[inside], px[inside]
    ideal, _ = stage.project(X)
    mx = cv2.remap(stage.map_x, px[:, 0:1].astype(np.float32), px[:, 1:2].astype(np.float32), cv2.INTER_LINEAR)
    my = cv2.remap(stage.map_y, px[:, 0:1].astype(np.float32), px[:, 1:2].astype(np.float32), cv2.INTER_LINEAR)
    assert np.abs(np.c_[mx.ravel(), my.ravel()] - ideal).max() < 0.02
    # the canvas covers every output pixel
    assert stage.map_x.min() >= 0 and stage.map_x.max() <= stage.canvas_size[0] - 1
    assert stage.map_y.min() >= 0 and stage.map_y.max() <= stage.canvas_size[1] - 1
    # and a rendered marker lands where Camera.project says (detector on the distorted image)
    sweep = synth.MarkerSweep(n_frames=5, far_m=4.0, enter_from_outside=False, lateral_frac=0.5)
    det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50))
    for img, row in synth.render_marker_frames(stage, sweep):
        corners, ids, _ = det.detectMarkers(img)
        assert ids is not None
        assert np.abs(corners[0].reshape(4, 2) - np.array(row["corners_px"])).max() < 1.2  # integer corners (no refinement)


def test_deterministic():
    cam = Camera.from_pose((320, 240), 300, 1.6, 8.0)
    stage = synth.build_stage(cam, synth.Look(seed=5))
    sweep = synth.MarkerSweep(n_frames=3)
    a = [img for img, _ in synth.render_marker_frames(stage, sweep, seed=2)]
    synth._STAGE_CACHE.clear()
    stage = synth.build_stage(cam, synth.Look(seed=5))
    b = [img for img, _ in synth.render_marker_frames(stage, sweep, seed=2)]
    assert all(np.array_equal(x, y) for x, y in zip(a, b))


# ------------------------------------------------------------------------------------- people


def _person_mask(stage, img):
    """Pixels that differ from the (noise-free) background: the rendered people."""
    bg = stage.to_image(stage.background)
    return np.abs(img.astype(np.float32) - bg).max(axis=2) > 6


def _people_scene(cam, people, frames, **kw):
    return synth.Scene("test", cam, people=tuple(people), people_frames=frames,
                       look=synth.Look(noise_sigma=0.0, **kw), seed=4)


@pytest.mark.parametrize("dist", [(0, 0, 0, 0, 0), (-0.25, 0.04, 0, 0, 0)])
def test_person_silhouette_matches_truth(dist):
    cam = Camera.from_pose((640, 480), 600, 1.6, 4.0, dist=dist)
    scene = _people_scene(cam, [synth.PersonSpec(1.75, ((5.0, 0.6),), speed_mps=0),
                                synth.PersonSpec(1.62, ((4.0, -3.0), (4.0, 3.0)), start_frame=0)], 12)
    stage = synth.build_stage(cam, scene.look)
    for img, row in synth.render_people_frames(stage, scene):
        mask = _person_mask(stage, img)
        labels = np.zeros(mask.shape, int)
        for p in row["people"]:
            if p["cut_by_edge"] or p["occluded"]:
                continue
            x0, y0, x1, y1 = p["box_px"]
            sub = mask[y0:y1 + 1, x0:x1 + 1]
            ys, xs = np.nonzero(sub)
            top, bottom = ys.min() + y0, ys.max() + y0
            # silhouette extremes: the truth's sub-pixel outline point lies in the extreme pixel row
            assert abs(top - p["silhouette_top_px"][1]) <= 1.0
            assert abs(bottom - p["silhouette_bottom_px"][1]) <= 1.0
            # the head top seen by this camera (a little below the head) is the silhouette's top
            assert abs(p["head_top_px"][1] - p["silhouette_top_px"][1]) < 1.0
            assert not labels[y0:y1 + 1, x0:x1 + 1].any()  # these two never overlap in this scene
            labels[y0:y1 + 1, x0:x1 + 1] = 1
            # the box is tight: nothing outside it differs from the background nearby
            ring = mask[max(0, y0 - 3):y1 + 4, max(0, x0 - 3):x1 + 4].sum() - sub.sum()
            assert ring <= 0.03 * sub.sum() + 20  # the soft shadow at the feet and anti-aliasing


def test_walker_heights_soles_and_gait():
    from stature.synth_body import GaitState, body_ellipsoids, head_top, random_outfit

    outfit = random_outfit(np.random.default_rng(0))
    tops, lowest = [], []
    for k in range(60):
        state = GaitState((0.0, 5.0), 0.3, True, distance_m=k * 0.05)
        body = body_ellipsoids(1.80, outfit, state, bob_m=0.04)
        tops.append(head_top(body)[2])
        shoes = [e for e in body if e.part == "shoe"]
        lowest.append(min(e.center[2] - np.linalg.norm(e.A[2]) for e in shoes))
    tops = np.array(tops)
    assert abs(tops.max() - 1.80) < 0.002  # standing height at mid-stance
    assert 0.035 < 1.80 - tops.min() < 0.045  # the dip at double support
    assert max(lowest) < 0  # some foot always reaches the ground (the shoes are cut at Z = 0)
    still = body_ellipsoids(1.80, outfit, GaitState((0.0, 5.0), 0.0, False, time_s=1.3))
    assert abs(head_top(still)[2] - 1.80) < 1e-9


def test_walker_feet_move_over_the_ground_without_jumps():
    # a swing foot goes one stride over the ground, from rest to rest, landing where its stance
    # starts (it overshot by 0.4 of a stride and jumped back at heel strike: 0.43 m at 1.8 m tall)
    from stature.synth_body import STRIDE, GaitState, body_ellipsoids, random_outfit

    outfit = random_outfit(np.random.default_rng(0))
    step = 0.01  # metres walked between poses
    feet = []
    for k in range(int(2 * STRIDE * 1.80 / step)):
        state = GaitState((0.0, 5.0 + k * step), 0.0, True, distance_m=k * step)  # heading +y
        feet.append([e.center[:2] for e in body_ellipsoids(1.80, outfit, state) if e.part == "shoe"])
    moves = np.linalg.norm(np.diff(np.array(feet), axis=0), axis=2)
    assert moves.max() < 4 * step  # the swing's peak speed: 3.75 times the walker's
    assert np.median(moves) < 0.3 * step  # each foot rests on the ground most of the time


def test_people_truth_flags_occlusion_and_edges():
    cam = Camera.from_pose((320, 240), 300, 1.7, 6.0)
    scene = _people_scene(cam, [synth.crossing(cam, 1.7, 5.0, speed_mps=2.5),
                                synth.crossing(cam, 1.8, 7.0, left_to_right=False, speed_mps=2.5)], 60)
    stage = synth.build_stage(cam, scene.look)
    rows = [row for _, row in synth.render_people_frames(stage, scene)]
    far = [p for r in rows for p in r["people"] if p["id"] == 1]
    near = [p for r in rows for p in r["people"] if p["id"] == 0]
    assert any(p["occluded"] and p["visible_fraction"] < 0.6 for p in far)
    assert not any(p["occluded"] for p in near)
    assert near[0]["cut_by_edge"] and near[0]["in_frame_fraction"] < 1
    assert any(not p["cut_by_edge"] and p["visible_fraction"] > 0.999 for p in near)
    for p in far + near:
        assert p["visible_fraction"] <= p["in_frame_fraction"] + 1e-6
        assert p["sole_world"][2] == 0.0 and p["height_m"] <= p["standing_height_m"] + 1e-9


@pytest.mark.slow
def test_detector_finds_rendered_people():
    import os

    os.environ.setdefault("STATURE_CACHE", "/tmp/stc")
    from stature.detector import SSDLitePersonDetector

    det = SSDLitePersonDetector(min_score=0.1)
    cam = Camera.from_pose((640, 480), 600, 1.8, 6.0)
    scene = synth.Scene("det", cam, people=(synth.crossing(cam, 1.76, 5.0), synth.crossing(cam, 1.64, 9.0, False),
                                            synth.PersonSpec(1.85, ((3.8, 1.5),), speed_mps=0)),
                        people_frames=100, seed=2)
    stage = synth.build_stage(cam, scene.look)
    hits, total = 0, 0
    for img, row in synth.render_people_frames(stage, scene):
        if row["frame"] % 7:
            continue
        found = det(img)
        for p in row["people"]:
            if p["box_px"] is None or p["visible_fraction"] < 0.95:
                continue
            x0, y0, x1, y1 = p["box_px"]
            assert 90 <= y1 - y0 <= 320
            total += 1
            for b, s in zip(found.xyxy, found.confidence):
                ix = max(0, min(b[2], x1 + 1) - max(b[0], x0)) * max(0, min(b[3], y1 + 1) - max(b[1], y0))
                union = (b[2] - b[0]) * (b[3] - b[1]) + (x1 + 1 - x0) * (y1 + 1 - y0) - ix
                if ix / union > 0.5 and s >= 0.3:
                    hits += 1
                    break
    assert total >= 20
    assert hits >= 0.85 * total, (hits, total)


@pytest.mark.slow
def test_render_scene_writes_videos_and_truth(tmp_path):
    import json

    scenes = {s.name: s for s in synth.standard_scenes()}
    assert {"level-640", "tilt18-720", "barrel", "light-fading", "three-crossing",
            "present-from-frame-0"} <= set(scenes)
    scene = scenes["present-from-frame-0"]
    from dataclasses import replace

    scene = replace(scene, people_frames=20, marker=replace(scene.marker, n_frames=10))
    out = synth.render_scene(scene, str(tmp_path))
    truth = json.load(open(out["truth"]))
    assert truth["people"]["frames"][0]["people"]  # the first frame is not empty
    assert len(read_frames(out["people"])) == 20 and len(read_frames(out["calibration"])) == 10
    assert truth["calibration"]["n_frames"] == 10
    assert Camera.from_dict(truth["camera"]).height_m == pytest.approx(1.7)


def _post_scene(forward_m):
    """A lamp post 6 m ahead, a sign, a tape; a person crossing (at frame 50 at the post) at ``forward_m``."""
    cam = Camera.from_pose((320, 240), 300, 3.0, 15.0)
    people = [synth.PersonSpec(1.75, ((forward_m, -2.0), (forward_m, 2.0)), speed_mps=1.0)] if forward_m else []
    return synth.Scene("props", cam, people=tuple(people), people_frames=60, look=synth.Look(noise_sigma=0.0),
                       seed=4, props=(synth.LampPost((6.0, 0.0)), synth.Sign((6.0, -1.6)),
                                      synth.Tape((4.0, 1.2), (4.8, 2.2))))


def test_props_occlude_people_behind_them_only():
    """A person walking behind the lamp post is hidden by it (the post's pixels stay post-coloured,
    the truth says part of the person is hidden); one walking in front covers the post."""
    empty = _post_scene(None)
    stage = synth.build_stage(empty.camera, empty.look)
    (bare, row), = synth.render_people_frames(stage, empty, only={50})
    assert row["people"] == []  # props are never people
    bg = stage.to_image(stage.background)
    post = cv2.erode((np.abs(bare.astype(np.float32) - bg).max(axis=2) > 20).astype(np.uint8), np.ones((3, 3)))
    assert post.sum() > 100
    for forward, behind in ((7.5, True), (4.8, False)):
        scene = _post_scene(forward)
        (img, row), = synth.render_people_frames(stage, scene, only={50})  # the person at the post
        p, = row["people"]
        person = np.abs(img.astype(np.float32) - bare).max(axis=2) > 6
        x0, y0, x1, y1 = p["box_px"]
        column = post[y0:y1 + 1, x0:x1 + 1].astype(bool)
        assert column.sum() > 20  # the post crosses the person's box
        changed = person[y0:y1 + 1, x0:x1 + 1][column].mean()
        if behind:
            assert changed == 0.0  # every post pixel stays the post
            assert person[y0:y1 + 1, x0:x1 + 1].sum() > 200  # and the person is there around it
            assert p["occluded"] and 0.03 < p["prop_occluded_fraction"] < 0.75  # part of them (0.51 at frame 50)
            assert p["visible_fraction"] == pytest.approx(p["in_frame_fraction"] - p["prop_occluded_fraction"], abs=1e-3)
        else:
            assert changed > 0.9  # the person hides the post
            assert not p["occluded"] and p["prop_occluded_fraction"] == 0.0


def test_tape_flutters():
    scene = _post_scene(None)
    stage = synth.build_stage(scene.camera, scene.look)
    frames = [img for img, _ in synth.render_people_frames(stage, scene, only={10, 11, 30})]
    bg = stage.to_image(stage.background)
    for a, b in zip(frames, frames[1:]):
        moved = np.abs(a.astype(np.float32) - b).max(axis=2) > 20
        assert moved.sum() > 15  # the tape moves every frame; nothing else does
        ys, xs = np.nonzero(moved)
        tape = (np.abs(a.astype(np.float32) - bg).max(axis=2) > 20) | (np.abs(b.astype(np.float32) - bg).max(axis=2) > 20)
        assert tape[ys, xs].all()
