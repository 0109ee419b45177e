"""Periods of oscillating scalars (a star's gravitational energy, a mode amplitude).

``damped_sinusoid_fit(t, y)`` fits

    y(t) = c0 + c1 t + exp(-g t) (a cos(w t) + b sin(w t))

by a grid search over (w, g) with the linear coefficients solved by least squares
at each grid point (variable projection), then a local refinement.  The grid in
w spans periods from 2 samples to the whole record, so the fit finds the
dominant mode without a first guess; a linear trend absorbs the slow drift
that viscous damping or an energy drift adds.  Compared to peak spacing, the
fit uses every sample and gives a period error estimate from the residual;
compared to an FFT, its resolution is not limited to 1 / record length (a few
periods of record give the period to well under 1%).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SinusoidFit", "damped_sinusoid_fit"]


@dataclass(frozen=True)
class SinusoidFit:
    period: float
    omega: float
    damping: float          # g of exp(-g t)
    amplitude: float        # sqrt(a^2 + b^2) at t = 0
    offset: float           # c0
    trend: float            # c1
    rms_residual: float
    period_error: float     # 1-sigma estimate from the curvature of the residual


def _design(t, w, g):
    e = np.exp(-g * t)
    return np.stack([np.ones_like(t), t, e * np.cos(w * t), e * np.sin(w * t)], axis=1)


def _residual(t, y, w, g):
    A = _design(t, w, g)
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    r = y - A @ coef
    return float(r @ r), coef


def damped_sinusoid_fit(t, y, *, periods=None, n_omega: int = 400, n_damping: int = 12) -> SinusoidFit:
    """Fit the dominant damped oscillation of ``y(t)``; ``periods = (lo, hi)`` limits the search."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.shape != y.shape or t.ndim != 1 or t.size < 8:
        raise ValueError("damped_sinusoid_fit needs two 1-D arrays of the same length >= 8")
    t = t - t[0]
    span = t[-1]
    dt = np.median(np.diff(t))
    lo, hi = periods if periods is not None else (2.5 * dt, span)
    ws = 2 * np.pi / np.geomspace(hi, lo, n_omega)
    gs = np.concatenate([[0.0], np.geomspace(0.01 / span, 5.0 / span, n_damping - 1)])
    best = (np.inf, None, None)
    for w in ws:
        for g in gs:
            s, _ = _residual(t, y, w, g)
            if s < best[0]:
                best = (s, w, g)
    _, w, g = best
    # refine: shrinking pattern search in (log w, g)
    dw, dg = 0.02 * w, max(0.2 * g, 0.05 / span)
    for _ in range(60):
        improved = False
        for cw, cg in ((w + dw, g), (w - dw, g), (w, g + dg), (w, max(g - dg, 0.0))):
            s, _ = _residual(t, y, cw, cg)
            if s < best[0]:
                best = (s, cw, cg)
                w, g = cw, cg
                improved = True
        if not improved:
            dw *= 0.5
            dg *= 0.5
            if dw < 1e-9 * w:
                break
    s0, coef = _residual(t, y, w, g)
    n = t.size
    sigma2 = s0 / max(n - 6, 1)
    # curvature of the residual in w gives the variance of w (Gauss-Newton)
    h = 1e-4 * w
    sp, _ = _residual(t, y, w + h, g)
    sm, _ = _residual(t, y, w - h, g)
    curv = (sp - 2 * s0 + sm) / h ** 2
    var_w = 2 * sigma2 / curv if curv > 0 else np.inf
    period = 2 * np.pi / w
    return SinusoidFit(period=period, omega=w, damping=g, amplitude=float(np.hypot(coef[2], coef[3])),
                       offset=float(coef[0]), trend=float(coef[1]), rms_residual=float(np.sqrt(s0 / n)),
                       period_error=float(period * np.sqrt(var_w) / w))
