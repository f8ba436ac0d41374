"""Hand-marked head/foot points: reading them, the gait model, and heights measured from them.

A *pair* is one frame's head-top pixel and foot (ground contact) pixel of one person, marked by
hand. :func:`measure_points` turns pairs into one standing height per person with a 95 % interval;
:mod:`stature.walkers` fits a camera to pairs of people of known height.

Gait. While walking, the head top dips below standing height: by 0 at mid-stance up to a few cm
at double support. :class:`GaitModel` says how: a pair's head is ``H - dip``, the dip is the
person's mean dip ``b`` (prior mean ``mean_dip_m``, spread ``person_sigma_m`` between people) plus a
per-pair part (``pair_sigma_m``). Walker calibration and measurement use the same model, so an
error in ``mean_dip_m`` largely cancels between them.

The standing height reported is ``robust mean of the per-pair heights + mean_dip_m`` (for rows
marked walking; rows with ``walking = 0`` count as standing, no dip). Not the maximum or an upper
quantile of the pairs: with ~1.5 px marks the noise of one pair is as large as the dip, so the
maximum of 5-30 pairs reads high by an amount that depends on the number of pairs (in
bench/points.py the maximum reads +4.6 cm, the 90th percentile +1.7 cm, the gait-corrected mean
+0.0 cm).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass

import numpy as np
from scipy import stats

from .camera import Camera
from .errors import UserError

PEOPLE_M = (0.5, 2.5)  # a person's height outside this is a mistake in the points or the calibration, not a person

POINT_COLUMNS = ("frame", "head_x", "head_y", "foot_x", "foot_y")
DEFAULT_MARK_NOISE_PX = 1.5  # 1-sigma of a hand mark, per axis, when the calibration says nothing
_TRUE = {"1", "true", "yes", "y", "walking"}
_FALSE = {"0", "false", "no", "n", "standing"}


@dataclass(frozen=True)
class GaitModel:
    """How much a walking person's head top sits below their standing height (metres)."""

    mean_dip_m: float = 0.02
    person_sigma_m: float = 0.007
    pair_sigma_m: float = 0.012

    def to_dict(self) -> dict:
        return {"mean_dip_m": self.mean_dip_m, "person_sigma_m": self.person_sigma_m,
                "pair_sigma_m": self.pair_sigma_m}

    @staticmethod
    def from_dict(d: dict | None) -> "GaitModel":
        if not d:
            return GaitModel()
        try:
            return GaitModel(float(d["mean_dip_m"]), float(d["person_sigma_m"]), float(d["pair_sigma_m"]))
        except (KeyError, TypeError, ValueError):
            raise UserError("calibration's camera_report.gait is malformed (needs mean_dip_m, person_sigma_m, pair_sigma_m)") from None


NO_GAIT = GaitModel(0.0, 0.0, 0.0)


@dataclass(frozen=True)
class PointTable:
    """Validated pairs, one row each."""

    person: np.ndarray  # (n,) str
    frame: np.ndarray  # (n,) int
    head: np.ndarray  # (n, 2) pixels
    foot: np.ndarray  # (n, 2) pixels
    walking: np.ndarray  # (n,) bool
    height_m: np.ndarray | None  # (n,) known standing heights (walkers) or None
    line: np.ndarray  # (n,) where each row came from (CSV line or row number)

    def __len__(self) -> int:
        return len(self.frame)

    def people(self) -> list[str]:
        """Person ids in order of first appearance."""
        return list(dict.fromkeys(self.person.tolist()))

    def person_index(self) -> np.ndarray:
        ids = {p: i for i, p in enumerate(self.people())}
        return np.array([ids[p] for p in self.person], dtype=int)

    def subset(self, mask) -> "PointTable":
        m = np.asarray(mask)
        return PointTable(self.person[m], self.frame[m], self.head[m], self.foot[m], self.walking[m],
                          None if self.height_m is None else self.height_m[m], self.line[m])


