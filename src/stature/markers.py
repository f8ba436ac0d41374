"""ArUco markers in a frame: detection, and corners located without the detector's inward bias.

OpenCV's corners of small markers (13-30 px) sit ~0.3 px inside the true ones even with
CORNER_REFINE_SUBPIX, so markers look 2-3 % small. :func:`refine_corners` instead fits, to the raw
pixels of a band across each side of the black square, a blurred straight step edge
``I = dark + contrast * Phi((s - offset(a)) / sigma)`` (``s`` across the side, ``a`` along it, the
offset linear in ``a``), and intersects the four fitted lines. A symmetric blur (lens, pixel area,
codec) moves the half-level of such a step nowhere, so the lines carry no inward bias.

A blur in linear light through a camera's tone curve does move it, into the black; the black
border, a bar one cell wide wherever a white cell touches it, says by how much
(:func:`border_shifts`; ``tone`` takes the curve back).

Corners are given in image order TL, TR, BR, BL (clockwise on screen), see :func:`order_corners`.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.optimize import least_squares
from scipy.special import ndtr

BAND_IN, BAND_OUT = 0.6, 0.8  # the band fitted across a side, in cells (inside, outside)
# The white around the marker may end within the band (a narrow quiet zone, the board's lower edge
# near the ground): its end is looked for up to WHITE_LOOK_PX past the band, and the band then stops
# WHITE_END_PX short of it; where that leaves under MIN_WHITE_PX of white, the side is not fitted
WHITE_LOOK_PX, WHITE_END_PX, MIN_WHITE_PX = 3.0, 1.0, 1.0
RECENTRE_CELLS = 0.25  # refit around the new corners when they moved more than this
PIXEL_NOISE, CONTRAST_SPREAD = 2.0, 0.05  # grey levels; relative spread of the sides' contrasts
LOG_BLUR0, BLUR_PULL = float(np.log(0.5)), 0.3  # edge blur prior: 0.5 px, weak (grey levels per log unit)

COMMON_DICTIONARIES = (
    "DICT_4X4_50", "DICT_5X5_50", "DICT_6X6_50", "DICT_7X7_50", "DICT_4X4_1000", "DICT_5X5_1000",
    "DICT_6X6_1000", "DICT_7X7_1000", "DICT_ARUCO_ORIGINAL", "DICT_APRILTAG_36h11", "DICT_APRILTAG_16h5",
)


def dictionary_names() -> list[str]:
    return sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_"))


def get_dictionary(name: str):
    """The predefined ArUco dictionary ``name`` (ValueError naming the valid ones when unknown)."""
    if not name.startswith("DICT_") or not hasattr(cv2.aruco, name):
        raise ValueError(f"unknown ArUco dictionary {name!r} (e.g. {', '.join(COMMON_DICTIONARIES[:4])})")
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))


def cells_across(name: str) -> int:
    """Cells across the marker, its one-cell black border included (4x4 -> 6)."""
    return int(get_dictionary(name).markerSize) + 2


def make_detector(name: str) -> cv2.aruco.ArucoDetector:
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    params.cornerRefinementWinSize = 3
    params.minMarkerPerimeterRate = 0.01  # small markers far away
    params.minDistanceToBorder = 0  # report markers touching the frame's edge; callers judge them
    return cv2.aruco.ArucoDetector(get_dictionary(name), params)


def detect(gray: np.ndarray, detector: cv2.aruco.ArucoDetector, marker_id: int | None = None):
    """``[(id, corners (4, 2) float64 in image order TL, TR, BR, BL)]`` of the markers in ``gray``."""
    corners, ids, _ = detector.detectMarkers(gray)
    if ids is None:
        return []
    out = []
    for c, i in zip(corners, ids.ravel()):
        if marker_id is None or int(i) == marker_id:
            out.append((int(i), order_corners(np.asarray(c, float).reshape(4, 2))))
    return out


def order_corners(corners: np.ndarray) -> np.ndarray:
    """Cyclically reorder a clockwise quadrilateral so that it starts at the left end of its top
    side: TL, TR, BR, BL as seen on screen, whatever way up the marker is printed."""
    c = np.asarray(corners, float).reshape(4, 2)
    side_mid_y = (c[:, 1] + np.roll(c, -1, axis=0)[:, 1]) / 2
    return np.roll(c, -int(np.argmin(side_mid_y)), axis=0)


def wholly_inside(corners: np.ndarray, image_size, border: float = 2.0) -> bool:
    w, h = image_size
    c = np.asarray(corners)
    return bool(np.all(c[:, 0] >= border) and np.all(c[:, 0] <= w - 1 - border)
                and np.all(c[:, 1] >= border) and np.all(c[:, 1] <= h - 1 - border))


def height_px(corners: np.ndarray) -> float:
    """Marker height in pixels: the mean length of its two vertical sides (TL-BL, TR-BR)."""
    c = np.asarray(corners)
    return float((np.linalg.norm(c[0] - c[3]) + np.linalg.norm(c[1] - c[2])) / 2)


def lower_edge_y(corners: np.ndarray) -> float:
    """Image y of the middle of the marker's lower side (BR, BL)."""
    c = np.asarray(corners)
    return float((c[2, 1] + c[3, 1]) / 2)


