"""What one worker process runs: ``python -m stature.web.work JOB_DIR``.

``JOB_DIR/job.json`` says what to do (``{"kind", "params", "input", "calibration"}``); the process
calls the same library functions as the CLI and writes its outputs into ``JOB_DIR``:

- calibration: ``calibration.json`` (CAL.json);
- measurement: ``result.json`` (RESULT.json, exactly what ``stature measure`` writes),
  ``per_frame.csv``, ``annotated.mp4`` and ``frames/<n>.jpg`` (key frames with boxes, ids, heights).

It talks to the server on stdout, one JSON object a line: ``{"progress": p}`` while working, then
``{"done": true}`` or ``{"error": "one plain line"}``. Tracebacks of bugs go to stderr.
"""

from __future__ import annotations

import json
import os
import sys
import traceback

from ..errors import UserError

CALIBRATION_FILE = "calibration.json"
RESULT_FILE = "result.json"
CSV_FILE = "per_frame.csv"
ANNOTATED_FILE = "annotated.mp4"
FRAMES_DIR = "frames"
MAX_KEY_FRAMES = 6
_MEASURE_SHARE = 0.9  # of the progress bar; the key frames take the rest


class Reporter:
    """Progress on stdout, at most one line per percent."""

    def __init__(self, out=None, start: float = 0.0, share: float = 1.0):
        self.out = out or sys.stdout
        self.start, self.share = start, share
        self._last = -1.0

    def __call__(self, fraction: float) -> None:
        p = self.start + self.share * max(0.0, min(1.0, float(fraction)))
        if p - self._last >= 0.01 or (p >= 1.0 > self._last):
            self._last = p
            self.send(progress=round(p, 4))

    def send(self, **message) -> None:
        self.out.write(json.dumps(message) + "\n")
        self.out.flush()


def run_calibration(job_dir: str, job: dict, report: Reporter) -> None:
    from ..calibration import MarkerSpec, calibrate_video, camera_calibration, read_json_file

    p = job["params"]
    if p.get("camera_file"):  # a known camera (checked on upload): the calibration holds it alone
        camera_calibration(read_json_file(job["input"], "camera"), "CAMERA.json").save(
            os.path.join(job_dir, CALIBRATION_FILE))
        report(1.0)
        return
    marker = MarkerSpec(size_m=p["marker_size"], margin_m=p["marker_margin"], dictionary=p["dictionary"],
                        marker_id=p["marker_id"], on_floor=bool(p.get("on_floor")))
    calibration = calibrate_video(job["input"], marker, rule=p.get("rule"), quiet=True, progress=report)
    calibration.save(os.path.join(job_dir, CALIBRATION_FILE))


def run_measurement(job_dir: str, job: dict, report: Reporter) -> None:
    from ..calibration import load_calibration
    from ..files import write_json_atomic
    from ..pipeline import MeasureOptions, measure_video

    p = job["params"]
    calibration = load_calibration(job["calibration"])
    options = {"motion": p["motion"], "method": p.get("method")}
    if p.get("rule"):
        options["rule"] = p["rule"]
    result = measure_video(job["input"], calibration, options=MeasureOptions(**options), fps=p.get("fps"),
                           csv_path=os.path.join(job_dir, CSV_FILE),
                           annotated_path=os.path.join(job_dir, ANNOTATED_FILE),
                           quiet=True, progress=Reporter(report.out, 0.0, _MEASURE_SHARE))
    write_json_atomic(os.path.join(job_dir, RESULT_FILE), result)
    write_key_frames(job["input"], result, os.path.join(job_dir, FRAMES_DIR),
                     Reporter(report.out, _MEASURE_SHARE, 1.0 - _MEASURE_SHARE))


