"""Per-frame heights from head-top and sole pixels, by one of the two methods.

- ``metric``: :meth:`Camera.heights` (undistorts, puts the sole on the ground, height where the
  vertical there meets the head ray): exact at any tilt, roll and position.
- ``rule``: the paper's ``Cf(d) x pixel height``, ``d`` the sole's distance from the frame's
  bottom (of the image turned level when the camera is rolled: ``Calibration.rule_distance``);
  frames whose ``d`` lies outside the calibrated range are not used.

Both also give what the tracker and the statistics need: the image's vertical at a person, a
ground position to track, metres per pixel at the person, and the calibration's error there.
"""

from __future__ import annotations

import numpy as np

from .calibration import Calibration
from .errors import UserError

METHODS = ("rule", "metric")
PLAUSIBLE_M = (0.4, 2.6)  # a per-frame height outside this is a failed measurement

# The lowest point of a silhouette is the near edge of the nearest shoe, not the ground point
# under the head that single-view metrology needs. A shoe on the ground is modelled as an ellipse
# (fractions of the standing height H, shoe included: length 0.164 H, breadth 0.058 H, anthropometry
# after Drillis & Contini) whose centre lies FOOT_AHEAD forward of the point under the head at
# mid-stance (the heel 0.3 of the shoe's length behind it). Its edge towards the camera is
# ``ahead cos(t) + side |sin(t)| + sqrt((half_length cos(t))^2 + (half_breadth sin(t))^2)``
# beyond that point, t the angle between the person's heading and the direction to the camera.
# ``side``: a walker's feet land half the step width either side of their line of walk (step
# width about 0.1 m, 0.06 H), and the lowest point is mostly the nearer foot's: on the ground in
# its stance and at double support, while the farther foot is lowest only while the nearer one is
# lifted in its swing. FOOT_SIDE is that half step width times the 2/3 of the frames in which the
# nearer foot is lowest (rendered walkers, whose feet are 0.045 H off their line: 0.03 H in all,
# 0.06 H with the breadth). Without it, rendered walkers crossing the view of a camera 4 m up,
# tilted 20 deg, 7 m off, read +1.5 cm.
FOOT_HALF_LENGTH = 0.082
FOOT_HALF_BREADTH = 0.029
FOOT_AHEAD = 0.0325
FOOT_SIDE = 0.02
WALKING_MPS = 0.3  # slower: standing, taken to face the camera
# ... and how far off that model may put the point under the head (1 sigma, metres on the ground,
# the same in every frame of a person: a foot that reaches further, a person facing aside). How much
# it moves a height depends on the view: (camera height - person height) / distance, ~0 for a
# camera at head height, 0.2 for one 3.2 m up at 7 m (where walkers read +1.2..1.7 cm)
SOLE_MODEL_SIGMA_M = 0.05
# ... and for a walker heading towards or away from the camera, more: the nearest foot runs ahead
# of the point under the head and back with every step (at double support the front heel is half
# a step ahead), which the model's mid-stance shoe does not follow and the step peaks partly pick
# up (rendered diagonal walker at 18 deg tilt, 5-11 m from a camera 2.8 m up: +2.9 cm, its
# sole 0.1-0.2 m too near at mid-stance, up to 0.6 m at double support; 0.12 m still left its
# interval short). 1 sigma on the ground, times the cosine between heading and line of sight
SOLE_STRIDE_SIGMA_M = 0.2
# The paper's Cf x pixel height takes the scale of a small object near the ground for the whole
# body; a camera looking down magnifies the upper body (nearer to it), a few per cent of the
# height at 10-18 deg of tilt on the rendered scenes: the rule method's own error, 1 sigma.
RULE_MODEL_FRAC = 0.03
GATE_PX = 12.0  # how far (pixels) a sole may jump between frames (a foot lost, a foot found)