# ---------------------------------------------------------------------------------- edge refinement
@dataclass(frozen=True)
class EdgeFit:
    normal: np.ndarray  # unit normal of the fitted line (pointing out of the marker)
    offset: float  # the line is {p : normal . p = offset}
    sigma: float  # edge blur, px
    contrast: float  # bright - dark, grey levels
    rms: float  # residual of the intensity fit, grey levels
    n: int  # pixels used


@dataclass
class _Band:
    """The pixels across one side p0 -> p1: across-coordinate ``s`` (outward positive), along ``a``
    (-0.5 .. 0.5), grey values, and the side's frame."""

    p0: np.ndarray
    t: np.ndarray  # along the side
    n: np.ndarray  # outward normal
    length: float
    s: np.ndarray
    a: np.ndarray
    val: np.ndarray
    wide: float  # a pixel's square spans a box of this width across the side ...
    narrow: float  # ... convolved with one of this width


_NARROW = object()  # _side_band: no band, the white beyond the side is too narrow to fit


def _side_band(gray: np.ndarray, p0: np.ndarray, p1: np.ndarray, centre: np.ndarray, cell: float):
    length = float(np.linalg.norm(p1 - p0))
    if length < 4:
        return None
    t = (p1 - p0) / length
    n = np.array([t[1], -t[0]])
    if n @ ((p0 + p1) / 2 - centre) < 0:
        n = -n
    w_in, w_out = BAND_IN * cell, BAND_OUT * cell
    w_look = w_out + WHITE_LOOK_PX
    end_gap = 0.5 * cell + 1.0
    pts = np.stack([p0, p1, p0 + n * w_look, p1 + n * w_look, p0 - n * w_in, p1 - n * w_in])
    h, w = gray.shape
    x0, y0 = np.floor(pts.min(axis=0)).astype(int)
    x1, y1 = np.ceil(pts.max(axis=0)).astype(int)
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w - 1), min(y1, h - 1)
    if x1 <= x0 or y1 <= y0:
        return None
    yy, xx = np.mgrid[y0:y1 + 1, x0:x1 + 1]
    P = np.c_[xx.ravel(), yy.ravel()].astype(float)
    a = (P - p0) @ t
    s = (P - p0) @ n
    along = (a >= end_gap) & (a <= length - end_gap) & (s >= -w_in) & (s <= w_look)
    w_out = _white_reach(s[along], gray[yy.ravel()[along], xx.ravel()[along]].astype(float), w_out)
    if w_out is None:
        return _NARROW
    use = along & (s <= w_out)
    if use.sum() < 6:
        return None
    val = gray[yy.ravel()[use], xx.ravel()[use]].astype(float)
    return _Band(p0, t, n, length, s[use], a[use] / length - 0.5, val,
                 max(abs(n[0]), abs(n[1])), min(abs(n[0]), abs(n[1])))


