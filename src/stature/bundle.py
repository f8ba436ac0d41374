"""The metric camera from a marker's corners over many frames: one bundle adjustment. Pure, no I/O.

Model. World frame Z up, ground Z = 0, metres. Gauge: the camera centre is above the origin and
its yaw is 0 (it looks along +Y). Global unknowns: focal length (fx = fy), principal point (only
when the data pins it down, see :func:`solve_camera`), radial distortion k1, k2, pitch, roll and
the camera's height. Per frame: the board's yaw and its ground position (X, Y). The marker is
either upright on a board (its lower edge ``margin_m`` above the ground) or flat on the floor.

Corners are in image order TL, TR, BR, BL (see :func:`stature.markers.order_corners`).

Uncertainty. The covariance of the solved parameters is ``sigma^2 (J^T J)^-1`` with ``sigma`` the
residual RMS (per coordinate, with the degrees of freedom removed); the block of the global
parameters is stored in the report in the format shared with :mod:`stature.walkers` (names
``focal_px, cx_px, cy_px, k1, k2, pitch_deg, roll_deg, camera_height_m``; ``stature.points``
propagates it into height intervals with :meth:`stature.camera.Camera.with_parameters`).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from .camera import PARAMETER_NAMES, Camera, rotation_from_angles

GLOBAL_NAMES = PARAMETER_NAMES


# ---------------------------------------------------------------------------------- geometry
def marker_corners_local(size_m: float, margin_m: float, on_floor: bool) -> np.ndarray:
    """The marker's four corners (TL, TR, BR, BL as the camera sees them) in the board's frame:
    a board at yaw 0 stands at the origin facing a camera that looks along +Y."""
    s = size_m / 2.0
    if on_floor:
        return np.array([[-s, s, 0.0], [s, s, 0.0], [s, -s, 0.0], [-s, -s, 0.0]])
    lo, hi = margin_m, margin_m + size_m
    return np.array([[-s, 0.0, hi], [s, 0.0, hi], [s, 0.0, lo], [-s, 0.0, lo]])


def board_corners_world(local: np.ndarray, yaw: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """(N, 4, 3) world corners of boards turned by ``yaw`` (radians, about Z) standing at ``xy``."""
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    X = c * local[None, :, 0] - s * local[None, :, 1] + xy[:, None, 0]
    Y = s * local[None, :, 0] + c * local[None, :, 1] + xy[:, None, 1]
    Z = np.broadcast_to(local[None, :, 2], X.shape)
    return np.stack([X, Y, Z], axis=-1)


def project_points(points: np.ndarray, K: np.ndarray, dist: np.ndarray, R: np.ndarray,
                   center: np.ndarray) -> np.ndarray:
    """OpenCV's pinhole + (k1, k2, p1, p2, k3) projection of world points (..., 3) -> (..., 2)."""
    pc = (points - center) @ R.T
    z = np.maximum(pc[..., 2], 1e-6)
    x, y = pc[..., 0] / z, pc[..., 1] / z
    k1, k2, p1, p2, k3 = dist
    r2 = x * x + y * y
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    u = K[0, 0] * xd + K[0, 1] * yd + K[0, 2]
    v = K[1, 1] * yd + K[1, 2]
    return np.stack([u, v], axis=-1)


