"""Checking what a client sends before a job starts: form values and the uploaded video.

Every problem is a :class:`FormError` (a :class:`UserError` with an HTTP status) whose message is
one plain line for the person at the form. The client's file name is kept for display only; the
upload is stored under a generated name with an extension chosen from its content.
"""

from __future__ import annotations

import json
import math
import os
import unicodedata

from ..errors import UserError

MOTION_METHODS = ("mog2", "knn", "diff", "running-average", "none")
METHODS = ("rule", "metric")
_TRUE = ("1", "true", "on", "yes")
_FALSE = ("0", "false", "off", "no")


class FormError(UserError):
    """A bad request from a client: ``status`` is the HTTP answer (400 unless said otherwise)."""

    def __init__(self, message: str, status: int = 400):
        super().__init__(message)
        self.status = status


# --------------------------------------------------------------------- single values
def _text(form, name: str) -> str:
    return str(form.get(name, "") or "").strip()


def number(form, name: str, *, default: float | None = None, minimum: float = 0.0,
           strict: bool = True, maximum: float = 1e6, example: str = "") -> float:
    text = _text(form, name)
    if not text:
        if default is None:
            raise FormError(f"{name} is required{f', e.g. {example}' if example else ''}")
        return default
    try:
        value = float(text.replace(",", "."))
    except ValueError:
        raise FormError(f"{name} must be a number, got {text[:40]!r}") from None
    if not math.isfinite(value) or value < minimum or (strict and value == minimum) or value > maximum:
        bound = f"> {minimum:g}" if strict else f">= {minimum:g}"
        raise FormError(f"{name} must be {bound} and at most {maximum:g}, got {text[:40]}")
    return value


def optional_int(form, name: str, minimum: int = 0, maximum: int = 10**6) -> int | None:
    text = _text(form, name)
    if not text:
        return None
    try:
        value = int(text)
    except ValueError:
        raise FormError(f"{name} must be a whole number, got {text[:40]!r}") from None
    if not minimum <= value <= maximum:
        raise FormError(f"{name} must be between {minimum} and {maximum}, got {value}")
    return value


def flag(form, name: str, default: bool = False) -> bool:
    text = _text(form, name).lower()
    if not text:
        return default
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    raise FormError(f"{name} must be true or false, got {text[:40]!r}")


def choice(form, name: str, options, default: str | None = None) -> str | None:
    text = _text(form, name)
    if not text:
        return default
    if text not in options:
        raise FormError(f"{name} must be one of {', '.join(options)}; got {text[:40]!r}")
    return text


def motion(form) -> str:
    """``motion``: a background-subtraction method, or on/off (on = mog2, the CLI's default)."""
    text = _text(form, "motion").lower()
    if not text or text in _TRUE:
        return "mog2"
    if text in _FALSE:
        return "none"
    if text not in MOTION_METHODS:
        raise FormError(f"motion must be on, off or one of {', '.join(MOTION_METHODS)}; got {text[:40]!r}")
    return text


def aruco_dictionary(form) -> str:
    import cv2

    name = _text(form, "dictionary") or "DICT_4X4_50"
    if not name.startswith("DICT_") or not isinstance(getattr(cv2.aruco, name, None), int):
        raise FormError(f"dictionary {name[:40]!r} is not an OpenCV ArUco dictionary (e.g. DICT_4X4_50, DICT_6X6_250)")
    return name


# --------------------------------------------------------------------- whole forms
def calibration_params(form) -> dict:
    from ..rules import RULE_NAMES

    return {
        "marker_size": number(form, "marker_size", maximum=10.0, example="0.236 (metres)"),
        "marker_margin": number(form, "marker_margin", default=0.0, strict=False, maximum=10.0),
        "dictionary": aruco_dictionary(form),
        "marker_id": optional_int(form, "marker_id", maximum=100000),
        "on_floor": flag(form, "on_floor"),
        "rule": choice(form, "rule", RULE_NAMES),
    }


def measurement_params(form, calibration: dict) -> dict:
    """``calibration`` is the finished calibration's CAL.json dict (to check method and rule)."""
    method = choice(form, "method", METHODS)
    if method == "metric" and not calibration.get("camera"):
        raise FormError("this calibration has no camera model: choose method rule "
                        "(calibrate with a marker seen at several places to solve the camera)")
    rule = _text(form, "rule") or None
    rules = sorted(calibration.get("rules") or {})
    if rule is not None and rule not in rules:
        raise FormError(f"rule {rule[:40]!r} is not in this calibration (it has: {', '.join(rules) or 'none'})")
    if method == "rule" and not rules:
        raise FormError("this calibration has no function rule: choose method metric")
    fps = number(form, "fps", maximum=1000.0, example="7") if _text(form, "fps") else None
    return {"motion": motion(form), "method": method, "rule": rule, "fps": fps}


# --------------------------------------------------------------------- uploads
CONTAINERS = "MP4, MOV, AVI, MKV/WebM, MPEG, FLV, Ogg or WMV"