def _white_reach(s: np.ndarray, val: np.ndarray, w_out: float) -> float | None:
    """How far out of a side (``s``: pixels' distance across it, outward positive; ``val``: their
    grey levels) its band may reach: ``w_out``, or less where the white around the marker ends
    sooner (seen where the levels fall back by a quarter of the contrast beyond their brightest):
    WHITE_END_PX short of where they are halfway down; None where that leaves under MIN_WHITE_PX.
    (Before, the step fit took the darker ground beyond for part of the marker: with a white border
    a tenth of the marker's side wide the markers read 0.7 % small, a twentieth 2.3 %, and every
    height as much too tall.)"""
    if len(s) < 6:
        return w_out  # (too few pixels: the band is refused as before)
    edges = np.arange(np.floor(s.min()), s.max() + 0.5, 0.5)
    k = np.digitize(s, edges)
    centres, levels = [], []
    for j in np.unique(k):
        m = k == j
        if m.sum() >= 3:
            centres.append(float(np.mean(s[m])))
            levels.append(float(np.median(val[m])))
    centres, levels = np.array(centres), np.array(levels)
    inside, outside = centres < -1.0, (centres > 0.0) & (centres <= w_out)
    if not inside.any() or not outside.any():
        return w_out
    dark = float(np.median(levels[inside]))
    top = int(np.flatnonzero(outside)[np.argmax(levels[outside])])
    white = levels[top]
    if white - dark < 8:
        return w_out
    beyond = centres > centres[top]
    if not np.any(beyond & (levels < dark + 0.75 * (white - dark))):
        return w_out
    half = 0.5 * (white + levels[beyond].min())
    j = int(np.flatnonzero(beyond & (levels < half))[0])
    end = centres[j - 1] + (levels[j - 1] - half) / max(levels[j - 1] - levels[j], 1e-9) * (centres[j] - centres[j - 1])
    reach = min(w_out, float(end) - WHITE_END_PX)
    return reach if reach >= MIN_WHITE_PX else None


def _step(band: _Band, d0: float, d1: float, log_sig: float, derivatives: bool = False):
    """0..1 pixel-integrated blurred step across the band's side at offset d0 + d1 * a; with
    ``derivatives`` also d/dx (x = s - offset) and d/dlog(sigma)."""
    sig2 = np.exp(2 * log_sig)
    sp = np.sqrt(sig2 + band.narrow ** 2 / 12.0 + 1e-4)
    x = band.s - d0 - d1 * band.a
    w = band.wide
    u1, u2 = (x + w / 2) / sp, (x - w / 2) / sp
    F = (sp / w) * (_int_ndtr(u1) - _int_ndtr(u2))
    if not derivatives:
        return F
    dF_dx = (ndtr(u1) - ndtr(u2)) / w
    dF_dlogsig = (np.exp(-0.5 * u1 * u1) - np.exp(-0.5 * u2 * u2)) / (np.sqrt(2 * np.pi) * w) * sig2 / sp
    return F, dF_dx, dF_dlogsig


