"""3D person figures for the synthetic videos (see synth.py): a body of ellipsoids posed by a simple
gait model, ray-cast with a per-person z-buffer, shaded like clothed people.

Body frame: origin on the ground under the pelvis, ``fwd`` the heading, ``right`` to its right, Z up.
Proportions follow Drillis & Contini (segment lengths as fractions of the standing height H). The
top of the hair is exactly at H when standing upright; walking lowers the pelvis (and so the head)
by ``bob_m`` at double support and not at all at mid-stance. Soles: the shoes are ellipsoids cut
by the ground plane, flat on Z = 0 while in stance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# ------------------------------------------------------------------------------ appearance

SKIN = [(140, 170, 215), (120, 150, 200), (95, 130, 185), (70, 100, 150), (50, 70, 110), (150, 180, 225)]
HAIR = [(25, 25, 30), (30, 45, 70), (40, 70, 110), (70, 120, 160), (20, 20, 22)]
GREY_HAIR = [(170, 170, 172), (200, 200, 205), (140, 140, 145)]
SHIRTS = [(40, 40, 170), (150, 80, 30), (220, 220, 220), (35, 35, 38), (110, 110, 115), (60, 120, 60),
          (40, 150, 200), (120, 60, 110), (200, 160, 120), (30, 60, 120)]
TROUSERS = [(110, 70, 45), (40, 38, 40), (80, 75, 70), (100, 140, 160), (60, 50, 40), (130, 95, 60)]
SHOES = [(25, 25, 28), (30, 40, 55), (45, 45, 48), (20, 20, 20)]


@dataclass(frozen=True)
class Outfit:
    skin: tuple = SKIN[0]
    hair: tuple = HAIR[0]
    shirt: tuple = SHIRTS[0]
    trousers: tuple = TROUSERS[0]
    shoes: tuple = SHOES[0]
    long_sleeves: bool = False
    hair_m: float = 0.018  # hair thickness on top of the skull


def random_outfit(rng: np.random.Generator, grey_hair: bool = False) -> Outfit:
    pick = lambda xs: tuple(float(v) for v in xs[int(rng.integers(len(xs)))])  # noqa: E731
    hair = pick(GREY_HAIR if grey_hair else HAIR)
    return Outfit(skin=pick(SKIN), hair=hair, shirt=pick(SHIRTS), trousers=pick(TROUSERS), shoes=pick(SHOES),
                  long_sleeves=bool(rng.random() < 0.4), hair_m=float(rng.uniform(0.008, 0.03)))


# ------------------------------------------------------------------------------ geometry


@dataclass
class Ellipsoid:
    """Points ``center + A @ u`` for unit vectors ``u``; coloured ``color`` above ``split_z`` (world)
    and ``color_below`` under it; ``clip_ground`` discards what lies below Z = 0."""

    center: np.ndarray
    A: np.ndarray
    color: tuple
    color_below: tuple | None = None
    split_z: float = -1.0
    clip_ground: bool = False
    part: str = ""

    def top(self) -> tuple[float, np.ndarray]:
        """Highest Z on the surface and the point where it is reached."""
        g = self.A[2, :]
        n = float(np.linalg.norm(g))
        return float(self.center[2] + n), self.center + self.A @ (g / n)


def _limb(p: np.ndarray, q: np.ndarray, r_side: float, r_depth: float, side_dir: np.ndarray, color,
          extend: float = 0.35, **kw) -> Ellipsoid:
    """An ellipsoid along the segment p -> q, overlapping the joints by ``extend`` radii."""
    axis = q - p
    length = float(np.linalg.norm(axis))
    e = axis / length if length > 1e-9 else np.array([0, 0, 1.0])
    s = side_dir - (side_dir @ e) * e
    if np.linalg.norm(s) < 1e-6:
        s = np.cross(e, [0, 1.0, 0])
    s /= np.linalg.norm(s)
    d = np.cross(e, s)
    A = np.column_stack([s * r_side, d * r_depth, e * (length / 2 + extend * max(r_side, r_depth))])
    return Ellipsoid((p + q) / 2, A, color, **kw)


def _tapered(p: np.ndarray, q: np.ndarray, r0: float, r1: float, side_dir: np.ndarray, color, **kw):
    """A limb p -> q thinning from radius r0 to r1: two overlapping ellipsoids."""
    m0 = p + 0.58 * (q - p)
    m1 = p + 0.42 * (q - p)
    return [_limb(p, m0, r0, r0 * 1.05, side_dir, color, extend=0.55, **kw),
            _limb(m1, q, r1, r1 * 1.05, side_dir, color, extend=0.55, **kw)]


def _blob(center, right, fwd, radii, color, **kw) -> Ellipsoid:
    up = np.array([0, 0, 1.0])
    A = np.column_stack([right * radii[0], fwd * radii[1], up * radii[2]])
    return Ellipsoid(np.asarray(center, float), A, color, **kw)


def _rot(v: np.ndarray, axis: np.ndarray, ang: float) -> np.ndarray:
    """Rodrigues rotation of v about a unit axis."""
    c, s = math.cos(ang), math.sin(ang)
    return v * c + np.cross(axis, v) * s + axis * (axis @ v) * (1 - c)


def _knee(hip: np.ndarray, ankle: np.ndarray, thigh: float, shin: float, fwd: np.ndarray) -> np.ndarray:
    """Two-bone IK in the plane of the leg and the heading: the knee bends forwards."""
    v = ankle - hip
    dist = float(np.linalg.norm(v))
    if dist >= thigh + shin - 1e-6:
        return hip + v * thigh / (thigh + shin)
    e = v / dist
    a = (thigh ** 2 - shin ** 2 + dist ** 2) / (2 * dist)
    h = math.sqrt(max(thigh ** 2 - a ** 2, 0.0))
    perp = fwd - (fwd @ e) * e
    perp /= np.linalg.norm(perp) + 1e-12
    return hip + e * a + perp * h


@dataclass(frozen=True)
class GaitState:
    """Where a person is and what their body does at one instant."""

    position: tuple[float, float]  # ground point under the pelvis (world)
    heading: float  # radians, 0 = world +Y, positive towards +X
    walking: bool
    distance_m: float = 0.0  # walked so far (drives the gait phase)
    time_s: float = 0.0  # drives the standing sway


STANCE = 0.6  # stance fraction of a gait cycle
STRIDE = 0.60  # stride length / height (longer strides with straight legs look unnatural to the detector)
SHADING = (0.42, 0.5, 0.12, 0.25)  # ambient, sun, sky, grazing darkening
ARM_ABDUCT_DEG = (7.0, 9.0)  # walking, standing
FEET_APART = (0.045, 0.055)  # foot centre from the body's midline / height: walking, standing
FACE = True


def _foot_track(c: float, stride: float) -> tuple[float, float, float]:
    """(forward position relative to the pelvis, lift, heel-up pitch in radians) of a foot at gait
    cycle count ``c`` (heel strike at integer c)."""
    phi = c - math.floor(c)
    if phi < STANCE:
        rel = 0.3 * stride - phi * stride
        if phi < 0.1:
            pitch = -math.radians(14) * (1 - phi / 0.1)  # toe up after heel strike
        elif phi > 0.4:
            pitch = math.radians(32) * ((phi - 0.4) / 0.2)  # heel off
        else:
            pitch = 0.0
        return rel, 0.0, pitch
    s = (phi - STANCE) / (1 - STANCE)
    sm = s * s * (3 - 2 * s)
    # the foot moves one stride over the ground, at rest when it lifts off and when it lands,
    # while the pelvis moves on (1 - STANCE) of a stride: it lands 0.3 stride ahead of the pelvis
    rel = -0.3 * stride + (sm - (1 - STANCE) * s) * stride
    lift = 0.07 * math.sin(math.pi * s) ** 1.5
    pitch = math.radians(32) * (1 - s) ** 2 - math.radians(14) * s ** 2
    return rel, lift, pitch


def body_ellipsoids(height_m: float, outfit: Outfit, state: GaitState, bob_m: float = 0.04,
                    sway_m: float = 0.012) -> list[Ellipsoid]:
    """The posed body of a person of standing height ``height_m`` (top of the hair)."""
    H = height_m
    fwd = np.array([math.sin(state.heading), math.cos(state.heading), 0.0])
    right = np.cross(fwd, [0, 0, 1.0])
    up = np.array([0, 0, 1.0])
    base = np.array([state.position[0], state.position[1], 0.0])
    stride = STRIDE * H
    thigh, shin, ankle_h = 0.245 * H, 0.246 * H, 0.039 * H
    hip_z = thigh + shin + ankle_h
    if state.walking:
        c = state.distance_m / stride
        phi = c - math.floor(c)
        drop = bob_m * (1 + math.cos(4 * math.pi * (phi - 0.05))) / 2
        lateral = -0.012 * H * math.cos(2 * math.pi * (phi - 0.3))  # over the stance foot
        feet = [_foot_track(c, stride), _foot_track(c + 0.5, stride)]
        arm = [-math.radians(22) * math.cos(2 * math.pi * phi), math.radians(22) * math.cos(2 * math.pi * phi)]
    else:
        w = 2 * math.pi * state.time_s
        drop = 0.0
        lateral = sway_m * math.sin(0.23 * w) + 0.4 * sway_m * math.sin(0.61 * w + 1.0)
        feet = [(0.0, 0.0, 0.0), (0.0, 0.0, 0.0)]
        arm = [math.radians(3) * math.sin(0.3 * w), math.radians(3) * math.sin(0.3 * w + 2)]
    pelvis = base + right * lateral + up * (hip_z - drop)
    out: list[Ellipsoid] = []
    sides = (-1.0, 1.0)  # left, right
    foot_width = (FEET_APART[0] if state.walking else FEET_APART[1]) * H
    for k, sgn in enumerate(sides):
        rel, lift, pitch = feet[k]
        hip = pelvis + right * sgn * 0.052 * H
        # foot: heel-to-toe along fwd; the pitch turns it about the heel (toe up) or the ball (heel up)
        heel_back, toe_fwd = 0.045 * H, 0.11 * H
        ground_pt = base + fwd * rel + right * sgn * foot_width + up * lift
        if pitch < 0:  # toe up, pivot on the heel
            pivot = ground_pt - fwd * heel_back
        else:  # heel up, pivot on the ball of the foot
            pivot = ground_pt + fwd * (0.75 * toe_fwd)
        ang = -pitch  # rotation about `right`: positive turns fwd upwards (toe up)
        ankle_rest = ground_pt + up * ankle_h
        ankle = pivot + _rot(ankle_rest - pivot, right, ang)
        sole_dir = _rot(fwd, right, ang)
        shoe_up = _rot(up, right, ang)
        shoe_c0 = ground_pt + fwd * (0.5 * (toe_fwd - heel_back)) + up * (0.006 * H)
        shoe_c = pivot + _rot(shoe_c0 - pivot, right, ang)
        A = np.column_stack([right * 0.029 * H, sole_dir * 0.082 * H, shoe_up * 0.04 * H])
        out.append(Ellipsoid(shoe_c, A, outfit.shoes, clip_ground=True, part="shoe"))
        knee = _knee(hip, ankle, thigh, shin, fwd)
        out += _tapered(knee, ankle, 0.037 * H, 0.028 * H, right, outfit.trousers, part="shin")
        out += _tapered(hip, knee, 0.056 * H, 0.040 * H, right, outfit.trousers, part="thigh")
    # torso: pelvis, waist, chest, shoulders (shirt above the belt, trousers below)
    lean = fwd * (0.02 * H if state.walking else 0.0)  # the upper body leans slightly forwards
    belt = pelvis[2] + 0.05 * H
    out.append(_blob(pelvis + up * 0.015 * H, right, fwd, (0.104 * H, 0.064 * H, 0.075 * H), outfit.shirt,
                     color_below=outfit.trousers, split_z=belt, part="pelvis"))
    out.append(_blob(pelvis + up * 0.105 * H + 0.4 * lean, right, fwd, (0.090 * H, 0.058 * H, 0.085 * H),
                     outfit.shirt, part="waist"))
    out.append(_blob(pelvis + up * 0.205 * H + 0.8 * lean, right, fwd, (0.108 * H, 0.064 * H, 0.095 * H),
                     outfit.shirt, part="chest"))
    shoulder_z = pelvis[2] + (0.818 - 0.53) * H
    neck_base = np.array([pelvis[0], pelvis[1], shoulder_z]) + lean
    for k, sgn in enumerate(sides):
        sh = neck_base - up * 0.035 * H + right * sgn * 0.106 * H
        swing = arm[k]
        abduct = math.radians(ARM_ABDUCT_DEG[0] if state.walking else ARM_ABDUCT_DEG[1])
        dir_up = _rot(_rot(-up, fwd, -sgn * abduct), right, swing)  # upper arm direction
        elbow = sh + dir_up * 0.172 * H
        bend = math.radians(14) + max(swing, 0) * 0.9
        dir_fore = _rot(dir_up, right, bend)
        wrist = elbow + dir_fore * 0.146 * H
        out += _tapered(sh, elbow, 0.032 * H, 0.026 * H, right, outfit.shirt, part="upper_arm")
        fore_col = outfit.shirt if outfit.long_sleeves else outfit.skin
        out += _tapered(elbow, wrist, 0.025 * H, 0.018 * H, right, fore_col, part="forearm")
        hand_end = wrist + dir_fore * 0.08 * H
        out.append(_limb(wrist, hand_end, 0.013 * H, 0.026 * H, right, outfit.skin, extend=0.1, part="hand"))
    # neck, head, hair: the top of the hair is at H - drop
    top = H - drop
    head_half = 0.062 * H
    hair = outfit.hair_m
    head_c = np.array([pelvis[0], pelvis[1], top - hair - head_half]) + fwd * 0.008 * H + lean
    out.append(_limb(head_c - up * 0.095 * H - fwd * 0.01 * H, head_c - up * 0.03 * H, 0.032 * H, 0.034 * H,
                     right, outfit.skin, part="neck"))
    out.append(_blob(head_c, right, fwd, (0.042 * H, 0.053 * H, head_half), outfit.skin, part="head"))
    if FACE:
        out += _face(head_c, right, fwd, H, outfit)
    hair_c = head_c - fwd * 0.012 * H + up * 0.025 * H  # covers the top and the back, not the face
    hz = top - hair_c[2]
    out.append(_blob(hair_c, right, fwd, (0.042 * H + hair * 0.8, 0.053 * H + hair * 0.5, hz), outfit.hair, part="hair"))
    return out


def _face(head_c, right, fwd, H, outfit: Outfit) -> list[Ellipsoid]:
    """Eyes, brows, nose, mouth and ears: small ellipsoids just proud of the head's surface."""
    up = np.array([0, 0, 1.0])
    skin = np.asarray(outfit.skin, float)
    dark = tuple(0.35 * skin)
    out = []
    front = 0.053 * H
    for sgn in (-1, 1):
        out.append(_blob(head_c + fwd * front * 0.86 + right * sgn * 0.017 * H + up * 0.008 * H, right, fwd,
                         (0.008 * H, 0.004 * H, 0.004 * H), (40, 35, 35), part="eye"))
        out.append(_blob(head_c + fwd * front * 0.86 + right * sgn * 0.018 * H + up * 0.017 * H, right, fwd,
                         (0.011 * H, 0.004 * H, 0.003 * H), tuple(0.6 * np.asarray(outfit.hair, float) + 0.4 * skin * 0.4),
                         part="brow"))
        out.append(_blob(head_c + right * sgn * 0.041 * H - fwd * 0.004 * H, right, fwd,
                         (0.006 * H, 0.012 * H, 0.017 * H), tuple(0.9 * skin), part="ear"))
    out.append(_blob(head_c + fwd * front * 0.98 - up * 0.006 * H, right, fwd, (0.006 * H, 0.01 * H, 0.013 * H),
                     outfit.skin, part="nose"))
    out.append(_blob(head_c + fwd * front * 0.8 - up * 0.03 * H, right, fwd, (0.012 * H, 0.006 * H, 0.003 * H),
                     dark, part="mouth"))
    return out


