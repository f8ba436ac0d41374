"""Media for the live tests: a people scene, its video as an MPEG-TS file, and a local
HTTP server (127.0.0.1 only) that streams it and can drop connections part-way."""

from __future__ import annotations

import http.server
import threading
import time

import av
import cv2

from stature import synth
from stature.camera import Camera


def live_scene() -> synth.Scene:
    """One walker crossing at 5.5 m from the first second on (640x480, 4 s)."""
    cam = Camera.from_pose((640, 480), 600, 2.0, 8.0)
    return synth.Scene("live-test", cam, people=(synth.crossing(cam, 1.74, 5.5, start_frame=25, speed_mps=1.6),),
                       people_frames=100, look=synth.Look(ground="pavers", seed=31), seed=31)


def to_mpegts(video_path: str, ts_path: str, fps: int = 25) -> str:
    """Re-encode a video as MPEG-TS (H.264, a key frame every 10 frames: a reader that joins or
    rejoins the stream finds a picture soon)."""
    cap = cv2.VideoCapture(video_path)
    with av.open(ts_path, "w", format="mpegts") as container:
        stream = container.add_stream("libx264", rate=fps, options={"g": "10", "crf": "18"})
        stream.pix_fmt = "yuv420p"
        first = True
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            if first:
                stream.height, stream.width = frame.shape[:2]
                first = False
            for packet in stream.encode(av.VideoFrame.from_ndarray(frame, format="bgr24")):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    cap.release()
    return ts_path


class StreamServer:
    """Serves one file at ``url`` on 127.0.0.1, ``rate`` bytes per second. ``plan``: for each
    connection in turn, the fraction of the file to send before dropping it (1.0: all); once the
    plan is used up, connections are refused with 503."""

    def __init__(self, path: str, plan=(1.0,), rate: float = 2e6):
        with open(path, "rb") as f:
            self.data = f.read()
        self.plan = list(plan)
        self.rate = float(rate)
        self.connections = 0
        server = self

        class Handler(http.server.BaseHTTPRequestHandler):
            def do_GET(self):  # noqa: N802 (http.server's name)
                if not server.plan:
                    self.send_error(503)
                    return
                part = server.plan.pop(0)
                server.connections += 1
                self.send_response(200)
                self.send_header("Content-Type", "video/mp2t")
                self.end_headers()
                end = int(part * len(server.data))
                chunk = 16 * 1024
                try:
                    for start in range(0, end, chunk):
                        self.wfile.write(server.data[start:min(end, start + chunk)])
                        time.sleep(chunk / server.rate)
                except (BrokenPipeError, ConnectionResetError):
                    pass
                self.close_connection = True

            def log_message(self, *args):
                pass

        self.httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.httpd.daemon_threads = True
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}/stream.ts"
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)

    def __enter__(self) -> "StreamServer":
        self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()
