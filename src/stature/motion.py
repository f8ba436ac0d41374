"""Background subtraction: which pixels of a frame belong to something that is not the empty scene.

Every model answers ``apply(frame) -> mask`` (uint8: ``BACKGROUND`` 0, ``SHADOW`` 127,
``FOREGROUND`` 255) and ``background() -> BGR image | None``. Classification and learning are
separate: ``apply`` never learns; ``learn(frame, protect)`` updates the model everywhere except in
the ``protect`` boxes (the people being tracked), so that a person who stands still is not
absorbed into the background. ``seed(image)`` starts the model from a known empty scene (see
:func:`bootstrap_background`), so that people in view from the very first frame are not baked
into the background and leave no phantom "ghost" behind when they move.

Models: ``mog2`` (mixture of Gaussians with shadow detection, the default), ``knn``, ``diff``
(temporal difference of consecutive frames: the paper's fastest, with holes in still parts),
``running-average`` (exponential average with a shadow test), ``none`` (no motion mask: the
silhouette stage falls back to the detector's box). ``normalise(frame)`` first scales a frame to
the background's brightness, so that a global light change is not taken for motion.
"""

from __future__ import annotations

from typing import Iterable

import cv2
import numpy as np

BACKGROUND = 0
SHADOW = 127
FOREGROUND = 255

MOTION_NAMES = ("mog2", "knn", "diff", "running-average", "none")


class MotionModel:
    """Base: a model of the empty scene. Subclasses implement ``apply`` and ``_learn``."""

    name = "base"
    has_mask = True
    coarse_mask = False  # True where the mask is made on shrunk frames (blocks of pixels)

    def __init__(self, learning_rate: float = 1.0 / 500):
        self.learning_rate = float(learning_rate)
        self._background: np.ndarray | None = None

    def apply(self, frame: np.ndarray) -> np.ndarray | None:
        raise NotImplementedError

    def normalise(self, frame: np.ndarray, tolerance: float = 0.01) -> np.ndarray:
        """The frame scaled to the background's brightness (a global light change, e.g. a cloud
        or the camera's exposure, must not turn the whole scene into foreground or shadow)."""
        bg = self.background()
        if bg is None:
            return frame
        gain = brightness_gain(frame, bg)
        return frame if abs(gain - 1.0) < tolerance else cv2.convertScaleAbs(frame, alpha=1.0 / gain)

    def seed(self, background_bgr: np.ndarray, noise_var: float | None = None) -> None:
        """Start from a known empty scene; ``noise_var`` (grey levels squared, see
        :func:`noise_variance`) tells how much its pixels vary by themselves."""
        self._background = np.ascontiguousarray(background_bgr)

    def learn(self, frame: np.ndarray, protect: np.ndarray | None = None, rate_scale: float = 1.0) -> None:
        """Update the model with ``frame``; the boxes in ``protect`` (N, 4 xyxy) keep the old
        background. ``rate_scale`` multiplies the learning rate (learning every k-th frame with
        k times the rate keeps the same memory)."""
        bg = self.background()
        if protect is not None and len(protect) and bg is not None:
            frame = frame.copy()
            for x0, y0, x1, y1 in _clip_boxes(protect, frame.shape):
                frame[y0:y1, x0:x1] = bg[y0:y1, x0:x1]
        self._learn(frame, min(1.0, self.learning_rate * rate_scale))

    def _learn(self, frame: np.ndarray, rate: float) -> None:
        raise NotImplementedError

    def background(self) -> np.ndarray | None:
        return self._background


class _OpenCVSubtractor(MotionModel):
    """Shared body of OpenCV's MOG2 and KNN subtractors (classify with rate 0, learn separately)."""

    def __init__(self, subtractor, learning_rate: float):
        super().__init__(learning_rate)
        self.sub = subtractor
        self._seeded = False
        self._bg_cache: np.ndarray | None = None

    def apply(self, frame: np.ndarray) -> np.ndarray:
        if not self._seeded:  # no bootstrap: the first frame is the background (the paper's way)
            self.seed(frame)
        return self.sub.apply(frame, learningRate=0.0)

    def seed(self, background_bgr: np.ndarray, noise_var: float | None = None) -> None:
        if noise_var is not None and hasattr(self.sub, "setVarInit"):
            self.sub.setVarInit(float(np.clip(noise_var, self.sub.getVarMin(), self.sub.getVarMax())))
        for _ in range(self._seed_repeats):
            self.sub.apply(background_bgr, learningRate=self._seed_rate)
        self._seeded = True
        self._bg_cache = None

    def _learn(self, frame: np.ndarray, rate: float) -> None:
        self.sub.apply(frame, learningRate=rate)
        self._bg_cache = None

    def background(self) -> np.ndarray | None:
        if not self._seeded:
            return None
        if self._bg_cache is None:
            self._bg_cache = self.sub.getBackgroundImage()
        return self._bg_cache


