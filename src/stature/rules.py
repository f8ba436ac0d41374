"""The paper's function rules: the calibration factor Cf (metres per pixel) as a function of the
ground-contact distance d (pixels from the frame's bottom). Pure functions, no I/O.

Rules (``params`` of each fit):

- ``linear``, ``quadratic``, ``cubic``: ``Cf = sum coef[k] * x**k`` with ``x = (d - center) / scale``
  (``params = {"coef", "center", "scale"}``; the scaling keeps the cubic well conditioned).
- ``exponential``: ``Cf = a * exp(b * x)``, same ``x`` (``params = {"a", "b", "center", "scale"}``).
- ``linear-height``: the paper's "linear relation between distance and marker height":
  ``h_px = a + b * d`` fitted by least squares to the marker's pixel height, ``Cf = size_m / h_px``
  (``params = {"a", "b", "size_m"}``).

Every fit reports ``rms`` (Cf residual, m/px) and ``loo_rms`` (leave-one-out prediction residual,
m/px), and the rule with the smallest ``loo_rms`` is chosen by :func:`choose_rule`.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

POLYNOMIAL_DEGREE = {"linear": 1, "quadratic": 2, "cubic": 3}
RULE_NAMES = ("linear", "quadratic", "cubic", "exponential", "linear-height")
N_PARAMS = {"linear": 2, "quadratic": 3, "cubic": 4, "exponential": 2, "linear-height": 2}


def _scaling(d: np.ndarray) -> tuple[float, float]:
    center = float((d.max() + d.min()) / 2)
    scale = float((d.max() - d.min()) / 2) or 1.0
    return center, scale


def _hat_diagonal(A: np.ndarray) -> np.ndarray:
    """Leverages of the rows of a least-squares design matrix."""
    Q, _ = np.linalg.qr(A)
    return np.einsum("ij,ij->i", Q, Q)


def _loo_from_linear(A: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(coefficients, leave-one-out residuals) of the linear least-squares fit y ~ A c."""
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    resid = y - A @ coef
    lev = np.clip(_hat_diagonal(A), 0.0, 1.0 - 1e-9)
    return coef, resid / (1.0 - lev)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else float("nan")


def _fit_polynomial(name: str, d: np.ndarray, cf: np.ndarray) -> dict:
    center, scale = _scaling(d)
    x = (d - center) / scale
    A = np.vander(x, POLYNOMIAL_DEGREE[name] + 1, increasing=True)
    coef, loo = _loo_from_linear(A, cf)
    params = {"coef": coef.tolist(), "center": center, "scale": scale}
    return {"params": params, "loo": loo}


def _fit_linear_height(d: np.ndarray, cf: np.ndarray, size_m: float) -> dict:
    h = size_m / cf
    A = np.c_[np.ones_like(d), d]
    coef, loo_h = _loo_from_linear(A, h)
    h_loo_pred = h - loo_h
    with np.errstate(divide="ignore", invalid="ignore"):
        loo = cf - size_m / h_loo_pred
    return {"params": {"a": float(coef[0]), "b": float(coef[1]), "size_m": float(size_m)}, "loo": loo}


def _exp_solve(x: np.ndarray, cf: np.ndarray) -> np.ndarray:
    """(a, b) of cf = a exp(b x): log-linear start, then least squares on cf itself."""
    positive = cf > 0
    if positive.sum() >= 2:
        b0, loga = np.polyfit(x[positive], np.log(cf[positive]), 1)
        start = np.array([np.exp(loga), b0])
    else:
        start = np.array([float(np.mean(cf)) or 1e-3, 0.0])
    sol = least_squares(lambda p: p[0] * np.exp(p[1] * x) - cf, start, method="lm", xtol=1e-14, ftol=1e-14)
    return sol.x


