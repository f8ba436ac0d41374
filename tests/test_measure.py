"""`stature measure` and measure_video: heights of rendered people against their truth, RESULT.json
and CSV contracts, refused inputs; the per-frame height geometry (heights.py)."""

import csv
import json
import os
import stat

import numpy as np
import pytest

from _measure_media import couple_scene, render, rolled_scene, rule_calibration, still_scene, walker_scene
from stature.calibration import Calibration
from stature.camera import Camera
from stature.cli import main
from stature.errors import UserError
from stature.evaluation import score_result
from stature.heights import HeightMeter
from stature.pipeline import MeasureOptions, measure_video
from stature.result import CSV_COLUMNS, FrameRow, PersonRecord

os.environ.setdefault("STATURE_CACHE", "/tmp/stc")


@pytest.fixture(scope="session")
def scene_media(tmp_path_factory):
    scene = walker_scene()
    path, truth = render(scene, str(tmp_path_factory.mktemp("measure")))
    return scene, path, truth


@pytest.fixture(scope="session")
def metric_run(scene_media, tmp_path_factory):
    scene, path, truth = scene_media
    out = tmp_path_factory.mktemp("metric")
    csv_path = str(out / "frames.csv")
    result = measure_video(path, Calibration(scene.image_size, camera=scene.camera), csv_path=csv_path)
    return result, csv_path, truth


# ---------------------------------------------------------------------- rendered scene (slow)
@pytest.mark.slow
def test_metric_finds_both_people_within_a_centimetre(metric_run):
    result, _, truth = metric_run
    score = score_result(result, truth)
    assert score.found == 2 and not score.phantom_ids and not score.duplicate_ids
    for p in score.people:
        assert abs(p.error_m) < 0.012, (p.truth_id, p.height_m, p.true_height_m)
        assert p.covered
        lo, hi = p.interval_m
        assert hi - lo < 0.11  # honest, not absurdly wide (one stands where the background was never seen: +-4.4 cm)


@pytest.mark.slow
def test_result_and_csv_contracts(metric_run):
    result, csv_path, _ = metric_run
    for key in ("video", "frames", "method", "people", "per_frame"):
        assert key in result
    assert result["method"] == "metric" and result["frames"] == 75
    # the container's 25 fps stands: the walker crosses at 1.6 m/s, 20 fps would be 1.3
    assert result["fps"] == 25.0 and result["fps_source"] == "container" and 18 < result["fps_from_walkers"] < 23
    ids = {p["id"] for p in result["people"]}
    for p in result["people"]:
        for key in ("id", "height_m", "interval_m", "first_frame", "last_frame", "frames"):
            assert key in p
        assert p["frames"] == sum(1 for r in result["per_frame"] if r["id"] == p["id"] and r["used"])
        assert set(p["frames_not_used"]) <= {"cut by edge", "out of calibrated range", "occluded", "not upright",
                                             "implausible"}
    for r in result["per_frame"]:
        assert r["id"] in ids and len(r["box"]) == 4 and set(r) >= {"frame", "id", "box", "height_m"}
    json.dumps(result)
    with open(csv_path, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0].keys()) == CSV_COLUMNS
    used = [r for r in rows if r["used"] == "1"]
    assert len(used) >= sum(p["frames"] for p in result["people"])
    assert all(r["reason"] for r in rows if r["used"] == "0")
    assert all(k in result["timing_ms"] for k in ("motion", "detector", "silhouette", "tracker", "total"))


@pytest.mark.slow
def test_rule_method_within_the_papers_physics(scene_media):
    scene, path, truth = scene_media
    result = measure_video(path, rule_calibration(scene.camera), MeasureOptions())
    assert result["method"] == "rule" and result["rule"]
    score = score_result(result, truth)
    assert score.found == 2 and not score.phantom_ids
    for p in score.people:
        assert abs(p.error_m) < 0.08


@pytest.mark.slow
def test_people_who_never_move_are_measured_whole(tmp_path_factory):
    """Standing still from the first frame to the last: the background is made without them, so
    their heads (against a wall, grey hair) are not left in it. The place behind them was never
    seen: it is filled in from each side, which across a window's edge gives a grey that the
    grey-haired one's hair matches (-2.6 cm; the face before the plain wall: 0.0)."""
    scene = still_scene()
    path, truth = render(scene, str(tmp_path_factory.mktemp("still")))
    score = score_result(measure_video(path, Calibration(scene.image_size, camera=scene.camera)), truth)
    assert score.found == 2 and not score.phantom_ids and not score.duplicate_ids
    for p in score.people:
        assert abs(p.error_m) < (0.03 if p.truth_id == 1 else 0.01), (p.truth_id, p.height_m, p.true_height_m)


@pytest.mark.slow
def test_a_couple_walking_side_by_side_are_both_measured(tmp_path_factory):
    """Two people 0.6 m apart walking towards the camera: where each has a box of their own and
    daylight shows between them, the detector's box over both goes and they are measured (+0.7,
    -0.7 cm). Before, that box crowded them into "occluded" in every frame: neither was measured."""
    scene = couple_scene()
    path, truth = render(scene, str(tmp_path_factory.mktemp("couple")))
    score = score_result(measure_video(path, Calibration(scene.image_size, camera=scene.camera)), truth)
    assert score.found == 2 and not score.phantom_ids and not score.duplicate_ids
    for p in score.people:
        assert abs(p.error_m) < 0.035 and p.covered, (p.truth_id, p.height_m, p.true_height_m)


@pytest.mark.slow
def test_rule_method_on_a_rolled_camera_reads_alike_across_the_frame(tmp_path_factory):
    """With a 5 deg roll the distance from the frame's bottom changes across the frame at one
    distance from the camera (the walker read 1.73 -> 2.22 m); taken in the frame turned level it
    does not: the rule's tilt error only (+6..8 cm at 8 deg), steady along the walk."""
    scene = rolled_scene()
    path, truth = render(scene, str(tmp_path_factory.mktemp("rolled")))
    cal = rule_calibration(scene.camera)
    assert abs(abs(cal.rule_roll_deg) - 5.0) < 0.2
    result = measure_video(path, cal, MeasureOptions(method="rule"))
    score = score_result(result, truth)
    assert score.found == 1 and not score.phantom_ids
    assert 0.0 < score.people[0].error_m < 0.09
    used = np.array([r["height_m"] for r in result["per_frame"] if r["used"]])
    assert len(used) > 20 and np.ptp(used) < 0.08


