"""The calibration: what `stature calibrate` writes to CAL.json and `stature measure` reads.

CAL.json schema (``"schema": "stature.calibration", "version": 1``)::

    {
      "schema": "stature.calibration", "version": 1,
      "created": ISO time, "stature_version": "...",
      "image_size": [w, h],
      "source": {"kind": "marker-video" | "camera-file" | "walkers" | ..., "video": path, ...,
                 "edge_scale_sigma": soft marker edges' relative 1-sigma scale in every height,
                 "tone_gamma", "edge_shift_px": the tone curve taken back (see ``tone``)},
      "marker": {"size_m", "margin_m", "dictionary", "marker_id", "on_floor"} | null,
      "observations": [  # one per frame where the marker was wholly seen
        {"frame", "marker_id", "corners": [[x, y] x4, image order TL, TR, BR, BL],
         "height_px", "distance_px", "ground_distance_px", "cf",
         "refined": edge-line corners (true) or the detector's (false),
         "reprojection_rms_px": bundle-adjustment residual (frames that entered it)}
      ],
      "rules": {name: {"name", "params", "rms", "loo_rms", "n"}},   # Cf(ground distance px)
      "chosen_rule": name | null,
      "valid_range_px": [lo, hi] | null,   # ground-contact distances the rules were fitted over
      "rule_roll_deg": float,              # the image turned by this about its centre before
                                           # distances are taken (0 when absent; see below)
      "camera": Camera.to_dict() | null,   # metric camera (issue "metric heights")
      "camera_report": {...}                # residuals, parameter sigmas, warnings
    }

camera_report of a marker calibration (see :func:`stature.bundle.solve_camera`): ``parameters``
(names of the solved parameters), ``values``, ``covariance`` (same order, natural units),
``sigmas``, ``solved`` (all camera parameters incl. fixed ones), ``residual_rms_px``,
``frames_adjusted`` / ``frames_rejected`` (video frame numbers), ``boards`` (per-frame board pose),
``principal_point_solved``, ``warnings`` (what to film instead when the sweep is too weak).

``distance_px`` is the marker's lower edge's distance from the frame's bottom; ``ground_distance_px``
moves it down to the ground contact with the margin (margin / Cf pixels). Cf = size / height_px.

Rolled cameras: the paper's distance from the frame's bottom stands for the distance from the
camera only while the horizon is level in the image. With a roll, points at one distance lie on
a slanted line and Cf(d) mixes near and far (a 1.8 m walker read 1.73-2.22 m across a frame
rolled 5 deg). The upright marker's sides point at the vertical vanishing point, whose direction
from the image centre is square to the horizon (:func:`roll_from_verticals`); distances are then
taken in the image turned by ``rule_roll_deg`` about its centre (:func:`rule_distance`), the same
for the marker and for people. A level camera's roll comes out ~0 and changes nothing.
"""

from __future__ import annotations

import datetime as _dt
import json
from dataclasses import dataclass, field

import cv2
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
    rule_roll_deg: float = 0.0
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

    def rule_distance(self, points_px) -> np.ndarray:
        """The rules' distance from the frame's bottom of image point(s) (N, 2) (see the module doc)."""
        return rule_distance(points_px, self.image_size, self.rule_roll_deg)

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
            "rule_roll_deg": self.rule_roll_deg,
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
            roll = float(d.get("rule_roll_deg") or 0.0)
            if not np.isfinite(roll) or abs(roll) >= 45:
                raise ValueError(f"rule_roll_deg must be a finite angle under 45 degrees, not {roll}")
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
            valid_range_px=vr, rule_roll_deg=roll, camera=camera, camera_report=dict(d.get("camera_report") or {}),
            created=str(d.get("created", "")),
        )


