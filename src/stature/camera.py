"""A metric pinhole camera over a flat ground, in OpenCV's terms. Pure functions, no I/O.

World frame: metres, Z up, the ground is the plane Z = 0. The camera maps world points to
pixels with ``x_cam = R @ X + t`` (world -> camera, OpenCV's rvec/tvec), then the intrinsic
matrix ``K`` and OpenCV's distortion ``dist = [k1, k2, p1, p2, k3]``.

Single-view metrology: a person's sole pixel back-projects onto the ground; the height is where
the vertical through that ground point comes closest to the ray of the head-top pixel. This is
exact at any tilt, roll and position on the ground.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np


PARAMETER_NAMES = ("focal_px", "cx_px", "cy_px", "k1", "k2", "pitch_deg", "roll_deg", "camera_height_m")


@dataclass(frozen=True)
class Camera:
    """A calibrated camera: intrinsics, lens distortion and pose (world -> camera)."""

    image_size: tuple[int, int]  # (width, height) in pixels
    K: np.ndarray  # 3x3
    dist: np.ndarray  # (5,) k1, k2, p1, p2, k3
    rvec: np.ndarray  # (3,) Rodrigues, world -> camera
    tvec: np.ndarray  # (3,) world -> camera, metres
    # optional 1-sigma uncertainties and covariance of the solved parameters (see bundle.py)
    extras: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "K", np.asarray(self.K, dtype=float).reshape(3, 3))
        d = np.zeros(5)
        given = np.asarray(self.dist, dtype=float).ravel()
        d[: min(5, given.size)] = given[:5]
        object.__setattr__(self, "dist", d)
        object.__setattr__(self, "rvec", np.asarray(self.rvec, dtype=float).reshape(3))
        object.__setattr__(self, "tvec", np.asarray(self.tvec, dtype=float).reshape(3))
        object.__setattr__(self, "image_size", (int(self.image_size[0]), int(self.image_size[1])))

    # ----------------------------------------------------------------- construction helpers
    @staticmethod
    def from_pose(
        image_size: tuple[int, int],
        focal_px: float,
        camera_height_m: float,
        pitch_deg: float,
        roll_deg: float = 0.0,
        yaw_deg: float = 0.0,
        position_xy: tuple[float, float] = (0.0, 0.0),
        principal_point: tuple[float, float] | None = None,
        dist=(0.0, 0.0, 0.0, 0.0, 0.0),
    ) -> "Camera":
        """A camera at ``camera_height_m`` above the ground looking along +Y (yaw 0), tilted down by
        ``pitch_deg`` (positive = looking down), rolled by ``roll_deg`` about its optical axis."""
        w, h = image_size
        cx, cy = principal_point if principal_point is not None else ((w - 1) / 2.0, (h - 1) / 2.0)
        K = np.array([[focal_px, 0, cx], [0, focal_px, cy], [0, 0, 1.0]])
        R = rotation_from_angles(pitch_deg, roll_deg, yaw_deg)
        C = np.array([position_xy[0], position_xy[1], camera_height_m], dtype=float)
        t = -R @ C
        rvec, _ = cv2.Rodrigues(R)
        return Camera(image_size, K, np.asarray(dist, float), rvec.ravel(), t)

    # ----------------------------------------------------------------- derived quantities
    @property
    def R(self) -> np.ndarray:
        return cv2.Rodrigues(self.rvec)[0]

    @property
    def center(self) -> np.ndarray:
        """Camera centre in world coordinates."""
        return -self.R.T @ self.tvec

    @property
    def height_m(self) -> float:
        return float(self.center[2])

    @property
    def focal_px(self) -> float:
        return float((self.K[0, 0] + self.K[1, 1]) / 2)

    def angles_deg(self) -> dict[str, float]:
        """Pitch (down positive), roll and yaw as used by :meth:`from_pose`."""
        pitch, roll, yaw = angles_from_rotation(self.R)
        return {"pitch_deg": pitch, "roll_deg": roll, "yaw_deg": yaw}

    # ----------------------------------------------------------------- named parameters
    def parameters(self) -> dict[str, float]:
        """The camera's named parameters (:data:`PARAMETER_NAMES`), as calibrations solve them."""
        pitch, roll, _ = angles_from_rotation(self.R)
        return {"focal_px": self.focal_px, "cx_px": float(self.K[0, 2]), "cy_px": float(self.K[1, 2]),
                "k1": float(self.dist[0]), "k2": float(self.dist[1]), "pitch_deg": pitch, "roll_deg": roll,
                "camera_height_m": self.height_m}

    def with_parameters(self, values: dict) -> "Camera":
        """This camera with some named parameters replaced; yaw, ground position, the fx/fy ratio
        and skew kept (fx, fy and skew scale together with ``focal_px``)."""
        unknown = set(values) - set(PARAMETER_NAMES)
        if unknown:
            raise ValueError(f"unknown camera parameter(s): {', '.join(sorted(unknown))}")
        K, dist = self.K.copy(), self.dist.copy()
        if "focal_px" in values:
            scale = values["focal_px"] / self.focal_px
            K[0, 0] *= scale
            K[1, 1] *= scale
            K[0, 1] *= scale
        K[0, 2] = values.get("cx_px", K[0, 2])
        K[1, 2] = values.get("cy_px", K[1, 2])
        dist[0] = values.get("k1", dist[0])
        dist[1] = values.get("k2", dist[1])
        pitch, roll, yaw = angles_from_rotation(self.R)
        R = rotation_from_angles(values.get("pitch_deg", pitch), values.get("roll_deg", roll), yaw)
        C = self.center
        C[2] = values.get("camera_height_m", C[2])
        return Camera(self.image_size, K, dist, cv2.Rodrigues(R)[0].ravel(), -R @ C, extras=self.extras)

    # ----------------------------------------------------------------- projection
    def project(self, points_world: np.ndarray) -> np.ndarray:
        """World points (N,3) -> distorted pixels (N,2)."""
        pts = np.asarray(points_world, dtype=float).reshape(-1, 3)
        img, _ = cv2.projectPoints(pts, self.rvec, self.tvec, self.K, self.dist)
        return img.reshape(-1, 2)

    def depth(self, points_world: np.ndarray) -> np.ndarray:
        """Z of world points in the camera frame (positive in front of the camera)."""
        pts = np.asarray(points_world, dtype=float).reshape(-1, 3)
        return (pts @ self.R.T + self.tvec)[:, 2]

    def undistort_pixels(self, pixels: np.ndarray) -> np.ndarray:
        """Distorted pixels (N,2) -> ideal pinhole pixels (N,2) of the same K."""
        px = np.asarray(pixels, dtype=float).reshape(-1, 1, 2)
        if not np.any(self.dist):
            return px.reshape(-1, 2).copy()
        und = cv2.undistortPoints(
            px, self.K, self.dist, None, self.K,
            criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 60, 1e-12),
        )
        return und.reshape(-1, 2)

    def rays(self, pixels: np.ndarray) -> np.ndarray:
        """Unit direction (N,3), in world coordinates, of the ray through each (distorted) pixel."""
        und = self.undistort_pixels(pixels)
        homog = np.c_[und, np.ones(len(und))]
        d_cam = homog @ np.linalg.inv(self.K).T
        d_world = d_cam @ self.R  # R.T @ d for each row
        return d_world / np.linalg.norm(d_world, axis=1, keepdims=True)

    def ground_points(self, pixels: np.ndarray, z: float = 0.0) -> np.ndarray:
        """Back-project pixels onto the horizontal plane Z = z. Rays that do not go down to it
        (at or above the horizon) give NaN."""
        d = self.rays(pixels)
        c = self.center
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (z - c[2]) / d[:, 2]
        s = np.where(s > 0, s, np.nan)
        return c[None, :] + s[:, None] * d

    def heights(self, head_pixels: np.ndarray, sole_pixels: np.ndarray) -> np.ndarray:
        """Height (m) of the head-top pixel above the ground point seen at the sole pixel.

        The sole is put on the ground; the height is where the vertical through that point
        comes closest to the head-top ray (least-squares line-line closest approach)."""
        P = self.ground_points(sole_pixels)
        d = self.rays(head_pixels)
        c = self.center
        # minimise |c + a d - P - b e_z|^2 over (a, b): 2x2 normal equations per row
        w = P - c[None, :]
        dz = d[:, 2]
        # [d.d  -dz; -dz  1] [a b]^T = [d.w ; -w_z]
        det = 1.0 - dz * dz
        dw = np.einsum("ij,ij->i", d, w)
        with np.errstate(divide="ignore", invalid="ignore"):
            a = (dw - dz * w[:, 2]) / det
            b = a * dz - w[:, 2]
        return b

    def height(self, head_pixel, sole_pixel) -> float:
        return float(self.heights(np.reshape(head_pixel, (1, 2)), np.reshape(sole_pixel, (1, 2)))[0])

    def head_pixel_for(self, sole_pixel, height_m: float) -> np.ndarray:
        """The pixel where a head of ``height_m`` appears above the person standing at ``sole_pixel``."""
        P = self.ground_points(np.reshape(sole_pixel, (1, 2)))[0]
        return self.project(P + np.array([0, 0, height_m]))[0]

    def vertical_direction_px(self, pixel) -> np.ndarray:
        """Unit image direction (dx, dy) of 'up' (world +Z) at a ground pixel; points upwards in
        the image for a camera looking down."""
        P = self.ground_points(np.reshape(pixel, (1, 2)))[0]
        a, b = self.project(np.stack([P, P + np.array([0, 0, 0.1])]))
        v = b - a
        return v / np.linalg.norm(v)

    # ----------------------------------------------------------------- serialisation
    def to_dict(self) -> dict:
        out = {
            "image_size": list(self.image_size),
            "K": self.K.tolist(),
            "dist": self.dist.tolist(),
            "rvec": self.rvec.tolist(),
            "tvec": self.tvec.tolist(),
            "derived": {
                "focal_px": self.focal_px,
                "camera_height_m": self.height_m,
                **self.angles_deg(),
            },
        }
        if self.extras:
            out["extras"] = _jsonable(self.extras)
        return out

    @staticmethod
    def from_dict(d: dict) -> "Camera":
        """Build from an OpenCV-style dict; raises ValueError with a one-line reason when bad."""
        return camera_from_dict(d)


