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

Props (:class:`LampPost`, :class:`Sign`, :class:`Tape`, a scene's ``props``) stand on the ground
and are composited with the people in depth order (one depth each); the people's visible coverage
in the truth counts what they hide. Scenes without props render exactly as before.

Truth is returned as plain JSON-able dicts (see :func:`render_marker_video`, :func:`render_people_video`).
What the people truth means (bodies: synth_body.py):

- ``height_m`` / ``head_top_world``: the highest point of the hair now. Standing: exactly the
  person's ``standing_height_m``; walking: up to ``bob_m`` (4 cm) lower at double support.
- ``sole_world`` is the ground point *under the head top*, ``sole_px`` its pixel. It is not the
  lowest pixel of the silhouette: the shoes reach ~0.05 H behind and ~0.11 H in front of the
  ankle and sit ~0.05 H to each side, so the silhouette's bottom (``silhouette_bottom_px``) is the
  near edge of the nearer shoe, several pixels below ``sole_px`` (a ground point 0.1-0.2 m nearer
  the camera).
- ``silhouette_top_px`` / ``silhouette_bottom_px``: extremes of the rendered outline along the
  image direction of the vertical at the person, sub-pixel; from above, the top is the far side
  of the hair, within ~0.5 px of ``head_top_px`` for the catalogue's cameras.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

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
        col = _sky(d)
        if np.any(ground):
            tg = np.where(ground, t_g, 1.0)
            gx = C[0] + tg * d[..., 0]
            gy = C[1] + tg * d[..., 1]
            foot = tg / f_hi / np.sqrt(np.maximum(-dz, 1e-3))
            lev = np.log2(np.maximum(foot / TEXEL_M, 1e-6))
            g = _sample_mip(gpyr, gx / TEXEL_M, gy / TEXEL_M, lev, wrap_v=True)
            g *= 0.62 + 0.38 * max(sun[2], 0.0)
            g = _haze(g, tg)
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
            wc = _haze(wc, tw)
            col = np.where(wall[..., None], wc, col)
        out[r0:r1] = cv2.resize(col.astype(np.float32), (cw, r1 - r0), interpolation=cv2.INTER_AREA)
    return out


def _sky(d: np.ndarray) -> np.ndarray:
    elev = np.clip(d[..., 2], -0.2, 1.0)[..., None]
    horizon = np.array([225, 215, 200], np.float32)
    zenith = np.array([205, 150, 95], np.float32)
    a = np.clip(elev / 0.5, 0, 1) ** 0.7
    return (horizon * (1 - a) + zenith * a).astype(np.float32)


def _haze(color: np.ndarray, dist: np.ndarray) -> np.ndarray:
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
    quad = _rod_quad(stage, p0, p1, radius_m)
    if quad is not None:
        _fill_poly_aa(canvas, quad, color)


def _rod_quad(stage: Stage, p0, p1, radius_m: float) -> np.ndarray | None:
    """Canvas outline (4, 2) of a thin cylinder between two world points; None behind the camera."""
    uv, z = stage.project(np.array([p0, p1], float))
    if np.any(z <= 1e-3):
        return None
    r = stage.Kc[0, 0] * radius_m / z
    d = uv[1] - uv[0]
    n = np.array([-d[1], d[0]]) / (np.linalg.norm(d) + 1e-9)
    return np.array([uv[0] + n * r[0], uv[1] + n * r[1], uv[1] - n * r[1], uv[0] - n * r[0]])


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
    fwd, _ = stage.forward_right()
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
            "forward_m": float((xy[i] - foot) @ fwd[:2]),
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
         "frames": [{"frame", "ground_xy" (marker centre's ground point), "ground_distance_m" (from
                     the camera's foot), "forward_m" (along its horizontal view), "yaw_offset_deg",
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


# ---------------------------------------------------------------------------------- people


@dataclass(frozen=True)
class PersonSpec:
    """A person of standing height ``height_m`` (top of the hair, upright) in the people video.

    ``waypoints`` are ground points relative to the camera: (forward metres along its horizontal
    view, metres to its right). With ``speed_mps > 0`` the person walks the polyline from
    ``start_frame`` and is gone once past its end (put the ends outside the view to enter/leave);
    with speed 0 they stand at the first waypoint (slight sway) from ``start_frame`` to ``end_frame``."""

    height_m: float
    waypoints: tuple[tuple[float, float], ...]
    speed_mps: float = 1.3
    start_frame: int = 0
    end_frame: int | None = None
    facing_deg: float = 0.0  # standing: turn away from facing the camera
    wait_frames: int = 0  # stand at the first waypoint this long before walking
    stay_at_end: bool = False  # stand at the last waypoint once there (instead of being gone)
    grey_hair: bool = False
    bob_m: float = 0.04  # head-top dip at double support (walking)
    outfit_seed: int | None = None  # None: from the scene seed and the person's index


@dataclass(frozen=True)
class Scene:
    """One camera's pair of videos: a marker calibration sweep and people, same background."""

    name: str
    camera: Camera
    fps: float = 25.0
    marker: MarkerSweep = MarkerSweep()
    people: tuple[PersonSpec, ...] = ()
    people_frames: int = 150
    look: Look = Look()
    seed: int = 0
    crf: int = 20
    notes: str = ""
    props: tuple = ()  # LampPost, Sign, Tape: drawn over the people behind them, under those in front

    @property
    def image_size(self) -> tuple[int, int]:
        return self.camera.image_size


@dataclass
class _PersonImage:
    """One person rendered on the canvas grid: unclipped box, premultiplied colour and coverage."""

    index: int
    box: tuple[int, int, int, int]  # x0, y0 (canvas, may be outside), w, h
    pre: np.ndarray  # (h, w, 3)
    alpha: np.ndarray  # (h, w)
    top_canvas: np.ndarray  # silhouette extremes along the image 'up' (canvas coords)
    bottom_canvas: np.ndarray
    depth: float


# ---------------------------------------------------------------------------------- props
# Things standing on the ground between the camera and people. Each is drawn as one layer (like a
# person's image) with one depth, that of its point 0.9 m above its ground point (a person's is
# that of its body's centre), and composited in painter's order together with the people; the
# people's visible coverage (truth) counts what the props hide.

PROP_DEPTH_HEIGHT_M = 0.9


@dataclass(frozen=True)
class LampPost:
    """A lamp post at ``at`` = (forward, right) metres from the camera's foot (as PersonSpec's
    waypoints): a vertical pole with an arm and a lamp head at the top."""

    at: tuple[float, float]
    height_m: float = 4.5
    width_m: float = 0.12
    arm_m: float = 0.7  # towards the camera's right (negative: left); 0: no arm
    color: tuple[float, float, float] = (62, 66, 70)  # BGR


@dataclass(frozen=True)
class Sign:
    """A board on a post at ``at``, facing the camera (turned by ``facing_deg``)."""

    at: tuple[float, float]
    board_w_m: float = 0.8
    board_bottom_m: float = 1.0
    board_top_m: float = 1.6
    post_width_m: float = 0.06
    facing_deg: float = 0.0
    color: tuple[float, float, float] = (150, 95, 35)  # BGR: a blue board ...
    border: tuple[float, float, float] = (230, 232, 235)  # ... with a white rim
    post_color: tuple[float, float, float] = (120, 122, 125)


@dataclass(frozen=True)
class Tape:
    """A barrier tape between two short posts at ``a`` and ``b`` (forward, right), fluttering in the
    wind: it sways across its line, bobs and twists, a little differently every frame."""

    a: tuple[float, float]
    b: tuple[float, float]
    height_m: float = 0.95
    width_m: float = 0.05
    sag_m: float = 0.06
    sway_m: float = 0.12  # amplitude across its line at the middle
    wind_hz: float = 1.6
    seed: int = 0
    post_width_m: float = 0.05
    colors: tuple = ((40, 40, 215), (235, 235, 235))  # BGR stripes: red, white
    stripe_m: float = 0.2


def _ground_point(stage: Stage, at) -> np.ndarray:
    """World ground point (3,) of (forward, right) metres from the camera's foot."""
    fwd, right = stage.forward_right()
    return np.r_[stage.center[:2] + at[0] * fwd[:2] + at[1] * right[:2], 0.0]


def _prop_depth(stage: Stage, g) -> float:
    return float(stage.project(np.asarray(g, float) + [0, 0, PROP_DEPTH_HEIGHT_M])[1])


def _layer(stage: Stage, index: int, depth: float, shapes) -> _PersonImage | None:
    """A transparent canvas patch with ``shapes`` = [(canvas polygon (n, 2), BGR)] painted over
    each other in order (premultiplied, 4x supersampled coverage), as a layer for the painter's."""
    shapes = [(p, c) for p, c in shapes if p is not None]
    if not shapes:
        return None
    cw, ch = stage.canvas_size
    box = _roi(np.concatenate([p for p, _ in shapes]), (ch, cw), pad=2)
    if box is None:
        return None
    x0, x1, y0, y1 = box
    pre = np.zeros((y1 - y0, x1 - x0, 3), np.float32)
    alpha = np.zeros((y1 - y0, x1 - x0, 1), np.float32)
    for poly, color in shapes:
        local = np.asarray(poly, float) - [x0, y0]
        _fill_poly_aa(pre, local, color)
        _fill_poly_aa(alpha, local, (1.0,))
    return _PersonImage(index, (x0, y0, x1 - x0, y1 - y0), pre, alpha[..., 0], None, None, depth)


def _project_poly(stage: Stage, X) -> np.ndarray | None:
    uv, z = stage.project(np.asarray(X, float))
    return None if np.any(z <= 1e-3) else uv


def _lamp_post_shapes(stage: Stage, p: LampPost) -> list:
    g = _ground_point(stage, p.at)
    top = g + [0, 0, p.height_m]
    _, right = stage.forward_right()
    out = [(_rod_quad(stage, g, top, p.width_m / 2), p.color)]
    if p.arm_m:
        end = top + right * p.arm_m - [0, 0, 0.05]
        out.append((_rod_quad(stage, top - [0, 0, 0.1], end, 0.03), p.color))
        out.append((_rod_quad(stage, end, end - [0, 0, 0.25], 0.1), (150, 200, 215)))  # the lamp
    return out


def _sign_shapes(stage: Stage, s: Sign) -> list:
    g = _ground_point(stage, s.at)
    to_cam = stage.center[:2] - g[:2]
    a = math.atan2(to_cam[1], to_cam[0]) + math.radians(s.facing_deg)
    u = np.array([-math.sin(a), math.cos(a), 0.0])  # along the board

    def board(inset):
        hw = s.board_w_m / 2 - inset
        z0, z1 = s.board_bottom_m + inset, s.board_top_m - inset
        return _project_poly(stage, [g - hw * u + [0, 0, z0], g + hw * u + [0, 0, z0],
                                     g + hw * u + [0, 0, z1], g - hw * u + [0, 0, z1]])

    post = _rod_quad(stage, g, g + [0, 0, s.board_bottom_m + 0.05], s.post_width_m / 2)
    return [(post, s.post_color), (board(0.0), s.border), (board(0.04), s.color)]


def _tape_shapes(stage: Stage, tape: Tape, t: float) -> list:
    """The tape's posts and its striped ribbon at time ``t`` (seconds)."""
    A, B = _ground_point(stage, tape.a), _ground_point(stage, tape.b)
    length = float(np.linalg.norm(B - A))
    along = (B - A) / max(length, 1e-9)
    across = np.cross([0, 0, 1.0], along)
    ph = np.random.default_rng(tape.seed + 31).uniform(0, 2 * np.pi, 5)
    f = tape.wind_hz
    gust = 0.65 + 0.35 * math.sin(2 * np.pi * 0.11 * t + ph[4])
    n = max(8, int(math.ceil(length / 0.1)))
    s = np.linspace(0.0, 1.0, n + 1)
    env = np.sin(np.pi * s) * gust
    sway = tape.sway_m * env * (0.65 * np.sin(2 * np.pi * (f * t - 1.3 * s) + ph[0])
                                + 0.35 * np.sin(2 * np.pi * (2.3 * f * t - 2.9 * s) + ph[1]))
    bob = 0.4 * tape.sway_m * env * np.sin(2 * np.pi * (1.6 * f * t - 2.1 * s) + ph[2])
    twist = 1.3 * env * np.sin(2 * np.pi * (1.9 * f * t - 1.7 * s) + ph[3])
    z = tape.height_m - tape.sag_m * 4 * s * (1 - s) + bob
    P = A[None] + (s * length)[:, None] * along[None] + sway[:, None] * across[None] + z[:, None] * [0, 0, 1.0]
    half = 0.5 * tape.width_m * (np.cos(twist)[:, None] * [0, 0, 1.0] + np.sin(twist)[:, None] * across[None])
    out = [(_rod_quad(stage, g, g + [0, 0, tape.height_m + 0.1], tape.post_width_m / 2), (90, 90, 95)) for g in (A, B)]
    for k in range(n):
        c = tape.colors[int(s[k] * length / tape.stripe_m) % len(tape.colors)]
        out.append((_project_poly(stage, [P[k] + half[k], P[k + 1] + half[k + 1], P[k + 1] - half[k + 1],
                                          P[k] - half[k]]), c))
    return out


def _prop_layers(stage: Stage, props, i: int, fps: float, static: dict) -> list[_PersonImage]:
    """The props' layers at frame i (indices -1, -2, ...); ``static`` caches the ones that never move."""
    out = []
    for k, p in enumerate(props):
        index = -1 - k
        if isinstance(p, Tape):
            im = _layer(stage, index, _prop_depth(stage, (_ground_point(stage, p.a) + _ground_point(stage, p.b)) / 2),
                        _tape_shapes(stage, p, i / fps))
        else:
            if index not in static:
                shapes = _lamp_post_shapes(stage, p) if isinstance(p, LampPost) else _sign_shapes(stage, p)
                static[index] = _layer(stage, index, _prop_depth(stage, _ground_point(stage, p.at)), shapes)
            im = static[index]
        if im is not None:
            out.append(im)
    return out


def _person_world(stage: Stage, spec: PersonSpec, i: int, fps: float):
    """GaitState of a person at frame i, or None when absent."""
    from .synth_body import GaitState

    if i < spec.start_frame or (spec.end_frame is not None and i > spec.end_frame):
        return None
    fwd, right = stage.forward_right()
    foot = stage.center[:2]
    pts = np.array([foot + a * fwd[:2] + b * right[:2] for a, b in spec.waypoints])
    t = (i - spec.start_frame) / fps

    def standing(p):
        to_cam = foot - p
        heading = math.atan2(to_cam[0], to_cam[1]) + math.radians(spec.facing_deg)
        return GaitState((float(p[0]), float(p[1])), heading, False, 0.0, t)

    if spec.speed_mps <= 0 or len(pts) < 2 or i - spec.start_frame < spec.wait_frames:
        return standing(pts[0])
    seg = np.diff(pts, axis=0)
    lens = np.linalg.norm(seg, axis=1)
    ends = np.cumsum(lens)
    s = spec.speed_mps * (t - spec.wait_frames / fps)
    if s > ends[-1]:
        return standing(pts[-1]) if spec.stay_at_end else None
    k = min(int(np.searchsorted(ends, s, side="right")), len(seg) - 1)
    p = pts[k] + seg[k] * ((s - (ends[k] - lens[k])) / lens[k])
    heading = math.atan2(seg[k][0], seg[k][1])
    return GaitState((float(p[0]), float(p[1])), heading, True, float(s), t)


def _canvas_to_image(stage: Stage, uv: np.ndarray) -> np.ndarray:
    """Canvas pixels (N, 2) -> real (distorted) image pixels."""
    uv = np.asarray(uv, float).reshape(-1, 2)
    if stage.map_x is None:
        return uv.copy()
    K = stage.camera.K
    xn = (uv - stage.offset - K[:2, 2]) / np.diag(K)[:2]
    pts = np.c_[xn, np.ones(len(xn))]
    img, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), K, stage.camera.dist)
    return img.reshape(-1, 2)


def _image_mask_canvas(stage: Stage) -> np.ndarray:
    """Canvas-sized float mask: 1 where a canvas pixel is seen by the real image."""
    if getattr(stage, "_in_image", None) is not None:
        return stage._in_image
    cw, ch = stage.canvas_size
    w, h = stage.camera.image_size
    if stage.map_x is None:
        mask = np.ones((ch, cw), np.float32)
    else:
        ys, xs = np.mgrid[0:ch, 0:cw].astype(float)
        uv = np.c_[xs.ravel(), ys.ravel()]
        xc = (uv - stage.offset - stage.camera.K[:2, 2]) / np.diag(stage.camera.K)[:2]
        ok = (xc ** 2).sum(1) < 0.9 * fold_radius2(stage.camera.dist)
        p = _canvas_to_image(stage, uv)
        inside = ok & (p[:, 0] >= -0.5) & (p[:, 0] <= w - 0.5) & (p[:, 1] >= -0.5) & (p[:, 1] <= h - 0.5)
        mask = inside.reshape(ch, cw).astype(np.float32)
    stage._in_image = mask
    return mask


def _ellipsoid_bbox(stage: Stage, e) -> tuple[float, float, float, float]:
    """Exact canvas bounding box (x0, x1, y0, y1) of an ellipsoid's projection, from its dual quadric
    (lines x = const tangent to the image conic). Assumes the ellipsoid is in front of the camera."""
    T = np.eye(4)
    T[:3, :3] = e.A
    T[:3, 3] = e.center
    Qd = T @ np.diag([1.0, 1.0, 1.0, -1.0]) @ T.T
    P = stage.Kc @ np.column_stack([stage.R, stage.t])
    C = P @ Qd @ P.T
    out = []
    for i in (0, 1):  # C[2,2] x^2 - 2 C[i,2] x + C[i,i] = 0
        disc = math.sqrt(max(C[i, 2] ** 2 - C[2, 2] * C[i, i], 0.0))
        r = sorted(((C[i, 2] - disc) / C[2, 2], (C[i, 2] + disc) / C[2, 2]))
        out += r
    return out[0], out[1], out[2], out[3]


def _render_person(stage: Stage, ellipsoids, index: int, up_dir: np.ndarray) -> _PersonImage | None:
    """Ray-cast one person into an unclipped canvas box (supersampled, box-filtered)."""
    from .synth_body import raycast

    unit = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    corners = [e.center[None, :] + unit @ e.A.T for e in ellipsoids]
    uv_all, z_all = stage.project(np.concatenate(corners))
    if np.any(z_all < 0.2):
        return None
    cw, ch = stage.canvas_size
    x0 = int(np.floor(uv_all[:, 0].min())) - 1
    y0 = int(np.floor(uv_all[:, 1].min())) - 1
    x1 = int(np.ceil(uv_all[:, 0].max())) + 2
    y1 = int(np.ceil(uv_all[:, 1].max())) + 2
    if x1 <= 0 or y1 <= 0 or x0 >= cw or y0 >= ch:
        return None
    bw, bh = x1 - x0, y1 - y0
    ss = 3 if bh < 90 else 2
    xs = x0 + (np.arange(bw * ss) + 0.5) / ss - 0.5
    ys = y0 + (np.arange(bh * ss) + 0.5) / ss - 0.5
    nx = ((xs - stage.Kc[0, 2]) / stage.Kc[0, 0]).astype(np.float32)[None, :]
    ny = ((ys - stage.Kc[1, 2]) / stage.Kc[1, 1]).astype(np.float32)[:, None]
    R = stage.R
    # world ray = R^T (nx, ny, 1), component j = nx R[0, j] + ny R[1, j] + R[2, j]
    planes = tuple(np.float32(R[0, j]) * nx + np.float32(R[1, j]) * ny + np.float32(R[2, j]) for j in range(3))
    boxes = []
    for e in ellipsoids:
        ex0, ex1, ey0, ey1 = _ellipsoid_bbox(stage, e)
        boxes.append((int(np.clip(np.floor((ex0 - x0 + 0.5) * ss) - 1, 0, bw * ss)),
                      int(np.clip(np.ceil((ex1 - x0 + 0.5) * ss) + 1, 0, bw * ss)),
                      int(np.clip(np.floor((ey0 - y0 + 0.5) * ss) - 1, 0, bh * ss)),
                      int(np.clip(np.ceil((ey1 - y0 + 0.5) * ss) + 1, 0, bh * ss))))
    color, hit = raycast(stage.center, planes, ellipsoids, stage.sun, boxes)
    if not np.any(hit):
        return None
    a_hi = hit.astype(np.float32)
    pre = cv2.resize(color * a_hi[..., None], (bw, bh), interpolation=cv2.INTER_AREA)
    alpha = cv2.resize(a_hi, (bw, bh), interpolation=cv2.INTER_AREA)
    iy, ix = np.nonzero(hit)
    pts = np.c_[xs[ix], ys[iy]]
    proj = pts @ up_dir
    half = 0.5 / ss
    top = pts[np.argmax(proj)] + up_dir * half
    bottom = pts[np.argmin(proj)] - up_dir * half
    depth = float(stage.project(np.mean([e.center for e in ellipsoids], axis=0))[1])
    return _PersonImage(index, (x0, y0, bw, bh), pre, alpha, top, bottom, depth)


def _clip_box(box, shape):
    """Overlap of an unclipped (x0, y0, w, h) box with a canvas: canvas and local slices, or None."""
    x0, y0, bw, bh = box
    h, w = shape[:2]
    cx0, cy0, cx1, cy1 = max(0, x0), max(0, y0), min(w, x0 + bw), min(h, y0 + bh)
    if cx1 <= cx0 or cy1 <= cy0:
        return None
    return (slice(cy0, cy1), slice(cx0, cx1)), (slice(cy0 - y0, cy1 - y0), slice(cx0 - x0, cx1 - x0))


def _composite_people(canvas: np.ndarray, images: list[_PersonImage]) -> None:
    """Painter's order: far first."""
    for im in sorted(images, key=lambda m: -m.depth):
        cut = _clip_box(im.box, canvas.shape)
        if cut is None:
            continue
        (cs, ls) = cut
        a = im.alpha[ls][..., None]
        canvas[cs] *= 1 - a
        canvas[cs] += im.pre[ls]


def _visible_alphas(stage: Stage, images: list[_PersonImage]) -> dict[int, np.ndarray]:
    """Per person, canvas-sized coverage that survives occlusion by nearer people (painter's)."""
    cw, ch = stage.canvas_size
    order = sorted(images, key=lambda m: -m.depth)
    out = {}
    for k, im in enumerate(order):
        full = np.zeros((ch, cw), np.float32)
        cut = _clip_box(im.box, full.shape)
        if cut is not None:
            full[cut[0]] = im.alpha[cut[1]]
            for nearer in order[k + 1:]:
                c2 = _clip_box(nearer.box, full.shape)
                if c2 is not None:
                    full[c2[0]] *= 1 - nearer.alpha[c2[1]]
        out[im.index] = full
    return out


def _person_truth(stage: Stage, spec: PersonSpec, idx: int, state, ellipsoids, image: _PersonImage | None,
                  visible: np.ndarray | None) -> dict:
    from .synth_body import head_top

    top3 = head_top(ellipsoids)
    sole3 = np.array([top3[0], top3[1], 0.0])
    px = true_pixels(stage, np.stack([top3, sole3]))
    fwd, _ = stage.forward_right()
    row = {
        "id": idx,
        "standing_height_m": spec.height_m,
        "height_m": float(top3[2]),
        "walking": bool(state.walking),
        "head_top_world": top3.tolist(),
        "sole_world": sole3.tolist(),
        "ground_distance_m": float(np.linalg.norm(sole3[:2] - stage.center[:2])),
        "forward_m": float((sole3[:2] - stage.center[:2]) @ fwd[:2]),
        "head_top_px": _px_or_none(px[0]),
        "sole_px": _px_or_none(px[1]),
        "feet_world": [e.center.tolist() for e in ellipsoids if e.part == "shoe"],
    }
    if image is None:
        row.update(silhouette_top_px=None, silhouette_bottom_px=None, box_px=None, in_frame_fraction=0.0,
                   visible_fraction=0.0, occluded_fraction=0.0, occluded=False, cut_by_edge=True)
        return row
    tb = _canvas_to_image(stage, np.stack([image.top_canvas, image.bottom_canvas]))
    full_area = float(image.alpha.sum())
    mask = _image_mask_canvas(stage)
    cut = _clip_box(image.box, mask.shape)
    in_img = float((image.alpha[cut[1]] * mask[cut[0]]).sum()) if cut is not None else 0.0
    vis_canvas = visible * mask
    vis_area = float(vis_canvas.sum())
    vis_img = stage.to_image(vis_canvas) if stage.map_x is not None else vis_canvas
    ys, xs = np.nonzero(vis_img >= 0.5)
    row.update(
        silhouette_top_px=[float(tb[0, 0]), float(tb[0, 1])],
        silhouette_bottom_px=[float(tb[1, 0]), float(tb[1, 1])],
        box_px=[int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max())] if len(xs) else None,
        in_frame_fraction=in_img / full_area,
        visible_fraction=vis_area / full_area,
        occluded_fraction=max(0.0, 1 - vis_area / in_img) if in_img > 0 else 0.0,
    )
    row["occluded"] = row["occluded_fraction"] > 0.02
    row["cut_by_edge"] = row["in_frame_fraction"] < 0.995
    return row


def _add_prop_occlusion(stage: Stage, people: list[dict], images: dict, unpropped: dict, visible: dict) -> None:
    """Truth rows get ``prop_occluded_fraction``: the share of the person's in-image coverage that
    only the props hide (what people nearer hide is not counted again)."""
    mask = _image_mask_canvas(stage)
    for row in people:
        im = images.get(row["id"])
        hidden = 0.0
        if im is not None:
            cut = _clip_box(im.box, mask.shape)
            in_img = float((im.alpha[cut[1]] * mask[cut[0]]).sum()) if cut is not None else 0.0
            if in_img > 0:
                hidden = max(0.0, float(((unpropped[im.index] - visible[im.index]) * mask).sum()) / in_img)
        row["prop_occluded_fraction"] = hidden


def _px_or_none(p):
    return None if np.any(np.isnan(p)) else [float(p[0]), float(p[1])]


def _up_direction_canvas(stage: Stage, ground_xy) -> np.ndarray:
    g = np.array([ground_xy[0], ground_xy[1], 0.0])
    uv, _ = stage.project(np.stack([g, g + [0, 0, 1.0]]))
    v = uv[1] - uv[0]
    return v / (np.linalg.norm(v) + 1e-12)


def render_people_frames(stage: Stage, scene: Scene, only=None):
    """Yield ``(frame_bgr_uint8, truth_row)`` for each frame of the scene's people video (or only
    for the frame indices in ``only``)."""
    from .synth_body import body_ellipsoids, random_outfit

    outfits = []
    for k, spec in enumerate(scene.people):
        seed = spec.outfit_seed if spec.outfit_seed is not None else scene.seed * 1000 + k
        outfits.append(random_outfit(np.random.default_rng(seed), grey_hair=spec.grey_hair))
    photo = Photometry(stage.look, scene.people_frames, stage.camera.image_size, scene.seed + 17)
    static: dict = {}  # the props' layers that never move
    for i in range(scene.people_frames):
        if only is not None and i not in only:
            continue
        canvas = stage.background.copy()
        states, bodies, images = {}, {}, []
        for k, spec in enumerate(scene.people):
            state = _person_world(stage, spec, i, scene.fps)
            if state is None:
                continue
            body = body_ellipsoids(spec.height_m, outfits[k], state, bob_m=spec.bob_m)
            states[k], bodies[k] = state, body
            feet = [e.center for e in body if e.part == "shoe"]
            mid = np.mean(feet, axis=0)[:2]
            _soft_shadow(canvas, stage, mid, (0.16 * spec.height_m, 0.11 * spec.height_m), 0.28,
                         axis=np.r_[np.cross([0, 0, 1.0], [math.sin(state.heading), math.cos(state.heading), 0])[:2], 0])
            im = _render_person(stage, body, k, _up_direction_canvas(stage, state.position))
            if im is not None:
                images.append(im)
        layers = images + _prop_layers(stage, scene.props, i, scene.fps, static) if scene.props else images
        _composite_people(canvas, layers)
        visible = _visible_alphas(stage, layers)
        by_index = {im.index: im for im in images}
        people = [_person_truth(stage, scene.people[k], k, states[k], bodies[k], by_index.get(k), visible.get(k))
                  for k in states]
        if scene.props:
            _add_prop_occlusion(stage, people, by_index, _visible_alphas(stage, images), visible)
        light = photo.light(i)
        if light != 1.0:
            canvas *= light
        yield photo.finish(stage.to_image(canvas), i), {"frame": i, "light": light, "people": people}


def render_people_video(path: str, scene: Scene) -> dict:
    """Render the scene's people video to ``path`` (H.264). Returns the truth::

        {"kind": "people", "scene", "image_size", "fps", "n_frames", "camera": Camera.to_dict(),
         "people": [{"id", "standing_height_m", "grey_hair", "walking"}],
         "frames": [{"frame", "light", "people": [{
             "id", "standing_height_m", "height_m" (head top above the ground now), "walking",
             "head_top_world", "sole_world" (ground point under the head top), "ground_distance_m"
                 (of the sole point from the camera's foot), "forward_m" (along its horizontal view),
             "head_top_px", "sole_px" (Camera.project of those two points),
             "silhouette_top_px", "silhouette_bottom_px" (extremes of the rendered silhouette along
                 the image direction of the vertical, sub-pixel, occlusion ignored),
             "box_px" [x0, y0, x1, y1] inclusive pixel indices of visible coverage >= 0.5 | None,
             "in_frame_fraction", "visible_fraction", "occluded_fraction", "occluded", "cut_by_edge",
             "feet_world" (shoe centres), "prop_occluded_fraction" (only with props: the share
                 of the in-image coverage hidden by the props alone)}]}],
         "props": [{"kind": "LampPost" | "Sign" | "Tape", its fields}] (only with props)}

    A person absent in a frame (not yet entered, or gone) has no entry in that frame; the props
    (static occluders, a fluttering tape) are never people and have no boxes in the truth."""
    stage = build_stage(scene.camera, scene.look)
    rows = []
    with VideoWriter(path, scene.camera.image_size, scene.fps, crf=scene.crf) as vw:
        for image, row in render_people_frames(stage, scene):
            vw.write(image)
            rows.append(row)
    return {
        "kind": "people",
        "scene": scene.name,
        "image_size": list(scene.camera.image_size),
        "fps": scene.fps,
        "n_frames": scene.people_frames,
        "camera": scene.camera.to_dict(),
        "people": [{"id": k, "standing_height_m": p.height_m, "grey_hair": p.grey_hair,
                    "walking": p.speed_mps > 0} for k, p in enumerate(scene.people)],
        "frames": rows,
    } | ({"props": [{"kind": type(p).__name__, **asdict(p)} for p in scene.props]} if scene.props else {})


# ---------------------------------------------------------------------------------- scenes


def visible_half_width_m(camera: Camera, forward_m: float) -> tuple[float, float]:
    """Lateral extent (left, right; metres to the camera's right) of the ground seen at a forward
    distance, along the image row where the ground point straight ahead appears."""
    stage_like = Stage(camera, Look(), camera.image_size, np.zeros(2), camera.K, camera.R, camera.tvec, None, None)
    fwd, right = stage_like.forward_right()
    foot = stage_like.center[:2]
    g = np.r_[foot + forward_m * fwd[:2], 0.0]
    row = camera.project(g[None])[0, 1]
    w = camera.image_size[0]
    pts = camera.ground_points(np.array([[0.0, row], [w - 1.0, row]]))
    lat = (pts[:, :2] - foot) @ right[:2]
    return float(lat[0]), float(lat[1])


def crossing(camera: Camera, height_m: float, forward_m: float, left_to_right: bool = True, *,
             margin_m: float = 0.8, drift_m: float = 0.0, **kw) -> PersonSpec:
    """A person walking across the whole view at a forward distance, entering and leaving it;
    ``drift_m`` changes the distance from start to end (a diagonal walk)."""
    lo, hi = visible_half_width_m(camera, forward_m)
    a, b = (lo - margin_m, hi + margin_m) if left_to_right else (hi + margin_m, lo - margin_m)
    return PersonSpec(height_m, ((forward_m - drift_m / 2, a), (forward_m + drift_m / 2, b)), **kw)


def standard_scenes() -> list[Scene]:
    """The catalogue of scenes for tests, the demo and the benchmarks (short videos)."""
    P = PersonSpec
    out = []

    cam = Camera.from_pose((640, 480), 600, 1.6, 0.0)
    out.append(Scene("level-640", cam, people=(
        crossing(cam, 1.78, 5.5, start_frame=5),
        P(1.64, ((7.0, 4.5), (7.0, 1.0)), speed_mps=1.1, start_frame=20, stay_at_end=True),
    ), people_frames=170, look=Look(ground="grass", seed=1), seed=1, notes="level camera, walker + walk-in-and-stand"))

    cam = Camera.from_pose((640, 480), 560, 2.2, 10.0)
    out.append(Scene("tilt10-640", cam, people=(
        P(1.70, ((5.0, -4.5), (5.0, -0.5)), speed_mps=1.2, stay_at_end=True, start_frame=0),
        crossing(cam, 1.92, 7.5, left_to_right=False, start_frame=30),
    ), people_frames=170, look=Look(ground="pavers", seed=2), seed=2, notes="tilted 10 deg"))

    cam = Camera.from_pose((1280, 720), 1000, 2.8, 18.0)
    out.append(Scene("tilt18-720", cam, people=(
        crossing(cam, 1.58, 6.0, start_frame=0),
        P(1.86, ((11.0, -3.0), (5.0, 0.8), (5.0, 6.0)), speed_mps=1.35, start_frame=10),
    ), people_frames=180, look=Look(ground="asphalt", seed=3), seed=3, notes="1280x720, tilted 18 deg, diagonal walker"))

    cam = Camera.from_pose((640, 480), 620, 1.0, 3.0)
    out.append(Scene("low-cam-1.0", cam, people=(
        crossing(cam, 1.98, 6.0, start_frame=0),
        P(1.61, ((4.5, 0.9),), speed_mps=0, start_frame=0, facing_deg=-20),
    ), people_frames=150, look=Look(ground="grass", seed=4), seed=4, notes="camera 1.0 m high"))

    cam = Camera.from_pose((1280, 720), 950, 3.2, 15.0)
    out.append(Scene("high-cam-3.2", cam, people=(
        crossing(cam, 1.72, 7.0, drift_m=-2.5, start_frame=0),
        P(1.66, ((6.0, -1.5),), speed_mps=0, grey_hair=True, facing_deg=25),
    ), people_frames=170, look=Look(ground="pavers", seed=5), seed=5, notes="camera 3.2 m, tilted 15 deg"))

    cam = Camera.from_pose((640, 480), 600, 1.8, 8.0, roll_deg=5.0)
    out.append(Scene("rolled-5", cam, people=(
        crossing(cam, 1.81, 6.0, left_to_right=False, start_frame=0),
        P(1.69, ((4.5, 1.4),), speed_mps=0),
    ), people_frames=150, look=Look(ground="asphalt", seed=6), seed=6, notes="rolled 5 deg"))

    cam = Camera.from_pose((640, 480), 600, 1.7, 6.0, dist=(-0.25, 0.04, 0.0, 0.0, 0.0))
    out.append(Scene("barrel", cam, people=(
        crossing(cam, 1.76, 5.0, start_frame=0),
        P(1.60, ((6.5, -1.8),), speed_mps=0, grey_hair=True),
    ), people_frames=150, look=Look(ground="pavers", seed=7), seed=7, notes="barrel distortion k1=-0.25"))

    cam = Camera.from_pose((640, 480), 600, 2.0, 8.0)
    out.append(Scene("light-fading", cam, people=(
        crossing(cam, 1.84, 5.5, start_frame=0),
        P(1.67, ((7.5, 4.0), (7.5, -4.5)), speed_mps=1.0, start_frame=40),
    ), people_frames=180, look=Look(ground="asphalt", light_start=1.0, light_end=0.45, seed=8), seed=8,
        notes="global illumination fades to 45%"))

    cam = Camera.from_pose((640, 480), 600, 1.9, 9.0)
    out.append(Scene("two-crossing", cam, people=(
        crossing(cam, 1.62, 5.0, start_frame=0),
        crossing(cam, 1.90, 6.5, left_to_right=False, start_frame=8),
    ), people_frames=170, look=Look(ground="grass", seed=9), seed=9, notes="two walkers cross (occlusion)"))

    cam = Camera.from_pose((1280, 720), 1000, 2.4, 12.0)
    out.append(Scene("three-crossing", cam, people=(
        crossing(cam, 1.60, 5.0, start_frame=0, speed_mps=1.2),
        crossing(cam, 1.76, 6.2, left_to_right=False, start_frame=0, speed_mps=1.4),
        crossing(cam, 1.95, 7.5, start_frame=15, speed_mps=1.1),
    ), people_frames=200, look=Look(ground="pavers", seed=10), seed=10, notes="three walkers cross"))

    cam = Camera.from_pose((640, 480), 600, 1.7, 6.0)
    lo, hi = visible_half_width_m(cam, 5.0)
    out.append(Scene("present-from-frame-0", cam, people=(
        P(1.74, ((5.0, 0.3), (5.0, hi + 0.8)), speed_mps=1.2, wait_frames=60),
        P(1.68, ((6.5, lo + 1.2), (6.5, lo - 0.8)), speed_mps=1.0, start_frame=0),
    ), people_frames=160, look=Look(ground="grass", seed=11), seed=11,
        notes="a person stands in view from frame 0, then walks out; another leaves the view"))
    return out


def render_scene(scene: Scene, folder: str) -> dict:
    """Write ``calibration.mp4``, ``people.mp4`` and ``truth.json`` for a scene into ``folder``.

    Returns ``{"calibration": path, "people": path, "truth": path, "truth_data": dict}`` with
    truth = ``{"scene", "notes", "image_size", "fps", "camera", "calibration": marker truth,
    "people": people truth}`` (see :func:`render_marker_video`, :func:`render_people_video`)."""
    import os

    from .files import write_json_atomic

    os.makedirs(folder, exist_ok=True)
    cal = os.path.join(folder, "calibration.mp4")
    ppl = os.path.join(folder, "people.mp4")
    marker_truth = render_marker_video(cal, scene.camera, fps=scene.fps, seed=scene.seed, crf=scene.crf,
                                       look=scene.look, sweep=scene.marker)
    people_truth = render_people_video(ppl, scene)
    truth = {"scene": scene.name, "notes": scene.notes, "image_size": list(scene.image_size), "fps": scene.fps,
             "camera": scene.camera.to_dict(), "calibration": marker_truth, "people": people_truth}
    path = os.path.join(folder, "truth.json")
    write_json_atomic(path, truth)
    return {"calibration": cal, "people": ppl, "truth": path, "truth_data": truth}
