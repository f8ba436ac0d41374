"""A person's standing height and its 95 % interval from their per-frame heights. Pure functions.

Walking makes the apparent height oscillate once per step: the head is highest at mid-stance
(the stance leg straight, which is the standing height) and a few centimetres lower at double
support. A plain mean would report the middle of that dip, so:

- **walking** (a periodic component at step rate, 0.3-0.9 s, clearly above the noise): each step's
  peak is located on the lightly smoothed series and its value taken from a local quadratic fit
  to the raw heights around it (no max-of-noise bias); the height is the (outlier-trimmed,
  weighted) mean of the step peaks and its spread error is their standard error.
- **standing** (no step rhythm): the trimmed mean, its standard error corrected for the
  correlation of neighbouring frames.

The 95 % interval adds in quadrature (1) that statistical error (Student-t widened for few
samples), (2) a systematic pixel error of the head-top/sole localisation that does not average
out over frames (``systematic_px``, default :data:`SYSTEMATIC_PX`, times the metres per pixel at
the person), (3) the calibration's error propagated to this person (given by the caller, e.g.
from the camera's parameter covariance), and (4) for walkers, a gait-model term: real people's
mid-stance head height is not exactly their standing height (``gait_model_frac`` of the dip).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.stats import t as student_t

SYSTEMATIC_PX = 0.5  # 1-sigma of head-to-sole length error that is the same in every frame
GAIT_MODEL_FRAC = 0.1  # 1-sigma of (standing height - step peak) as a fraction of the dip
MIN_STEP_S, MAX_STEP_S = 0.3, 0.9


@dataclass(frozen=True)
class HeightSummary:
    height_m: float
    interval_m: tuple[float, float]
    sigma_m: float  # 1-sigma total (the interval is +-1.96 sigma, t-widened for the spread part)
    mode: str  # "walking" | "standing" | "few"
    n_frames: int
    step_frames: float | None = None  # step period when walking
    gait_dip_m: float | None = None  # peak-to-trough of the step oscillation
    n_steps: int = 0
    components_m: dict = field(default_factory=dict)  # 1-sigma of each error source

    def to_dict(self) -> dict:
        return {"height_m": self.height_m, "interval_m": list(self.interval_m), "sigma_m": self.sigma_m,
                "mode": self.mode, "n_frames": self.n_frames, "step_frames": self.step_frames,
                "gait_dip_m": self.gait_dip_m, "n_steps": self.n_steps, "components_m": self.components_m}


def summarise_height(frames, heights, fps: float, m_per_px: float, noise_m: float | None = None,
                     calibration_sigma_m: float = 0.0, systematic_px: float = SYSTEMATIC_PX,
                     gait_model_frac: float = GAIT_MODEL_FRAC, step_frames_hint: float | None = None) -> HeightSummary:
    """Standing height and 95 % interval from per-frame ``heights`` (m) at ``frames`` (indices).

    ``m_per_px``: metres per pixel of head-to-sole length at the person (typical over the frames).
    ``noise_m``: per-frame random error, if known; else estimated from the data.
    ``step_frames_hint``: the step period expected from the person's walking speed, if they walk:
    used (searched +-30 %) when the heights alone show no clear rhythm."""
    frames = np.asarray(frames, dtype=int)
    heights = np.asarray(heights, dtype=float)
    ok = np.isfinite(heights)
    frames, heights = frames[ok], heights[ok]
    order = np.argsort(frames, kind="stable")
    frames, heights = frames[order], heights[order]
    n = len(heights)
    if n == 0:
        raise ValueError("no heights to summarise")
    y = _on_grid(frames, heights)
    noise = noise_m if noise_m is not None else _frame_noise(y)
    step = _step_period(y, fps, noise) if n >= 12 else None
    dip = None
    if step is None and step_frames_hint and n >= 12:
        step, search = step_frames_hint, 0.3
    else:
        search = 0.15
    est = _segmented_gait_fit(y, step, search) if step else None
    if est is not None and not (heights.min() - 0.02 <= est[0] <= heights.max() + 0.02):
        est = None  # the harmonic curve ran off between sparse samples: no step peak is above them all
    if est is not None:
        value, se, dof, n_steps, dip = est
        mode = "walking"
    elif n >= 5:
        value, se, dof = _trimmed_mean(y)
        mode, n_steps, step = "standing", 0, None
    else:
        value, dof = float(np.median(heights)), max(1, n - 1)
        se = max(np.std(heights, ddof=1) if n > 1 else 0.0, noise) / np.sqrt(n)
        mode, n_steps, step = "few", 0, None
    components = {
        "spread": float(se * student_t.ppf(0.975, dof) / 1.959964),
        "pixel": float(systematic_px * m_per_px),
        "calibration": float(calibration_sigma_m),
        "gait_model": float(gait_model_frac * dip) if dip else 0.0,
    }
    sigma, interval = _interval(value, components)
    return HeightSummary(float(value), interval, sigma, mode, n,
                         float(step) if step else None, float(dip) if dip else None, n_steps, components)


def _interval(value: float, components: dict) -> tuple[float, tuple[float, float]]:
    """1-sigma of independent error parts (1-sigma each) and the 95 % interval around ``value``."""
    sigma = float(np.sqrt(sum(v * v for v in components.values())))
    half = 1.959964 * sigma
    return sigma, (float(value - half), float(value + half))


CENSORED_DIP_FRAC = 0.023  # a walker's head dips this share of their height from mid-stance to double support (3-5 cm)


def with_censored_peaks(summary: HeightSummary, dip_frac: float = CENSORED_DIP_FRAC) -> HeightSummary:
    """The standing height of a walker whose tallest phase was never measured (the head above the
    frame's top at mid-stance, the frames near double support used): the height is somewhere
    between what was measured and that plus the gait dip (``dip_frac`` of the height). It is taken
    at the middle, half the dip up, and half the dip is added to its 1-sigma as ``censored``."""
    half_dip = 0.5 * dip_frac * summary.height_m
    return _raised(summary, half_dip, "censored", half_dip)


UNRESOLVED_GAIT_SHARE = 0.5  # 1-sigma of that half dip, as a share of it (dips run 3-5 cm)


def with_unresolved_gait(summary: HeightSummary, dip_frac: float = CENSORED_DIP_FRAC,
                         share: float = UNRESOLVED_GAIT_SHARE) -> HeightSummary:
    """The standing height of someone who walked but whose frames show no step rhythm to fit (few
    frames, or few per step at a low frame rate): they caught the head at every phase of the step,
    so their mean lies about half the gait dip (``dip_frac`` of the height) under the head's
    height at mid-stance. It is taken half the dip up, with ``share`` of that in its 1-sigma as
    ``gait_unresolved`` (rendered at 8.3 fps: a 1.68 m walker's 13 used frames read 1.9 cm short,
    their interval not covering)."""
    half_dip = 0.5 * dip_frac * summary.height_m
    return _raised(summary, half_dip, "gait_unresolved", share * half_dip)


def _raised(summary: HeightSummary, by_m: float, part: str, sigma_m: float) -> HeightSummary:
    """``summary`` with its height ``by_m`` higher and ``sigma_m`` more in its 1-sigma as ``part``."""
    components = dict(summary.components_m, **{part: float(sigma_m)})
    value = float(summary.height_m + by_m)
    sigma, interval = _interval(value, components)
    return HeightSummary(value, interval, sigma, summary.mode, summary.n_frames, summary.step_frames,
                         summary.gait_dip_m, summary.n_steps, components)


# ---------------------------------------------------------------------- internals
def _on_grid(frames: np.ndarray, heights: np.ndarray) -> np.ndarray:
    """Heights on a regular frame grid from the first to the last frame, NaN where missing
    (several values on one frame are averaged)."""
    y = np.full(frames[-1] - frames[0] + 1, np.nan)
    idx = frames - frames[0]
    sums = np.bincount(idx, heights, minlength=len(y))
    counts = np.bincount(idx, minlength=len(y))
    np.divide(sums, counts, out=y, where=counts > 0)
    return y


def _frame_noise(y: np.ndarray) -> float:
    """Per-frame random error from second differences of consecutive frames (robust, MAD):
    the step rhythm is slow, so it hardly enters."""
    d2 = y[2:] - 2 * y[1:-1] + y[:-2]
    d2 = d2[np.isfinite(d2)]
    if len(d2) < 3:
        d1 = np.diff(y)
        d1 = d1[np.isfinite(d1)]
        return float(1.4826 * np.median(np.abs(d1)) / np.sqrt(2)) if len(d1) else 0.0
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / np.sqrt(6))


def _nan_smooth(y: np.ndarray, half: int) -> np.ndarray:
    """Moving average over 2*half+1 frames ignoring NaN (NaN where the window is empty)."""
    v = np.concatenate([[0.0], np.cumsum(np.where(np.isfinite(y), y, 0.0))])
    c = np.concatenate([[0.0], np.cumsum(np.isfinite(y))])
    i = np.arange(len(y))
    lo, hi = np.clip(i - half, 0, len(y)), np.clip(i + half + 1, 0, len(y))
    num, den = v[hi] - v[lo], c[hi] - c[lo]
    return np.where(den > 0, num / np.maximum(den, 1e-12), np.nan)


def _step_period(y: np.ndarray, fps: float, noise: float) -> float | None:
    """The step period (frames) if the series has a clear rhythm at step rate, else None."""
    lo = max(3, int(np.floor(MIN_STEP_S * fps)))
    hi = min(len(y) // 2, int(np.ceil(MAX_STEP_S * fps)))
    if hi <= lo:
        return None
    z = y - _nan_smooth(y, hi)  # remove slow drifts (perspective, calibration trend)
    good = np.isfinite(z)
    z = np.where(good, z - np.nanmean(z), 0.0)
    var = np.sum(z * z) / max(1, good.sum())
    if not var > 0:
        return None
    lags = np.arange(lo, hi + 1)
    r = np.full(len(lags), -1.0)
    for k, lag in enumerate(lags):
        both = good[lag:] & good[:-lag]
        if both.sum() >= max(8, lag):
            r[k] = float(np.sum(z[lag:] * z[:-lag] * both) / both.sum() / var)
    best_r = float(r.max())
    # the first strong local maximum: multiples of the step period correlate as well
    is_peak = (r >= np.r_[-np.inf, r[:-1]]) & (r >= np.r_[r[1:], -np.inf]) & (r >= 0.8 * best_r)
    k = int(np.flatnonzero(is_peak)[0]) if is_peak.any() else int(np.argmax(r))
    best = float(lags[k])
    if 0 < k < len(r) - 1:  # sub-frame period from a parabola through the three correlations
        den = r[k - 1] - 2 * r[k] + r[k + 1]
        if den < 0:
            best += 0.5 * (r[k - 1] - r[k + 1]) / den
    amplitude = np.sqrt(2 * var) * 2  # peak-to-trough of a sinusoid of this variance
    if best_r < 0.3 or amplitude < 3 * noise:
        return None
    return best


def _segmented_gait_fit(y: np.ndarray, period: float, search: float):
    """The gait fit on each stretch of the series between long gaps (an occlusion: the step
    phase does not carry across it), combined by inverse variance; the combined error is widened
    when the stretches disagree more than their errors say."""
    idx = np.flatnonzero(np.isfinite(y))
    breaks = np.flatnonzero(np.diff(idx) > max(10, 2 * period))
    parts = np.split(idx, breaks + 1)
    fits = [f for f in (_gait_fit(y[p[0]:p[-1] + 1], period, search=search) for p in parts) if f is not None]
    if not fits:
        return None
    if len(fits) == 1:
        return fits[0]
    v = np.array([f[0] for f in fits])
    se = np.array([max(f[1], 1e-5) for f in fits])
    w = 1 / se ** 2
    value = float(np.sum(w * v) / w.sum())
    chi2_red = float(np.sum(w * (v - value) ** 2) / (len(v) - 1))
    combined = float(np.sqrt(1 / w.sum() * max(1.0, chi2_red)))
    dip = float(np.median([f[4] for f in fits]))
    return value, combined, sum(f[2] for f in fits), sum(f[3] for f in fits), dip


def _gait_fit(y: np.ndarray, period: float, harmonics: int = 3, reject: float = 4.0, search: float = 0.15):
    """Harmonic regression of the series: a slow quadratic trend plus a step-periodic curve of
    ``harmonics`` harmonics (period refined by least squares). The standing height is the
    periodic curve's maximum above the trend's mean; its error is propagated from the fit's
    covariance, widened for correlated residuals (an irregular gait). Returns
    (value, se, dof, n_steps, dip) or None."""
    t = np.flatnonzero(np.isfinite(y)).astype(float)
    v = y[np.isfinite(y)]
    n_par = 3 + 2 * harmonics
    if len(v) < n_par + 5:
        return None
    span = max(1.0, (t[-1] - t[0]) / 2)
    x = (t - (t[-1] + t[0]) / 2) / span
    trend = np.c_[np.ones_like(x), x, x * x]

    def design(per):
        w = 2 * np.pi / per
        cols = [trend]
        for k in range(1, harmonics + 1):
            cols.append(np.c_[np.cos(k * w * t), np.sin(k * w * t)])
        return np.hstack(cols)

    best = None
    for per in period * np.linspace(1 - search, 1 + search, int(400 * search) + 1):
        D = design(per)
        beta, *_ = np.linalg.lstsq(D, v, rcond=None)
        rss = float(np.sum((v - D @ beta) ** 2))
        if best is None or rss < best[0]:
            best = (rss, per, D, beta)
    rss, per, D, beta = best
    resid = v - D @ beta
    scale = 1.4826 * np.median(np.abs(resid - np.median(resid)))
    bad = np.abs(resid) > reject * max(scale, 1e-4)
    if bad.any() and len(v) - bad.sum() >= n_par + 5:  # failed frames: drop them and refit once
        y = y.copy()
        y[t[bad].astype(int)] = np.nan
        return _gait_fit(y, per, harmonics, reject=np.inf, search=0.02)
    dof = len(v) - n_par
    s2 = rss / dof
    cov = s2 * np.linalg.pinv(D.T @ D)
    phase = np.linspace(0, 2 * np.pi, 720, endpoint=False)
    basis = np.hstack([np.c_[np.cos(k * phase), np.sin(k * phase)] for k in range(1, harmonics + 1)])
    curve = basis @ beta[3:]
    top = int(np.argmax(curve))
    g = np.r_[1.0, x.mean(), (x * x).mean(), basis[top]]
    value = float(g @ beta)
    resid = v - D @ beta
    consecutive = np.diff(t) == 1
    rho = float(np.sum(resid[1:][consecutive] * resid[:-1][consecutive]) / max(1e-18, np.sum(resid * resid)))
    rho = min(max(rho, 0.0), 0.9)
    se = float(np.sqrt(max(g @ cov @ g, 0.0) * (1 + rho) / (1 - rho)))
    n_steps = int((t[-1] - t[0]) // per)
    return value, se, dof, n_steps, float(curve.max() - curve.min())


def stride_free_heights(frames, heights, ground_m, dh_per_m, period: float, search: float = 0.1,
                        min_snr: float = 3.0, along=None) -> np.ndarray:
    """Per-frame heights with the stride's pull on the sole taken out (walkers).

    The lowest point of a walker is the nearest shoe, which runs ahead of the point under the head
    and back once per step (at double support the front heel is half a step ahead), so the ground
    point's distance from the camera (``ground_m``) swings at step rate about its smooth course and
    drags each height along (``dh_per_m``: the height's change per metre of moving the ground point
    away). The swing's first step harmonic is fitted on each stretch (between long gaps) with a
    slow polynomial trend, period ``period`` (frames, refined +-``search``); every frame's ground
    point is moved to the swing's far end (where the foot is under the body: mid-stance) and its
    height corrected by ``dh_per_m`` times that move. A swing below ``min_snr`` times its standard
    error (a walker crossing the view, noise; 2.5 let 20 % of simulated noise-only walkers through,
    3.5 missed a rendered walker's real swing) is left alone. ``along`` (per frame, 0-1): the share
    of the correction to make, the |cosine| between the walking direction and the line of sight:
    the lead is along the walk, and a walker crossing the view swings instead by lifting the near
    foot, whose far end is no mid-stance (uncorrected: 640x480 crossers of bench/speed.py went MAE
    0.26 -> 0.42 cm, one 0.0 -> -1.7). Rendered walkers (32 on 24 scenes):
    MAE 0.51 -> 0.33 cm before the ``along`` scaling, a diagonal walker at 18 deg tilt +2.9 ->
    +0.5 cm; three harmonics of the
    swing, or an upper envelope, did worse (MAE 0.43 / 0.40)."""
    frames = np.asarray(frames, dtype=float)
    heights = np.asarray(heights, dtype=float)
    ground_m = np.asarray(ground_m, dtype=float)
    dh_per_m = np.asarray(dh_per_m, dtype=float)
    out = heights.copy()
    if not period or len(frames) < 12:
        return out
    share = np.ones(len(frames)) if along is None else np.clip(np.nan_to_num(np.asarray(along, float)), 0.0, 1.0)
    order = np.argsort(frames, kind="stable")
    ok = np.isfinite(ground_m[order]) & np.isfinite(dh_per_m[order])
    idx = order[ok]
    if len(idx) < 12:
        return out
    t_all = frames[idx]
    breaks = np.flatnonzero(np.diff(t_all) > max(10, 2 * period))
    for part in np.split(idx, breaks + 1):
        t = frames[part]
        r = ground_m[part]
        if len(part) < 12:
            continue
        span = max(1.0, (t[-1] - t[0]) / 2)
        x = (t - (t[-1] + t[0]) / 2) / span
        trend = np.polynomial.legendre.legvander(x, min(3, max(1, int((t[-1] - t[0]) / (2 * period)))))
        best = None
        for per in period * np.linspace(1 - search, 1 + search, 41):
            w = 2 * np.pi / per
            D = np.hstack([trend, np.c_[np.cos(w * t), np.sin(w * t)]])
            beta, *_ = np.linalg.lstsq(D, r, rcond=None)
            rss = float(np.sum((r - D @ beta) ** 2))
            if best is None or rss < best[0]:
                best = (rss, D, beta)
        rss, D, beta = best
        dof = len(r) - D.shape[1]
        if dof < 5:
            continue
        a, b = beta[-2:]
        amplitude = float(np.hypot(a, b))
        cov = rss / dof * np.linalg.pinv(D.T @ D)
        se = float(np.sqrt(max((a * a * cov[-2, -2] + b * b * cov[-1, -1] + 2 * a * b * cov[-2, -1])
                               / max(amplitude ** 2, 1e-18), 0.0)))
        if amplitude < min_snr * se:
            continue
        swing = D[:, -2:] @ beta[-2:]
        out[part] = heights[part] + dh_per_m[part] * (amplitude - swing) * share[part]
    return out


def _trimmed_mean(y: np.ndarray):
    v = y[np.isfinite(y)]
    med = np.median(v)
    mad = 1.4826 * np.median(np.abs(v - med))
    keep = np.abs(v - med) <= max(3 * mad, 1e-4)
    v = v[keep] if keep.sum() >= 3 else v
    mean = float(v.mean())
    sd = float(np.std(v, ddof=1)) if len(v) > 1 else 0.0
    z = y - mean
    both = np.isfinite(z[1:]) & np.isfinite(z[:-1])
    rho = float(np.sum((z[1:] * z[:-1])[both]) / max(1e-18, np.nansum(z * z))) if both.any() else 0.0
    rho = min(max(rho, 0.0), 0.95)
    n_eff = max(1.0, len(v) * (1 - rho) / (1 + rho))
    return mean, sd / np.sqrt(n_eff), max(1, int(n_eff) - 1)
