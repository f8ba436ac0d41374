"""Marker detection and the unbiased corner locator, on rendered H.264 video with exact truth."""

import cv2
import numpy as np
import pytest

from _calib_media import SIZE_M, media, true_corners  # noqa: F401  (media is a fixture)
from stature import markers


def _outward(err: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Component of each corner error along the outward diagonal (negative = inside the marker)."""
    out = truth - truth.mean(axis=0)
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    return np.einsum("ij,ij->i", err, out)


def _errors(path, truth, refine: bool):
    det = markers.make_detector("DICT_4X4_50")
    cells = markers.cells_across("DICT_4X4_50")
    rows = true_corners(truth)
    cap = cv2.VideoCapture(str(path))
    outward, err, height_rel, failed, index = [], [], [], 0, 0
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        gray = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
        found = markers.detect(gray, det, 1)
        if index in rows and found:
            c = found[0][1]
            if refine:
                c, edges = markers.refine_corners(gray, c, cells)
                failed += edges is None
            t = rows[index]
            outward.append(_outward(c - t, t))
            err.append(np.linalg.norm(c - t, axis=1))
            height_rel.append(markers.height_px(c) / markers.height_px(t) - 1)
        index += 1
    return np.array(outward), np.array(err), np.array(height_rel), failed


@pytest.mark.slow
@pytest.mark.parametrize("scene,height_tol", [("tilt10", 0.003), ("tilt18", 0.006)])
def test_refined_corners_carry_no_inward_bias(media, scene, height_tol):
    """tilt18 has barrel distortion, which the renderer applies by a bilinear remap of an ideal
    image: that alone leaves ~0.3 % height scatter and bias on noise-free frames, hence the looser
    height tolerance there."""
    path, truth, _ = media.scene(scene)
    out0, err0, h0, _ = _errors(path, truth, refine=False)
    out1, err1, h1, failed = _errors(path, truth, refine=True)
    assert len(out1) >= 40 and failed <= 2
    # OpenCV's sub-pixel corners sit inside the marker: markers look 2-3 % small
    assert out0.mean() < -0.25 and h0.mean() < -0.015
    # the edge-line fit removes that bias and most of the scatter
    assert abs(out1.mean()) < 0.05, out1.mean()
    assert np.sqrt(np.mean(err1 ** 2)) < 0.15 < np.sqrt(np.mean(err0 ** 2))
    assert abs(h1.mean()) < height_tol and h1.std() < 2 * height_tol


def _marker_image(size_px: float, angle_deg: float, ss: int = 16, shape=(64, 64), blur: float = 0.0,
                  gamma: float = 1.0):
    """A DICT_4X4_50 id 1 marker on white, area-sampled (ss x ss per pixel): image and true corners.
    ``gamma`` > 1: area-sampled and blurred in linear light, then through the tone curve
    ``linear ** (1 / gamma)`` (levels 30 and 230 the same either way)."""
    cells = (cv2.aruco.generateImageMarker(markers.get_dictionary("DICT_4X4_50"), 1, 6, borderBits=1) > 127)
    h, w = shape
    c0 = np.array([w / 2 - 0.37, h / 2 + 0.21])
    a = np.radians(angle_deg)
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    ys, xs = np.meshgrid((np.arange(h * ss) + 0.5) / ss - 0.5, (np.arange(w * ss) + 0.5) / ss - 0.5, indexing="ij")
    P = np.c_[xs.ravel(), ys.ravel()]  # sub-pixel centres; pixel (i, j) covers [i-0.5, i+0.5]
    local = (P - c0) @ R / size_px + 0.5  # marker coordinates 0..1 (x right, y down)
    col, row = np.floor(local[:, 0] * 6).astype(int), np.floor(local[:, 1] * 6).astype(int)
    inside = (col >= 0) & (col < 6) & (row >= 0) & (row < 6)
    white = np.ones(len(P), bool)
    white[inside] = cells[row[inside], col[inside]]
    lo, hi = (30 / 255) ** gamma, (230 / 255) ** gamma
    img = (lo + (hi - lo) * white.reshape(h, ss, w, ss).mean(axis=(1, 3))).astype(np.float32)
    if blur:
        img = cv2.GaussianBlur(img, (0, 0), blur)
    img = 255 * img ** (1 / gamma)
    corners = c0 + (np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float) - 0.5) * size_px @ R.T
    return np.clip(img + 0.5, 0, 255).astype(np.uint8), corners


@pytest.mark.parametrize("size_px,angle,blur", [(13.0, 0.0, 0.0), (17.3, 7.0, 0.0), (24.6, 31.0, 0.8),
                                                (30.0, -12.0, 1.2)])
def test_corners_exact_on_area_sampled_markers(size_px, angle, blur):
    img, truth = _marker_image(size_px, angle, blur=blur)
    found = markers.detect(img, markers.make_detector("DICT_4X4_50"))
    assert [i for i, _ in found] == [1]
    refined, edges = markers.refine_corners(img, found[0][1], 6)
    assert edges is not None
    truth = markers.order_corners(truth)
    assert np.abs(refined - truth).max() < 0.05, np.abs(refined - truth).max()
    assert abs(markers.height_px(refined) / markers.height_px(truth) - 1) < 0.002


def test_the_border_tells_a_tone_curve_from_a_blur_and_takes_it_back():
    """A blur in the grey levels moves no edge, and the black border's bar agrees with the fitted
    sides (shift ~0; a blur near a third of a cell moves them a little, and the bar says so). A
    blur in linear light through a tone curve (gamma 2.2) moves every edge into the black: the
    fitted marker is small, the border says by how much, and the levels taken back through the
    curve found from it (``tone.fit_gamma``) give the true corners again. So does a curve that
    darkens edges blended in grey levels (gamma under 1), where the edges are sharp."""
    from stature import tone

    cells = markers.marker_cells("DICT_4X4_50", 1)
    views = [(16.0 + 2.3 * k, -20.0 + 9.0 * k) for k in range(6)]
    shifts, patches, truths = {}, [], []
    for kind, gamma, blur in (("grey levels", 1.0, 0.5), ("linear light", 2.2, 0.9)):
        shifts[kind] = []
        for size, angle in views:
            img, truth = _marker_image(size, angle, blur=blur, gamma=gamma)
            corners = markers.order_corners(truth) + (0.4, -0.3)  # (the detector misses some of these)
            quad, edges = markers.refine_corners(img, corners, 6)
            oriented = markers.oriented_cells(img, quad, cells)
            assert edges is not None and oriented is not None
            shifts[kind].append(np.median(markers.border_shifts(img, quad, edges, oriented)))
            if gamma > 1:
                patches.append(tone.patch_around(img, corners, cells))
                truths.append(markers.order_corners(truth))
                inside = np.linalg.norm(quad - quad.mean(axis=0), axis=1) - np.linalg.norm(truths[-1] - quad.mean(axis=0), axis=1)
                assert inside.mean() < -0.25, inside  # the fitted corners sit well inside the true ones
    assert np.abs(shifts["grey levels"]).max() < 0.04, shifts
    assert min(shifts["linear light"]) > 0.2, shifts  # (0.24-0.49 px)
    patches = patches * 8  # (enough bars to judge: 6 views, ~2-6 bars each)
    fit = tone.fit_gamma(patches)
    assert fit is not None and 1.9 < fit.gamma < 2.5 and abs(fit.shift_after_px) < 0.02, fit
    for patch, truth in zip(patches, truths):  # (gamma 2.02: the corners 0.38-0.71 px inside before, now within 0.09)
        again, edges = tone.refit(patch, fit.gamma)
        centre = truth.mean(axis=0)
        outward = np.linalg.norm(again - centre, axis=1) - np.linalg.norm(truth - centre, axis=1)
        assert edges is not None and abs(outward.mean()) < 0.1 and np.abs(again - truth).max() < 0.15, (outward, again - truth)
    # edges blended in grey levels, then a curve that darkens the mid-tones: the sides sit outside
    darkened = []
    for size, angle in views:
        img, truth = _marker_image(size, angle)
        img = np.clip(255 * (img / 255.0) ** (1 / 0.6) + 0.5, 0, 255).astype(np.uint8)
        darkened.append((tone.patch_around(img, markers.order_corners(truth) + (0.4, -0.3), cells),
                         markers.order_corners(truth)))
    fit = tone.fit_gamma([p for p, _ in darkened] * 8, blur_px=0.1)  # (0.604: corners 0.13 px out, now 0.006)
    assert fit is not None and fit.shift_px < -0.05 and 0.5 < fit.gamma < 0.75, fit
    for patch, truth in darkened:
        again, edges = tone.refit(patch, fit.gamma)
        assert edges is not None and np.abs(again - truth).max() < 0.06, again - truth
    # ... but sides outside the true ones on soft edges may be the edge fit's own (a blur near a
    # third of a cell): not taken for a curve
    assert tone.fit_gamma([p for p, _ in darkened] * 8, blur_px=0.9) is None


@pytest.mark.slow
def test_a_narrow_white_border_is_not_taken_for_the_marker(tmp_path):
    """A board whose white reaches only a tenth of the marker's side around it (0.6 of a cell; the
    ground beyond is darker): the fitted markers are their true size (before: 0.7 % small, so every
    height 0.7 % too tall), those whose white is too narrow to fit left unfitted."""
    from dataclasses import replace

    from stature import synth
    from stature.camera import Camera

    cam = Camera.from_pose((640, 480), 600, 2.5, 10.0, 2.0)
    sweep = replace(synth.MarkerSweep(n_frames=60), board_quiet_frac=0.1)
    truth = synth.render_marker_video(str(tmp_path / "m.mp4"), cam, sweep=sweep, seed=3)
    det, rows = markers.make_detector("DICT_4X4_50"), true_corners(truth)
    cap = cv2.VideoCapture(str(tmp_path / "m.mp4"))
    fitted, failed = [], 0
    for index in range(sweep.n_frames):
        ok, frame = cap.read()
        found = markers.detect(cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY), det, 1) if ok else []
        if index in rows and found:
            corners, edges = markers.refine_corners(cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY), found[0][1], 6)
            if edges is None:
                failed += 1
            else:
                fitted.append(markers.height_px(corners) / markers.height_px(rows[index]) - 1)
    assert len(fitted) >= 25 and len(fitted) >= failed, (len(fitted), failed)  # the calibration uses the fitted alone
    assert abs(np.mean(fitted)) < 0.002, np.mean(fitted)


def test_order_corners_starts_top_left_whatever_the_print_rotation():
    quad = np.array([[10.0, 10], [30, 11], [29, 31], [9, 30]])  # TL, TR, BR, BL (clockwise on screen)
    for k in range(4):
        np.testing.assert_array_equal(markers.order_corners(np.roll(quad, k, axis=0)), quad)


def test_marker_measures_and_edges():
    quad = np.array([[10.0, 10], [30, 12], [30, 32], [10, 30]])
    assert markers.height_px(quad) == pytest.approx(20.0)
    assert markers.lower_edge_y(quad) == pytest.approx(31.0)
    assert markers.wholly_inside(quad, (40, 40))
    assert not markers.wholly_inside(quad, (31, 40))
    assert markers.cells_across("DICT_4X4_50") == 6 and markers.cells_across("DICT_6X6_250") == 8
    with pytest.raises(ValueError, match="unknown ArUco dictionary"):
        markers.get_dictionary("DICT_9X9_1")


def test_detection_is_restricted_to_dictionary_and_id():
    img, _ = _marker_image(24.0, 5.0)
    assert markers.detect(img, markers.make_detector("DICT_4X4_50"), marker_id=2) == []
    assert markers.detect(img, markers.make_detector("DICT_6X6_250")) == []
    found = markers.scan_dictionaries([img])
    assert found.get("DICT_4X4_50") == [1] and "DICT_6X6_50" not in found