# ---------------------------------------------------------------------------------- the model
class _Model:
    """Packs/unpacks the parameter vector: free globals first, then (yaw, X, Y) per frame."""

    def __init__(self, image_size, local, free: tuple[str, ...], fixed: dict, K_fixed=None, dist_fixed=None):
        self.image_size = image_size
        self.local = local
        self.free = tuple(free)
        self.fixed = dict(fixed)
        self.K_fixed = K_fixed
        self.dist_fixed = dist_fixed

    def globals_of(self, x: np.ndarray) -> dict:
        g = dict(self.fixed)
        g.update(zip(self.free, x[: len(self.free)]))
        return g

    def frames_of(self, x: np.ndarray) -> np.ndarray:
        return x[len(self.free):].reshape(-1, 3)

    def pack(self, g: dict, frames: np.ndarray) -> np.ndarray:
        return np.r_[[g[n] for n in self.free], np.asarray(frames, float).ravel()]

    def intrinsics(self, g: dict) -> tuple[np.ndarray, np.ndarray]:
        if self.K_fixed is not None:
            return self.K_fixed, self.dist_fixed
        f = g["focal_px"]
        K = np.array([[f, 0, g["cx_px"]], [0, f, g["cy_px"]], [0, 0, 1.0]])
        return K, np.array([g["k1"], g["k2"], 0.0, 0.0, 0.0])

    def project(self, g: dict, frames: np.ndarray) -> np.ndarray:
        K, dist = self.intrinsics(g)
        R = rotation_from_angles(g["pitch_deg"], g["roll_deg"], 0.0)
        C = np.array([0.0, 0.0, g["camera_height_m"]])
        world = board_corners_world(self.local, frames[:, 0], frames[:, 1:3])
        return project_points(world, K, dist, R, C)

    def residuals(self, x: np.ndarray, corners: np.ndarray) -> np.ndarray:
        return (self.project(self.globals_of(x), self.frames_of(x)) - corners).ravel()

    def jacobian(self, x: np.ndarray, corners: np.ndarray) -> np.ndarray:
        """Central differences, dense: each global alone, each per-frame slot for all frames at once
        (a frame's residuals depend only on its own board pose)."""
        G, n = len(self.free), len(corners)
        J = np.zeros((8 * n, x.size))
        rows = np.arange(8 * n).reshape(n, 8)
        for j in range(G):
            h = 1e-6 * max(1.0, abs(x[j]))
            xp, xm = x.copy(), x.copy()
            xp[j] += h
            xm[j] -= h
            J[:, j] = (self.residuals(xp, corners) - self.residuals(xm, corners)) / (2 * h)
        for k in range(3):
            cols = G + 3 * np.arange(n) + k
            h = 1e-6 * np.maximum(1.0, np.abs(x[cols]))
            xp, xm = x.copy(), x.copy()
            xp[cols] += h
            xm[cols] -= h
            diff = (self.residuals(xp, corners) - self.residuals(xm, corners)).reshape(n, 8) / (2 * h[:, None])
            J[rows, cols[:, None]] = diff
        return J

    def camera(self, g: dict) -> Camera:
        K, dist = self.intrinsics(g)
        R = rotation_from_angles(g["pitch_deg"], g["roll_deg"], 0.0)
        C = np.array([0.0, 0.0, g["camera_height_m"]])
        import cv2

        return Camera(self.image_size, K, dist, cv2.Rodrigues(R)[0].ravel(), -R @ C)


# ---------------------------------------------------------------------------------- initialisation
def _undistort(corners: np.ndarray, K: np.ndarray, dist: np.ndarray) -> np.ndarray:
    if not np.any(dist):
        return corners
    cam = Camera((1, 1), K, dist, np.zeros(3), np.array([0, 0, 1.0]))
    return cam.undistort_pixels(corners.reshape(-1, 2)).reshape(corners.shape)


def _vertical_vanishing_point(corners: np.ndarray) -> np.ndarray:
    """Least-squares common point (homogeneous) of the markers' vertical edges (TL-BL, TR-BR)."""
    top = np.concatenate([corners[:, 0], corners[:, 1]])
    bottom = np.concatenate([corners[:, 3], corners[:, 2]])
    lines = np.cross(np.c_[top, np.ones(len(top))], np.c_[bottom, np.ones(len(bottom))])
    lines /= np.linalg.norm(lines[:, :2], axis=1, keepdims=True)
    return np.linalg.svd(lines)[2][-1]


def _angles_from_up(up_cam: np.ndarray) -> tuple[float, float]:
    """(pitch, roll) in degrees of a camera that sees world 'up' as ``up_cam`` (camera frame)."""
    up = up_cam / np.linalg.norm(up_cam)
    if up[1] > 0:
        up = -up
    pitch = np.degrees(np.arcsin(np.clip(-up[2], -1, 1)))
    roll = np.degrees(np.arctan2(up[0], -up[1]))
    return float(pitch), float(roll)