@pytest.mark.slow
def test_cli_measure_writes_result_csv_and_table(scene_media, tmp_path, capsys):
    scene, path, _ = scene_media
    cal = tmp_path / "CAL.json"
    Calibration(scene.image_size, camera=scene.camera).save(str(cal))
    out, frames = tmp_path / "RESULT.json", tmp_path / "frames.csv"
    assert main(["measure", path, "-c", str(cal), "-o", str(out), "--csv", str(frames), "--quiet"]) == 0
    result = json.loads(out.read_text())
    assert result["method"] == "metric" and len(result["people"]) == 2
    assert frames.exists()
    assert "95% interval" in capsys.readouterr().out
    # written atomically, yet readable as any file created there (not mkstemp's private 0600)
    umask = os.umask(0o022)
    os.umask(umask)
    for written in (cal, out, frames):
        assert stat.S_IMODE(os.stat(written).st_mode) == 0o666 & ~umask, written


@pytest.mark.slow
def test_a_folder_of_the_frames_measures_as_the_video(scene_media, metric_run, tmp_path):
    """A sequence shipped as images (as datasets do) gives the video's result, at the rate given."""
    import cv2

    from stature.video import VideoSource

    scene, path, _ = scene_media
    video = VideoSource(path)
    (tmp_path / "frames").mkdir()
    for i, frame in video.frames():
        cv2.imwrite(str(tmp_path / "frames" / f"{i:05d}.png"), frame)
    cal, out = tmp_path / "CAL.json", tmp_path / "RESULT.json"
    Calibration(scene.image_size, camera=scene.camera).save(str(cal))
    assert main(["measure", str(tmp_path / "frames"), "-c", str(cal), "-o", str(out), "-q",
                 "--fps", str(video.info.fps)]) == 0
    result, (expected, _, _) = json.loads(out.read_text()), metric_run
    assert result["fps"] == expected["fps"] and result["frames"] == expected["frames"]
    assert [(p["id"], round(p["height_m"], 6)) for p in result["people"]] == \
        [(p["id"], round(p["height_m"], 6)) for p in expected["people"]]


@pytest.mark.slow
def test_a_folder_of_frames_at_an_unknown_rate_is_measured_at_the_walkers_rate(scene_media, tmp_path, capsys):
    """Every 2nd frame of the 25 fps video as images, no rate given: 25 fps is assumed, the walker
    then crosses at 3.2 m/s, so the folder is measured again at the rate where he walks 1.3 m/s
    (the real rate is 12.5; he walks 1.6 m/s)."""
    import cv2

    from stature.video import VideoSource

    scene, path, truth = scene_media
    (tmp_path / "frames").mkdir()
    for i, frame in VideoSource(path).frames():
        if i % 2 == 0:
            cv2.imwrite(str(tmp_path / "frames" / f"{i:05d}.png"), frame)
    cal, out = tmp_path / "CAL.json", tmp_path / "RESULT.json"
    Calibration(scene.image_size, camera=scene.camera).save(str(cal))
    assert main(["measure", str(tmp_path / "frames"), "-c", str(cal), "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert "assuming 25 frames per second" in err and "measuring again at" in err
    result = json.loads(out.read_text())
    assert result["fps_source"] == "walkers" and result["fps_read"] == 25.0
    assert 8.0 < result["fps"] < 12.5, result["fps"]
    walkers = [p for p in result["people"] if p["mode"] == "walking"]
    assert len(walkers) == 1 and abs(walkers[0]["height_m"] - 1.76) < 0.02, walkers


# ---------------------------------------------------------------------- refused inputs
def _tiny_video(path, size=(64, 48), n=3):
    from stature.synth import VideoWriter

    with VideoWriter(str(path), size, 25.0) as vw:
        for _ in range(n):
            vw.write(np.full((size[1], size[0], 3), 90, np.uint8))


def test_video_of_another_size_is_refused_without_output(tmp_path, capsys):
    video = tmp_path / "small.mp4"
    _tiny_video(video)
    cal = tmp_path / "CAL.json"
    Calibration((640, 480), camera=Camera.from_pose((640, 480), 600, 2.0, 8.0)).save(str(cal))
    out, frames = tmp_path / "RESULT.json", tmp_path / "f.csv"
    assert main(["measure", str(video), "-c", str(cal), "-o", str(out), "--csv", str(frames), "-q"]) == 2
    err = capsys.readouterr().err
    assert "64x48" in err and "640x480" in err and len(err.strip().splitlines()) == 1
    assert not out.exists() and not frames.exists()
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".stature-")]


def test_an_output_that_would_replace_an_input_is_refused_before_any_work(tmp_path, capsys):
    video = tmp_path / "v.mp4"
    _tiny_video(video, size=(640, 480))
    cal = tmp_path / "CAL.json"
    Calibration((640, 480), camera=Camera.from_pose((640, 480), 600, 2.0, 8.0)).save(str(cal))
    kept = {p: p.read_bytes() for p in (video, cal)}
    (tmp_path / "out").mkdir()
    cases = [(["-o", str(video)], "is the video"),
             (["-o", str(tmp_path / "r.json"), "--csv", str(tmp_path / "." / "v.mp4")], "is the video"),
             (["-o", str(cal)], "is the calibration"),
             (["-o", str(tmp_path / "r.json"), "--annotated", str(tmp_path / "r.json")], "the same file"),
             (["-o", str(tmp_path / "out")], "is a folder"),
             (["-o", str(tmp_path / "CAL.json" / "r.json")], "is a file, not a folder"),
             (["-o", str(tmp_path / "r.json"), "--annotated", str(tmp_path / "a.gif")], "cannot hold")]
    for flags, message in cases:
        assert main(["measure", str(video), "-c", str(cal), "-q", *flags]) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1, (flags, err)
    assert main(["calibrate", "--camera", str(cal), "-o", str(cal)]) == 2
    assert "replace it" in capsys.readouterr().err
    assert {p: p.read_bytes() for p in kept} == kept
    assert not (tmp_path / "r.json").exists()


def test_missing_inputs_and_wrong_method_are_user_errors(tmp_path, capsys):
    cal = tmp_path / "CAL.json"
    Calibration((640, 480), camera=Camera.from_pose((640, 480), 600, 2.0, 8.0)).save(str(cal))
    assert main(["measure", str(tmp_path / "none.mp4"), "-c", str(cal), "-o", str(tmp_path / "r.json")]) == 2
    assert "not found" in capsys.readouterr().err
    video = tmp_path / "v.mp4"
    _tiny_video(video, size=(640, 480))
    assert main(["measure", str(video), "-c", str(tmp_path / "no.json"), "-o", str(tmp_path / "r.json")]) == 2
    assert main(["measure", str(video), "-c", str(cal), "-o", str(tmp_path / "r.json"), "--method", "rule"]) == 2
    assert "function rules" in capsys.readouterr().err
    with pytest.raises(UserError):
        HeightMeter(Calibration((640, 480), rules={"linear": {"params": {}}}), method="metric")


