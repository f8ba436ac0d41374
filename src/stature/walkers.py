"""Calibrate the camera from people of known height walking through the scene (no marker).

Input: hand-marked head-top and foot pixels of one or more walkers whose standing height is known
(WALKERS.csv, see :func:`stature.points.read_points_csv`). Output: a :class:`Calibration` whose
``camera`` is a :class:`stature.camera.Camera` (world Z up, ground Z = 0, metres; yaw 0 and the
camera above the world origin unless a base calibration fixes them).

Model (maximum likelihood, one bundle). Unknown: the camera's focal length, tilt (pitch, down
positive), roll and height; per pair the ground point (X, Y) under the head; per walker the mean
gait dip ``b`` (prior :class:`stature.points.GaitModel`), per pair a gait deviation ``e``. The foot
pixel is the projection of (X, Y, 0), the head pixel that of (X, Y, H - b - e). Residuals: both
marked pixels (noise in head *and* foot, sigma estimated from the data), the gait priors, and the
base calibration's prior when one is given; Huber loss at 1.5 sigma against bad marks. Tilt and
roll are bounded (-20..85 deg, -45..45 deg), focal length and height are fitted as logarithms: no
wrap-around. Starts: the head-foot lines' common point (the vertical vanishing point) fixes roll
and focal x cot(tilt); a sweep over tilt and field of view, the camera height in closed form
(heights scale with it), the best few starts refined. Walkers seen over a narrow range of
distances can fit a camera below their heads (the horizon through their bodies) as well as the
true one: the camera above heads is preferred unless the data are decisive, and the fit is
refused when neither mode wins (:func:`_prefer_above_heads`).

Measuring (:func:`fit_people`, used by :func:`stature.points.measure_points`): the calibration's
covariance becomes the camera's prior and the measured people, of unknown height, are fitted with
it in the same bundle; their head-foot lines sharpen the vanishing geometry that one walker fixes
only roughly, the scale stays the walker's.

What walkers can fix: the vertical vanishing point, the horizon and the metric scale (a planar
homology: 5 numbers). So with the principal point at the image centre (default) the camera is
over-determined by one; the principal point's component along the vertical (cy for small roll)
can never be fitted from walkers, its component along the horizon (cx) and radial distortion (k1)
only with a wide spread of points: each is tried and kept only if BIC improves by more than 10.

Covariance format (shared with the marker calibration, read by :func:`stature.points.measure_points`)::

    camera_report["parameters"] = ["focal_px", "pitch_deg", "roll_deg", "camera_height_m", ...]
    camera_report["covariance"] = [[...], ...]   # same order, natural units (px, deg, m, px, 1)

Parameter names are those of :data:`PARAMETERS`: ``focal_px`` (fx and fy scaled together),
``pitch_deg``, ``roll_deg`` (as :meth:`Camera.from_pose` / :meth:`Camera.angles_deg`),
``camera_height_m`` (camera centre Z), ``cx_px``, ``cy_px`` (principal point), ``k1``, ``k2`` (radial
distortion coefficients). :func:`camera_with` moves a camera to given parameter values keeping yaw
and the ground position; a reader ignores names it does not know (that marginalises them). Other
``camera_report`` keys written here: ``values``, ``solved`` (all parameters, fixed ones too),
``sigmas``, ``mark_noise_px`` (read by measure-points as the marks' 1-sigma), ``residuals_px``,
``per_pair``, ``gait`` (the :class:`GaitModel` used: measure-points uses the same one),
``walker_dip_m``, ``ground_range_m`` (ground distances the walkers covered), ``model_selection``,
``base_prior``, ``view_height_sigma`` (:func:`view_height_sigma`), ``warnings``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.optimize import least_squares

from .calibration import Calibration
from .camera import Camera, angles_from_rotation, rotation_from_angles
from .errors import UserError
from .points import DEFAULT_MARK_NOISE_PX, GaitModel, PointTable, read_points_csv

PARAMETERS = ("focal_px", "pitch_deg", "roll_deg", "camera_height_m", "cx_px", "cy_px", "k1", "k2")
CORE = ("focal_px", "pitch_deg", "roll_deg", "camera_height_m")
EXTENSIONS = {"k1": ("k1",), "cx": ("cx_px",)}
_LOG = ("focal_px", "camera_height_m")
_HUBER = 1.5  # sigmas
_BIC_GAIN = 10.0
_POOL_MAX_PAIRS = 200  # people refine the camera together up to this many pairs, else one by one
_ABOVE_HEADS_M = 0.05  # a camera "above heads" is at least this much above the tallest walker
_VIEW_SIGMA_WARN_M = 0.03  # warn when heights across the view are less certain than this (1 sigma)
_VIEW_SIGMA_REFUSE_M = 0.08  # refuse a calibration whose heights across the view are this uncertain
_BELOW_HEADS_EVIDENCE = 25.0  # chi-square gain that overrules the preference for above heads
MIN_PAIRS = 5
DEFAULT_PRIORS: dict = {}


# ---------------------------------------------------------------------------------- parameters
class _Builder:
    """Cameras that share a base camera's yaw, ground position, fx/fy ratio, skew and the
    distortion terms that are not fitted; built from named parameter values."""

    def __init__(self, base: Camera, limits: dict | None = None):
        self.base = base
        self.size = base.image_size
        self.limits = {n: _bounds(n, self.size) for n in PARAMETERS}
        self.limits.update(limits or {})
        self.K = base.K.copy()
        self.dist = base.dist.copy()
        pitch, roll, yaw = angles_from_rotation(base.R)
        self.center = base.center.copy()
        self.yaw = yaw
        self.values = {"focal_px": base.focal_px, "pitch_deg": pitch, "roll_deg": roll,
                       "camera_height_m": float(self.center[2]), "cx_px": float(self.K[0, 2]),
                       "cy_px": float(self.K[1, 2]), "k1": float(self.dist[0]), "k2": float(self.dist[1])}

    def limited(self, **limits) -> "_Builder":
        """The same builder with other bounds on some parameters."""
        return _Builder(self.base, {**self.limits, **limits})

    def build(self, values) -> Camera:
        v = dict(self.values)
        v.update(values)
        K = self.K.copy()
        scale = v["focal_px"] / self.values["focal_px"]
        K[0, 0] *= scale
        K[1, 1] *= scale
        K[0, 1] *= scale
        K[0, 2], K[1, 2] = v["cx_px"], v["cy_px"]
        dist = self.dist.copy()
        dist[0], dist[1] = v["k1"], v["k2"]
        R = rotation_from_angles(v["pitch_deg"], v["roll_deg"], self.yaw)
        C = np.array([self.center[0], self.center[1], v["camera_height_m"]])
        return Camera(self.size, K, dist, cv2.Rodrigues(R)[0].ravel(), -R @ C)


def camera_parameters(camera: Camera) -> dict[str, float]:
    """The named parameters (:data:`PARAMETERS`) of a camera."""
    return camera.parameters()


def camera_with(camera: Camera, values) -> Camera:
    """``camera`` with the named parameters set to ``values`` (yaw and ground position kept)."""
    return camera.with_parameters(dict(values))


def _bounds(name: str, size) -> tuple[float, float]:
    w, h = size
    return {"focal_px": (0.1 * max(w, h), 30.0 * max(w, h)), "pitch_deg": (-20.0, 85.0),
            "roll_deg": (-45.0, 45.0), "camera_height_m": (0.3, 200.0), "cx_px": (0.0, w - 1.0),
            "cy_px": (0.0, h - 1.0), "k1": (-0.8, 0.8), "k2": (-1.5, 1.5)}[name]


def _to_u(name, value):
    return np.log(value) if name in _LOG else value


def _from_u(name, u):
    return float(np.exp(u)) if name in _LOG else float(u)


# ---------------------------------------------------------------------------------- the data
@dataclass
class _Data:
    head: np.ndarray
    foot: np.ndarray
    walk: np.ndarray  # 1.0 walking, 0.0 standing
    pidx: np.ndarray  # person index per pair
    person_height: np.ndarray  # known standing height per person; NaN: unknown, fitted

    @staticmethod
    def from_table(table: PointTable, known: bool) -> "_Data":
        pidx = table.person_index()
        heights = np.full(pidx.max() + 1, np.nan)
        if known:
            heights[pidx] = table.height_m
        return _Data(table.head, table.foot, table.walking.astype(float), pidx, heights)

    @property
    def n(self) -> int:
        return len(self.pidx)

    @property
    def n_people(self) -> int:
        return len(self.person_height)

    @property
    def free(self) -> np.ndarray:
        return np.flatnonzero(~np.isfinite(self.person_height))

    @property
    def H(self) -> np.ndarray:
        """Known standing height per pair (NaN for people of unknown height)."""
        return self.person_height[self.pidx]

    def effective_heights(self, gait: GaitModel) -> np.ndarray:
        return self.H - gait.mean_dip_m * self.walk


@dataclass
class _Prior:
    """Gaussian prior on some camera parameters: residual ``whiten @ (g(values) - mean)`` with g the
    logarithm for the names in ``log`` and identity otherwise."""

    names: list[str]
    mean: np.ndarray
    whiten: np.ndarray  # L^-1 with cov = L L^T
    log: tuple[str, ...] = ()

    def residuals(self, values: dict) -> np.ndarray:
        g = np.array([np.log(values[n]) if n in self.log else values[n] for n in self.names])
        return self.whiten @ (g - self.mean)


@dataclass
class _Fit:
    names: list[str]
    camera: Camera
    x: np.ndarray
    cost: float
    jac: np.ndarray
    residuals: np.ndarray
    ok: bool


# ---------------------------------------------------------------------------------- the bundle
def _bundle(builder: _Builder, names: list[str], start: dict, data: _Data, gait: GaitModel, sigma_px: float,
            priors: list[_Prior], latent0: np.ndarray | None = None, max_nfev: int = 200) -> _Fit:
    """Maximum-likelihood camera + latent ground points, gait dips and unknown standing heights.

    x = [camera (len(names)), X (N), Y (N), e (N), b (people), H (people of unknown height)]."""
    k, N, P = len(names), data.n, data.n_people
    free = data.free
    F = len(free)
    sw = max(gait.pair_sigma_m, 1e-4)
    sb = max(gait.person_sigma_m, 1e-4)
    u0 = np.array([_to_u(n, start[n]) for n in names])
    lb = np.array([_to_u(n, builder.limits[n][0]) for n in names])
    ub = np.array([_to_u(n, builder.limits[n][1]) for n in names])
    u0 = np.clip(u0, lb + 1e-9 * (ub - lb), ub - 1e-9 * (ub - lb))
    if latent0 is None:
        cam0 = builder.build({n: start[n] for n in names})
        g = cam0.ground_points(data.foot)[:, :2]
        H0 = np.empty(F)
        if F:
            y = cam0.heights(data.head, data.foot) + gait.mean_dip_m * data.walk
            H0 = np.array([np.nanmedian(y[data.pidx == p]) for p in free])
        latent0 = np.concatenate([g[:, 0], g[:, 1], np.zeros(N), np.full(P, gait.mean_dip_m), H0])
    x0 = np.concatenate([u0, latent0])
    o_e, o_b, o_h = k + 2 * N, k + 3 * N, k + 3 * N + P
    targets = np.concatenate([data.foot, data.head])
    slot = np.full(P, -1)
    slot[free] = np.arange(F)

    def unpack(x):
        vals = {n: _from_u(n, x[i]) for i, n in enumerate(names)}
        heights = data.person_height.copy()
        heights[free] = x[o_h:]
        head_z = heights[data.pidx] - data.walk * (x[o_b:o_h][data.pidx] + x[o_e:o_b])
        return vals, x[k:k + N], x[k + N:o_e], head_z

    def points(X, Y, head_z):
        pts = np.empty((2 * N, 3))
        pts[:N, 0], pts[:N, 1], pts[:N, 2] = X, Y, 0.0
        pts[N:, 0], pts[N:, 1], pts[N:, 2] = X, Y, head_z
        return pts

    def pixel_residuals(x):
        vals, X, Y, head_z = unpack(x)
        return ((builder.build(vals).project(points(X, Y, head_z)) - targets) / sigma_px).ravel()

    def prior_residuals(x):
        out = [x[o_e:o_b] / sw, (x[o_b:o_h] - gait.mean_dip_m) / sb]
        if priors:
            vals = {n: _from_u(n, x[i]) for i, n in enumerate(names)}
            out.extend(p.residuals(vals) for p in priors)
        return np.concatenate(out)

    def fun(x):
        return np.concatenate([pixel_residuals(x), prior_residuals(x)])

    n_pix = 4 * N
    pairs = np.arange(N)
    rows_of_pair = np.c_[2 * pairs, 2 * pairs + 1, 2 * N + 2 * pairs, 2 * N + 2 * pairs + 1]
    head_rows = rows_of_pair[:, 2:]

    def jac(x):
        r0 = pixel_residuals(x)
        pr0 = prior_residuals(x)
        J = np.zeros((len(r0) + len(pr0), len(x)))
        for i in range(k):  # camera parameters: dense columns
            xs = x.copy()
            h = 1e-6 * max(1.0, abs(x[i]))
            xs[i] += h
            J[:n_pix, i] = (pixel_residuals(xs) - r0) / h
            J[n_pix:, i] = (prior_residuals(xs) - pr0) / h
        h = 1e-6
        # per-pair latents X, Y, e and per-person b, H: each group perturbed all at once (disjoint rows)
        groups = [(k, rows_of_pair, k + pairs), (k + N, rows_of_pair, k + N + pairs), (o_e, head_rows, o_e + pairs),
                  (o_b, head_rows, o_b + data.pidx)]
        if F:
            groups.append((o_h, head_rows[slot[data.pidx] >= 0], o_h + slot[data.pidx][slot[data.pidx] >= 0]))
        for start_col, rows, cols in groups:
            xs = x.copy()
            xs[start_col:start_col + (N if start_col < o_b else (P if start_col == o_b else F))] += h
            d = (pixel_residuals(xs) - r0) / h
            J[rows, cols[:, None]] = d[rows]
        J[n_pix + pairs, o_e + pairs] = 1.0 / sw
        J[n_pix + N + np.arange(P), o_b + np.arange(P)] = 1.0 / sb
        return J

    bounds = (np.concatenate([lb, np.full(len(latent0), -np.inf)]), np.concatenate([ub, np.full(len(latent0), np.inf)]))
    try:
        res = least_squares(fun, x0, jac=jac, bounds=bounds, method="trf", loss="huber", f_scale=_HUBER,
                            x_scale="jac", tr_solver="exact", max_nfev=max_nfev)
    except (ValueError, np.linalg.LinAlgError):
        return _Fit(names, builder.build({n: start[n] for n in names}), x0, np.inf, np.zeros((1, len(x0))),
                    np.zeros(1), False)
    vals, X, Y, head_z = unpack(res.x)
    cam = builder.build(vals)
    ok = bool(res.status > 0) and bool(np.all(cam.depth(points(X, Y, head_z)) > 0)) and bool(np.isfinite(res.cost))
    return _Fit(names, cam, res.x, float(res.cost), res.jac, res.fun, ok)


def _head_fit(builder: _Builder, names: list[str], start: dict, data: _Data, gait: GaitModel,
              sigma_px: float, priors: list[_Prior]) -> tuple[float, dict]:
    """Quick fit of the camera alone: each foot pixel put on the ground, the head pixel of the
    known height above it predicted; huber loss. Returns (cost, parameter values)."""
    H_eff = data.effective_heights(gait)
    lift = np.column_stack([np.zeros((data.n, 2)), H_eff])
    lb = np.array([_to_u(n, builder.limits[n][0]) for n in names])
    ub = np.array([_to_u(n, builder.limits[n][1]) for n in names])
    u0 = np.clip([_to_u(n, start[n]) for n in names], lb + 1e-9 * (ub - lb), ub - 1e-9 * (ub - lb))

    def fun(u):
        cam = builder.build({n: _from_u(n, u[i]) for i, n in enumerate(names)})
        pred = cam.project(cam.ground_points(data.foot) + lift)
        r = ((pred - data.head) / sigma_px).ravel()
        vals = {n: _from_u(n, u[i]) for i, n in enumerate(names)}
        return np.concatenate([np.where(np.isfinite(r), r, 1e3)] + [p.residuals(vals) for p in priors])

    res = least_squares(fun, u0, bounds=(lb, ub), method="trf", loss="huber", f_scale=_HUBER, x_scale="jac",
                        max_nfev=100)
    return float(res.cost), {n: _from_u(n, res.x[i]) for i, n in enumerate(names)}


# ---------------------------------------------------------------------------------- starts
def _vertical_vanishing_point(data: _Data, size) -> np.ndarray:
    """Least-squares common point of the head-foot lines, homogeneous, in pixel-centred units
    scaled by the image's larger side."""
    c = np.array([(size[0] - 1) / 2, (size[1] - 1) / 2])
    s = float(max(size))
    a = np.c_[(data.foot - c) / s, np.ones(data.n)]
    b = np.c_[(data.head - c) / s, np.ones(data.n)]
    L = np.cross(a, b)
    L /= np.linalg.norm(L[:, :2], axis=1, keepdims=True)
    v = np.linalg.svd(L)[2][-1]
    for _ in range(5):  # a few reweightings against bad marks
        r = np.abs(L @ v)
        scale = max(1.4826 * np.median(r), 1e-9)
        w = 1.0 / np.maximum(1.0, r / (2 * scale))
        v = np.linalg.svd(L * w[:, None])[2][-1]
    return v


