"""A flat, anti-aliased person figure on a textured background, with exact head-top and sole
positions: test material for the silhouette stage (no camera, no video coding)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

COLOURS = dict(hair=(60, 60, 60), skin=(140, 160, 200), shirt=(40, 40, 180), legs=(120, 60, 30), shoes=(25, 25, 28))


@dataclass
class Figure:
    image: np.ndarray  # BGR uint8
    background: np.ndarray  # the empty scene (no noise, no shadow)
    head: np.ndarray  # (2,) true head top
    sole: np.ndarray  # (2,) true sole, on the figure's axis
    up: np.ndarray  # (2,) the figure's up direction in the image
    box: np.ndarray  # (4,) tight box of the figure


def textured_background(size=(160, 240)) -> np.ndarray:
    w, h = size
    yy, xx = np.mgrid[0:h, 0:w]
    bg = np.stack([90 + 30 * np.sin(xx / 7.0) + 10 * np.cos(yy / 5.0),
                   120 + 20 * np.cos(xx / 11.0 + yy / 13.0),
                   100 + 25 * np.sin(yy / 9.0)], -1)
    return np.clip(bg, 0, 255).astype(np.uint8)


def render_figure(top=(80.3, 30.4), height=150.0, roll_deg=0.0, size=(160, 240), colours=None,
                  background=None, noise=2.0, shadow=0.0, lying=False, rng=None, ss=8) -> Figure:
    """Head circle, neck, torso, two legs, flat-soled shoes; ``roll_deg`` turns the figure's up
    direction; ``shadow`` darkens a wide soft patch of ground under the shoes by that share;
    ``lying`` turns the figure on its side (not upright)."""
    rng = rng or np.random.default_rng(0)
    w, h = size
    c = dict(COLOURS, **(colours or {}))
    bg = textured_background(size) if background is None else background
    H = float(height)
    t = np.radians(roll_deg + (90.0 if lying else 0.0))
    R = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    origin = np.asarray(top, float)
    to_image = lambda pts: np.asarray(pts, float) @ R.T + origin  # noqa: E731  local (u right, v down)
    colour = np.zeros((h * ss, w * ss, 3), np.float32)
    cover = np.zeros((h * ss, w * ss), np.float32)

    def poly(pts, col):
        p = (to_image(pts) * ss + (ss - 1) / 2) * 16
        m = np.zeros(cover.shape, np.uint8)
        cv2.fillPoly(m, [np.round(p).astype(np.int32)], 1, lineType=cv2.LINE_8, shift=4)
        colour[m > 0] = col
        cover[m > 0] = 1

    r = 0.065 * H
    ang = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    poly(np.c_[r * np.cos(ang), r + r * np.sin(ang)], c["hair"])
    poly(np.c_[0.8 * r * np.cos(ang), 1.15 * r + 0.8 * r * np.sin(ang)], c["skin"])
    poly([[-0.03 * H, 0.12 * H], [0.03 * H, 0.12 * H], [0.03 * H, 0.18 * H], [-0.03 * H, 0.18 * H]], c["skin"])
    poly([[-0.13 * H, 0.17 * H], [0.13 * H, 0.17 * H], [0.11 * H, 0.52 * H], [-0.11 * H, 0.52 * H]], c["shirt"])
    poly([[-0.10 * H, 0.5 * H], [-0.01 * H, 0.5 * H], [-0.03 * H, 0.96 * H], [-0.09 * H, 0.96 * H]], c["legs"])
    poly([[0.01 * H, 0.5 * H], [0.10 * H, 0.5 * H], [0.09 * H, 0.96 * H], [0.03 * H, 0.96 * H]], c["legs"])
    poly([[-0.11 * H, 0.955 * H], [-0.02 * H, 0.955 * H], [-0.02 * H, H], [-0.11 * H, H]], c["shoes"])
    poly([[0.02 * H, 0.955 * H], [0.12 * H, 0.955 * H], [0.12 * H, H], [0.02 * H, H]], c["shoes"])
    fig = cv2.resize(colour, (w, h), interpolation=cv2.INTER_AREA)
    cov = cv2.resize(cover, (w, h), interpolation=cv2.INTER_AREA)[..., None]
    ground = bg.astype(np.float32)
    sole = to_image([[0.0, H]])[0]
    if shadow > 0:
        yy, xx = np.mgrid[0:h, 0:w]
        e = ((xx - sole[0]) / (0.25 * H)) ** 2 + ((yy - sole[1] - 2) / (0.03 * H)) ** 2
        ground = ground * (1 - shadow * np.exp(-1.5 * e))[..., None]
    img = ground * (1 - cov) + np.where(cov > 0, fig / np.maximum(cov, 1e-6), 0) * cov
    img = np.clip(img + rng.normal(0, noise, img.shape), 0, 255).astype(np.uint8)
    ys, xs = np.nonzero(cov[..., 0] > 0.01)
    return Figure(img, bg, to_image([[0.0, 0.0]])[0], sole, R @ np.array([0.0, -1.0]),
                  np.array([xs.min(), ys.min(), xs.max(), ys.max()], float))
