"""Walker calibration: cameras recovered from simulated hand marks of people of known height."""

import numpy as np
import pytest

from _walker_sim import fov_focal, simulate_walk, write_csv
from stature.calibration import Calibration
from stature.camera import Camera
from stature.errors import UserError
from stature.points import NO_GAIT, measure_points, points_from_rows
from stature.walkers import calibrate_from_walkers, camera_parameters, camera_with, fit_walkers

# image size, horizontal fov, camera height, tilt, roll, pairs, noise px
CASES = [
    ((1280, 720), 70, 3.0, 15, 2.0, 20, 1.5),
    ((720, 480), 60, 6.0, 30, -5.0, 25, 1.0),
    ((1280, 720), 55, 8.0, 40, 1.0, 30, 2.0),
    ((720, 480), 60, 2.6, 5, 0.0, 30, 1.5),
    ((1280, 720), 45, 4.0, 20, 8.0, 12, 1.5),
    ((1280, 720), 60, 2.2, 10, -3.0, 25, 1.0),
]


def _camera(size, hfov, height, tilt, roll, k1=0.0):
    return Camera.from_pose(size, fov_focal(size[0], hfov), height, tilt, roll, dist=(k1, 0, 0, 0, 0))


def _table(walks, size):
    return points_from_rows([r for w in walks for r in w.rows()], need_height=True, image_size=size)


@pytest.mark.parametrize("case", CASES, ids=[f"{c[0][0]}x{c[0][1]}-h{c[2]}-t{c[3]}-r{c[4]}" for c in CASES])
def test_recovers_camera_and_heights(case):
    size, hfov, height, tilt, roll, n_pairs, noise = case
    truth = _camera(size, hfov, height, tilt, roll)
    rng = np.random.default_rng(abs(hash(case)) % 2**32)
    # the reference walker is marked where they are at least a sixth of the image tall
    walker = simulate_walk(truth, 1.78, n_pairs, rng, noise_px=noise, n_outliers=1, min_path_m=6.0,
                           min_height_px=size[1] / 6)
    camera, report = fit_walkers(_table([walker], size), size)
    got, want = camera_parameters(camera), camera_parameters(truth)
    sig = report["sigmas"]
    assert report["parameters"][:4] == ["focal_px", "pitch_deg", "roll_deg", "camera_height_m"]
    for name in ("focal_px", "pitch_deg", "roll_deg", "camera_height_m"):
        assert abs(got[name] - want[name]) < 4 * sig[name] + 1e-3 * abs(want[name]), name
    assert abs(got["pitch_deg"] - tilt) < 3.0
    assert abs(got["roll_deg"] - roll) < 3.0
    assert 0.5 * noise < report["mark_noise_px"] < 2.0 * noise
    cov = np.asarray(report["covariance"])
    assert cov.shape == (len(report["parameters"]),) * 2 and np.all(np.linalg.eigvalsh(cov) > 0)
    # others measured with it, each alone: within a few cm of the truth and inside their intervals
    # (wider where they walk far from the calibration walker's path)
    cal = Calibration(image_size=size, source={"kind": "walkers"}, camera=camera, camera_report=report)
    others = [simulate_walk(truth, h, 15, rng, person=f"o{i}", noise_px=noise) for i, h in enumerate((1.64, 1.72, 1.86))]
    errors = []
    for other in others:
        person = measure_points(other.rows(with_height=False), cal)["people"][0]
        errors.append(person["height_m"] - other.height_m)
        lo, hi = person["interval_m"]
        assert lo - 0.01 < other.height_m < hi + 0.01
    assert np.max(np.abs(errors)) < 0.06 and np.mean(np.abs(errors)) < 0.04


def test_two_known_walkers_and_a_gross_outlier_are_handled():
    size = (1280, 720)
    truth = _camera(size, 65, 3.5, 18, -1.0)
    rng = np.random.default_rng(7)
    walks = [simulate_walk(truth, h, 12, rng, person=p, n_outliers=2, outlier_px=(25, 40))
             for p, h in (("a", 1.70), ("b", 1.84))]
    camera, report = fit_walkers(_table(walks, size), size)
    assert abs(camera.height_m - 3.5) < 0.12
    assert report["n_outliers"] >= 3  # the slips of 25-40 px stand out
    flagged = {(p["person"], p["frame"]) for p in report["per_pair"] if p["outlier"]}
    injected = {(w.person, int(f)) for w in walks for f, bad in zip(w.frames, w.outlier) if bad}
    assert len(flagged & injected) >= 3
    assert set(report["walker_dip_m"]) == {"a", "b"}