# ---------------------------------------------------------------------- geometry (fast)
def test_sole_under_head_moves_the_lowest_point_away_by_the_shoe_reach():
    cam = Camera.from_pose((640, 480), 600, 2.5, 10.0)
    meter = HeightMeter(Calibration((640, 480), camera=cam))
    ground = np.array([[0.0, 6.0]])  # straight ahead: "across" is square to the view
    lowest = cam.project(np.c_[ground, [0.0]])
    towards = np.array([[0.0, -1.2]])  # walking straight at the camera: the toes reach furthest
    across = np.array([[1.2, 0.0]])
    # across: the nearer foot's side edge, off the line of walk by 2/3 of half a step width (0.02 H)
    for heading, reach in ((towards, (0.0325 + 0.082) * 1.75), (across, (0.029 + 0.02) * 1.75)):
        sole = meter.sole_under_head(lowest, heading, np.array([1.75]))
        moved = cam.ground_points(sole)[0, :2]
        away = (ground[0] - cam.center[:2]) / np.linalg.norm(ground[0] - cam.center[:2])
        assert (moved - ground[0]) @ away == pytest.approx(reach, abs=2e-3)
    head = cam.project(np.array([[0.0, 6.0, 1.75]]))
    h, in_range, m_per_px = meter.measure(head, lowest)
    assert h[0] == pytest.approx(1.75, abs=1e-6) and in_range[0] and 0.005 < m_per_px[0] < 0.02
    assert meter.plausible_box(np.r_[head[0] - [20, 0], lowest[0] + [20, 0]])
    assert not meter.plausible_box(np.r_[head[0] - [20, -110], lowest[0] + [20, 0]])  # a child-sized blob


@pytest.mark.parametrize("camera_m, person_m, distance_m", [(3.2, 1.72, 7.0), (1.75, 1.75, 5.0), (1.0, 1.98, 6.0)])
def test_sole_model_error_grows_with_the_view_from_above(camera_m, person_m, distance_m):
    """The sole model's 5 cm on the ground is (camera height - person height) / distance of the
    height: ~1 cm from 3.2 m up at 7 m, nothing from head height."""
    cam = Camera.from_pose((1280, 720), 950, camera_m, 12.0 if camera_m > 2 else 2.0)
    meter = HeightMeter(Calibration((1280, 720), camera=cam))
    head, sole = cam.project(np.array([[0.4, distance_m, person_m], [0.4, distance_m, 0.0]]))
    sigma = meter.sole_model_sigma(head[None], sole[None])[0]
    assert sigma == pytest.approx(0.05 * abs(camera_m - person_m) / distance_m, rel=0.05, abs=2e-4)
    both = meter.systematic_sigma(head[None], sole[None], np.array([person_m]))[0]
    assert both == pytest.approx(sigma)  # a camera given as known: no calibration error


def test_sole_model_error_is_larger_for_walkers_towards_the_camera():
    """Walking towards (or away from) the camera the nearest foot runs ahead of the point under
    the head with every step: the sole's error along the line of sight grows to 0.2 m (1 sigma);
    walking across, the 5 cm of the standing model."""
    cam = Camera.from_pose((1280, 720), 950, 2.8, 18.0)
    meter = HeightMeter(Calibration((1280, 720), camera=cam))
    head, sole = cam.project(np.array([[0.0, 7.0, 1.86], [0.0, 7.0, 0.0]]))
    towards, across, still = meter.sole_model_sigma(np.stack([head] * 3), np.stack([sole] * 3),
                                                     np.array([[0.0, -1.3], [1.3, 0.0], [0.0, 0.0]]))
    view = (2.8 - 1.86) / 7.0
    assert towards == pytest.approx(np.hypot(0.05, 0.2) * view, rel=0.05)
    assert across == pytest.approx(0.05 * view, rel=0.05) and still == pytest.approx(across, rel=1e-6)


def test_a_few_bad_frames_first_do_not_lock_a_person_out():
    """Frames far from the person's recent heights are failed measurements, but "recent" counts
    the frames refused too: five bad frames first (a box that cut the head off) give way to the
    good ones; a lone outlier later is still refused."""
    rec = PersonRecord()

    def row(frame, h):
        r = FrameRow(frame, np.zeros(4), np.zeros(2), np.zeros(2), h, True, "", 0.01, 0.0)
        rec.check(r)
        rec.add(r)
        return r

    for f in range(6):
        row(f, 1.60)
    rows = [row(f, 1.92) for f in range(6, 40)]
    assert sum(r.used for r in rows) >= 34 - 8
    assert not row(40, 1.70).used and row(41, 1.92).used


def test_a_person_who_stood_against_a_guess_and_then_walked_is_measured_as_they_walked():
    """A person still from the first frame is located against a painted-in guess (their legs left
    in it: 1.40 m); when they set off, against background seen empty (1.80 m). Where there are
    enough frames of the latter, only those are used; a person who never moves keeps theirs."""
    from stature.people import summarise_people

    def record(n_guessed, n_seen):
        rec = PersonRecord()
        for f in range(n_guessed + n_seen):
            guessed = f < n_guessed
            rec.add(FrameRow(f, np.array([0.0, 0, 10, 40]), np.zeros(2), np.zeros(2), 1.40 if guessed else 1.80, True,
                             "", 0.01, 0.001, score=0.9, box_ratio=1.0, guessed=guessed))
        return rec

    people = {1: record(60, 30), 2: record(60, 0), 3: record(60, 4)}
    out = {p["id"]: p for p in summarise_people(people, {k: [k] for k in people}, 25.0, min_seen=5, min_used=6)}
    assert abs(out[1]["height_m"] - 1.80) < 0.005 and out[1]["frames"] == 30
    assert abs(out[2]["height_m"] - 1.40) < 0.005  # never seen against the empty scene: as measured
    assert abs(out[3]["height_m"] - 1.40) < 0.05 and out[3]["frames"] == 64  # too few seen-empty frames to go by
    assert len(people[1].frames) == 90  # the record itself is left as it was
    from stature.people import measured_against_a_guess

    assert measured_against_a_guess(people) == {2}  # every height a guess: keeps no one off who sets off


