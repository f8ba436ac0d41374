"""The calibration: what `stature calibrate` writes to CAL.json and `stature measure` reads.

CAL.json schema (``"schema": "stature.calibration", "version": 1``)::

    {
      "schema": "stature.calibration", "version": 1,
      "created": ISO time, "stature_version": "...",
      "image_size": [w, h],
      "source": {"kind": "marker-video" | "camera-file" | "walkers" | ..., "video": path, ...},
      "marker": {"size_m", "margin_m", "dictionary", "marker_id", "on_floor"} | null,
      "observations": [  # one per frame where the marker was wholly seen
        {"frame", "marker_id", "corners": [[x, y] x4, OpenCV order TL, TR, BR, BL],
         "height_px", "distance_px", "ground_distance_px", "cf"}
      ],
      "rules": {name: {"name", "params", "rms", "loo_rms", "n"}},   # Cf(ground distance px)
      "chosen_rule": name | null,
      "valid_range_px": [lo, hi] | null,   # ground-contact distances the rules were fitted over
      "camera": Camera.to_dict() | null,   # metric camera (issue "metric heights")
      "camera_report": {...}                # residuals, parameter sigmas, warnings
    }

``distance_px`` is the marker's lower edge's distance from the frame's bottom; ``ground_distance_px``
moves it down to the ground contact with the margin (margin / Cf pixels). Cf = size / height_px.
"""

from __future__ import annotations

import datetime as _dt
import json
from dataclasses import dataclass, field

import numpy as np

from .camera import Camera, camera_from_dict
from .errors import UserError

SCHEMA = "stature.calibration"
VERSION = 1


@dataclass(frozen=True)
class MarkerSpec:
    size_m: float
    margin_m: float = 0.0
    dictionary: str = "DICT_4X4_50"
    marker_id: int | None = None
    on_floor: bool = False

    def to_dict(self) -> dict:
        return {"size_m": self.size_m, "margin_m": self.margin_m, "dictionary": self.dictionary,
                "marker_id": self.marker_id, "on_floor": self.on_floor}


@dataclass
class Calibration:
    image_size: tuple[int, int]
    source: dict = field(default_factory=dict)
    marker: MarkerSpec | None = None
    observations: list[dict] = field(default_factory=list)
    rules: dict[str, dict] = field(default_factory=dict)
    chosen_rule: str | None = None
    valid_range_px: tuple[float, float] | None = None
    camera: Camera | None = None
    camera_report: dict = field(default_factory=dict)
    created: str = field(default_factory=lambda: _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"))

    # ------------------------------------------------------------------ the paper's rule
    def cf(self, ground_distance_px, rule: str | None = None) -> np.ndarray:
        """Calibration factor (metres per pixel) at the given ground-contact distance(s) from the
        frame's bottom, by the chosen (or named) function rule."""
        from .rules import evaluate_rule

        name = rule or self.chosen_rule
        if not name or name not in self.rules:
            have = ", ".join(sorted(self.rules)) or "none"
            raise UserError(f"calibration has no function rule {name!r} (it has: {have})")
        return evaluate_rule(self.rules[name], np.asarray(ground_distance_px, dtype=float))

    def in_valid_range(self, ground_distance_px) -> np.ndarray:
        d = np.asarray(ground_distance_px, dtype=float)
        if self.valid_range_px is None:
            return np.ones(d.shape, dtype=bool)
        lo, hi = self.valid_range_px
        return (d >= lo) & (d <= hi)

    @property
    def default_method(self) -> str:
        return "metric" if self.camera is not None else "rule"

    # ------------------------------------------------------------------ serialisation
    def to_dict(self) -> dict:
        from . import __version__

        return {
            "schema": SCHEMA,
            "version": VERSION,
            "created": self.created,
            "stature_version": __version__,
            "image_size": list(self.image_size),
            "source": self.source,
            "marker": self.marker.to_dict() if self.marker else None,
            "observations": self.observations,
            "rules": self.rules,
            "chosen_rule": self.chosen_rule,
            "valid_range_px": list(self.valid_range_px) if self.valid_range_px else None,
            "camera": self.camera.to_dict() if self.camera is not None else None,
            "camera_report": self.camera_report,
        }

    def save(self, path: str) -> None:
        from .files import write_json_atomic

        write_json_atomic(path, _plain(self.to_dict()))

    @staticmethod
    def from_dict(d: dict, where: str = "calibration") -> "Calibration":
        if not isinstance(d, dict) or d.get("schema") != SCHEMA:
            raise UserError(f"{where} is not a stature calibration (no \"schema\": \"{SCHEMA}\")")
        if d.get("version") != VERSION:
            raise UserError(f"{where} has calibration version {d.get('version')!r}; this stature reads version {VERSION}")
        try:
            size = tuple(int(v) for v in d["image_size"])
            if len(size) != 2 or min(size) <= 0:
                raise ValueError("image_size must be [width, height]")
            marker = MarkerSpec(**d["marker"]) if d.get("marker") else None
            rules = dict(d.get("rules") or {})
            for name, fit in rules.items():
                if not isinstance(fit, dict) or "params" not in fit:
                    raise ValueError(f"rule {name!r} has no params")
            chosen = d.get("chosen_rule")
            if chosen is not None and chosen not in rules:
                raise ValueError(f"chosen_rule {chosen!r} is not among the rules")
            vr = d.get("valid_range_px")
            vr = (float(vr[0]), float(vr[1])) if vr else None
            camera = camera_from_dict(d["camera"], expect_size=size) if d.get("camera") else None
            if camera is None and not rules:
                raise ValueError("it holds neither a camera nor a function rule")
        except UserError:
            raise
        except (KeyError, TypeError, ValueError, IndexError) as err:
            raise UserError(f"{where} is malformed: {err}") from None
        return Calibration(
            image_size=size, source=dict(d.get("source") or {}), marker=marker,
            observations=list(d.get("observations") or []), rules=rules, chosen_rule=chosen,
            valid_range_px=vr, camera=camera, camera_report=dict(d.get("camera_report") or {}),
            created=str(d.get("created", "")),
        )


def load_calibration(path: str) -> Calibration:
    """Read and validate CAL.json; every problem is a one-line :class:`UserError`."""
    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
    except FileNotFoundError:
        raise UserError(f"calibration file not found: {path}") from None
    except IsADirectoryError:
        raise UserError(f"calibration path is a directory: {path}") from None
    except UnicodeDecodeError:
        raise UserError(f"calibration file is not JSON text: {path}") from None
    except json.JSONDecodeError as err:
        raise UserError(f"calibration file is not valid JSON (truncated?): {path}: {err.msg} at line {err.lineno}") from None
    return Calibration.from_dict(data, where=f"calibration file {path}")


def _plain(x):
    """Make numpy values JSON-serialisable."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return _plain(x.tolist())
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, float) and not np.isfinite(x):
        return None
    return x
