"""Heights from hand-marked head/foot points, and the measure-points command end to end."""

import importlib.util
import json

import numpy as np
import pytest

from _walker_sim import fov_focal, simulate_walk, write_csv
from stature.calibration import Calibration, load_calibration
from stature.camera import Camera
from stature.cli import main
from stature.errors import UserError
from stature.points import GaitModel, measure_points, points_from_rows, read_points_csv, robust_mean
from stature.walkers import calibrate_from_walkers, camera_parameters, camera_with

SIZE = (1280, 720)
TRUTH = Camera.from_pose(SIZE, fov_focal(SIZE[0], 65), 3.5, 18, 1.0)


def _people(rng, heights=(1.66, 1.74, 1.83), n=15, **kw):
    return [simulate_walk(TRUTH, h, n, rng, person=f"id{i}", **kw) for i, h in enumerate(heights)]


def test_true_camera_gives_standing_heights_and_honest_intervals():
    rng = np.random.default_rng(1)
    cal = Calibration(image_size=SIZE, camera=TRUTH, camera_report={"mark_noise_px": 1.5})
    errors, covered = [], []
    for _ in range(4):
        walks = _people(rng, n_outliers=1)
        result = measure_points([r for w in walks for r in w.rows(with_height=False)], cal)
        assert [p["id"] for p in result["people"]] == ["id0", "id1", "id2"]
        for w, p in zip(walks, result["people"]):
            errors.append(p["height_m"] - w.height_m)
            covered.append(p["interval_m"][0] <= w.height_m <= p["interval_m"][1])
            assert p["frames"] == w.frames.tolist() and p["n_pairs"] == len(w.frames)
            assert p["walking_height_m"] == pytest.approx(p["height_m"] - GaitModel().mean_dip_m)
    assert np.mean(np.abs(errors)) < 0.012
    assert np.mean(covered) >= 0.75
    assert any("no parameter covariance" in w for w in result["warnings"])
    point = result["per_point"][0]
    assert set(point) >= {"person", "frame", "height_m", "standing_height_m", "sigma_m", "ground_xy_m", "outlier"}


def test_a_height_no_person_has_is_measured_but_warned_of():
    cal = Calibration(image_size=SIZE, camera=TRUTH)
    foot = TRUTH.project(np.array([[0.3, 12.0, 0.0]]))[0]
    for top_m, word in ((2.9, "taller"), (0.3, "shorter")):
        head = TRUTH.project(np.array([[0.3, 12.0, top_m]]))[0]
        rows = [{"person": "p", "frame": str(k), "head_x": str(head[0]), "head_y": str(head[1]),
                 "foot_x": str(foot[0]), "foot_y": str(foot[1]), "walking": "0"} for k in range(3)]
        result = measure_points(rows, cal)
        assert result["people"][0]["height_m"] == pytest.approx(top_m, abs=0.01)
        assert sum(f"reads {top_m:.2f} m, {word} than people are" in w for w in result["warnings"]) == 1
    rows[0]["head_y"] = str(TRUTH.project(np.array([[0.3, 12.0, 1.8]]))[0][1])
    assert not any("than people are" in w for w in measure_points(rows[:1], cal)["warnings"])


def test_standing_rows_get_no_gait_correction():
    rng = np.random.default_rng(2)
    w = simulate_walk(TRUTH, 1.75, 12, rng, gait_amplitude_m=None)
    rows = w.rows(with_height=False)
    for r in rows:
        r["walking"] = "0"
    cal = Calibration(image_size=SIZE, camera=TRUTH)
    person = measure_points(rows, cal)["people"][0]
    assert abs(person["height_m"] - 1.75) < 0.015
    assert "walking_height_m" not in person and person["sigma_m"]["gait"] == 0.0


def test_robust_mean_ignores_a_gross_value():
    y = np.array([1.70, 1.71, 1.69, 1.70, 1.95, 1.705])
    mu, se, disp, z = robust_mean(y, np.full(6, 0.01))
    assert abs(mu - 1.70) < 0.006 and np.argmax(np.abs(z)) == 4