def test_gait_model_removes_the_camera_height_bias():
    """Walking heads sit 0-4 cm below standing height: ignoring it inflates the camera height by
    about dip / H (1 %); the gait model takes it out."""
    size = (1280, 720)
    truth = _camera(size, 60, 5.0, 25, 0.0)
    err_model, err_naive = [], []
    for seed in range(3):
        rng = np.random.default_rng(100 + seed)
        walks = [simulate_walk(truth, h, 30, rng, person=p, noise_px=0.5, gait_amplitude_m=0.04, min_path_m=8.0)
                 for p, h in (("a", 1.70), ("b", 1.80), ("c", 1.75))]
        table = _table(walks, size)
        err_model.append(fit_walkers(table, size)[0].height_m - 5.0)
        err_naive.append(fit_walkers(table, size, gait=NO_GAIT)[0].height_m - 5.0)
    assert np.mean(err_naive) > 0.03  # ~ +1 %: 5 cm
    assert abs(np.mean(err_model)) < 0.5 * np.mean(err_naive)


def test_base_calibration_is_refined_with_walkers():
    size = (1280, 720)
    truth = _camera(size, 70, 3.0, 15, 1.0)
    rng = np.random.default_rng(11)
    walker = simulate_walk(truth, 1.76, 15, rng)
    names = ["focal_px", "pitch_deg", "roll_deg", "camera_height_m"]
    base_cam = camera_with(truth, {"camera_height_m": 3.02, "pitch_deg": 15.3})
    sig = np.array([20.0, 0.3, 0.3, 0.02])
    base = Calibration(image_size=size, source={"kind": "marker-video"}, camera=base_cam,
                       camera_report={"parameters": names, "covariance": np.diag(sig**2).tolist()},
                       rules={"linear": {"name": "linear", "params": [0.0, 0.01]}}, chosen_rule="linear")
    camera, report = fit_walkers(_table([walker], size), size, base=base)
    assert report["base_prior"] is True
    for i, name in enumerate(names):  # the joint estimate is no less certain than the base alone
        assert report["sigmas"][name] <= sig[i] * 1.001
    assert abs(camera.height_m - 3.0) < 0.04
    no_cov = Calibration(image_size=size, camera=base_cam)
    _, report = fit_walkers(_table([walker], size), size, base=no_cov)
    assert any("no parameter covariance" in w for w in report["warnings"])


def test_calibrate_from_walkers_csv_keeps_base_rules(tmp_path):
    size = (720, 480)
    truth = _camera(size, 60, 4.0, 22, 0.0)
    walker = simulate_walk(truth, 1.81, 14, np.random.default_rng(3))
    path = tmp_path / "walkers.csv"
    write_csv(path, [walker])
    cal = calibrate_from_walkers(str(path), size)
    assert cal.source["kind"] == "walkers" and cal.rules == {} and cal.camera is not None
    assert cal.source["people"] == [{"id": "p1", "height_m": 1.81, "n_pairs": 14}]
    base = Calibration(image_size=size, source={"kind": "marker-video"}, camera=truth,
                       rules={"linear": {"name": "linear", "params": [0.0, 0.01]}}, chosen_rule="linear")
    combined = calibrate_from_walkers(str(path), size, base=base)
    assert combined.rules == base.rules and combined.source["base"] == {"kind": "marker-video"}
    again = Calibration.from_dict(cal.to_dict())  # CAL.json round trip
    assert again.camera_report["parameters"] == cal.camera_report["parameters"]


def test_camera_with_round_trips_the_parameters():
    cam = Camera.from_pose((1280, 720), 900.0, 3.3, 17.0, -4.0, yaw_deg=30.0, position_xy=(1.0, -2.0))
    values = camera_parameters(cam)
    assert values["focal_px"] == pytest.approx(900.0) and values["pitch_deg"] == pytest.approx(17.0)
    assert values["roll_deg"] == pytest.approx(-4.0) and values["camera_height_m"] == pytest.approx(3.3)
    moved = camera_with(cam, {"pitch_deg": 20.0, "camera_height_m": 4.0, "k1": -0.1})
    assert camera_parameters(moved)["pitch_deg"] == pytest.approx(20.0)
    assert moved.center[:2] == pytest.approx(cam.center[:2])
    assert moved.angles_deg()["yaw_deg"] == pytest.approx(30.0)
    assert moved.dist[0] == pytest.approx(-0.1)
    with pytest.raises(ValueError):
        camera_with(cam, {"yaw": 1.0})


# ------------------------------------------------------------------------------ refusals
def _rows(n=8, **over):
    rng = np.random.default_rng(0)
    truth = _camera((1280, 720), 70, 3.0, 15, 0.0)
    rows = simulate_walk(truth, 1.75, n, rng, min_path_m=6.0).rows()
    for r in rows:
        r.update(over)
    return rows


def _fit(rows, size=(1280, 720)):
    return fit_walkers(points_from_rows(rows, need_height=True, image_size=size), size)