def test_frames_against_a_guess_without_a_detector_box_that_disagree_with_the_boxed_ones_give_no_height():
    """Where the background behind a person was never seen and no detector box was on them,
    nothing says where they end: a still man whose trousers GrabCut left to the pavers read 1.29 m
    in 146 such frames (CCTV stand-in) and 1.73 m in the frames the detector boxed him. Those
    frames do not count; too few others, no height. Such frames that agree with the boxed ones
    count (a still man at the frame's edge, boxed in 3 of 63 frames), and so do frames without a
    detector box against background seen empty (a walker the detector missed)."""
    from stature.people import summarise_people

    def record(n_unboxed, n_boxed, guessed=True, h_unboxed=1.29):
        rec = PersonRecord()
        for f in range(n_unboxed + n_boxed):
            boxed = f >= n_unboxed
            rec.add(FrameRow(f, np.array([0.0, 0, 10, 40]), np.zeros(2), np.zeros(2), 1.73 if boxed else h_unboxed,
                             True, "", 0.01, 0.001, score=0.9, box_ratio=1.0 if boxed else float("nan"),
                             guessed=guessed))
        return rec

    people = {1: record(146, 5), 2: record(146, 30), 3: record(60, 3, h_unboxed=1.74),
              4: record(60, 0, guessed=False, h_unboxed=1.80), 5: record(60, 2)}
    out = {p["id"]: p for p in summarise_people(people, {k: [k] for k in people}, 25.0, min_seen=5, min_used=6)}
    assert out[1]["height_m"] is None and out[1]["frames"] == 5
    assert abs(out[2]["height_m"] - 1.73) < 0.005 and out[2]["frames"] == 30
    assert abs(out[3]["height_m"] - 1.74) < 0.01 and out[3]["frames"] == 63
    assert abs(out[4]["height_m"] - 1.80) < 0.005 and out[4]["frames"] == 60
    assert abs(out[5]["height_m"] - 1.29) < 0.05 and out[5]["frames"] == 62  # 2 boxed frames: too few to judge


def test_frames_of_two_people_entering_merged_are_dropped_not_a_persons_right_minority():
    """A walker enters the view one step in front of another: the silhouette holds the other's head
    and his soles, 1.98-2.17 m for 1.661 m (fresh rendered seed 43), for his first used frames; the
    rest read 1.62-1.68 m. Those first frames are dropped, and their rows marked. A man read 1.52 m
    in most frames (head lost to the background) and right in a few (1.72-1.80 m) keeps them."""
    from stature.people import summarise_people, without_merged_frames

    def record(heights):
        rec = PersonRecord()
        for f, h in enumerate(heights):
            rec.add(FrameRow(f, np.array([0.0, 0, 10, 40]), np.zeros(2), np.zeros(2), h, True, "", 0.01, 0.001,
                             score=0.9, speed_mps=1.3))
        return rec

    rng = np.random.default_rng(7)
    walk = 1.661 - 0.04 * (1 + np.cos(2 * np.pi * np.arange(21) / 10.5)) / 2 + 0.005 * rng.standard_normal(21)
    entering = record([2.12, 2.12, 2.14, 2.15, 2.17, 1.98] + list(walk))
    read_short = record(list(1.52 + 0.02 * rng.standard_normal(20)) + [1.72, 1.74, 1.78, 1.79, 1.80, 1.79, 1.80])
    people = {1: without_merged_frames(entering, min_used=5), 2: without_merged_frames(read_short, min_used=5)}
    assert list(people[1].frames) == list(range(6, 27)) and people[1].not_used == {"implausible": 6}
    assert [used for _, _, _, used, _ in people[1].rows][:7] == [False] * 6 + [True]
    assert len(entering.frames) == 27  # the record itself is left as it was
    assert people[2] is read_short
    out = {p["id"]: p for p in summarise_people(people, {1: [1], 2: [2]}, 25.0, min_seen=5, min_used=5)}
    assert abs(out[1]["height_m"] - 1.661) < 0.01
    before = summarise_people({1: entering}, {1: [1]}, 25.0, min_seen=5, min_used=5)[0]["height_m"]
    assert before > 1.70


def test_frames_in_which_someone_in_front_joined_a_walkers_pixels_are_dropped():
    """Fresh rendered seed 47: a 1.598 m walker's silhouette took in the legs of someone in front
    of her cut by the frame's bottom in 6 of her 43 used frames: 1.79-1.85 m there, where her pixels
    span 1.27-1.37 times the detector's box on her (0.95-1.05 elsewhere). No frame reads taller
    than people are, but those frames go. The same tall frames spanning the box are kept."""
    from stature.people import summarise_people, without_merged_frames

    def record(heights, ratios):
        rec = PersonRecord()
        for f, (h, r) in enumerate(zip(heights, ratios)):
            rec.add(FrameRow(f, np.array([0.0, 0, 10, 40]), np.zeros(2), np.zeros(2), h, True, "", 0.01, 0.001,
                             score=0.9, speed_mps=1.3, box_ratio=r))
        return rec

    rng = np.random.default_rng(3)
    walk = list(1.598 - 0.04 * (1 + np.cos(2 * np.pi * np.arange(37) / 10.5)) / 2 + 0.005 * rng.standard_normal(37))
    heights = [1.848, 1.844, 1.817] + walk[:2] + [1.796, 1.803, 1.785] + walk[2:]
    normal = list(1.0 + 0.03 * rng.standard_normal(37))
    merged_ratios = [1.37, 1.37, float("nan")] + normal[:2] + [1.27, 1.29, 1.31] + normal[2:]
    joined = record(heights, merged_ratios)
    spanning = record(heights, [1.0] * 3 + normal[:2] + [1.02] * 3 + normal[2:])
    out = without_merged_frames(joined, min_used=5)
    assert list(out.frames) == [3, 4] + list(range(8, 43)) and out.not_used == {"implausible": 6}
    assert without_merged_frames(spanning, min_used=5) is spanning
    height = summarise_people({1: out}, {1: [1]}, 25.0, min_seen=5, min_used=5)[0]["height_m"]
    before = summarise_people({1: joined}, {1: [1]}, 25.0, min_seen=5, min_used=5)[0]["height_m"]
    assert abs(height - 1.598) < 0.01 and before > 1.62


def test_one_in_front_and_beyond_the_others_reach_is_clear():
    from stature.crowding import clear_in_front
    from stature.silhouette import Silhouette

    front = Silhouette(np.array([100.0, 100.0]), np.array([100.0, 300.0]), np.array([70.0, 100, 130, 300]), 200.0,
                       0.8, False, True)
    behind = np.array([[110.0, 130, 160, 270]])  # smaller, feet higher up: farther away
    beside = np.array([[110.0, 95, 170, 302]])  # as tall: head and feet where ours could be
    assert clear_in_front(front, behind) and clear_in_front(front, np.zeros((0, 4)))
    assert not clear_in_front(front, beside) and not clear_in_front(front, np.vstack([behind, beside]))