class MOG2Motion(_OpenCVSubtractor):
    name = "mog2"
    _seed_repeats = 1
    _seed_rate = 1.0  # rate 1 re-initialises MOG2 from the given image

    def __init__(self, learning_rate: float = 1.0 / 500, var_threshold: float = 16.0,
                 shadows: bool = True, shadow_threshold: float = 0.5, min_sigma: float = 4.0):
        sub = cv2.createBackgroundSubtractorMOG2(history=500, varThreshold=var_threshold, detectShadows=shadows)
        sub.setShadowThreshold(shadow_threshold)
        # video coders copy static areas exactly (the variance there shrinks to nothing) but leave
        # residue of several levels around moving people: never trust a pixel below min_sigma
        sub.setVarMin(min_sigma ** 2)
        sub.setVarInit(max(sub.getVarInit(), min_sigma ** 2))
        super().__init__(sub, learning_rate)


class KNNMotion(_OpenCVSubtractor):
    name = "knn"
    _seed_repeats = 5
    _seed_rate = -1.0  # KNN needs a few samples per pixel; rate 1 does not initialise it

    def __init__(self, learning_rate: float = 1.0 / 500, dist2_threshold: float = 400.0, shadows: bool = True):
        sub = cv2.createBackgroundSubtractorKNN(history=500, dist2Threshold=dist2_threshold, detectShadows=shadows)
        super().__init__(sub, learning_rate)


class RunningAverageMotion(MotionModel):
    """Exponential running average of the scene; foreground where any channel differs by more
    than ``threshold`` grey levels, relabelled ``SHADOW`` where the difference is a plain darkening."""

    name = "running-average"

    def __init__(self, learning_rate: float = 1.0 / 500, threshold: float = 25.0):
        super().__init__(learning_rate)
        self.threshold = float(threshold)
        self._avg: np.ndarray | None = None

    def seed(self, background_bgr: np.ndarray, noise_var: float | None = None) -> None:
        if noise_var is not None:
            self.threshold = max(self.threshold, 4.0 * float(np.sqrt(noise_var)))
        self._avg = background_bgr.astype(np.float32)
        self._background = background_bgr.copy()

    def apply(self, frame: np.ndarray) -> np.ndarray:
        if self._avg is None:
            self.seed(frame)
        diff = cv2.absdiff(frame, self._background)
        moving = diff.max(axis=2) > self.threshold
        mask = np.where(moving, FOREGROUND, BACKGROUND).astype(np.uint8)
        mask[moving & shadow_like(frame, self._background)] = SHADOW
        return mask

    def _learn(self, frame: np.ndarray, rate: float) -> None:
        cv2.accumulateWeighted(frame, self._avg, rate)
        self._background = cv2.convertScaleAbs(self._avg)


class TemporalDifferenceMotion(MotionModel):
    """Pixels that changed since the previous frame (no background model: still parts vanish)."""

    name = "diff"

    def __init__(self, threshold: float = 20.0):
        super().__init__(0.0)
        self.threshold = float(threshold)
        self._previous: np.ndarray | None = None

    def apply(self, frame: np.ndarray) -> np.ndarray:
        previous = self._previous if self._previous is not None else frame
        self._previous = frame
        moving = cv2.absdiff(frame, previous).max(axis=2) > self.threshold
        return np.where(moving, FOREGROUND, BACKGROUND).astype(np.uint8)

    def learn(self, frame, protect=None, rate_scale: float = 1.0) -> None:
        return None


class NoMotion(MotionModel):
    """No background subtraction: every detection is taken as it is (head and sole from its box)."""

    name = "none"
    has_mask = False

    def apply(self, frame: np.ndarray) -> None:
        return None

    def learn(self, frame, protect=None, rate_scale: float = 1.0) -> None:
        return None


class ScaledMotion(MotionModel):
    """Another model run on frames shrunk by ``scale`` (its cost falls with the pixel count: MOG2
    takes ~25 ms on a 1280x720 frame, ~6 ms at half size), its mask grown back to full size; the
    background it gives is full size, an exponential average learnt at the same rate outside the
    protected boxes (a person's outline is then located to a fraction of a full-size pixel from
    colour against it, see silhouette.py; the mask only has to say roughly which pixels are the
    person)."""

    def __init__(self, inner: MotionModel, scale: float):
        super().__init__(inner.learning_rate)
        self.inner, self.scale = inner, float(scale)
        self.name, self.has_mask, self.coarse_mask = inner.name, inner.has_mask, scale < 1.0
        self._mean: np.ndarray | None = None  # float32 full-size background

    def _small(self, frame: np.ndarray) -> np.ndarray:
        h, w = frame.shape[:2]
        size = (max(1, round(w * self.scale)), max(1, round(h * self.scale)))
        return cv2.resize(frame, size, interpolation=cv2.INTER_AREA)

    def apply(self, frame: np.ndarray) -> np.ndarray | None:
        if self._mean is None:
            self.seed(frame)
        small = self.inner.apply(self._small(frame))
        if small is None:
            return None
        return cv2.resize(small, (frame.shape[1], frame.shape[0]), interpolation=cv2.INTER_NEAREST)

    def seed(self, background_bgr: np.ndarray, noise_var: float | None = None) -> None:
        # a shrunk pixel averages 1/scale^2 pixels: its noise variance is that much smaller
        self.inner.seed(self._small(background_bgr), None if noise_var is None else noise_var * self.scale ** 2)
        self._mean = np.asarray(background_bgr, np.float32).copy()
        self._background = np.ascontiguousarray(background_bgr)

    def learn(self, frame: np.ndarray, protect: np.ndarray | None = None, rate_scale: float = 1.0) -> None:
        boxes = None if protect is None else np.asarray(protect, float).reshape(-1, 4)
        self.inner.learn(self._small(frame), None if boxes is None else boxes * self.scale, rate_scale)
        if self._mean is None:
            self.seed(frame)
            return
        free = np.full(frame.shape[:2], 255, np.uint8)
        if boxes is not None:
            for x0, y0, x1, y1 in _clip_boxes(boxes, frame.shape):
                free[y0:y1, x0:x1] = 0
        cv2.accumulateWeighted(frame, self._mean, min(1.0, self.learning_rate * rate_scale), mask=free)
        self._background = cv2.convertScaleAbs(self._mean)


