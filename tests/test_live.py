"""`stature live`: running heights as JSON lines from a file, from an HTTP stream served here on
127.0.0.1 (dropped part-way: reconnects, then gives up), Ctrl-C, and the sources and window it
refuses; the streaming pipeline gives the same rows pushed one frame ahead as one by one."""

import io
import json
import os
import signal
import subprocess
import sys

import pytest

from _live_media import StreamServer, live_scene, to_mpegts
from _measure_media import render
from stature.calibration import Calibration, load_calibration
from stature.camera import Camera
from stature.cli import main
from stature.live import run_live
from stature.pipeline import HeightMeasurer, MeasureOptions
from stature.video import StreamSource, VideoSource, is_stream

os.environ.setdefault("STATURE_CACHE", "/tmp/stc")
SRC = os.path.join(os.path.dirname(__file__), "..", "src")


@pytest.fixture(scope="session")
def live_media(tmp_path_factory):
    folder = tmp_path_factory.mktemp("live")
    path, truth = render(live_scene(), str(folder))
    cal = str(folder / "cal.json")
    Calibration(tuple(truth["image_size"]), camera=Camera.from_dict(truth["camera"])).save(cal)
    return {"video": path, "truth": truth, "calibration": cal, "ts": to_mpegts(path, str(folder / "live.ts"))}


def lines_of(text: str) -> list[dict]:
    return [json.loads(line) for line in text.splitlines() if line.strip()]


def test_what_is_a_stream():
    assert is_stream("0") and is_stream("rtsp://cam.local/live") and is_stream("http://127.0.0.1:8000/x.ts")
    assert not is_stream("walk.mp4") and not is_stream("/data/cam1/2024-05-01.mkv")


@pytest.mark.slow
def test_file_gives_running_heights_then_summary(live_media):
    out = io.StringIO()
    code = run_live(StreamSource(live_media["video"]), load_calibration(live_media["calibration"]), out=out)
    lines = lines_of(out.getvalue())
    assert code == 0
    updates, summary = lines[:-1], lines[-1]
    assert updates and all(u["event"] == "person" and u["id"] == 1 for u in updates)
    assert all(b["frame"] - a["frame"] >= 25 for a, b in zip(updates, updates[1:]))  # at most once a second
    for u in updates:
        assert u["interval_m"][0] <= u["height_m"] <= u["interval_m"][1] and u["frames"] >= 3
    assert summary["event"] == "summary" and summary["end"] == "end of stream" and summary["frames"] == 100
    (person,) = summary["people"]
    assert abs(person["height_m"] - 1.74) < 0.015
    assert person["height_m"] == pytest.approx(updates[-1]["height_m"], abs=0.01)


@pytest.mark.slow
def test_pushed_ahead_equals_one_by_one(live_media):
    """push/flush (the detector one frame ahead) gives exactly the rows of update."""
    cal = load_calibration(live_media["calibration"])
    opts = MeasureOptions(detector_every=2)
    video = VideoSource(live_media["video"])
    runs = []
    for ahead in (False, True):
        m = HeightMeasurer(cal, video.info.size, video.info.fps, opts)
        m.start([])
        frames = list(video.frames())
        done = list(m.push_all(frames)) if ahead else [(i, f, m.update(i, f)) for i, f in frames]
        runs.append([(i, pid, round(r.height_m, 9), r.reason) for i, _, rows in done for pid, r in rows])
    assert runs[0] == runs[1] and len(runs[0]) > 40


@pytest.mark.slow
def test_http_stream_drop_reconnect_then_lost(live_media, capsys):
    cal = load_calibration(live_media["calibration"])
    with StreamServer(live_media["ts"], plan=(0.6, 1.0), rate=100e3) as server:
        source = StreamSource(server.url, retries=2, backoff_s=0.1)
        assert source.info.size == (640, 480)
        out = io.StringIO()
        code = run_live(source, cal, out=out, bootstrap_s=0.6)
    err = capsys.readouterr().err
    assert "stream dropped; reconnecting in 0.1 s (attempt 1 of 2)" in err and "stream reconnected" in err
    assert "stream lost" in err and server.connections == 2
    assert code == 1
    summary = lines_of(out.getvalue())[-1]
    assert summary["event"] == "summary" and summary["end"] == "stream lost" and summary["frames"] > 10
    for person in summary["people"]:  # frames are skipped when the reader falls behind: loose
        assert abs(person["height_m"] - 1.74) < 0.05


def _default_ctrl_c() -> None:
    """In the child: Ctrl-C as a terminal delivers it. A test run started in the background by a
    shell without job control inherits SIGINT ignored, and a Python started so never installs its
    KeyboardInterrupt handler (the run read to the video's end: 'end of stream')."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.slow
def test_ctrl_c_ends_with_a_summary(live_media):
    env = dict(os.environ, PYTHONPATH=os.path.abspath(SRC), OPENBLAS_NUM_THREADS="1")
    proc = subprocess.Popen([sys.executable, "-m", "stature", "live", live_media["video"], "-c",
                             live_media["calibration"]], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env, preexec_fn=_default_ctrl_c)
    try:
        first = json.loads(proc.stdout.readline())  # a running height: the pipeline is mid-video
        assert first["event"] == "person"
        proc.send_signal(signal.SIGINT)
        rest, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    summary = lines_of(rest)[-1]
    assert proc.returncode == 0, err
    assert summary["event"] == "summary" and summary["end"] == "interrupted" and summary["frames"] < 100
    assert [p["id"] for p in summary["people"]] == [1]


def test_refused_sources_and_window(live_media, tmp_path, capsys):
    assert main(["live", str(tmp_path / "missing.mp4"), "-c", live_media["calibration"]]) == 2
    assert "not found" in capsys.readouterr().err
    assert main(["live", "http://127.0.0.1:9/none.ts", "-c", live_media["calibration"]]) == 2
    assert "could not open the stream" in capsys.readouterr().err
    # opencv-python-headless has no GUI (and a test run has no display): a clear refusal
    assert main(["live", live_media["video"], "-c", live_media["calibration"], "--show"]) == 2
    assert "--show needs" in capsys.readouterr().err


def test_wrong_calibration_size(live_media, tmp_path):
    cal = tmp_path / "small.json"
    Calibration((320, 240), camera=Camera.from_pose((320, 240), 300, 2.0, 8.0)).save(str(cal))
    assert main(["live", live_media["video"], "-c", str(cal)]) == 2