def test_too_few_pairs_are_refused():
    with pytest.raises(UserError, match="at least 5"):
        _fit(_rows(4))


def test_pairs_all_at_one_distance_are_refused():
    rows = [{"frame": i, "head_x": 300 + 40 * i, "head_y": 200 + (i % 2), "foot_x": 300 + 40 * i, "foot_y": 380,
             "height_m": 1.75} for i in range(10)]
    with pytest.raises(UserError, match="one distance"):
        _fit(rows)


def test_pairs_on_one_spot_cannot_fix_the_camera():
    rng = np.random.default_rng(1)
    rows = [{"frame": i, "head_x": 600 + rng.normal(0, 1.0), "head_y": 150 + rng.normal(0, 1) + 60 * (i % 2),
             "foot_x": 600 + rng.normal(0, 1.0), "foot_y": 400 + 90 * (i % 2), "height_m": 1.75} for i in range(10)]
    with pytest.raises(UserError, match="cannot fix the camera"):
        _fit(rows)


@pytest.mark.parametrize("bad, message", [
    ({"head_y": "abc"}, "head_y is not a number"),
    ({"foot_x": "nan"}, "not a finite number"),
    ({"height_m": "175"}, "height_m must be"),
    ({"head_y": 900}, "outside the 1280x720 image"),
    ({"frame": "1.5"}, "whole number"),
    ({"frame": "-7"}, "whole number from 0"),
    ({"person": ["a", "b"]}, "person must be a name or a number"),
    ({"walking": "maybe"}, "walking must be 1 or 0"),
])
def test_bad_values_are_refused(bad, message):
    rows = _rows()
    rows[3].update(bad)
    with pytest.raises(UserError, match=message):
        _fit(rows)


def test_heads_below_feet_are_refused():
    rows = _rows()
    r = rows[2]
    r["head_y"], r["foot_y"] = r["foot_y"], r["head_y"]
    with pytest.raises(UserError, match="not above the foot"):
        _fit(rows)


def test_one_person_with_two_heights_is_refused():
    rows = _rows()
    for r in rows:
        r["person"] = "a"
    rows[0]["height_m"] = "1.60"
    with pytest.raises(UserError, match="two different heights"):
        _fit(rows)


def test_csv_problems_are_one_line_errors(tmp_path):
    missing = tmp_path / "missing.csv"
    missing.write_text("frame,head_x,head_y,foot_x,foot_y\n1,2,3,4,5\n")
    with pytest.raises(UserError, match="lacks column.*height_m"):
        calibrate_from_walkers(str(missing), (1280, 720))
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    with pytest.raises(UserError, match="empty"):
        calibrate_from_walkers(str(empty), (1280, 720))
    with pytest.raises(UserError, match="not found"):
        calibrate_from_walkers(str(tmp_path / "nope.csv"), (1280, 720))
    with pytest.raises(UserError, match="--image-size"):
        calibrate_from_walkers(str(missing), None)
    header_only = tmp_path / "header.csv"
    header_only.write_text("frame,head_x,head_y,foot_x,foot_y,height_m\n")
    with pytest.raises(UserError, match="no rows"):
        calibrate_from_walkers(str(header_only), (1280, 720))
    for err_path in (missing, empty, header_only):
        try:
            calibrate_from_walkers(str(err_path), (1280, 720))
        except UserError as err:
            assert "\n" not in str(err)


def test_radial_distortion_is_fitted_only_when_the_points_show_it():
    size = (1280, 720)
    for k1, expect in ((-0.15, "k1"), (0.0, "core")):
        truth = _camera(size, 90, 3.0, 15, 1.0, k1=k1)
        rng = np.random.default_rng(0)
        walks = [simulate_walk(truth, h, 30, rng, person=p) for p, h in (("a", 1.70), ("b", 1.80))]
        camera, report = fit_walkers(_table(walks, size), size)
        assert report["model_selection"]["chosen"] == expect
        assert camera.dist[0] == pytest.approx(k1, abs=0.02)
        assert ("k1" in report["parameters"]) == (expect == "k1")


def test_five_pairs_each_of_two_walkers_fix_the_camera_within_its_sigmas():
    size = (720, 480)
    truth = _camera(size, 60, 3.5, 20, -2.0)
    want = camera_parameters(truth)
    for seed in range(3):
        rng = np.random.default_rng(seed)
        walks = [simulate_walk(truth, h, 5, rng, person=p, min_path_m=6.0) for p, h in (("a", 1.68), ("b", 1.82))]
        camera, report = fit_walkers(_table(walks, size), size)
        got = camera_parameters(camera)
        for name in report["parameters"]:
            assert abs(got[name] - want[name]) < 4 * report["sigmas"][name], (seed, name)