def test_one_person_standing_still_tracked_twice_is_one_person():
    """Two reported people who stand at one place, as tall, measured at different times: one
    person (a still person's track followed a passer-by for a while and a new one picked them
    up); a walker there, someone 5 cm taller, or the two at once are not merged."""
    from stature.pipeline import still_duplicates

    cam = Camera.from_pose((640, 480), 600, 2.0, 8.0)
    meter = HeightMeter(Calibration((640, 480), camera=cam))
    box = np.array([300.0, 120, 340, 330])

    def person(pid, frames, height, speed=0.0, dx=0.0):
        rec = PersonRecord()
        for f in frames:
            r = FrameRow(f, box + [dx, 0, dx, 0], np.zeros(2), np.zeros(2), height, True, "", 0.01, 0.0, 0.9, speed)
            rec.add(r)
        return {"id": pid, "height_m": height, "track_ids": [pid]}, rec

    cases = {"same": person(2, range(60, 90), 1.615), "taller": person(3, range(60, 90), 1.66),
             "walking": person(4, range(60, 90), 1.61, speed=1.2), "at once": person(5, range(30, 60), 1.61),
             "elsewhere": person(6, range(60, 90), 1.61, dx=200.0)}
    first = person(1, range(0, 40), 1.61)
    for name, (entry, rec) in cases.items():
        got = still_duplicates([first[0], entry], {1: first[1], entry["id"]: rec}, meter, max_gap=100)
        assert got == ({2: 1} if name == "same" else {}), name


def test_rule_meter_refuses_out_of_range_and_uses_the_frames_vertical():
    cam = Camera.from_pose((640, 480), 600, 2.0, 8.0)
    meter = HeightMeter(rule_calibration(cam))
    assert meter.method == "rule"
    np.testing.assert_allclose(meter.up([100, 300]), [0, -1])
    lo, hi = meter.calibration.valid_range_px
    inside = np.array([[320, 480 - (lo + hi) / 2]])
    outside = np.array([[320, 480 - hi - 20]])
    h, ok, _ = meter.measure(np.vstack([inside, outside]) - [0, 100], np.vstack([inside, outside]))
    assert ok.tolist() == [True, False]
    positions, gates = meter.positions(inside)
    np.testing.assert_allclose(positions, inside)


def test_short_gaps_in_a_track_get_interpolated_rows():
    from stature.result import with_gaps_filled

    rows = [(10, [0, 0, 10, 20], 1.7, True, ""), (14, [4, 0, 14, 20], 1.71, True, ""),
            (60, [0, 0, 10, 20], 1.7, True, "")]
    out = with_gaps_filled(rows[::-1], max_gap=25)
    assert [r[0] for r in out] == [10, 11, 12, 13, 14, 60]  # a 45-frame gap is no short gap
    assert out[2][1] == [2.0, 0.0, 12.0, 20.0] and out[2][2] is None and out[2][4] == "not seen" and not out[2][3]


def test_a_gap_is_bridged_from_the_boxes_around_it_not_from_one_odd_box():
    """A person standing still behind a sign for 30 frames: the detector's last box before the gap
    reached far below the feet. The gap's boxes follow the median of the boxes around it."""
    from stature.result import with_gaps_filled

    still = [0.0, 0.0, 10.0, 40.0]
    rows = [(f, still, 1.7, True, "") for f in range(0, 10)] + [(10, [0.0, 0.0, 14.0, 60.0], None, False, "occluded")]
    rows += [(f, still, 1.7, True, "") for f in range(41, 50)]
    out = with_gaps_filled(rows, max_gap=40)
    gap = [r for r in out if r[4] == "not seen"]
    assert [r[0] for r in gap] == list(range(11, 41))
    assert all(r[1] == still for r in gap)
    walking = [(f, [f, 0.0, f + 10.0, 40.0], 1.7, True, "") for f in (*range(0, 10), *range(20, 30))]
    moved = {r[0]: r[1] for r in with_gaps_filled(walking, max_gap=40)}
    assert moved[15] == [15.0, 0.0, 25.0, 40.0]  # steady motion: as from the two rows beside the gap


def test_a_short_track_inside_the_view_is_a_fragment_not_a_person():
    """Seen for less than the fragment time and appearing or vanishing mid-view: a piece of someone
    tracked under another id. The same at the image's side, from the first frame or to the last,
    or seen for longer, is a person."""
    from stature.people import is_fragment

    def record(frames, first_box, last_box):
        rec = PersonRecord(seen=len(frames), first_frame=frames[0], last_frame=frames[-1])
        for f in frames:
            rec.rows.append(f, first_box if f == frames[0] else last_box, 1.7, True, "")
        return rec

    size, mid, side = (640, 480), [300, 100, 340, 200], [610, 100, 639, 200]
    short = list(range(100, 120))
    assert is_fragment(record(short, mid, mid), 30, size, last_frame=500)
    assert is_fragment(record(short, side, mid), 30, size, last_frame=500)  # came in, vanished mid-view
    assert not is_fragment(record(short, side, side), 30, size, last_frame=500)  # a short visit at the side
    near = [60, 100, 140, 300]  # a big box lost 60 px (under its width) before the side: walked out
    assert not is_fragment(record(short, side, near), 30, size, last_frame=500)
    assert not is_fragment(record(list(range(0, 20)), mid, side), 30, size, last_frame=500)  # there from the start
    assert not is_fragment(record(list(range(481, 500)), side, mid), 30, size, last_frame=500)  # to the end
    assert not is_fragment(record(list(range(100, 140)), mid, mid), 30, size, last_frame=500)  # seen long enough


def _walker_record(frames, boxes, heights=None):
    rec = PersonRecord(seen=len(frames), max_score=0.9, first_frame=frames[0], last_frame=frames[-1])
    for k, f in enumerate(frames):
        h = 1.8 if heights is None else heights[k]
        rec.rows.append(f, boxes[k], h, True, "")
        for name, v in (("frames", f), ("heights", h), ("m_per_px", 0.01), ("calibration_sigma", 0.004),
                        ("speeds", 1.2), ("ground_m", 10.0), ("dh_per_m", 0.0), ("along", 0.0),
                        ("box_ratios", 1.0), ("guessed", 0)):
            getattr(rec, name).append(v)
    return rec