def _starts(builder: _Builder, data: _Data, gait: GaitModel, keep: int = 3) -> list[dict]:
    """A sweep of (tilt, focal, roll) consistent with the vertical vanishing point, camera height
    in closed form; the ``keep`` best by head reprojection."""
    size = builder.size
    w, h = size
    c = np.array([builder.values["cx_px"], builder.values["cy_px"]])
    s = float(max(size))
    v = _vertical_vanishing_point(data, size)
    centre = np.array([(w - 1) / 2, (h - 1) / 2])
    down = np.median(data.foot - data.head, axis=0)  # image direction of 'down' along the people
    rolls = [0.0, float(np.degrees(np.arctan2(down[0], down[1])))]
    focal_from_vp = []
    if abs(v[2]) > 1e-12:
        d = centre + s * v[:2] / v[2] - c
        dist = float(np.linalg.norm(d))
        if d[1] > 0 and dist > 1e-6:  # below the centre (it can flip through infinity when nearly parallel)
            focal_from_vp = [dist]
            rolls.append(float(np.degrees(np.arctan2(d[0], d[1]))))
    rolls = sorted({float(np.clip(sign * r, -44.0, 44.0)) for r in rolls for sign in (1.0, -1.0)})
    tilts = [1, 2, 4, 7, 10, 14, 18, 23, 28, 34, 40, 48, 56, 65, 75]
    fovs = [25, 40, 55, 70, 90, 110]
    H_eff = data.effective_heights(gait)
    candidates = []
    for t in tilts:
        focals = [w / 2 / np.tan(np.radians(fv) / 2) for fv in fovs]
        focals += [dist * np.tan(np.radians(t)) for dist in focal_from_vp]
        signs = [1.0, -1.0] if t <= 10 else [1.0]
        lo, hi = builder.limits["focal_px"]
        for f in focals:
            if not lo <= f <= hi:
                continue
            for sgn in signs:
                for r in rolls:
                    vals = {"focal_px": float(f), "pitch_deg": sgn * t, "roll_deg": r, "camera_height_m": 1.0}
                    cam = builder.build(vals)
                    hs = cam.heights(data.head, data.foot)
                    good = np.isfinite(hs) & (hs > 0)
                    if good.mean() < 0.8:
                        continue
                    vals["camera_height_m"] = float(np.clip(np.median(H_eff[good] / hs[good]), 0.31, 199.0))
                    cam = builder.build(vals)
                    g = cam.ground_points(data.foot)
                    pred = cam.project(g + np.c_[np.zeros((data.n, 2)), H_eff])
                    r2 = np.sum((pred - data.head) ** 2, axis=1)
                    r2 = np.where(np.isfinite(r2), r2, 1e6)
                    candidates.append((float(np.sum(np.minimum(r2, 400.0))), vals))
    candidates.sort(key=lambda cv: cv[0])
    chosen = []
    for _, vals in candidates:
        if all(abs(vals["pitch_deg"] - o["pitch_deg"]) > 2.5 or abs(np.log(vals["focal_px"] / o["focal_px"])) > 0.15
               for o in chosen):
            chosen.append(vals)
        if len(chosen) == keep:
            break
    return chosen


