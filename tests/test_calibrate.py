"""Calibration from rendered marker videos (camera and rules against the truth), the CLI, and every
bad input: exit code 2, one line on stderr, no output file."""

import json

import cv2
import numpy as np
import pytest

from _calib_media import MARGIN_M, SIZE_M, media, person_height_errors, swept_range_m, true_corners  # noqa: F401
from stature import markers
from stature.calibration import (Calibration, MarkerSpec, calibrate_video, distance_from_bottom, load_calibration,
                                 marker_observation, roll_from_verticals, rule_distance)
from stature.camera import Camera
from stature.cli import main
from stature.errors import UserError


def run_cli(capsys, *argv):
    code = main(["calibrate", *map(str, argv)])
    out, err = capsys.readouterr()
    return code, out, err


def assert_refused(capsys, tmp_path, *argv, match: str):
    out_file = tmp_path / "CAL.json"
    code, out, err = run_cli(capsys, *argv, "-q", "--output", out_file)
    assert code == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("stature: error: "), err
    assert match in lines[0], lines[0]
    assert "Traceback" not in err
    assert not out_file.exists() and not list(tmp_path.glob(".stature-*"))
    return lines[0]


# ---------------------------------------------------------------------------------- measurements
def test_observation_moves_the_distance_down_to_the_ground_contact():
    marker = MarkerSpec(0.2, 0.05)
    quad = np.array([[100.0, 300], [140, 300], [140, 340], [100, 340]])  # 40 px tall, lower edge at y=340
    o = marker_observation(7, 1, quad, (640, 480), marker)
    assert o["height_px"] == pytest.approx(40) and o["cf"] == pytest.approx(0.005)
    assert o["distance_px"] == pytest.approx(140) == distance_from_bottom(340, 480)
    assert o["ground_distance_px"] == pytest.approx(140 - 0.05 / 0.005)
    flat = marker_observation(7, 1, np.array([[100.0, 300], [140, 300], [142, 310], [98, 310]]), (640, 480),
                              MarkerSpec(0.2, 0.0, on_floor=True))
    assert flat["height_px"] == pytest.approx(42) and flat["ground_distance_px"] == pytest.approx(175)


# ---------------------------------------------------------------------------------- rendered videos
# tolerances: pitch/roll (deg), camera height (relative), focal (relative), k1 (absolute)
SCENE_TOLERANCES = {
    "level": (0.15, 0.15, 0.01, 0.05, 0.05),
    "tilt10": (0.1, 0.1, 0.005, 0.01, 0.03),
    "tilt18": (0.15, 0.1, 0.005, 0.015, 0.03),
    "floor": (0.15, 0.1, 0.01, 0.02, 0.05),
}