def _fit_sides(gray: np.ndarray, quad: np.ndarray, cells: int) -> list[EdgeFit] | None:
    """Fit the four sides at once: a blurred straight step per side (offset, tilt, blur, contrast)
    from one shared black level (a side alone cannot tell its levels from its blur when the edge is
    sharp and the black border only two or three pixels wide; the white around the marker may
    differ per side, e.g. where the board ends close below it)."""
    centre = quad.mean(axis=0)
    bands = []
    for k in range(4):
        cell = _cell_across(quad, k, cells)
        band = _side_band(gray, quad[k], quad[(k + 1) % 4], centre, cell)
        if band is None or band is _NARROW:
            return None
        bands.append((band, cell))
    allv = np.concatenate([b.val for b, _ in bands])
    dark, bright = np.percentile(allv, 5), np.percentile(allv, 95)
    if bright - dark < 8:
        return None

    def resid(q):
        lo, contrast = q[0], q[1::4]
        # the white around the marker is much the same on all sides: a soft tie of the contrasts
        tie = (contrast - contrast.mean()) * (PIXEL_NOISE / (CONTRAST_SPREAD * max(contrast.mean(), 1.0)))
        # and a weak pull of the blurs towards half a pixel keeps a knife-sharp edge from crawling to 0
        blur = (q[4::4] - LOG_BLUR0) * BLUR_PULL
        return np.concatenate([lo + q[1 + 4 * k] * _step(b, *q[2 + 4 * k: 5 + 4 * k]) - b.val
                               for k, (b, _) in enumerate(bands)] + [tie, blur])

    sizes = [len(b.val) for b, _ in bands]
    rows = np.cumsum([0] + sizes)

    def jac(q):
        J = np.zeros((rows[-1] + 8, q.size))
        J[: rows[-1], 0] = 1.0
        for k, (b, _) in enumerate(bands):
            c = q[1 + 4 * k]
            F, dx, dls = _step(b, *q[2 + 4 * k: 5 + 4 * k], derivatives=True)
            r = slice(rows[k], rows[k + 1])
            J[r, 1 + 4 * k] = F
            J[r, 2 + 4 * k] = -c * dx
            J[r, 3 + 4 * k] = -c * dx * b.a
            J[r, 4 + 4 * k] = c * dls
        kappa = PIXEL_NOISE / (CONTRAST_SPREAD * max(q[1::4].mean(), 1.0))
        J[rows[-1]:rows[-1] + 4, 1::4] = kappa * (np.eye(4) - 0.25)
        J[rows[-1] + 4:, 4::4] = BLUR_PULL * np.eye(4)
        return J

    start = np.r_[dark, np.tile([bright - dark, 0.0, 0.0, LOG_BLUR0], 4)]
    sol = least_squares(resid, start, jac=jac, method="lm", xtol=1e-6, ftol=1e-6, max_nfev=60)
    if not (sol.status > 0 and np.all(sol.x[1::4] > 8)):
        return None
    rms = float(np.sqrt(np.mean(sol.fun[:-8] ** 2)))
    fits = []
    for k, (b, cell) in enumerate(bands):
        d0, d1, log_sig = sol.x[2 + 4 * k: 5 + 4 * k]
        sig = float(np.exp(log_sig))
        if not (sig < max(2.5, 0.6 * cell) and abs(d0) + abs(d1) / 2 < cell):
            return None
        # the line v = d0 + d1 (u / L - 0.5) in the side's (u along, v across) coordinates, as N . p = k
        N = b.n - (d1 / b.length) * b.t
        off = N @ b.p0 + d0 - d1 / 2
        norm = float(np.linalg.norm(N))
        fits.append(EdgeFit(N / norm, float(off / norm), sig, float(sol.x[1 + 4 * k]), rms, int(len(b.val))))
    return fits


def _cell_across(quad: np.ndarray, k: int, cells: int) -> float:
    """One cell's width across side k of the quadrilateral: the opposite side's mean distance from
    side k's line over the cell count (foreshortened markers have thin cells across some sides)."""
    p0, p1 = quad[k], quad[(k + 1) % 4]
    t = (p1 - p0) / np.linalg.norm(p1 - p0)
    far = quad[[(k + 2) % 4, (k + 3) % 4]] - p0
    return float(np.mean(np.abs(far[:, 0] * t[1] - far[:, 1] * t[0]))) / cells


def _int_ndtr(u: np.ndarray) -> np.ndarray:
    """Antiderivative of the normal CDF: u Phi(u) + phi(u)."""
    return u * ndtr(u) + np.exp(-0.5 * u * u) / np.sqrt(2 * np.pi)


def _intersect(e1: EdgeFit, e2: EdgeFit) -> np.ndarray:
    A = np.stack([e1.normal, e2.normal])
    return np.linalg.solve(A, np.array([e1.offset, e2.offset]))


def white_too_narrow(gray: np.ndarray, corners: np.ndarray, cells: int = 6) -> bool:
    """Does the white around the marker end too close to a side to fit its edge (under MIN_WHITE_PX
    of it)? Then the detector's own corners are off as well (by a few per cent)."""
    g = gray if gray.ndim == 2 else cv2.cvtColor(gray, cv2.COLOR_BGR2GRAY)
    quad = np.asarray(corners, float).reshape(4, 2)
    centre = quad.mean(axis=0)
    for k in range(4):
        if _side_band(g, quad[k], quad[(k + 1) % 4], centre, _cell_across(quad, k, cells)) is _NARROW:
            return True
    return False


