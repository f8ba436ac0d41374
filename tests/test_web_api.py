"""The web app's JSON API, through a real `stature serve` subprocess on loopback.

Fast tests check what is refused and where files go; the slow ones run the real pipeline on short
rendered videos: same heights as the CLI, two jobs at once, cancel, restart and crash recovery."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time

import cv2
import numpy as np
import pytest

from _web_helpers import Server, files_under, multipart, web_media  # noqa: F401  (web_media is a fixture)
from stature.web.forms import FormError, display_name, motion, sniff_container
from stature.web.store import INTERRUPTED, Store, new_job_id


# --------------------------------------------------------------------- pure parts
def test_sniff_container_knows_videos_and_refuses_text():
    assert sniff_container(b"\x00\x00\x00\x20ftypisom" + b"\0" * 20) == "mp4"
    assert sniff_container(b"RIFF\x00\x00\x00\x00AVI LIST") == "avi"
    assert sniff_container(b"\x1a\x45\xdf\xa3\x01\x00") == "mkv"
    assert sniff_container(b"this is plain text, not a video at all") is None
    assert sniff_container(b"") is None


def test_display_name_is_never_a_path():
    assert display_name("../../escape.mp4") == "escape.mp4"
    assert display_name("..\\..\\evil\x00.mp4") == "evil.mp4"
    assert display_name("") == "video"
    long = display_name("a" * 500 + ".mp4")
    assert len(long) == 120 and long.endswith("....mp4")


def test_motion_toggle_values_any_case():
    assert motion({}) == "mog2"
    assert motion({"motion": "off"}) == "none"
    assert motion({"motion": "true"}) == "mog2"
    assert motion({"motion": "knn"}) == motion({"motion": "KNN"}) == "knn"
    assert motion({"motion": "Off"}) == "none"
    with pytest.raises(FormError):
        motion({"motion": "sometimes"})


def test_store_marks_jobs_left_running_as_failed(tmp_path):
    store = Store(str(tmp_path / "data"))
    running, queued = new_job_id(), new_job_id()
    for job_id in (running, queued):
        os.makedirs(store.job_dir(job_id))
        store.add(job_id, "calibration", {"marker_size": 0.2})
    assert store.start(running)
    assert Store(str(tmp_path / "data")).recover() == 1
    assert store.get(running)["status"] == "failed"
    assert store.get(running)["error"] == INTERRUPTED
    assert store.get(queued)["status"] == "queued"


def test_a_measurement_measured_again_at_the_walkers_rate_says_so(tmp_path):
    from stature.web.app import create_app

    app = create_app(str(tmp_path / "data"), start_jobs=False)
    store = app.extensions["stature"].store
    job_id = new_job_id()
    os.makedirs(store.job_dir(job_id))
    store.add(job_id, "measurement", {"motion": "mog2"}, upload_name="frames.mp4", calibration_id="")
    result = {"video": "frames.mp4", "frames": 10, "fps": 9.4, "fps_source": "walkers", "fps_read": 25.0,
              "fps_from_walkers": 9.41, "method": "metric", "people": [], "per_frame": [], "unmeasured": []}
    assert store.finish(job_id, "done", result=result)
    page = app.test_client().get(f"/measurements/{job_id}").get_data(as_text=True)
    assert 'id="fps-note"' in page and "Measured at 9.4 fps" in page and "25.0 fps read" in page
    result.update(fps=25.0, fps_source="container")
    other = new_job_id()
    os.makedirs(store.job_dir(other))
    store.add(other, "measurement", {"motion": "mog2"}, upload_name="v.mp4", calibration_id="")
    assert store.finish(other, "done", result=result)
    assert 'id="fps-note"' not in app.test_client().get(f"/measurements/{other}").get_data(as_text=True)


# --------------------------------------------------------------------- one server for the fast tests
def _tiny_video(path: str, frames: int = 8) -> bytes:
    writer = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"MJPG"), 10, (96, 64))
    for i in range(frames):
        writer.write(np.full((64, 96, 3), 30 * i % 255, np.uint8))
    writer.release()
    with open(path, "rb") as f:
        return f.read()


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    root = tmp_path_factory.mktemp("web-fast")
    srv = Server(str(root / "a" / "b" / "data"), max_upload_mb=1, log_path=str(root / "serve.log")).start()
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def tiny_video(tmp_path_factory) -> bytes:
    return _tiny_video(str(tmp_path_factory.mktemp("tiny") / "tiny.avi"))


def _form(fields: dict, video: bytes) -> tuple[bytes, dict]:
    body, content_type = multipart(fields, {"video": ("v.avi", video)})
    return body, {"Content-Type": content_type, "Accept": "text/html"}


def _still_up(server: Server) -> None:
    status, health = server.get("/api/health")
    assert status == 200 and health["ok"] is True
    assert server.alive()


def test_text_file_posing_as_mp4_is_refused_with_a_message(server):
    status, body = server.post("/api/calibrations", {"marker_size": "0.236", "marker_margin": "0.034"},
                               {"video": ("people.mp4", b"just some text, honestly\n" * 40)})
    assert status == 415
    assert "not a video" in body["error"] and "people.mp4" in body["error"]
    assert "\n" not in body["error"]
    _still_up(server)


def test_oversized_upload_gets_413_with_json(server):
    status, body = server.post("/api/calibrations", {"marker_size": "0.236"},
                               {"video": ("big.mp4", b"\x00\x00\x00\x20ftypisom" + b"\0" * (1_300_000))})
    assert status == 413
    assert "limit of 1 MB" in body["error"]
    # just over the limit, within the request's allowance for the form around it: still 413, nothing kept
    before = files_under(server.data_dir)
    status, body = server.post("/api/calibrations", {"marker_size": "0.236", "marker_margin": "0.034"},
                               {"video": ("big.mp4", b"\x00\x00\x00\x20ftypisom" + b"\0" * (2 ** 20 + 30_000))})
    assert status == 413 and "limit of 1 MB" in body["error"], body
    assert {p for p in files_under(server.data_dir) - before if "input." in p} == set()
    _still_up(server)


@pytest.mark.parametrize("fields, words", [
    ({"marker_size": "abc"}, "marker_size must be a number"),
    ({"marker_size": "-0.2"}, "marker_size must be > 0"),
    ({}, "marker_size is required"),
    ({"marker_size": "0.2", "marker_margin": "-1"}, "marker_margin must be >= 0"),
    ({"marker_size": "0.2", "dictionary": "DICT_NOPE"}, "not an OpenCV ArUco dictionary"),
    ({"marker_size": "0.2", "marker_id": "one"}, "marker_id must be a whole number"),
    ({"marker_size": "0.2", "rule": "magic"}, "rule must be one of"),
])
def test_bad_calibration_form_values_are_400(server, tiny_video, fields, words):
    status, body = server.post("/api/calibrations", fields, {"video": ("cal.avi", tiny_video)})
    assert status == 400, body
    assert words in body["error"]


def test_bad_measurement_form_values_are_400(server, tiny_video):
    status, body = server.post("/api/measurements", {}, {"video": ("p.avi", tiny_video)})
    assert status == 400 and "calibration_id is required" in body["error"]
    status, body = server.post("/api/measurements", {"calibration_id": "0123456789abcdef"},
                               {"video": ("p.avi", tiny_video)})
    assert status == 400 and "no calibration with id" in body["error"]


@pytest.mark.slow
def test_a_measurement_at_a_given_frame_rate(slow_server, web_media, calibration, measurement):
    """The form's frame rate overrides the video's (15 fps here); a bad one is a 400. (After the
    module's first measurement: the restart test expects that one to be the oldest.)"""
    fields = {"calibration_id": calibration["id"]}
    for bad in ("-7", "fast", "0"):
        status, body = slow_server.post("/api/measurements", {**fields, "fps": bad},
                                        {"video": ("people.mp4", _read(web_media["people"]))})
        assert status == 400 and "fps must be" in body["error"], (bad, body)
    job = slow_server.wait("measurement", _measure(slow_server, web_media, calibration["id"], fps="30"))
    assert job["status"] == "done", job
    assert job["params"]["fps"] == 30.0 and job["result"]["fps"] == 30.0


def test_a_known_camera_is_a_calibration_of_its_own(server, tiny_video):
    """A CAMERA.json uploaded alone (no marker video) is a calibration holding that camera, metric
    heights and no function rule, as `stature calibrate --camera` writes it; its page says so; a
    measurement can pick it. A bad camera file is refused with its one-line problem."""
    from stature.camera import Camera

    camera = Camera.from_pose((96, 64), 90.0, 2.5, 12.0).to_dict()
    status, body = server.post("/api/calibrations", {}, {"camera": ("CAMERA.json", json.dumps(camera).encode())})
    assert status == 202, body
    job = server.wait("calibration", body["id"], timeout=60)
    assert job["status"] == "done", job
    cal = job["calibration"]
    assert cal["schema"] == "stature.calibration" and cal["rules"] == {} and not cal["observations"]
    assert cal["camera"]["K"] == camera["K"] and cal["source"]["kind"] == "camera-file"
    status, page = server.get(f"/calibrations/{body['id']}")
    assert status == 200 and b"a known camera (CAMERA.json)" in page and b"cf-chart" not in page
    status, started = server.post("/api/measurements", {"calibration_id": body["id"], "method": "metric"},
                                  {"video": ("p.avi", tiny_video)})
    assert status == 202, started
    status, refused = server.post("/api/measurements", {"calibration_id": body["id"], "method": "rule"},
                                  {"video": ("p.avi", tiny_video)})
    assert status == 400 and "no function rule" in refused["error"]
    for data, code, words in ((json.dumps(dict(camera, K=[[1, 0, 0]])).encode(), 400, "K must be 3x3"),
                              (b"not json at all", 415, "is not JSON"),
                              (json.dumps(dict(camera, tvec=[1000 * v for v in camera["tvec"]])).encode(), 400,
                               "millimetres"),
                              (b"[" * 60000, 415, "is not JSON"),  # nested too deep for the parser
                              (json.dumps(dict(camera, extras=5)).encode(), 400, "extras must be a JSON object"),
                              (json.dumps(dict(camera, image_size=[1e30, 64])).encode(), 400, "no video's"),
                              (json.dumps(dict(camera, image_size=[True, 64])).encode(), 400, "two positive integers"),
                              (json.dumps(dict(camera, image_size=[96, 64])).replace("96", "1e400", 1).encode(), 400,
                               "two positive integers")):
        status, bad = server.post("/api/calibrations", {}, {"camera": ("CAMERA.json", data)})
        assert status == code and words in bad["error"] and "\n" not in bad["error"], bad
    _still_up(server)


def test_missing_video_is_400(server):
    status, body = server.post("/api/calibrations", {"marker_size": "0.2"})
    assert status == 400 and "no video file" in body["error"]


def test_upload_named_escape_writes_nothing_outside_the_data_dir(server, tiny_video):
    root = os.path.dirname(os.path.dirname(os.path.dirname(server.data_dir)))
    before = files_under(root)
    status, body = server.post("/api/calibrations", {"marker_size": "0.2"},
                               {"video": ("../../escape.mp4", tiny_video)})
    assert status == 202, body
    job = server.wait("calibration", body["id"], timeout=120)
    assert job["upload_name"] == "escape.mp4"
    new = files_under(root) - before
    data = os.path.relpath(server.data_dir, root)
    outside = {p for p in new if not p.startswith(data + os.sep) and p != "serve.log"}
    assert outside == set()
    assert not any("escape" in p for p in files_under(root))
    stored = [p for p in files_under(server.data_dir) if p.startswith(os.path.join("jobs", body["id"], "input."))]
    assert stored == [os.path.join("jobs", body["id"], "input.avi")]
    # the tiny video has no marker in it: the job fails with a plain message, the server stays up
    assert job["status"] == "failed" and job["error"] and "\n" not in job["error"]
    status, page = server.get(f"/calibrations/{body['id']}")
    assert status == 200 and b'href="/calibrate">Start a new calibration' in page
    _still_up(server)


def test_the_form_pages_work_without_javascript(server, tiny_video):
    status, page = server.post("/calibrate", {"marker_size": "huge"}, {"video": ("cal.avi", tiny_video)},
                               headers={"Accept": "text/html"})
    assert status == 400 and b"marker_size must be a number" in page and b'value="huge"' in page
    assert b'id="camera-error"' not in page
    # a bad known camera's problem is shown by the camera's form, not the marker video's
    status, page = server.post("/calibrate", {}, {"camera": ("CAMERA.json", b"not json")}, headers={"Accept": "text/html"})
    assert status == 415 and b'id="camera-error"' in page and b"is not JSON" in page
    marker_form = page.split(b'id="camera-form"')[0]
    assert b"is not JSON" not in marker_form
    status, _, headers = server.request("POST", "/calibrate", *_form({"marker_size": "0.2"}, tiny_video))
    assert status == 303 and re.search(r"/calibrations/[0-9a-f]{16}$", headers["Location"])


def test_unknown_ids_and_paths_are_json_404(server):
    for path in ("/api/calibrations/0123456789abcdef", "/api/measurements/../../etc/passwd",
                 "/api/measurements/0123456789abcdef/result.json", "/api/nothing-here"):
        status, body = server.get(path)
        assert status == 404, path
        assert isinstance(body, dict) and body["error"]
    status, body = server.get("/api/calibrations?status=bogus")
    assert status == 400 and "status must be one of" in body["error"]
    status, listed = server.get("/api/calibrations?status=failed")
    assert status == 200 and isinstance(listed["calibrations"], list)


def test_openapi_documents_the_endpoints(server):
    status, schema = server.get("/api/openapi.json")
    assert status == 200 and schema["openapi"].startswith("3.")
    for path in ("/api/calibrations", "/api/calibrations/{id}", "/api/measurements", "/api/measurements/{id}",
                 "/api/measurements/{id}/result.json", "/api/measurements/{id}/per_frame.csv",
                 "/api/measurements/{id}/annotated.mp4", "/api/calibrations/{id}/cancel"):
        assert path in schema["paths"], path


def test_pages_render_and_assets_are_local(server):
    for path in ("/calibrate", "/measure", "/history"):
        status, html = server.get(path)
        assert status == 200
        text = html.decode()
        assert not re.search(r'(src|href)="(https?:)?//', text), path
    status, html = server.get("/calibrate")
    for field in ("video", "marker_size", "marker_margin", "dictionary", "marker_id"):
        assert f'<label for="{field}"' in html.decode()
    status, js = server.get("/static/chart.umd.js")
    assert status == 200 and js.startswith(b"/*!\n * Chart.js") and b"MIT" in js[:300]


# --------------------------------------------------------------------- the real pipeline (slow)
@pytest.fixture(scope="module")
def slow_server(tmp_path_factory):
    root = tmp_path_factory.mktemp("web-slow")
    srv = Server(str(root / "data"), max_upload_mb=50, workers=2, log_path=str(root / "serve.log")).start()
    yield srv
    srv.stop()


def _read(path: str) -> bytes:
    with open(path, "rb") as f:
        return f.read()


def _calibration_fields(truth: dict) -> dict:
    marker = truth["marker"]
    return {"marker_size": marker["size_m"], "marker_margin": marker["margin_m"],
            "dictionary": marker["dictionary"], "marker_id": marker["marker_id"]}


@pytest.fixture(scope="module")
def calibration(slow_server, web_media):
    status, body = slow_server.post("/api/calibrations", _calibration_fields(web_media["marker_truth"]),
                                    {"video": ("marker.mp4", _read(web_media["marker"]))})
    assert status == 202, body
    job = slow_server.wait("calibration", body["id"])
    assert job["status"] == "done", job
    return job


def _measure(server: Server, web_media, calibration_id: str, **fields) -> str:
    status, body = server.post("/api/measurements", {"calibration_id": calibration_id, **fields},
                               {"video": ("people.mp4", _read(web_media["people"]))})
    assert status == 202, body
    return body["id"]


@pytest.fixture(scope="module")
def measurement_pair(slow_server, web_media, calibration):
    """Two measurements of the same video, submitted together: they run side by side."""
    ids = [_measure(slow_server, web_media, calibration["id"], motion=motion) for motion in ("on", "mog2")]
    jobs = [slow_server.wait("measurement", job_id) for job_id in ids]
    for job in jobs:
        assert job["status"] == "done", job
    return jobs


@pytest.fixture(scope="module")
def measurement(measurement_pair):
    return measurement_pair[0]


@pytest.mark.slow
def test_calibration_job_gives_the_calibration_and_its_plot(slow_server, calibration):
    cal = calibration["calibration"]
    assert calibration["progress"] == 1.0 and calibration["error"] is None
    assert cal["schema"] == "stature.calibration" and cal["observations"] and cal["rules"]
    status, downloaded = slow_server.get(f"/api/calibrations/{calibration['id']}/calibration.json")
    assert status == 200 and downloaded == cal
    status, plot = slow_server.get(f"/api/calibrations/{calibration['id']}/plot")
    assert status == 200
    assert len(plot["observations"]) == len([o for o in cal["observations"] if o.get("cf") is not None])
    assert set(plot["curves"]) == set(cal["rules"])
    status, listing = slow_server.get("/api/calibrations")
    assert calibration["id"] in [c["id"] for c in listing["calibrations"]]


@pytest.mark.slow
def test_measurement_gives_the_same_heights_as_the_cli(slow_server, web_media, measurement, tmp_path):
    result = measurement["result"]
    assert set(result) >= {"video", "frames", "method", "people", "per_frame"}
    assert result["people"], result
    job_id = measurement["id"]
    status, downloaded = slow_server.get(f"/api/measurements/{job_id}/result.json")
    assert status == 200 and downloaded == result
    status, csv_text = slow_server.get(f"/api/measurements/{job_id}/per_frame.csv")
    seen = [r for r in result["per_frame"] if r["reason"] != "not seen"]  # the CSV streams what was found
    assert status == 200 and len(csv_text.decode().strip().splitlines()) == len(seen) + 1
    status, annotated = slow_server.get(f"/api/measurements/{job_id}/annotated.mp4")
    assert status == 200 and sniff_container(annotated[:64]) in ("mp4", "mov")
    status, frames = slow_server.get(f"/api/measurements/{job_id}/frames")
    assert status == 200 and frames["frames"]
    status, jpeg = slow_server.get(frames["frames"][0]["url"])
    assert status == 200 and jpeg[:3] == b"\xff\xd8\xff"

    cal_path, out = tmp_path / "CAL.json", tmp_path / "RESULT.json"
    cal_path.write_text(json.dumps(slow_server.get(f"/api/calibrations/{measurement['calibration_id']}"
                                                   "/calibration.json")[1]))
    cli = subprocess.run([sys.executable, "-m", "stature", "measure", web_media["people"], "-c", str(cal_path),
                          "-o", str(out), "--motion", "mog2", "--quiet"], capture_output=True, text=True)
    assert cli.returncode == 0, cli.stderr
    expected = json.loads(out.read_text())
    assert [p["id"] for p in result["people"]] == [p["id"] for p in expected["people"]]
    for got, want in zip(result["people"], expected["people"]):
        assert got["height_m"] == pytest.approx(want["height_m"], abs=1e-9)
        assert got["interval_m"] == pytest.approx(want["interval_m"], abs=1e-9)
    assert [(r["frame"], r["id"], r["used"]) for r in result["per_frame"]] == \
           [(r["frame"], r["id"], r["used"]) for r in expected["per_frame"]]
    truths = web_media["people_heights"]
    for person in result["people"]:
        assert min(abs(person["height_m"] - t) for t in truths) < 0.10


@pytest.mark.slow
def test_hand_marked_points_on_a_measurement(slow_server, web_media, measurement):
    job_id = measurement["id"]
    status, jpeg = slow_server.get(f"/api/measurements/{job_id}/video-frames/10.jpg")
    assert status == 200 and jpeg[:3] == b"\xff\xd8\xff"
    for frame in ("9223372036854775807", "9" * 400):  # past the end: a seek there landed on frame 0
        status, body = slow_server.get(f"/api/measurements/{job_id}/video-frames/{frame}.jpg")
        assert status == 404, (frame, body)
    status, body = slow_server.get(f"/api/measurements/{job_id}/cancel")
    assert status == 405 and "POST" in body["error"]
    frames = web_media["people_truth"]["frames"]
    pairs = [{"person": "p", "frame": f, "head_x": row["head_top_px"][0], "head_y": row["head_top_px"][1],
              "foot_x": row["sole_px"][0], "foot_y": row["sole_px"][1], "walking": row["walking"]}
             for f in (30, 38, 44) for row in frames[f]["people"]]
    status, body = slow_server.request("POST", f"/api/measurements/{job_id}/points",
                                       json.dumps({"points": pairs}).encode(), {"Content-Type": "application/json"})[:2]
    assert status == 200, body
    person = json.loads(body)["result"]["people"][0]
    assert abs(person["height_m"] - web_media["people_heights"][0]) < 0.05
    status, saved = slow_server.get(f"/api/measurements/{job_id}/points")
    assert status == 200 and len(saved["points"]) == len(pairs)
    status, body = slow_server.request("POST", f"/api/measurements/{job_id}/points", b'{"points": []}',
                                       {"Content-Type": "application/json"})[:2]
    assert status == 400 and json.loads(body)["error"]


@pytest.mark.slow
def test_two_jobs_at_once_do_not_disturb_each_other(measurement_pair):
    a, b = measurement_pair
    assert a["started"] < b["finished"] and b["started"] < a["finished"]  # they ran side by side
    assert a["params"]["motion"] == b["params"]["motion"] == "mog2"  # "on" is mog2, the CLI's default
    assert a["result"]["people"] == b["result"]["people"]
    assert a["result"]["per_frame"] == b["result"]["per_frame"]
    assert a["result"]["people"] and a["id"] != b["id"]


@pytest.mark.slow
def test_cancel_a_running_job(slow_server, web_media, calibration):
    job_id = _measure(slow_server, web_media, calibration["id"])
    status, body = slow_server.post(f"/api/measurements/{job_id}/cancel")
    assert status == 200 and body["status"] == "cancelled"
    job = slow_server.wait("measurement", job_id)
    assert job["status"] == "cancelled" and job["result"] is None
    status, body = slow_server.post(f"/api/measurements/{job_id}/cancel")
    assert status == 409
    assert slow_server.get(f"/api/measurements/{job_id}/result.json")[0] == 409


@pytest.mark.slow
def test_restart_keeps_results_and_fails_jobs_a_crash_interrupted(slow_server, web_media, calibration, measurement):
    running = _measure(slow_server, web_media, calibration["id"])
    for _ in range(200):
        if slow_server.get(f"/api/measurements/{running}")[1]["status"] == "running":
            break
        time.sleep(0.05)
    slow_server.stop(kill=True)  # a crash: no chance to tidy up
    slow_server.start()
    status, job = slow_server.get(f"/api/measurements/{measurement['id']}")
    assert status == 200 and job["status"] == "done" and job["result"] == measurement["result"]
    status, cal = slow_server.get(f"/api/calibrations/{calibration['id']}")
    assert cal["status"] == "done" and cal["calibration"] == calibration["calibration"]
    status, crashed = slow_server.get(f"/api/measurements/{running}")
    assert crashed["status"] == "failed" and crashed["error"] == INTERRUPTED
    status, listing = slow_server.get("/api/measurements")
    assert [m["id"] for m in listing["measurements"]][-1] == measurement["id"]  # newest first
    slow_server.stop()  # a clean stop and start
    slow_server.start()
    assert slow_server.get(f"/api/measurements/{measurement['id']}")[1]["result"] == measurement["result"]