def test_someone_who_comes_out_from_behind_a_walker_is_a_person_not_a_fragment():
    """A walker hidden one step behind another (one silhouette) comes out mid-view and stays to the
    video's end: short and appearing mid-view, but beside someone seen before and after, and apart
    from them since. A short track appearing mid-view on top of someone (a double), where no one
    was, near where someone was lost shortly before (their continuation, as after a crossing whose
    fragments were not joined), or with too few usable frames for someone who was hidden, is
    still a fragment."""
    from stature.people import came_out_from_behind, is_fragment

    size = (640, 480)
    front = _walker_record(list(range(0, 200)), [[400 - 2 * f, 200, 460 - 2 * f, 400] for f in range(200)])
    out = list(range(150, 200))  # comes out at 150, where the front one is at x 100-160
    behind = _walker_record(out, [[150 - 1.5 * (f - 150), 190, 200 - 1.5 * (f - 150), 380] for f in out])
    double = _walker_record(out, [[400 - 2 * f, 200, 460 - 2 * f, 400] for f in out])
    alone = _walker_record(out, [[500, 190, 550, 380] for f in out])
    assert not is_fragment(behind, 88, size, last_frame=199, others=[front, behind])
    assert came_out_from_behind(behind, {1: front, 2: behind}, size, 88) == (150, 1)
    assert is_fragment(behind, 88, size, last_frame=199)  # no one to have been behind
    assert is_fragment(double, 88, size, last_frame=199, others=[front, double])
    assert is_fragment(alone, 88, size, last_frame=199, others=[front, alone])
    assert came_out_from_behind(alone, {1: front, 2: alone}, size, 88) is None
    gone = _walker_record(out[:30], [b for _, b, *_ in behind.rows][:30])
    assert is_fragment(gone, 88, size, last_frame=199, others=[front, gone])  # came out and vanished mid-view
    lost = _walker_record(list(range(100, 149)), [[210 - 1.5 * (f - 100), 190, 260 - 1.5 * (f - 100), 380]
                                                  for f in range(100, 149)])
    assert is_fragment(behind, 88, size, last_frame=199, others=[front, lost, behind])  # lost there just before
    crossed = _walker_record(list(range(60, 121)), [[380 - 1.5 * (f - 60), 190, 430 - 1.5 * (f - 60), 380]
                                                    for f in range(60, 121)])
    assert is_fragment(behind, 88, size, last_frame=199, others=[front, crossed, behind])  # lost 30 frames before, 1 m off
    assert came_out_from_behind(behind, {1: front, 2: behind, 3: crossed}, size, 88) is None
    few = _walker_record(out[:17], [b for _, b, *_ in behind.rows][:17])
    few.rows = behind.rows  # seen to the end, but only 17 frames used: too few for someone hidden
    assert is_fragment(few, 88, size, last_frame=199, others=[front, few])
    # near the camera, their heads 30 px under the frame's top (less than a box width, rendered
    # fresh seed 101: a 1.617 m walker read with the head of the 1.866 m one behind, +12.3 cm)
    tall_front = _walker_record(list(range(0, 200)), [[400 - 2 * f, 40, 460 - 2 * f, 400] for f in range(200)])
    tall_behind = _walker_record(out, [[150 - 1.5 * (f - 150), 30, 200 - 1.5 * (f - 150), 380] for f in out])
    assert came_out_from_behind(tall_behind, {1: tall_front, 2: tall_behind}, size, 88) == (150, 1)
    at_top = _walker_record(out, [[150 - 1.5 * (f - 150), 5, 200 - 1.5 * (f - 150), 380] for f in out])
    assert came_out_from_behind(at_top, {1: tall_front, 2: at_top}, size, 88) is None  # cut by the top: may be coming in


def test_the_frames_in_which_someone_hid_behind_a_walker_are_not_their_height():
    """Before someone came out from behind them, a walker's frames read 12 cm tall (the one behind's
    head above theirs); from then on, right: those frames are not used, the rest are kept."""
    from stature.people import without_the_one_behind

    rng = np.random.default_rng(2)
    frames = list(range(100))
    heights = [1.94 + 0.005 * rng.standard_normal() if f < 60 else 1.81 + 0.005 * rng.standard_normal() for f in frames]
    heights[5] = 1.82  # a frame before that they were apart
    rec = _walker_record(frames, [[300, 200, 340, 400]] * 100, heights)
    out = without_the_one_behind(rec, 60, min_used=6)
    assert sorted(out.frames) == [5] + list(range(60, 100))
    assert out.not_used.get("occluded") == 59
    assert without_the_one_behind(rec, 97, min_used=6) is rec  # too few frames after to tell
    level = [1.81 + 0.005 * rng.standard_normal() for _ in frames]
    for f in range(20, 30):
        level[f] = 1.87  # some frames over the later median, but not the frames before as a whole
    rec = _walker_record(frames, [[300, 200, 340, 400]] * 100, level)
    assert without_the_one_behind(rec, 60, min_used=6) is rec


def test_a_track_that_went_on_with_someone_else_while_nobody_was_measured_is_two_people():
    """A track reads 2.00 m for 40 frames, holds someone unmeasured for 60 (a crowd), then reads
    1.76 m: two people, split where the stretch began (the later one takes its frames and the
    track ids from there on). The same person read 0.1 m apart across it, a stretch shorter than
    ``min_gap`` or too few frames after it to tell: one."""
    from stature.people import split_at_height_steps

    def record(after_m, gap, n_after=6):
        rec = PersonRecord()
        box = np.array([0.0, 0, 10, 40])
        for f in range(40 + gap + n_after):
            used = f < 40 or f >= 40 + gap
            h = 2.00 if f < 40 else after_m
            rec.add(FrameRow(f, box, np.zeros(2), np.zeros(2), h, used, "" if used else "occluded", 0.01, 0.001,
                             score=0.9, box_ratio=1.0))
        return rec

    rec = record(1.76, 60)
    out, tracks = split_at_height_steps({7: rec}, {7: [7, 9]}, min_gap=30, spans={7: (0, 50), 9: (60, 105)}, next_id=20)
    assert sorted(out) == [7, 20]
    assert list(out[7].frames) == list(range(40)) and out[7].last_frame == 39
    assert list(out[20].frames) == list(range(100, 106)) and out[20].first_frame == 40
    assert out[20].not_used == {"occluded": 60}
    assert tracks == {7: [7], 20: [7, 9]}
    assert len(rec.frames) == 46 and rec.last_frame == 105  # the record itself is left as it was
    for other, min_gap in ((record(1.90, 60), 30), (record(1.76, 20), 30), (record(1.76, 60, n_after=2), 30)):
        out, _ = split_at_height_steps({7: other}, {7: [7]}, min_gap=min_gap, spans={}, next_id=20)
        assert list(out) == [7] and out[7] is other