# ---------------------------------------------------------------------------------- reading
def read_points_csv(path: str, need_height: bool, image_size: tuple[int, int] | None = None) -> PointTable:
    """Read POINTS.csv (``person,frame,head_x,head_y,foot_x,foot_y``) or, with ``need_height``,
    WALKERS.csv (``frame,head_x,head_y,foot_x,foot_y,height_m`` [, person]); optional column
    ``walking`` (1/0). Every problem is a one-line :class:`UserError`."""
    what = "walkers file" if need_height else "points file"
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            reader = csv.DictReader(f)
            if reader.fieldnames is None:
                raise UserError(f"{what} is empty: {path}")
            reader.fieldnames = [str(n).strip().lower() for n in reader.fieldnames]
            required = POINT_COLUMNS + (("height_m",) if need_height else ("person",))
            missing = [c for c in required if c not in reader.fieldnames]
            if missing:
                want = ",".join(("frame", "head_x", "head_y", "foot_x", "foot_y", "height_m") if need_height
                                else ("person",) + POINT_COLUMNS)
                raise UserError(f"{what} {path} lacks column(s) {', '.join(missing)}; the header must be {want}")
            rows, lines = [], []
            for row in reader:
                if None in row:
                    raise UserError(f"{what} {path} line {reader.line_num}: more values than header columns")
                rows.append(row)
                lines.append(reader.line_num)
    except FileNotFoundError:
        raise UserError(f"{what} not found: {path}") from None
    except IsADirectoryError:
        raise UserError(f"{what} is a directory: {path}") from None
    except UnicodeDecodeError:
        raise UserError(f"{what} is not UTF-8 text: {path}") from None
    except csv.Error as err:
        raise UserError(f"{what} {path} is not valid CSV: {err}") from None
    if not rows:
        raise UserError(f"{what} {path} has a header but no rows")
    return points_from_rows(rows, need_height=need_height, image_size=image_size,
                            where=f"{what} {path} line", lines=lines)


def points_from_rows(rows, need_height: bool, image_size: tuple[int, int] | None = None,
                     where: str = "row", lines=None) -> PointTable:
    """Validate mappings with the CSV's columns (values numbers or numeric text)."""
    rows = list(rows)
    if not rows:
        raise UserError("no head/foot points given")
    lines = list(lines) if lines is not None else list(range(1, len(rows) + 1))
    person, frame, coords, walking, heights = [], [], [], [], []
    for row, line in zip(rows, lines):
        at = f"{where} {line}"
        try:
            get = {str(k).strip().lower(): v for k, v in dict(row).items()}
        except (TypeError, ValueError):
            raise UserError(f"{at}: not a mapping of column names to values") from None

        def number(col, get=get, at=at):
            if col not in get or get[col] is None or str(get[col]).strip() == "":
                raise UserError(f"{at}: no value for {col}")
            try:
                value = float(str(get[col]).strip())
            except ValueError:
                raise UserError(f"{at}: {col} is not a number: {get[col]!r}") from None
            if not np.isfinite(value):
                raise UserError(f"{at}: {col} is not a finite number: {get[col]!r}")
            return value

        f_value = number("frame")
        if f_value != round(f_value) or f_value < 0:
            raise UserError(f"{at}: frame must be a whole number from 0, got {get['frame']!r}")
        frame.append(int(round(f_value)))
        hx, hy, fx, fy = (number(c) for c in ("head_x", "head_y", "foot_x", "foot_y"))
        if image_size is not None:
            w, h = image_size
            for name, x, y in (("head", hx, hy), ("foot", fx, fy)):
                if not (-1.0 <= x <= w and -1.0 <= y <= h):
                    raise UserError(f"{at}: {name} point ({x:g}, {y:g}) lies outside the {w}x{h} image")
        if hy >= fy:
            raise UserError(f"{at}: the head (y = {hy:g}) is not above the foot (y = {fy:g}); "
                            "image y grows downwards, the head must have the smaller y")
        coords.append((hx, hy, fx, fy))
        if need_height:
            height = number("height_m")
            if not 0.4 <= height <= 2.6:
                raise UserError(f"{at}: height_m must be a person's height in metres (0.4-2.6), got {height:g}")
            heights.append(height)
        pid = get.get("person")
        if isinstance(pid, (list, dict, bool)):
            raise UserError(f"{at}: person must be a name or a number, got {pid!r}"[:200])
        if pid is None or str(pid).strip() == "":
            if not need_height:
                raise UserError(f"{at}: no value for person")
            pid = f"{heights[-1]:.3f} m"  # without a person column: one walker per known height
        person.append(str(pid).strip())
        wk = get.get("walking")
        if wk is None or str(wk).strip() == "":
            walking.append(True)
        elif str(wk).strip().lower() in _TRUE:
            walking.append(True)
        elif str(wk).strip().lower() in _FALSE:
            walking.append(False)
        else:
            raise UserError(f"{at}: walking must be 1 or 0, got {wk!r}")
    xy = np.asarray(coords, dtype=float)
    table = PointTable(np.asarray(person, dtype=object), np.asarray(frame, dtype=int), xy[:, :2], xy[:, 2:],
                       np.asarray(walking, dtype=bool), np.asarray(heights) if need_height else None,
                       np.asarray(lines))
    if need_height:
        for p in table.people():
            hs = table.height_m[table.person == p]
            if np.ptp(hs) > 1e-6:
                raise UserError(f"walker {p!r} is given two different heights ({hs.min():g} and {hs.max():g} m)")
    return table