def read_json_file(path: str, what: str):
    """Parsed JSON of a user's file; every problem is a one-line :class:`UserError` naming ``what``."""
    try:
        with open(path, encoding="utf-8-sig") as f:
            return json.load(f)
    except FileNotFoundError:
        raise UserError(f"{what} file not found: {path}") from None
    except IsADirectoryError:
        raise UserError(f"{what} path is a directory: {path}") from None
    except UnicodeDecodeError:
        raise UserError(f"{what} file is not JSON text: {path}") from None
    except json.JSONDecodeError as err:
        raise UserError(f"{what} file is not valid JSON (truncated?): {path}: {err.msg} at line {err.lineno}") from None
    except RecursionError:
        raise UserError(f"{what} file is not a {what} file: its JSON nests too deep: {path}") from None


CAMERA_KEYS = ("image_size", "K", "rvec", "tvec")  # a CAMERA.json (OpenCV's terms) has these, and no schema


def is_camera_file(d) -> bool:
    """Is this parsed JSON a CAMERA.json rather than a CAL.json?"""
    return isinstance(d, dict) and "schema" not in d and all(k in d for k in CAMERA_KEYS)


def camera_calibration(d: dict, path: str, expect_size=None) -> Calibration:
    """The calibration of a known camera, from its CAMERA.json ``d`` (read from ``path``): metric
    heights, no function rule; a bad camera is a one-line :class:`UserError`."""
    try:
        camera = camera_from_dict(d, expect_size=expect_size)
    except ValueError as err:
        raise UserError(f"camera file {path}: {err}") from None
    cal = Calibration(image_size=camera.image_size, source={"kind": "camera-file", "camera": path})
    cal.camera, cal.camera_report = camera, {"method": "camera-file", "warnings": []}
    return cal


def load_calibration(path: str) -> Calibration:
    """Read and validate CAL.json, or a CAMERA.json given in its place (read as
    ``stature calibrate --camera`` would); every problem is a one-line :class:`UserError`."""
    d = read_json_file(path, "calibration")
    if is_camera_file(d):
        return camera_calibration(d, path)
    return Calibration.from_dict(d, where=f"calibration file {path}")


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


# ---------------------------------------------------------------------------------- from a marker video
MIN_MARKER_FRAMES = 10
# The detector's own corners (where the bias-free edge fit failed) sit ~0.3-1 px inside the true
# ones: 2-3 % of a 20 px marker, but 5-10 % of one under this many pixels tall, which put a camera
# 2.09 m up for 2.50 (sigma 0.09: the bundle does not know the bias). Such frames are left out.
UNREFINED_MIN_PX = 12.0
MIN_DISTANCE_SPAN_FRAC = 0.1  # of the frame height: the rules need the marker at varied distances
EDGE_BORDER_PX = 2.0  # a marker this close to the frame's edge is not wholly in view


def distance_from_bottom(y, image_height: int) -> np.ndarray:
    """The paper's "distance from the lower edge of the frame" of image row(s) ``y``, in pixels
    (the convention shared by calibration and measurement: ``image_height - y``)."""
    return image_height - np.asarray(y, dtype=float)


def rule_distance(points_px, image_size, roll_deg: float = 0.0) -> np.ndarray:
    """Distance from the frame's bottom of image point(s) (N, 2) once the image is turned by
    ``roll_deg`` about its centre (positive: the vertical vanishing point lies clockwise of
    straight below the centre, as when the camera is rolled to the left); 0 is the paper's
    ``image_height - y``."""
    p = np.asarray(points_px, dtype=float).reshape(-1, 2)
    w, h = image_size
    cx, cy = (w - 1) / 2, (h - 1) / 2
    t = np.radians(roll_deg)
    y_turned = cy + (p[:, 0] - cx) * np.sin(t) + (p[:, 1] - cy) * np.cos(t)
    return distance_from_bottom(y_turned, h)


