"""Simulated hand-marked head/foot points of people walking through a known camera's view.

Used by tests/test_walkers.py, tests/test_points.py and bench/points.py. The generative model:
a person of standing height H walks a straight path across the visible ground; at each hand-marked
frame the head top is at H minus a gait dip g = G (1 - cos phase) / 2 (G per person, 0 at
mid-stance), optionally displaced sideways from the foot point by a lean; the marked pixels get
isotropic Gaussian noise, integer rounding and, for a few pairs, a gross slip of the mouse.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass

import numpy as np

from stature.camera import Camera

STEP_M = 0.7  # one step: one gait dip
SPEED_M_S = 1.35
FPS = 25.0


@dataclass
class Walk:
    person: str
    height_m: float  # standing height (truth)
    frames: np.ndarray  # (n,)
    head: np.ndarray  # (n, 2) marked pixels
    foot: np.ndarray  # (n, 2)
    dips_m: np.ndarray  # (n,) true gait dip of each pair
    outlier: np.ndarray  # (n,) bool: a gross mark error was injected

    def rows(self, with_height: bool = True) -> list[dict]:
        out = []
        for k in range(len(self.frames)):
            row = {"person": self.person, "frame": int(self.frames[k]),
                   "head_x": f"{self.head[k, 0]:.1f}", "head_y": f"{self.head[k, 1]:.1f}",
                   "foot_x": f"{self.foot[k, 0]:.1f}", "foot_y": f"{self.foot[k, 1]:.1f}"}
            if with_height:
                row["height_m"] = f"{self.height_m:.4f}"
            out.append(row)
        return out


def visible_ground(camera: Camera, height_m: float, rng, n: int = 4000, margin_px: float = 6.0,
                   min_height_px: float = 60.0, max_range_m: float = 40.0) -> np.ndarray:
    """Ground points (m, 2) where a person of ``height_m`` is wholly in view, at least
    ``min_height_px`` tall."""
    w, h = camera.image_size
    px = np.c_[rng.uniform(0, w - 1, n), rng.uniform(0, h - 1, n)]
    g = camera.ground_points(px)[:, :2]
    g = g[np.all(np.isfinite(g), axis=1)]
    c = camera.center[:2]
    g = g[np.linalg.norm(g - c, axis=1) < max_range_m]
    foot = camera.project(np.c_[g, np.zeros(len(g))])
    head = camera.project(np.c_[g, np.full(len(g), height_m)])
    inside = lambda p: (p[:, 0] > margin_px) & (p[:, 0] < w - 1 - margin_px) & (p[:, 1] > margin_px) & (p[:, 1] < h - 1 - margin_px)
    ok = inside(foot) & inside(head) & (foot[:, 1] - head[:, 1] > min_height_px)
    return g[ok]


def simulate_walk(camera: Camera, height_m: float, n_pairs: int, rng, person: str = "p1",
                  noise_px: float = 1.5, gait_amplitude_m: float | None = 0.035, lean_sigma_m: float = 0.0,
                  n_outliers: int = 0, outlier_px: tuple[float, float] = (8.0, 20.0), round_px: bool = True,
                  min_height_px: float | None = None, min_path_m: float = 4.0, through: bool = True) -> Walk:
    """One person walking a straight path through the view (``through``: from one side of the
    visible ground to the other; else between two random visible points); ``n_pairs`` hand-marked
    frames. People smaller than ``min_height_px`` (default 12 % of the image height) are not marked."""
    if min_height_px is None:
        min_height_px = 0.12 * camera.image_size[1]
    ground = visible_ground(camera, height_m, rng, min_height_px=min_height_px)
    if len(ground) < 20:
        raise ValueError("this camera sees too little ground for the simulated walker")
    for _ in range(200):
        if through:  # enter the view at one side, leave at the other, in a random direction
            angle = rng.uniform(0, 2 * np.pi)
            u = np.array([np.cos(angle), np.sin(angle)])
            proj = ground @ u
            lo, hi = np.quantile(proj, [0.08, 0.92])
            a = ground[rng.choice(np.flatnonzero(proj <= lo))]
            b = ground[rng.choice(np.flatnonzero(proj >= hi))]
        else:
            a, b = ground[rng.integers(len(ground), size=2)]
        if np.linalg.norm(b - a) < min_path_m:
            continue
        s = np.sort(rng.uniform(0, 1, 4 * n_pairs))
        pts = a[None, :] + s[:, None] * (b - a)[None, :]
        foot = camera.project(np.c_[pts, np.zeros(len(pts))])
        head = camera.project(np.c_[pts, np.full(len(pts), height_m)])
        w, h = camera.image_size
        ok = (np.min(np.c_[foot, head], axis=1) > 6) & (np.max(np.c_[foot[:, 0], head[:, 0]], axis=1) < w - 7) \
            & (np.max(np.c_[foot[:, 1], head[:, 1]], axis=1) < h - 7) & (foot[:, 1] - head[:, 1] > min_height_px)
        if ok.sum() >= n_pairs:
            keep = np.sort(rng.choice(np.flatnonzero(ok), n_pairs, replace=False))
            pts, s = pts[keep], s[keep]
            break
    else:
        raise ValueError("no straight path with enough visible positions")
    travelled = s * np.linalg.norm(b - a)
    frames = np.round(travelled / SPEED_M_S * FPS).astype(int)
    frames += np.arange(len(frames))  # distinct frame numbers
    phase = 2 * np.pi * travelled / STEP_M + rng.uniform(0, 2 * np.pi)
    amp = 0.0 if gait_amplitude_m is None else gait_amplitude_m
    dips = amp * (1 - np.cos(phase)) / 2
    head_xy = pts + rng.normal(0, lean_sigma_m, pts.shape) if lean_sigma_m > 0 else pts
    foot_px = camera.project(np.c_[pts, np.zeros(len(pts))])
    head_px = camera.project(np.c_[head_xy, height_m - dips])
    foot_px = foot_px + rng.normal(0, noise_px, foot_px.shape)
    head_px = head_px + rng.normal(0, noise_px, head_px.shape)
    bad = np.zeros(len(pts), dtype=bool)
    if n_outliers:
        idx = rng.choice(len(pts), min(n_outliers, len(pts)), replace=False)
        for i in idx:
            ang = rng.uniform(0, 2 * np.pi)
            jump = rng.uniform(*outlier_px) * np.array([np.cos(ang), np.sin(ang)])
            if rng.uniform() < 0.5:
                head_px[i] += jump
            else:
                foot_px[i] += jump
            bad[i] = True
    if round_px:
        foot_px, head_px = np.round(foot_px), np.round(head_px)
    w, h = camera.image_size
    foot_px = np.clip(foot_px, 0, [w - 1, h - 1])
    head_px = np.clip(head_px, 0, [w - 1, h - 1])
    return Walk(person, float(height_m), frames, head_px, foot_px, dips, bad)


def write_csv(path, walks: list[Walk], with_height: bool = True) -> None:
    rows = [r for w in walks for r in w.rows(with_height)]
    with open(path, "w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def fov_focal(image_width: int, hfov_deg: float) -> float:
    return image_width / 2 / np.tan(np.radians(hfov_deg) / 2)