def make_motion(name: str, learning_rate: float = 1.0 / 500, scale: float = 1.0) -> MotionModel:
    """The named model; ``scale`` < 1 runs it on shrunk frames (:class:`ScaledMotion`)."""
    if scale < 1.0 and name in ("mog2", "knn", "running-average"):
        return ScaledMotion(make_motion(name, learning_rate), scale)
    if name == "mog2":
        return MOG2Motion(learning_rate)
    if name == "knn":
        return KNNMotion(learning_rate)
    if name == "running-average":
        return RunningAverageMotion(learning_rate)
    if name == "diff":
        return TemporalDifferenceMotion()
    if name == "none":
        return NoMotion()
    raise ValueError(f"unknown motion model {name!r} (choose from {', '.join(MOTION_NAMES)})")


# ---------------------------------------------------------------------- pure helpers
def brightness_gain(frame: np.ndarray, background: np.ndarray, step: int = 8) -> float:
    """Global brightness of ``frame`` relative to ``background``: the median per-pixel ratio on a
    sparse grid (robust to the people and shadows in the frame)."""
    f = frame[::step, ::step].astype(np.float32).sum(axis=2) + 3.0
    b = background[::step, ::step].astype(np.float32).sum(axis=2) + 3.0
    return float(np.median(f / b))


