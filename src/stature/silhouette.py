"""Head top and sole of one person from their pixels: the foreground inside their (enlarged) box.

The detector's box is only a hint (its bottom can stop at the knees). Inside the box grown a
little sideways and upwards and a lot downwards, the person is the foreground connected to the
box's core. Everything is done in an *upright* frame: the region is rotated so that the world's
vertical at the person (``up``, e.g. :meth:`Camera.vertical_direction_px`) points straight up
the image, so a rolled camera or a person near a distorted corner is measured along the true
vertical.

Shadows: a shadow detector (MOG2's) also flags grey hair and dark clothing seen against a
lighter background as "shadow". Shadow-labelled pixels are taken as person in the upper part of
the silhouette (nothing else casts shadows there) and as ground in the lower part. A soft cast
shadow on the ground that is dark enough to pass as foreground is cut off where the silhouette's
bottom widens into a blob well wider than the feet and made of pixels that are darkened
background.

Sub-pixel edges: each column's top (bottom) edge is placed by the partial coverage of its
boundary pixels, estimated from the colour difference to the background (the anti-aliasing of
the edge: a pixel half covered by the person differs from the background half as much as a full
one). The head top is the vertex of a parabola fitted to the column edges around the highest
point; the sole is the mean bottom edge of the columns that reach the lowest line.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy.signal import find_peaks

from .motion import FOREGROUND, SHADOW, shadow_like

UPPER_FRACTION = 0.7  # shadow labels count as person above this fraction of the height from the sole
EDGE_MARGIN_PX = 2.0  # a person whose pixels come this close to the frame's edge is cut by it ...
EDGE_MARGIN_FRAC = 0.008  # ... a sole this share of the frame's height from its bottom too (coding blurs
# the last rows: feet cut by the bottom edge left 3 px of ground showing at 720p, read 1.56 m for 1.81 m)
BOX_BOTTOM_GAP = 0.05  # (of the height) shoes this near the frame's bottom: a detector's box that runs
# on to it does not alone make the person cut (fresh 103-4: shoes 7-11 px above the bottom of 720 rows,
# 275 px tall, the box always to the last row: never measured). Only for someone no other box is near:
# vtest.avi's blonde woman walking at the bottom with her pair lost her track where it applied to all
MAX_TILT_DEG = 20.0  # of the upper body's axis (a walker's legs are never upright)
MIN_ASPECT = 1.2  # height / width of an upright person (a walker's stride is wide)
HEAD_FRACTION = 0.15  # the top part of the silhouette that is cleaned of specks and spurs ...
HEAD_OPENING = 0.05  # ... by an opening with a disk of this diameter (of the height; a head is ~0.13)
FEET_FRACTION = 0.1  # the bottom part of the silhouette where a cast shadow may join it
_OPEN_KERNEL = np.ones((3, 3), np.uint8)
_ROW_GAP_KERNEL = np.ones((3, 1), np.uint8)  # closes gaps one row tall
# foreground thinner than this (pixels, vertically) is no body part: a fluttering tape or wire, a
# line of compression residue; left in, it joins a person to the things it runs through
_THIN_KERNEL = np.ones((5, 1), np.uint8)
OUTLINE_DISTANCE = 16.0  # colour distance (grey levels, RGB) from the background that is foreground
GROUND_SHADOW_DARKEST = 0.45  # a cast shadow keeps at least this share of the ground's brightness (darker: shoes)


@dataclass(frozen=True)
class Silhouette:
    head: np.ndarray  # (2,) image pixel of the head top
    sole: np.ndarray  # (2,) image pixel of the sole, on the vertical through the head
    box: np.ndarray  # (4,) tight box of the person's pixels, xyxy in the image
    height_px: float  # head-to-sole length along the vertical
    foreground: float  # fraction of the detector box covered by the person's pixels
    touches_edge: bool
    upright: bool
    # image x of the dips between head-like peaks along the top of the pixels: people side by
    # side whose pixels merged (empty for one person), see :func:`head_peaks`
    splits: tuple = ()
    # the person's pixels (bool) in the upright region, mapped back to the image by
    # ``pixels_in_image`` (None without a mask)
    pixels: np.ndarray | None = field(default=None, compare=False, repr=False)
    region: "_Upright | None" = field(default=None, compare=False, repr=False)
    # cut only in that the detector's box reaches the frame's bottom, the person's pixels ending
    # within BOX_BOTTOM_GAP of their height above it: whole if no one else is near (the pipeline decides)
    box_cut_only: bool = False

    @property
    def heads(self) -> int:
        return len(self.splits) + 1

    def pixels_in_image(self) -> np.ndarray:
        """(N, 2) image x, y of the person's pixels' centres (empty without a mask)."""
        if self.pixels is None or self.region is None:
            return np.zeros((0, 2))
        return self.region.to_image(np.argwhere(self.pixels)[:, ::-1].astype(float))


@dataclass(frozen=True)
class _Upright:
    """An image region rotated so that ``up`` points to -y: ``A`` maps image -> upright pixels."""

    A: np.ndarray  # 2x3
    Ainv: np.ndarray  # 2x3
    size: tuple[int, int]  # (w, h) of the upright region

    def to_image(self, pts: np.ndarray) -> np.ndarray:
        pts = np.asarray(pts, float).reshape(-1, 2)
        return pts @ self.Ainv[:, :2].T + self.Ainv[:, 2]

    def warp(self, img: np.ndarray, nearest: bool = False) -> np.ndarray:
        flags = cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR
        return cv2.warpAffine(img, self.A, self.size, flags=flags, borderMode=cv2.BORDER_CONSTANT, borderValue=0)


def locate_person(frame: np.ndarray, mask: np.ndarray | None, background: np.ndarray | None,
                  box, up=(0.0, -1.0), coarse_mask: bool = False, unseen: np.ndarray | None = None) -> Silhouette | None:
    """The person's head top and sole near the detector ``box``; None when no person pixels are
    there (no foreground: a detection of something static, or a false one). ``coarse_mask``: the
    mask was made on shrunk frames and grown back (blocks of pixels); its outline is then redrawn
    to the pixel from the colour difference to the background (:func:`_sharpen_outline`).
    ``unseen``: the pixels (bool, frame-sized) whose background is a painted-in guess."""
    box = np.asarray(box, float)
    h_img, w_img = frame.shape[:2]
    if mask is None:
        return _from_box(box, (w_img, h_img))
    bw, bh = box[2] - box[0], box[3] - box[1]
    if bw < 2 or bh < 4:
        return None
    for _ in range(2):  # a box that stops at the chin: the person's pixels run out of the region's top
        region = _upright_region(box, np.asarray(up, float), (w_img, h_img))
        m = region.warp(mask, nearest=True)
        img = region.warp(frame)
        bg = region.warp(background) if background is not None else None
        if coarse_mask and bg is not None:
            m = _sharpen_outline(m, img, bg)
        inside = region.warp(np.full((h_img, w_img), 255, np.uint8), nearest=True) > 0
        core_box = _box_in_upright(region, box, CORE_INSET)
        guess = region.warp(unseen.view(np.uint8), nearest=True) > 0 if unseen is not None else None  # (no copy)
        person, person_like = _person_pixels(m, img, bg, core_box, _box_in_upright(region, box), guess)
        if person is None:
            return None
        if not (person[0] & inside[0]).any():
            break
        box = box - np.array([0.0, HEAD_ROOM * bh, 0.0, 0.0])
    rows = np.flatnonzero(person.any(axis=1))
    cols = np.flatnonzero(person.any(axis=0))
    top_x, top_y = _top_edge(person, img, bg)
    bottom = _bottom_edge(person, img, bg)
    head_u = np.array([top_x, top_y])
    sole_u = np.array([top_x, bottom])
    head, sole = region.to_image(np.stack([head_u, sole_u]))
    corners = region.to_image(np.array([[cols[0] - 0.5, rows[0] - 0.5], [cols[-1] + 0.5, rows[0] - 0.5],
                                        [cols[0] - 0.5, rows[-1] + 0.5], [cols[-1] + 0.5, rows[-1] + 0.5]]))
    tight = np.r_[corners.min(axis=0), corners.max(axis=0)]
    near_bottom = h_img - 1 - max(EDGE_MARGIN_PX, EDGE_MARGIN_FRAC * h_img)
    height_px = float(bottom - top_y)
    near = _near_outside(inside)
    lowest = _lowest_edge(person, rows, cols, region)
    cut = _touches_edge(person, inside, near=near) or _box_at_side_or_top(box, (w_img, h_img)) \
        or lowest >= near_bottom or _head_runs_out(m, near, top_x, top_y, height_px) \
        or _feet_run_out(person_like, person, cols, rows[-1], height_px, near) \
        or _headless_at_top(person, inside, top_x, top_y, height_px)
    box_at_bottom = bool(box[3] >= near_bottom)
    box_cut_only = not cut and box_at_bottom and h_img - lowest <= BOX_BOTTOM_GAP * height_px
    width_px = float(cols[-1] - cols[0] + 1)
    upright = height_px / max(width_px, 1.0) >= MIN_ASPECT and _tilt_deg(person[:int(top_y + height_px / 2)]) <= MAX_TILT_DEG
    cx0, cy0, cx1, cy1 = core_box
    fg = float(person[max(0, cy0):cy1, max(0, cx0):cx1].mean()) if cy1 > cy0 and cx1 > cx0 else 0.0
    _, dips = head_peaks(person)
    splits = tuple(float(region.to_image(np.array([[d, top_y]]))[0, 0]) for d in dips)
    return Silhouette(head, sole, tight, height_px, fg, cut or box_at_bottom, upright, splits, person, region,
                      box_cut_only)


APART_PX = 4.0  # people whose pixels come no closer than this are seen apart (2 px: vtest.avi 100 matched of 114, 4 px: 102)


def seen_apart(a: Silhouette, b: Silhouette, gap_px: float = APART_PX) -> bool:
    """Are the two people's pixels separate, no pixel of one within ``gap_px`` of the other's,
    and does neither one's head top or sole lie inside the other's box (grown by ``gap_px``)?
    Then neither hides or spoils the other's head top and sole, although their boxes overlap (a
    couple walking side by side with daylight between them): wherever one person hides part of
    another, the hidden one's pixels end against the hider's. Without pixels (no mask): False."""
    pa, pb = a.pixels_in_image(), b.pixels_in_image()
    if not len(pa) or not len(pb):
        return False
    for s, o in ((a, b), (b, a)):
        grown = o.box + np.array([-gap_px, -gap_px, gap_px, gap_px])
        for pt in (s.head, s.sole):
            if grown[0] <= pt[0] <= grown[2] and grown[1] <= pt[1] <= grown[3]:
                return False
    ia, ib = np.round(pa).astype(int), np.round(pb).astype(int)
    lo = np.minimum(ia.min(axis=0), ib.min(axis=0))
    hi = np.maximum(ia.max(axis=0), ib.max(axis=0))
    ia, ib = ia - lo, ib - lo
    canvas = np.zeros((hi[1] - lo[1] + 1, hi[0] - lo[0] + 1), np.uint8)
    canvas[ia[:, 1], ia[:, 0]] = 1
    k = 2 * int(np.ceil(gap_px)) + 1
    near = cv2.dilate(canvas, np.ones((k, k), np.uint8))
    return not near[ib[:, 1], ib[:, 0]].any()


# ---------------------------------------------------------------------- the upright region
def _upright_region(box: np.ndarray, up: np.ndarray, size) -> _Upright:
    bw, bh = box[2] - box[0], box[3] - box[1]
    x0, x1 = box[0] - 0.25 * bw, box[2] + 0.25 * bw
    y0, y1 = box[1] - 0.12 * bh, box[3] + 0.4 * bh
    up = up / np.linalg.norm(up)
    angle = np.degrees(np.arctan2(up[0], -up[1]))  # 0 when up is -y; positive when up leans right
    c = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
    if abs(angle) < 0.2:
        A = np.array([[1.0, 0, -np.floor(x0)], [0, 1.0, -np.floor(y0)]])
        w, h = int(np.ceil(x1) - np.floor(x0)), int(np.ceil(y1) - np.floor(y0))
    else:
        t = np.radians(angle)
        R = np.array([[np.cos(t), np.sin(t)], [-np.sin(t), np.cos(t)]])  # turns `up` to -y
        half = np.abs(R) @ np.array([(x1 - x0) / 2, (y1 - y0) / 2])
        w, h = int(np.ceil(2 * half[0])), int(np.ceil(2 * half[1]))
        A = np.c_[R, np.array([(w - 1) / 2, (h - 1) / 2]) - R @ c]
    Ainv = cv2.invertAffineTransform(A)
    return _Upright(A, Ainv, (max(w, 1), max(h, 1)))


def _box_in_upright(region: _Upright, box: np.ndarray, inset=(0.0, 0.0, 0.0, 0.0)) -> tuple[int, int, int, int]:
    """Bounds, in upright pixels, of the detector box shrunk by ``inset`` (fractions of its width /
    height from the left, top, right, bottom)."""
    bw, bh = box[2] - box[0], box[3] - box[1]
    x0, y0 = box[0] + inset[0] * bw, box[1] + inset[1] * bh
    x1, y1 = box[2] - inset[2] * bw, box[3] - inset[3] * bh
    pts = np.array([[x0, y0], [x1, y0], [x0, y1], [x1, y1]])
    u = pts @ region.A[:, :2].T + region.A[:, 2]
    lo, hi = u.min(axis=0), u.max(axis=0)
    return int(np.floor(lo[0])), int(np.floor(lo[1])), int(np.ceil(hi[0])) + 1, int(np.ceil(hi[1])) + 1


CORE_INSET = (0.3, 0.1, 0.3, 0.2)  # the detector box's central part: surely the person if anywhere
HEAD_ROOM = 0.25  # how much higher (of the box's height) to look when the person runs out of the region's top


# ---------------------------------------------------------------------- person pixels
def _sharpen_outline(m: np.ndarray, img: np.ndarray, bg: np.ndarray) -> np.ndarray:
    """A coarse foreground mask with its outline redrawn to the pixel: within two pixels of the
    outline a pixel is foreground when its colour is farther than OUTLINE_DISTANCE from the
    background's (MOG2's own test at its smallest variance); deeper inside it stays foreground,
    farther out background. The sub-pixel edges (:func:`_column_edges`) need the first person
    pixel of each column to be the boundary pixel, as a full-size mask gives it."""
    fg = (m == FOREGROUND).astype(np.uint8)
    k = np.ones((5, 5), np.uint8)
    inner, outer = cv2.erode(fg, k).astype(bool), cv2.dilate(fg, k).astype(bool)
    d = img.astype(np.int16) - bg.astype(np.int16)
    far = np.einsum("ijk,ijk->ij", d, d, dtype=np.int32) > OUTLINE_DISTANCE ** 2
    out = m.copy()
    band = outer & ~inner
    out[band & far & (m != SHADOW)] = FOREGROUND
    out[band & ~far & (m == FOREGROUND)] = 0
    return out


def _person_pixels(m: np.ndarray, img: np.ndarray, bg: np.ndarray | None, core, box,
                   guess: np.ndarray | None = None) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The person's pixels (None: none there), and the person-like pixels of the whole region
    they were chosen from (cleaned foreground, shadow labels above the legs)."""
    fg = cv2.morphologyEx((m == FOREGROUND).astype(np.uint8), cv2.MORPH_OPEN, _THIN_KERNEL).astype(bool)
    shadow = m == SHADOW
    blob = _person_components(fg, core, box)
    if blob is None or not blob.any():
        return None, None
    rows = np.flatnonzero(blob.any(axis=1))
    top, bottom = rows[0], rows[-1]
    upper_limit = int(bottom - UPPER_FRACTION * (bottom - top))
    # shadow labels in the upper part are the person (grey hair, dark clothes)
    person = fg.copy()
    person[:upper_limit + 1] |= shadow[:upper_limit + 1]
    # around the head an opening with a disk drops specks and spurs narrower than it (video
    # compression rings around moving edges, a background that is not quite the scene behind a
    # still person) but keeps the round head; the partly covered outline pixels are measured
    # from colour later. Lower down it would cut thin legs apart
    head_end = int(top + HEAD_FRACTION * (bottom - top)) + 1
    k = max(3, int(round(HEAD_OPENING * (bottom - top))) | 1)  # a disk well inside the head's width
    disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
    head = person[:head_end].astype(np.uint8)
    if guess is not None:
        # where the background is a painted-in guess (behind a still person), first a gap one row
        # tall is closed: a row where the hair matched the guess left the hair above it a band
        # thinner than the disk, and the opening took it (a standing 1.90 m man read -3.9 cm).
        # Elsewhere it is not: everywhere, it moved the CCTV stand-in's small walkers' head tops
        # (one 1.55 m walker read 1.87 m)
        closed = cv2.morphologyEx(head, cv2.MORPH_CLOSE, _ROW_GAP_KERNEL)
        head = np.where(guess[:head_end], closed, head)
    opened = cv2.morphologyEx(head, cv2.MORPH_OPEN, disk)
    if guess is not None and guess[:head_end].any():
        opened = _with_hair_kept(head, opened, guess[:head_end], k)
    person[:head_end] = opened.astype(bool)
    if not person.any():  # a small speck of a blob: the opening took it all
        return None, None
    if bg is None:
        return _person_components(person, core, box), person
    cut = _cut_ground_shadow(person, img, bg)
    kept = _person_components(cut, core, box, img, bg)
    if kept is None:
        return None, cut
    if cut is not person:
        kept, cut = _with_feet_rejoined(kept, cut, person, core, box)
    return _with_head_above(kept, cut, img, bg, box), cut