def camera_from_dict(d: dict, expect_size: tuple[int, int] | None = None) -> Camera:
    if not isinstance(d, dict):
        raise ValueError("camera must be a JSON object with image_size, K, dist, rvec, tvec")
    for key in ("image_size", "K", "rvec", "tvec"):
        if key not in d:
            raise ValueError(f"camera is missing '{key}'")
    if not isinstance(d["image_size"], (list, tuple)) or any(isinstance(v, bool) or not isinstance(v, (int, float))
                                                              for v in d["image_size"]):
        raise ValueError("camera image_size must be [width, height], two positive integers")
    extras = d.get("extras", {})
    if not isinstance(extras, dict):
        raise ValueError("camera extras must be a JSON object (or left out)")
    try:
        size = np.asarray(d["image_size"], dtype=float)
        K = np.asarray(d["K"], dtype=float)
        dist = np.asarray(d.get("dist", [0, 0, 0, 0, 0]), dtype=float).ravel()
        rvec = np.asarray(d["rvec"], dtype=float)
        tvec = np.asarray(d["tvec"], dtype=float).ravel()
    except (TypeError, ValueError):
        raise ValueError("camera values must be numbers (image_size, K, dist, rvec, tvec)") from None
    if size.shape != (2,) or not np.all(np.isfinite(size)) or np.any(size <= 0) or np.any(size != np.round(size)):
        raise ValueError("camera image_size must be [width, height], two positive integers")
    if np.any(size > MAX_IMAGE_SIDE_PX):
        raise ValueError(f"camera image_size {size[0]:.0f}x{size[1]:.0f}: a side over {MAX_IMAGE_SIDE_PX} pixels is no video's")
    if K.shape != (3, 3):
        raise ValueError(f"camera K must be 3x3, got shape {list(K.shape)}")
    if dist.size not in (4, 5, 8, 12, 14):
        raise ValueError(f"camera dist must have 4, 5, 8, 12 or 14 values, got {dist.size}")
    if dist.size > 5 and np.any(dist[5:]):
        raise ValueError("camera dist: only k1, k2, p1, p2, k3 are supported")
    if rvec.shape == (3, 3):  # a rotation matrix given instead of a Rodrigues vector
        if not np.all(np.isfinite(rvec)) or not np.allclose(rvec @ rvec.T, np.eye(3), atol=1e-4) \
                or np.linalg.det(rvec) < 0:
            raise ValueError("camera rvec given as a 3x3 matrix is not a rotation")
        rvec = cv2.Rodrigues(rvec)[0].ravel()
    rvec = rvec.ravel()
    if rvec.shape != (3,):
        raise ValueError(f"camera rvec must have 3 values (Rodrigues) or be a 3x3 rotation, got {rvec.size}")
    if tvec.shape != (3,):
        raise ValueError(f"camera tvec must have 3 values, got {tvec.size}")
    for name, arr in (("K", K), ("dist", dist), ("rvec", rvec), ("tvec", tvec)):
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"camera {name} contains NaN or infinite values")
    if K[0, 0] <= 0 or K[1, 1] <= 0 or abs(K[2, 2] - 1) > 1e-9 or np.any(K[1:, 0] != 0) or K[2, 1] != 0:
        raise ValueError("camera K must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0")
    w, h = int(size[0]), int(size[1])
    if expect_size is not None and (w, h) != tuple(expect_size):
        raise ValueError(f"camera image_size {w}x{h} differs from the video's {expect_size[0]}x{expect_size[1]}")
    cam = Camera((w, h), K, dist[:5], rvec, tvec, extras=dict(extras))
    if cam.height_m <= 0:
        raise ValueError(f"camera is {cam.height_m:.3f} m above the ground: it must be above it (Z up, ground Z = 0)")
    if cam.height_m > MAX_CAMERA_HEIGHT_M:
        raise ValueError(f"camera is {cam.height_m:.0f} m above the ground: the world's units must be metres "
                         "(tvec in millimetres? divide it by 1000)")
    return cam