# ---------------------------------------------------------------------------------- measuring
def pair_heights(camera: Camera, table: PointTable, mark_noise_px: float) -> tuple[np.ndarray, np.ndarray]:
    """Apparent height (m) of each pair and its 1-sigma from ``mark_noise_px`` on all four
    coordinates (numerical gradient of :meth:`Camera.heights`)."""
    y = camera.heights(table.head, table.foot)
    step = 0.05
    grad2 = np.zeros(len(y))
    for which in ("head", "foot"):
        for axis in (0, 1):
            head, foot = table.head.copy(), table.foot.copy()
            (head if which == "head" else foot)[:, axis] += step
            grad2 += ((camera.heights(head, foot) - y) / step) ** 2
    return y, mark_noise_px * np.sqrt(grad2)


def robust_mean(y: np.ndarray, tau: np.ndarray, k: float = 2.0) -> tuple[float, float, float, np.ndarray]:
    """Huber M-estimate of a common mean of ``y`` with per-value 1-sigmas ``tau``.

    Returns (mean, model standard error, dispersion = robust spread of the standardised
    residuals (1 when the sigmas are right), standardised residuals)."""
    w0 = 1.0 / tau**2
    order = np.argsort(y)
    cw = np.cumsum(w0[order])
    mu = float(y[order][np.searchsorted(cw, cw[-1] / 2)])  # weighted median start
    for _ in range(100):
        z = (y - mu) / tau
        w = w0 * np.minimum(1.0, k / np.maximum(np.abs(z), 1e-12))
        new = float(np.sum(w * y) / np.sum(w))
        if abs(new - mu) < 1e-9:
            mu = new
            break
        mu = new
    z = (y - mu) / tau
    n = len(y)
    if n >= 3:
        disp = float(1.4826 * np.median(np.abs(z)) * np.sqrt(n / (n - 1)))
    elif n == 2:
        disp = float(np.sqrt(np.sum(z**2)))  # chi-square with one degree of freedom
    else:
        disp = 1.0
    se = float(np.sqrt(1.0 / np.sum(w0)))
    return mu, se, disp, z


def calibration_covariance(calibration) -> tuple[list[str], np.ndarray] | None:
    """(parameter names, covariance) from ``camera_report``, or None when it has none. Names it
    does not know (see :data:`stature.walkers.PARAMETERS`) are dropped, which marginalises them."""
    from .walkers import PARAMETERS

    report = calibration.camera_report or {}
    names, cov = report.get("parameters"), report.get("covariance")
    if not names or cov is None:
        return None
    try:
        cov = np.asarray(cov, dtype=float)
        names = [str(n) for n in names]
    except (TypeError, ValueError):
        raise UserError("calibration's camera_report.covariance is not a matrix of numbers") from None
    if cov.shape != (len(names), len(names)) or not np.all(np.isfinite(cov)):
        raise UserError(f"calibration's camera_report.covariance must be {len(names)}x{len(names)} finite numbers "
                        "matching camera_report.parameters")
    keep = [i for i, n in enumerate(names) if n in PARAMETERS]
    if not keep:
        return None
    return [names[i] for i in keep], cov[np.ix_(keep, keep)]