def sniff_container(head: bytes) -> str | None:
    """The file extension for a video container recognised by its first bytes, else None."""
    if len(head) >= 12 and head[4:8] == b"ftyp":
        return "mov" if head[8:10] == b"qt" else "mp4"
    if len(head) >= 8 and head[4:8] in (b"moov", b"mdat", b"wide", b"free", b"skip"):
        return "mov"
    if head[:4] == b"RIFF" and head[8:12] == b"AVI ":
        return "avi"
    if head[:4] == b"\x1a\x45\xdf\xa3":
        return "mkv"
    if head[:4] in (b"\x00\x00\x01\xba", b"\x00\x00\x01\xb3"):
        return "mpg"
    if len(head) > 188 and head[0] == 0x47 and head[188] == 0x47:
        return "ts"
    if head[:3] == b"FLV":
        return "flv"
    if head[:4] == b"OggS":
        return "ogv"
    if head[:4] == b"\x30\x26\xb2\x75":
        return "wmv"
    return None


def display_name(filename: str | None) -> str:
    """The client's file name, for showing only: last path part, printable, at most 120 characters
    (a longer one keeps its extension: "a-very-long...name.mp4")."""
    name = str(filename or "").replace("\\", "/").rsplit("/", 1)[-1]
    name = "".join(ch for ch in name if unicodedata.category(ch)[0] != "C").strip()
    if len(name) > 120:
        stem, ext = os.path.splitext(name)
        ext = ext if len(ext) <= 10 else ""
        name = stem[:117 - len(ext)] + "..." + ext
    return name or "video"


def save_video(upload, folder: str, field: str = "video", max_bytes: int | None = None) -> tuple[str, str]:
    """Store an uploaded video in ``folder`` as ``input.<ext>`` after checking its content.

    Returns ``(path, display_name)``. Raises :class:`FormError` (and leaves nothing behind) when
    there is no file, it is empty, over ``max_bytes`` (413), or not a video OpenCV can read frames from.
    """
    if upload is None or not getattr(upload, "filename", None):
        raise FormError(f"no {field} file in the upload (send it as multipart field {field!r})")
    shown = display_name(upload.filename)
    head = upload.stream.read(512)
    upload.stream.seek(0)
    if not head:
        raise FormError(f"the uploaded file {shown!r} is empty")
    ext = sniff_container(head)
    if ext is None:
        raise FormError(f"the uploaded file {shown!r} is not a video ({CONTAINERS} expected)", status=415)
    os.makedirs(folder, exist_ok=True)
    path = os.path.join(folder, f"input.{ext}")
    upload.save(path)
    if max_bytes is not None and os.path.getsize(path) > max_bytes:
        os.unlink(path)
        raise FormError(f"the uploaded file {shown!r} is over the server's limit of {max_bytes / 2 ** 20:g} MB", status=413)
    try:
        check_video(path, shown)
    except FormError:
        os.unlink(path)
        raise
    return path, shown


MAX_CAMERA_BYTES = 64 * 1024  # a CAMERA.json is a few hundred bytes


def save_camera_file(upload, folder: str, field: str = "camera") -> tuple[str, str]:
    """Store an uploaded CAMERA.json (OpenCV's terms: image_size, K, dist, rvec, tvec) in
    ``folder`` as ``input.json`` after checking it as ``stature calibrate --camera`` does.

    Returns ``(path, display_name)``. Raises :class:`FormError` (and leaves nothing behind) when
    there is no file, it is empty, too big, not JSON or not a camera (its one-line problem)."""
    from ..camera import camera_from_dict

    if upload is None or not getattr(upload, "filename", None):
        raise FormError(f"no {field} file in the upload (send it as multipart field {field!r})")
    shown = display_name(upload.filename)
    data = upload.stream.read(MAX_CAMERA_BYTES + 1)
    if not data:
        raise FormError(f"the uploaded file {shown!r} is empty")
    if len(data) > MAX_CAMERA_BYTES:
        raise FormError(f"the camera file {shown!r} is over {MAX_CAMERA_BYTES // 1024} KB: not a CAMERA.json")
    try:
        camera = json.loads(data.decode("utf-8-sig"))  # (a byte-order mark, as some Windows editors write, is no problem)
    except (UnicodeDecodeError, ValueError, RecursionError):
        raise FormError(f"the camera file {shown!r} is not JSON (a CAMERA.json: image_size, K, dist, rvec, tvec)",
                        status=415) from None
    try:
        camera_from_dict(camera)
    except ValueError as err:
        raise FormError(f"camera file {shown!r}: {err}") from None
    os.makedirs(folder, exist_ok=True)
    path = os.path.join(folder, "input.json")
    with open(path, "wb") as f:
        f.write(data)
    return path, shown


def check_video(path: str, shown: str) -> None:
    """Open the stored upload like the pipeline will, and read its first frame."""
    from ..video import VideoSource

    try:
        VideoSource(path, what="uploaded video")
    except UserError as err:
        raise FormError(str(err).replace(path, repr(shown)), status=415) from None
