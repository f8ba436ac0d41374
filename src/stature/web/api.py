"""The JSON API under ``/api`` (documented by :mod:`.openapi`, served at ``/api/openapi.json``).
Every error answers ``{"error": "one plain line"}`` with a 4xx status."""

from __future__ import annotations

from flask import Blueprint, abort, current_app, jsonify, request, send_file

from .. import __version__
from ..errors import UserError
from .charts import calibration_chart
from .forms import FormError
from .openapi import openapi_schema
from .service import DOWNLOADS, Service
from .store import KINDS, STATUSES

api = Blueprint("api", __name__, url_prefix="/api")


def service() -> Service:
    return current_app.extensions["stature"]


def error(status: int, message: str):
    response = jsonify({"error": message})
    response.status_code = status
    return response


@api.errorhandler(FormError)
def _form_error(err: FormError):
    return error(err.status, str(err))


def _job_or_404(kind: str, job_id: str) -> dict:
    job = service().store.get(job_id, kind)
    if job is None:
        abort(error(404, f"no {kind} with id {job_id[:40]!r}"))
    return job


def _kind(plural: str) -> str:
    kind = plural[:-1]
    if kind not in KINDS:
        abort(error(404, f"no such collection: {plural[:40]!r}"))
    return kind


@api.get("/openapi.json")
def openapi():
    return jsonify(openapi_schema(service().max_upload_bytes))


@api.get("/health")
def health():
    svc = service()
    return jsonify({"ok": True, "version": __version__, "running": svc.runner.running(),
                    "workers": svc.runner.workers, "max_upload_bytes": svc.max_upload_bytes})


@api.post("/calibrations")
def create_calibration():
    job_id = service().submit_calibration(request.form, request.files)
    return _created("calibration", job_id)


@api.post("/measurements")
def create_measurement():
    job_id = service().submit_measurement(request.form, request.files)
    return _created("measurement", job_id)


def _created(kind: str, job_id: str):
    response = jsonify({"id": job_id, "status": "queued", "url": f"/api/{kind}s/{job_id}"})
    response.status_code = 202
    response.headers["Location"] = f"/api/{kind}s/{job_id}"
    return response


@api.get("/<plural>")
def list_jobs(plural: str):
    kind = _kind(plural)
    status = request.args.get("status") or None
    if status is not None and status not in STATUSES:
        return error(400, f"status must be one of {', '.join(STATUSES)}; got {status[:40]!r}")
    try:
        limit = max(1, min(1000, int(request.args.get("limit", 200))))
    except ValueError:
        return error(400, "limit must be a whole number")
    svc = service()
    return jsonify({plural: [svc.view(job, full=False) for job in svc.store.list(kind, status, limit)]})


@api.get("/<plural>/<job_id>")
def get_job(plural: str, job_id: str):
    kind = _kind(plural)
    return jsonify(service().view(_job_or_404(kind, job_id)))


@api.post("/<plural>/<job_id>/cancel")
def cancel_job(plural: str, job_id: str):
    kind = _kind(plural)
    svc = service()
    job = _job_or_404(kind, job_id)
    if not svc.runner.cancel(job["id"]):
        return error(409, f"{kind} {job_id} has already finished ({job['status']})")
    return jsonify({"id": job["id"], "status": "cancelled"})


@api.get("/calibrations/<job_id>/plot")
def calibration_plot(job_id: str):
    job = _job_or_404("calibration", job_id)
    if job["status"] != "done":
        return error(409, f"calibration {job_id} is {job['status']}, not done")
    return jsonify(calibration_chart(job["result"]))


@api.get("/measurements/<job_id>/frames")
def key_frames(job_id: str):
    job = _job_or_404("measurement", job_id)
    frames = service().key_frames(job["id"])
    return jsonify({"frames": [{"frame": n, "url": f"/api/measurements/{job['id']}/frames/{n}.jpg"} for n in frames]})


@api.get("/measurements/<job_id>/frames/<int:frame>.jpg")
def key_frame(job_id: str, frame: int):
    job = _job_or_404("measurement", job_id)
    path = service().file(job["id"], f"frames/{frame}.jpg")
    if path is None:
        return error(404, f"measurement {job_id} has no key frame {frame}")
    return send_file(path, mimetype="image/jpeg", max_age=3600)


@api.get("/measurements/<job_id>/video-frames/<int:frame>.jpg")
def video_frame(job_id: str, frame: int):
    job = _job_or_404("measurement", job_id)
    data = service().video_frame_jpeg(job, frame)
    if data is None:
        return error(404, f"the video of measurement {job_id} has no frame {frame}")
    response = current_app.response_class(data, mimetype="image/jpeg")
    response.cache_control.max_age = 3600
    return response


@api.get("/measurements/<job_id>/points")
def get_points(job_id: str):
    return jsonify(service().saved_points(_job_or_404("measurement", job_id)))


@api.post("/measurements/<job_id>/points")
def post_points(job_id: str):
    job = _job_or_404("measurement", job_id)
    body = request.get_json(silent=True)
    if body is None:
        return error(400, 'send JSON {"points": [...]} with Content-Type: application/json')
    try:
        return jsonify(service().measure_points(job, body))
    except UserError as err:
        return error(getattr(err, "status", 400), str(err))


@api.get("/<plural>/<job_id>/<name>")
def download(plural: str, job_id: str, name: str):
    kind = _kind(plural)
    job = _job_or_404(kind, job_id)
    if name == "cancel":
        return error(405, f"cancel a {kind} with POST /api/{plural}/{job_id}/cancel")
    if name not in DOWNLOADS[kind]:
        return error(404, f"no download {name[:40]!r} (there are: {', '.join(DOWNLOADS[kind])})")
    path = service().file(job["id"], name) if job["status"] == "done" else None
    if path is None:
        return error(404 if job["status"] == "done" else 409, f"{kind} {job_id} has no {name} ({job['status']})")
    mimetype, filename = DOWNLOADS[kind][name]
    return send_file(path, mimetype=mimetype, as_attachment=True, download_name=filename.format(id=job["id"]))