HAIR_OPENING = 1 / 3  # of the head's disk: hair pieces wide enough for a disk this much smaller are kept


def _with_hair_kept(head: np.ndarray, opened: np.ndarray, guess: np.ndarray, k: int) -> np.ndarray:
    """Where the background is a painted-in guess (behind a still person), grey hair (MOG2:
    shadow) that matched it in places falls apart into pieces narrower than the head's disk
    (``k`` px), and the opening takes them all: on fresh seed 107 a column 4 px wide split a
    still man's white hair in two and his head top read 8.7 px low (-4.3 cm). Pieces of the
    guess's part that the opening took are given back where each alone is wide enough for a disk
    a third as wide (at least 5 px), lies within the head's width near its top and touches the
    head. Not kept: the guess's halo, a band of foreground 2-5 px wide along a still head's
    outline (taken whole, low-cam-1.0's still woman read -0.3 -> +2.0 cm), and strips beside the
    head where the guess differs from the scene (fresh 47-1's still man, -0.3 -> +1.8 cm)."""
    small_k = max(5, int(round(HAIR_OPENING * k)) | 1)
    if small_k >= k:  # a small person's disk is already this small
        return opened
    small_disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (small_k, small_k))
    kept = opened.astype(bool)
    rows = np.flatnonzero(kept.any(axis=1))
    if not len(rows):
        return opened
    cols = np.flatnonzero(kept[rows[0]:rows[0] + k // 2 + 1].any(axis=0))  # the head's width near its top
    small = cv2.morphologyEx(head, cv2.MORPH_OPEN, small_disk).astype(bool)
    pieces = (small & ~kept & guess).astype(np.uint8)
    pieces = cv2.morphologyEx(pieces, cv2.MORPH_OPEN, small_disk)  # each wide enough alone (no band along the head)
    pieces[:, :cols[0]] = 0
    pieces[:, cols[-1] + 1:] = 0
    n, labels = cv2.connectedComponents(pieces | opened, connectivity=8)
    touching = np.zeros(n, bool)
    touching[labels[kept]] = True
    touching[0] = False
    return (kept | (touching[labels] & (pieces > 0))).astype(np.uint8)


FEET_GAP = 0.05  # person-like pixels this close (of the height) under a silhouette's bottom ...
FEET_BELOW = 0.15  # ... and reaching on to this far below it may be its feet ...
FEET_BREAKS = 0.02  # ... across breaks this many rows tall (of the height)


def _lowest_edge(person: np.ndarray, rows: np.ndarray, cols: np.ndarray, region: _Upright) -> float:
    """The image y of the bottom edge of the person's lowest pixel (not of their box in the upright
    region, whose corner lies ``width x sin(roll)`` lower on a rolled view: 11 px for a man 125 px
    wide at 5 deg, who then read as cut by the frame's bottom with his shoes 4.5 px above it)."""
    reach = int(np.ceil(abs(region.Ainv[1, 0]) * (cols[-1] - cols[0] + 1))) + 1
    low = np.argwhere(person[max(0, rows[-1] - reach):rows[-1] + 1])
    low[:, 0] += max(0, rows[-1] - reach)
    return float(region.to_image(low[:, ::-1].astype(float))[:, 1].max()) + 0.5


def _feet_run_out(person_like: np.ndarray, person: np.ndarray, cols: np.ndarray, bottom: int, height_px: float,
                  near: np.ndarray | None) -> bool:
    """Do person-like pixels left out of the silhouette (``person_like`` less ``person``) begin
    just under its bottom row, within its columns, and run on to the frame's edge (``near``:
    pixels beside outside-the-frame ones)? Then they may be its feet, cut off from the legs by rows that matched the
    background (dark trousers MOG2 calls shadow in fading light) and cut by the frame: the sole is
    not known. (A person 375 px tall whose feet were cut by the bottom of a 1280x720 frame, and
    whose legs broke 37 px above it, read 1.865 m for 1.940 in 19 frames.)"""
    if near is None:
        return False
    gap, reach = int(np.ceil(FEET_GAP * height_px)), int(np.ceil(FEET_BELOW * height_px))
    breaks = int(np.ceil(FEET_BREAKS * height_px))
    below = np.zeros_like(person)
    below[bottom + 1:bottom + 1 + reach, cols[0]:cols[-1] + 1] = True
    below &= person_like & ~person
    joined = cv2.dilate(below.astype(np.uint8), np.ones((2 * breaks + 1, 1), np.uint8))  # across the breaks
    n, labels = cv2.connectedComponents(joined, connectivity=8)
    for k in range(1, n):
        piece = (labels == k) & below
        if piece.any() and np.flatnonzero(piece.any(axis=1))[0] <= bottom + gap and (piece & near).any():
            return True
    return False


PIECE_DISTANCE = 32.0  # a piece apart from the body differs from the background this much (median, RGB)


def _person_components(binary: np.ndarray, core, box, img: np.ndarray | None = None,
                       bg: np.ndarray | None = None) -> np.ndarray | None:
    """The person's pixels among ``binary``: pieces (connected across one-pixel gaps) with a real
    share of the detector box's core, plus sizeable pieces lying within the box (a head whose neck
    matched the background, a leg whose knee did) that differ from the background (given ``img``
    and ``bg``: the median colour distance of their pixels to it at least PIECE_DISTANCE). A lamp
    post's edge that the video's coding made flicker (median 21), joined to a man walking behind
    the sign on it on vtest.avi, put his sole 20 px under his shoes: 2.05 m for 1.77."""
    cx0, cy0, cx1, cy1 = core
    bridged = cv2.dilate(binary.astype(np.uint8), _OPEN_KERNEL)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(bridged, connectivity=8)
    if n <= 1:
        return None
    inner = labels[max(0, cy0):max(0, cy1), max(0, cx0):max(0, cx1)]
    counts = np.bincount(inner.ravel(), minlength=n)
    counts[0] = 0
    if counts.sum() == 0:
        return None
    keep = counts >= max(3, 0.1 * counts.max())
    bx0, by0, bx1, by1 = box
    bw, bh = bx1 - bx0, by1 - by0
    x, y, w, h, area = (stats[:, k] for k in range(5))
    within = (x >= bx0 - 0.1 * bw) & (x + w <= bx1 + 0.1 * bw) & (y >= by0 - 0.1 * bh) & (y < by1) \
        & (area >= 0.01 * bw * bh)
    within[0] = False  # the label of what is not foreground (its box is the whole crop)
    if img is not None and bg is not None:
        for k in np.flatnonzero(within & ~keep):
            piece = (labels == k) & binary
            distance = np.linalg.norm(img[piece].astype(np.float32) - bg[piece].astype(np.float32), axis=1)
            within[k] = np.median(distance) >= PIECE_DISTANCE
    keep |= within
    keep[0] = False
    kept = binary & keep[labels]
    return kept if kept.any() else None  # only a speck of a neighbour reached into the core: no person


HEAD_GAP = 0.15  # a head cut off the body by a face that matched the background: gap (of the box's height) ...
HEAD_GAP_FILLED = 0.5  # ... whose pixels under the head differ in colour from the background this often


def _with_head_above(kept: np.ndarray, person: np.ndarray, img: np.ndarray, bg: np.ndarray, box) -> np.ndarray:
    """The person's pixels with their head back where only the hair passed as foreground: a
    piece of ``person`` left out by :func:`_person_components` that lies above the body's top,
    within the detector box and over the shoulders' columns, a gap of at most HEAD_GAP of the box's
    height above them, that gap (under the piece) mostly of colours unlike the background (the face
    is there; MOG2 took it for background in a dim scene: a 1.93 m walker read 1.60 m for 15 frames)."""
    rows = np.flatnonzero(kept.any(axis=1))
    if not len(rows):
        return kept
    top = int(rows[0])
    bx0, by0, bx1, by1 = box
    bw, bh = bx1 - bx0, by1 - by0
    shoulders = np.flatnonzero(kept[top:top + max(2, int(0.1 * bh))].any(axis=0))
    rest = person & ~kept
    rest[top:] = False
    if not rest.any():
        return kept
    n, labels, stats, _ = cv2.connectedComponentsWithStats(cv2.dilate(rest.astype(np.uint8), _OPEN_KERNEL), connectivity=8)
    out = kept
    for j in range(1, n):
        x, y, w, h, _ = stats[j]
        piece = rest & (labels == j)
        area = int(piece.sum())
        bottom = y + h - 1
        if not (y >= by0 - 0.1 * bh and top - bottom <= HEAD_GAP * bh and area >= 0.002 * bw * bh
                and x >= shoulders[0] - 0.1 * bw and x + w <= shoulders[-1] + 1 + 0.1 * bw):
            continue
        gap = slice(bottom + 1, top)
        if top - bottom > 1:
            d = img[gap, x:x + w].astype(np.int16) - bg[gap, x:x + w].astype(np.int16)
            far = np.einsum("ijk,ijk->ij", d, d, dtype=np.int32) > OUTLINE_DISTANCE ** 2
            if far.mean() < HEAD_GAP_FILLED:
                continue
        out = out | piece
    return out


def _cut_ground_shadow(person: np.ndarray, img: np.ndarray, bg: np.ndarray) -> np.ndarray:
    """Remove a cast shadow on the ground that passed as foreground: below the ankles, pixels
    that are darkened background (same chromaticity) are ground, unless that leaves nothing
    (shoes of the ground's own colour)."""
    start, r1, c0, c1 = _feet_zone(person)
    zone = person[start:r1, c0:c1]
    dark = shadow_like(img[start:r1, c0:c1], bg[start:r1, c0:c1], darkest=GROUND_SHADOW_DARKEST)
    # ... and what the cut leaves in single pixels or one-pixel rows is noise within the shadow
    kept = cv2.morphologyEx((zone & ~dark).astype(np.uint8), cv2.MORPH_OPEN, np.ones((2, 2), np.uint8)).astype(bool)
    if kept.sum() < 0.3 * zone.sum():
        return person
    out = person.copy()
    out[start:r1, c0:c1] = kept
    return out


def _feet_zone(person: np.ndarray) -> tuple[int, int, int, int]:
    """Rows ``start:r1`` and columns ``c0:c1`` of the person's feet zone (FEET_FRACTION of their
    height, and a margin for an opening): the only part :func:`_cut_ground_shadow` may change."""
    rows = np.flatnonzero(person.any(axis=1))
    top, bottom = rows[0], rows[-1]
    start = int(bottom - FEET_FRACTION * (bottom - top + 1))
    cols = np.flatnonzero(person[start:bottom + 1].any(axis=0))
    return start, min(len(person), bottom + 3), max(0, cols[0] - 2), min(person.shape[1], cols[-1] + 3)


def _with_feet_rejoined(kept: np.ndarray, cut: np.ndarray, person: np.ndarray, core, box) -> tuple:
    """The person's pixels (``kept``, chosen from ``cut``) and ``cut`` itself, with the feet back
    where the shadow cut severed them from the legs and they were then dropped (see
    :func:`_rejoin_feet`). Feet kept on their own (a piece within the detector box) stay as they are,
    and so do the feet of people under FEET_REJOIN_MIN_PX tall."""
    rows = np.flatnonzero(kept.any(axis=1))
    if rows[-1] - rows[0] < FEET_REJOIN_MIN_PX or rows[-1] >= np.flatnonzero(cut.any(axis=1))[-1] - 1:
        return kept, cut  # small, or nothing below the person's pixels was dropped
    rejoined = _rejoin_feet(cut, person)
    if rejoined is cut:
        return kept, cut
    again = _person_components(rejoined, core, box)
    if again is None or np.flatnonzero(again.any(axis=1))[-1] <= rows[-1]:
        return kept, cut
    return again, rejoined


FEET_SEVERED = 0.2  # a piece of the feet zone cut off the legs, of this share of what the cut kept there ...
# ... on people at least this tall: on smaller ones the feet zone is a few rows, where feet and what
# the cut leaves of a shadow look alike (rendered CCTV walkers 50-110 px tall: a merged track got
# a height, 2.085 m for 1.594, and a 1.55 m walker read -5.8 cm where she read -2.3)
FEET_REJOIN_MIN_PX = 150


def _rejoin_feet(cut: np.ndarray, person: np.ndarray) -> np.ndarray:
    """Where the shadow cut severed the feet from the legs (``cut``: ``person`` less the shadow-like
    pixels of its feet zone, :func:`_feet_zone`), the cut pixels between them in the columns of both
    go back: those were ankles of the ground's hue (grey trousers over grey pavers), not a shadow,
    which lies on the ground around the soles. (A still woman's feet were cut off with her ankles
    and dropped: the sole read 32 px high, +9.2 cm.)"""
    start, r1, c0, c1 = _feet_zone(person)
    top = max(0, start - 1)  # the row above the zone: the body
    sub_cut, sub_person = cut[top:r1, c0:c1], person[top:r1, c0:c1]
    n, labels = cv2.connectedComponents(cv2.dilate(sub_cut.astype(np.uint8), _OPEN_KERNEL), connectivity=8)
    if n <= 2:
        return cut
    attached = set(np.unique(labels[0][sub_cut[0]]).tolist())
    _, before = cv2.connectedComponents(cv2.dilate(sub_person.astype(np.uint8), _OPEN_KERNEL), connectivity=8)
    body_before = set(np.unique(before[0][sub_person[0]]).tolist())
    zone_kept = int(sub_cut[1:].sum())
    out = cut
    for k in range(1, n):
        if k in attached:
            continue
        piece = (labels == k) & sub_cut
        area = int(piece.sum())
        if area < FEET_SEVERED * zone_kept or not body_before & set(np.unique(before[piece]).tolist()):
            continue
        # the piece's columns under the body: what was cut there above the piece goes back
        for j in np.flatnonzero(piece.any(axis=0) & sub_cut[0]):
            first = int(np.argmax(piece[:, j]))
            if out is cut:
                out = cut.copy()
            out[top:top + first, c0 + j] |= person[top:top + first, c0 + j]
    return out


def _column_edges(person: np.ndarray, img: np.ndarray, bg: np.ndarray | None, from_top: bool,
                  min_contrast: float = 12.0):
    """Sub-pixel top (or bottom) edge of every column that has person pixels.

    The first person pixel ``r`` of a column is partly covered by the person; its coverage is its
    difference from the background projected on the difference of the next pixel inwards
    (``I - B = a (S - B)``: anti-aliasing mixes the person's colour with the background). When
    ``r`` is fully covered, the pixel outside it may be partly covered, measured the same way
    against ``r``. The edge lies the summed coverage away from ``r``'s inner side. Without a
    background (or contrast) the first pixel counts as half covered."""
    cols = np.flatnonzero(person.any(axis=0))
    p = person[:, cols]
    n_rows = p.shape[0]
    first = np.argmax(p, axis=0) if from_top else n_rows - 1 - np.argmax(p[::-1], axis=0)
    edges = first.astype(float)
    if bg is None:
        return cols, edges
    sign = 1 if from_top else -1  # direction into the person
    # under a cast shadow the background next to the edge is darker than the model: scale the
    # model by the shadow's gain, measured two pixels outside the edge
    beyond = np.clip(first - 2 * sign, 0, n_rows - 1)
    i_b, b_b = img[beyond, cols].astype(np.float32), bg[beyond, cols].astype(np.float32)
    shaded = _shadow_rows(i_b, b_b)
    gain = np.where(shaded[:, None], (i_b + 1.0) / (b_b + 1.0), 1.0)

    def at(rows):
        r = np.clip(rows, 0, n_rows - 1)
        return img[r, cols].astype(np.float32) - gain * bg[r, cols].astype(np.float32)

    d_edge, d_in, d_out = at(first), at(first + sign), at(first - sign)
    a_edge = _projected(d_edge, d_in, min_contrast)
    a_out = np.where(a_edge > 0.9, _projected(d_out, d_edge, min_contrast), 0.0)
    a_out = np.where((first - sign >= 0) & (first - sign < n_rows), np.nan_to_num(a_out), 0.0)
    known = np.isfinite(a_edge)
    a_edge = np.where(known, a_edge, 0.5)
    edges = first + sign * 0.5 - sign * (a_edge + a_out)
    return cols, edges


def _shadow_rows(i: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rows of pixels (N, 3) that look like their background pixels under a cast shadow."""
    return shadow_like(i[:, None, :], b[:, None, :], darkest=GROUND_SHADOW_DARKEST)[:, 0]


def _projected(d: np.ndarray, ref: np.ndarray, min_contrast: float) -> np.ndarray:
    """Coverage ``a`` in ``d = a ref`` (least squares, clipped to 0..1) per row; NaN where ``ref``
    is too weak to tell."""
    n2 = np.einsum("ij,ij->i", ref, ref)
    a = np.einsum("ij,ij->i", d, ref) / np.maximum(n2, 1e-6)
    return np.where(n2 >= min_contrast ** 2, np.clip(a, 0.0, 1.0), np.nan)


def _top_edge(person: np.ndarray, img: np.ndarray, bg: np.ndarray | None):
    """(x, y) of the head top in upright pixels: the vertex of a parabola through the column tops
    around the highest point."""
    cols, tops = _column_edges(person, img, bg, from_top=True)
    k = int(np.argmin(_smooth3(tops)))
    half = int(np.clip(round(len(cols) / 8), 2, 6))
    lo, hi = max(0, k - half), min(len(cols), k + half + 1)
    x, y = cols[lo:hi].astype(float), tops[lo:hi]
    for _ in range(2):  # fit, drop columns off the parabola by more than a pixel, refit
        if len(x) < 4:
            break
        a, b, c = np.polyfit(x, y, 2)
        off = np.abs(np.polyval([a, b, c], x) - y) <= 1.0
        if off.all() or off.sum() < 4:
            break
        x, y = x[off], y[off]
    if len(x) >= 4:
        a, b, c = np.polyfit(x, y, 2)
        if a > 0:
            xv, yv = -b / (2 * a), c - b * b / (4 * a)
            # the vertex lies among the columns and not above them all (no wild extrapolation)
            if x[0] <= xv <= x[-1] and yv >= y.min() - 0.5:
                return float(xv), float(yv)
    return float(cols[k]), float(np.sort(tops[lo:hi])[:2].mean())


def _bottom_edge(person: np.ndarray, img: np.ndarray, bg: np.ndarray | None) -> float:
    """y of the sole line in upright pixels: the mean bottom edge of the columns that reach within
    1.5 px of the lowest ones (the flat underside of the lowest foot; the lowest tenth of the
    columns sets the line so that a stray pixel does not)."""
    _, bottoms = _column_edges(person, img, bg, from_top=False)
    lowest = np.quantile(bottoms, 0.9) if len(bottoms) >= 10 else bottoms.max()
    return float(np.mean(bottoms[bottoms >= lowest - 1.5]))


def _smooth3(v: np.ndarray) -> np.ndarray:
    if len(v) < 3:
        return v
    p = np.r_[v[0], v, v[-1]]
    return (p[:-2] + p[1:-1] + p[2:]) / 3


# ---------------------------------------------------------------------- checks
def _near_outside(inside: np.ndarray, margin: float = EDGE_MARGIN_PX) -> np.ndarray | None:
    """Pixels within ``margin`` of outside-the-frame pixels (bool), None when the region lies inside."""
    outside = ~inside
    if not outside.any():
        return None
    k = int(np.ceil(margin)) * 2 + 1
    return cv2.dilate(outside.astype(np.uint8), np.ones((k, k), np.uint8)) > 0


def _touches_edge(person: np.ndarray, inside: np.ndarray, margin: float = EDGE_MARGIN_PX,
                  near: np.ndarray | None = None) -> bool:
    """Does the person reach the frame's border (pixels within ``margin`` of outside-the-frame
    pixels; ``near``: those pixels, if already found)?"""
    near = _near_outside(inside, margin) if near is None else near
    return near is not None and bool((person & near).any())


def _head_runs_out(m: np.ndarray, near: np.ndarray | None, top_x: float, top_y: float, height_px: float) -> bool:
    """Does the raw foreground run on from the head top to the frame's edge (upright pixels;
    ``near``: the pixels beside outside-the-frame ones, :func:`_near_outside`)? The cleaning
    around the head (HEAD_OPENING) pulls a head cut flat by the edge a few pixels off it: a camera
    1.0 m up, tilted 17 deg down, saw a 1.85 m walker's head 20-25 px above the frame and read
    1.53 m from head tops 2-8 px below its top row. So: over the head's middle (a tenth of the
    height wide) every row from the head top up to a row beside outside-the-frame pixels has
    foreground or shadow pixels."""
    if near is None:
        return False
    half = max(1, int(round(0.05 * height_px)))
    x0, x1 = max(0, int(round(top_x)) - half), min(m.shape[1], int(round(top_x)) + half + 1)
    y1 = int(np.floor(top_y)) + 1
    if x1 <= x0 or y1 <= 0:
        return False
    rows_near = np.flatnonzero(near[:y1, x0:x1].any(axis=1))
    if not len(rows_near):
        return False
    raw = (m[:y1, x0:x1] == FOREGROUND) | (m[:y1, x0:x1] == SHADOW)
    start = int(rows_near.max())  # the lowest row beside outside-the-frame pixels, above the head top
    return bool(raw[start:].any(axis=1).all())


HEADLESS_TOP_WIDTH = 0.2  # (of the height) a silhouette this wide just under its top, at the frame's top edge, has no head


def _headless_at_top(person: np.ndarray, inside: np.ndarray, top_x: float, top_y: float, height_px: float) -> bool:
    """Is this a body whose head is above the frame: its top within the head cleaning's reach
    (HEAD_OPENING of the height) of the frame's top edge, and as wide as a chest just under it
    (over HEADLESS_TOP_WIDTH of the height, 4 % below the top: rendered heads near the frame's top
    edge are 0.06-0.18 wide there, a chest 0.22-0.29)? The top rows of a white shirt cut by the
    frame's top matched a light wall, and the cleaning took the rest of them off the edge: a still
    1.78 m man whose head was 90 px above the frame read 1.26 m (fresh seed 71)."""
    k = int(np.ceil(max(EDGE_MARGIN_PX, HEAD_OPENING * height_px)))
    r0 = int(np.floor(top_y))
    above = inside[max(0, r0 - k):r0 + 1, max(0, int(top_x) - 2):int(top_x) + 3]
    if above.all():  # the frame's edge is farther above the top
        return False
    row = person[min(person.shape[0] - 1, int(round(top_y + 0.04 * height_px)))]
    cols = np.flatnonzero(row)
    if not len(cols):
        return False
    runs = np.split(cols, np.flatnonzero(np.diff(cols) > 1) + 1)
    run = min(runs, key=lambda c: 0 if c[0] <= top_x <= c[-1] else min(abs(c[0] - top_x), abs(c[-1] - top_x)))
    return (run[-1] - run[0] + 1) / height_px > HEADLESS_TOP_WIDTH


def _box_at_side_or_top(box: np.ndarray, size, margin: float = EDGE_MARGIN_PX) -> bool:
    """Does the detector's box reach the frame's left, right or top edge (the bottom: see BOX_BOTTOM_GAP)?"""
    w, _ = size
    return bool(box[0] <= margin or box[1] <= margin or box[2] >= w - 1 - margin)


def _box_at_edge(box: np.ndarray, size, margin: float = EDGE_MARGIN_PX) -> bool:
    return _box_at_side_or_top(box, size, margin) or bool(box[3] >= size[1] - 1 - margin)


SECOND_HEAD_APART = 0.15  # a second head is this far (of the height) beside the first ...
SECOND_HEAD_DROP = 0.2  # ... at most this much lower ...
SECOND_HEAD_PROMINENCE = 0.04  # ... standing out this much above the dip between them ...
SECOND_HEAD_WIDTH = 0.06  # ... this wide just below its top ...
SECOND_HEAD_BODY = 0.4  # ... with person pixels under it over this share of the height (a torso)


def head_peaks(person: np.ndarray) -> tuple[list[int], list[int]]:
    """Head-like peaks along the top outline of the pixels (upright): ``(columns of the heads,
    columns of the dips between neighbouring heads)``; one head for one person, two or more for
    people side by side whose pixels merged. A second head is a peak of the outline (its
    prominence over the dip between them) beside the highest one, nearly as high, as wide as a
    head and with a body under it: an arm, a bag, a speck of tape or a lamp post beside a person
    is none of these (tuned by eye on vtest.avi's silhouettes: the merged pairs side by side of
    similar heights had two; the arms, tape, lamp post and curly hair that passed the prominence
    test alone were turned away by the width, drop and body tests)."""
    rows = np.flatnonzero(person.any(axis=1))
    cols = np.flatnonzero(person.any(axis=0))
    if len(rows) < 10 or len(cols) < 5:
        return ([int(cols[len(cols) // 2])] if len(cols) else []), []
    sub = person[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1]
    height = sub.shape[0]
    top = np.where(sub.any(axis=0), np.argmax(sub, axis=0), height).astype(float)
    outline = np.convolve(np.r_[top[0], top, top[-1]], np.ones(3) / 3, "valid")
    highest = int(np.argmin(outline))
    heads = [highest]
    for k in find_peaks(-outline, prominence=SECOND_HEAD_PROMINENCE * height)[0]:
        if abs(k - highest) < SECOND_HEAD_APART * height or outline[k] - outline[highest] > SECOND_HEAD_DROP * height:
            continue
        row = sub[min(height - 1, int(top[k] + 0.05 * height))]
        if not row[k] or sub[:, k].mean() < SECOND_HEAD_BODY:
            continue
        left = k - int(np.argmin(row[k::-1])) if not row[:k + 1].all() else -1
        right = k + int(np.argmin(row[k:])) if not row[k:].all() else len(row)
        if right - left - 1 >= SECOND_HEAD_WIDTH * height:
            heads.append(int(k))
    heads.sort()
    dips = [a + int(np.argmax(outline[a:b + 1])) for a, b in zip(heads[:-1], heads[1:])]
    return [int(cols[0] + k) for k in heads], [int(cols[0] + k) for k in dips]


def _tilt_deg(person: np.ndarray) -> float:
    """Lean of the body's axis from the vertical, degrees: the line through the middles of the
    pixel rows (the median column of each row; arms on both sides leave it on the axis, where
    the principal axis of a standing person's upper half, about as wide as tall, is any way)."""
    rows = np.flatnonzero(person.any(axis=1))
    if len(rows) < 5:
        return 90.0
    p = person[rows].astype(np.float64)
    cum = np.cumsum(p, axis=1)
    mid = np.argmax(cum >= cum[:, -1:] / 2, axis=1).astype(float)  # the median column of each row
    slope = np.polyfit(rows.astype(float), mid, 1)[0]
    return float(np.degrees(np.arctan(abs(slope))))


def _from_box(box: np.ndarray, size) -> Silhouette:
    """Without a motion mask: the detector box as it is (the paper's way)."""
    cx = (box[0] + box[2]) / 2
    head, sole = np.array([cx, box[1]]), np.array([cx, box[3]])
    return Silhouette(head, sole, box.copy(), float(box[3] - box[1]), 1.0, _box_at_edge(box, size),
                      (box[3] - box[1]) / max(box[2] - box[0], 1.0) >= MIN_ASPECT)
