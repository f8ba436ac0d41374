"""The geometry core: single-view metrology must be exact for any tilt, roll, distortion and place."""

import json

import numpy as np
import pytest

from stature.camera import Camera, camera_from_dict, rotation_from_angles, angles_from_rotation


CAMERAS = [
    dict(image_size=(640, 480), focal_px=560, camera_height_m=1.6, pitch_deg=0),
    dict(image_size=(640, 480), focal_px=600, camera_height_m=2.5, pitch_deg=12, roll_deg=4),
    dict(image_size=(1280, 720), focal_px=1000, camera_height_m=3.2, pitch_deg=18, roll_deg=-6, yaw_deg=20),
    dict(image_size=(640, 480), focal_px=500, camera_height_m=1.0, pitch_deg=5, dist=(-0.25, 0.06, 0, 0, 0)),
    dict(image_size=(768, 576), focal_px=900, camera_height_m=7.0, pitch_deg=40, roll_deg=2),
]


@pytest.mark.parametrize("spec", CAMERAS)
def test_heights_are_exact_anywhere_in_view(spec):
    cam = Camera.from_pose(**spec)
    rng = np.random.default_rng(0)
    feet = np.c_[rng.uniform(-3, 3, 200), rng.uniform(3, 25, 200), np.zeros(200)]
    heights = rng.uniform(1.4, 2.1, 200)
    heads = feet + np.c_[np.zeros(200), np.zeros(200), heights]
    sole_px, head_px = cam.project(feet), cam.project(heads)
    w, h = spec["image_size"]
    seen = (cam.depth(feet) > 0) & (cam.depth(heads) > 0)
    for px in (sole_px, head_px):
        seen &= (px[:, 0] >= 0) & (px[:, 0] < w) & (px[:, 1] >= 0) & (px[:, 1] < h)
    assert seen.sum() > 20
    got = cam.heights(head_px[seen], sole_px[seen])
    np.testing.assert_allclose(got, heights[seen], atol=1e-6)
    np.testing.assert_allclose(cam.ground_points(sole_px[seen]), feet[seen], atol=1e-6)


def test_pose_angles_round_trip():
    for pitch, roll, yaw in [(0, 0, 0), (12.5, -3, 40), (18, 7, -100), (60, 1, 5)]:
        got = angles_from_rotation(rotation_from_angles(pitch, roll, yaw))
        np.testing.assert_allclose(got, (pitch, roll, yaw), atol=1e-9)
    cam = Camera.from_pose((640, 480), 600, 2.2, 15, 3)
    assert cam.height_m == pytest.approx(2.2)
    assert cam.angles_deg()["pitch_deg"] == pytest.approx(15)


def test_pitch_down_moves_horizon_up():
    level = Camera.from_pose((640, 480), 600, 1.6, 0)
    tilted = Camera.from_pose((640, 480), 600, 1.6, 10)
    far = np.array([[0, 1000.0, 1.6]])
    assert level.project(far)[0, 1] == pytest.approx(239.5, abs=0.1)
    assert tilted.project(far)[0, 1] < 239.5 - 600 * np.tan(np.radians(10)) + 1


def test_dict_round_trip_and_refusals():
    cam = Camera.from_pose((640, 480), 600, 2.5, 12, 4, dist=(-0.1, 0.01, 0, 0, 0))
    d = cam.to_dict()
    back = camera_from_dict(d)
    np.testing.assert_allclose(back.K, cam.K)
    np.testing.assert_allclose(back.rvec, cam.rvec)
    with pytest.raises(ValueError, match="differs from the video"):
        camera_from_dict(d, expect_size=(1280, 720))
    bad = {**d, "K": [[1, 0], [0, 1]]}
    with pytest.raises(ValueError, match="K must be 3x3"):
        camera_from_dict(bad)
    bad = {**d, "rvec": [[1, 0, 0], [0, 1, 0], [0, 0.5, 1]]}
    with pytest.raises(ValueError, match="not a rotation"):
        camera_from_dict(bad)
    bad = {**d, "tvec": [0, float("nan"), 1]}
    with pytest.raises(ValueError, match="NaN"):
        camera_from_dict(bad)
    bad = {**d, "tvec": [0, 0]}
    with pytest.raises(ValueError, match="tvec"):
        camera_from_dict(bad)
    under = Camera.from_pose((640, 480), 600, -1.0, 0).to_dict()
    with pytest.raises(ValueError, match="above the ground"):
        camera_from_dict(under)
    for size, words in (([float("inf"), 480], "two positive integers"), ([1e30, 480], "no video's"),
                        ([True, 480], "two positive integers"), ("640x480", "two positive integers")):
        with pytest.raises(ValueError, match=words):
            camera_from_dict({**d, "image_size": size})
    for extras in (5, [1, 2], "abc"):
        with pytest.raises(ValueError, match="extras must be a JSON object"):
            camera_from_dict({**d, "extras": extras})


def test_a_camera_file_nested_too_deep_or_with_a_byte_order_mark(tmp_path):
    from stature.calibration import load_calibration
    from stature.errors import UserError

    cam = Camera.from_pose((640, 480), 600, 2.5, 12).to_dict()
    path = tmp_path / "CAMERA.json"
    path.write_bytes(b"\xef\xbb\xbf" + json.dumps(cam).encode())  # as some Windows editors save it
    assert load_calibration(str(path)).camera.image_size == (640, 480)
    path.write_text("[" * 60000)
    with pytest.raises(UserError, match="nests too deep"):
        load_calibration(str(path))