MAX_IMAGE_SIDE_PX = 65536  # wider or taller: not a video's frame (a typo, or a number gone wrong)

# Higher than this, a camera sees no person as more than a few pixels: the world's units are not
# metres (a calibration in millimetres, as Tsai's tools write it, puts a CCTV camera 7000 "m" up)
MAX_CAMERA_HEIGHT_M = 1000.0


def rotation_from_angles(pitch_deg: float, roll_deg: float = 0.0, yaw_deg: float = 0.0) -> np.ndarray:
    """World -> camera rotation for a camera looking along world +Y (yaw 0), pitched down by
    ``pitch_deg``, rolled about its optical axis by ``roll_deg`` (positive = image turns clockwise
    as seen by the viewer... i.e. a rotation of the camera about +z_cam), yawed about world Z."""
    p, r, y = np.radians([pitch_deg, roll_deg, yaw_deg])
    # level camera looking along +Y: x_cam = +X, y_cam = -Z (image down), z_cam = +Y
    R0 = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
    cy_, sy_ = np.cos(y), np.sin(y)
    Ryaw = np.array([[cy_, sy_, 0], [-sy_, cy_, 0], [0, 0, 1.0]])  # world rotated by -yaw
    cp, sp = np.cos(p), np.sin(p)
    Rpitch = np.array([[1.0, 0, 0], [0, cp, -sp], [0, sp, cp]])  # about x_cam: look down
    cr, sr = np.cos(r), np.sin(r)
    Rroll = np.array([[cr, -sr, 0], [sr, cr, 0], [0, 0, 1.0]])  # about z_cam
    return Rroll @ Rpitch @ R0 @ Ryaw


def angles_from_rotation(R: np.ndarray) -> tuple[float, float, float]:
    """Inverse of :func:`rotation_from_angles`: (pitch, roll, yaw) in degrees."""
    # optical axis in world = R.T @ e_z ; pitch from its elevation
    axis = R.T @ np.array([0, 0, 1.0])
    pitch = np.degrees(np.arcsin(np.clip(-axis[2], -1, 1)))
    yaw = np.degrees(np.arctan2(-axis[0], axis[1]))
    Rbase = rotation_from_angles(pitch, 0.0, yaw)
    Rroll = R @ Rbase.T
    roll = np.degrees(np.arctan2(Rroll[1, 0], Rroll[0, 0]))
    return float(pitch), float(roll), float(yaw)


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    return x