@pytest.mark.slow
@pytest.mark.parametrize("scene", list(SCENE_TOLERANCES))
def test_marker_video_gives_the_camera_and_rules(media, scene):
    path, truth, cam = media.scene(scene)
    on_floor = truth["marker"]["on_floor"]
    fractions = []
    cal = calibrate_video(str(path), MarkerSpec(SIZE_M, MARGIN_M, on_floor=on_floor), progress=fractions.append)
    assert fractions[-1] == 1.0 and fractions == sorted(fractions)
    assert cal.camera is not None and cal.image_size == cam.image_size
    rep = cal.camera_report
    got, a = rep["solved"], cam.angles_deg()
    tp, tr, th, tf, tk = SCENE_TOLERANCES[scene]
    assert abs(got["pitch_deg"] - a["pitch_deg"]) < tp
    assert abs(got["roll_deg"] - a["roll_deg"]) < tr
    assert abs(got["camera_height_m"] / cam.height_m - 1) < th
    assert abs(got["focal_px"] / cam.focal_px - 1) < tf
    assert abs(got["k1"] - cam.dist[0]) < tk
    assert rep["residual_rms_px"] < 0.2
    # the 1-sigma values are honest: errors within a few sigma
    assert abs(got["pitch_deg"] - a["pitch_deg"]) < 5 * rep["sigmas"]["pitch_deg"] + 0.02
    # 1.8 m people anywhere in view over the swept ground: within 1 cm
    err = person_height_errors(cam, cal.camera, *swept_range_m(truth))
    assert len(err) > 50
    assert np.sqrt(np.mean(err ** 2)) < 0.005 and np.abs(err).max() < 0.01, (np.sqrt(np.mean(err ** 2)), np.abs(err).max())
    # Cf per frame against Cf_true = size / true pixel height
    rows = true_corners(truth)
    rel = []
    for o in cal.observations:
        t = rows[o["frame"]]
        true_px = (np.linalg.norm(t[1] - t[0]) + np.linalg.norm(t[2] - t[3])) / 2 if on_floor else markers.height_px(t)
        rel.append(o["cf"] / (SIZE_M / true_px) - 1)
    rel = np.array(rel)
    assert len(rel) >= 25
    assert abs(rel.mean()) < (0.004 if scene == "tilt18" else 0.002) and rel.std() < 0.008
    # rules: all fitted, chosen by leave-one-out, valid range = the fitted span
    assert cal.chosen_rule == min(cal.rules, key=lambda n: cal.rules[n]["loo_rms"])
    d = [o["ground_distance_px"] for o in cal.observations]
    assert cal.valid_range_px == (min(d), max(d))
    cf = cal.cf(np.array(d))
    assert np.sqrt(np.mean((cf - [o["cf"] for o in cal.observations]) ** 2)) == pytest.approx(
        cal.rules[cal.chosen_rule]["rms"], rel=1e-6)


@pytest.mark.slow
def test_cli_writes_a_calibration_and_a_summary(media, tmp_path, capsys):
    path, truth, cam = media.scene("tilt10")
    out_file = tmp_path / "CAL.json"
    code, out, err = run_cli(capsys, path, "--marker-size", SIZE_M, "--marker-margin", MARGIN_M, "-o", out_file)
    assert code == 0, err
    cal = load_calibration(str(out_file))
    assert cal.camera is not None and cal.rules and cal.marker.marker_id == 1
    assert cal.source["kind"] == "marker-video" and len(cal.observations) >= 25
    assert np.shape(cal.camera_report["covariance"]) == (len(cal.camera_report["parameters"]),) * 2
    for word in ("leave-one-out", "<- chosen", "camera: focal", "pitch", "height", "±"):
        assert word in out
    assert "calibrate" in err  # the progress bar, on stderr

    code, out, _ = run_cli(capsys, path, "--marker-size", SIZE_M, "--marker-margin", MARGIN_M, "--rule", "linear",
                           "--marker-id", 1, "-q", "-o", tmp_path / "lin.json")
    assert code == 0 and load_calibration(str(tmp_path / "lin.json")).chosen_rule == "linear"


@pytest.mark.slow
def test_known_intrinsics_are_kept_and_only_the_pose_solved(media, tmp_path, capsys):
    path, truth, cam = media.scene("tilt18")
    k_file = tmp_path / "K.json"
    k_file.write_text(json.dumps({"K": cam.K.tolist(), "dist": cam.dist.tolist()}))
    code, out, err = run_cli(capsys, path, "--marker-size", SIZE_M, "--marker-margin", MARGIN_M,
                             "--intrinsics", k_file, "-q", "-o", tmp_path / "CAL.json")
    assert code == 0, err
    cal = load_calibration(str(tmp_path / "CAL.json"))
    assert cal.camera_report["parameters"] == ["pitch_deg", "roll_deg", "camera_height_m"]
    np.testing.assert_allclose(cal.camera.K, cam.K)
    np.testing.assert_allclose(cal.camera.dist, cam.dist)
    assert abs(cal.camera.height_m - cam.height_m) < 0.01
    err = person_height_errors(cam, cal.camera, *swept_range_m(truth))
    assert np.abs(err).max() < 0.01