# ---------------------------------------------------------------------------------- statistics
def _normal_inverse(J: np.ndarray, cols) -> np.ndarray:
    """Columns ``cols`` of (J^T J)^-1: the covariance of a whitened least-squares fit."""
    cols = np.asarray(cols, dtype=int)
    return np.linalg.pinv(J.T @ J)[:, cols]


def _pixel_sigma(fit: _Fit, n_pix: int, sigma0: float) -> float:
    """Mark noise from the fit's pixel residuals, leverage-corrected, robust (MAD)."""
    J = fit.jac
    lev = np.einsum("ij,jk,ik->i", J[:n_pix], np.linalg.pinv(J.T @ J), J[:n_pix])
    r = fit.residuals[:n_pix] / np.sqrt(np.clip(1.0 - lev, 0.05, 1.0))
    return float(sigma0 * 1.4826 * np.median(np.abs(r)))


def _covariance(fit: _Fit) -> np.ndarray:
    """Covariance of the camera parameters in natural units (the fit's residuals are whitened)."""
    k = len(fit.names)
    cov = _normal_inverse(fit.jac, range(k))[:k]
    d = np.array([_from_u(n, fit.x[i]) if n in _LOG else 1.0 for i, n in enumerate(fit.names)])
    return cov * np.outer(d, d)


