"""The app's state and the two actions the API and the pages share: start a calibration, start a
measurement. Both check everything first (form values, then the upload's content) and leave
nothing behind when they refuse."""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass

from . import forms
from .jobs import JobRunner
from .store import Store, new_job_id
from .work import ANNOTATED_FILE, CALIBRATION_FILE, CSV_FILE, FRAMES_DIR, RESULT_FILE, listed_key_frames

POINTS_FILE = "points.json"
POINT_KEYS = ("person", "frame", "head_x", "head_y", "foot_x", "foot_y", "walking")
MAX_POINTS = 5000
MAX_FRAME = 10 ** 8  # frame numbers from here on are no video's (a seek to one may wrap to frame 0)


@dataclass
class Service:
    store: Store
    runner: JobRunner
    max_upload_bytes: int

    # ----------------------------------------------------------------- starting jobs
    def submit_calibration(self, form, files) -> str:
        camera = files.get("camera")
        if camera is not None and getattr(camera, "filename", None):  # a known camera, no marker video
            return self._submit("calibration", {"camera_file": True}, camera, save=forms.save_camera_file)
        params = forms.calibration_params(form)
        return self._submit("calibration", params, files.get("video"))

    def submit_measurement(self, form, files) -> str:
        calibration_id = str(form.get("calibration_id", "") or "").strip()
        if not calibration_id:
            raise forms.FormError("calibration_id is required: calibrate first, then pick that calibration")
        calibration = self.store.get(calibration_id, "calibration")
        if calibration is None:
            raise forms.FormError(f"no calibration with id {calibration_id[:40]!r}")
        if calibration["status"] != "done":
            raise forms.FormError(f"calibration {calibration_id} is {calibration['status']}, not done: "
                                  "wait for it to finish or pick another")
        params = forms.measurement_params(form, calibration["result"])
        return self._submit("measurement", params, files.get("video"), calibration_id=calibration_id)

    def _submit(self, kind: str, params: dict, upload, calibration_id: str | None = None, save=None) -> str:
        job_id = new_job_id()
        folder = self.store.job_dir(job_id)
        try:
            if save is None:
                _, shown = forms.save_video(upload, folder, max_bytes=self.max_upload_bytes)
            else:
                _, shown = save(upload, folder)
            self.store.add(job_id, kind, params, upload_name=shown, calibration_id=calibration_id)
        except BaseException:
            shutil.rmtree(folder, ignore_errors=True)
            raise
        self.runner.wake()
        return job_id

    # ----------------------------------------------------------------- hand-marked points (issue 6)
    def measure_points(self, job: dict, body) -> dict:
        """Heights from head/foot pairs clicked on a measurement's frames, by
        :func:`stature.points.measure_points` with the measurement's calibration; the pairs and
        the result are kept in the job folder (``points.json``)."""
        from ..calibration import Calibration
        from ..files import write_json_atomic
        from ..points import measure_points

        points = body.get("points") if isinstance(body, dict) else None
        if not isinstance(points, list) or not all(isinstance(p, dict) for p in points):
            raise forms.FormError('send JSON {"points": [{"person", "frame", "head_x", "head_y", "foot_x", "foot_y"}]}')
        if not points:
            raise forms.FormError("no head/foot pairs: click a head, then the ground under it")
        if len(points) > MAX_POINTS:
            raise forms.FormError(f"at most {MAX_POINTS} pairs at once, got {len(points)}")
        rows = [{k: p[k] for k in POINT_KEYS if k in p} for p in points]
        calibration = self.store.get(job["calibration_id"] or "", "calibration")
        if calibration is None or calibration["status"] != "done":
            raise forms.FormError("this measurement's calibration is gone or not done")
        result = measure_points(rows, Calibration.from_dict(calibration["result"]))
        saved = {"points": rows, "result": result}
        write_json_atomic(self.store.job_file(job["id"], POINTS_FILE), saved)
        return saved

    def saved_points(self, job: dict) -> dict:
        import json

        path = self.file(job["id"], POINTS_FILE)
        if path is None:
            return {"points": [], "result": None}
        with open(path, encoding="utf-8") as f:
            return json.load(f)

    def video_frame_jpeg(self, job: dict, frame: int) -> bytes | None:
        """One frame of the job's uploaded video as JPEG (for marking points), or None."""
        import cv2

        from .jobs import input_path

        cap = cv2.VideoCapture(input_path(self.store.job_dir(job["id"])))
        try:
            count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
            if frame < 0 or (count > 0 and frame >= count) or frame >= MAX_FRAME:
                return None  # (a seek past the end may land on frame 0 instead of failing)
            if frame:
                cap.set(cv2.CAP_PROP_POS_FRAMES, frame)
            ok, image = cap.read()
        finally:
            cap.release()
        if not ok or image is None:
            return None
        ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 90])
        return data.tobytes() if ok else None

    # ----------------------------------------------------------------- reading jobs
    def file(self, job_id: str, name: str) -> str | None:
        """Path of a finished job's output file, or None."""
        path = self.store.job_file(job_id, name)
        return path if os.path.isfile(path) else None

    def key_frames(self, job_id: str) -> list[int]:
        return listed_key_frames(self.store.job_file(job_id, FRAMES_DIR))

    def view(self, job: dict, full: bool = True) -> dict:
        """A job as the API shows it (``full``: with the calibration or result)."""
        kind = job["kind"]
        base = f"/api/{kind}s/{job['id']}"
        out = {
            "id": job["id"],
            "kind": kind,
            "status": job["status"],
            "progress": job["progress"],
            "error": job["error"],
            "params": job["params"],
            "upload_name": job["upload_name"],
            "created": job["created"],
            "started": job["started"],
            "finished": job["finished"],
        }
        links = {"self": base, "cancel": f"{base}/cancel", "page": f"/{kind}s/{job['id']}"}
        if kind == "calibration":
            if full:
                out["calibration"] = job["result"]
            if job["status"] == "done":
                links["calibration.json"] = f"{base}/calibration.json"
                links["plot"] = f"{base}/plot"
        else:
            out["calibration_id"] = job["calibration_id"]
            if full:
                out["result"] = job["result"]
            if job["status"] == "done":
                for name in (RESULT_FILE, CSV_FILE, ANNOTATED_FILE):
                    if self.file(job["id"], name):
                        links[name] = f"{base}/{name}"
                links["frames"] = f"{base}/frames"
        if not full:
            out["summary"] = job["summary"]
        out["links"] = links
        return out


DOWNLOADS = {
    "calibration": {CALIBRATION_FILE: ("application/json", "CAL-{id}.json")},
    "measurement": {
        RESULT_FILE: ("application/json", "RESULT-{id}.json"),
        CSV_FILE: ("text/csv", "per-frame-{id}.csv"),
        ANNOTATED_FILE: ("video/mp4", "annotated-{id}.mp4"),
    },
}
