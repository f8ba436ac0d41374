"""The server-rendered pages: Calibrate, Measure, a page per job, History.

The forms post here (plain HTML works without JavaScript: a redirect to the job's page, or the
form again with the message). ``static/app.js`` sends the same forms with upload progress and asks
for JSON (``Accept: application/json``). Programs use the JSON API instead (:mod:`.api`).
"""

from __future__ import annotations

from flask import Blueprint, abort, current_app, jsonify, redirect, render_template, request, url_for

from .charts import calibration_chart, camera_summary, interval_text, measurement_chart, rule_table
from .forms import MOTION_METHODS, FormError
from .service import Service
from .work import ANNOTATED_FILE, CSV_FILE, RESULT_FILE

pages = Blueprint("pages", __name__)

DICTIONARIES = ("DICT_4X4_50", "DICT_4X4_100", "DICT_4X4_250", "DICT_4X4_1000", "DICT_5X5_50", "DICT_5X5_100",
                "DICT_5X5_250", "DICT_5X5_1000", "DICT_6X6_50", "DICT_6X6_250", "DICT_6X6_1000", "DICT_7X7_50",
                "DICT_7X7_1000", "DICT_ARUCO_ORIGINAL", "DICT_APRILTAG_36h11", "DICT_APRILTAG_16h5")


def service() -> Service:
    return current_app.extensions["stature"]


def wants_json() -> bool:
    return request.accept_mimetypes.best_match(["text/html", "application/json"]) == "application/json"


@pages.app_template_filter("interval")
def _interval(person: dict) -> str:
    return interval_text(person)


@pages.app_template_filter("short_time")
def _short_time(iso: str | None) -> str:
    return (iso or "")[:19].replace("T", " ")


@pages.get("/")
def home():
    has_calibration = bool(service().store.list("calibration", "done", limit=1))
    return redirect(url_for("pages.measure" if has_calibration else "pages.calibrate"))


# --------------------------------------------------------------------- calibrate
@pages.get("/calibrate")
def calibrate():
    return _calibrate_form({})


def _calibrate_form(values: dict, error: str | None = None, status: int = 200, form: str = "marker"):
    """The calibration page; ``error`` is shown in ``form`` ("marker": the marker video's, "camera":
    the known camera's), the one that was sent."""
    from ..rules import RULE_NAMES

    html = render_template("calibrate.html", values=values, error=error, error_form=form, dictionaries=DICTIONARIES,
                           rules=RULE_NAMES, max_bytes=service().max_upload_bytes)
    return html, status


@pages.post("/calibrate")
def calibrate_submit():
    try:
        job_id = service().submit_calibration(request.form, request.files)
    except FormError as err:
        if wants_json():
            return jsonify({"error": str(err)}), err.status
        camera = request.files.get("camera")
        form = "camera" if camera is not None and getattr(camera, "filename", None) else "marker"
        return _calibrate_form(request.form.to_dict(), str(err), err.status, form)
    return _started("calibration", job_id)


def _started(kind: str, job_id: str):
    page = url_for(f"pages.{kind}", job_id=job_id)
    if wants_json():
        return jsonify({"id": job_id, "page": page}), 202
    return redirect(page, code=303)


def _job_page(kind: str, job_id: str) -> tuple[Service, dict, dict]:
    """(service, job, the template context every job page has), or 404."""
    svc = service()
    job = svc.store.get(job_id, kind)
    if job is None:
        abort(404)
    return svc, job, {"job": job, "view": svc.view(job, full=False)}


@pages.get("/calibrations/<job_id>")
def calibration(job_id: str):
    _, job, context = _job_page("calibration", job_id)
    if job["status"] == "done":
        cal = job["result"]
        context.update(chart=calibration_chart(cal), rules=rule_table(cal), camera=camera_summary(cal), cal=cal)
    return render_template("calibration.html", **context)


# --------------------------------------------------------------------- measure
@pages.get("/measure")
def measure():
    return _measure_form({"calibration_id": request.args.get("calibration_id", ""), "motion_enabled": "on"})


def _measure_form(values: dict, error: str | None = None, status: int = 200):
    calibrations = service().store.list("calibration", "done")
    html = render_template("measure.html", values=values, error=error, calibrations=calibrations,
                           motion_methods=[m for m in MOTION_METHODS if m != "none"],
                           max_bytes=service().max_upload_bytes)
    return html, status


@pages.post("/measure")
def measure_submit():
    form = request.form.to_dict()
    form["motion"] = (form.get("motion_method") or "mog2") if form.get("motion_enabled") else "none"
    try:
        job_id = service().submit_measurement(form, request.files)
    except FormError as err:
        if wants_json():
            return jsonify({"error": str(err)}), err.status
        return _measure_form(request.form.to_dict(), str(err), err.status)
    return _started("measurement", job_id)


@pages.get("/measurements/<job_id>")
def measurement(job_id: str):
    svc, job, context = _job_page("measurement", job_id)
    context["calibration"] = svc.store.get(job["calibration_id"] or "", "calibration")
    if job["status"] == "done":
        result = job["result"]
        context.update(
            result=result, chart=measurement_chart(result), frames=svc.key_frames(job["id"]),
            points=svc.saved_points(job),
            can_mark=bool(context["calibration"] and (context["calibration"]["result"] or {}).get("camera")),
            downloads=[(name, label) for name, label in ((RESULT_FILE, "RESULT.json"), (CSV_FILE, "per-frame CSV"),
                                                         (ANNOTATED_FILE, "annotated video"))
                       if svc.file(job["id"], name)])
    return render_template("measurement.html", **context)


# --------------------------------------------------------------------- cancel, history
@pages.post("/<plural>/<job_id>/cancel")
def cancel(plural: str, job_id: str):
    kind = {"calibrations": "calibration", "measurements": "measurement"}.get(plural)
    svc = service()
    job = svc.store.get(job_id, kind) if kind else None
    if job is None:
        abort(404)
    svc.runner.cancel(job["id"])
    return redirect(url_for(f"pages.{kind}", job_id=job["id"]), code=303)


@pages.get("/history")
def history():
    store = service().store
    return render_template("history.html", calibrations=store.list("calibration"),
                           measurements=store.list("measurement"))