def _fit_exponential(d: np.ndarray, cf: np.ndarray) -> dict:
    center, scale = _scaling(d)
    x = (d - center) / scale
    a, b = _exp_solve(x, cf)
    loo = np.empty_like(cf)
    keep = np.ones(len(d), dtype=bool)
    for i in range(len(d)):
        keep[i] = False
        ai, bi = _exp_solve(x[keep], cf[keep])
        loo[i] = cf[i] - ai * np.exp(bi * x[i])
        keep[i] = True
    return {"params": {"a": float(a), "b": float(b), "center": center, "scale": scale}, "loo": loo}


def fit_rule(name: str, d, cf, size_m: float | None = None) -> dict:
    """Least-squares fit of rule ``name`` to Cf values ``cf`` at ground distances ``d`` (pixels).

    ``linear-height`` needs the marker size (``size_m``): it fits the marker's pixel height
    ``size_m / cf``. Returns ``{"name", "params", "rms", "loo_rms", "n"}``."""
    d = np.asarray(d, dtype=float).ravel()
    cf = np.asarray(cf, dtype=float).ravel()
    if name not in RULE_NAMES:
        raise ValueError(f"unknown function rule {name!r} (known: {', '.join(RULE_NAMES)})")
    if d.shape != cf.shape:
        raise ValueError("d and cf must have the same length")
    if not (np.all(np.isfinite(d)) and np.all(np.isfinite(cf))):
        raise ValueError("d and cf must be finite")
    if len(d) < N_PARAMS[name] + 2:
        raise ValueError(f"rule {name!r} needs at least {N_PARAMS[name] + 2} points, got {len(d)}")
    if name in POLYNOMIAL_DEGREE:
        fit = _fit_polynomial(name, d, cf)
    elif name == "exponential":
        fit = _fit_exponential(d, cf)
    else:
        if size_m is None or not size_m > 0:
            raise ValueError("rule 'linear-height' needs the marker size (size_m > 0)")
        fit = _fit_linear_height(d, cf, size_m)
    out = {"name": name, "params": fit["params"], "n": int(len(d))}
    out["rms"] = _rms(cf - evaluate_rule(out, d))
    loo = fit["loo"]
    out["loo_rms"] = _rms(loo) if np.all(np.isfinite(loo)) else float("inf")
    return out


def evaluate_rule(fit: dict, d) -> np.ndarray:
    """Cf (m/px) of a fitted rule at ground distance(s) ``d`` (pixels); keeps the shape of ``d``."""
    d = np.asarray(d, dtype=float)
    name, p = fit["name"], fit["params"]
    if name in POLYNOMIAL_DEGREE:
        x = (d - p["center"]) / p["scale"]
        return np.polynomial.polynomial.polyval(x, np.asarray(p["coef"], dtype=float))
    if name == "exponential":
        x = (d - p["center"]) / p["scale"]
        return p["a"] * np.exp(p["b"] * x)
    if name == "linear-height":
        with np.errstate(divide="ignore", invalid="ignore"):
            return p["size_m"] / (p["a"] + p["b"] * d)
    raise ValueError(f"unknown function rule {name!r} (known: {', '.join(RULE_NAMES)})")


def fit_all_rules(d, cf, size_m: float | None = None) -> dict[str, dict]:
    """Every rule that has enough points (``linear-height`` only when ``size_m`` is given)."""
    n = len(np.ravel(d))
    fits = {}
    for name in RULE_NAMES:
        if name == "linear-height" and size_m is None:
            continue
        if n >= N_PARAMS[name] + 2:
            fits[name] = fit_rule(name, d, cf, size_m=size_m)
    return fits


def choose_rule(fits: dict[str, dict]) -> str:
    """The rule with the smallest leave-one-out RMS (ties: the simpler rule, by RULE_NAMES order)."""
    if not fits:
        raise ValueError("no fitted rules to choose from")
    order = {name: i for i, name in enumerate(RULE_NAMES)}
    return min(fits, key=lambda n: (fits[n]["loo_rms"], N_PARAMS[n], order[n]))