def test_walkers_get_the_marker_calibration_as_base(media, tmp_path, capsys, monkeypatch):
    walkers = pytest.importorskip("stature.walkers")
    seen = {}

    def fake(csv_path, image_size, base=None):
        seen.update(csv=csv_path, size=image_size, base=base)
        return Calibration(image_size=tuple(image_size), source={"kind": "walkers"},
                           camera=Camera.from_pose(image_size, 600, 2.5, 10))

    monkeypatch.setattr(walkers, "calibrate_from_walkers", fake)
    code, _, err = run_cli(capsys, "--walkers", "w.csv", "--image-size", "640x480", "-o", tmp_path / "a.json")
    assert code == 0, err
    assert seen == {"csv": "w.csv", "size": (640, 480), "base": None}
    cam_file = tmp_path / "cam.json"
    cam_file.write_text(json.dumps(Camera.from_pose((640, 480), 600, 2.5, 10).to_dict()))
    code, _, err = run_cli(capsys, "--camera", cam_file, "--walkers", "w.csv", "-o", tmp_path / "b.json")
    assert code == 0, err
    assert seen["size"] == (640, 480) and seen["base"].camera is not None


# ---------------------------------------------------------------------------------- known cameras
def _camera_dict():
    return Camera.from_pose((640, 480), 600, 2.5, 12, 3, dist=(-0.1, 0.01, 0, 0, 0)).to_dict()


def test_known_camera_file_makes_a_camera_only_calibration(tmp_path, capsys):
    cam_file = tmp_path / "CAMERA.json"
    d = _camera_dict()
    d.pop("derived")
    cam_file.write_text(json.dumps(d))
    code, out, err = run_cli(capsys, "--camera", cam_file, "-o", tmp_path / "CAL.json")
    assert code == 0, err
    cal = load_calibration(str(tmp_path / "CAL.json"))
    assert cal.rules == {} and cal.camera.height_m == pytest.approx(2.5)
    assert cal.default_method == "metric" and "camera (camera-file)" in out


@pytest.mark.parametrize("change,match", [
    (lambda d: d.pop("K"), "missing 'K'"),
    (lambda d: d.update(K=[[600, 0, 320], [0, 600, 240]]), "K must be 3x3"),
    (lambda d: d.update(dist=[0.1, 0.2, 0.3]), "dist must have"),
    (lambda d: d.update(rvec=[[1, 0, 0], [0, 1, 0], [0, 0.5, 1]]), "not a rotation"),
    (lambda d: d.update(rvec=[0.1, 0.2]), "rvec must have 3 values"),
    (lambda d: d.update(tvec=[0, float("nan"), 1]), "NaN"),
    (lambda d: d.update(image_size=[640]), "image_size"),
    (lambda d: d.update(tvec=[0, -5.0, 0.0], rvec=[0, 0, 0]), "above the ground"),
    (lambda d: d.update(K="eye"), "numbers"),
    (lambda d: d.update(tvec=[1000 * v for v in d["tvec"]]), "millimetres"),  # 2500 m up
])
def test_known_camera_file_refusals(tmp_path, capsys, change, match):
    d = _camera_dict()
    change(d)
    cam_file = tmp_path / "CAMERA.json"
    cam_file.write_text(json.dumps(d).replace("NaN", "NaN"))
    assert_refused(capsys, tmp_path, "--camera", cam_file, match=match)