def _prior_from_calibration(calibration: Calibration) -> _Prior | None:
    """The calibration's parameter covariance as a Gaussian prior around its camera, or None."""
    from .points import calibration_covariance

    found = calibration_covariance(calibration)
    if found is None:
        return None
    names, cov = found
    scale = np.sqrt(np.clip(np.diag(cov), 1e-300, None))
    corr = cov / np.outer(scale, scale)
    try:
        L = np.linalg.cholesky(corr + 1e-9 * np.eye(len(names))) * scale[:, None]
    except np.linalg.LinAlgError:
        raise UserError("the calibration's camera_report.covariance is not positive definite") from None
    values = camera_parameters(calibration.camera)
    return _Prior(list(names), np.array([values[n] for n in names]), np.linalg.inv(L))


def fit_people(table: PointTable, calibration: Calibration, gait: GaitModel, sigma_px: float) -> dict | None:
    """Standing heights of people of unknown height, jointly with the camera: the calibration's
    parameter covariance is the camera's prior and the people's head-foot pairs add to it (their
    lines meet at the vertical vanishing point, each one's constant height fixes the horizon; the
    metric scale still comes from the calibration). Up to ``_POOL_MAX_PAIRS`` pairs all people
    refine one camera together; beyond, each person refines it alone (from at most that many of
    their pairs, evenly spread). None when the calibration has no covariance or a fit fails; else
    ``{"pooled", "cameras", "height_m", "sigma_m"}`` per person in ``table.people()`` order."""
    prior = _prior_from_calibration(calibration)
    if prior is None:
        return None
    people = table.people()
    groups = [people] if len(table) <= _POOL_MAX_PAIRS else [[p] for p in people]
    builder = _Builder(calibration.camera)
    names = list(prior.names)
    out = {"pooled": len(groups) == 1 and len(people) > 1, "cameras": [], "height_m": [], "sigma_m": []}
    for group in groups:
        rows = np.flatnonzero(np.isin(table.person, group))
        if len(rows) > _POOL_MAX_PAIRS:
            rows = rows[np.round(np.linspace(0, len(rows) - 1, _POOL_MAX_PAIRS)).astype(int)]
        data = _Data.from_table(table.subset(rows), known=False)
        fit = _bundle(builder, names, dict(builder.values), data, gait, sigma_px, [prior])
        if not fit.ok:
            return None
        o_h = len(names) + 3 * data.n + data.n_people
        cols = np.arange(o_h, len(fit.x))
        var = _normal_inverse(fit.jac, cols)[cols, np.arange(len(cols))]
        out["cameras"] += [fit.camera] * len(group)
        out["height_m"] += fit.x[o_h:].tolist()
        out["sigma_m"] += np.sqrt(np.clip(var, 0, None)).tolist()
    return out