def refine_corners(gray: np.ndarray, corners: np.ndarray, cells: int = 6, max_rounds: int = 3):
    """Corners (TL, TR, BR, BL) from straight lines fitted to the four sides' edge pixels.

    The bands of pixels are laid around the given corners; when a fitted line ends up far from
    its band's middle (start corners off by a pixel or more), the fit is redone around the new
    corners. Returns ``(corners, edges)``: ``edges`` lists the four :class:`EdgeFit` (top, right,
    bottom, left), or is None when the sides could not be fitted (then the input corners come back)."""
    g = gray if gray.ndim == 2 else cv2.cvtColor(gray, cv2.COLOR_BGR2GRAY)
    start = np.asarray(corners, float).reshape(4, 2)
    current = start
    for _ in range(max_rounds):
        fits = _fit_sides(g, current, cells)
        if fits is None:
            return start, None
        new = np.array([_intersect(fits[(k - 1) % 4], fits[k]) for k in range(4)])
        if not np.all(np.isfinite(new)) or np.abs(new - start).max() > 2.5:
            return start, None
        moved = np.abs(new - current).max() / max(min(_cell_across(current, k, cells) for k in range(4)), 1e-9)
        current = new
        if moved < RECENTRE_CELLS:
            return current, fits
    return start, None


# ---------------------------------------------------------------------------------- dictionaries
def scan_dictionaries(gray_frames, names=COMMON_DICTIONARIES) -> dict[str, list[int]]:
    """Which dictionaries show markers in the given frames: ``{name: sorted ids}`` (only hits)."""
    found: dict[str, set] = {}
    for name in names:
        det = make_detector(name)
        for g in gray_frames:
            for marker_id, _ in detect(g, det):
                found.setdefault(name, set()).add(marker_id)
    return {k: sorted(v) for k, v in found.items()}


# ---------------------------------------------------------------------------------- the border as a bar
def marker_cells(dictionary: str, marker_id: int) -> np.ndarray:
    """The marker's cells, its black border included: (n, n) bool, True for white, as printed."""
    d = get_dictionary(dictionary)
    n = int(d.markerSize) + 2
    return cv2.aruco.generateImageMarker(d, int(marker_id), n) > 127


def _unit_homography(quad: np.ndarray, n: int) -> np.ndarray:
    """Marker cell coordinates (u right, v down, 0..n) -> image pixels, through the quad TL TR BR BL."""
    src = np.array([[0, 0], [n, 0], [n, n], [0, n]], np.float32)
    return cv2.getPerspectiveTransform(src, np.asarray(quad, np.float32)).astype(np.float64)


def _through(H: np.ndarray, pts) -> np.ndarray:
    p = np.c_[np.asarray(pts, float).reshape(-1, 2), np.ones(len(np.asarray(pts).reshape(-1, 2)))] @ H.T
    return p[:, :2] / p[:, 2:3]


def oriented_cells(gray: np.ndarray, quad: np.ndarray, cells: np.ndarray) -> np.ndarray | None:
    """``cells`` turned the way the marker lies in the image (its corners are in image order, not
    the marker's own): the quarter turn whose white cells match the grey levels at the cells'
    centres best; None when none matches clearly."""
    n = cells.shape[0]
    H = _unit_homography(quad, n)
    uu, vv = np.meshgrid(np.arange(n) + 0.5, np.arange(n) + 0.5)
    P = _through(H, np.c_[uu.ravel(), vv.ravel()]).astype(np.float32)
    levels = cv2.remap(np.asarray(gray, np.float32), P[:, :1], P[:, 1:], cv2.INTER_LINEAR).ravel()
    scores = [np.corrcoef(levels, np.rot90(cells, r).ravel().astype(float))[0, 1] for r in range(4)]
    best = int(np.nanargmax(scores)) if np.any(np.isfinite(scores)) else -1
    if best < 0 or not scores[best] > 0.8:
        return None
    return np.rot90(cells, best)


def _side_cell(k: int, n: int, along: float, inward: float) -> tuple[float, float]:
    """Side k's (top, right, bottom, left) coordinates -> cell coordinates (u, v)."""
    return [(along, inward), (n - inward, along), (n - along, n - inward), (inward, n - along)][k]


