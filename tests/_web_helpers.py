"""Helpers for the web tests: a real `stature serve` subprocess on a free loopback port with its own
data folder, and a tiny stdlib HTTP client (JSON and multipart uploads)."""

from __future__ import annotations

import json
import os
import re
import selectors
import signal
import subprocess
import sys
import time
import urllib.error
import urllib.request
import uuid

import pytest

class _NoRedirect(urllib.request.HTTPRedirectHandler):
    def redirect_request(self, *args, **kwargs):
        return None  # the tests look at redirects themselves


_OPENER = urllib.request.build_opener(urllib.request.ProxyHandler({}), _NoRedirect())


class Server:
    """``stature serve --port 0`` as a subprocess; ``url`` is what it printed it listens on."""

    def __init__(self, data_dir: str, *, max_upload_mb: float = 20, workers: int = 2, log_path: str | None = None):
        self.data_dir = str(data_dir)
        self.max_upload_mb = max_upload_mb
        self.workers = workers
        self.log_path = log_path or os.path.join(os.path.dirname(self.data_dir), "serve.log")
        self.proc: subprocess.Popen | None = None
        self.url = ""

    def start(self, timeout: float = 60.0) -> "Server":
        os.makedirs(os.path.dirname(self.log_path), exist_ok=True)
        log = open(self.log_path, "ab")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "stature", "serve", "--port", "0", "--data", self.data_dir,
             "--max-upload-mb", str(self.max_upload_mb), "--workers", str(self.workers)],
            stdout=subprocess.PIPE, stderr=log, stdin=subprocess.DEVNULL, text=True)
        log.close()
        line = _read_line(self.proc, timeout)
        match = re.search(r"http://127\.0\.0\.1:(\d+)/", line)
        if not match:
            self.stop(kill=True)
            raise RuntimeError(f"stature serve did not say where it listens: {line!r}; log: {self.log()}")
        self.url = f"http://127.0.0.1:{match.group(1)}"
        status, _ = self.get("/api/health")
        assert status == 200
        return self

    def stop(self, kill: bool = False, timeout: float = 30.0) -> int | None:
        if self.proc is None:
            return None
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL if kill else signal.SIGTERM)
        try:
            code = self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            code = self.proc.wait()
        if self.proc.stdout:
            self.proc.stdout.close()
        self.proc = None
        return code

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def log(self) -> str:
        try:
            with open(self.log_path, encoding="utf-8", errors="replace") as f:
                return f.read()[-4000:]
        except OSError:
            return ""

    # ----------------------------------------------------------------- HTTP
    def request(self, method: str, path: str, body: bytes | None = None, headers: dict | None = None,
                timeout: float = 120.0) -> tuple[int, bytes, dict]:
        req = urllib.request.Request(self.url + path, data=body, method=method, headers=headers or {})
        try:
            with _OPENER.open(req, timeout=timeout) as response:
                return response.status, response.read(), dict(response.headers)
        except urllib.error.HTTPError as err:
            return err.code, err.read(), dict(err.headers)

    def get(self, path: str):
        status, body, headers = self.request("GET", path)
        return status, _decode(body, headers)

    def post(self, path: str, fields: dict | None = None, files: dict | None = None, headers: dict | None = None):
        body, content_type = multipart(fields or {}, files or {})
        status, data, response_headers = self.request("POST", path, body, {"Content-Type": content_type,
                                                                           **(headers or {})})
        return status, _decode(data, response_headers)

    def wait(self, kind: str, job_id: str, timeout: float = 300.0) -> dict:
        """Poll a job until it is no longer queued or running."""
        end = time.monotonic() + timeout
        while True:
            status, job = self.get(f"/api/{kind}s/{job_id}")
            assert status == 200, job
            if job["status"] not in ("queued", "running"):
                return job
            if time.monotonic() > end:
                raise TimeoutError(f"{kind} {job_id} still {job['status']} after {timeout} s; log: {self.log()}")
            time.sleep(0.3)


def _read_line(proc: subprocess.Popen, timeout: float) -> str:
    selector = selectors.DefaultSelector()
    selector.register(proc.stdout, selectors.EVENT_READ)
    try:
        if not selector.select(timeout):
            return ""
        return proc.stdout.readline()
    finally:
        selector.close()


def _decode(body: bytes, headers: dict):
    content_type = {k.lower(): v for k, v in headers.items()}.get("content-type", "")
    if content_type.startswith("application/json"):
        return json.loads(body)
    return body


def multipart(fields: dict, files: dict) -> tuple[bytes, str]:
    """``files``: name -> (filename, bytes). Returns (body, content type)."""
    boundary = uuid.uuid4().hex
    parts = []
    for name, value in fields.items():
        parts.append(f'--{boundary}\r\nContent-Disposition: form-data; name="{name}"\r\n\r\n{value}\r\n'.encode())
    for name, (filename, data) in files.items():
        parts.append(f'--{boundary}\r\nContent-Disposition: form-data; name="{name}"; filename="{filename}"\r\n'
                     f"Content-Type: application/octet-stream\r\n\r\n".encode() + data + b"\r\n")
    parts.append(f"--{boundary}--\r\n".encode())
    return b"".join(parts), f"multipart/form-data; boundary={boundary}"


def files_under(folder: str) -> set[str]:
    out = set()
    for root, _, names in os.walk(folder):
        for name in names:
            out.add(os.path.relpath(os.path.join(root, name), folder))
    return out


# --------------------------------------------------------------------- rendered media

@pytest.fixture(scope="session")
def web_media(tmp_path_factory) -> dict:
    """A short rendered scene (640x360, 15 fps): a marker sweep and a person who walks in and
    stops. ``{"marker", "people"}``: video paths; ``marker_truth``: the sweep's truth (marker size,
    margin, dictionary, id); ``people_truth``: per-frame truth of the people video (head-top and
    sole pixels...); ``people_heights``: the true standing heights."""
    if "scene" not in _MEDIA:  # both web test modules import this fixture: render once
        _MEDIA["scene"] = _render_web_scene(str(tmp_path_factory.mktemp("web-media")))
    return _MEDIA["scene"]


_MEDIA: dict = {}


def _render_web_scene(folder: str) -> dict:
    from stature import synth
    from stature.camera import Camera

    camera = Camera.from_pose((640, 360), 520.0, 2.2, 10.0)
    walker = synth.PersonSpec(1.78, ((5.0, -3.6), (5.0, 0.0)), speed_mps=1.4, stay_at_end=True)
    scene = synth.Scene("web", camera, fps=15.0, marker=synth.MarkerSweep(n_frames=60), people=(walker,),
                        people_frames=45, seed=4)
    out = synth.render_scene(scene, folder)
    truth = out["truth_data"]
    return {"marker": out["calibration"], "people": out["people"], "marker_truth": truth["calibration"],
            "people_truth": truth["people"],
            "people_heights": [p["standing_height_m"] for p in truth["people"]["people"]]}
