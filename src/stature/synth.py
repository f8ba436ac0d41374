"""Test videos with known geometry: an ArUco marker swept over the ground (calibration videos) and
people walking or standing (measurement videos), rendered through a :class:`~stature.camera.Camera`.

Rendering model
---------------
Everything is drawn on an *ideal canvas*: the undistorted pinhole image of the same camera (same
R, t, focal length), enlarged when the lens distorts so that it covers every ray the real image
sees. A remap computed once per scene then turns it into the real image: pixel ``p`` of the output
shows the canvas at ``camera.undistort_pixels(p)``, so what lies at pixel ``p`` is exactly what
``Camera.project`` maps there. Without distortion the canvas *is* the image and no remap happens.

Pixel convention: OpenCV's. Pixel ``(i, j)`` covers ``[i - 0.5, i + 0.5] x [j - 0.5, j + 0.5]`` and
its centre is the coordinate ``(i, j)`` that ``projectPoints`` returns. Anti-aliased objects (the
marker, its board) are rendered by point-sampling their exact geometry on an ``ss x ss`` grid of
sub-pixel centres ``i + (k + 0.5) / ss - 0.5`` and box-averaging, which has no half-pixel bias.

The static background (a textured ground plane, a wall with a hedge and windows at the far end,
sky above) is ray-cast per sub-pixel with mip-mapped periodic textures, once per scene.

Truth is returned as plain JSON-able dicts (see :func:`render_marker_video`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from .camera import Camera

# ---------------------------------------------------------------------------------- scene specs

TEXEL_M = 0.01  # texture resolution of the ground and the wall (metres per texel)
TILE_TEXELS = 1024  # periodic texture tile: 10.24 m


@dataclass(frozen=True)
class Look:
    """The scene's static environment and the video's photometry."""

    ground: str = "grass"  # "grass" | "asphalt" | "pavers"
    wall_distance_m: float = 16.0  # forward distance of the far wall from the camera
    wall_height_m: float = 4.5
    sun_dir: tuple[float, float, float] = (-0.4, -0.5, 0.75)  # towards the sun (world), normalised later
    light_start: float = 1.0  # global illumination at the first frame
    light_end: float = 1.0  # ... and at the last (light fading: e.g. 1.0 -> 0.5)
    noise_sigma: float = 2.0  # sensor noise, 8-bit levels
    seed: int = 0  # textures


@dataclass(frozen=True)
class MarkerSweep:
    """The calibration marker and the path it is moved along (ground distances from the camera)."""

    size_m: float = 0.236
    margin_m: float = 0.034  # lower marker edge above the ground (upright board)
    dictionary: str = "DICT_4X4_50"
    marker_id: int = 1
    on_floor: bool = False  # marker lying flat on the ground instead of upright on a stand
    n_frames: int = 180
    near_m: float | None = None  # None: just above the frame's bottom
    far_m: float | None = None  # None: where the marker is ~16 px tall
    lateral_frac: float = 0.75  # zig-zag amplitude as a fraction of the visible half-width
    zigzags: float = 1.5  # left-right passes over the sweep
    stops: int = 4  # the motion slows to (almost) a stop this many times
    enter_from_outside: bool = True  # the first frames have the marker partly out of view
    yaw_jitter_deg: float = 6.0  # board yaw away from facing the camera (smooth random)
    board_quiet_frac: float = 0.2  # white quiet zone around the marker, fraction of its side


# ---------------------------------------------------------------------------------- the stage


@dataclass
class Stage:
    """The ideal canvas of a camera, its remap to the real image, and the static background."""

    camera: Camera
    look: Look
    canvas_size: tuple[int, int]  # (w, h) of the ideal canvas
    offset: np.ndarray  # canvas pixel = ideal image pixel + offset
    Kc: np.ndarray  # canvas intrinsics
    R: np.ndarray
    t: np.ndarray
    map_x: np.ndarray | None  # real pixel -> canvas x (None when there is no distortion)
    map_y: np.ndarray | None
    background: np.ndarray = field(repr=False, default=None)  # canvas, float32 BGR 0..255
    sun: np.ndarray = field(default=None)

    @property
    def center(self) -> np.ndarray:
        return -self.R.T @ self.t

    def project(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World points (..., 3) -> canvas pixels (..., 2) and camera depth (...)."""
        X = np.asarray(X, dtype=float)
        xc = X @ self.R.T + self.t
        z = xc[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = (xc[..., :2] / z[..., None]) * np.diag(self.Kc)[:2] + self.Kc[:2, 2]
        return uv, z

    def forward_right(self) -> tuple[np.ndarray, np.ndarray]:
        """Horizontal unit vectors along the camera's view and to its right (world)."""
        axis = self.R.T @ np.array([0.0, 0.0, 1.0])
        f = np.array([axis[0], axis[1], 0.0])
        if np.linalg.norm(f) < 1e-9:
            f = np.array([0.0, 1.0, 0.0])
        f /= np.linalg.norm(f)
        return f, np.cross(f, [0.0, 0.0, 1.0])

    def to_image(self, canvas: np.ndarray) -> np.ndarray:
        """Canvas -> real (distorted) image, same dtype."""
        if self.map_x is None:
            return canvas
        return cv2.remap(canvas, self.map_x, self.map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def build_stage(camera: Camera, look: Look = Look()) -> Stage:
    """Canvas geometry, distortion remap and rendered background of a camera (cached per scene)."""
    key = (repr(camera.to_dict()), look)
    hit = _STAGE_CACHE.get(key)
    if hit is not None:
        return hit
    w, h = camera.image_size
    if np.any(camera.dist):
        ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
        ideal = camera.undistort_pixels(np.c_[xs.ravel(), ys.ravel()])
        lo = np.floor(ideal.min(axis=0)) - 3
        hi = np.ceil(ideal.max(axis=0)) + 3
        offset = -lo
        cw, ch = int(hi[0] - lo[0]) + 1, int(hi[1] - lo[1]) + 1
        map_x = (ideal[:, 0] + offset[0]).reshape(h, w).astype(np.float32)
        map_y = (ideal[:, 1] + offset[1]).reshape(h, w).astype(np.float32)
    else:
        offset = np.zeros(2)
        cw, ch = w, h
        map_x = map_y = None
    Kc = camera.K.copy()
    Kc[0, 2] += offset[0]
    Kc[1, 2] += offset[1]
    sun = np.asarray(look.sun_dir, float)
    stage = Stage(camera, look, (cw, ch), offset, Kc, camera.R, camera.tvec.copy(), map_x, map_y,
                  sun=sun / np.linalg.norm(sun))
    stage.background = _render_background(stage)
    if len(_STAGE_CACHE) >= 3:
        _STAGE_CACHE.pop(next(iter(_STAGE_CACHE)))
    _STAGE_CACHE[key] = stage
    return stage


_STAGE_CACHE: dict = {}


# ---------------------------------------------------------------------------------- textures


def _periodic_noise(rng: np.random.Generator, n: int, wavelength: float, width: float = 1.0) -> np.ndarray:
    """Periodic (n x n) band-limited noise around ``wavelength`` texels (log-width ``width``
    octaves), zero mean, unit std."""
    white = rng.standard_normal((n, n))
    f = np.fft.fftfreq(n)
    k = np.sqrt(f[None, :] ** 2 + f[:, None] ** 2)
    k[0, 0] = 1e-9
    logk = np.log2(k * wavelength)
    filt = np.exp(-0.5 * (logk / width) ** 2)
    filt[0, 0] = 0.0
    out = np.real(np.fft.ifft2(np.fft.fft2(white) * filt))
    return ((out - out.mean()) / (out.std() + 1e-12)).astype(np.float32)


def _ground_texture(kind: str, rng: np.random.Generator) -> np.ndarray:
    """Periodic TILE_TEXELS^2 BGR float32 texture of the ground (1 texel = TEXEL_M)."""
    n = TILE_TEXELS
    big = _periodic_noise(rng, n, 300, 0.8)
    mid = _periodic_noise(rng, n, 40, 0.8)
    fine = _periodic_noise(rng, n, 3, 0.7)
    yy, xx = np.mgrid[0:n, 0:n]
    if kind == "grass":
        green = np.array([55, 125, 85], np.float32)  # BGR
        dry = np.array([75, 135, 140], np.float32)
        dryness = np.clip(0.35 + 0.35 * big + 0.15 * mid, 0, 1)[..., None]
        base = green * (1 - dryness) + dry * dryness
        stripes = 1.0 + 0.06 * np.sign(np.sin(2 * np.pi * xx / 128.0))  # mowing stripes, 1.28 m
        tex = base * (stripes * (1 + 0.10 * mid + 0.22 * fine))[..., None]
    elif kind == "asphalt":
        grey = 98 + 10 * big + 6 * mid + 16 * fine
        speck = (_periodic_noise(rng, n, 1.5, 0.5) > 2.2) * 45.0
        tex = np.stack([grey + 3 + speck, grey + speck, grey - 2 + speck], axis=-1)
        # painted parking lines every 2.56 m
        line = (np.abs(((xx + 64) % 256) - 128) < 5) & (yy % 512 < 420)
        tex[line] = 0.25 * tex[line] + 0.75 * np.array([200, 205, 210], np.float32)
    elif kind == "pavers":
        bw, bh, joint = 32, 16, 1  # 0.32 x 0.16 m bricks, running bond
        row = yy // bh
        col = (xx + (row % 2) * (bw // 2)) // bw
        brick_rng = np.random.default_rng(rng.integers(1 << 31))
        shade = brick_rng.normal(1.0, 0.07, (n // bh + 1, n // bw + 2)).astype(np.float32)
        b = shade[row, col % (n // bw)]
        in_joint = ((yy % bh) < joint) | (((xx + (row % 2) * (bw // 2)) % bw) < joint)
        base = np.array([105, 115, 135], np.float32) * (b * (1 + 0.05 * big + 0.08 * fine))[..., None]
        tex = np.where(in_joint[..., None], base * 0.45, base)
    else:
        raise ValueError(f"unknown ground kind {kind!r} (grass, asphalt, pavers)")
    return np.clip(tex, 0, 255).astype(np.float32)


def _wall_texture(height_m: float, rng: np.random.Generator) -> np.ndarray:
    """Wall texture: columns = metres along the wall (periodic), rows = metres down from its top."""
    n = TILE_TEXELS
    rows = int(math.ceil(height_m / TEXEL_M)) + 2
    mid = _periodic_noise(rng, n, 25, 0.8)[:rows]
    fine = _periodic_noise(rng, n, 2.5, 0.7)[:rows]
    leaves = _periodic_noise(rng, n, 6, 0.6)[:rows]
    z = height_m - (np.arange(rows) + 0.5)[:, None] * TEXEL_M  # height of the row
    x = (np.arange(n) + 0.5)[None, :] * TEXEL_M
    plaster = np.array([170, 190, 205], np.float32) * (1 + 0.04 * mid + 0.05 * fine)[..., None]
    tex = plaster
    win = (((x % 2.56) > 0.7) & ((x % 2.56) < 1.9)) & (z > 1.9) & (z < 3.4)
    frame = win & ~((((x % 2.56) > 0.75) & ((x % 2.56) < 1.85)) & (z > 1.95) & (z < 3.35))
    glass = np.array([70, 62, 55], np.float32) * (1 + 0.1 * mid)[..., None]
    tex = np.where(win[..., None], glass, tex)
    tex = np.where(frame[..., None], np.array([225, 228, 230], np.float32), tex)
    hedge_top = 1.1 + 0.08 * mid
    hedge = z < hedge_top
    leaf = np.array([40, 95, 55], np.float32) * np.clip(1 + 0.35 * leaves + 0.15 * fine, 0.3, 2)[..., None]
    tex = np.where(hedge[..., None], leaf, tex)
    return np.clip(tex, 0, 255).astype(np.float32)


def _mip_pyramid(tex: np.ndarray, levels: int) -> list[np.ndarray]:
    out = [tex]
    for _ in range(levels):
        t = out[-1]
        if min(t.shape[:2]) < 4:
            break
        out.append(cv2.resize(t, (t.shape[1] // 2, t.shape[0] // 2), interpolation=cv2.INTER_AREA))
    return out


def _sample_mip(pyr: list[np.ndarray], u: np.ndarray, v: np.ndarray, level: np.ndarray,
                wrap_v: bool) -> np.ndarray:
    """Trilinear sampling of texel coordinates (u, v) at fractional mip ``level``."""
    level = np.clip(level, 0, len(pyr) - 1)
    out = np.zeros(u.shape + (3,), np.float32)
    lo = np.floor(level).astype(int)
    frac = (level - lo).astype(np.float32)
    for L in range(len(pyr)):
        wgt = np.where(lo == L, 1 - frac, 0) + np.where(lo + 1 == L, frac, 0)
        if not np.any(wgt > 0):
            continue
        t = pyr[L]
        s = 0.5 ** L
        uu = np.mod(u * s - 0.5, t.shape[1]).astype(np.float32)  # texel centres at +0.5
        vv = (v * s - 0.5)
        vv = np.mod(vv, t.shape[0]) if wrap_v else np.clip(vv, 0, t.shape[0] - 1)
        got = cv2.remap(t, uu, vv.astype(np.float32), cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
        out += got * wgt[..., None].astype(np.float32)
    return out


def _render_background(stage: Stage) -> np.ndarray:
    """Ray-cast the ground, the far wall and the sky into the canvas (supersampled, box-filtered)."""
    look = stage.look
    rng = np.random.default_rng(look.seed)
    gpyr = _mip_pyramid(_ground_texture(look.ground, rng), 7)
    wpyr = _mip_pyramid(_wall_texture(look.wall_height_m, rng), 6)
    cw, ch = stage.canvas_size
    ss = 3 if cw * ch <= 400_000 else 2
    C = stage.center
    fwd, right = stage.forward_right()
    Kinv = np.linalg.inv(stage.Kc)
    RT = stage.R.T
    f_hi = stage.Kc[0, 0] * ss
    sun = stage.sun
    out = np.zeros((ch, cw, 3), np.float32)
    strip = 48  # canvas rows per strip (bounded memory)
    xs = (np.arange(cw * ss) + 0.5) / ss - 0.5
    for r0 in range(0, ch, strip):
        r1 = min(ch, r0 + strip)
        ys = (np.arange(r0 * ss, r1 * ss) + 0.5) / ss - 0.5
        X, Y = np.meshgrid(xs, ys)
        dcam = np.stack([X, Y, np.ones_like(X)], axis=-1) @ Kinv.T
        d = dcam @ RT.T
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        dz = d[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            t_g = np.where(dz < -1e-6, -C[2] / dz, np.inf)
            dfw = d @ fwd
            t_w = np.where(dfw > 1e-6, look.wall_distance_m / dfw, np.inf)
        ground = t_g < t_w
        zw = C[2] + t_w * dz
        wall = ~ground & np.isfinite(t_w) & (zw >= 0) & (zw <= look.wall_height_m)
        col = _sky(d, sun)
        if np.any(ground):
            tg = np.where(ground, t_g, 1.0)
            gx = C[0] + tg * d[..., 0]
            gy = C[1] + tg * d[..., 1]
            foot = tg / f_hi / np.sqrt(np.maximum(-dz, 1e-3))
            lev = np.log2(np.maximum(foot / TEXEL_M, 1e-6))
            g = _sample_mip(gpyr, gx / TEXEL_M, gy / TEXEL_M, lev, wrap_v=True)
            g *= 0.62 + 0.38 * max(sun[2], 0.0)
            g = _haze(g, tg, col)
            col = np.where(ground[..., None], g, col)
        if np.any(wall):
            tw = np.where(wall, t_w, 1.0)
            px = C + tw[..., None] * d
            along = px @ right
            foot = tw / f_hi / np.sqrt(np.maximum(np.abs(dfw), 1e-3))
            lev = np.log2(np.maximum(foot / TEXEL_M, 1e-6))
            wz = (look.wall_height_m - np.clip(px[..., 2], 0, look.wall_height_m)) / TEXEL_M
            wc = _sample_mip(wpyr, along / TEXEL_M, wz, lev, wrap_v=False)
            wc *= 0.55 + 0.45 * max(float(-fwd @ sun), 0.0) + 0.1
            wc = _haze(wc, tw, col)
            col = np.where(wall[..., None], wc, col)
        out[r0:r1] = cv2.resize(col.astype(np.float32), (cw, r1 - r0), interpolation=cv2.INTER_AREA)
    return out


def _sky(d: np.ndarray, sun: np.ndarray) -> np.ndarray:
    elev = np.clip(d[..., 2], -0.2, 1.0)[..., None]
    horizon = np.array([225, 215, 200], np.float32)
    zenith = np.array([205, 150, 95], np.float32)
    a = np.clip(elev / 0.5, 0, 1) ** 0.7
    return (horizon * (1 - a) + zenith * a).astype(np.float32)


def _haze(color: np.ndarray, dist: np.ndarray, sky: np.ndarray) -> np.ndarray:
    a = (1 - np.exp(-dist / 90.0))[..., None].astype(np.float32)
    return color * (1 - a) + np.array([215, 210, 205], np.float32) * a


# ---------------------------------------------------------------------------------- planar objects


def _plane_homography(stage: Stage, origin, u, v) -> np.ndarray:
    """3x3 map from plane coordinates (a, b) -> canvas pixels for the plane origin + a u + b v."""
    M = np.column_stack([stage.R @ u, stage.R @ v, stage.R @ origin + stage.t])
    return stage.Kc @ M


def _roi(pts: np.ndarray, shape, pad: int = 1):
    """Integer pixel box (x0, x1, y0, y1), clipped to the canvas, around points; None if empty."""
    h, w = shape[:2]
    x0 = max(0, int(np.floor(pts[:, 0].min())) - pad)
    x1 = min(w, int(np.ceil(pts[:, 0].max())) + pad + 1)
    y0 = max(0, int(np.floor(pts[:, 1].min())) - pad)
    y1 = min(h, int(np.ceil(pts[:, 1].max())) + pad + 1)
    return None if x1 <= x0 or y1 <= y0 else (x0, x1, y0, y1)


def draw_planar(canvas: np.ndarray, stage: Stage, origin, u, v, extent, shade_fn, ss: int | None = None,
                max_samples: int = 700_000) -> None:
    """Composite a planar textured patch onto the canvas, anti-aliased without bias.

    ``extent = (a0, a1, b0, b1)`` bounds the patch in plane coordinates; ``shade_fn(a, b)`` returns
    (colour (..., 3) float32, alpha (...) in 0..1) for plane points, evaluated at each of ``ss^2``
    sub-pixel centres per pixel, then box-averaged (premultiplied)."""
    a0, a1, b0, b1 = extent
    corners = np.array([origin + a * u + b * v for a, b in ((a0, b0), (a1, b0), (a1, b1), (a0, b1))])
    uv, z = stage.project(corners)
    if np.any(z <= 1e-3):
        return
    box = _roi(uv, canvas.shape)
    if box is None:
        return
    x0, x1, y0, y1 = box
    area = (x1 - x0) * (y1 - y0)
    if ss is None:
        ss = int(np.clip(np.floor(np.sqrt(max_samples / area)), 3, 8))
    Hinv = np.linalg.inv(_plane_homography(stage, origin, u, v))
    xs = x0 + (np.arange((x1 - x0) * ss) + 0.5) / ss - 0.5
    ys = y0 + (np.arange((y1 - y0) * ss) + 0.5) / ss - 0.5
    X, Y = np.meshgrid(xs, ys)
    P = np.stack([X, Y, np.ones_like(X)], axis=-1) @ Hinv.T
    a = P[..., 0] / P[..., 2]
    b = P[..., 1] / P[..., 2]
    inside = (a >= a0) & (a < a1) & (b >= b0) & (b < b1)
    color, alpha = shade_fn(a, b)
    alpha = np.where(inside, alpha, 0).astype(np.float32)
    pre = color.astype(np.float32) * alpha[..., None]
    size = (x1 - x0, y1 - y0)
    pre = cv2.resize(pre, size, interpolation=cv2.INTER_AREA)
    alpha = cv2.resize(alpha, size, interpolation=cv2.INTER_AREA)[..., None]
    roi = canvas[y0:y1, x0:x1]
    roi *= 1 - alpha
    roi += pre


def draw_rod(canvas: np.ndarray, stage: Stage, p0, p1, radius_m: float, color) -> None:
    """A thin cylinder between two world points, as its (anti-aliased) projected outline."""
    uv, z = stage.project(np.array([p0, p1], float))
    if np.any(z <= 1e-3):
        return
    r = stage.Kc[0, 0] * radius_m / z
    d = uv[1] - uv[0]
    n = np.array([-d[1], d[0]]) / (np.linalg.norm(d) + 1e-9)
    quad = np.array([uv[0] + n * r[0], uv[1] + n * r[1], uv[1] - n * r[1], uv[0] - n * r[0]])
    _fill_poly_aa(canvas, quad, color)


def _fill_poly_aa(canvas: np.ndarray, poly: np.ndarray, color, alpha: float = 1.0) -> None:
    """Fill a convex polygon (canvas pixels) with 4x supersampled coverage."""
    box = _roi(poly, canvas.shape)
    if box is None:
        return
    x0, x1, y0, y1 = box
    ss = 4
    mask = np.zeros(((y1 - y0) * ss, (x1 - x0) * ss), np.uint8)
    pts = ((poly - [x0, y0]) * ss + (ss - 1) / 2.0) * 16  # hi-res centre convention, 4 fractional bits
    cv2.fillConvexPoly(mask, np.round(pts).astype(np.int32), 255, lineType=cv2.LINE_8, shift=4)
    cov = cv2.resize(mask.astype(np.float32) / 255.0, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
    a = (cov * alpha)[..., None]
    roi = canvas[y0:y1, x0:x1]
    roi *= 1 - a
    roi += a * np.asarray(color, np.float32)


def _soft_shadow(canvas: np.ndarray, stage: Stage, center_xy, radii_m, strength: float, axis=None) -> None:
    """Darken an elliptical patch of the ground (soft-edged) around a ground point."""
    cx, cy = center_xy
    ax = np.array([1.0, 0, 0]) if axis is None else np.asarray(axis, float)
    ay = np.cross([0, 0, 1.0], ax)
    n = 24
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    pts = np.array([[cx, cy, 0]]) + 1.6 * (np.cos(ang)[:, None] * radii_m[0] * ax + np.sin(ang)[:, None] * radii_m[1] * ay)
    uv, z = stage.project(pts)
    if np.any(z <= 1e-3):
        return
    h, w = canvas.shape[:2]
    x0 = max(0, int(np.floor(uv[:, 0].min())))
    x1 = min(w, int(np.ceil(uv[:, 0].max())) + 1)
    y0 = max(0, int(np.floor(uv[:, 1].min())))
    y1 = min(h, int(np.ceil(uv[:, 1].max())) + 1)
    if x1 - x0 < 2 or y1 - y0 < 2:
        return
    X, Y = np.meshgrid(np.arange(x0, x1, dtype=float), np.arange(y0, y1, dtype=float))
    # back to the ground: canvas pixel -> ground via the ground-plane homography inverse
    Hg = _plane_homography(stage, np.zeros(3), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]))
    P = np.stack([X, Y, np.ones_like(X)], axis=-1) @ np.linalg.inv(Hg).T
    gx = P[..., 0] / P[..., 2] - cx
    gy = P[..., 1] / P[..., 2] - cy
    e = ((gx * ax[0] + gy * ax[1]) / radii_m[0]) ** 2 + ((gx * ay[0] + gy * ay[1]) / radii_m[1]) ** 2
    dark = (strength * np.exp(-1.5 * e) * (P[..., 2] > 0)).astype(np.float32)[..., None]
    canvas[y0:y1, x0:x1] *= 1 - dark


# ---------------------------------------------------------------------------------- marker


def aruco_cells(dictionary: str, marker_id: int) -> np.ndarray:
    """The marker's cells (with its black border), 1 = white, 0 = black, row 0 at the top."""
    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary))
    n = d.markerSize + 2
    img = cv2.aruco.generateImageMarker(d, int(marker_id), n, borderBits=1)
    return (img > 127).astype(np.uint8)


@dataclass(frozen=True)
class MarkerPose:
    """Where the marker (and its board) is: plane origin and in-plane axes (u right, v up)."""

    origin: np.ndarray  # plane origin: ground point under the marker centre (upright) / centre (flat)
    u: np.ndarray
    v: np.ndarray
    b0: float  # plane coordinate of the marker's lower edge

    def corners(self, size: float) -> np.ndarray:
        """TL, TR, BR, BL (3D) as the marker is seen upright."""
        s = size / 2
        b0, b1 = self.b0, self.b0 + size
        return np.array([self.origin + a * self.u + b * self.v for a, b in ((-s, b1), (s, b1), (s, b0), (-s, b0))])


def marker_pose(ground_xy, facing_xy, yaw_offset_deg: float, margin_m: float, size_m: float,
                on_floor: bool) -> MarkerPose:
    """Pose of a marker standing at ground point ``ground_xy`` facing the point ``facing_xy``
    (the camera's foot), turned by ``yaw_offset_deg``; flat on the floor if ``on_floor``."""
    g = np.array([ground_xy[0], ground_xy[1], 0.0])
    to_cam = np.array([facing_xy[0] - g[0], facing_xy[1] - g[1], 0.0])
    to_cam /= np.linalg.norm(to_cam)
    c, s = math.cos(math.radians(yaw_offset_deg)), math.sin(math.radians(yaw_offset_deg))
    n = np.array([c * to_cam[0] - s * to_cam[1], s * to_cam[0] + c * to_cam[1], 0.0])
    u = np.cross([0, 0, 1.0], n)
    if on_floor:
        return MarkerPose(g, u, -n, -size_m / 2)
    return MarkerPose(g, u, np.array([0, 0, 1.0]), margin_m)


def draw_marker(canvas: np.ndarray, stage: Stage, pose: MarkerPose, cells: np.ndarray, size_m: float,
                quiet_frac: float, on_floor: bool, light: float = 1.0) -> None:
    """The stand (if upright), the white board and the marker, in painter's order."""
    normal = np.cross(pose.u, pose.v)  # towards the camera side
    lam = 0.55 + 0.45 * max(float(normal @ stage.sun), 0.0) + 0.15 * (not on_floor)
    white = np.array([232, 236, 238], np.float32) * min(lam, 1.1) * light
    black = np.array([28, 26, 25], np.float32) * light
    q = quiet_frac * size_m
    b0 = pose.b0
    bb0 = b0 - q if on_floor else max(0.0, b0 - q)
    bb1 = b0 + size_m + q
    half = size_m / 2 + q
    if not on_floor:
        _draw_stand(canvas, stage, pose, bb0, bb1, light)
    else:
        _soft_shadow(canvas, stage, pose.origin[:2], (half * 1.05, half * 1.05), 0.15, axis=pose.u)
    n = cells.shape[0]

    def shade(a, b):
        col = np.floor((a + size_m / 2) / size_m * n).astype(int)
        row = np.floor((b0 + size_m - b) / size_m * n).astype(int)
        inm = (col >= 0) & (col < n) & (row >= 0) & (row < n)
        bit = np.where(inm, cells[np.clip(row, 0, n - 1), np.clip(col, 0, n - 1)], 1)
        color = np.where(bit[..., None] > 0, white, black)
        return color, np.ones(a.shape, np.float32)

    draw_planar(canvas, stage, pose.origin, pose.u, pose.v, (-half, half, bb0, bb1), shade)


def _draw_stand(canvas, stage, pose: MarkerPose, bb0: float, bb1: float, light: float) -> None:
    back = -np.cross(pose.u, pose.v)  # away from the camera side
    g = pose.origin
    grey = np.array([55, 55, 58], np.float32) * light
    top = g + back * 0.015 + np.array([0, 0, bb0 + 0.75 * (bb1 - bb0)])
    hub = g + back * 0.015 + np.array([0, 0, min(0.35, 0.5 * bb1)])
    feet = [g + back * 0.35 + pose.u * 0.22, g + back * 0.35 - pose.u * 0.22, g - back * 0.02]
    _soft_shadow(canvas, stage, (g + back * 0.15)[:2], (0.3, 0.25), 0.18, axis=pose.u)
    for f in feet[:2]:
        draw_rod(canvas, stage, hub, f, 0.008, grey)
    draw_rod(canvas, stage, feet[2], top, 0.011, grey)


def sweep_positions(stage: Stage, sweep: MarkerSweep, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Ground points (n, 2) of the marker along the sweep and the board's yaw offsets (n,)."""
    cam = stage.camera
    fwd, right = stage.forward_right()
    C = stage.center
    w, h = cam.image_size
    f = cam.focal_px
    pitch = math.radians(cam.angles_deg()["pitch_deg"])
    vfov_low = math.atan2(h - 1 - cam.K[1, 2], cam.K[1, 1])
    down = pitch + vfov_low
    d_bottom = C[2] / math.tan(down) if down > 0.02 else 1.0
    near = sweep.near_m if sweep.near_m is not None else d_bottom * 1.08 + 0.35
    top_h = sweep.margin_m + sweep.size_m * (1 + sweep.board_quiet_frac) if not sweep.on_floor else 0.0
    # the board's top must be in view at the near end too
    up = math.atan2(cam.K[1, 2], cam.K[1, 1]) - pitch
    if up > 0.02 and top_h > C[2]:
        near = max(near, (top_h - C[2]) / math.tan(up) * 1.1)
    far = sweep.far_m if sweep.far_m is not None else min(stage.look.wall_distance_m - 2.0, f * sweep.size_m / 16.0)
    far = max(far, near + 1.5)
    n = sweep.n_frames
    t = (np.arange(n) + 0.5) / n
    k = max(1, sweep.stops)
    p = t - 0.9 * np.sin(2 * np.pi * k * t) / (2 * np.pi * k)
    dist = near + (far - near) * p
    depth = dist * math.cos(pitch) + (C[2] - top_h / 2) * math.sin(pitch)
    half_w = depth * (w / 2) / f
    lateral = -sweep.lateral_frac * np.cos(2 * np.pi * sweep.zigzags * p) * half_w
    if sweep.enter_from_outside:
        lateral -= 0.6 * half_w * np.clip(1 - p / 0.06, 0, 1) ** 2
    xy = C[:2][None, :] + dist[:, None] * fwd[:2][None, :] + lateral[:, None] * right[:2][None, :]
    rng = np.random.default_rng(seed + 7)
    ph = rng.uniform(0, 2 * np.pi, 3)
    yaw = sweep.yaw_jitter_deg * (0.6 * np.sin(2 * np.pi * 1.3 * t + ph[0]) + 0.4 * np.sin(2 * np.pi * 3.1 * t + ph[1]))
    return xy, yaw


# ---------------------------------------------------------------------------------- video


class VideoWriter:
    """H.264 (libx264, yuv420p) writer via PyAV; frames are BGR uint8."""

    def __init__(self, path: str, size: tuple[int, int], fps: float, crf: int = 20, preset: str = "veryfast",
                 threads: int = 1):
        import av
        from fractions import Fraction

        self.container = av.open(str(path), mode="w")
        rate = Fraction(fps).limit_denominator(1001)
        self.stream = self.container.add_stream("libx264", rate=rate)
        self.stream.width, self.stream.height = size
        self.stream.pix_fmt = "yuv420p"
        self.stream.options = {"crf": str(crf), "preset": preset}
        self.stream.codec_context.thread_count = threads
        self._av = av

    def write(self, frame_bgr: np.ndarray) -> None:
        vf = self._av.VideoFrame.from_ndarray(np.ascontiguousarray(frame_bgr), format="bgr24")
        for packet in self.stream.encode(vf):
            self.container.mux(packet)

    def close(self) -> None:
        for packet in self.stream.encode():
            self.container.mux(packet)
        self.container.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class Photometry:
    """Global illumination ramp and sensor noise, deterministic per seed."""

    def __init__(self, look: Look, n_frames: int, size: tuple[int, int], seed: int):
        self.look = look
        self.n = max(1, n_frames)
        rng = np.random.default_rng(seed + 1013)
        w, h = size
        self.bank = [np.clip(np.round(rng.standard_normal((h, w, 3)) * look.noise_sigma), -127, 127).astype(np.int8)
                     for _ in range(6)] if look.noise_sigma > 0 else []
        self.order = rng.integers(0, 1 << 30, self.n)

    def light(self, i: int) -> float:
        a = i / max(1, self.n - 1)
        return float(self.look.light_start + (self.look.light_end - self.look.light_start) * a)

    def finish(self, image_f32: np.ndarray, i: int) -> np.ndarray:
        """Float image (already lit) -> noisy uint8."""
        if not self.bank:
            return np.clip(image_f32 + 0.5, 0, 255).astype(np.uint8)
        k = int(self.order[i % self.n])
        noise = self.bank[k % len(self.bank)]
        shift = (k >> 4) % noise.shape[0]
        noise = np.roll(noise, shift, axis=0) if shift else noise
        if (k >> 3) & 1:
            noise = noise[:, ::-1]
        out = cv2.add(image_f32, noise.astype(np.float32) + 0.5, dtype=cv2.CV_32F)
        return np.clip(out, 0, 255).astype(np.uint8)


def _in_frame(px: np.ndarray, size, border: float = 1.0) -> bool:
    w, h = size
    return bool(np.all(np.isfinite(px)) and np.all(px[:, 0] >= border) and np.all(px[:, 0] <= w - 1 - border)
                and np.all(px[:, 1] >= border) and np.all(px[:, 1] <= h - 1 - border))


def fold_radius2(dist: np.ndarray) -> float:
    """Squared normalised radius up to which OpenCV's radial distortion is monotonic (beyond it
    ``projectPoints`` folds back); infinite without distortion."""
    k1, k2, _, _, k3 = np.asarray(dist, float)[:5]
    r2 = np.linspace(0, 9, 9001)
    slope = 1 + 3 * k1 * r2 + 5 * k2 * r2 ** 2 + 7 * k3 * r2 ** 3
    bad = np.nonzero(slope <= 0.05)[0]
    return float(r2[bad[0]]) if len(bad) else math.inf


def true_pixels(stage: Stage, X: np.ndarray) -> np.ndarray:
    """Camera.project of world points (pixels may lie outside the image); NaN where the point is
    behind the camera or beyond the distortion's fold-over radius."""
    X = np.asarray(X, float).reshape(-1, 3)
    px = stage.camera.project(X)
    xc = X @ stage.R.T + stage.t
    z = xc[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        r2 = (xc[:, 0] ** 2 + xc[:, 1] ** 2) / z ** 2
    ok = (z > 1e-3) & (r2 < 0.9 * fold_radius2(stage.camera.dist))
    px[~ok] = np.nan
    return px


def render_marker_frames(stage: Stage, sweep: MarkerSweep, seed: int = 0):
    """Yield ``(frame_bgr_uint8, truth_row)`` for each frame of the marker sweep."""
    cells = aruco_cells(sweep.dictionary, sweep.marker_id)
    xy, yaw = sweep_positions(stage, sweep, seed)
    cam = stage.camera
    foot = stage.center[:2]
    photo = Photometry(stage.look, sweep.n_frames, cam.image_size, seed)
    for i in range(sweep.n_frames):
        pose = marker_pose(xy[i], foot, yaw[i], sweep.margin_m, sweep.size_m, sweep.on_floor)
        canvas = stage.background.copy()
        draw_marker(canvas, stage, pose, cells, sweep.size_m, sweep.board_quiet_frac, sweep.on_floor)
        light = photo.light(i)
        if light != 1.0:
            canvas *= light
        image = photo.finish(stage.to_image(canvas), i)
        corners3 = pose.corners(sweep.size_m)
        px = true_pixels(stage, corners3)
        row = {
            "frame": i,
            "ground_xy": [float(xy[i][0]), float(xy[i][1])],
            "ground_distance_m": float(np.linalg.norm(xy[i] - foot)),
            "yaw_offset_deg": float(yaw[i]),
            "corners_world": corners3.tolist(),
            "corners_px": [[None, None] if np.any(np.isnan(p)) else [float(p[0]), float(p[1])] for p in px],
            "in_frame": _in_frame(px, cam.image_size, border=1.0),
            "light": light,
        }
        yield image, row


def render_marker_video(path: str, camera: Camera, marker_size_m: float = 0.236, margin_m: float = 0.034, *,
                        n_frames: int = 180, fps: float = 25.0, dictionary: str = "DICT_4X4_50",
                        marker_id: int = 1, on_floor: bool = False, seed: int = 0, crf: int = 20,
                        look: Look | None = None, sweep: MarkerSweep | None = None) -> dict:
    """Render the calibration video of a marker swept over the ground to ``path`` (H.264).

    ``sweep`` (if given) overrides the marker parameters. Returns the truth::

        {"kind": "marker", "image_size", "fps", "n_frames", "camera": Camera.to_dict(),
         "marker": {"size_m", "margin_m", "dictionary", "marker_id", "on_floor"},
         "frames": [{"frame", "ground_xy", "ground_distance_m", "yaw_offset_deg",
                     "corners_world": 4x[x,y,z], "corners_px": 4x[x,y] (TL, TR, BR, BL; None when
                     behind/far outside), "in_frame": all corners >= 1 px inside, "light"}]}
    """
    look = look or Look(seed=seed)
    if sweep is None:
        sweep = MarkerSweep(size_m=marker_size_m, margin_m=margin_m, dictionary=dictionary, marker_id=marker_id,
                            on_floor=on_floor, n_frames=n_frames)
    stage = build_stage(camera, look)
    rows = []
    with VideoWriter(path, camera.image_size, fps, crf=crf) as vw:
        for image, row in render_marker_frames(stage, sweep, seed):
            vw.write(image)
            rows.append(row)
    return {
        "kind": "marker",
        "image_size": list(camera.image_size),
        "fps": fps,
        "n_frames": sweep.n_frames,
        "camera": camera.to_dict(),
        "marker": {"size_m": sweep.size_m, "margin_m": sweep.margin_m if not sweep.on_floor else 0.0,
                   "dictionary": sweep.dictionary, "marker_id": sweep.marker_id, "on_floor": sweep.on_floor},
        "frames": rows,
    }