def test_a_camera_file_given_as_the_calibration_is_read_as_one(tmp_path, capsys):
    """`stature measure --calibration CAMERA.json`: the camera file is read as `calibrate
    --camera` reads it (the same camera, metric heights); a bad one is refused as there."""
    cam_file = tmp_path / "CAMERA.json"
    cam_file.write_text(json.dumps(_camera_dict()))
    run_cli(capsys, "--camera", cam_file, "-o", tmp_path / "CAL.json")
    direct, via = load_calibration(str(cam_file)), load_calibration(str(tmp_path / "CAL.json"))
    assert direct.default_method == "metric" and direct.rules == {}
    assert direct.source == via.source and direct.image_size == via.image_size
    assert all(np.allclose(getattr(direct.camera, k), getattr(via.camera, k)) for k in ("K", "dist", "rvec", "tvec"))
    d = _camera_dict()
    d["K"] = [[600, 0, 320], [0, 600, 240]]
    cam_file.write_text(json.dumps(d))
    with pytest.raises(UserError, match=r"camera file .*K must be 3x3"):
        load_calibration(str(cam_file))


def test_camera_and_intrinsics_files_that_are_not_json(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text('{"K": [[1, 0')
    assert_refused(capsys, tmp_path, "--camera", bad, match="not valid JSON")
    assert_refused(capsys, tmp_path, "--camera", tmp_path / "none.json", match="not found")


@pytest.mark.slow
def test_camera_file_must_fit_the_video(media, tmp_path, capsys):
    path, _, _ = media.scene("tilt10")
    d = Camera.from_pose((1280, 720), 600, 2.5, 12).to_dict()
    cam_file = tmp_path / "CAMERA.json"
    cam_file.write_text(json.dumps(d))
    assert_refused(capsys, tmp_path, path, "--marker-size", SIZE_M, "--marker-margin", MARGIN_M,
                   "--camera", cam_file, match="differs from the video")
    k_file = tmp_path / "K.json"
    k_file.write_text(json.dumps({"K": [[600, 0, 320], [0, 600, 240], [0, 0, 2]], "dist": [0, 0, 0, 0]}))
    assert_refused(capsys, tmp_path, path, "--marker-size", SIZE_M, "--marker-margin", MARGIN_M,
                   "--intrinsics", k_file, match="intrinsics file")


# ---------------------------------------------------------------------------------- bad input
MARKER = ("--marker-size", SIZE_M, "--marker-margin", MARGIN_M)


def test_refuses_missing_and_non_video_files(tmp_path, capsys):
    assert_refused(capsys, tmp_path, tmp_path / "nope.mp4", *MARKER, match="not found")
    text = tmp_path / "notes.mp4"
    text.write_text("this is not a video\n" * 50)
    assert_refused(capsys, tmp_path, text, *MARKER, match="not a video")


def test_refuses_a_video_without_readable_frames(tmp_path, capsys):
    import av

    full = tmp_path / "full.mp4"
    with av.open(str(full), "w", options={"movflags": "faststart"}) as c:
        s = c.add_stream("libx264", rate=25)
        s.width = s.height = 64
        s.pix_fmt = "yuv420p"
        for i in range(5):
            for p in s.encode(av.VideoFrame.from_ndarray(np.full((64, 64, 3), 40 * i, np.uint8), format="bgr24")):
                c.mux(p)
        for p in s.encode():
            c.mux(p)
    data = full.read_bytes()
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(data[: data.find(b"mdat") + 4])  # the index survives, the frames do not
    assert_refused(capsys, tmp_path, cut, *MARKER, match="no readable frames")


def test_refuses_missing_options(tmp_path, capsys):
    assert_refused(capsys, tmp_path, match="give a marker VIDEO")
    assert_refused(capsys, tmp_path, "v.mp4", "--marker-margin", "0.03", match="--marker-size")
    assert_refused(capsys, tmp_path, "v.mp4", "--marker-size", "0.2", match="--marker-margin")
    assert_refused(capsys, tmp_path, "--rule", "linear", "--camera", "c.json", match="--rule goes with a marker VIDEO")


@pytest.mark.slow
def test_refuses_unknown_dictionary_and_rule(media, tmp_path, capsys):
    path, _, _ = media.scene("tilt10")
    assert_refused(capsys, tmp_path, path, *MARKER, "--dictionary", "DICT_9X9_7", match="unknown ArUco dictionary")
    assert_refused(capsys, tmp_path, path, *MARKER, "--rule", "spline", match="unknown function rule 'spline'")


@pytest.mark.slow
def test_refuses_when_the_marker_is_of_another_dictionary_or_id(media, tmp_path, capsys):
    path, _, _ = media.scene("tilt10")
    line = assert_refused(capsys, tmp_path, path, *MARKER, "--dictionary", "DICT_6X6_250",
                          match="no ArUco marker of DICT_6X6_250")
    assert "DICT_4X4_50 (ids 1)" in line and "--dictionary" in line
    line = assert_refused(capsys, tmp_path, path, *MARKER, "--marker-id", "7", match="DICT_4X4_50 id 7")
    assert "id(s) 1" in line


def _frames(path):
    cap = cv2.VideoCapture(str(path))
    out = []
    while True:
        ok, f = cap.read()
        if not ok:
            return out
        out.append(f)


@pytest.mark.slow
def test_refuses_a_marker_never_wholly_in_view(media, tmp_path, capsys):
    path, truth, _ = media.scene("tilt10")
    frames, rows = _frames(path), true_corners(truth)
    cropped = []
    for i, c in sorted(rows.items()):  # crop each frame so that the frame's left edge cuts the marker
        x0 = int(np.floor(c[:, 0].min())) + 1
        if 0 <= x0 <= frames[i].shape[1] - 320:
            cropped.append(np.ascontiguousarray(frames[i][:, x0: x0 + 320]))
    assert len(cropped) >= 12
    video = media.frames_video("cut-marker", cropped)
    assert_refused(capsys, tmp_path, video, *MARKER, match="never wholly inside the frame")


@pytest.mark.slow
def test_refuses_too_few_frames_and_a_narrow_sweep(media, tmp_path, capsys):
    path, truth, _ = media.scene("tilt10")
    frames, rows = _frames(path), true_corners(truth)
    seen = sorted(rows)
    few = media.frames_video("few", [frames[i] for i in seen[10:16]] + [frames[0]] * 4)
    assert_refused(capsys, tmp_path, few, *MARKER, match="need at least 10")
    still = media.frames_video("still", [frames[seen[20]]] * 14)
    assert_refused(capsys, tmp_path, still, *MARKER, match="covers only")


def test_refuses_a_marker_too_small_to_find_its_edges(media, tmp_path, capsys):
    """The marker video at 0.4 of its size: the marker is 6-11 px tall, the bias-free edge fit
    fails in 11 of its 14 frames, and the detector's own corners there (~0.5 px inside the true
    ones, 5-10 % of the marker) put the camera 2.09 m up for 2.50 (its sigma 0.09 m): refused, with
    what to film instead. At half size (17 frames, 6 of them unrefined but 12 px tall or more) it
    still calibrates, within 2 cm."""
    path, _, cam = media.scene("tilt10")
    frames = _frames(path)
    small = media.frames_video("small", [cv2.resize(f, None, fx=0.4, fy=0.4, interpolation=cv2.INTER_AREA)
                                         for f in frames])
    line = assert_refused(capsys, tmp_path, small, *MARKER, match="large enough to find its edges")
    assert "nearer or at a higher resolution" in line
    half = media.frames_video("half", [cv2.resize(f, None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA)
                                       for f in frames])
    cal = calibrate_video(str(half), MarkerSpec(SIZE_M, MARGIN_M))
    assert abs(cal.camera.height_m - cam.height_m) < 0.02


def test_refuses_a_marker_whose_white_border_is_too_narrow(tmp_path, capsys):
    """A board whose white reaches a twentieth of the marker's side around it (1 px here): no edge
    can be fitted, and the detector's own corners were off by 2-12 %, which read heights 12 cm too
    tall on average (24 cm at worst) with only a warning: refused, with what to print instead. At a
    tenth of its side (0.6 of a cell) it calibrates, heights within 0.1 cm on average (before: 1.3 cm
    too tall)."""
    from dataclasses import replace

    from stature import synth

    cam = Camera.from_pose((640, 480), 600, 2.5, 10.0, 2.0)
    truths = {}
    for quiet, name in ((0.05, "narrow.mp4"), (0.1, "tenth.mp4")):
        sweep = replace(synth.MarkerSweep(n_frames=80), board_quiet_frac=quiet)
        truths[name] = synth.render_marker_video(str(tmp_path / name), cam, sweep=sweep, seed=3)
    line = assert_refused(capsys, tmp_path, tmp_path / "narrow.mp4", *MARKER, match="white around the marker is too narrow")
    assert "white margin of a cell or more" in line
    cal = calibrate_video(str(tmp_path / "tenth.mp4"), MarkerSpec(SIZE_M, MARGIN_M))
    dmin, dmax = swept_range_m(truths["tenth.mp4"])
    errors = person_height_errors(cam, cal.camera, dmin, dmax)
    assert abs(errors.mean()) < 0.003 and np.abs(errors).max() < 0.01, (errors.mean(), np.abs(errors).max())


def test_soft_marker_edges_through_a_tone_curve_are_measured_where_they_are(tmp_path):
    """The renders' marker edges are sharp (fitted blur 0.1-0.4 px); a camera's are softer, and
    blur in linear light through a tone curve makes the black marker look small (tilt10-640's
    marker video blurred 0.8 px so: heights +6.2 cm). The calibration finds the curve from the
    marker's own border, fits the corners again through it and says so; the heights come out
    right, their uncertainty keeps a share of the shift. Whites clipped by overexposure move sharp
    edges so too, and are taken back the same way. Motion blur (the marker moving during the
    exposure) is warned of; a sharp video gets neither warning and no curve."""
    from stature import synth
    from stature.synth import VideoWriter

    cam = Camera.from_pose((640, 480), 600, 2.5, 10.0, 2.0)
    sharp = tmp_path / "sharp.mp4"
    truth = synth.render_marker_video(str(sharp), cam, sweep=synth.MarkerSweep(n_frames=70), seed=3)
    frames = _frames(sharp)

    def linear_light_blur(f):
        linear = cv2.GaussianBlur((f.astype(np.float32) / 255) ** 2.2, (0, 0), 0.9)
        return np.clip(255 * linear ** (1 / 2.2) + 0.5, 0, 255).astype(np.uint8)

    def overexposed(f):  # sharp, but the whites clipped (direct sunlight: "the white parts washed out")
        return np.clip(1.5 * f.astype(np.float32) + 0.5, 0, 255).astype(np.uint8)

    variants = {"soft": linear_light_blur, "moving": lambda f: cv2.filter2D(f, -1, np.ones((1, 4), np.float32) / 4),
                "overexposed": overexposed}
    warned, cals = {}, {}
    for name, change in variants.items():
        with VideoWriter(str(tmp_path / f"{name}.mp4"), (640, 480), 25.0) as vw:
            for f in frames:
                vw.write(change(f))
    for name in ("sharp", *variants):
        cals[name] = calibrate_video(str(tmp_path / f"{name}.mp4"), MarkerSpec(SIZE_M, MARGIN_M))
        warned[name] = " ".join(cals[name].camera_report["warnings"])
    for words in ("edges are soft", "edges looked", "moved during the exposure"):
        assert words not in warned["sharp"]
    assert "tone_gamma" not in cals["sharp"].source and "tone_gamma" not in cals["moving"].source
    assert "edges looked" in warned["soft"] and "tone curve" in warned["soft"]
    assert 1.3 < cals["soft"].source["tone_gamma"] < 2.4 and cals["soft"].source["edge_shift_px"] > 0.15
    assert "edges looked" in warned["overexposed"] and cals["overexposed"].source["tone_gamma"] > 1.3
    assert "moved during the exposure" in warned["moving"] and "blurred sideways" in warned["moving"]
    dmin, dmax = swept_range_m(truth)
    errors = {name: person_height_errors(cam, cals[name].camera, dmin, dmax) for name in ("sharp", "soft", "overexposed")}
    assert abs(errors["sharp"].mean()) < 0.003, errors["sharp"].mean()
    assert abs(errors["soft"].mean()) < 0.012, errors["soft"].mean()  # (+5.9 cm without the curve)
    assert abs(errors["overexposed"].mean()) < 0.01, errors["overexposed"].mean()
    # the heights' calibration uncertainty carries the share of the shift that may remain
    from stature.heights import HeightMeter

    assert "edge_scale_sigma" not in cals["sharp"].source
    scale = cals["soft"].source["edge_scale_sigma"]
    assert 0.003 < scale < 0.02, scale
    assert cals["moving"].source["edge_scale_sigma"] > 0.02
    head, sole = cam.project(np.array([[0.0, 6.0, 1.8], [0.0, 6.0, 0.0]]))
    for name in ("sharp", "soft"):
        meter = HeightMeter(cals[name], method="metric")
        sigma = meter.calibration_sigma(head[None], sole[None], np.array([1.8]))[0]
        assert (sigma >= scale * 1.8) == (name == "soft"), (name, sigma)


# ---------------------------------------------------------------------------------- CAL.json
def _valid_cal(tmp_path) -> dict:
    from stature.rules import fit_rule

    d = np.linspace(10, 200, 20)
    fit = fit_rule("linear", d, 0.01 + 1e-5 * d)
    cal = Calibration(image_size=(640, 480), marker=MarkerSpec(0.2, 0.05), rules={"linear": fit},
                      chosen_rule="linear", valid_range_px=(10.0, 200.0),
                      camera=Camera.from_pose((640, 480), 600, 2.5, 10))
    cal.save(str(tmp_path / "ok.json"))
    return json.loads((tmp_path / "ok.json").read_text())


@pytest.mark.parametrize("mutate,match", [
    (lambda d: d.update(version=2), "version 2"),
    (lambda d: d.update(schema="other"), "not a stature calibration"),
    (lambda d: d.pop("image_size"), "malformed"),
    (lambda d: d.update(chosen_rule="cubic"), "chosen_rule 'cubic'"),
    (lambda d: d.update(camera={"K": [[1]]}), "malformed"),
    (lambda d: d.update(camera=None, rules={}, chosen_rule=None), "neither a camera nor a function rule"),
    (lambda d: d["rules"]["linear"].pop("params"), "no params"),
])
def test_load_calibration_refusals(tmp_path, mutate, match):
    d = _valid_cal(tmp_path)
    mutate(d)
    (tmp_path / "bad.json").write_text(json.dumps(d))
    with pytest.raises(UserError, match=match):
        load_calibration(str(tmp_path / "bad.json"))


def test_load_calibration_round_trip_truncation_and_camera_only(tmp_path):
    d = _valid_cal(tmp_path)
    cal = load_calibration(str(tmp_path / "ok.json"))
    assert cal.cf(100.0) == pytest.approx(0.011) and cal.in_valid_range([5, 100]).tolist() == [False, True]
    text = (tmp_path / "ok.json").read_text()
    (tmp_path / "cut.json").write_text(text[: len(text) // 2])
    with pytest.raises(UserError, match="not valid JSON"):
        load_calibration(str(tmp_path / "cut.json"))
    with pytest.raises(UserError, match="not found"):
        load_calibration(str(tmp_path / "missing.json"))
    d.update(rules={}, chosen_rule=None, valid_range_px=None)
    (tmp_path / "cam.json").write_text(json.dumps(d))
    only = load_calibration(str(tmp_path / "cam.json"))
    assert only.camera is not None and only.rules == {}
    with pytest.raises(UserError, match="no function rule"):
        only.cf(10.0)


# ---------------------------------------------------------------------------------- rolled cameras
@pytest.mark.parametrize("pitch, roll", [(0.0, 5.0), (8.0, 5.0), (15.0, -7.0), (10.0, 0.0)])
def test_rule_distance_is_level_for_a_rolled_camera(pitch, roll):
    """Marker sides (vertical segments over the ground) give the roll; after it, ground points at
    one forward distance share one rule distance, as on a level camera (without: tens of px apart)."""
    cam = Camera.from_pose((640, 480), 600.0, 1.8, pitch, roll_deg=roll)
    rng = np.random.default_rng(3)
    xy = np.c_[rng.uniform(-2, 2, 40), rng.uniform(3, 9, 40)]
    tops = cam.project(np.c_[xy, np.full(40, 0.27)]) + rng.normal(0, 0.2, (40, 2))
    bottoms = cam.project(np.c_[xy, np.full(40, 0.034)]) + rng.normal(0, 0.2, (40, 2))
    got = roll_from_verticals(tops, bottoms, cam.image_size)
    assert abs(abs(got) - abs(roll)) < 0.3 and (roll == 0 or np.sign(got) == -np.sign(roll))
    line = cam.project(np.c_[np.linspace(-2.5, 2.5, 11), np.full(11, 6.0), np.zeros(11)])
    turned = rule_distance(line, cam.image_size, got)
    assert np.ptp(turned) < 1.5  # 0.2 px noise on the sides: ~0.1 deg
    if roll:
        assert np.ptp(distance_from_bottom(line[:, 1], 480)) > 30
    assert rule_distance([[100.0, 340.0]], (640, 480), 0.0)[0] == pytest.approx(140)


def test_calibration_keeps_its_roll_and_refuses_a_wild_one():
    cal = Calibration((640, 480), rules={"linear": {"name": "linear", "params": [0.01, 0.0]}},
                      chosen_rule="linear", rule_roll_deg=-4.5)
    back = Calibration.from_dict(json.loads(json.dumps(cal.to_dict())))
    assert back.rule_roll_deg == -4.5
    assert back.rule_distance([[319.5, 239.5]])[0] == pytest.approx(240.5)
    bad = cal.to_dict() | {"rule_roll_deg": 80}
    with pytest.raises(UserError, match="rule_roll_deg"):
        Calibration.from_dict(bad)


@pytest.mark.slow
def test_a_short_sweep_keeps_a_camera_that_is_fixed(media, tmp_path):
    """The marker carried over only 8 % of the frame's height of distance: too little for the
    function rule (a tenth is needed), but the marker's corners still fix the camera. It is kept,
    with a warning that says so, and 1.8 m people where the marker went measure within 1 cm."""
    path, truth, cam = media.scene("tilt10")
    frames, rows = _frames(path), true_corners(truth)
    h = cam.image_size[1]
    low = {i: float((c[2][1] + c[3][1]) / 2) for i, c in rows.items()}
    bands = [sorted(i for i, y in low.items() if y0 <= y <= y0 + 0.08 * h) for y0 in low.values()]
    band = max(bands, key=len)  # the 8 % of the frame the marker spent most frames in
    assert len(band) >= 15
    cal = calibrate_video(str(media.frames_video("short-sweep", [frames[i] for i in band])), MarkerSpec(SIZE_M, MARGIN_M))
    assert cal.camera is not None
    assert any("covers only" in w and "fixed well enough" in w for w in cal.camera_report["warnings"])
    d = [r["ground_distance_m"] for r in truth["frames"] if r["frame"] in set(band)]
    err = person_height_errors(cam, cal.camera, min(d), max(d))
    assert len(err) > 20 and np.abs(err).max() < 0.01, np.abs(err).max()