def measure_points(rows, calibration, refine: bool = True) -> dict:
    """Heights from hand-marked head/foot pairs: RESULT.json as a dict.

    ``rows``: a :class:`PointTable` or mappings with ``person, frame, head_x, head_y, foot_x, foot_y``
    (optional ``walking``). ``calibration``: a :class:`stature.calibration.Calibration` with a camera.

    When the calibration has a parameter covariance (and ``refine``), the camera is refined jointly
    with the unknown standing heights (:func:`stature.walkers.fit_people`): the people in ``rows``
    (all together up to 200 pairs, else each alone) sharpen the vanishing geometry, the
    calibration keeps the scale. Without one, the calibration's camera is used as it is.

    Per person: ``height_m`` = standing height (walking pairs raised by the gait model's mean dip;
    Huber-robust); ``interval_m`` = 95 % interval from the joint fit's standard error (pair noise,
    calibration and the person's unknown mean gait dip), inflated by the observed dispersion and a
    t quantile when the pairs scatter more than the mark noise and gait explain. Without a
    covariance the calibration's share is missing (a warning says so)."""
    from .walkers import fit_people

    camera = calibration.camera
    if camera is None:
        raise UserError("the calibration has no metric camera; measure-points needs one "
                        "(calibrate with --walkers, or a marker calibration that solved the camera)")
    table = rows if isinstance(rows, PointTable) else points_from_rows(rows, need_height=False,
                                                                      image_size=camera.image_size)
    report = calibration.camera_report or {}
    gait = GaitModel.from_dict(report.get("gait"))
    noise = float(report.get("mark_noise_px") or DEFAULT_MARK_NOISE_PX)
    _check_horizon(camera, table)
    warnings = []
    joint = fit_people(table, calibration, gait, noise) if refine else None
    if joint is None and calibration_covariance(calibration) is None:
        warnings.append("the calibration has no parameter covariance: intervals leave out its uncertainty")
    elif joint is None and refine:
        warnings.append("the joint refinement of the camera failed: the calibration's camera is used as it is")
    y, sig = pair_heights(camera, table, noise)
    ground = camera.ground_points(table.foot)
    if joint is not None:  # each person's pairs seen through the camera refined with them
        for pid, cam in zip(table.people(), joint["cameras"]):
            m = table.person == pid
            sub = table.subset(m)
            _check_horizon(cam, sub)
            y[m], sig[m] = pair_heights(cam, sub, noise)
            ground[m] = cam.ground_points(sub.foot)
    standing = y + gait.mean_dip_m * table.walking
    tau = np.maximum(np.sqrt(sig**2 + (gait.pair_sigma_m * table.walking) ** 2), 1e-4)
    lo_r, hi_r = (report.get("ground_range_m") or [None, None])[:2]
    dist = np.linalg.norm(ground[:, :2] - camera.center[None, :2], axis=1)
    people, per_point = [], []
    for j_person, pid in enumerate(table.people()):
        m = table.person == pid
        n = int(m.sum())
        mu, se_pairs, disp, _ = robust_mean(standing[m], tau[m])
        w = 1.0 / tau[m] ** 2
        walk_share = float(np.sum(w * table.walking[m]) / np.sum(w))
        se_gait = gait.person_sigma_m * walk_share
        if joint is not None:
            mu = float(joint["height_m"][j_person])
            se_joint = float(joint["sigma_m"][j_person])
            se_cal = float(np.sqrt(max(se_joint**2 - se_pairs**2 - se_gait**2, 0.0)))
        else:
            se_cal = propagated_sigma(camera, calibration, table.subset(m), w / np.sum(w))
        z = (standing[m] - mu) / tau[m]
        k_pairs = 1.959964
        if disp > 1.0 and n >= 2:
            se_pairs, k_pairs = se_pairs * disp, float(stats.t.ppf(0.975, n - 1))
        half = float(np.sqrt((k_pairs * se_pairs) ** 2 + (1.959964 * se_cal) ** 2 + (1.959964 * se_gait) ** 2))
        outlier = np.abs(z) > 3.5 * max(disp, 1.0)
        if n == 1:
            warnings.append(f"person {pid!r}: one pair only, the interval rests on the noise model alone")
        if not PEOPLE_M[0] <= mu <= PEOPLE_M[1]:
            warnings.append(f"person {pid!r} reads {mu:.2f} m, {'taller' if mu > PEOPLE_M[1] else 'shorter'} than "
                            "people are: check that each pair is one person's head top and sole in the same frame, "
                            "and that the calibration is this camera's")
        if lo_r is not None and (dist[m].min() < 0.8 * lo_r or dist[m].max() > 1.25 * hi_r):
            warnings.append(f"person {pid!r} is at {dist[m].min():.1f}-{dist[m].max():.1f} m from the camera, "
                            f"outside the calibration's {lo_r:.1f}-{hi_r:.1f} m: extrapolated")
        entry = {
            "id": pid, "height_m": mu, "interval_m": [mu - half, mu + half],
            "frames": table.frame[m].tolist(), "n_pairs": n, "n_outliers": int(outlier.sum()),
            "sigma_m": {"pairs": se_pairs, "calibration": se_cal, "gait": se_gait,
                        "total": float(np.sqrt(se_pairs**2 + se_cal**2 + se_gait**2))},
            "dispersion": disp,
        }
        if np.any(table.walking[m]):
            entry["walking_height_m"] = mu - gait.mean_dip_m
        people.append(entry)
        for j, i in enumerate(np.flatnonzero(m)):
            per_point.append({
                "person": pid, "frame": int(table.frame[i]), "line": int(table.line[i]),
                "height_m": float(y[i]), "standing_height_m": float(standing[i]), "sigma_m": float(tau[i]),
                "walking": bool(table.walking[i]), "ground_xy_m": ground[i, :2].tolist(),
                "distance_m": float(dist[i]), "outlier": bool(outlier[j]),
            })
    return {
        "method": "points-metric",
        "estimator": ("standing height = joint fit of the camera (calibration prior) and each person's height"
                      if joint is not None else "standing height = Huber mean of per-pair heights")
                     + " + the gait model's mean dip for walking pairs",
        "camera_refined": "no" if joint is None else ("pooled" if joint["pooled"] else "per person"),
        "gait": gait.to_dict(),
        "mark_noise_px": noise,
        "calibration": {"source": calibration.source.get("kind"), "image_size": list(camera.image_size)},
        "people": people,
        "per_point": per_point,
        "warnings": warnings,
    }