def test_the_tracker_coasts_over_ten_frames_at_least_whatever_the_frame_rate():
    from stature.pipeline import HeightMeasurer

    cal = Calibration((640, 480), camera=Camera.from_pose((640, 480), 600, 2.0, 10.0))
    gaps = {fps: HeightMeasurer(cal, (640, 480), fps, detector=lambda frame: None).tracker.max_gap
            for fps in (5.0, 7.0, 10.0, 25.0)}
    assert gaps == {5.0: 10, 7.0: 10, 10.0: 10, 25.0: 25}  # max_gap_s 1 s, min_gap_frames 10


def test_below_ten_fps_spans_of_time_count_as_many_frames_as_at_ten():
    """A sequence at 7 fps (PETS 2009's rate) is judged in frames as at 10 fps: the background's
    bootstrap, who is a person (min_seen_s), what is a fragment; 25 fps counts seconds."""
    from stature.bootstrap import bootstrap_plan
    from stature.pipeline import HeightMeasurer, MeasureOptions

    cal = Calibration((640, 480), camera=Camera.from_pose((640, 480), 600, 2.0, 10.0))
    measurers = {fps: HeightMeasurer(cal, (640, 480), fps, detector=lambda frame: None) for fps in (5.0, 7.0, 10.0, 25.0)}
    assert {fps: m.span_fps for fps, m in measurers.items()} == {5.0: 10.0, 7.0: 10.0, 10.0: 10.0, 25.0: 25.0}
    assert {fps: m.min_seen for fps, m in measurers.items()} == {5.0: 10, 7.0: 10, 10.0: 10, 25.0: 25}
    opts = MeasureOptions()  # bootstrap 8 s, 15 samples
    assert bootstrap_plan(7.0, 795, opts) == bootstrap_plan(10.0, 795, opts) == (80, 5)
    assert bootstrap_plan(25.0, 795, opts) == (200, 13)


def test_frames_that_disagree_by_decimetres_give_no_height():
    """Someone measured 1.70 m in some frames and 2.2-2.6 m in others (two people merged): no
    height, listed with how inconsistent; the same person measured consistently has one."""
    from stature.people import MAX_SIGMA_M, summarise_people

    def record(heights):
        rec = PersonRecord(seen=len(heights), max_score=0.9, first_frame=0, last_frame=len(heights) - 1)
        for f, h in enumerate(heights):
            for name, v in (("frames", f), ("heights", h), ("m_per_px", 0.02), ("calibration_sigma", 0.005),
                            ("speeds", 0.0), ("ground_m", 10.0), ("dh_per_m", 0.0), ("along", 0.0)):
                getattr(rec, name).append(v)
        return rec

    rng = np.random.default_rng(3)
    good = record(list(1.70 + 0.01 * rng.standard_normal(20)))
    merged = record([1.68, 1.71] + [2.37, 2.40, 2.49, 2.58, 2.22, 2.49, 2.48])
    out = {p["id"]: p for p in summarise_people({1: good, 2: merged}, {1: [1], 2: [2]}, fps=10.0, min_seen=5,
                                                 min_used=5)}
    assert abs(out[1]["height_m"] - 1.70) < 0.01 and out[1]["sigma_m"] < MAX_SIGMA_M
    assert out[2]["height_m"] is None and out[2]["inconsistent_m"] > MAX_SIGMA_M


def test_a_height_taller_than_people_are_gives_none():
    """Two people one behind the other, merged into one tall silhouette in every frame, read 2.56 m
    consistently (CCTV stand-in, seed 2), and a pair one step apart 2.12 m (fresh rendered seed 61):
    no height, the reading kept; a tall man of 2.05 m is measured."""
    from stature.people import MAX_STANDING_M, summarise_people

    rng = np.random.default_rng(5)
    records = {}
    for pid, height in ((1, 2.05), (2, 2.56), (3, 2.121)):
        rec = PersonRecord(seen=30, max_score=0.9, first_frame=0, last_frame=29)
        for f, h in enumerate(height + 0.01 * rng.standard_normal(30)):
            for name, v in (("frames", f), ("heights", h), ("m_per_px", 0.02), ("calibration_sigma", 0.005),
                            ("speeds", 0.0), ("ground_m", 10.0), ("dh_per_m", 0.0), ("along", 0.0)):
                getattr(rec, name).append(v)
        records[pid] = rec
    out = {p["id"]: p for p in summarise_people(records, {1: [1], 2: [2], 3: [3]}, fps=10.0, min_seen=5, min_used=5)}
    assert abs(out[1]["height_m"] - 2.05) < 0.01
    assert out[2]["height_m"] is None and out[2]["implausible_m"] == pytest.approx(2.56, abs=0.02)
    assert out[3]["height_m"] is None and out[3]["implausible_m"] == pytest.approx(2.121, abs=0.02)
    assert out[2]["implausible_m"] > MAX_STANDING_M


def test_someone_mostly_hidden_who_reads_over_two_metres_gives_none():
    """A 1.617 m walker among others, usable in 18 of 90 frames (57 occluded), read 2.078 m (CCTV
    stand-in, seed 3): mostly hidden and that tall is merged people. The same reading from someone
    seen clear in most frames, or 1.95 m from someone mostly hidden, is a height."""
    from stature.people import summarise_people

    rng = np.random.default_rng(7)
    records = {}
    for pid, height, seen in ((1, 2.078, 90), (2, 2.078, 30), (3, 1.95, 90)):
        rec = PersonRecord(seen=seen, max_score=0.9, first_frame=0, last_frame=seen - 1)
        for f, h in enumerate(height + 0.01 * rng.standard_normal(18)):
            for name, v in (("frames", f), ("heights", h), ("m_per_px", 0.02), ("calibration_sigma", 0.005),
                            ("speeds", 0.0), ("ground_m", 10.0), ("dh_per_m", 0.0), ("along", 0.0)):
                getattr(rec, name).append(v)
        records[pid] = rec
    out = {p["id"]: p for p in summarise_people(records, {k: [k] for k in records}, fps=25.0, min_seen=5, min_used=6)}
    assert out[1]["height_m"] is None and out[1]["implausible_m"] == pytest.approx(2.078, abs=0.02)
    assert abs(out[2]["height_m"] - 2.078) < 0.02
    assert abs(out[3]["height_m"] - 1.95) < 0.02