# ---------------------------------------------------------------------------------- checks
def _check_spread(data: _Data, sigma_px: float) -> None:
    if data.n < MIN_PAIRS:
        raise UserError(f"need at least {MIN_PAIRS} head/foot pairs of people of known height to fit the camera, got {data.n}")
    length = np.linalg.norm(data.head - data.foot, axis=1)
    per_m = length / data.H
    ratio = per_m.max() / per_m.min()
    if ratio < 1.08 or length.max() - length.min() < 8 * sigma_px:
        raise UserError(f"all walker pairs are at about one distance from the camera (image heights "
                        f"{length.min():.0f}-{length.max():.0f} px): the camera cannot be fixed; mark the "
                        "person both near and far")


def _at_limit(fit: _Fit, limits: dict) -> str | None:
    """The first fitted parameter that ended on its bound, or None."""
    values = camera_parameters(fit.camera)
    for n in fit.names:
        lo, hi = limits[n]
        if min(values[n] - lo, hi - values[n]) < 1e-4 * (hi - lo):
            return n
    return None


def _check_fit(fit: _Fit, cov: np.ndarray, limits: dict) -> list[str]:
    warnings = []
    sig = np.sqrt(np.clip(np.diag(cov), 0, None))
    vals = camera_parameters(fit.camera)
    rel = {n: sig[i] / vals[n] for i, n in enumerate(fit.names) if n in _LOG}
    ang = {n: sig[i] for i, n in enumerate(fit.names) if n in ("pitch_deg", "roll_deg")}
    stuck = _at_limit(fit, limits)
    if stuck is not None:
        lo, hi = limits[stuck]
        raise UserError(f"the walker points cannot fix the camera: its {stuck} ran to the limit "
                        f"{lo if vals[stuck] - lo < hi - vals[stuck] else hi:g}; check the points and the image size")
    if rel["focal_px"] > 0.5 or rel["camera_height_m"] > 0.3 or ang["pitch_deg"] > 15 or ang["roll_deg"] > 15:
        raise UserError(f"the walker points cannot fix the camera (focal length +-{100 * rel['focal_px']:.0f} %, "
                        f"tilt +-{ang['pitch_deg']:.1f} deg, height +-{100 * rel['camera_height_m']:.0f} %): mark the "
                        "walkers at more distances and across more of the image")
    if rel["focal_px"] > 0.15 or ang["pitch_deg"] > 4 or rel["camera_height_m"] > 0.08:
        warnings.append(f"the camera is weakly determined (focal length +-{100 * rel['focal_px']:.0f} %, tilt "
                        f"+-{ang['pitch_deg']:.1f} deg, height +-{100 * rel['camera_height_m']:.0f} %): heights far "
                        "from the walkers' path are less certain")
    return warnings


