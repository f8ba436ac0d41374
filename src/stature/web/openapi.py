"""The OpenAPI 3.1 description of the JSON API, served at ``/api/openapi.json``."""

from __future__ import annotations

from .. import __version__
from .forms import MOTION_METHODS


def _ref(name: str) -> dict:
    return {"$ref": f"#/components/schemas/{name}"}


def _json(schema: dict, description: str) -> dict:
    return {"description": description, "content": {"application/json": {"schema": schema}}}


def _file(mimetype: str, description: str) -> dict:
    return {"description": description, "content": {mimetype: {"schema": {"type": "string", "format": "binary"}}}}


_ERROR = _json(_ref("Error"), "a problem, in one plain line")
_ID = {"name": "id", "in": "path", "required": True, "schema": {"type": "string", "pattern": "^[0-9a-f]{16}$"}}


def _job_paths(kind: str, plural: str, form: str, result_key: str, downloads: dict) -> dict:
    paths = {
        f"/api/{plural}": {
            "post": {
                "summary": f"Upload a video and start a {kind} job",
                "requestBody": {"required": True, "content": {"multipart/form-data": {"schema": _ref(form)}}},
                "responses": {"202": _json(_ref("Created"), "queued; poll the URL"), "400": _ERROR,
                              "413": _ERROR, "415": _ERROR},
            },
            "get": {
                "summary": f"All {plural}, newest first (summaries, not full results)",
                "parameters": [
                    {"name": "status", "in": "query", "schema": _ref("Status")},
                    {"name": "limit", "in": "query", "schema": {"type": "integer", "default": 200, "maximum": 1000}},
                ],
                "responses": {"200": _json({"type": "object", "properties": {plural: {
                    "type": "array", "items": _ref("JobSummary")}}}, f"the {plural}")},
            },
        },
        f"/api/{plural}/{{id}}": {"get": {
            "summary": f"Status, progress and (when done) the {result_key}",
            "parameters": [_ID],
            "responses": {"200": _json({"allOf": [_ref("Job"), {"type": "object", "properties": {
                result_key: {"type": ["object", "null"]}}}]}, f"the {kind}"), "404": _ERROR},
        }},
        f"/api/{plural}/{{id}}/cancel": {"post": {
            "summary": f"Cancel a queued or running {kind}",
            "parameters": [_ID],
            "responses": {"200": _json({"type": "object"}, "cancelled"), "404": _ERROR, "409": _ERROR},
        }},
    }
    for name, (mimetype, what) in downloads.items():
        paths[f"/api/{plural}/{{id}}/{name}"] = {"get": {
            "summary": f"Download {what}", "parameters": [_ID],
            "responses": {"200": _file(mimetype, what), "404": _ERROR, "409": _ERROR},
        }}
    return paths