# --------------------------------------------------------------------- key frames
def key_frames(per_frame: list[dict], limit: int = MAX_KEY_FRAMES) -> list[int]:
    """Frames to show: for each person the frame, among those where they were measured, that shows
    the most people, nearest their middle frame; then the fullest frames until ``limit``."""
    by_frame: dict[int, list[dict]] = {}
    for row in per_frame:
        if row.get("height_m") is not None:
            by_frame.setdefault(int(row["frame"]), []).append(row)
    by_person: dict = {}
    for frame, rows in by_frame.items():
        for row in rows:
            by_person.setdefault(row["id"], []).append(frame)
    chosen: list[int] = []
    for frames in by_person.values():
        frames.sort()
        middle = frames[len(frames) // 2]
        best = max(frames, key=lambda f: (len(by_frame[f]), -abs(f - middle)))
        if best not in chosen:
            chosen.append(best)
    for frame in sorted(by_frame, key=lambda f: (-len(by_frame[f]), f)):
        if len(chosen) >= limit:
            break
        if frame not in chosen and all(abs(frame - c) > 5 for c in chosen):
            chosen.append(frame)
    return sorted(chosen[:limit])


def draw_people(frame, rows: list[dict]):
    """Draw each row's box, id and height on a copy of the BGR frame."""
    import cv2

    out = frame.copy()
    scale = max(1.0, out.shape[0] / 540.0)
    for row in rows:
        x1, y1, x2, y2 = (int(round(v)) for v in row["box"])
        color = _color(row["id"])
        cv2.rectangle(out, (x1, y1), (x2, y2), color, max(1, int(2 * scale)))
        height = row.get("height_m")
        label = f"#{row['id']} {height:.2f} m" if height is not None else f"#{row['id']}"
        (tw, th), base = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, 0.5 * scale, max(1, int(scale)))
        ty = max(th + base, y1)
        cv2.rectangle(out, (x1, ty - th - base), (x1 + tw + 4, ty), color, -1)
        cv2.putText(out, label, (x1 + 2, ty - base), cv2.FONT_HERSHEY_SIMPLEX, 0.5 * scale, (255, 255, 255),
                    max(1, int(scale)), cv2.LINE_AA)
    return out


def _color(person_id) -> tuple[int, int, int]:
    palette = [(180, 119, 31), (14, 127, 255), (44, 160, 44), (40, 39, 214), (189, 103, 148), (75, 86, 140)]
    try:
        return palette[int(person_id) % len(palette)]
    except (TypeError, ValueError):
        return palette[0]


def write_key_frames(video_path: str, result: dict, folder: str, report=None) -> list[int]:
    import cv2

    from ..video import VideoSource

    wanted = key_frames(result.get("per_frame") or [])
    os.makedirs(folder, exist_ok=True)
    if not wanted:
        return []
    rows: dict[int, list[dict]] = {}
    for row in result["per_frame"]:
        rows.setdefault(int(row["frame"]), []).append(row)
    last = wanted[-1]
    for index, frame in VideoSource(video_path).frames(quiet=True):
        if index in wanted:
            path = os.path.join(folder, f"{index}.jpg")
            cv2.imwrite(path + ".tmp.jpg", draw_people(frame, rows[index]), [cv2.IMWRITE_JPEG_QUALITY, 85])
            os.replace(path + ".tmp.jpg", path)
        if report is not None:
            report(min(1.0, (index + 1) / (last + 1)))
        if index >= last:
            break
    return wanted


def listed_key_frames(folder: str) -> list[int]:
    try:
        names = os.listdir(folder)
    except FileNotFoundError:
        return []
    return sorted(int(n[:-4]) for n in names if n.endswith(".jpg") and n[:-4].isdigit())


# --------------------------------------------------------------------- the process
RUNNERS = {"calibration": run_calibration, "measurement": run_measurement}


def main(argv: list[str]) -> int:
    import cv2

    job_dir = argv[0]
    cv2.setNumThreads(int(os.environ.get("STATURE_THREADS") or -1))  # the server shares the cores
    report = Reporter()
    with open(os.path.join(job_dir, "job.json"), encoding="utf-8") as f:
        job = json.load(f)
    try:
        RUNNERS[job["kind"]](job_dir, job, report)
    except UserError as err:
        report.send(error=_public(str(err), job))
        return 2
    except BrokenPipeError:  # the server went away
        return 3
    except Exception as err:  # a bug: keep the traceback in the server's log
        traceback.print_exc()
        report.send(error=_public(f"internal error ({type(err).__name__}): {err}", job))
        return 1
    report.send(done=True)
    return 0


def _public(message: str, job: dict) -> str:
    """A message for the user, without the server's file paths."""
    message = message.replace(job["input"], "the uploaded video")
    if job.get("calibration"):
        message = message.replace(job["calibration"], "the calibration")
    return " ".join(message.split())


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