def _up_from_floor_markers(corners: np.ndarray, K: np.ndarray, local: np.ndarray) -> np.ndarray:
    """Consensus floor normal (camera frame) of per-frame IPPE poses of markers on the floor."""
    import cv2

    candidates = []
    for c in corners:
        ok, rvecs, _, _ = cv2.solvePnPGeneric(local.astype(np.float64), c.astype(np.float64), K, None,
                                              flags=cv2.SOLVEPNP_IPPE_SQUARE)
        if ok:
            candidates.append([cv2.Rodrigues(r)[0][:, 2] for r in rvecs])
    if not candidates:
        return np.array([0.0, -1.0, 0.0])
    consensus = np.median([n for pair in candidates for n in pair], axis=0)
    for _ in range(3):
        chosen = [max(pair, key=lambda n: float(n @ consensus)) for pair in candidates]
        consensus = np.mean(chosen, axis=0)
    return consensus / np.linalg.norm(consensus)


def _initial_frames(model: _Model, g: dict, corners_und: np.ndarray, size_m: float, margin_m: float,
                    on_floor: bool) -> tuple[dict, np.ndarray]:
    """Camera height and per-frame board poses for given intrinsics, pitch and roll."""
    K, _ = model.intrinsics(g)
    g = dict(g)
    unit = model.camera({**g, "camera_height_m": 1.0, "k1": 0.0, "k2": 0.0})
    unit = Camera(unit.image_size, K, np.zeros(5), unit.rvec, unit.tvec)
    if on_floor:
        center_px = corners_und.mean(axis=1)
        # scale: the marker's side on the ground plane seen from a unit-height camera
        g1 = unit.ground_points(corners_und.reshape(-1, 2)).reshape(-1, 4, 3)
        side = np.linalg.norm(np.roll(g1, -1, axis=1) - g1, axis=2).mean(axis=1)
        side = side[np.isfinite(side) & (side > 0)]
        H = float(np.median(size_m / side)) if len(side) else np.nan
        g["camera_height_m"] = H if np.isfinite(H) and H > 0 else 1.5
        cam = Camera(unit.image_size, K, np.zeros(5), *_pose_at_height(unit, g["camera_height_m"]))
        centre = cam.ground_points(center_px)
        edge = cam.ground_points(corners_und[:, 1]) - cam.ground_points(corners_und[:, 0])
        yaw = np.arctan2(edge[:, 1], edge[:, 0])
        xy = centre[:, :2]
    else:
        top = corners_und[:, :2].mean(axis=1)
        bottom = corners_und[:, 2:].mean(axis=1)
        seen = unit.heights(top, bottom)  # marker height for a camera 1 m above the plane Z = margin
        H = float(np.nanmedian(margin_m + size_m / seen[seen > 0])) if np.any(seen > 0) else np.nan
        g["camera_height_m"] = H if np.isfinite(H) and H > margin_m else margin_m + 1.5
        cam = Camera(unit.image_size, K, np.zeros(5), *_pose_at_height(unit, g["camera_height_m"]))
        xy = cam.ground_points(bottom, z=margin_m)[:, :2]
        yaw = np.arctan2(-xy[:, 0], xy[:, 1])
    bad = ~np.all(np.isfinite(xy), axis=1)
    if np.any(bad):
        xy[bad] = np.nanmedian(xy, axis=0) if np.any(~bad) else (0.0, 3.0)
        yaw[bad] = 0.0
    return g, np.c_[yaw, xy]


def _pose_at_height(unit: Camera, height: float) -> tuple[np.ndarray, np.ndarray]:
    R = unit.R
    return unit.rvec, -R @ np.array([0.0, 0.0, height])


def _initialise(model: _Model, corners: np.ndarray, size_m, margin_m, on_floor, focal_grid):
    """Best starting point over a focal-length scan: pitch/roll from the vertical vanishing point
    (upright boards) or IPPE floor normals (on the floor), camera height from the marker's size."""
    w, h = model.image_size
    starts = []
    for f in focal_grid:
        g = dict(model.fixed)
        g.update({"focal_px": f, "cx_px": g.get("cx_px", (w - 1) / 2), "cy_px": g.get("cy_px", (h - 1) / 2),
                  "k1": 0.0, "k2": 0.0, "pitch_deg": 0.0, "roll_deg": 0.0, "camera_height_m": 1.5})
        K, dist = model.intrinsics(g)
        und = _undistort(corners, K, dist)
        if on_floor:
            up = _up_from_floor_markers(und, K, model.local)
        else:
            up = np.linalg.solve(K, _vertical_vanishing_point(und))
        g["pitch_deg"], g["roll_deg"] = _angles_from_up(up)
        g, frames = _initial_frames(model, g, und, size_m, margin_m, on_floor)
        x = model.pack(g, frames)
        cost = float(np.nanmean(np.square(model.residuals(x, corners))))
        starts.append((cost if np.isfinite(cost) else np.inf, x))
    starts.sort(key=lambda s: s[0])
    return [x for _, x in starts[:2]]


