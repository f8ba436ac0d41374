"""What the pages plot and list, computed on the server from CAL.json and RESULT.json dicts.
Pure functions, no I/O. Calibration factors are sent in millimetres per pixel (readable numbers)."""

from __future__ import annotations

import math

import numpy as np

CURVE_POINTS = 80
MM = 1000.0


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x)


def calibration_chart(cal: dict) -> dict:
    """Observed Cf against ground distance, each rule's curve over the observed range (evaluated by
    :meth:`Calibration.cf`, the function the measurements use), and the chosen rule's residuals."""
    from ..calibration import Calibration

    calibration = Calibration.from_dict(cal)
    obs = [(o.get("ground_distance_px"), o.get("cf")) for o in cal.get("observations") or []]
    obs = [(d, c) for d, c in obs if _finite(d) and _finite(c)]
    distances = [d for d, _ in obs]
    lo_hi = list(cal.get("valid_range_px") or []) or ([min(distances), max(distances)] if distances else [])
    span = sorted([*distances, *lo_hi])
    curves = {}
    residuals = []
    if span:
        grid = np.linspace(span[0], span[-1], CURVE_POINTS)
        for name in sorted(calibration.rules):
            values = np.asarray(calibration.cf(grid, name), dtype=float)
            curves[name] = [{"x": float(d), "y": float(v) * MM} for d, v in zip(grid, values) if np.isfinite(v)]
        chosen = calibration.chosen_rule
        if chosen and distances:
            fitted = np.asarray(calibration.cf(np.asarray(distances), chosen), dtype=float)
            residuals = [{"x": float(d), "y": (c - f) * MM} for (d, c), f in zip(obs, fitted) if np.isfinite(f)]
    return {
        "observations": [{"x": float(d), "y": float(c) * MM} for d, c in obs],
        "curves": curves,
        "chosen_rule": calibration.chosen_rule,
        "residuals": residuals,
        "valid_range_px": lo_hi or None,
    }


def rule_table(cal: dict) -> list[dict]:
    """One row per function rule: name, chosen?, rms and leave-one-out rms (mm/px), points used."""
    rows = []
    for name, fit in sorted((cal.get("rules") or {}).items()):
        rows.append({
            "name": name,
            "chosen": name == cal.get("chosen_rule"),
            "rms": fit.get("rms") * MM if _finite(fit.get("rms")) else None,
            "loo_rms": fit.get("loo_rms") * MM if _finite(fit.get("loo_rms")) else None,
            "n": fit.get("n"),
        })
    return rows


def camera_summary(cal: dict) -> dict | None:
    """The solved camera: pitch, roll, height and focal length (with 1-sigma where the bundle
    adjustment gave one) and how well it fits, or None where there is no camera."""
    camera = cal.get("camera")
    if not camera:
        return None
    derived = camera.get("derived") or {}
    report = cal.get("camera_report") or {}
    sigmas = report.get("sigmas") if isinstance(report.get("sigmas"), dict) else {}
    pose = [(label, derived.get(key), sigmas.get(key), unit, digits) for label, key, unit, digits in (
        ("Pitch", "pitch_deg", "°", 2), ("Roll", "roll_deg", "°", 2),
        ("Height", "camera_height_m", " m", 3), ("Focal length", "focal_px", " px", 1))]
    fit = [(label, report.get(key), fmt) for label, key, fmt in (
        ("Method", "method", "{}"), ("Frames used", "n_frames", "{}"),
        ("Residual RMS", "residual_rms_px", "{:.3f} px"), ("Residual max", "residual_max_px", "{:.3f} px"))]
    facts = [{"label": label, "value": _with_sigma(value, sigma, unit, digits)}
             for label, value, sigma, unit, digits in pose if _finite(value)]
    facts += [{"label": label, "value": fmt.format(value)} for label, value, fmt in fit
              if value is not None and not isinstance(value, (dict, list))]
    if isinstance(report.get("converged"), bool):
        facts.append({"label": "Converged", "value": "yes" if report["converged"] else "no"})
    return {
        "pitch_deg": derived.get("pitch_deg"), "roll_deg": derived.get("roll_deg"),
        "camera_height_m": derived.get("camera_height_m"), "focal_px": derived.get("focal_px"),
        "image_size": camera.get("image_size"), "facts": facts,
        "warnings": [str(w) for w in report.get("warnings") or []],
    }


def _with_sigma(value: float, sigma, unit: str, digits: int) -> str:
    text = f"{value:.{digits}f}"
    if _finite(sigma):
        text += f" ± {sigma:.{digits}f}"
    return text + unit


def measurement_chart(result: dict) -> dict:
    """Per person: their per-frame heights and the average (their reported height) as a line."""
    frames: dict = {}
    for row in result.get("per_frame") or []:
        if _finite(row.get("height_m")):
            frames.setdefault(row["id"], []).append({"x": int(row["frame"]), "y": float(row["height_m"])})
    people = []
    for person in result.get("people") or []:
        points = sorted(frames.get(person["id"], []), key=lambda p: p["x"])
        first = person.get("first_frame", points[0]["x"] if points else 0)
        last = person.get("last_frame", points[-1]["x"] if points else 0)
        height = person.get("height_m")
        people.append({
            "id": person["id"],
            "height_m": height,
            "points": points,
            "average": [{"x": first, "y": height}, {"x": last, "y": height}] if _finite(height) else [],
        })
    return {"people": people, "frames": result.get("frames")}


def interval_text(person: dict) -> str:
    """``1.752 ± 0.021 m`` from a person's height and interval (a half-width or ``[low, high]``)."""
    height = person.get("height_m")
    if not _finite(height):
        return "not measured"
    interval = person.get("interval_m")
    if isinstance(interval, (list, tuple)) and len(interval) == 2 and all(_finite(v) for v in interval):
        half = (interval[1] - interval[0]) / 2
    elif _finite(interval):
        half = interval
    else:
        return f"{height:.3f} m"
    return f"{height:.3f} ± {abs(half):.3f} m"


def job_summary(kind: str, result: dict) -> dict:
    """The small part of a finished job's result that the history lists show."""
    if kind == "calibration":
        return {
            "observations": len(result.get("observations") or []),
            "rules": sorted(result.get("rules") or {}),
            "chosen_rule": result.get("chosen_rule"),
            "camera": bool(result.get("camera")),
            "image_size": result.get("image_size"),
        }
    return {
        "frames": result.get("frames"),
        "method": result.get("method"),
        "people": [{k: p.get(k) for k in ("id", "height_m", "interval_m")} for p in result.get("people") or []],
    }