class HeightMeter:
    def __init__(self, calibration: Calibration, method: str | None = None, rule: str | None = None):
        self.calibration = calibration
        self.method = method or calibration.default_method
        if self.method not in METHODS:
            raise UserError(f"unknown method {self.method!r} (choose rule or metric)")
        self.camera = calibration.camera
        if self.method == "metric" and self.camera is None:
            raise UserError("--method metric needs a calibration with a camera (this one has only function rules)")
        self.rule = rule or calibration.chosen_rule
        if self.method == "rule":
            if not calibration.rules:
                raise UserError("--method rule needs a calibration with function rules (this one has only a camera)")
            if self.rule not in calibration.rules:
                have = ", ".join(sorted(calibration.rules))
                raise UserError(f"calibration has no function rule {self.rule!r} (it has: {have})")
        self.image_height = calibration.image_size[1]
        self._height_sigma = None  # bundle.height_sigma_model of the camera, when first needed

    # ------------------------------------------------------------------ geometry at a person
    def up(self, ground_px) -> np.ndarray:
        """Image direction of the world's vertical at a ground pixel (the image's -y without a camera)."""
        if self.camera is None:
            return np.array([0.0, -1.0])
        v = self.camera.vertical_direction_px(ground_px)
        return v if np.all(np.isfinite(v)) else np.array([0.0, -1.0])

    def positions(self, sole_px: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tracking positions of soles (N, 2) and their gates: ground metres with a camera (gate
        0.6 m, or what GATE_PX pixels of sole error make of it far away), else the sole pixel itself
        (gate: a thirtieth of the frame's height)."""
        sole_px = np.asarray(sole_px, float).reshape(-1, 2)
        if self.camera is not None:
            g = self.camera.ground_points(sole_px)[:, :2]
            off = self.camera.ground_points(sole_px - np.array([0.0, GATE_PX]))[:, :2]
            spread = np.nan_to_num(np.linalg.norm(off - g, axis=1), nan=0.0)
            return g, np.maximum(0.6, spread)
        return sole_px.copy(), np.full(len(sole_px), self.image_height / 30.0)

    def sole_under_head(self, sole_px: np.ndarray, heading_xy: np.ndarray, height_m: np.ndarray) -> np.ndarray:
        """The ground point under the head, seen from the silhouette's lowest point (N, 2): moved
        away from the camera by the shoe's reach towards it (see FOOT_*). ``heading_xy`` (N, 2)
        is the walking direction on the ground (zeros: standing, facing the camera). Without a
        camera the lowest point is kept."""
        sole_px = np.asarray(sole_px, float).reshape(-1, 2)
        if self.camera is None or not len(sole_px):
            return sole_px.copy()
        ground, away = self._ground_and_away(sole_px)
        cos_t = _towards_camera(heading_xy, away, standing=1.0)
        sin_t = np.sqrt(np.clip(1 - cos_t ** 2, 0, 1))
        H = np.clip(np.nan_to_num(np.asarray(height_m, float), nan=1.7), 1.0, 2.2)
        reach = H * (FOOT_AHEAD * cos_t + FOOT_SIDE * sin_t
                     + np.hypot(FOOT_HALF_LENGTH * cos_t, FOOT_HALF_BREADTH * sin_t))
        moved = ground + reach[:, None] * away
        out = self.camera.project(np.c_[moved, np.zeros(len(moved))])
        return np.where(np.isfinite(ground), out, sole_px)

    def _ground_and_away(self, sole_px: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ground points (N, 2) of image points on the ground and the unit directions away from
        the camera there (N, 2)."""
        ground = self.camera.ground_points(sole_px)[:, :2]
        away = ground - self.camera.center[None, :2]
        return ground, away / np.maximum(np.linalg.norm(away, axis=1, keepdims=True), 1e-9)

    def plausible_box(self, box: np.ndarray, heights_m=(1.0, 2.3)) -> bool:
        """Could this box (xyxy) be a whole person standing where its bottom is?"""
        x = (box[0] + box[2]) / 2
        h, in_range, _ = self.measure(np.array([[x, box[1]]]), np.array([[x, box[3]]]))
        return bool(in_range[0] and heights_m[0] <= h[0] <= heights_m[1])

    # ------------------------------------------------------------------ heights
    def measure(self, head_px: np.ndarray, sole_px: np.ndarray):
        """Heights (N,), ``in_range`` (N,) bool, metres per pixel of head-to-sole length (N,)."""
        head_px = np.asarray(head_px, float).reshape(-1, 2)
        sole_px = np.asarray(sole_px, float).reshape(-1, 2)
        length = np.linalg.norm(head_px - sole_px, axis=1)
        if self.method == "metric":
            h = self.camera.heights(head_px, sole_px)
            in_range = np.isfinite(self.camera.ground_points(sole_px)[:, 0])
        else:
            d = self.calibration.rule_distance(sole_px)
            h = self.calibration.cf(d, self.rule) * length
            in_range = self.calibration.in_valid_range(d)
        h = np.where(np.isfinite(h), h, np.nan)
        with np.errstate(divide="ignore", invalid="ignore"):
            m_per_px = np.where(length > 0, h / length, np.nan)
        return h, in_range, m_per_px

    def systematic_sigma(self, head_px: np.ndarray, sole_px: np.ndarray, heights: np.ndarray,
                         heading_xy: np.ndarray | None = None) -> np.ndarray:
        """1-sigma error of each height that is the same in every frame of a person: the
        calibration's (:meth:`calibration_sigma`) and, with a camera, the sole model's
        (:meth:`sole_model_sigma`), in quadrature."""
        return np.hypot(self.calibration_sigma(head_px, sole_px, heights),
                        self.sole_model_sigma(head_px, sole_px, heading_xy))

    def sole_model_sigma(self, head_px: np.ndarray, sole_px: np.ndarray, heading_xy: np.ndarray | None = None) -> np.ndarray:
        """What moving the point under the head along the ground (away from the camera) by
        SOLE_MODEL_SIGMA_M and, for walkers (``heading_xy`` (N, 2), zeros: standing), by
        SOLE_STRIDE_SIGMA_M times the cosine between heading and line of sight, in quadrature,
        does to each height (metric method; zeros for the rule, which takes the lowest point as
        it is)."""
        head_px = np.asarray(head_px, float).reshape(-1, 2)
        sole_px = np.asarray(sole_px, float).reshape(-1, 2)
        if self.method != "metric" or not len(sole_px):
            return np.zeros(len(sole_px))
        ground, away = self._ground_and_away(sole_px)
        along = np.zeros(len(ground)) if heading_xy is None else np.abs(_towards_camera(heading_xy, away, standing=0.0))
        reach = np.hypot(SOLE_MODEL_SIGMA_M, SOLE_STRIDE_SIGMA_M * along)
        return np.nan_to_num(np.abs(self._moved_away(head_px, sole_px, ground, away, reach)), nan=0.0)

    def ground_slope(self, head_px: np.ndarray, sole_px: np.ndarray,
                     heading_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Each sole's ground distance from the camera (m), how much the height changes per metre
        of moving that point away from the camera, and |cosine| between the walking direction
        (``heading_xy`` (N, 2), zeros: standing) and the line of sight (0 standing) (metric
        method; NaN for the rule)."""
        head_px = np.asarray(head_px, float).reshape(-1, 2)
        sole_px = np.asarray(sole_px, float).reshape(-1, 2)
        if self.method != "metric" or not len(sole_px):
            return (np.full(len(sole_px), np.nan),) * 3
        ground, away = self._ground_and_away(sole_px)
        distance = np.linalg.norm(ground - self.camera.center[None, :2], axis=1)
        step = 0.01
        slope = self._moved_away(head_px, sole_px, ground, away, np.full(len(ground), step)) / step
        return distance, slope, np.abs(_towards_camera(heading_xy, away, standing=0.0))

    def _moved_away(self, head_px, sole_px, ground, away, reach) -> np.ndarray:
        """The change of each height when its ground point moves ``reach`` metres away from the camera."""
        moved = self.camera.project(np.c_[ground + reach[:, None] * away, np.zeros(len(ground))])
        return self.camera.heights(head_px, moved) - self.camera.heights(head_px, sole_px)

    def calibration_sigma(self, head_px: np.ndarray, sole_px: np.ndarray, heights: np.ndarray) -> np.ndarray:
        """1-sigma calibration error of each height (the same error in every frame of a person).

        metric: the camera's parameter covariance propagated (``bundle.height_sigma``); zero when
        the calibration carries none (a camera given as known). rule: the chosen rule's residual
        RMS of Cf times the pixel height (the rule's misfit at any distance), and never less than
        RULE_MODEL_FRAC of the height (what the rule cannot know: perspective along the body).
        Both with, in quadrature, the scale uncertainty soft marker edges leave (the calibration's
        ``source["edge_scale_sigma"]``, absent when they are sharp)."""
        head_px = np.asarray(head_px, float).reshape(-1, 2)
        sole_px = np.asarray(sole_px, float).reshape(-1, 2)
        # soft marker edges leave a scale uncertainty in every height (calibration.edge_scale_sigma)
        scale = float((self.calibration.source or {}).get("edge_scale_sigma") or 0.0)
        edge = scale * np.abs(np.nan_to_num(np.asarray(heights, float))) * np.ones(len(head_px))
        if self.method == "metric":
            report = self.calibration.camera_report or {}
            if not report.get("covariance"):
                return edge
            if self._height_sigma is None:  # the perturbed cameras, built once
                from .bundle import height_sigma_model

                self._height_sigma = height_sigma_model(self.camera, report)
            return np.hypot(self._height_sigma(head_px, sole_px), edge)
        fit = self.calibration.rules[self.rule]
        rms = float(fit.get("rms") or 0.0)
        misfit = rms * np.linalg.norm(head_px - sole_px, axis=1)
        return np.hypot(np.maximum(misfit, RULE_MODEL_FRAC * np.abs(np.nan_to_num(np.asarray(heights, float)))), edge)


def _towards_camera(heading_xy: np.ndarray, away: np.ndarray, standing: float) -> np.ndarray:
    """Cosine between each walking direction (N, 2) and the direction to the camera (``-away``);
    ``standing`` where the heading is zero."""
    heading = np.asarray(heading_xy, float).reshape(-1, 2)
    speed = np.linalg.norm(heading, axis=1)
    return np.where(speed > 0, -np.einsum("ij,ij->i", heading, away) / np.maximum(speed, 1e-12), standing)
