"""Errors of means of correlated series: blocking, the integrated autocorrelation time, the block bootstrap.

The snapshots of a sheared suspension are correlated in strain; each estimator here accounts for it:

* :func:`block_average` — Flyvbjerg-Petersen blocking with the automatic plateau test of Jonsson (2018);
* :func:`autocorrelation_time` — Sokal's windowed integrated autocorrelation time τ_int (the default error
  of means in this package: σ² = 2 τ_int Var / n);
* :func:`bootstrap` — a moving-block bootstrap of any statistic (block length from τ_int by default).

Their coverage on synthetic series of known truth is checked in ``tests/test_critical.py`` and RESULTS.md
("Statistics toolkit calibration").
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from scipy import stats

from ._checks import DEFAULT_N_BOOT, DEFAULT_SEED, _as_1d, _check_int, _check_positive, _rng

__all__ = ["pool_runs", "thirds_check", "ThirdsCheck", "extension_verdict", "ExtensionVerdict", "equilibration_start", "AutocorrelationTime", "BlockingResult", "BootstrapResult", "autocorrelation_time",
           "block_average", "bootstrap", "block_length_arg", "resample_indices"]

class BlockingResult(NamedTuple):
    """Mean of a correlated series with its blocking error.

    ``tau_int`` is the integrated autocorrelation time in samples,
    τ_int = (err / err_naive)² / 2 (1/2 for uncorrelated data).
    """

    mean: float
    err: float
    err_naive: float
    tau_int: float
    block_size: int
    n_blocks: int
    level_errors: np.ndarray  # standard error at blocking level k (block size 2**k)
    converged: bool  # automatic criterion found an uncorrelated level


def _blocking_levels(x: np.ndarray):
    """Flyvbjerg-Petersen levels: (n_k, s_k, gamma_k) with 1/n-normalised variance s_k and
    lag-1 autocovariance gamma_k of the series blocked in pairs k times."""
    ns, ss, gs = [], [], []
    y = x.copy()
    while y.shape[0] >= 2:
        n = y.shape[0]
        d = y - y.mean()
        ns.append(n)
        ss.append(float(np.mean(d * d)))
        gs.append(float(np.sum(d[:-1] * d[1:]) / n))
        m = n - (n % 2)
        y = 0.5 * (y[0:m:2] + y[1:m:2])
    return np.array(ns), np.array(ss), np.array(gs)


def block_average(x, *, block_size: int | None = None, alpha: float = 0.01) -> BlockingResult:
    """Mean of a (time-ordered) series and its standard error by blocking.

    With ``block_size=None`` the level is chosen automatically: the series is blocked in
    pairs repeatedly and the first level at which the remaining levels are compatible with
    uncorrelated data (the chi-square test of Jonsson, PRE 98, 043304 (2018), at
    significance ``alpha``) is used. With an integer ``block_size`` the standard error of
    the means of non-overlapping blocks of that length is returned (remainder dropped).
    The mean always uses all samples. For exponentially decaying correlations the selected
    level underestimates the error by ~5-10 % (finite block size); :func:`autocorrelation_time`
    is less biased and is the default error of :func:`order_parameter`.
    """
    x = _as_1d("x", x, min_len=2)
    n = x.shape[0]
    mean = float(x.mean())
    err_naive = float(x.std(ddof=1) / math.sqrt(n))
    ns, ss, gs = _blocking_levels(x)
    level_err = np.sqrt(ss / np.maximum(ns - 1, 1))
    if err_naive == 0.0:
        return BlockingResult(mean, 0.0, 0.0, 0.5, 1, n, level_err, True)
    if block_size is not None:
        b = _check_int("block_size", block_size, 1)
        nb = n // b
        if nb < 2:
            raise ValueError(f"block_size must be <= len(x)/2 = {n // 2}, got {b}")
        means = x[: nb * b].reshape(nb, b).mean(axis=1)
        err = float(means.std(ddof=1) / math.sqrt(nb))
        converged = True
    else:
        if not 0.0 < alpha < 1.0:
            raise ValueError(f"alpha must be in (0, 1), got {alpha}")
        d = ns.shape[0]
        with np.errstate(divide="ignore", invalid="ignore"):
            terms = ns * ((ns - 1) * ss / ns**2 + gs) ** 2 / ss**2
        terms = np.where(np.isfinite(terms), terms, 0.0)
        m_stat = np.cumsum(terms[::-1])[::-1]
        q = stats.chi2.ppf(1.0 - alpha, np.arange(d, 0, -1))
        ok = np.nonzero(m_stat < q)[0]
        converged = ok.size > 0
        k = int(ok[0]) if converged else max(d - 3, 0)
        b, nb = 2**k, int(ns[k])
        err = float(level_err[k])
    tau = 0.5 * (err / err_naive) ** 2
    return BlockingResult(mean, err, err_naive, float(tau), int(b), int(nb), level_err, converged)


class AutocorrelationTime(NamedTuple):
    """Integrated autocorrelation time τ_int (samples) by Sokal's automatic window.

    ``err_mean`` = sqrt(2 τ_int Var(x) / n) is the resulting standard error of the mean;
    ``tau_err`` ≈ τ_int sqrt(2 (2W + 1) / n) (Madras & Sokal 1988).
    """

    tau_int: float
    tau_err: float
    window: int
    err_mean: float
    converged: bool


def autocorrelation_time(x, *, c: float = 6.0) -> AutocorrelationTime:
    """τ_int = 1/2 + Σ_{t=1}^{W} ρ(t), with W the smallest lag such that W >= c τ_int(W).

    ρ(t) is the normalised autocovariance (FFT, 1/n normalisation). For an AR(1) series
    with coefficient a, τ_int = (1 + a) / (2 (1 − a)).
    """
    x = _as_1d("x", x, min_len=2)
    c = _check_positive("c", c)
    n = x.shape[0]
    d = x - x.mean()
    var = float(np.mean(d * d))
    if var == 0.0:
        return AutocorrelationTime(0.5, 0.0, 0, 0.0, True)
    f = np.fft.rfft(d, 2 * n)
    acf = np.fft.irfft(f * np.conj(f))[:n] / (n * var)
    tau = 0.5 + np.cumsum(acf[1:])
    lags = np.arange(1, n)
    ok = np.nonzero(lags >= c * tau)[0]
    converged = ok.size > 0
    w = int(ok[0]) if converged else n - 2
    t = float(max(tau[w], 0.5))
    return AutocorrelationTime(
        tau_int=t,
        tau_err=t * math.sqrt(2.0 * (2 * (w + 1) + 1) / n),
        window=w + 1,
        err_mean=math.sqrt(2.0 * t * var / n),
        converged=converged,
    )


class BootstrapResult(NamedTuple):
    """A statistic, its bootstrap standard error, replicates and the block length used."""

    value: float
    err: float
    samples: np.ndarray
    block_length: int


def _auto_block_length(x: np.ndarray) -> int:
    """Moving-block length for a bootstrap of series ``x``: ceil(10 τ_int), 1 <= ℓ <= n/5.

    The moving-block variance of the mean is biased low by roughly (Σ_t t ρ(t)) / (τ_int ℓ);
    for an AR(1) series with τ_int = 9.5 and ℓ = 10 τ_int that is ~10 % in variance.
    """
    n = x.shape[0]
    if n < 10:
        return 1
    tau = autocorrelation_time(x).tau_int
    return int(min(max(1, math.ceil(10.0 * tau)), max(1, n // 5)))


def resample_indices(n: int, n_boot: int, block_length: int, rng) -> np.ndarray:
    """(n_boot, n) indices of a moving-block bootstrap (iid when block_length == 1)."""
    if block_length <= 1:
        return rng.integers(0, n, size=(n_boot, n))
    n_blocks = -(-n // block_length)
    starts = rng.integers(0, n - block_length + 1, size=(n_boot, n_blocks))
    idx = (starts[:, :, None] + np.arange(block_length)[None, None, :]).reshape(n_boot, -1)
    return idx[:, :n]


def block_length_arg(x: np.ndarray, block_length) -> int:
    """The bootstrap block length: an int ≥ 1, or "auto" (from the series' integrated autocorrelation time)."""
    if isinstance(block_length, str):
        if block_length != "auto":
            raise ValueError(
                f"block_length must be 'auto' or an integer >= 1, got {block_length!r}"
            )
        return _auto_block_length(x)
    b = _check_int("block_length", block_length, 1)
    if b > x.shape[0]:
        raise ValueError(f"block_length must be <= len(x) = {x.shape[0]}, got {b}")
    return b


def bootstrap(
    x,
    statistic: Callable = np.mean,
    *,
    n_boot: int = DEFAULT_N_BOOT,
    block_length: int | str = 1,
    seed=DEFAULT_SEED,
) -> BootstrapResult:
    """Bootstrap standard error of ``statistic(x)``.

    ``statistic(a, axis=-1)`` must reduce the last axis (numpy style, e.g. ``np.mean``,
    ``np.var``) so that all replicates are evaluated at once. ``block_length > 1`` (or
    ``"auto"``: ceil(10 τ_int)) gives a moving-block bootstrap for correlated series.
    """
    x = _as_1d("x", x, min_len=2)
    n_boot = _check_int("n_boot", n_boot, 2)
    b = block_length_arg(x, block_length)
    idx = resample_indices(x.shape[0], n_boot, b, _rng(seed))
    samples = np.asarray(statistic(x[idx], axis=-1), dtype=np.float64)
    value = float(statistic(x, axis=-1))
    return BootstrapResult(value, float(samples.std(ddof=1)), samples, b)


class ThirdsCheck(NamedTuple):
    """The first, middle and last third of a series: ``means`` (3,), ``errs`` (3,), ``chi2`` of the thirds
    about their weighted mean, its calibrated ``p`` value and ``tau_int``. The errors use τ_int
    and the variance of the series with each third's mean removed: the raw series' τ_int would absorb a drift
    as a long correlation and hide it, and a third's own τ_int (50 points) is too noisy."""

    means: np.ndarray
    errs: np.ndarray
    chi2: float
    p: float
    tau_int: float


def _thirds_chi2(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float]:
    parts = np.array_split(x, 3)
    means = np.array([p.mean() for p in parts])
    within = np.concatenate([p - p.mean() for p in parts])
    tau = autocorrelation_time(within).tau_int
    var = float(np.mean(within**2))
    errs = np.array([math.sqrt(2.0 * tau * var / p.size) for p in parts])
    if not np.all(errs > 0):
        return means, errs, 0.0, tau
    w = 1 / errs**2
    m = float(np.sum(w * means) / np.sum(w))
    return means, errs, float(np.sum(w * (means - m) ** 2)), tau


def thirds_check(x, *, n_null: int = 200, seed: int = 0) -> ThirdsCheck:
    """Do the thirds of a steady window agree within their errors? A small ``p`` (< 0.01, say) flags a drift
    (a transient left in, or a fluctuation slower than the window) that τ_int errors of the whole do not
    cover. ``p`` is calibrated, not read off χ²₂: τ_int from ~50 points per third is biased low, so the null
    distribution of the statistic is simulated (``n_null`` AR(1) series of the same length and τ_int, the
    same estimator applied); tests/test_correlated.py checks the false-alarm rate on AR(1) series and the
    detection of drifts."""
    x = _as_1d("x", x, min_len=9)
    means, errs, chi2, tau = _thirds_chi2(x)
    if not np.all(errs > 0):
        return ThirdsCheck(means, errs, 0.0, 1.0, tau)
    a = (2 * tau - 1) / (2 * tau + 1)  # AR(1) coefficient with this τ_int
    rng = np.random.default_rng(seed)
    n = x.shape[0]
    z = np.empty((n_null, n))
    z[:, 0] = rng.standard_normal(n_null) / math.sqrt(max(1 - a * a, 1e-12))
    eps = rng.standard_normal((n_null, n))
    for t in range(1, n):
        z[:, t] = a * z[:, t - 1] + eps[:, t]
    null = np.array([_thirds_chi2(row)[2] for row in z])
    p = float((1 + np.sum(null >= chi2)) / (1 + n_null))
    return ThirdsCheck(means, errs, chi2, p, tau)


class ExtensionVerdict(NamedTuple):
    """What a run extended past its first window says about a drift in that window (issue 27 item 5).

    ``first`` / ``whole``: the thirds check of the first window (strain ≤ ``first_end``) and of the whole
    extended window; ``start``: the strain from which the most independent samples remain (the equilibration
    start); ``rest``: the thirds check from ``start`` on; ``shift_z``: the mean before ``start`` against the
    mean after, in combined errors; ``verdict``: ``"stationary"`` (no drift anywhere), ``"transient"`` (the part
    before ``start``, inside the first window, differs by more than 3 errors and the rest is stationary: discard
    to ``start``),
    ``"slow fluctuation"`` (a window drifts, no transient explains it, and the rest is stationary: longer
    windows, whose τ_int covers it), or ``"persisting drift"`` (the rest drifts, or only a start past the first
    window leaves it clean: longer still). One slow oscillation in the window cannot be told from a transient."""

    first: ThirdsCheck
    whole: ThirdsCheck
    start: float
    rest: ThirdsCheck
    shift_z: float
    verdict: str


def _series_in_strain(x, strain) -> tuple[np.ndarray, np.ndarray]:
    x, strain = _as_1d("x", x, min_len=18), _as_1d("strain", strain)
    if strain.shape != x.shape:
        raise ValueError(f"strain: shape {strain.shape} must match x's {x.shape}")
    return x, strain


def equilibration_start(x, strain, *, step: float = 0.1, max_fraction: float = 0.5) -> float:
    """The start that leaves the most independent samples, n(t0) / (2 τ_int(t0)), over starts every ``step``
    of strain through the first ``max_fraction`` of the window (the criterion of Chodera, J. Chem. Theory
    Comput. 12, 1799 (2016)): a transient inflates the variance and τ_int of any window that contains it."""
    x, strain = _series_in_strain(x, strain)
    best, at = -1.0, float(strain[0])
    for t0 in np.arange(strain[0], strain[0] + max_fraction * (strain[-1] - strain[0]) + 1e-9, step):
        y = x[strain >= t0 - 1e-9]
        if y.size < 18:
            break
        tau = autocorrelation_time(y).tau_int if np.ptp(y) > 0 else 0.5
        if y.size / (2 * tau) > best:
            best, at = y.size / (2 * tau), float(t0)
    return at


def extension_verdict(x, strain, *, first_end: float, p_flag: float = 0.01, seed: int = 0) -> ExtensionVerdict:
    """Transient or slow fluctuation? ``x`` is one run's series over its whole steady window (strain
    ``strain``, the discarded transient already cut), extended past the first window's end ``first_end``.
    Drifts are judged by the thirds check (:func:`thirds_check`, calibrated p < ``p_flag``), the transient
    by :func:`equilibration_start` and the shift of the mean before it (> 3 errors, both errors from the
    rest's τ_int and variance). The rule's rates on synthetic series of known truth (AR(1) noise, a decaying
    transient, a linear drift, a slow oscillation) are pinned in ``tests/test_correlated.py``."""
    x, strain = _series_in_strain(x, strain)
    if not strain[0] < first_end < strain[-1]:
        raise ValueError(f"first_end: {first_end} must lie inside the window ({strain[0]:g}, {strain[-1]:g})")
    first = thirds_check(x[strain <= first_end], seed=seed)
    whole = thirds_check(x, seed=seed + 1)
    t0 = equilibration_start(x, strain)
    after = strain >= t0 - 1e-9
    rest = thirds_check(x[after], seed=seed + 2)
    z = 0.0
    if (~after).sum() >= 2:
        y = x[after]
        v = float(np.var(y)) * 2 * max(rest.tau_int, 0.5)
        err = math.sqrt(v / (~after).sum() + v / y.size)
        z = float((x[~after].mean() - y.mean()) / err) if err > 0 else 0.0
    if rest.p < p_flag or (abs(z) > 3 and t0 >= first_end):  # no start inside the first window leaves it clean
        verdict = "persisting drift"
    elif abs(z) > 3:
        verdict = "transient"
    elif first.p < p_flag or whole.p < p_flag:
        verdict = "slow fluctuation"
    else:
        verdict = "stationary"
    return ExtensionVerdict(first, whole, t0, rest, z, verdict)


def pool_runs(values, errors, weights=None):
    """Mean of independent runs (seeds) of one quantity and its error: the larger of the runs' own errors
    combined as independent and the scatter between the runs, s/√k (unweighted) — packing-to-packing
    differences, which no single run's correlated-data error contains (near φ_c a run's τ_int error
    understates the scatter of independent runs by ≈ 1.5-2 ×). With k = 2 the scatter has one degree of
    freedom, so the max() errs on the large side, deliberately.

    ``values``, ``errors``: (k, ...) over runs; ``weights`` (k,): the mean's weights (normalised; default
    equal, e.g. the runs' snapshot counts). Returns ``(mean, error)``; one run returns its own value and
    error; a non-finite mean gets an infinite error."""
    v, e = np.asarray(values, float), np.asarray(errors, float)
    k = v.shape[0]
    if k == 1:
        return v[0], e[0]
    w = np.full(k, 1.0 / k) if weights is None else np.asarray(weights, float) / np.sum(weights)
    wb = w.reshape((k,) + (1,) * (v.ndim - 1))
    mean = np.sum(wb * v, axis=0)
    comb = np.sqrt(np.sum((wb * e) ** 2, axis=0))
    with np.errstate(invalid="ignore"):
        scatter = np.std(v, axis=0, ddof=1) / math.sqrt(k)
    return mean, np.where(np.isfinite(mean), np.maximum(comb, scatter), np.inf)