def _prefer_above_heads(best: _Fit, builder: _Builder, names, starts, data: _Data, gait: GaitModel, sigma: float,
                        priors) -> tuple[_Fit, _Builder, list[str]]:
    """Walkers seen over a narrow range of distances fit a camera below head height (the horizon
    through their bodies) about as well as the true one above them. Surveillance cameras hang
    above heads: prefer that mode unless the data are decisive (chi-square gain > 25), and refuse
    when neither is clearly better."""
    tallest = float(np.nanmax(data.person_height))
    floor = tallest + _ABOVE_HEADS_M
    if best.camera.height_m >= floor:
        return best, builder, []
    above = builder.limited(camera_height_m=(floor, builder.limits["camera_height_m"][1]))
    lifted = [{**s, "camera_height_m": max(s["camera_height_m"], floor * 1.2)} for s in starts]
    quick = min((_head_fit(above, names, s, data, gait, sigma, priors) for s in lifted), key=lambda cv: cv[0])
    alt = _bundle(above, names, quick[1], data, gait, sigma, priors)
    gain = 2 * (alt.cost - best.cost)
    interior = alt.ok and alt.camera.height_m > floor + 0.1
    if gain > _BELOW_HEADS_EVIDENCE:
        return best, builder, [f"the camera is {best.camera.height_m:.2f} m high, below the walkers' heads: the points "
                               "say so clearly; if it hangs higher, check the points and the image size"]
    if interior:
        return alt, above, [f"a camera below the walkers' heads ({best.camera.height_m:.2f} m) fits about as well "
                            f"(chi-square {gain:+.1f}); the one above their heads was taken"]
    raise UserError("the walker points cannot fix the camera: one below the walkers' heads and one above fit them "
                    "about equally; mark the walkers over a wider range of distances (near and far)")


# ---------------------------------------------------------------------------------- API
def _camera_priors(spec: dict, size) -> list[_Prior]:
    out = []
    for name, (mean, sigma) in spec.items():
        if name not in PARAMETERS:
            raise ValueError(f"unknown camera parameter in priors: {name}")
        if name == "focal_px" and mean is None:  # the default: a 65 deg horizontal field of view
            mean = size[0] / 2 / np.tan(np.radians(32.5))
        log = (name,) if name in _LOG else ()
        m = np.log(mean) if log else mean
        out.append(_Prior([name], np.array([m]), np.array([[1.0 / sigma]]), log))
    return out