def same_light(frames: list[np.ndarray], tolerance: float = 0.01, change: float = 0.05) -> list[np.ndarray]:
    """The frames scaled to the brightness of the middle one (:func:`brightness_gain`), for the
    background's samples: taken over seconds of fading light, their median is a blend and their
    spread from it is the light's, not the noise's; seeded with that spread MOG2 took a walker's
    grey top and khaki trousers for background (a rendered 1280x720 scene whose light fell to
    half: the walker was never measured; with the samples brought to one light, +1.1 cm). Only
    where the light changes: some sample ``change`` (5 %) brighter or darker than the middle one.
    vtest.avi's samples lie within 1.1 %, and scaling its one sample off by more than 1 % moved
    the crowd's outcome (16 of 19 people one id instead of 19)."""
    if len(frames) < 2:
        return list(frames)
    ref = frames[len(frames) // 2]
    gains = [brightness_gain(frame, ref) for frame in frames]
    if max(abs(g - 1.0) for g in gains) < change:
        return list(frames)
    return [frame if abs(g - 1.0) < tolerance else cv2.convertScaleAbs(frame, alpha=1.0 / g)
            for frame, g in zip(frames, gains)]


def shadow_like(frame: np.ndarray, background: np.ndarray, darkest: float = 0.45,
                lightest: float = 0.95, chroma_tol: float = 0.06) -> np.ndarray:
    """Boolean mask of pixels that look like the background under a shadow: darker by a ratio in
    [darkest, lightest] with nearly the same chromaticity."""
    f = frame.astype(np.float32) + 1.0
    b = background.astype(np.float32) + 1.0
    fs, bs = f.sum(axis=2), b.sum(axis=2)
    ratio = fs / bs
    chroma = np.abs(f / fs[..., None] - b / bs[..., None]).max(axis=2)
    return (ratio >= darkest) & (ratio <= lightest) & (chroma <= chroma_tol)


def bootstrap_background(frames: Iterable[np.ndarray], people_boxes: Iterable[np.ndarray] | None = None,
                         pad: float = 0.15, band_rows: int = 48) -> np.ndarray:
    """The empty scene (see :func:`background_and_unseen`)."""
    return background_and_unseen(frames, people_boxes, pad, band_rows)[0]


def background_and_unseen(frames: Iterable[np.ndarray], people_boxes: Iterable[np.ndarray] | None = None,
                          pad: float = 0.15, band_rows: int = 48) -> tuple[np.ndarray, np.ndarray]:
    """The empty scene as the per-pixel temporal median of sample frames, and the pixels (bool)
    where it is a guess: never seen without a person in front (painted out, see below).

    ``people_boxes`` (one (N, 4) array per frame, e.g. from the person detector) are left out of
    the median, enlarged by ``pad`` of their size, so that a person who lingers in a place for
    most of the samples does not stay in the background. Where a person stood in every sample, they
    are painted out (:func:`remove_still_people`), their heads checked against the outline that
    their sway draws over the samples (:func:`_head_by_sway`). Works on bands of ``band_rows`` rows
    at a time (per-pixel medians: the same result with a fraction of the memory)."""
    frames = [np.asarray(f) for f in frames]
    if len(frames) == 0:
        raise ValueError("bootstrap_background needs at least one frame")
    people_boxes = None if people_boxes is None else list(people_boxes)
    regions = None if people_boxes is None else [
        _clip_boxes(enlarge_boxes(np.asarray(boxes, float).reshape(-1, 4), pad), frames[0].shape) for boxes in people_boxes]
    out = np.empty(frames[0].shape, np.uint8)
    never_seen = np.zeros(frames[0].shape[:2], bool)
    sway = np.zeros(frames[0].shape[:2], np.float32)  # where never seen: how much the samples vary there
    for r0 in range(0, out.shape[0], band_rows):
        r1 = min(out.shape[0], r0 + band_rows)
        stack = np.stack([f[r0:r1] for f in frames]).astype(np.float32)
        plain = np.median(stack, axis=0)
        if regions is None:
            out[r0:r1] = np.clip(plain + 0.5, 0, 255).astype(np.uint8)
            continue
        for i, boxes in enumerate(regions):  # people's boxes left out: NaN
            for x0, y0, x1, y1 in boxes:
                if min(y1, r1) > max(y0, r0):
                    stack[i, max(y0, r0) - r0:min(y1, r1) - r0, x0:x1] = np.nan
        med = _nan_median0(stack)
        never_seen[r0:r1] = np.isnan(med).any(axis=2)
        out[r0:r1] = np.clip(np.where(np.isnan(med), plain, med) + 0.5, 0, 255).astype(np.uint8)
        if len(frames) >= 5 and never_seen[r0:r1].any():
            cols = np.flatnonzero(never_seen[r0:r1].any(axis=0))
            c0, c1 = cols[0], cols[-1] + 1
            part = np.stack([f[r0:r1, c0:c1] for f in frames]).astype(np.float32)
            dev = np.abs(part - plain[None, :, c0:c1]).mean(axis=3)
            sway[r0:r1, c0:c1] = np.median(dev, axis=0)  # robust to passers-by in under half the samples
    if never_seen.any():
        boxes = np.asarray(people_boxes[-1], float).reshape(-1, 4)
        out = remove_still_people(out, boxes, never_seen, sway)  # all zeros (no sway seen) under 5 samples
    return out, never_seen


def remove_still_people(background: np.ndarray, boxes: np.ndarray, never_seen: np.ndarray,
                        sway: np.ndarray | None = None) -> np.ndarray:
    """Paint out the people who never moved during the bootstrap (their place was never seen
    empty): each one is cut out of the background by GrabCut inside their box, its head matched to
    the outline their sway draws where ``sway`` (the samples' median deviation from their median)
    is given (:func:`_head_by_sway`), and the hole is inpainted from the scene around it. Pixels of
    their box that were seen empty are kept. Then
    the legs of a box that stopped at the knees (:func:`legs_below_box`) are painted out too, and
    added to ``never_seen`` (changed in place)."""
    out = background.copy()
    h, w = never_seen.shape
    cv2.setRNGSeed(0)  # GrabCut starts from random numbers: the same ones every run (0: the default state)
    cut = []
    for box in boxes:
        x0, y0, x1, y1 = box
        bw, bh = x1 - x0, y1 - y0
        rx0, ry0 = int(max(0, x0 - 0.3 * bw)), int(max(0, y0 - 0.3 * bh))
        rx1, ry1 = int(min(w, x1 + 0.3 * bw)), int(min(h, y1 + 0.15 * bh))
        if never_seen[int(max(0, y0)):int(y1), int(max(0, x0)):int(x1)].mean() < 0.5 or rx1 - rx0 < 8 or ry1 - ry0 < 8:
            continue
        roi = np.ascontiguousarray(out[ry0:ry1, rx0:rx1])
        gc = _grabcut_seeds(roi.shape[:2], np.array([x0 - rx0, y0 - ry0, x1 - rx0, y1 - ry0]))
        cv2.grabCut(roi, gc, None, np.zeros((1, 65)), np.zeros((1, 65)), 4, cv2.GC_INIT_WITH_MASK)
        person = ((gc == cv2.GC_FGD) | (gc == cv2.GC_PR_FGD)).astype(np.uint8)
        if sway is not None:
            person = _head_by_sway(person, sway[ry0:ry1, rx0:rx1], never_seen[ry0:ry1, rx0:rx1],
                                   np.array([x0 - rx0, y0 - ry0, x1 - rx0, y1 - ry0]))
        hole = (cv2.dilate(person, np.ones((5, 5), np.uint8)) & never_seen[ry0:ry1, rx0:rx1]).astype(bool)
        out[ry0:ry1, rx0:rx1] = fill_rows(roi, hole)
        person_full = np.zeros((h, w), bool)
        person_full[ry0:ry1, rx0:rx1] = person > 0
        cut.append((np.asarray(box, float), person_full))
    # after all the cuts above: GrabCut's random numbers are drawn for them as they always were
    for box, person in cut:
        rows = np.flatnonzero(person.any(axis=1))  # a cut that stopped well above the box's bottom left the legs
        short = len(rows) and box[3] - rows[-1] > LEGS_SHORT * (box[3] - box[1])
        legs = legs_below_box(background, person, box, from_row=float(rows[-1]) if short else None)
        if legs is not None:
            (x, y), hole = legs
            region = (slice(y, y + hole.shape[0]), slice(x, x + hole.shape[1]))
            out[region] = fill_rows(out[region], hole)
            never_seen[region] |= hole
    return out


SWAY_MIN = 4.0  # grey levels of median deviation over the samples that is a person's outline moving ...
SWAY_NOISE = 4.0  # ... and this many times that of the pixels around that were seen empty
SWAY_SPECK = 3  # pixels: smaller pieces of such pixels are noise
SWAY_ZONE = (0.12, 0.35)  # where the head's outline is looked for: from this much (of the box's height) above the box's top to this much below
SWAY_LEGS = 0.1  # a cut-out whose head is put back reaches this close (of the box's height) to the box's bottom
SWAY_OVERSHOOT = 0.04  # a cut-out reaching this much (of the box's height) above the outline's top ran off the head (less may be
# the crown, whose outline flickers least: a sideways sway hardly moves it; cut back from 2.5 % a grey crown stayed in the scene, -2.6 -> -4.0 cm)
SWAY_HEAD = 0.1  # the head's rows under the outline's top (of the box's height): a cut-out that ran off the head kept within its outline there ...
SWAY_HEAD_WIDTH = 0.05  # ... where the outline has both sides of the head this far apart half way down
SWAY_MARGIN = 0.02  # ... grown by this much (of the box's height, at least 2 px)


def _head_by_sway(person: np.ndarray, sway: np.ndarray, never_seen: np.ndarray, box: np.ndarray) -> np.ndarray:
    """The cut-out of a still person (``person``, uint8 0/1, GrabCut's) with its head made to
    match the outline that the person's sway draws: a person who never walks still sways (a
    centimetre or two: balance, breathing), so the outline of their head flickers over the samples
    while the scene behind does not (``sway``: the median deviation of the samples from their
    median, grey levels; pixels over SWAY_MIN and SWAY_NOISE times the median of those seen empty
    around vary, in pieces of at least SWAY_SPECK pixels).

    - Where the cut-out stops below the highest of those pixels that are joined to it (grey hair
      cut off the head because the wall behind has its colours: it stayed in the painted background
      and the head top was read at the forehead or the chin; rendered still people -7 to -18 cm),
      each row above it is filled between its outermost such pixels: only on a cut-out that has
      the legs (down to SWAY_LEGS of the box's height above its bottom). One that lost them too
      is no person's cut-out to mend: the CCTV stand-in's still man whose khaki trousers GrabCut
      left to the pavers read 1.29 m for 1.82 with his head put back, and was not measured without.
    - Where the cut-out runs on SWAY_OVERSHOOT above the highest varying pixel of the head's zone
      (into a window above the head, whose painted fill then differed from the scene: +11 cm),
      and those pixels are the outline of a head (:func:`_outline_of_a_head`), the rows above the
      pixel above them are taken off, and in the head's rows (SWAY_HEAD) what lies outside the
      head's outline.
    Without varying pixels in the zone the cut-out is kept as it is."""
    x0, y0, x1, y1 = box
    bw, bh = x1 - x0, y1 - y0
    h, w = person.shape
    seen = ~never_seen
    floor = float(np.median(sway[seen])) if seen.sum() >= 50 else 0.0
    zy0, zy1 = int(max(0, y0 - SWAY_ZONE[0] * bh)), int(min(h, y0 + SWAY_ZONE[1] * bh))
    zx0, zx1 = int(max(0, x0 - 0.05 * bw)), int(min(w, x1 + 0.05 * bw))
    moving = np.zeros(person.shape, np.uint8)
    moving[zy0:zy1, zx0:zx1] = (sway[zy0:zy1, zx0:zx1] > max(SWAY_MIN, SWAY_NOISE * floor)) & never_seen[zy0:zy1, zx0:zx1]
    n, pieces, stats, _ = cv2.connectedComponentsWithStats(moving, connectivity=8)
    moving = np.isin(pieces, np.flatnonzero(stats[:, cv2.CC_STAT_AREA] >= SWAY_SPECK)[1:]) if n > 1 else moving > 0
    cut_rows = np.flatnonzero(person[zy0:zy1, zx0:zx1].any(axis=1))
    if not moving.any() or not len(cut_rows):
        return person
    top = int(np.flatnonzero(moving.any(axis=1))[0])
    cut_top = zy0 + int(cut_rows[0])
    out = person.copy()
    legs = person[int(max(0, y1 - SWAY_LEGS * bh)):int(min(h, y1 + 1))].any()
    if cut_top > top + 1 and legs:  # the top of the head left out (of a cut-out that has the legs)?
        n, pieces = cv2.connectedComponents((moving | (person > 0)).astype(np.uint8), connectivity=8)
        joined = moving & np.isin(pieces, np.setdiff1d(np.unique(pieces[person > 0]), [0]))
        for r in np.flatnonzero(joined[:cut_top].any(axis=1)):
            c = np.flatnonzero(joined[r])
            out[r, c[0]:c[-1] + 1] = 1
    elif cut_top < top - SWAY_OVERSHOOT * bh and _outline_of_a_head(moving, top, box):  # the scene above the head taken with it
        out[:top - 1] = 0
        head_end = int(top + SWAY_HEAD * bh)
        head = np.zeros_like(moving)
        head[top:head_end] = moving[top:head_end]
        hull = np.zeros_like(out)
        cv2.fillConvexPoly(hull, cv2.convexHull(np.argwhere(head)[:, ::-1].astype(np.int32)), 1)
        margin = max(2, int(round(SWAY_MARGIN * bh)))
        out[:head_end] &= cv2.dilate(hull, np.ones((2 * margin + 1, 2 * margin + 1), np.uint8))[:head_end]
    return out


def _outline_of_a_head(moving: np.ndarray, top: int, box: np.ndarray) -> bool:
    """Is the top of these varying pixels a head's outline: its highest pixels in the middle half
    of the box, and both sides of the head (SWAY_HEAD_WIDTH of the box's height apart, around
    them) half way down the head? (Over a short bootstrap only the arms may sway: their top is
    the shoulders', and cutting back to it took the head off: -2.6 -> -4.0 cm.)"""
    x0, y0, x1, y1 = box
    bw, bh = x1 - x0, y1 - y0
    xs = np.flatnonzero(moving[top])
    mid = float(np.mean(xs))
    if not x0 + 0.25 * bw <= mid <= x1 - 0.25 * bw:
        return False
    cols = np.flatnonzero(moving[min(moving.shape[0] - 1, int(top + SWAY_HEAD * bh / 2))])
    left, right = cols[cols < mid], cols[cols > mid]
    return bool(len(left) and len(right) and right.max() - left.min() >= SWAY_HEAD_WIDTH * bh
                and mid - left.max() <= SWAY_HEAD * bh and right.min() - mid <= SWAY_HEAD * bh)


LEGS_BELOW = 0.6  # how far below a still person's box (of its height) their legs may go on
LEGS_SEAM = 0.1  # ... painted from this much above the box's bottom (of its height: the two cuts meet there)
LEGS_UNLIKE = 40.0  # colour distance (RGB) from the ground at the same rows that is a shoe, not ground
# ... and only a box this much (of its height) short of the soles is painted on: the detector's box
# bottoms of rendered people scatter 7 % above the soles (1 % of 1057 frames seen whole). Painting
# the shoes of a still person 62 px tall whose box was 3 px short (CCTV stand-in) made them foreground,
# and someone walking just behind took their soles for their own (2.08 m)
LEGS_SHORT = 0.15


def legs_below_box(background: np.ndarray, person: np.ndarray, box: np.ndarray, from_row: float | None = None):
    """The rest of the legs of a person standing still whose detector box stops short of the
    soles (at the knees, say): where they stood in every sample, the median keeps what lies below
    the box, and the sole is then read at the box's bottom (a 1.64 m person read 1.74 m in every
    frame). GrabCut again, over the lower body and LEGS_BELOW of the box's height below it: the
    lower body as the first cut found it (``person``, a full-size bool mask) surely person, the
    band below the box probably person, the sides background; what it keeps below the box,
    joined to the body, is legs, and so are the pixels under them unlike the ground on either
    side at their rows (dark shoes, which GrabCut leaves to the ground) within a tenth of the
    box's height. Returns ``((x, y), hole)``: the region's origin and its pixels to paint out
    (grown by two pixels), or None when the legs found end less than LEGS_SHORT of the box's
    height below it. ``from_row``: the legs are looked for from this row down instead of from the
    box's bottom (where the first cut stopped well above it: GrabCut in the box kept only the
    upper body), as far down as from a short box."""
    h, w = person.shape
    x0, y0, x1, y1 = box
    bw, bh = x1 - x0, y1 - y0
    start = y1 if from_row is None else min(float(from_row), y1)
    rx0, ry0 = int(max(0, x0 - 0.3 * bw)), int(max(0, min(y0 + 0.5 * bh, start - 0.2 * bh)))
    rx1, ry1 = int(min(w, x1 + 0.3 * bw)), int(min(h, y1 + LEGS_BELOW * bh))
    bottom = int(start) - ry0  # the row the legs are looked for from, in the region
    if ry1 - int(start) < 4 or bottom <= 0:
        return None
    roi = np.ascontiguousarray(background[ry0:ry1, rx0:rx1])
    body = person[ry0:ry1, rx0:rx1]
    cx0, cx1 = int(max(0, x0 - rx0)), int(min(roi.shape[1], x1 - rx0))
    gc = np.full(roi.shape[:2], cv2.GC_BGD, np.uint8)
    gc[:, cx0:cx1] = cv2.GC_PR_FGD
    gc[:bottom][body[:bottom]] = cv2.GC_FGD
    if not (gc == cv2.GC_FGD).any():
        return None
    cv2.setRNGSeed(0)
    cv2.grabCut(roi, gc, None, np.zeros((1, 65)), np.zeros((1, 65)), 3, cv2.GC_INIT_WITH_MASK)
    fg = (gc == cv2.GC_FGD) | (gc == cv2.GC_PR_FGD)
    _, labels = cv2.connectedComponents(cv2.dilate(fg.astype(np.uint8), np.ones((5, 5), np.uint8)), connectivity=8)
    joined = np.isin(labels, np.setdiff1d(np.unique(labels[:bottom][body[:bottom]]), [0]))
    beyond_body = fg & joined & ~body
    legs = beyond_body.copy()
    legs[:bottom] = False
    rows = np.flatnonzero(legs.any(axis=1))
    # and the knees just above the box's bottom that the first cut left out (GrabCut drops the
    # pixels near the edge of its region): painted from a tenth of the box's height above it
    knees = beyond_body
    knees[:max(0, bottom - int(round(LEGS_SEAM * bh)))] = False
    knees[bottom:] = False
    if not len(rows) or rows[-1] - bottom < LEGS_SHORT * bh:  # the box reached the soles, or nearly
        return None
    band = np.zeros(roi.shape[:2], bool)
    band[bottom:min(roi.shape[0], rows[-1] + 1 + int(0.1 * bh)), cx0:cx1] = True
    d = roi.astype(np.int32) - fill_rows(roi, band).astype(np.int32)
    unlike = band & (np.einsum("ijk,ijk->ij", d, d) > LEGS_UNLIKE ** 2)
    _, pieces = cv2.connectedComponents((unlike | legs).astype(np.uint8), connectivity=8)
    legs |= unlike & np.isin(pieces, np.setdiff1d(np.unique(pieces[legs]), [0]))
    return (rx0, ry0), cv2.dilate((legs | knees).astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)


def _grabcut_seeds(shape, box: np.ndarray) -> np.ndarray:
    """GrabCut's starting labels for a person in ``box`` (xyxy, in the region of ``shape``):
    background outside the box grown by a twentieth, and a head's width and height above its
    middle (a detector box can stop at the forehead); probably person inside; surely person along
    the upper body's axis (a thin column over the face, neck and chest, where an upright person
    always is: a grey head or a face against a wall of its colour is what GrabCut drops first)."""
    x0, y0, x1, y1 = box
    bw, bh = x1 - x0, y1 - y0
    gc = np.full(shape, cv2.GC_BGD, np.uint8)
    gy0, gy1 = int(max(0, y0 - 0.05 * bh)), int(min(shape[0], y1 + 0.05 * bh))
    gx0, gx1 = int(max(0, x0 - 0.05 * bw)), int(min(shape[1], x1 + 0.05 * bw))
    gc[gy0:gy1, gx0:gx1] = cv2.GC_PR_FGD
    cx = (x0 + x1) / 2
    head = 0.08 * bh  # half a head's width and more: above the box only the head can be
    gc[int(max(0, y0 - 0.12 * bh)):gy0, int(max(0, cx - head)):int(min(shape[1], cx + head + 1))] = cv2.GC_PR_FGD
    half = max(1.0, 0.04 * bh)
    sy0, sy1 = int(max(0, y0 + 0.08 * bh)), int(min(shape[0], y0 + 0.45 * bh))
    gc[sy0:sy1, int(max(0, cx - half)):int(min(shape[1], cx + half + 1))] = cv2.GC_FGD
    return gc


def fill_rows(image: np.ndarray, hole: np.ndarray) -> np.ndarray:
    """Fill the ``hole`` pixels of each row by linear interpolation between the nearest known
    pixels to their left and right (the mean of a few): scenes are made of horizontal bands
    (ground, the foot of a wall, a hedge line) that this keeps where they are."""
    out = image.astype(np.float32).copy()
    w = image.shape[1]
    for r in np.flatnonzero(hole.any(axis=1)):
        known = np.flatnonzero(~hole[r])
        if len(known) == 0:
            continue
        row = out[r]
        # the mean of three known neighbours on each side smooths the texture being bridged
        smooth = np.stack([np.interp(np.arange(w), known, _box3(row[known, ch])) for ch in range(row.shape[1])], 1)
        row[hole[r]] = smooth[hole[r]]
    return np.clip(out + 0.5, 0, 255).astype(np.uint8)


def _box3(v: np.ndarray) -> np.ndarray:
    if len(v) < 3:
        return v
    p = np.r_[v[0], v, v[-1]]
    return (p[:-2] + p[1:-1] + p[2:]) / 3


def noise_variance(frames, background: np.ndarray, people_boxes=None, quantile: float = 0.75,
                   pad: float = 0.15) -> float:
    """How much the empty scene's pixels vary from frame to frame (sensor noise, compression,
    texture shimmer): a high quantile over pixels of the per-pixel mean squared deviation of the
    sample frames from the background, people's boxes left out."""
    bg = background.astype(np.float32)
    total = np.zeros(bg.shape[:2], np.float32)
    count = np.zeros(bg.shape[:2], np.float32)
    boxes_list = people_boxes if people_boxes is not None else [None] * len(frames)
    for frame, boxes in zip(frames, boxes_list):
        d2 = ((frame.astype(np.float32) - bg) ** 2).mean(axis=2)
        valid = np.ones(d2.shape, bool)
        if boxes is not None:
            for x0, y0, x1, y1 in _clip_boxes(enlarge_boxes(np.asarray(boxes, float).reshape(-1, 4), pad), d2.shape):
                valid[y0:y1, x0:x1] = False
        total += np.where(valid, d2, 0)
        count += valid
    seen = count >= 2
    if not seen.any():
        return 15.0
    # n samples around their own median deviate a little less than around the mean: n / (n - 1)
    var = total[seen] / count[seen] * (count[seen] / np.maximum(count[seen] - 1, 1))
    return float(np.quantile(var, quantile))


def enlarge_boxes(boxes: np.ndarray, pad: float) -> np.ndarray:
    """Boxes (N, 4) grown by ``pad`` of their width/height on every side."""
    b = np.asarray(boxes, float).reshape(-1, 4)
    w = (b[:, 2] - b[:, 0])[:, None]
    h = (b[:, 3] - b[:, 1])[:, None]
    return b + pad * np.hstack([-w, -h, w, h])


def _clip_boxes(boxes: np.ndarray, shape) -> list[tuple[int, int, int, int]]:
    h, w = shape[:2]
    out = []
    for x0, y0, x1, y1 in np.asarray(boxes, float).reshape(-1, 4):
        a, b = int(max(0, np.floor(x0))), int(max(0, np.floor(y0)))
        c, d = int(min(w, np.ceil(x1))), int(min(h, np.ceil(y1)))
        if c > a and d > b:
            out.append((a, b, c, d))
    return out


def _nan_median0(stack: np.ndarray) -> np.ndarray:
    """Median over axis 0 ignoring NaN (NaN where a pixel has no valid sample); vectorised: sort
    puts NaN last, then pick the middle of the valid samples of each pixel."""
    s = np.sort(stack, axis=0)
    n = np.sum(~np.isnan(stack), axis=0)
    lo = np.take_along_axis(s, np.maximum((n - 1) // 2, 0)[None], axis=0)[0]
    hi = np.take_along_axis(s, np.maximum(n // 2, 0)[None], axis=0)[0]
    return np.where(n > 0, 0.5 * (lo + hi), np.nan)


# A ghost: the place a person stood in while the background model learnt them, now empty. It
# differs from the model in the person's shape, so it is foreground, but the outline is the
# model's, not the frame's: along the blob's edge the background has the person's contour and the
# frame has only the ground's texture. (A person in front of the scene: the other way round.)
GHOST_EDGE_RATIO = 0.5  # the frame's gradient along the blob's edge under this share of the background's
GHOST_MIN_EDGE = 8.0  # grey levels per pixel of the background's gradient there: less is no outline to judge by


def edge_contrast(frame: np.ndarray, background: np.ndarray, mask: np.ndarray, box) -> float | None:
    """How strongly the outline of the foreground in ``box`` (xyxy) shows in the frame, as a share
    of how strongly it shows in the background: the mean gradient magnitude (Sobel, grey) along the
    foreground's edge (its pixels within one of the rest) in the frame over that in the background.
    A person seen in front of the scene gives ~1 or more; a ghost (the background holds what is
    gone) well under 1. None when there is no edge, or the background has none there to speak of
    (then nothing tells the two apart)."""
    h, w = mask.shape[:2]
    x0, y0, x1, y1 = (int(round(v)) for v in box)
    x0, y0, x1, y1 = max(0, x0 - 2), max(0, y0 - 2), min(w, x1 + 2), min(h, y1 + 2)
    if x1 - x0 < 4 or y1 - y0 < 4:
        return None
    fg = (mask[y0:y1, x0:x1] == FOREGROUND).astype(np.uint8)
    kernel = np.ones((3, 3), np.uint8)
    edge = (cv2.dilate(fg, kernel) != cv2.erode(fg, kernel))
    edge[[0, -1], :] = False  # the region's own border is no outline
    edge[:, [0, -1]] = False
    if edge.sum() < 8:
        return None

    def gradient(image):
        grey = cv2.cvtColor(np.ascontiguousarray(image[y0:y1, x0:x1]), cv2.COLOR_BGR2GRAY).astype(np.float32)
        return np.hypot(cv2.Sobel(grey, cv2.CV_32F, 1, 0, ksize=3), cv2.Sobel(grey, cv2.CV_32F, 0, 1, ksize=3)) / 4.0

    in_background = float(gradient(background)[edge].mean())
    if in_background < GHOST_MIN_EDGE:
        return None
    return float(gradient(frame)[edge].mean()) / in_background


def is_ghost(frame: np.ndarray, background: np.ndarray | None, mask: np.ndarray | None, box) -> bool:
    """Is the foreground in ``box`` a ghost (see :func:`edge_contrast`)?"""
    if background is None or mask is None:
        return False
    contrast = edge_contrast(frame, background, mask, box)
    return contrast is not None and contrast < GHOST_EDGE_RATIO
