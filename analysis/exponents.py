"""Critical exponents from power laws: β from f_rig above φ_c, γ from χ below it (weighted least squares in
log-log over a window of φ − φ_c, bootstrap errors that include φ_c's). Split from :mod:`analysis.critical`,
which re-exports it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ._checks import DEFAULT_N_BOOT, DEFAULT_SEED, _as_1d, _check_errors, _check_n_boot, _check_same_length, _rng

__all__ = ["PowerLawFit", "fit_beta", "fit_gamma"]


# --------------------------------------------------------------------------------------
# power laws


class PowerLawFit(NamedTuple):
    """y = prefactor · |φ − φ_c|^(±exponent) fitted on log-log axes.

    ``exponent_err``: from the linear fit (absolute when errors were given, else scaled by
    the residual variance); ``exponent_err_total``: bootstrap that also resamples φ_c ~
    N(φ_c, φ_c_err) and re-applies the window. ``window`` is the |φ − φ_c| range used.
    """

    exponent: float
    exponent_err: float
    exponent_err_total: float
    prefactor: float
    prefactor_err: float
    phi_c: float | np.ndarray
    side: str
    window: tuple[float, float]
    n_points: int
    chi2_red: float


def _wls_line(x, y, w):
    """Weighted straight line y = a + s x; returns (a, s, cov(a, s) unscaled, chi2)."""
    W = w.sum()
    xm = (w * x).sum() / W
    ym = (w * y).sum() / W
    sxx = (w * (x - xm) ** 2).sum()
    s = (w * (x - xm) * (y - ym)).sum() / sxx
    a = ym - s * xm
    cov = np.array([[1.0 / W + xm**2 / sxx, -xm / sxx], [-xm / sxx, 1.0 / sxx]])
    chi2 = float((w * (y - a - s * x) ** 2).sum())
    return a, s, cov, chi2


def _fit_power_law(
    t, y, *, y_err=None, window: tuple[float, float] | None = None, sign: float = 1.0
) -> tuple[float, float, float, float, float, int, tuple[float, float]]:
    """log y = log C + sign·p·log t on t in ``window``; returns (p, p_err, C, C_err, chi2_red,
    n, window_used)."""
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    sel = t > 0
    if window is not None:
        lo, hi = (float(v) for v in window)
        if not 0 <= lo < hi:
            raise ValueError(f"window must satisfy 0 <= lo < hi on |phi - phi_c|, got {window!r}")
        sel &= (t >= lo) & (t <= hi)
    n = int(sel.sum())
    if n < 3:
        raise ValueError(
            f"window must contain at least 3 points with phi on the chosen side, got {n}"
        )
    if np.any(y[sel] <= 0):
        raise ValueError("values must be > 0 inside the window (log-log fit)")
    x = np.log(t[sel])
    ly = np.log(y[sel])
    w = np.ones(n) if y_err is None else (y[sel] / np.asarray(y_err)[sel]) ** 2
    a, s, cov, chi2 = _wls_line(x, ly, w)
    chi2_red = chi2 / (n - 2)
    if y_err is None:
        cov = cov * chi2_red
    p, p_err = sign * s, float(np.sqrt(cov[1, 1]))
    C = math.exp(a)
    return (
        p,
        p_err,
        C,
        C * float(np.sqrt(cov[0, 0])),
        chi2_red,
        n,
        (float(t[sel].min()), float(t[sel].max())),
    )


def _power_law_side(
    phi, y, phi_c, y_err, phi_c_err, side, window, sign, n_boot, seed
) -> PowerLawFit:
    phi = _as_1d("phi", phi, min_len=3)
    y = _as_1d("values", y)
    _check_same_length(phi=phi, values=y)
    e = _check_errors("errors", y_err, phi.shape[0])
    pc = np.broadcast_to(np.asarray(phi_c, dtype=np.float64), phi.shape)
    if not np.all(np.isfinite(pc)):
        raise ValueError("phi_c must be finite")
    if np.any(pc < phi.min()) or np.any(pc > phi.max()):
        raise ValueError(f"phi_c must lie within the data range [{phi.min():.5f}, {phi.max():.5f}]")
    if side not in ("above", "below"):
        raise ValueError(f"side must be 'above' or 'below', got {side!r}")
    pce = np.broadcast_to(np.asarray(phi_c_err, dtype=np.float64), phi.shape)
    if np.any(pce < 0) or not np.all(np.isfinite(pce)):
        raise ValueError("phi_c_err must be finite and >= 0")

    def tvals(pcv):
        return phi - pcv if side == "above" else pcv - phi

    p, p_err, C, C_err, chi2r, n, win = _fit_power_law(
        tvals(pc), y, y_err=e, window=window, sign=sign
    )
    # bootstrap: perturb each distinct phi_c once, data parametrically (or residuals)
    rng = _rng(seed)
    n_boot = _check_n_boot(n_boot)
    uniq, inv = np.unique(pc, return_inverse=True)
    uerr = np.array([pce[inv == k].max() for k in range(uniq.size)])
    reps = []
    t0 = tvals(pc)
    sel = (t0 > 0) if window is None else (t0 >= win[0]) & (t0 <= win[1])
    t_safe = np.where(sel, t0, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        lres = np.where(
            sel, np.log(np.where(sel, y, 1.0)) - math.log(C) - sign * p * np.log(t_safe), 0.0
        )
    pool = lres[sel] * math.sqrt(n / max(n - 2, 1))
    for _ in range(n_boot):
        pcb = (uniq + uerr * rng.standard_normal(uniq.size))[inv]
        if e is not None:
            yb = y + e * rng.standard_normal(y.size)
        else:
            yb = y * np.exp(pool[rng.integers(0, pool.size, size=y.size)])
        try:
            yb = np.where(yb > 0, yb, np.nan)
            tb = tvals(pcb)
            ok = np.isfinite(yb)
            reps.append(
                _fit_power_law(
                    tb[ok], yb[ok], y_err=None if e is None else e[ok], window=window, sign=sign
                )[0]
            )
        except ValueError:
            continue
    reps = np.array(reps, dtype=np.float64)
    err_total = float(reps.std(ddof=1)) if reps.size > 1 else float("nan")
    pc_out = float(pc[0]) if uniq.size == 1 else np.asarray(phi_c, dtype=np.float64)
    return PowerLawFit(float(p), p_err, err_total, C, C_err, pc_out, side, win, n, float(chi2r))


def fit_beta(
    phi,
    f,
    phi_c,
    *,
    f_err=None,
    phi_c_err=0.0,
    window: tuple[float, float] | None = None,
    n_boot: int = DEFAULT_N_BOOT,
    seed=DEFAULT_SEED,
) -> PowerLawFit:
    """β from f_rig = C (φ − φ_c)^β for φ > φ_c (log-log least squares).

    ``window`` = (t_min, t_max) on φ − φ_c (default: all points above φ_c). ``phi_c`` may be
    an array (one value per point) to pool several data sets, each with its own φ_c (as
    the paper did, ambiguity A14). In a finite system f_rig > 0 below φ_c too, so the
    result depends on the window: always report it.
    """
    return _power_law_side(phi, f, phi_c, f_err, phi_c_err, "above", window, 1.0, n_boot, seed)


def fit_gamma(
    phi,
    chi,
    phi_c,
    *,
    chi_err=None,
    phi_c_err=0.0,
    side: str = "below",
    window: tuple[float, float] | None = None,
    n_boot: int = DEFAULT_N_BOOT,
    seed=DEFAULT_SEED,
) -> PowerLawFit:
    """γ from χ = C |φ − φ_c|^(−γ) on one ``side`` ("below" or "above") of φ_c."""
    return _power_law_side(phi, chi, phi_c, chi_err, phi_c_err, side, window, -1.0, n_boot, seed)
