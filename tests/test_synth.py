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
