"""Exponents of rigid clusters that do not go through χ: the cluster-size exponent τ and the fractal dimension D.

At a percolation-like transition the number of clusters of s particles falls as n_s ∝ s^(−τ) (2D
percolation: τ = 187/91 ≈ 2.055) and the largest cluster at the threshold grows with the linear size as
M ∝ L^D (D = 91/48 ≈ 1.896); rigidity percolation on generic 2D networks has τ ≈ 2.0 and D ≈ 1.86
(Jacobs & Thorpe), too close to tell apart with these data: what these estimators can decide is whether
the rigid clusters are critical at all (a power law with τ ≈ 2 and D < 2) or not (D = 2, a compact
cluster, or no power law).

- :func:`fit_tau`: maximum likelihood of a discrete power law truncated to [s_min, s_max] (the exponent that
  makes the model's ⟨ln s⟩ equal the data's), with its Fisher error (independent clusters) and a block
  jackknife error over blocks of consecutive snapshots (the committed ``clusters/<member>.csv``: clusters of
  one snapshot and of neighbouring snapshots are correlated, so the jackknife is the error to quote).
- :func:`fractal_dimension`: weighted least squares of ln M against ln L, with the local slopes between
  neighbouring sizes.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.optimize import brentq

__all__ = ["TauFit", "DimensionFit", "fit_tau", "fit_power_law", "fractal_dimension", "TAU_PERCOLATION",
           "D_PERCOLATION"]

TAU_PERCOLATION = 187 / 91
D_PERCOLATION = 91 / 48


class TauFit(NamedTuple):
    """τ with ``err`` (block jackknife where blocks were given, else Fisher) and ``fisher_err``;
    ``n_clusters`` in [s_min, s_max]; ``blocks`` used by the jackknife (0: none)."""

    tau: float
    err: float
    fisher_err: float
    s_min: int
    s_max: int
    n_clusters: int
    blocks: int


def _mle(counts: np.ndarray, s_min: int, s_max: int) -> tuple[float, float, int]:
    s = np.arange(s_min, s_max + 1, dtype=float)
    n = counts[s_min:s_max + 1].astype(float)
    total = float(n.sum())
    if total < 2 or np.count_nonzero(n) < 2:
        return float("nan"), float("nan"), int(total)
    ls = np.log(s)
    target = float(np.sum(n * ls) / total)

    def mean_log(tau):
        w = np.exp(-tau * ls - np.max(-tau * ls))
        return float(np.sum(w * ls) / np.sum(w))

    lo, hi = -5.0, 10.0  # ⟨ln s⟩ falls monotonically with τ; the data's mean lies inside (ln s_min, ln s_max)
    if not mean_log(hi) < target < mean_log(lo):
        return float("nan"), float("nan"), int(total)
    tau = brentq(lambda t: mean_log(t) - target, lo, hi, xtol=1e-12)
    w = np.exp(-tau * ls - np.max(-tau * ls))
    w /= w.sum()
    var = float(np.sum(w * ls**2) - np.sum(w * ls) ** 2)
    return float(tau), 1.0 / math.sqrt(total * var), int(total)


def fit_tau(counts, s_min: int, s_max: int | None = None) -> TauFit:
    """τ of n_s ∝ s^(−τ) on s_min ≤ s ≤ s_max. ``counts``: (S,) the number of clusters of each size (index =
    size), or (B, S) per block of consecutive snapshots (then a block jackknife gives ``err``)."""
    c = np.asarray(counts)
    if c.ndim not in (1, 2) or c.shape[-1] < 3:
        raise ValueError(f"counts must be (S,) or (B, S) with S >= 3, got shape {c.shape}")
    if np.any(c < 0):
        raise ValueError("counts must be non-negative")
    s_max = c.shape[-1] - 1 if s_max is None else int(s_max)
    s_min = int(s_min)
    if not 1 <= s_min < s_max <= c.shape[-1] - 1:
        raise ValueError(f"need 1 <= s_min < s_max <= {c.shape[-1] - 1}, got s_min={s_min}, s_max={s_max}")
    total = c if c.ndim == 1 else c.sum(axis=0)
    tau, fisher, n = _mle(total, s_min, s_max)
    if c.ndim == 1 or c.shape[0] < 3 or not math.isfinite(tau):
        return TauFit(tau, fisher, fisher, s_min, s_max, n, 0)
    b = c.shape[0]
    loo = np.array([_mle(total - c[k], s_min, s_max)[0] for k in range(b)])
    loo = loo[np.isfinite(loo)]
    jack = math.sqrt((loo.size - 1) / loo.size * np.sum((loo - loo.mean()) ** 2)) if loo.size >= 3 else float("nan")
    return TauFit(tau, max(jack, fisher) if math.isfinite(jack) else fisher, fisher, s_min, s_max, n, b)


class DimensionFit(NamedTuple):
    """D with ``err`` (from the errors of M; scaled by √(χ²/dof) when that exceeds 1), the fit's ``chi2``
    and ``dof``, and the ``local`` slopes between neighbouring sizes as (L_lo, L_hi, slope, err)."""

    D: float
    err: float
    chi2: float
    dof: int
    local: list


def fit_power_law(L, M, M_err) -> DimensionFit:
    """The exponent of M ∝ L^D by weighted least squares in logs (σ_ln M = M_err / M): the fractal
    dimension for M the largest cluster at φ_c, γ/ν for M the χ maximum."""
    L, M, E = (np.asarray(v, dtype=float) for v in (L, M, M_err))
    if not (L.shape == M.shape == E.shape and L.ndim == 1 and L.size >= 2):
        raise ValueError("L, M and M_err must be 1-D arrays of one length >= 2")
    if np.any(L <= 0) or np.any(M <= 0) or np.any(E <= 0) or not np.all(np.isfinite(L * M * E)):
        raise ValueError("L, M and M_err must be positive and finite")
    order = np.argsort(L)
    L, M, E = L[order], M[order], E[order]
    x, y, s = np.log(L), np.log(M), E / M
    w = 1 / s**2
    xm = np.sum(w * x) / np.sum(w)
    sxx = float(np.sum(w * (x - xm) ** 2))
    D = float(np.sum(w * (x - xm) * y) / sxx)
    c = float(np.sum(w * y) / np.sum(w) - D * xm)
    chi2 = float(np.sum(w * (y - c - D * x) ** 2))
    dof = L.size - 2
    err = 1 / math.sqrt(sxx) * (math.sqrt(chi2 / dof) if dof > 0 and chi2 > dof else 1.0)
    local = [(float(L[k]), float(L[k + 1]), float((y[k + 1] - y[k]) / (x[k + 1] - x[k])),
              float(math.hypot(s[k], s[k + 1]) / (x[k + 1] - x[k]))) for k in range(L.size - 1)]
    return DimensionFit(D, float(err), chi2, dof, local)


fractal_dimension = fit_power_law