def fit_walkers(table: PointTable, image_size: tuple[int, int], base: Calibration | None = None,
                gait: GaitModel | None = None, camera_priors: dict | None = None) -> tuple[Camera, dict]:
    """The camera fitted to walkers of known height, and its ``camera_report``. Pure; raises
    :class:`UserError` when the points cannot fix the camera.

    ``camera_priors``: optional Gaussian priors ``{name: (mean, sigma)}`` on :data:`PARAMETERS`
    (``focal_px`` and ``camera_height_m`` on the log scale: sigma of the logarithm; a ``focal_px``
    mean of None means a 65 deg field of view). None by default: the walkers alone decide."""
    gait = GaitModel() if gait is None else gait
    if table.height_m is None:
        raise UserError("walker points need the known height_m of each person")
    size = (int(image_size[0]), int(image_size[1]))
    data = _Data.from_table(table, known=True)
    sigma0 = DEFAULT_MARK_NOISE_PX
    _check_spread(data, sigma0)
    prior, warnings = None, []
    priors = _camera_priors(DEFAULT_PRIORS if camera_priors is None else camera_priors, size)
    if base is not None:
        if base.camera is None:
            raise UserError("the base calibration has no metric camera to combine the walkers with")
        if tuple(base.camera.image_size) != size:
            raise UserError(f"the base calibration is for {base.camera.image_size[0]}x{base.camera.image_size[1]} "
                            f"images, the walkers for {size[0]}x{size[1]}")
        builder = _Builder(base.camera)
        prior = _prior_from_calibration(base)
        names = list(CORE) + [n for n in (prior.names if prior else []) if n not in CORE]
        priors = [prior] if prior is not None else []
        if prior is None:
            warnings.append("the base calibration has no parameter covariance: it serves as the starting point "
                            "and for principal point and distortion only")
        starts = [dict(builder.values)] + _starts(builder, data, gait, keep=2)
    else:
        f0 = size[0] / 2 / np.tan(np.radians(30))
        builder = _Builder(Camera.from_pose(size, f0, 3.0, 15.0))
        names = list(CORE)
        starts = _starts(builder, data, gait)
    if not starts:
        raise UserError("the walker points fit no camera looking at the ground: check that head and foot "
                        "columns are not swapped and the image size is right")

    quick = sorted((_head_fit(builder, names, s, data, gait, sigma0, priors) for s in starts), key=lambda cv: cv[0])
    best = _bundle(builder, names, quick[0][1], data, gait, sigma0, priors)
    if not np.isfinite(best.cost):
        raise UserError("the camera fit failed on these walker points: check the points and the image size")
    n_pix = 4 * data.n
    sigma = float(np.clip(_pixel_sigma(best, n_pix, sigma0), 0.2, 20.0))
    start = camera_parameters(best.camera)
    best = _bundle(builder, names, start, data, gait, sigma, priors, latent0=best.x[len(names):])
    if base is None:
        best, builder, note = _prefer_above_heads(best, builder, names, starts, data, gait, sigma, priors)
        warnings += note
    bic, chosen = {"core": 2 * best.cost + len(names) * np.log(n_pix)}, "core"
    if base is None:
        best, bic, chosen = _try_extensions(best, builder, names, data, gait, sigma, priors, bic)
    cov = _covariance(best)
    warnings += _check_fit(best, cov, builder.limits)
    view = view_height_sigma(best.camera, best.names, cov, float(np.nanmean(data.person_height)))
    warnings += _check_view(view)
    return best.camera, _report(best, cov, data, table, gait, sigma, bic, chosen, prior is not None, warnings,
                                view)


def _try_extensions(best: _Fit, builder: _Builder, names, data: _Data, gait: GaitModel, sigma: float, priors,
                    bic: dict) -> tuple[_Fit, dict, str]:
    """Free k1 or cx in turn (keeping to the chosen above/below-heads mode and a principal point
    within 10 % of the width of the centre); keep the best if BIC gains more than ``_BIC_GAIN``."""
    floor = float(np.nanmax(data.person_height)) + _ABOVE_HEADS_M
    w = builder.size[0]
    trials = builder.limited(cx_px=((w - 1) / 2 - 0.1 * w, (w - 1) / 2 + 0.1 * w))
    if best.camera.height_m >= floor:
        trials = trials.limited(camera_height_m=(floor, builder.limits["camera_height_m"][1]))
    n_pix = 4 * data.n
    chosen, chosen_fit = "core", best
    for ext, ext_names in EXTENSIONS.items():
        trial = _bundle(trials, names + list(ext_names), camera_parameters(best.camera), data, gait, sigma, priors,
                        latent0=best.x[len(names):], max_nfev=60)
        if not trial.ok or _at_limit(trial, trials.limits):
            continue
        bic[ext] = 2 * trial.cost + len(trial.names) * np.log(n_pix)
        if bic[ext] < bic[chosen] - _BIC_GAIN:
            chosen, chosen_fit = ext, trial
    return chosen_fit, bic, chosen


def _check_view(view: dict | None) -> list[str]:
    if view is not None and view["median_m"] > _VIEW_SIGMA_REFUSE_M:
        raise UserError(f"the walker points fix the camera too loosely: heights across the view would be uncertain "
                        f"by +-{100 * view['median_m']:.0f} cm (1 sigma, median); mark the walkers over more of the "
                        "ground, near and far")
    if view is not None and view["median_m"] > _VIEW_SIGMA_WARN_M:
        return [f"across the view this calibration measures heights to +-{100 * view['median_m']:.1f} cm "
                f"(1 sigma, median; up to {100 * view['max_m']:.1f} cm): mark the walkers over more of the ground"]
    return []