def roll_from_verticals(tops: np.ndarray, bottoms: np.ndarray, image_size) -> float:
    """The camera's roll (degrees, :func:`rule_distance`'s sign) from image segments of vertical
    lines (the upright marker's sides, (N, 2) top and bottom ends): their common vanishing point
    (least squares over the normalised lines) lies, seen from the image centre, square to the
    horizon. Parallel sides (a level camera: the point at infinity) give their direction."""
    tops, bottoms = np.asarray(tops, float).reshape(-1, 2), np.asarray(bottoms, float).reshape(-1, 2)
    w, h = image_size
    centre, scale = np.array([(w - 1) / 2, (h - 1) / 2]), float(max(w, h))
    a = np.c_[(tops - centre) / scale, np.ones(len(tops))]
    b = np.c_[(bottoms - centre) / scale, np.ones(len(bottoms))]
    lines = np.cross(a, b)
    lines /= np.maximum(np.linalg.norm(lines[:, :2], axis=1, keepdims=True), 1e-12)
    vp = np.linalg.svd(lines)[2][-1]  # the point nearest to all the lines
    down = vp[:2] * np.sign(vp[2]) if abs(vp[2]) > 1e-12 else vp[:2]
    if abs(vp[2]) <= 1e-12 or np.linalg.norm(vp[:2]) / abs(vp[2]) > 1e6:  # at infinity: the sides' direction
        down = np.mean(bottoms - tops, axis=0)
    if np.dot(down, np.mean(bottoms - tops, axis=0)) < 0:  # above the centre: a camera looking up
        down = -down
    return float(np.degrees(np.arctan2(down[0], down[1])))


def marker_observation(frame: int, marker_id: int, corners: np.ndarray, image_size, marker: MarkerSpec,
                       refined: bool = True, roll_deg: float = 0.0) -> dict:
    """One frame's measurements of the marker (corners TL, TR, BR, BL in image order).

    Upright board: height = mean of the two vertical sides, distance = its lower side's distance
    from the frame's bottom (:func:`rule_distance`), moved down by the margin (``margin / Cf``
    pixels) to the ground contact. On the floor the vertical sides are foreshortened: the height
    is the mean of the two horizontal sides and the distance is that of the marker's centre, which
    lies on the ground."""
    from . import markers

    c = np.asarray(corners, dtype=float).reshape(4, 2)
    if marker.on_floor:
        size_px = float((np.linalg.norm(c[1] - c[0]) + np.linalg.norm(c[2] - c[3])) / 2)
        distance = float(rule_distance(c.mean(axis=0), image_size, roll_deg)[0])
        ground = distance
    else:
        size_px = markers.height_px(c)
        distance = float(rule_distance((c[2] + c[3]) / 2, image_size, roll_deg)[0])
        ground = distance - marker.margin_m * size_px / marker.size_m
    return {"frame": int(frame), "marker_id": int(marker_id), "corners": c.tolist(), "height_px": size_px,
            "distance_px": distance, "ground_distance_px": float(ground), "cf": marker.size_m / size_px,
            "refined": bool(refined)}