def head_top(ellipsoids: list[Ellipsoid]) -> np.ndarray:
    """The highest point of the head and hair (world)."""
    best = max((e.top() for e in ellipsoids if e.part in ("head", "hair")), key=lambda t: t[0])
    return best[1]


# ------------------------------------------------------------------------------ ray casting


def raycast(center: np.ndarray, ray_planes: tuple[np.ndarray, np.ndarray, np.ndarray],
            ellipsoids: list[Ellipsoid], sun: np.ndarray,
            boxes: list[tuple[int, int, int, int]]) -> tuple[np.ndarray, np.ndarray]:
    """Shade the nearest hit of each ray among the ellipsoids.

    ``ray_planes`` are the x, y, z world components (each (h, w), any common scale per ray) of
    the rays from ``center``; ``boxes[k]`` the (x0, x1, y0, y1) window of the ray grid that
    ellipsoid k can cover. Returns colour (h, w, 3) float32 and the hit mask (h, w)."""
    DX, DY, DZ = ray_planes
    h, w = DX.shape
    zbuf = np.full((h, w), np.inf, np.float32)
    color = np.zeros((h, w, 3), np.float32)
    for e, (x0, x1, y0, y1) in zip(ellipsoids, boxes):
        if x1 <= x0 or y1 <= y0:
            continue
        dx, dy, dz = DX[y0:y1, x0:x1], DY[y0:y1, x0:x1], DZ[y0:y1, x0:x1]
        M = np.linalg.inv(e.A)
        o = M @ (center - e.center)
        Q = M.T @ M  # a = d^T Q d, b = d . (M^T o)
        q = (M.T @ o).astype(np.float32)
        Q = Q.astype(np.float32)
        a = (Q[0, 0] * dx * dx + Q[1, 1] * dy * dy + Q[2, 2] * dz * dz
             + 2 * (Q[0, 1] * dx * dy + Q[0, 2] * dx * dz + Q[1, 2] * dy * dz))
        b = q[0] * dx + q[1] * dy + q[2] * dz
        c0 = np.float32(o @ o - 1.0)
        disc = b * b - a * c0
        hit = disc > 0
        if not np.any(hit):
            continue
        iy, ix = np.nonzero(hit)
        bb, aa = b[iy, ix], a[iy, ix]
        sh = (-bb - np.sqrt(disc[iy, ix])) / aa
        dvec = np.stack([dx[iy, ix], dy[iy, ix], dz[iy, ix]], axis=1)
        ok = (sh > 0) & (sh < zbuf[y0:y1, x0:x1][iy, ix])
        if e.clip_ground:  # the part below the ground is not there
            ok &= center[2] + sh * dvec[:, 2] >= 0
        if not np.any(ok):
            continue
        iy, ix, sh, dvec = iy[ok], ix[ok], sh[ok], dvec[ok]
        p = center[None, :] + sh[:, None] * dvec
        uvw = (p - e.center) @ M.T  # unit-sphere coordinates of the hit
        n = uvw @ M  # the normal in world: M^T uvw
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        base = np.tile(np.asarray(e.color, np.float32), (len(sh), 1))
        if e.color_below is not None:
            base[p[:, 2] < e.split_z] = np.asarray(e.color_below, np.float32)
        amb, dif, sky, graze = SHADING
        lam = amb + dif * np.clip(n @ sun, 0, None) + sky * (n[:, 2] + 1) / 2
        view = -dvec / np.linalg.norm(dvec, axis=1, keepdims=True)
        rim = 1.0 - graze * (1 - np.clip(np.einsum("ij,ij->i", n, view), 0, 1)) ** 2  # darker at grazing
        zbuf[y0:y1, x0:x1][iy, ix] = sh
        color[y0:y1, x0:x1][iy, ix] = base * (lam * rim)[:, None]
    return color, np.isfinite(zbuf)