def test_walker_calibration_then_measure_points_via_the_cli(tmp_path, capsys):
    rng = np.random.default_rng(5)
    walker = simulate_walk(TRUTH, 1.79, 25, rng, min_path_m=7.0)
    walkers_csv = tmp_path / "walkers.csv"
    write_csv(walkers_csv, [walker])
    cal_path = tmp_path / "cal.json"
    if importlib.util.find_spec("stature.cli_calibrate") is not None:
        assert main(["calibrate", "--walkers", str(walkers_csv), "--image-size", "1280x720",
                     "--output", str(cal_path), "-q"]) == 0
    else:  # the calibrate command's body belongs to a colleague; the library call is the same
        calibrate_from_walkers(str(walkers_csv), SIZE).save(str(cal_path))
    cal = load_calibration(str(cal_path))
    assert cal.source["kind"] == "walkers" and cal.camera is not None
    assert "covariance" in cal.camera_report and "parameters" in cal.camera_report

    others = _people(rng)
    points_csv = tmp_path / "points.csv"
    write_csv(points_csv, others, with_height=False)
    out = tmp_path / "result.json"
    assert main(["measure-points", str(points_csv), "--calibration", str(cal_path), "--output", str(out)]) == 0
    result = json.loads(out.read_text())
    assert len(result["people"]) == 3 and result["camera_refined"] == "pooled"
    for w, p in zip(others, result["people"]):
        assert p["id"] == w.person
        assert abs(p["height_m"] - w.height_m) < 0.04
        assert p["interval_m"][0] < p["height_m"] < p["interval_m"][1]
        assert p["sigma_m"]["calibration"] > 0
    assert len(result["per_point"]) == sum(len(w.frames) for w in others)
    assert "id0" in capsys.readouterr().out


def test_measure_points_errors_exit_2_without_output(tmp_path, capsys):
    cal_path = tmp_path / "cal.json"
    Calibration(image_size=SIZE, camera=TRUTH).save(str(cal_path))
    out = tmp_path / "result.json"
    bad = tmp_path / "bad.csv"
    bad.write_text("person,frame,head_x,head_y,foot_x\na,1,2,3,4\n")
    assert main(["measure-points", str(bad), "-c", str(cal_path), "-o", str(out)]) == 2
    assert "lacks column(s) foot_y" in capsys.readouterr().err and not out.exists()
    bad.write_text("person,frame,head_x,head_y,foot_x,foot_y\na,1,600,100,600,90\n")
    assert main(["measure-points", str(bad), "-c", str(cal_path), "-o", str(out)]) == 2
    assert "not above the foot" in capsys.readouterr().err and not out.exists()
    bad.write_text("person,frame,head_x,head_y,foot_x,foot_y\na,1,600,2,600,25\n")  # foot above the horizon (y 33)
    assert main(["measure-points", str(bad), "-c", str(cal_path), "-o", str(out)]) == 2
    assert "horizon" in capsys.readouterr().err and not out.exists()
    assert main(["measure-points", str(bad), "-c", str(tmp_path / "none.json"), "-o", str(out)]) == 2
    assert "not found" in capsys.readouterr().err


def test_calibration_without_camera_is_refused():
    cal = Calibration(image_size=SIZE, rules={"linear": {"params": [0, 0.01]}}, chosen_rule="linear")
    with pytest.raises(UserError, match="no metric camera"):
        measure_points([{"person": "a", "frame": 1, "head_x": 1, "head_y": 1, "foot_x": 1, "foot_y": 9}], cal)


def test_points_csv_reader(tmp_path):
    path = tmp_path / "p.csv"
    path.write_text("\ufeffPerson, Frame ,head_x,head_y,foot_x,foot_y\nx,3,10,20,11,80\ny,4,30,20,31,90\n")
    table = read_points_csv(str(path), need_height=False, image_size=SIZE)
    assert table.people() == ["x", "y"] and table.frame.tolist() == [3, 4] and table.line.tolist() == [2, 3]
    path.write_text("person,frame,head_x,head_y,foot_x,foot_y\nx,3,10,20,11,80,99\n")
    with pytest.raises(UserError, match="line 2: more values"):
        read_points_csv(str(path), need_height=False)
    with pytest.raises(UserError, match="no value for person"):
        points_from_rows([{"person": "", "frame": 1, "head_x": 1, "head_y": 1, "foot_x": 1, "foot_y": 9}], need_height=False)


def test_fixed_camera_intervals_carry_the_calibration_covariance():
    names = ["focal_px", "pitch_deg", "roll_deg", "camera_height_m"]
    cov = np.diag(np.array([30.0, 0.5, 0.3, 0.05]) ** 2).tolist()
    cal = Calibration(image_size=SIZE, camera=TRUTH, camera_report={"parameters": names, "covariance": cov})
    w = simulate_walk(TRUTH, 1.75, 12, np.random.default_rng(9))
    fixed = measure_points(w.rows(with_height=False), cal, refine=False)
    assert fixed["camera_refined"] == "no" and not fixed["warnings"]
    sigma = fixed["people"][0]["sigma_m"]["calibration"]
    rng = np.random.default_rng(0)  # Monte Carlo over cameras drawn from the covariance
    table = points_from_rows(w.rows(with_height=False), need_height=False)
    base = camera_parameters(TRUTH)
    draws = rng.multivariate_normal([base[n] for n in names], cov, 400)
    means = [np.mean(camera_with(TRUTH, dict(zip(names, d))).heights(table.head, table.foot)) for d in draws]
    assert sigma == pytest.approx(np.std(means), rel=0.2)
    refined = measure_points(w.rows(with_height=False), cal)
    assert refined["camera_refined"] == "per person"
    assert abs(refined["people"][0]["height_m"] - 1.75) < 0.03