# ---------------------------------------------------------------------------------- solving
def _solve(model: _Model, x0: np.ndarray, corners: np.ndarray):
    return least_squares(model.residuals, x0, jac=model.jacobian, args=(corners,), method="lm",
                         x_scale="jac", xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=100)


def _fit(model: _Model, starts, corners):
    best = None
    for x0 in starts:
        sol = _solve(model, x0, corners)
        if best is None or sol.cost < best.cost:
            best = sol
    return best


def _covariance(sol, n_free_globals: int) -> tuple[np.ndarray, float]:
    """Covariance of the global parameters, ``sigma^2 (J^T J)^-1`` restricted to them, by the Schur
    complement of the per-frame 3x3 blocks (small batched algebra: fast, and no big BLAS calls)."""
    J = np.asarray(sol.jac)
    G = n_free_globals
    n = (J.shape[1] - G) // 3
    dof = max(1, J.shape[0] - J.shape[1])
    s2 = 2.0 * sol.cost / dof
    Jg = J[:, :G].reshape(n, 8, G)
    Jf = np.stack([J[8 * i: 8 * i + 8, G + 3 * i: G + 3 * i + 3] for i in range(n)])  # (n, 8, 3)
    U = np.einsum("nrg,nrh->gh", Jg, Jg)
    W = np.einsum("nrg,nrk->ngk", Jg, Jf)
    V = np.einsum("nrk,nrl->nkl", Jf, Jf)
    V_inv = np.linalg.pinv(V, rcond=1e-12)
    S = U - np.einsum("ngk,nkl,nhl->gh", W, V_inv, W)
    cov = np.linalg.pinv(S, rcond=1e-12) * s2
    return cov, float(np.sqrt(s2))


def _extend(model: _Model, x: np.ndarray, extra: tuple[str, ...], values: dict) -> tuple[_Model, np.ndarray]:
    free = model.free + extra
    fixed = {k: v for k, v in model.fixed.items() if k not in extra}
    bigger = _Model(model.image_size, model.local, free, fixed, model.K_fixed, model.dist_fixed)
    g = model.globals_of(x)
    g.update(values)
    return bigger, bigger.pack(g, model.frames_of(x))


