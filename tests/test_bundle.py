"""Bundle adjustment on exact projections of marker corners (plus noise): camera and heights."""

import numpy as np
import pytest

from stature.bundle import (board_corners_world, height_sigma, marker_corners_local,
                            project_points, solve_camera)
from stature.camera import Camera

SIZE = (1280, 720)


def sweep_corners(cam: Camera, n=40, noise=0.2, on_floor=False, seed=0, size_m=0.2, margin_m=0.05,
                  lateral=0.9, near=2.0, far=12.0):
    rng = np.random.default_rng(seed)
    local = marker_corners_local(size_m, margin_m, on_floor)
    out = []
    while len(out) < n:
        Y = rng.uniform(near, far)
        X = rng.uniform(-0.5, 0.5) * Y * lateral
        yaw = np.arctan2(-X, Y) + rng.normal(0, 0.2)
        world = board_corners_world(local, np.array([yaw]), np.array([[X, Y]]))[0]
        px = cam.project(world)
        w, h = cam.image_size
        if np.all(cam.depth(world) > 0) and np.all((px > 2) & (px < np.array([w - 2, h - 2]))):
            out.append(px + rng.normal(0, noise, px.shape))
    return np.array(out)


def person_errors(truth: Camera, solved: Camera, n=300, height=1.8):
    rng = np.random.default_rng(5)
    feet = np.c_[rng.uniform(-2.5, 2.5, n), rng.uniform(3, 12, n), np.zeros(n)]
    sole, head = truth.project(feet), truth.project(feet + [0, 0, height])
    w, h = truth.image_size
    seen = np.all((sole >= 0) & (sole < [w, h]), axis=1) & np.all((head >= 0) & (head < [w, h]), axis=1)
    assert seen.sum() > 50
    return solved.heights(head[seen], sole[seen]) - height, head[seen], sole[seen]


def test_projection_matches_opencv():
    cam = Camera.from_pose(SIZE, 900, 2.5, 12, 3, dist=(-0.2, 0.05, 0.001, -0.002, 0.01))
    pts = np.random.default_rng(0).uniform([-2, 3, 0], [2, 10, 2], (50, 3))
    np.testing.assert_allclose(project_points(pts, cam.K, cam.dist, cam.R, cam.center), cam.project(pts), atol=1e-9)


def test_local_corners_are_the_upright_and_floor_squares():
    up = marker_corners_local(0.2, 0.05, False)
    assert np.allclose(up[:, 2], [0.25, 0.25, 0.05, 0.05])
    flat = marker_corners_local(0.2, 0.05, True)
    assert np.allclose(flat[:, 2], 0) and np.allclose(np.ptp(flat[:, :2], axis=0), 0.2)


@pytest.mark.parametrize("pitch,roll,dist,on_floor", [
    (0, 0, (0, 0), False),
    (10, 3, (0, 0), False),
    (18, -5, (-0.2, 0.05), False),
    (25, 2, (0, 0), True),
])
def test_recovers_camera_and_person_heights(pitch, roll, dist, on_floor):
    truth = Camera.from_pose(SIZE, 900, 2.5, pitch, roll, dist=(*dist, 0, 0, 0))
    corners = sweep_corners(truth, on_floor=on_floor, seed=pitch)
    solved, rep = solve_camera(corners, SIZE, 0.2, 0.05, on_floor=on_floor)
    p, s = rep["solved"], rep["sigmas"]
    assert rep["residual_rms_px"] == pytest.approx(0.2 * np.sqrt(1 - 20 / 320), rel=0.25)
    assert abs(p["pitch_deg"] - pitch) < max(0.3, 4 * s["pitch_deg"])
    assert abs(p["roll_deg"] - roll) < max(0.3, 4 * s["roll_deg"])
    assert abs(p["camera_height_m"] - 2.5) < max(0.03, 4 * s["camera_height_m"])
    assert abs(p["focal_px"] - 900) < 4 * s["focal_px"]
    assert abs(p["k1"] - dist[0]) < 4 * s["k1"] + 0.01
    err, _, _ = person_errors(truth, solved)
    assert np.sqrt(np.mean(err ** 2)) < 0.005 and np.abs(err).max() < 0.012
    assert np.shape(rep["covariance"]) == (len(rep["parameters"]),) * 2
    assert rep["values"] == [p[n] for n in rep["parameters"]]
    assert not rep["warnings"]


def test_level_camera_focal_weak_but_heights_fine():
    truth = Camera.from_pose(SIZE, 900, 1.6, 0.0)
    corners = sweep_corners(truth, seed=3)
    solved, rep = solve_camera(corners, SIZE, 0.2, 0.05)
    err, _, _ = person_errors(truth, solved)
    assert rep["sigmas"]["focal_px"] > 0.01 * 900  # weakly determined ...
    assert np.abs(err).max() < 0.012  # ... but the heights hardly depend on it


def test_fixed_intrinsics_solve_only_the_pose():
    truth = Camera.from_pose(SIZE, 1000, 3.0, 14, -2, dist=(-0.1, 0.02, 0, 0, 0))
    corners = sweep_corners(truth, seed=7)
    solved, rep = solve_camera(corners, SIZE, 0.2, 0.05, intrinsics=(truth.K, truth.dist))
    assert rep["parameters"] == ["pitch_deg", "roll_deg", "camera_height_m"]
    np.testing.assert_allclose(solved.K, truth.K)
    assert abs(rep["solved"]["camera_height_m"] - 3.0) < 0.02