def border_shifts(gray: np.ndarray, quad: np.ndarray, edges: list[EdgeFit], cells: np.ndarray) -> np.ndarray:
    """How far each fitted side sits inside the true one, in pixels, from the black border itself:
    wherever a white cell touches the border, the border is a black bar one cell wide, and a
    blurred two-edged bar (white, black, white, and black beyond where the next cell is black) is
    fitted to the pixels across the middle half of that cell. Its centre lies half a cell inside
    the true side; were the fitted side ``s`` px inside the true one, it would lie (half a cell -
    s) inside the fitted side too, the cell being s / (n / 2) px wider than it looks:
    ``s = (half a cell - centre) / (1 - 1 / n)``.
    Under a symmetric blur in these grey levels both agree and ``s`` is ~0 (renders: 0.004 px);
    blur in linear light through a tone curve moves every edge into the black (the outer one
    inwards, the bar's inner one outwards), and ``s`` is that shift (see ``tone``).
    ``quad``, ``edges``: :func:`refine_corners`'s; ``cells``: :func:`oriented_cells`."""
    n = cells.shape[0]
    H = _unit_homography(quad, n)
    Hinv = np.linalg.inv(H)
    g = np.asarray(gray, float)
    hh, ww = g.shape
    out = []
    for k, edge in enumerate(edges):
        for j in range(1, n - 1):
            u, v = _side_cell(k, n, j + 0.5, 1.5)
            if not cells[int(v), int(u)]:
                continue  # a black cell: the border runs on into it, no bar
            u2, v2 = _side_cell(k, n, j + 0.5, 2.5)
            black_beyond = not cells[int(v2), int(u2)]
            p_out, p_in = _through(H, [_side_cell(k, n, j + 0.5, 0.0), _side_cell(k, n, j + 0.5, 1.0)])
            cell_px = float((p_in - p_out) @ (-edge.normal))
            if cell_px < BAR_MIN_CELL_PX:
                continue
            box = _through(H, [_side_cell(k, n, a, d) for a in (j + 0.25, j + 0.75) for d in (-0.8, 2.2)])
            x0, y0 = np.floor(box.min(axis=0)).astype(int)
            x1, y1 = np.ceil(box.max(axis=0)).astype(int)
            if x0 < 0 or y0 < 0 or x1 >= ww or y1 >= hh:
                continue
            yy, xx = np.mgrid[y0:y1 + 1, x0:x1 + 1]
            P = np.c_[xx.ravel(), yy.ravel()].astype(float)
            uv = _through(Hinv, P)
            along = [uv[:, 0], uv[:, 1], n - uv[:, 0], n - uv[:, 1]][k]
            inward = edge.offset - P @ edge.normal  # px inside the fitted side
            use = ((along >= j + 0.25) & (along <= j + 0.75) & (inward >= -BAR_OUT * cell_px)
                   & (inward <= (2.0 if black_beyond else 1.6) * cell_px))
            if use.sum() < 8:
                continue
            centre = _bar_centre(inward[use], g[yy.ravel()[use], xx.ravel()[use]], cell_px, black_beyond)
            if centre is not None:
                out.append((0.5 * cell_px - centre) / (1 - 1 / n))
    return np.array(out, float)


BAR_MIN_CELL_PX = 1.2  # cells narrower than this give no bar
BAR_OUT = 0.6  # the bar's pixels reach this many cells out of the side (the white around the marker)


def _bar_centre(t: np.ndarray, val: np.ndarray, cell_px: float, black_beyond: bool) -> float | None:
    """The centre of a blurred black bar across ``t`` (px, the bar expected over 0..cell_px, white
    either side, black again from ~2 cells where ``black_beyond``), by least squares; None when the
    fit fails or is not a bar of about a cell."""
    def model(q):
        a, b, c, log_sig, lo, hi = q
        sp = np.sqrt(np.exp(2 * log_sig) + 1 / 12.0)
        m = hi + (lo - hi) * ndtr((t - a) / sp) + (hi - lo) * ndtr((t - b) / sp)
        return m + (lo - hi) * ndtr((t - c) / sp) if black_beyond else m

    start = [0.0, cell_px, 2 * cell_px, np.log(0.5), np.percentile(val, 5), np.percentile(val, 95)]
    try:
        sol = least_squares(lambda q: model(q) - val, start, method="lm", max_nfev=200)
    except (ValueError, np.linalg.LinAlgError):
        return None
    a, b, c, log_sig, lo, hi = sol.x
    if not (sol.status > 0 and hi - lo > 20 and 0.3 * cell_px < b - a < 1.7 * cell_px and abs(a) < 0.6 * cell_px):
        return None
    return float(0.5 * (a + b))