def openapi_schema(max_upload_bytes: int) -> dict:
    paths = {}
    paths.update(_job_paths("calibration", "calibrations", "CalibrationForm", "calibration",
                            {"calibration.json": ("application/json", "CAL.json, as `stature calibrate` writes it")}))
    paths.update(_job_paths("measurement", "measurements", "MeasurementForm", "result", {
        "result.json": ("application/json", "RESULT.json, as `stature measure` writes it"),
        "per_frame.csv": ("text/csv", "one row per person per frame (the CLI's --csv)"),
        "annotated.mp4": ("video/mp4", "the video with boxes, ids and heights (the CLI's --annotated)"),
    }))
    paths["/api/calibrations/{id}/plot"] = {"get": {
        "summary": "Cf (mm/px) against ground distance (px): observations, each rule's curve, residuals",
        "parameters": [_ID], "responses": {"200": _json({"type": "object"}, "chart points"), "409": _ERROR}}}
    paths["/api/measurements/{id}/frames"] = {"get": {
        "summary": "Annotated key frames (box, id, height) of a finished measurement",
        "parameters": [_ID], "responses": {"200": _json({"type": "object"}, "frame numbers and image URLs")}}}
    paths["/api/measurements/{id}/frames/{frame}.jpg"] = {"get": {
        "summary": "One annotated key frame",
        "parameters": [_ID, {"name": "frame", "in": "path", "required": True, "schema": {"type": "integer"}}],
        "responses": {"200": _file("image/jpeg", "JPEG"), "404": _ERROR}}}
    paths["/api/measurements/{id}/video-frames/{frame}.jpg"] = {"get": {
        "summary": "One frame of the uploaded video, unannotated (to mark head and foot on)",
        "parameters": [_ID, {"name": "frame", "in": "path", "required": True, "schema": {"type": "integer"}}],
        "responses": {"200": _file("image/jpeg", "JPEG"), "404": _ERROR}}}
    paths["/api/measurements/{id}/points"] = {
        "get": {"summary": "The head/foot pairs marked on this measurement's frames, and their heights",
                "parameters": [_ID], "responses": {"200": _json(_ref("Points"), "pairs and result")}},
        "post": {"summary": "Heights from hand-marked head/foot pairs (stature.points.measure_points with "
                            "this measurement's calibration, which needs a camera); replaces the saved pairs",
                 "parameters": [_ID],
                 "requestBody": {"required": True, "content": {"application/json": {"schema": {
                     "type": "object", "required": ["points"], "properties": {"points": {
                         "type": "array", "items": _ref("PointPair")}}}}}},
                 "responses": {"200": _json(_ref("Points"), "pairs and result"), "400": _ERROR}},
    }
    paths["/api/health"] = {"get": {"summary": "Liveness, version, running jobs and upload limit",
                                    "responses": {"200": _json({"type": "object"}, "ok")}}}
    paths["/api/openapi.json"] = {"get": {"summary": "This document",
                                          "responses": {"200": _json({"type": "object"}, "OpenAPI 3.1")}}}
    return {
        "openapi": "3.1.0",
        "info": {
            "title": "stature",
            "version": __version__,
            "description": "Measure people's height from one static camera's video, calibrated by an ArUco "
                           "marker. Upload a marker video to calibrate, then people videos to measure. Jobs run "
                           "in background worker processes: poll their status. Errors are "
                           "`{\"error\": \"one plain line\"}` with a 4xx status. "
                           f"Uploads larger than {max_upload_bytes} bytes are refused with 413.",
        },
        "paths": paths,
        "components": {"schemas": {
            "Error": {"type": "object", "required": ["error"], "properties": {"error": {"type": "string"}}},
            "Status": {"type": "string", "enum": ["queued", "running", "done", "failed", "cancelled"]},
            "Created": {"type": "object", "required": ["id"], "properties": {
                "id": {"type": "string"}, "status": {"const": "queued"}, "url": {"type": "string"}}},
            "Job": {"type": "object", "required": ["id", "status", "progress", "error"], "properties": {
                "id": {"type": "string"}, "kind": {"enum": ["calibration", "measurement"]},
                "status": _ref("Status"), "progress": {"type": "number", "minimum": 0, "maximum": 1},
                "error": {"type": ["string", "null"], "description": "why it failed, one plain line"},
                "params": {"type": "object", "description": "the checked form values"},
                "upload_name": {"type": "string", "description": "the client's file name (display only)"},
                "calibration_id": {"type": "string", "description": "measurements only"},
                "created": {"type": "string"}, "started": {"type": ["string", "null"]},
                "finished": {"type": ["string", "null"]}, "links": {"type": "object"}}},
            "JobSummary": {"allOf": [_ref("Job"), {"type": "object", "properties": {"summary": {
                "type": ["object", "null"], "description": "calibrations: observations, rules, chosen_rule, "
                                                            "camera; measurements: frames, method, people"}}}]},
            "PointPair": {"type": "object", "required": ["person", "frame", "head_x", "head_y", "foot_x", "foot_y"],
                          "properties": {"person": {"type": "string"}, "frame": {"type": "integer"},
                                         "head_x": {"type": "number"}, "head_y": {"type": "number"},
                                         "foot_x": {"type": "number"}, "foot_y": {"type": "number"},
                                         "walking": {"type": "boolean", "default": True}}},
            "Points": {"type": "object", "properties": {
                "points": {"type": "array", "items": _ref("PointPair")},
                "result": {"type": ["object", "null"], "description": "measure_points' RESULT dict: people "
                                                                      "with height_m and interval_m [lo, hi]"}}},
            "CalibrationForm": {"type": "object", "description": "a marker video with its size, or a camera file "
                                "alone", "properties": {
                "camera": {"type": "string", "format": "binary",
                           "description": "CAMERA.json of a known camera (OpenCV's terms: image_size, K, dist, rvec, "
                                          "tvec; world to camera, metres, Z up, ground Z = 0): no marker video then"},
                "video": {"type": "string", "format": "binary", "description": "video of the ArUco marker "
                                                                               "moved across the ground"},
                "marker_size": {"type": "number", "exclusiveMinimum": 0, "description": "marker side, metres"},
                "marker_margin": {"type": "number", "minimum": 0, "default": 0,
                                  "description": "height of the marker's lower edge above the ground, metres"},
                "dictionary": {"type": "string", "default": "DICT_4X4_50"},
                "marker_id": {"type": "integer", "minimum": 0, "description": "use only this marker id"},
                "on_floor": {"type": "boolean", "default": False, "description": "the marker lies flat"},
                "rule": {"type": "string", "description": "force this function rule"}}},
            "MeasurementForm": {"type": "object", "required": ["video", "calibration_id"], "properties": {
                "video": {"type": "string", "format": "binary"},
                "calibration_id": {"type": "string", "description": "a calibration whose status is done"},
                "motion": {"type": "string", "enum": [*MOTION_METHODS, "true", "false", "on", "off"],
                           "default": "mog2", "description": "motion detection: a method, or on (mog2) / off"},
                "method": {"type": "string", "enum": ["rule", "metric"],
                           "description": "default: metric when the calibration has a camera, else rule"},
                "rule": {"type": "string", "description": "function rule for method rule"},
                "fps": {"type": "number", "exclusiveMinimum": 0, "maximum": 1000,
                        "description": "frames per second, where the video's own rate is wrong (default: the video's)"}}},
        }},
    }