def solve_camera(corners, image_size, size_m: float, margin_m: float = 0.0, on_floor: bool = False,
                 intrinsics: tuple[np.ndarray, np.ndarray] | None = None,
                 principal_point: str = "auto", max_frames: int = 60) -> tuple[Camera, dict]:
    """Bundle-adjust a camera to marker corners ``(N, 4, 2)`` (TL, TR, BR, BL) seen in N frames.

    ``intrinsics = (K, dist)`` fixes the lens; otherwise focal length, k1 and k2 are solved and the
    principal point too when ``principal_point`` is ``"free"``, or ``"auto"`` and freeing it
    lowers the residual significantly (chi-square test, p < 0.001) and it comes out well determined.
    At most ``max_frames`` frames, evenly spread over the sequence, enter the adjustment (neighbouring
    video frames repeat each other; the dense solver grows with the cube of the frame count).
    Returns the camera and a report (residuals, parameters with 1-sigma, covariance, warnings)."""
    corners = np.asarray(corners, dtype=float).reshape(-1, 4, 2)
    n_given = len(corners)
    chosen = np.unique(np.linspace(0, n_given - 1, min(n_given, max_frames)).round().astype(int))
    corners = corners[chosen]
    if len(corners) < 3:
        raise ValueError(f"need marker corners in at least 3 frames, got {len(corners)}")
    w, h = image_size
    local = marker_corners_local(size_m, margin_m, on_floor)
    if intrinsics is not None:
        K = np.asarray(intrinsics[0], float).reshape(3, 3)
        dist = np.zeros(5)
        given = np.asarray(intrinsics[1], float).ravel()
        dist[: min(5, given.size)] = given[:5]
        model = _Model(image_size, local, ("pitch_deg", "roll_deg", "camera_height_m"), {}, K, dist)
        focal_grid = [float(K[0, 0])]
    else:
        fixed = {"cx_px": (w - 1) / 2.0, "cy_px": (h - 1) / 2.0}
        model = _Model(image_size, local, ("focal_px", "k1", "k2", "pitch_deg", "roll_deg", "camera_height_m"), fixed)
        focal_grid = np.geomspace(0.3, 4.0, 25) * max(w, h)
    starts = _initialise(model, corners, size_m, margin_m, on_floor, focal_grid)
    sol = _fit(model, starts, corners)

    # drop frames that do not fit (misdetections), then refit once
    per_frame = np.sqrt(np.mean(np.square(sol.fun.reshape(-1, 8)), axis=1))
    limit = max(4.0 * np.median(per_frame), 1.0)
    keep = per_frame <= limit
    if keep.sum() < 3:
        keep[:] = True
    if not np.all(keep):
        x_keep = np.r_[sol.x[: len(model.free)], model.frames_of(sol.x)[keep].ravel()]
        sol = _solve(model, x_keep, corners[keep])
    corners_used = corners[keep]

    pp_freed = False
    if intrinsics is None and principal_point in ("auto", "free"):
        g = model.globals_of(sol.x)
        bigger, xb = _extend(model, sol.x, ("cx_px", "cy_px"), {})
        sol_pp = _solve(bigger, xb, corners_used)
        cov_pp, sig_pp = _covariance(sol_pp, len(bigger.free))
        s_cx, s_cy = np.sqrt(np.diag(cov_pp))[[bigger.free.index("cx_px"), bigger.free.index("cy_px")]]
        sigma2 = 2 * sol_pp.cost / max(1, sol_pp.fun.size - sol_pp.x.size)
        significant = 2 * (sol.cost - sol_pp.cost) / sigma2 > -2 * np.log(0.001)  # chi-square, 2 dof, p = 0.001
        well_determined = max(s_cx, s_cy) < 0.02 * max(w, h)
        if principal_point == "free" or (significant and well_determined):
            model, sol, pp_freed = bigger, sol_pp, True

    cov, sigma = _covariance(sol, len(model.free))
    g = model.globals_of(sol.x)
    camera = model.camera(g)
    resid = sol.fun.reshape(-1, 4, 2)
    err = np.linalg.norm(resid, axis=2)
    sig = dict(zip(model.free, np.sqrt(np.clip(np.diag(cov), 0, None)).tolist()))
    report = {
        "method": "bundle-adjustment",
        "marker_on_floor": bool(on_floor),
        "n_frames": int(n_given),
        "frames_adjusted": chosen[keep].tolist(),
        "frames_rejected": chosen[~keep].tolist(),
        "residual_rms_px": float(np.sqrt(np.mean(np.square(sol.fun)))),
        "residual_max_px": float(err.max()),
        "residual_sigma_px": sigma,
        "frame_residual_rms_px": np.sqrt(np.mean(np.square(err), axis=1)).tolist(),
        # the covariance format shared with the walker calibration (stature.walkers, stature.points)
        "parameters": list(model.free),
        "values": [float(g[n]) for n in model.free],
        "covariance": cov.tolist(),
        "sigmas": {n: float(sig[n]) for n in model.free},
        "solved": {n: float(g[n]) for n in GLOBAL_NAMES if n in g},
        "principal_point_solved": pp_freed,
        "intrinsics_fixed": intrinsics is not None,
        "boards": {"yaw_deg": np.degrees(model.frames_of(sol.x)[:, 0]).tolist(),
                   "xy_m": model.frames_of(sol.x)[:, 1:].tolist()},
        "converged": bool(sol.success),
    }
    report["warnings"] = sweep_warnings(corners_used, image_size, report)
    camera = Camera(camera.image_size, camera.K, camera.dist, camera.rvec, camera.tvec,
                    extras={"sigmas": report["sigmas"], "residual_rms_px": report["residual_rms_px"]})
    return camera, report