def height_gradients(camera: Camera, names, head: np.ndarray, foot: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """(pairs, parameters): derivative of each pair's height by each named camera parameter
    (forward differences, steps a tenth of the parameters' sigmas)."""
    from .walkers import camera_parameters, camera_with

    values = camera_parameters(camera)
    y = camera.heights(head, foot)
    cols = []
    for i, n in enumerate(names):
        step = max(0.1 * np.sqrt(max(cov[i, i], 0.0)), 1e-7 * max(1.0, abs(values[n])))
        cols.append((camera_with(camera, {n: values[n] + step}).heights(head, foot) - y) / step)
    return np.column_stack(cols)


def propagated_sigma(camera: Camera, calibration, table: PointTable, weights: np.ndarray) -> float:
    """1-sigma of the ``weights``-weighted mean of the pairs' heights from the calibration's
    parameter covariance (first order; 0 without one)."""
    found = calibration_covariance(calibration)
    if found is None:
        return 0.0
    names, cov = found
    g = weights @ height_gradients(camera, names, table.head, table.foot, cov)
    return float(np.sqrt(max(g @ cov @ g, 0.0)))


def _check_horizon(camera: Camera, table: PointTable) -> None:
    y = camera.heights(table.head, table.foot)
    bad = ~np.isfinite(y) | ~np.isfinite(camera.ground_points(table.foot)[:, 0])
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        raise UserError(f"row {table.line[i]}: the foot point ({table.foot[i, 0]:g}, {table.foot[i, 1]:g}) is at or "
                        "above the calibrated horizon: the calibration does not fit these points")