def _scan_video(video, marker: MarkerSpec, quiet: bool, progress, gamma: float = 1.0):
    """Per-frame marker corners (refined), frames kept for a dictionary scan, partial sightings.
    ``gamma`` other than 1: the levels taken back through that tone curve first (``tone``), for
    the detector (8 bits) and the edge fit (no patches are kept then)."""
    from . import markers, tone

    lut = None if gamma == 1.0 else tone.linearised(np.arange(256), gamma).round().astype(np.uint8)

    try:
        detector = markers.make_detector(marker.dictionary)
        cells = markers.cells_across(marker.dictionary)
    except ValueError as err:
        raise UserError(str(err)) from None
    w, h = video.info.size
    seen, partial, samples, other_ids, narrow, blurs, patches, cells_of = [], 0, [], set(), set(), {}, {}, {}
    n_read = 0
    sample_every = max(1, (video.info.frame_count or 60) // 4)
    for index, frame in video.frames(quiet=quiet, desc="calibrate", progress=progress):
        n_read += 1
        gray = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
        if index % sample_every == 0 and len(samples) < 4:
            samples.append(gray)
        levels = gray if lut is None else tone.linearised(gray, gamma)
        for marker_id, corners in markers.detect(gray if lut is None else cv2.LUT(gray, lut), detector):
            if marker.marker_id is not None and marker_id != marker.marker_id:
                other_ids.add(marker_id)
                continue
            if not markers.wholly_inside(corners, (w, h), EDGE_BORDER_PX):
                partial += 1
                continue
            refined, edges = markers.refine_corners(levels, corners, cells)
            seen.append((index, marker_id, refined, edges is not None))
            if edges is None and markers.white_too_narrow(levels, corners, cells):
                narrow.add((index, marker_id))
            if edges is not None and lut is None:
                blurs[(index, marker_id)] = [e.sigma for e in edges]
                if marker_id not in cells_of:
                    cells_of[marker_id] = markers.marker_cells(marker.dictionary, marker_id)
                patches[(index, marker_id)] = tone.patch_around(gray, corners, cells_of[marker_id])
    return seen, partial, samples, n_read, sorted(other_ids), narrow, blurs, patches


SOFT_EDGE_PX = 0.6  # the marker's fitted edge blur (1 sigma, px) over which the calibration warns
# (rendered marker videos: 0.1-0.4 px). Blur in linear light, as lenses and physically based
# renderers blur, turned into grey levels by a camera's tone curve, is not a symmetric step: the
# fit then finds the black marker small. tilt10-640's marker video blurred by 0.8 px in linear
# light (gamma 2.2) read heights +6.2 cm (+0.5 cm with the same blur in grey levels)
TONE_RESIDUAL = 0.25  # where the tone curve was taken back (``tone``), the share of the shift it took
# away that may remain (1 sigma; 57 marker videos blurred in linear light, overexposed or darkened:
# their height errors over it rms 0.85, 2 beyond 1.96; docs/accuracy-log.md, session 34)
MOTION_BLUR_RATIO = 2.5  # edges this many times softer one way than the other: motion blur
EDGE_SHIFT_PER_BLUR = 0.4  # how far (in blur sigmas) soft edges may sit inside the true ones, each
# (the video above: markers 3.4 % small, 20 px tall, blur 0.86 px): with soft edges the heights
# carry a scale uncertainty of 2 x this x the blur over the marker's median height, 1 sigma


def _edge_blur(blurs: list) -> tuple[float, float]:
    """The median fitted blur of the marker's top and bottom edges and of its left and right ones
    (``blurs``: each fitted frame's four sides' sigmas, top, right, bottom, left)."""
    b = np.median(np.asarray(blurs, float), axis=0)
    return float(b[0] + b[2]) / 2, float(b[1] + b[3]) / 2


def edge_scale_sigma(blurs: list, sizes_px, tone_fit=None) -> float:
    """The relative 1-sigma scale uncertainty soft marker edges leave in every height (0 when
    they are sharp): see EDGE_SHIFT_PER_BLUR; where the tone curve was found (``tone_fit``, a
    ``tone.ToneFit``) and the corners fitted again in linear light, TONE_RESIDUAL of the shift it
    took away. ``blurs``: each fitted frame's four sides' blur sigmas; ``sizes_px``: the marker's
    height in those frames."""
    if not blurs or not len(sizes_px):
        return 0.0
    size = float(np.median(sizes_px))
    if tone_fit is not None:
        return 2 * TONE_RESIDUAL * abs(tone_fit.shift_px) / size
    soft = max(_edge_blur(blurs))
    return 2 * EDGE_SHIFT_PER_BLUR * soft / size if soft > SOFT_EDGE_PX else 0.0


def soft_edge_warnings(blurs: list, tone_fit=None) -> list[str]:
    """Warnings on the fitted edge blur of the marker frames (each: the four sides' sigmas, top,
    right, bottom, left): soft edges (out of focus, a long exposure), or blur along one direction
    (the marker moving during the exposure)."""
    if not blurs:
        return []
    across_rows, across_cols = _edge_blur(blurs)
    soft, sharp = max(across_rows, across_cols), min(across_rows, across_cols)
    out = []
    moving = soft > SOFT_EDGE_PX and soft > MOTION_BLUR_RATIO * max(sharp, 0.1)
    if moving:
        out.append(f"the marker's edges are blurred {'up and down' if across_rows > across_cols else 'sideways'} "
                   f"({soft:.1f} px against {sharp:.1f} px the other way): it moved during the exposure, which can "
                   "make it read several per cent small; film with a shorter exposure, or stop the marker at each place")
    if tone_fit is not None:
        inside = tone_fit.shift_px > 0
        why = ("the camera's tone curve, or whites clipped by overexposure, moves soft black edges into the black"
               if inside else "a tone curve that darkens the mid-tones moves the blended edges into the white")
        out.append(f"the marker's edges looked {abs(tone_fit.shift_px):.2f} px {'inside' if inside else 'outside'} the "
                   f"true ones (edge blur {soft:.1f} px): {why}; the curve was read off the marker's border (gamma "
                   f"{tone_fit.gamma:.2f}) and the corners fitted again through it: check the calibration with a person "
                   "of known height, or film the marker in focus, in even light and not overexposed")
    elif soft > SOFT_EDGE_PX and not moving:
        out.append(f"the marker's edges are soft (blur {soft:.1f} px): with a camera's usual tone curve a soft "
                   "black edge looks thinner, the marker a few per cent small and heights as much too tall; film it "
                   "in focus and good light, nearer or bigger, or check the calibration with a person of known height")
    return out


def _through_tone_curve(seen: list, patches: dict, blurs: dict, video, marker: MarkerSpec):
    """The sightings fitted again in linear light where the marker's border shows that the camera's
    tone curve moved its edges (``tone``): (sightings, the ToneFit or None, the sightings whose
    edge fit failed or None). The video is scanned again through the curve (the detector finds the
    soft far markers too); where that fits fewer, the sightings' own patches are fitted again, one
    whose sides cannot be fitted in those levels keeping its corners."""
    from . import tone

    blur = max(_edge_blur([blurs[i, mid] for i, mid, _, _ in seen]))
    fit = tone.fit_gamma([patches[i, mid] for i, mid, _, _ in seen], blur_px=blur)
    if fit is None:
        return seen, None, None
    again = [x for x in _scan_video(video, marker, True, None, fit.gamma)[0] if x[1] == seen[0][1]]
    if sum(ok for *_, ok in again) > len(seen):
        return [x for x in again if x[3]], fit, sum(not ok for *_, ok in again)
    out = []
    for i, mid, corners, ok in seen:
        refit, edges = tone.refit(patches[i, mid], fit.gamma)
        out.append((i, mid, refit if edges is not None else corners, ok))
    return out, fit, None


def _moving_marker(seen, image_height: int) -> int:
    """The id of the marker that was carried around: it sweeps a tenth of the frame's height or
    more, then the most sightings whose edges could be fitted (a marker pinned to a wall, or a
    pattern in the background that decodes as one, stays put)."""
    def score(marker_id):
        mine = [s for s in seen if s[1] == marker_id]
        y = [float(np.mean(c[2:, 1])) for _, _, c, _ in mine]
        return (np.ptp(y) >= 0.1 * image_height, sum(ok for *_, ok in mine), len(mine))

    return max({s[1] for s in seen}, key=score)


def _no_marker_error(video_path: str, marker: MarkerSpec, n_read: int, samples, other_ids) -> UserError:
    from . import markers

    what = f"{marker.dictionary}" + (f" id {marker.marker_id}" if marker.marker_id is not None else "")
    msg = f"no ArUco marker of {what} found in {n_read} frames of {video_path}"
    if other_ids:
        return UserError(f"{msg}; it shows {marker.dictionary} id(s) {', '.join(map(str, other_ids))} "
                         "(pick one as the marker id: --marker-id)")
    found = markers.scan_dictionaries(samples, [n for n in markers.COMMON_DICTIONARIES if n != marker.dictionary])
    if found:
        hits = "; ".join(f"{name} (ids {', '.join(map(str, ids))})" for name, ids in found.items())
        return UserError(f"{msg}; markers of other dictionaries are visible: {hits} (give that dictionary: --dictionary)")
    return UserError(f"{msg}, nor of the common dictionaries ({', '.join(markers.COMMON_DICTIONARIES)})")


def calibrate_video(video_path: str, marker: MarkerSpec, rule: str | None = None, intrinsics=None,
                    quiet: bool = True, progress=None, solve_camera: bool = True) -> Calibration:
    """Calibrate from a video of an ArUco marker moved over the ground (library entry point).

    Detects the marker per frame (only ``marker.dictionary``, and ``marker.marker_id`` if set),
    locates its corners without bias, fits the paper's function rules Cf(ground distance) (the best
    by leave-one-out RMS, or ``rule``), and bundle-adjusts a metric camera to all the corners
    (``intrinsics = (K, dist)`` or ``{"K", "dist"}`` fixes the lens). ``progress`` gets 0..1.
    Bad input raises :class:`UserError` (one line)."""
    from . import bundle
    from .rules import RULE_NAMES, choose_rule, fit_all_rules
    from .video import VideoSource

    if rule is not None and rule not in RULE_NAMES:
        raise UserError(f"unknown function rule {rule!r} (choose from {', '.join(RULE_NAMES)})")
    if not (marker.size_m > 0) or marker.margin_m < 0:
        raise UserError("the marker size must be > 0 and its margin >= 0 (metres)")
    if marker.on_floor and marker.margin_m:
        marker = MarkerSpec(marker.size_m, 0.0, marker.dictionary, marker.marker_id, True)
    K_dist = parse_intrinsics(intrinsics)
    video = VideoSource(video_path)
    w, h = video.info.size
    if K_dist is not None and K_dist[2] is not None and tuple(K_dist[2]) != (w, h):
        raise UserError(f"the intrinsics are for {K_dist[2][0]}x{K_dist[2][1]} images, the video is {w}x{h}")
    scan_progress = (lambda f: progress(0.85 * f)) if progress else None
    seen, partial, samples, n_read, other_ids, narrow, blurs, patches = _scan_video(video, marker, quiet, scan_progress)
    if n_read == 0:
        raise UserError(f"video file has no readable frames: {video_path}")
    if not seen:
        if partial:
            raise UserError(f"the marker ({marker.dictionary}) is never wholly inside the frame in {video_path} "
                            f"({partial} sightings touch the frame's edge): keep all of it in view")
        raise _no_marker_error(video_path, marker, n_read, samples, other_ids)
    ids_seen = sorted({s[1] for s in seen})
    if len(ids_seen) > 1:
        seen = [s for s in seen if s[1] == _moving_marker(seen, h)]
    refined = [s for s in seen if s[3]]
    n_unrefined = len(seen) - len(refined)
    n_narrow = sum((i, mid) in narrow for i, mid, _, _ in seen)
    if len(refined) < max(MIN_MARKER_FRAMES, len(seen) // 2) and n_narrow >= max(1, n_unrefined // 2):
        from . import markers

        raise UserError(f"the white around the marker is too narrow to find its edges in {n_narrow} of {len(seen)} "
                        f"frames of {video_path} (where it is, the detector's corners are off by a few per cent): print "
                        f"the marker with a white margin of a cell or more (1/{markers.cells_across(marker.dictionary)} "
                        "of its side) all round, or film it nearer or at a higher resolution")
    tiny, tone_fit = 0, None
    if len(refined) >= max(MIN_MARKER_FRAMES, len(seen) // 2):
        seen = refined  # the detector's own corners sit ~0.3-1 px inside: keep them out
        seen, tone_fit, failed_again = _through_tone_curve(seen, patches, blurs, video, marker)
        if failed_again is not None:
            n_unrefined = failed_again
    else:  # with them too, but only where the marker is big enough for their bias to be small
        from . import markers

        big = [ok or markers.height_px(np.asarray(c, float)) >= UNREFINED_MIN_PX for _, _, c, ok in seen]
        tiny = len(seen) - sum(big)
        seen = [x for x, keep in zip(seen, big) if keep]
    roll = 0.0
    if not marker.on_floor and len(seen) >= MIN_MARKER_FRAMES:
        quads = np.array([c for _, _, c, _ in seen], float)
        roll = roll_from_verticals(quads[:, [0, 1]].reshape(-1, 2), quads[:, [3, 2]].reshape(-1, 2), (w, h))
    observations = [marker_observation(i, mid, c, (w, h), marker, ok, roll) for i, mid, c, ok in seen]
    if len(observations) < MIN_MARKER_FRAMES:
        if tiny:
            raise UserError(f"only {len(observations)} frames of {video_path} show the whole marker large enough to "
                            f"find its edges ({tiny} more show it under {UNREFINED_MIN_PX:g} px tall, where its corners "
                            f"cannot be located to a fraction of a pixel); need at least {MIN_MARKER_FRAMES}: film it "
                            "nearer or at a higher resolution, or use a bigger marker")
        raise UserError(f"only {len(observations)} frames of {video_path} show the whole marker; need at least "
                        f"{MIN_MARKER_FRAMES}: film it longer, moving from near to far")
    d = np.array([o["ground_distance_px"] for o in observations])
    cf = np.array([o["cf"] for o in observations])
    span = float(d.max() - d.min())
    short = span < MIN_DISTANCE_SPAN_FRAC * h
    short_sweep = (f"the marker covers only {span:.1f} px of distance from the frame's bottom (the function rule "
                   f"needs {MIN_DISTANCE_SPAN_FRAC * h:.1f} px, a tenth of the frame)")
    film = "carry it from near the camera to the far end of the area where people will walk"
    if short and not solve_camera:
        raise UserError(f"{short_sweep}: {film}")
    try:
        with np.errstate(**({"divide": "ignore", "invalid": "ignore"} if short else {})):
            rules = fit_all_rules(d, cf, size_m=marker.size_m)  # (short: degenerate, refused or flagged below)
    except (ValueError, np.linalg.LinAlgError):
        if not short:
            raise
        raise UserError(f"{short_sweep}: {film}") from None  # (a marker that never moved)
    chosen = rule or choose_rule(rules)
    camera, report = None, {}
    if solve_camera:
        corners = np.array([o["corners"] for o in observations])
        try:
            camera, report = bundle.solve_camera(corners, (w, h), marker.size_m, marker.margin_m, marker.on_floor,
                                                 intrinsics=None if K_dist is None else K_dist[:2])
        except (ValueError, np.linalg.LinAlgError) as err:
            report = {"error": f"the camera could not be solved: {err}", "warnings": []}
        if camera is not None:
            frame_rms = dict(zip(report["frames_adjusted"], report["frame_residual_rms_px"]))
            for k, o in enumerate(observations):
                if k in frame_rms:
                    o["reprojection_rms_px"] = frame_rms[k]
            report["frames_adjusted"] = [observations[k]["frame"] for k in report["frames_adjusted"]]
            report["frames_rejected"] = [observations[k]["frame"] for k in report["frames_rejected"]]
    if short:  # the rule cannot be trusted beyond the strip; the camera may still be fixed
        sigma = None if camera is None else short_sweep_sigma(camera, report, observations, marker)
        if sigma is None or not sigma <= SHORT_SWEEP_MAX_SIGMA_M:
            fixed = "the camera is not solved" if sigma is None else \
                f"heights would be uncertain by ±{100 * sigma:.1f} cm (1 sigma) from the calibration alone"
            raise UserError(f"{short_sweep}, and {fixed}: {film}")
        report.setdefault("warnings", []).append(
            f"{short_sweep}: the rule holds only within that strip; the camera is fixed well enough (heights "
            f"±{100 * sigma:.1f} cm, 1 sigma, from the calibration where the marker went): {film} for more")
    fitted_blurs = [blurs[i, mid] for i, mid, _, ok in seen if ok and (i, mid) in blurs]  # (as first seen)
    report.setdefault("warnings", []).extend(soft_edge_warnings(fitted_blurs, tone_fit))
    scale_sigma = edge_scale_sigma(fitted_blurs, [o["height_px"] for o in observations if o["refined"]], tone_fit)
    unrefined = sum(not o["refined"] for o in observations)
    if unrefined:
        report.setdefault("warnings", []).append(
            f"{unrefined} of {len(observations)} marker frames kept the detector's corners (the edge fit failed): "
            "those look ~2 % small; use a bigger marker, keep it nearer, give it a white border of a cell or more")
    if progress:
        progress(1.0)
    return Calibration(
        image_size=(w, h),
        source={"kind": "marker-video", "video": str(video_path), "frames_read": n_read,
                "frames_with_marker": len(observations), "marker_sightings_at_edge": partial,
                "frames_edge_fit_failed": n_unrefined,
                **({"edge_scale_sigma": scale_sigma} if scale_sigma else {}),
                **({"tone_gamma": round(tone_fit.gamma, 3), "edge_shift_px": round(tone_fit.shift_px, 3)}
                   if tone_fit else {}),
                "other_marker_ids": [i for i in ids_seen if i != observations[0]["marker_id"]] + other_ids,
                "intrinsics_given": K_dist is not None},
        marker=MarkerSpec(marker.size_m, marker.margin_m, marker.dictionary,
                          marker.marker_id if marker.marker_id is not None else observations[0]["marker_id"],
                          marker.on_floor),
        observations=observations, rules=rules, chosen_rule=chosen,
        valid_range_px=(float(d.min()), float(d.max())), rule_roll_deg=roll, camera=camera, camera_report=report,
    )


SHORT_SWEEP_MAX_SIGMA_M = 0.01  # a short sweep is kept where a 1.75 m person's height is this sure from the camera
# (rendered: a 47.7 px sweep of a 640x480 view, +-0.2 cm by this, gave 1.971 m for 1.965 m, interval covering)


def short_sweep_sigma(camera, report: dict, observations: list[dict], marker: MarkerSpec,
                      height_m: float = 1.75) -> float | None:
    """The largest 1-sigma, from the camera's parameter covariance alone, of the height of a
    ``height_m`` person standing where the marker stood in each frame (None: no covariance, or
    one that does not hold)."""
    from .bundle import height_sigma

    if not report or report.get("covariance") is None:
        return None
    c = np.array([o["corners"] for o in observations], float)
    bottom = (c[:, 2] + c[:, 3]) / 2  # the lower edge's middle: ``margin`` above the ground
    lower = 0.0 if marker.on_floor else marker.margin_m
    try:
        feet = camera.ground_points(bottom, z=lower)
        feet[:, 2] = 0.0
        sole = camera.project(feet)
        head = camera.project(feet + np.array([0.0, 0.0, height_m]))
        sigma = height_sigma(camera, report, head, sole)
    except (ValueError, np.linalg.LinAlgError):
        return None
    return float(sigma.max()) if len(sigma) and np.all(np.isfinite(sigma)) and sigma.max() > 0 else None


def parse_intrinsics(intrinsics):
    """(K, dist, image_size or None) from a (K, dist) pair or a {"K", "dist", "image_size"} dict."""
    if intrinsics is None:
        return None
    if isinstance(intrinsics, dict):
        K, dist, size = intrinsics.get("K"), intrinsics.get("dist", [0, 0, 0, 0, 0]), intrinsics.get("image_size")
    else:
        (K, dist), size = intrinsics, None
    try:
        K = np.asarray(K, dtype=float)
        dist = np.asarray(dist, dtype=float).ravel()
        size = None if size is None else tuple(int(v) for v in size)
    except (TypeError, ValueError):
        raise UserError("intrinsics: K and dist must be numbers") from None
    if K.shape != (3, 3) or not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0 \
            or np.any(K[2] != [0, 0, 1]) or K[1, 0] != 0:
        raise UserError("intrinsics: K must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0")
    if dist.size not in (4, 5, 8, 12, 14) or not np.all(np.isfinite(dist)) or (dist.size > 5 and np.any(dist[5:])):
        raise UserError("intrinsics: dist must be [k1, k2, p1, p2(, k3)] (finite numbers)")
    if size is not None and (len(size) != 2 or min(size) <= 0):
        raise UserError("intrinsics: image_size must be [width, height]")
    return K, dist[:5], size