# ---------------------------------------------------------------------------------- diagnostics
def sweep_warnings(corners: np.ndarray, image_size, report: dict) -> list[str]:
    """Plain-language warnings when the marker's sweep cannot pin the camera model down."""
    w, h = image_size
    out = []
    n = len(corners)
    heights = 0.5 * (np.linalg.norm(corners[:, 0] - corners[:, 3], axis=1)
                     + np.linalg.norm(corners[:, 1] - corners[:, 2], axis=1))
    if n < 20:
        out.append(f"only {n} marker frames: film the marker in more places (40 or more frames)")
    if heights.max() / max(heights.min(), 1e-9) < 1.5:
        out.append(f"the marker's size changes only {heights.max() / heights.min():.2f}x over the sweep: "
                   "carry it from near the camera to the far end of the area where people will walk")
    pts = corners.reshape(-1, 2)
    radius = np.hypot(pts[:, 0] - (w - 1) / 2, pts[:, 1] - (h - 1) / 2).max() / np.hypot(w / 2, h / 2)
    if radius < 0.5 and not report.get("intrinsics_fixed"):
        out.append(f"the marker stayed within {radius:.0%} of the frame's half-diagonal: lens distortion is "
                   "extrapolated near the edges; also carry the marker along the frame's left and right edges")
    x_span = np.ptp(pts[:, 0]) / w
    if x_span < 0.4:
        out.append(f"the marker covered only {x_span:.0%} of the frame's width: walk it across the frame too")
    p, s = report["solved"], report["sigmas"]
    if "focal_px" in s and s["focal_px"] > 0.05 * p["focal_px"]:
        out.append(f"focal length is weakly determined (±{s['focal_px'] / p['focal_px']:.0%}); "
                   "heights depend little on it for a near-level camera, but tilting the camera down or "
                   "supplying --intrinsics fixes it")
    if s.get("camera_height_m", 0) > 0.02 * p["camera_height_m"]:
        out.append(f"camera height is uncertain (±{s['camera_height_m'] * 100:.1f} cm): film more marker frames at "
                   "varied distances")
    if report["residual_rms_px"] > 1.0:
        out.append(f"marker corners fit the model poorly ({report['residual_rms_px']:.2f} px RMS): check the "
                   "marker size and margin, that the board is upright (or use --marker-on-floor), and the lens")
    return out


# ---------------------------------------------------------------------------------- propagation
def height_sigma(camera: Camera, camera_report: dict, head_px, sole_px) -> np.ndarray:
    """1-sigma of ``camera.heights(head_px, sole_px)`` from the calibration's parameter covariance
    (``camera_report["parameters"]`` / ``["covariance"]``; first-order propagation, names outside
    GLOBAL_NAMES are marginalised). Zeros when the report has no covariance."""
    return height_sigma_model(camera, camera_report)(head_px, sole_px)


def height_sigma_model(camera: Camera, camera_report: dict):
    """:func:`height_sigma` as a function of ``(head_px, sole_px)``, the perturbed cameras built
    once (for calling it on every frame of a video)."""
    report = camera_report or {}
    names, cov = list(report.get("parameters") or []), report.get("covariance")
    keep, pairs = [], []
    if names and cov is not None:
        cov = np.asarray(cov, float)
        if cov.shape == (len(names), len(names)) and np.all(np.isfinite(cov)):
            keep = [i for i, n in enumerate(names) if n in GLOBAL_NAMES]
    if keep:
        current = camera.parameters()
        for i in keep:
            name = names[i]
            step = max(0.1 * np.sqrt(max(cov[i, i], 0.0)), 1e-7 * max(1.0, abs(current[name])))
            pairs.append((step, camera.with_parameters({name: current[name] + step}),
                          camera.with_parameters({name: current[name] - step})))
        sub = cov[np.ix_(keep, keep)]

    def sigma(head_px, sole_px) -> np.ndarray:
        head_px = np.asarray(head_px, float).reshape(-1, 2)
        sole_px = np.asarray(sole_px, float).reshape(-1, 2)
        if not pairs:
            return np.zeros(len(head_px))
        G = np.array([(up.heights(head_px, sole_px) - down.heights(head_px, sole_px)) / (2 * step)
                      for step, up, down in pairs]).T
        return np.sqrt(np.clip(np.einsum("ij,jk,ik->i", G, sub, G), 0, None))

    return sigma