def test_rejects_outlier_frames():
    truth = Camera.from_pose(SIZE, 900, 2.5, 10, 0)
    corners = sweep_corners(truth, seed=11)
    corners[5] += np.array([[30, 0], [0, 25], [-20, 5], [10, -30]])
    _, rep = solve_camera(corners, SIZE, 0.2, 0.05)
    assert rep["frames_rejected"] == [5]
    assert rep["residual_rms_px"] < 0.3


def test_warns_about_a_short_central_sweep():
    truth = Camera.from_pose(SIZE, 900, 2.5, 10, 0)
    corners = sweep_corners(truth, n=15, seed=2, lateral=0.15, near=6.0, far=7.0)
    _, rep = solve_camera(corners, SIZE, 0.2, 0.05)
    text = " ".join(rep["warnings"])
    assert "only 15 marker frames" in text
    assert "from near the camera to the far end" in text
    assert "width" in text


def test_principal_point_solved_when_it_is_off_centre_and_supported():
    truth = Camera.from_pose(SIZE, 900, 2.5, 15, 0, principal_point=(700.0, 330.0), dist=(-0.15, 0.03, 0, 0, 0))
    corners = sweep_corners(truth, n=60, noise=0.05, seed=4, near=1.5)
    solved, rep = solve_camera(corners, SIZE, 0.2, 0.05)  # "auto": the data supports it here
    assert rep["principal_point_solved"]
    assert abs(solved.K[0, 2] - 700) < 4 * rep["sigmas"]["cx_px"] + 1
    assert abs(solved.K[1, 2] - 330) < 4 * rep["sigmas"]["cy_px"] + 1


def test_covariance_predicts_the_scatter_of_repeated_calibrations():
    """The reported sigmas match the spread of solutions over independent noise draws, and
    height_sigma propagates the covariance into height errors of the size actually seen."""
    truth = Camera.from_pose(SIZE, 900, 2.5, 12, 2)
    sols, sigmas, predicted_h, actual_h = [], [], [], []
    rng = np.random.default_rng(0)
    feet = np.c_[rng.uniform(-2, 2, 40), rng.uniform(4, 10, 40), np.zeros(40)]
    sole, head = truth.project(feet), truth.project(feet + [0, 0, 1.8])
    for seed in range(6):
        solved, rep = solve_camera(sweep_corners(truth, seed=100 + seed), SIZE, 0.2, 0.05)
        sols.append([rep["solved"][n] for n in ("pitch_deg", "camera_height_m")])
        sigmas.append([rep["sigmas"][n] for n in ("pitch_deg", "camera_height_m")])
        predicted_h.append(height_sigma(solved, rep, head, sole).mean())
        actual_h.append(np.mean(solved.heights(head, sole) - 1.8))
    scatter = np.std(sols, axis=0, ddof=1)
    predicted = np.mean(sigmas, axis=0)
    assert np.all(scatter < 2.5 * predicted) and np.all(scatter > predicted / 2.5)
    assert np.std(actual_h, ddof=1) < 2.5 * np.mean(predicted_h)
    assert 0.0003 < np.mean(predicted_h) < 0.01


def test_height_sigma_without_covariance_is_zero_and_ignores_unknown_names():
    cam = Camera.from_pose(SIZE, 900, 2.5, 12, 2)
    px = np.array([[600.0, 300.0]]), np.array([[600.0, 500.0]])
    assert height_sigma(cam, {}, *px).tolist() == [0.0]
    only_gait = {"parameters": ["gait_dip"], "covariance": [[0.01]]}
    assert height_sigma(cam, only_gait, *px).tolist() == [0.0]
    with_height = {"parameters": ["camera_height_m", "gait_dip"], "covariance": [[0.01 ** 2, 0], [0, 1]]}
    # heights scale with the camera height: 1 cm of camera height -> 1.8 m * 0.01 / 2.5 of person
    assert height_sigma(cam, with_height, *px)[0] == pytest.approx(cam.height(*px) * 0.01 / 2.5, rel=1e-3)


def test_camera_with_parameters_round_trip():
    cam = Camera.from_pose(SIZE, 900, 2.5, 12, 3, yaw_deg=20, position_xy=(1, 2), dist=(-0.1, 0.01, 0, 0, 0))
    same = cam.with_parameters({})
    np.testing.assert_allclose(same.R, cam.R, atol=1e-12)
    np.testing.assert_allclose(same.tvec, cam.tvec, atol=1e-12)
    moved = cam.with_parameters({"camera_height_m": 3.0, "pitch_deg": 5.0, "focal_px": 950, "k2": 0.2})
    assert moved.height_m == pytest.approx(3.0) and moved.angles_deg()["pitch_deg"] == pytest.approx(5.0)
    assert moved.angles_deg()["yaw_deg"] == pytest.approx(20.0) and moved.focal_px == pytest.approx(950)
    assert np.allclose(moved.center[:2], [1, 2]) and moved.dist[1] == 0.2 and moved.dist[0] == -0.1