def test_pixels_far_shorter_or_taller_than_the_detectors_boxes_give_no_height():
    """A person whose pixels spanned 0.6 of the detector's box in their used frames (hair and
    trousers matched the background: a shirt measured 1.05 m) or 1.35 of it (merged with people
    passing) gets no height, listed with the ratio; 0.85-1.2 (loose or tight boxes) is fine, and so
    is a person whose frames had no detector box (found by motion only)."""
    from stature.people import BOX_RATIO_RANGE, summarise_people

    def record(ratio, n=20):
        rec = PersonRecord(seen=n, max_score=0.9, first_frame=0, last_frame=n - 1)
        for f in range(n):
            for name, v in (("frames", f), ("heights", 1.70), ("m_per_px", 0.02), ("calibration_sigma", 0.005),
                            ("speeds", 0.0), ("ground_m", 10.0), ("dh_per_m", 0.0), ("along", 0.0),
                            ("box_ratios", ratio + 0.02 * (f % 3 - 1))):
                getattr(rec, name).append(v)
        return rec

    people = {1: record(0.6), 2: record(1.35), 3: record(0.85), 4: record(1.2), 5: record(float("nan"))}
    out = {p["id"]: p for p in summarise_people(people, {k: [k] for k in people}, fps=10.0, min_seen=5, min_used=5)}
    assert out[1]["height_m"] is None and out[1]["box_ratio"] == pytest.approx(0.6)
    assert out[2]["height_m"] is None and out[2]["box_ratio"] == pytest.approx(1.35)
    assert all(abs(out[k]["height_m"] - 1.70) < 0.005 and "box_ratio" not in out[k] for k in (3, 4, 5))
    assert BOX_RATIO_RANGE[0] < 0.83 and BOX_RATIO_RANGE[1] > 1.21  # the range of people measured right


def test_two_walking_side_by_side_keep_their_sides():
    """Two people beside each other for 6 s (10 fps), the left one's track holding the right one's
    box in some unused frames (the tracks traded the detector's boxes): those boxes go back. A used
    row keeps its box (its height is that person's); two people crossing (each on either side half
    the time) are left alone."""
    from stature.people import untangle_pairs

    def walk(xs, used=()):
        rec = PersonRecord(seen=len(xs), first_frame=0, last_frame=len(xs) - 1)
        for f, x in enumerate(xs):
            rec.rows.append(f, [x - 12, 100, x + 12, 180], 1.7 if f in used else None, f in used,
                            "" if f in used else "occluded")
        return rec

    left, right = [300.0 + 2 * f for f in range(60)], [330.0 + 2 * f for f in range(60)]
    traded = {10, 11, 12, 40, 41}
    a = walk([right[f] if f in traded else left[f] for f in range(60)], used={41})
    b = walk([left[f] if f in traded else right[f] for f in range(60)])
    people = {1: a, 2: b}
    assert untangle_pairs(people, [1, 2], fps=10.0) == 4  # frame 41: a's row measured, left as it was
    xa = [(r[1][0] + r[1][2]) / 2 for r in a.rows]
    assert all(xa[f] == left[f] for f in range(60) if f != 41) and xa[41] == right[41]
    crossing = {1: walk(left[:30] + right[30:]), 2: walk(right[:30] + left[30:])}
    assert untangle_pairs(crossing, [1, 2], fps=10.0) == 0


def test_two_detector_boxes_on_one_person_are_one_candidate():
    """The detector's second box on one walker (shifted half a body sideways) finds the same
    silhouette: one candidate stays (the surer). A merged pair (two heads) keeps both boxes."""
    from stature.candidates import Candidate
    from stature.crowding import one_per_silhouette
    from stature.silhouette import Silhouette

    def sil(head_x, splits=()):
        return Silhouette(np.array([head_x, 100.0]), np.array([head_x + 1, 200.0]), np.array([80.0, 100, 120, 200]),
                          100.0, 0.8, False, True, splits)

    a = Candidate(np.array([75.0, 98, 115, 202]), 0.4, silhouette=sil(100.0))
    b = Candidate(np.array([90.0, 99, 128, 201]), 0.6, silhouette=sil(101.5))
    assert one_per_silhouette([a, b]) == [b]
    other = Candidate(np.array([130.0, 98, 170, 202]), 0.5, silhouette=sil(150.0))
    assert len(one_per_silhouette([a, b, other])) == 2
    pair = [Candidate(np.array([75.0, 98, 115, 202]), 0.4, silhouette=sil(100.0, (110.0,))),
            Candidate(np.array([90.0, 99, 128, 201]), 0.6, silhouette=sil(101.0, (110.0,)))]
    assert len(one_per_silhouette(pair)) == 2


def test_mostly_hidden_person_needs_more_usable_frames():
    from stature.people import measurable

    assert measurable(8, 30, min_used=6)  # seen 30 frames, 8 clean: a person
    assert not measurable(8, 149, min_used=6)  # 8 clean of 149: as likely two people merged
    assert not measurable(6, 27, min_used=6)  # a pair side by side read 2.07 m from 6 clean of 27
    assert measurable(18, 400, min_used=6) and not measurable(5, 5, min_used=6)


def test_a_head_painted_in_far_above_the_detectors_box_is_not_used():
    """Behind a person who stood still from the first frame the background is a painted-in guess;
    where it differs from the scene (a dark window painted as the wall around it) the window
    passed as the head: a 1.90 m man read 2.16 m in every frame. On background never seen empty a
    head top more than a tenth of the box's height above the detector's box is not believed; on
    background seen empty, or within the detector's own spread of box tops, it is."""
    from stature.candidates import Candidate
    from stature.frame_stages import _head_far_above_box
    from stature.silhouette import Silhouette

    unseen = np.zeros((400, 300), bool)
    unseen[40:380, 60:200] = True  # where a still person stood in every sample

    def candidate(head_y, source="detector", box_top=100.0):
        s = Silhouette(np.array([130.0, head_y]), np.array([130.0, 350.0]), np.array([90.0, head_y, 170, 350]),
                       350.0 - head_y, 0.8, False, True)
        return Candidate(np.array([90.0, box_top, 170, 350]), 0.9, source, silhouette=s)

    assert _head_far_above_box(unseen, candidate(60.0))  # 40 px above a 250 px box: 16 %
    assert _head_far_above_box(unseen, candidate(60.0, source="track"))  # a track's predicted box
    assert not _head_far_above_box(unseen, candidate(80.0))  # 8 %: box tops stop that low at the forehead
    assert not _head_far_above_box(unseen, candidate(60.0, source="motion"))  # no detector box to compare
    assert not _head_far_above_box(None, candidate(60.0))
    seen = np.zeros_like(unseen)
    assert not _head_far_above_box(seen, candidate(60.0))  # against background seen empty: a real head