def view_height_sigma(camera: Camera, names, cov: np.ndarray, height_m: float = 1.75) -> dict | None:
    """How well the calibration measures a person of ``height_m`` across the view: the 1-sigma of
    their height from the parameter covariance at a 7 x 7 grid of foot positions where they would
    be wholly in the image and at least a tenth of its height tall (smaller people are not marked).
    ``{"median_m", "max_m", "n_positions"}`` or None if none fits."""
    from .points import height_gradients

    w, h = camera.image_size
    fx, fy = np.meshgrid(np.linspace(0.08, 0.92, 7) * w, np.linspace(0.25, 0.97, 7) * h)
    foot = np.c_[fx.ravel(), fy.ravel()]
    ground = camera.ground_points(foot)
    ok = np.isfinite(ground[:, 0])
    if not np.any(ok):
        return None
    head = camera.project(ground[ok] + np.array([0.0, 0.0, height_m]))
    inside = (head[:, 0] >= 0) & (head[:, 0] < w) & (head[:, 1] >= 0) & (head[:, 1] < foot[ok, 1] - 0.1 * h)
    if not np.any(inside):
        return None
    G = height_gradients(camera, names, head[inside], foot[ok][inside], cov)
    sig = np.sqrt(np.clip(np.einsum("ij,jk,ik->i", G, cov, G), 0, None))
    return {"median_m": float(np.median(sig)), "max_m": float(np.max(sig)), "n_positions": int(inside.sum())}


def _report(fit: _Fit, cov, data: _Data, table: PointTable, gait: GaitModel, sigma: float, bic: dict,
            chosen: str, used_prior: bool, warnings: list[str], view: dict | None) -> dict:
    N, k = data.n, len(fit.names)
    cam = fit.camera
    vals = camera_parameters(cam)
    r = fit.residuals[:4 * N].reshape(2, N, 2) * sigma  # foot, head (px)
    foot_r, head_r = np.linalg.norm(r[0], axis=1), np.linalg.norm(r[1], axis=1)
    both = np.r_[foot_r, head_r]
    heights = cam.heights(table.head, table.foot)
    outlier = np.maximum(foot_r, head_r) > 3.5 * sigma * np.sqrt(2)
    X, Y = fit.x[k:k + N], fit.x[k + N:k + 2 * N]
    dist = np.hypot(X - cam.center[0], Y - cam.center[1])
    b = fit.x[k + 3 * N:k + 3 * N + data.n_people]
    cols = np.arange(k + 3 * N, k + 3 * N + data.n_people)
    b_sig = np.sqrt(np.clip(_normal_inverse(fit.jac, cols)[cols, np.arange(len(cols))], 0, None))
    return {
        "method": "walkers-bundle",
        "parameters": list(fit.names),
        "solved": vals,
        "values": [vals[n] for n in fit.names],
        "covariance": cov.tolist(),
        "sigmas": {n: float(np.sqrt(max(cov[i, i], 0.0))) for i, n in enumerate(fit.names)},
        "mark_noise_px": sigma,
        "residuals_px": {"rms": float(np.sqrt(np.mean(both**2))), "median": float(np.median(both)),
                         "p95": float(np.percentile(both, 95)), "max": float(both.max())},
        "per_pair": [{"person": str(table.person[i]), "frame": int(table.frame[i]), "line": int(table.line[i]),
                      "head_residual_px": float(head_r[i]), "foot_residual_px": float(foot_r[i]),
                      "height_m": float(heights[i]), "known_height_m": float(data.H[i]),
                      "distance_m": float(dist[i]), "outlier": bool(outlier[i])} for i in range(N)],
        "n_pairs": N,
        "n_outliers": int(outlier.sum()),
        "gait": gait.to_dict(),
        "walker_dip_m": {p: {"mean": float(b[j]), "sigma": float(b_sig[j])} for j, p in enumerate(table.people())},
        "ground_range_m": [float(dist.min()), float(dist.max())],
        "model_selection": {"criterion": "BIC", "required_gain": _BIC_GAIN,
                            "bic": {m: float(v) for m, v in bic.items()}, "chosen": chosen},
        "base_prior": used_prior,
        "view_height_sigma": view,
        "warnings": warnings,
    }


def calibrate_from_walkers(csv_path: str, image_size: tuple[int, int], base: Calibration | None = None,
                           gait: GaitModel | None = None) -> Calibration:
    """WALKERS.csv -> :class:`Calibration` with the fitted camera (``source.kind == "walkers"``).

    With ``base`` (a marker calibration with a camera) the walkers refine it: the base camera is a
    start and, if its ``camera_report`` has a covariance, a Gaussian prior (a joint estimate); the
    base's marker observations and function rules are kept."""
    if image_size is None:
        raise UserError("--walkers needs --image-size WIDTHxHEIGHT (the frames the points were marked on)")
    table = read_points_csv(csv_path, need_height=True, image_size=image_size)
    camera, report = fit_walkers(table, image_size, base=base, gait=gait)
    people = [{"id": p, "height_m": float(table.height_m[table.person == p][0]),
               "n_pairs": int(np.sum(table.person == p))} for p in table.people()]
    source = {"kind": "walkers", "walkers_csv": str(csv_path), "n_pairs": len(table), "people": people,
              "base": base.source if base is not None else None}
    if base is None:
        return Calibration(image_size=tuple(image_size), source=source, camera=camera, camera_report=report)
    return Calibration(image_size=tuple(image_size), source=source, marker=base.marker,
                       observations=base.observations, rules=base.rules, chosen_rule=base.chosen_rule,
                       valid_range_px=base.valid_range_px, camera=camera, camera_report=report)
