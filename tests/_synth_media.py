"""Helpers for the synth tests: an independent sub-pixel corner locator and decoded frames."""

from __future__ import annotations

import cv2
import numpy as np


def refine_square_corners(gray: np.ndarray, corners, cells: int = 6, iters: int = 3) -> np.ndarray:
    """Sub-pixel outer corners of a dark square (the marker's black border) on a light quiet zone.

    Each side is located by intensity profiles across it: the edge offset along the normal is the
    profile's integrated 'whiteness' (exact for a box-filtered straight edge), a line is fitted to
    these points, and adjacent lines are intersected. Started from rough corners, iterated."""
    g = gray.astype(np.float32)
    c = np.asarray(corners, float).copy()
    for _ in range(iters):
        lines = []
        center = c.mean(0)
        for k in range(4):
            p, q = c[k], c[(k + 1) % 4]
            side = np.linalg.norm(q - p)
            t = (q - p) / side
            n = np.array([-t[1], t[0]])
            if n @ (p - center) < 0:
                n = -n
            cell = side / cells
            fr = np.linspace(0.15, 0.85, max(8, int(4 * side)))
            offs = np.linspace(-0.45 * cell, 0.45 * cell, 81)
            base = p[None, :] + fr[:, None] * (q - p)[None, :]
            pts = base[:, None, :] + offs[None, :, None] * n[None, None, :]
            prof = cv2.remap(g, pts[..., 0].astype(np.float32), pts[..., 1].astype(np.float32), cv2.INTER_LINEAR)
            lo, hi = np.median(prof[:, :8]), np.median(prof[:, -8:])
            frac = np.clip((prof - lo) / (hi - lo), 0, 1)
            step = offs[1] - offs[0]
            o = offs[-1] - (frac[:, :-1] + frac[:, 1:]).sum(1) * step / 2
            found = base + o[:, None] * n
            m = found.mean(0)
            _, _, vt = np.linalg.svd(found - m)
            lines.append((m, vt[0]))
        new = []
        for k in range(4):
            (m1, d1), (m2, d2) = lines[(k - 1) % 4], lines[k]
            s = np.linalg.solve(np.array([d1, -d2]).T, m2 - m1)
            new.append(m1 + s[0] * d1)
        c = np.array(new)
    return c


def read_frames(path: str) -> list[np.ndarray]:
    cap = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        frames.append(frame)
    cap.release()
    return frames
