"""φ_c of the rigidity transition: the vertex of a parabola in log χ(φ) near its peak (paper Sec. IV A), with
its error from a bootstrap (snapshots, or seeds then snapshots, and the fit window) — and the alternative
estimators (f_rig crossing a level, the inflection of f_rig, Binder-cumulant crossings). The parabola's own
covariance error is reported beside the bootstrap one (``phi_c_err_fit``; ambiguity A10). Split from
:mod:`analysis.critical`, which re-exports it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np

from ._checks import (DEFAULT_N_BOOT, DEFAULT_SEED, _as_1d, _check_errors, _check_int, _check_n_boot,
                      _check_same_length, _check_samples, _rng)
from .correlated import block_length_arg, resample_indices
from .order import susceptibility

__all__ = ["CriticalPoint", "NoPeakInWindow", "seed_bootstrap_offsets", "seed_scattered_runs", "Crossing", "Estimate", "binder_cumulant", "crossing_points", "fit_phi_c",
           "log_chi_parabola", "phi_at_level", "phi_c_inflection", "phi_c_window_scan", "transition_width",
           "chi_peak", "ChiPeak"]


# --------------------------------------------------------------------------------------
# critical point from the peak of log χ


class CriticalPoint(NamedTuple):
    """φ_c from the vertex of log χ = c0 + c1 u + c2 u², u = φ − center.

    ``phi_c_err``: half-width of ``ci68``, the 16th-84th percentile interval of the
    bootstrap replicates (``resample`` says over what). The vertex −c1/(2 c2) is a ratio
    with heavy tails, so this is used rather than the replicates' standard deviation
    (which over-covers: 83 % instead of 68 % in a synthetic test, against 71 %).
    ``phi_c_err_fit``: from the parabola's covariance alone (what the paper quoted).
    ``censored_below`` / ``censored_above``: the fractions of the replicates (those whose window holds
    >= 3 points) with no vertex inside the data's φ range, on the side where their peak lies (a vertex
    beyond the range, or no maximum and the parabola higher at that end of its window). They stay in the
    percentiles as lying beyond the range; where one reaches a percentile, that end of ``ci68`` is ±inf
    and ``phi_c_err`` is inf: the data do not bound φ_c on that side at 68 %.
    """

    phi_c: float
    phi_c_err: float
    phi_c_err_fit: float
    ci68: tuple[float, float]
    coeffs: np.ndarray
    center: float
    window: tuple[float, float]
    n_points: int
    resample: str
    n_boot_ok: int
    samples: np.ndarray
    censored_below: float = 0.0
    censored_above: float = 0.0


def log_chi_parabola(cp: CriticalPoint, phi):
    """Fitted log χ(φ) of a :class:`CriticalPoint` (natural log), for plotting."""
    u = np.asarray(phi, dtype=np.float64) - cp.center
    c0, c1, c2 = cp.coeffs
    return c0 + c1 * u + c2 * u * u


def _select_window(phi, y, window, n_points) -> np.ndarray:
    """Indices of the fit window: φ in [lo, hi], or ``n_points`` around argmax(y)."""
    if window is not None:
        try:
            lo, hi = (float(w) for w in window)
        except (TypeError, ValueError):
            raise ValueError(f"window must be a pair (lo, hi), got {window!r}") from None
        if not lo < hi:
            raise ValueError(f"window must satisfy lo < hi, got {window!r}")
        idx = np.nonzero((phi >= lo) & (phi <= hi))[0]
    else:
        k = _check_int("n_points", n_points, 3)
        if k > phi.shape[0]:
            raise ValueError(f"n_points must be <= number of phi values {phi.shape[0]}, got {k}")
        i0 = int(np.argmax(y)) - k // 2
        i0 = min(max(i0, 0), phi.shape[0] - k)
        idx = np.arange(i0, i0 + k)
    return idx


def _parabola_design(u: np.ndarray) -> np.ndarray:
    return np.stack([np.ones_like(u), u, u * u], axis=-1)


class NoPeakInWindow(ValueError):
    """The window's log-χ parabola has no maximum, or its vertex lies outside the window."""


def _vertex(c: np.ndarray) -> np.ndarray:
    return -c[..., 1] / (2.0 * c[..., 2])


def fit_phi_c(
    phi,
    chi=None,
    *,
    m_samples: Sequence | None = None,
    n_particles: int | None = None,
    chi_err=None,
    window: tuple[float, float] | None = None,
    n_points: int = 5,
    resample: str = "auto",
    seed_samples: Sequence | None = None,
    n_boot: int = DEFAULT_N_BOOT,
    block_length: int | str = "auto",
    seed=DEFAULT_SEED,
    recenter: str = "median",
) -> CriticalPoint:
    """φ_c where a parabola fitted to log χ(φ) near its peak has zero slope (paper Sec. IV A).

    Give ``chi`` (and optionally ``chi_err``) per φ, or the raw snapshot fractions
    ``m_samples`` (one array per φ) with ``n_particles`` so that χ = N Var(m) is computed
    here. Fit window: φ in ``window`` = (lo, hi), or the ``n_points`` points around the
    maximum of χ. ``resample``:

    * ``"snapshots"`` (default when ``m_samples`` is given): moving-block bootstrap of the
      snapshots at every φ, χ recomputed;
    * ``"points"``: parametric bootstrap log χ* ~ N(log χ, (χ_err/χ)²) when ``chi_err`` is
      given, else a residual bootstrap of the fit (needs >= 4 points);
    * ``"both"``: snapshots, then the window jittered by one point on each side at random;
    * ``"seeds"`` (needs ``seed_samples``: per φ a list of the independent runs' snapshot fractions):
      a two-level bootstrap — at every φ the k runs are drawn with replacement, each drawn run
      moving-block resampled — then the window jittered as in ``"both"``. Near φ_c one run's snapshots
      understate the scatter between independent runs; this level puts that scatter in the error (the
      replicates' log χ* deviations scaled by √(k/(k−1)), the bootstrap's known shortfall with k runs). A φ
      with one run only contributes its snapshot level (the error is then a lower bound there).
      ``m_samples`` defaults to the runs concatenated.

    ``recenter`` — the centre of each φ's log χ* replicates before the vertices are fitted: ``"median"``
    (default) shifts them so that their median is the data's log χ, ``"mean"`` their mean, ``"none"`` keeps
    them as drawn. Resampling shifts log χ* below log χ by an amount that differs between φ — drawing k runs
    with replacement keeps (k − 1)/k of their between-run scatter, and a block bootstrap of a run whose χ
    rests on a few large excursions often misses them (on the campaign's curves the offset reaches −1.4 to
    −1.8 in log χ at one- and two-seed points) — so the raw vertices move away from the point fit and the
    interval is lopsided about it. Recentring is a convention, a centred pivot: it ignores the estimator's own
    bias (which the raw offset partly estimates) in exchange for an interval about the point; the median is
    the percentile interval's natural centre (docs/conventions.md, "φ_c's replicates are recentred";
    ``scripts/phi_c_recenter_check.py``, ``scripts/phi_c_convention_check.py``).

    Replicates whose parabola has no maximum or whose vertex leaves the φ range of the data count as lying
    beyond the range on their side (``censored_below`` / ``censored_above``); ``samples`` and ``n_boot_ok``
    hold the others.
    """
    phi = _as_1d("phi", phi, min_len=3)
    samples = None
    groups = None
    if seed_samples is not None:
        if len(seed_samples) != phi.shape[0]:
            raise ValueError(f"seed_samples must hold one list of runs per phi ({phi.shape[0]}), got {len(seed_samples)}")
        groups = []
        for i, runs in enumerate(seed_samples):
            if isinstance(runs, np.ndarray) and runs.ndim == 1:
                runs = [runs]
            if len(runs) < 1:
                raise ValueError(f"seed_samples[{i}] holds no run")
            groups.append([_as_1d(f"seed_samples[{i}][{j}]", r, min_len=2) for j, r in enumerate(runs)])
        if m_samples is None:
            m_samples = [np.concatenate(g) for g in groups]
    if m_samples is not None:
        if n_particles is None:
            raise ValueError("n_particles is required with m_samples")
        samples = _check_samples(phi, m_samples)
        if chi is None:
            chi = np.array([susceptibility(s, n_particles) for s in samples])
    elif chi is None:
        raise ValueError("give chi or m_samples")
    chi = _as_1d("chi", chi)
    _check_same_length(phi=phi, chi=chi)
    if np.any(chi < 0):
        raise ValueError("chi must be >= 0")
    err = _check_errors("chi_err", chi_err, phi.shape[0])
    order = np.argsort(phi)
    phi, chi = phi[order], chi[order]
    err = None if err is None else err[order]
    samples = None if samples is None else [samples[i] for i in order]
    groups = None if groups is None else [groups[i] for i in order]
    idx = _select_window(phi, chi, window, n_points)
    if idx.size < 3:
        raise ValueError(f"window must contain at least 3 phi points, got {idx.size}")
    if np.any(chi[idx] <= 0):
        raise ValueError("chi must be > 0 inside the fit window (log chi is fitted)")
    if resample == "auto":
        resample = "snapshots" if samples is not None else "points"
    if resample not in ("snapshots", "points", "both", "seeds"):
        raise ValueError(
            f"resample must be 'auto', 'snapshots', 'points', 'both' or 'seeds', got {resample!r}"
        )
    if resample in ("snapshots", "both") and samples is None:
        raise ValueError(f"resample={resample!r} needs m_samples")
    if resample == "seeds" and groups is None:
        raise ValueError("resample='seeds' needs seed_samples (per phi, the runs' snapshot fractions)")
    n_boot = _check_n_boot(n_boot)
    if recenter not in ("median", "mean", "none"):
        raise ValueError(f"recenter must be 'median', 'mean' or 'none', got {recenter!r}")

    with np.errstate(divide="ignore"):
        y = np.log(chi)
    sig = None if err is None else err / np.where(chi > 0, chi, 1.0)
    center = float(phi[idx][np.argmax(y[idx])])
    coeffs, cov, phi_c = _fit_parabola(
        phi[idx] - center, y[idx], sig[idx] if sig is not None else None
    )
    if coeffs[2] >= 0:
        raise NoPeakInWindow(
            f"log chi has no maximum in the window (curvature {coeffs[2]:.3g} >= 0); widen or move window"
        )
    lo_w, hi_w = float(phi[idx[0]]), float(phi[idx[-1]])
    if not lo_w <= phi_c + center <= hi_w:
        raise NoPeakInWindow(
            f"parabola vertex {phi_c + center:.5f} lies outside the window [{lo_w:.5f}, {hi_w:.5f}]; "
            "choose a window around the peak of chi"
        )
    g = np.array([0.0, -1.0 / (2 * coeffs[2]), coeffs[1] / (2 * coeffs[2] ** 2)])
    err_fit = float(np.sqrt(g @ cov @ g)) if cov is not None else float("nan")

    cens_lo = cens_hi = 0.0
    if n_boot == 0:
        good = np.empty(0)
        boot_err, ci = float("nan"), (float("nan"), float("nan"))
    else:
        reps = _phi_c_replicates(
            phi,
            y,
            sig,
            idx,
            center,
            coeffs,
            samples,
            n_particles,
            resample,
            block_length,
            n_boot,
            _rng(seed),
            groups,
            recenter,
        )
        valid = reps[~np.isnan(reps)]  # NaN: a jittered window of < 3 points, or χ* = 0 (value-blind)
        below, above = valid < phi[0], valid > phi[-1]  # ±inf: no maximum, peak beyond that end
        good = valid[~below & ~above]
        if good.size < 2:
            raise ValueError(
                "bootstrap failed: fewer than 2 replicates with a maximum inside the data"
            )
        cens_lo, cens_hi = float(below.mean()), float(above.mean())
        # censored replicates stay in the percentiles, beyond the range on their side (dropping them would
        # cut the interval on the side where the data stop: a vertex past the last flowing φ)
        pad = 1.0 + float(phi[-1] - phi[0])
        q = np.percentile(np.clip(valid, phi[0] - pad, phi[-1] + pad), [16, 84])
        ci = (float(q[0]) if q[0] >= phi[0] else -math.inf, float(q[1]) if q[1] <= phi[-1] else math.inf)
        boot_err = 0.5 * (ci[1] - ci[0])
    return CriticalPoint(
        phi_c=float(phi_c + center),
        phi_c_err=boot_err,
        phi_c_err_fit=err_fit,
        ci68=ci,
        coeffs=coeffs,
        center=center,
        window=(lo_w, hi_w),
        n_points=int(idx.size),
        resample=resample,
        n_boot_ok=int(good.size),
        samples=good,
        censored_below=cens_lo,
        censored_above=cens_hi,
    )


def _fit_parabola(u, y, sig):
    """Weighted LSQ parabola; returns coeffs, covariance (None if undetermined), vertex u."""
    X = _parabola_design(u)
    w = np.ones_like(y) if sig is None else 1.0 / sig**2
    Xw = X * np.sqrt(w)[:, None]
    yw = y * np.sqrt(w)
    coeffs, *_ = np.linalg.lstsq(Xw, yw, rcond=None)
    dof = y.shape[0] - 3
    cov = None
    xtx_inv = np.linalg.pinv(Xw.T @ Xw)
    if sig is not None:
        cov = xtx_inv
    elif dof > 0:
        cov = xtx_inv * float(np.sum((yw - Xw @ coeffs) ** 2) / dof)
    return coeffs, cov, float(_vertex(coeffs))


def _batch_vertex(u: np.ndarray, Y: np.ndarray, sig) -> np.ndarray:
    """Vertices of parabolas fitted to each row of Y (B, n) at abscissae u (n,); NaN if no max."""
    X = _parabola_design(u)
    w = np.ones(u.shape[0]) if sig is None else 1.0 / sig**2
    P = np.linalg.pinv(X * np.sqrt(w)[:, None]) * np.sqrt(w)[None, :]  # (3, n)
    C = Y @ P.T
    v = _vertex(C)
    # no maximum: the peak lies beyond the window's end where the (convex or flat) parabola is higher
    side = np.where(C @ _parabola_design(u[-1:]).T[:, 0] > C @ _parabola_design(u[:1]).T[:, 0], np.inf, -np.inf)
    return np.where(C[:, 2] < 0, v, side)


def _seed_level_chi(runs, n_particles, block_length, n_boot, rng) -> np.ndarray:
    """χ* of the two-level bootstrap at one φ: k runs drawn with replacement, each drawn run block-resampled
    (an independent resample per draw position), the drawn runs concatenated."""
    k = len(runs)
    draws = rng.integers(0, k, size=(n_boot, k))
    s1 = np.zeros(n_boot)
    s2 = np.zeros(n_boot)
    size = np.zeros(n_boot)
    for pos in range(k):
        for g, r in enumerate(runs):
            sel = draws[:, pos] == g
            if not np.any(sel):
                continue
            ii = resample_indices(r.shape[0], int(sel.sum()), block_length_arg(r, block_length), rng)
            x = r[ii]
            s1[sel] += x.sum(axis=1)
            s2[sel] += (x * x).sum(axis=1)
            size[sel] += r.shape[0]
    mean = s1 / size
    return n_particles * np.maximum(s2 / size - mean * mean, 0.0)


def seed_bootstrap_offsets(runs, n_particles: int, n_boot: int = DEFAULT_N_BOOT, block_length="auto",
                           seed=DEFAULT_SEED) -> np.ndarray:
    """log χ* − log χ at one φ for the two-level seed bootstrap of ``fit_phi_c(resample="seeds")`` (the k runs
    drawn with replacement, each block-resampled; before the √(k/(k−1)) scaling and any recentring): the shift
    that ``recenter`` removes (docs/conventions.md). ``runs``: the runs' snapshot fractions; χ = N Var(m) of
    their concatenation. Replicates with χ* = 0 are left out."""
    runs = [_as_1d(f"runs[{j}]", r, min_len=2) for j, r in enumerate(runs)]
    if not runs:
        raise ValueError("runs must hold at least one run")
    n_boot = _check_n_boot(n_boot)
    with np.errstate(divide="ignore"):
        d = np.log(_seed_level_chi(runs, n_particles, block_length, n_boot, _rng(seed)))
    d = d[np.isfinite(d)] - math.log(susceptibility(np.concatenate(runs), n_particles))
    return d


def _phi_c_replicates(
    phi, y, sig, idx, center, coeffs, samples, n_particles, resample, block_length, n_boot, rng, groups=None,
    recenter="none",
) -> np.ndarray:
    if resample in ("snapshots", "both", "seeds"):
        ext = 0 if resample == "snapshots" else 1
        lo, hi = max(idx[0] - ext, 0), min(idx[-1] + ext, phi.shape[0] - 1)
        cols = np.arange(lo, hi + 1)
        Y = np.empty((n_boot, cols.size))
        for j, c in enumerate(cols):
            with np.errstate(divide="ignore"):
                if resample == "seeds":
                    runs = groups[c]
                    ys = np.log(_seed_level_chi(runs, n_particles, block_length, n_boot, rng))
                else:
                    s = samples[c]
                    ii = resample_indices(s.shape[0], n_boot, block_length_arg(s, block_length), rng)
                    ys = np.log(susceptibility(s[ii], n_particles, axis=1))
            ys[~np.isfinite(ys)] = np.nan
            # the deviations' centre: the data's log χ ("none"), or the replicates' own median / mean, which lie
            # below it by the resampling's loss (fit_phi_c's docstring)
            ref = y[c]
            if recenter != "none" and np.any(np.isfinite(ys)):
                ref = float(np.nanmedian(ys) if recenter == "median" else np.nanmean(ys))
            scale = 1.0
            if resample == "seeds" and len(groups[c]) > 1:  # the bootstrap of k runs has (k − 1)/k of their variance: undo that
                scale = math.sqrt(len(groups[c]) / (len(groups[c]) - 1))
            Y[:, j] = y[c] + scale * (ys - ref)
        Y[~np.isfinite(Y)] = np.nan
        u = phi[cols] - center
        if resample == "snapshots":
            return _rowwise_vertices(u, Y) + center
        # "both" / "seeds": each replicate also moves each end of the window by -1, 0 or +1 point
        a0, b0 = idx[0] - lo, idx[-1] - lo
        da = rng.integers(-1, 2, size=n_boot)
        db = rng.integers(-1, 2, size=n_boot)
        out = np.full(n_boot, np.nan)
        for a in (-1, 0, 1):
            for b in (-1, 0, 1):
                i0, i1 = min(max(a0 + a, 0), cols.size - 1), min(max(b0 + b, 0), cols.size - 1)
                sel = (da == a) & (db == b)
                if i1 - i0 + 1 < 3 or not np.any(sel):
                    continue
                out[sel] = _rowwise_vertices(u[i0 : i1 + 1], Y[sel, i0 : i1 + 1]) + center
        return out
    # "points"
    u = phi[idx] - center
    if sig is not None:
        Y = y[idx][None, :] + sig[idx][None, :] * rng.standard_normal((n_boot, idx.size))
        return _batch_vertex(u, Y, sig[idx]) + center
    if idx.size < 4:
        raise ValueError("resample='points' without chi_err needs a window of at least 4 points")
    fit = _parabola_design(u) @ coeffs
    res = (y[idx] - fit) * math.sqrt(idx.size / (idx.size - 3))
    Y = fit[None, :] + res[rng.integers(0, idx.size, size=(n_boot, idx.size))]
    return _batch_vertex(u, Y, None) + center


def _rowwise_vertices(u, Y):
    """Like :func:`_batch_vertex` but tolerating rows with NaN (χ* = 0 replicates)."""
    bad = np.any(~np.isfinite(Y), axis=1)
    out = np.full(Y.shape[0], np.nan)
    if np.any(~bad):
        out[~bad] = _batch_vertex(u, Y[~bad], None)
    return out


def phi_c_window_scan(
    phi, chi, n_points_list: Sequence[int] = (3, 5, 7, 9), chi_err=None
) -> np.ndarray:
    """φ_c from the log-χ parabola for several window sizes (NaN where the fit fails).

    The spread is a systematic (window-choice) uncertainty to quote next to ``phi_c_err``.
    """
    out = []
    for k in n_points_list:
        try:
            out.append(fit_phi_c(phi, chi, chi_err=chi_err, n_points=k, n_boot=0).phi_c)
        except ValueError:
            out.append(float("nan"))
    return np.array(out)


# --------------------------------------------------------------------------------------
# alternative estimators


class Estimate(NamedTuple):
    """A value with a standard error (NaN when no error information was available)."""

    value: float
    err: float


def _first_crossing(phi: np.ndarray, f: np.ndarray, level: float) -> float:
    d = f - level
    s = np.nonzero((d[:-1] < 0) & (d[1:] >= 0))[0]
    if s.size == 0:
        s = np.nonzero(np.sign(d[:-1]) * np.sign(d[1:]) <= 0)[0]
        if s.size == 0:
            return float("nan")
    i = int(s[0])
    if d[i + 1] == d[i]:
        return float(phi[i])
    return float(phi[i] - d[i] * (phi[i + 1] - phi[i]) / (d[i + 1] - d[i]))


def phi_at_level(
    phi, f, level: float = 0.5, *, f_err=None, n_boot: int = DEFAULT_N_BOOT, seed=DEFAULT_SEED
) -> Estimate:
    """φ where f(φ) first crosses ``level`` upwards (linear interpolation), e.g. f_rig = 1/2.

    Error from a parametric bootstrap f* ~ N(f, f_err) when ``f_err`` is given.
    """
    phi = _as_1d("phi", phi, min_len=2)
    f = _as_1d("f", f)
    _check_same_length(phi=phi, f=f)
    order = np.argsort(phi)
    phi, f = phi[order], f[order]
    if not f.min() <= level <= f.max():
        raise ValueError(
            f"level must lie within the range of f [{f.min():.4g}, {f.max():.4g}], got {level}"
        )
    value = _first_crossing(phi, f, level)
    err = float("nan")
    if f_err is not None:
        err = _parametric_sd(lambda row: _first_crossing(phi, row, level), f,
                             _check_errors("f_err", f_err, phi.shape[0])[order], n_boot, seed)
    return Estimate(value, err)


def _parametric_sds(stat, f: np.ndarray, e: np.ndarray, n_boot: int, seed) -> tuple[float, ...]:
    """The standard deviation of each output of ``stat`` (a tuple of scalars) over replicates f* ~ N(f, e)
    (per output, the replicates where it is not finite left out)."""
    rng = _rng(seed)
    fb = f[None, :] + e[None, :] * rng.standard_normal((_check_int("n_boot", n_boot, 2), f.size))
    reps = np.array([stat(row) for row in fb], dtype=float).reshape(fb.shape[0], -1)
    out = []
    for col in reps.T:
        col = col[np.isfinite(col)]
        out.append(float(col.std(ddof=1)) if col.size > 1 else float("nan"))
    return tuple(out)


def _parametric_sd(stat, f: np.ndarray, e: np.ndarray, n_boot: int, seed) -> float:
    """The standard deviation of ``stat`` over replicates f* ~ N(f, e) (those where it is not finite left out)."""
    return _parametric_sds(lambda row: (stat(row),), f, e, n_boot, seed)[0]


def transition_width(
    phi, f, f_err=None, *, lo: float = 0.25, hi: float = 0.75, n_boot: int = DEFAULT_N_BOOT, seed=DEFAULT_SEED
) -> Estimate:
    """The width of a rise: Δφ between f's first upward crossings of ``lo`` and ``hi`` (linear interpolation
    between grid points, as :func:`phi_at_level`). At a critical point the rounding of the transition shrinks
    as L^(−1/ν), so the width against L gives ν without χ's fit; with f = f_rig the absolute levels mix in
    the order parameter's own amplitude L^(−β/ν) (a small effect where β/ν ≈ 0.1: our reading).

    Error from a parametric bootstrap f* ~ N(f, f_err) when ``f_err`` is given (replicates where a level is
    not crossed are left out). NaN where f does not reach both levels."""
    phi = _as_1d("phi", phi, min_len=2)
    f = _as_1d("f", f)
    _check_same_length(phi=phi, f=f)
    if not lo < hi:
        raise ValueError(f"lo must be below hi, got lo={lo}, hi={hi}")
    order = np.argsort(phi)
    phi, f = phi[order], f[order]

    def width(row):
        if not (row.min() <= lo and row.max() >= hi):
            return float("nan")
        return _first_crossing(phi, row, hi) - _first_crossing(phi, row, lo)

    value = width(f)
    err = float("nan")
    if f_err is not None and math.isfinite(value):
        err = _parametric_sd(width, f, _check_errors("f_err", f_err, phi.shape[0])[order], n_boot, seed)
    return Estimate(value, err)


class ChiPeak(NamedTuple):
    """χ(φ)'s peak from the log-χ parabola: its ``height`` (the parabola's maximum), its ``fwhm`` and its
    ``vertex``, each with a parametric-bootstrap error (NaN where the parabola has no maximum)."""

    height: float
    height_err: float
    fwhm: float
    fwhm_err: float
    vertex: float


def chi_peak(phi, chi, chi_err, *, window, n_boot: int = DEFAULT_N_BOOT, seed=DEFAULT_SEED) -> ChiPeak:
    """The height and the full width at half maximum of χ(φ)'s peak from the log-χ parabola (the φ_c fit's
    model, :func:`fit_phi_c`) through the points in ``window`` = (lo, hi): for log χ = c₀ + c₁ u + c₂ u² the
    height exp(c₀ − c₁²/(4c₂)) and the FWHM 2 √(ln 2 / (−c₂)). At a critical point the height grows as
    L^(γ/ν) and the width shrinks as L^(−1/ν) — read off the fluctuation's peak itself, not the grid point
    nearest it. Errors from a parametric bootstrap log χ* ~ N(log χ, χ_err/χ) (replicates without a maximum
    left out); NaN where the parabola has no maximum or the window holds fewer than 3 points."""
    phi = _as_1d("phi", phi, min_len=3)
    chi = _as_1d("chi", chi)
    _check_same_length(phi=phi, chi=chi)
    err = _check_errors("chi_err", chi_err, phi.shape[0])
    lo, hi = window
    keep = (phi >= lo - 1e-9) & (phi <= hi + 1e-9) & (chi > 0)
    nan = float("nan")
    if keep.sum() < 3:
        return ChiPeak(nan, nan, nan, nan, nan)
    centre = float(phi[keep].mean())
    u = phi[keep] - centre
    y = np.log(chi[keep])
    sig = err[keep] / chi[keep]
    X = _parabola_design(u)
    w = 1.0 / sig**2
    P = np.linalg.pinv(X * np.sqrt(w)[:, None]) * np.sqrt(w)[None, :]

    def shape(row):
        c0, c1, c2 = P @ row
        if c2 >= 0:
            return nan, nan
        return c0 - c1 * c1 / (4 * c2), 2.0 * math.sqrt(math.log(2.0) / -c2)

    log_h, fwhm = shape(y)
    if not math.isfinite(fwhm):
        return ChiPeak(nan, nan, nan, nan, nan)
    c = P @ y
    h_err, w_err = _parametric_sds(shape, y, sig, n_boot, seed)  # both from one set of replicates
    height = math.exp(log_h)
    return ChiPeak(height, height * h_err, fwhm, w_err, centre - c[1] / (2 * c[2]))


def _cubic_inflection(u, y, w):
    X = np.stack([np.ones_like(u), u, u**2, u**3], axis=-1)
    sw = np.sqrt(w)
    c, *_ = np.linalg.lstsq(X * sw[:, None], y * sw, rcond=None)
    return c, (-c[2] / (3 * c[3]) if c[3] != 0 else np.nan)


def phi_c_inflection(
    phi,
    f,
    *,
    f_err=None,
    window: tuple[float, float] | None = None,
    n_points: int = 7,
    n_boot: int = DEFAULT_N_BOOT,
    seed=DEFAULT_SEED,
) -> Estimate:
    """Inflection point of f_rig(φ) from a cubic fitted near the steepest rise.

    Window: φ in ``window``, or ``n_points`` around the largest finite-difference slope.
    Error: parametric bootstrap with ``f_err``, else residual bootstrap (needs >= 5 points).
    """
    phi = _as_1d("phi", phi, min_len=4)
    f = _as_1d("f", f)
    _check_same_length(phi=phi, f=f)
    order = np.argsort(phi)
    phi, f = phi[order], f[order]
    e = _check_errors("f_err", f_err, phi.shape[0])
    e = None if e is None else e[order]
    slope = np.gradient(f, phi)
    idx = _select_window(phi, slope, window, n_points)
    if idx.size < 4:
        raise ValueError(f"window must contain at least 4 phi points for a cubic, got {idx.size}")
    center = float(phi[idx].mean())
    u = phi[idx] - center
    w = np.ones(idx.size) if e is None else 1.0 / e[idx] ** 2
    c, v = _cubic_inflection(u, f[idx], w)
    if not (np.isfinite(v) and u[0] <= v <= u[-1]):
        raise ValueError(
            "the cubic's inflection lies outside the window; adjust window or n_points"
        )
    rng = _rng(seed)
    n_boot = _check_int("n_boot", n_boot, 2)
    if e is not None:
        Y = f[idx][None, :] + e[idx][None, :] * rng.standard_normal((n_boot, idx.size))
    elif idx.size >= 5:
        X = np.stack([np.ones_like(u), u, u**2, u**3], axis=-1)
        fit = X @ c
        res = (f[idx] - fit) * math.sqrt(idx.size / (idx.size - 4))
        Y = fit[None, :] + res[rng.integers(0, idx.size, size=(n_boot, idx.size))]
    else:
        return Estimate(float(v + center), float("nan"))
    reps = np.array([_cubic_inflection(u, row, w)[1] for row in Y])
    reps = reps[np.isfinite(reps) & (reps >= u[0]) & (reps <= u[-1])]
    err = float(reps.std(ddof=1)) if reps.size > 1 else float("nan")
    return Estimate(float(v + center), err)


def binder_cumulant(m, axis: int = -1, centered: bool = False):
    """Binder-like cumulant U = 1 − ⟨m⁴⟩ / (3 ⟨m²⟩²) of snapshot values ``m``.

    ``centered=True`` uses moments of m − ⟨m⟩ (U → 0 for Gaussian fluctuations). Curves
    U_L(φ) for different L cross near φ_c (see :func:`crossing_points`).
    """
    m = np.asarray(m, dtype=np.float64)
    if m.size == 0:
        raise ValueError("m must be non-empty")
    if centered:
        m = m - m.mean(axis=axis, keepdims=True)
    m2 = np.mean(m * m, axis=axis)
    m4 = np.mean(m**4, axis=axis)
    with np.errstate(divide="ignore", invalid="ignore"):
        return 1.0 - m4 / (3.0 * m2 * m2)


class Crossing(NamedTuple):
    """φ where the curves of sizes L1 < L2 cross (NaN if they do not)."""

    L1: float
    L2: float
    phi: float


def crossing_points(phi, curves: Mapping[float, np.ndarray]) -> list[Crossing]:
    """Crossings of consecutive-size curves y_L(φ) on a common φ grid (linear interpolation).

    Use with a size-independent-at-φ_c quantity (Binder-like cumulant, spanning
    probability, ξ/L, f L^{β/ν}). The first sign change of y_L2 − y_L1 is reported.
    """
    phi = _as_1d("phi", phi, min_len=2)
    order = np.argsort(phi)
    keys = sorted(curves, key=float)
    if len(keys) < 2:
        raise ValueError("curves must hold at least 2 system sizes")
    sizes = [float(k) for k in keys]
    ys = {}
    for k, L in zip(keys, sizes):
        y = _as_1d(f"curves[{k!r}]", curves[k])
        _check_same_length(phi=phi, y=y)
        ys[L] = y[order]
    out = []
    for L1, L2 in zip(sizes[:-1], sizes[1:]):
        out.append(Crossing(L1, L2, _first_crossing(phi[order], ys[L2] - ys[L1], 0.0)))
    return out


def seed_scattered_runs(rng, phi, phi_c, k=3, length=150, n=1000, ratio=2.0, rho=0.5, background=0.2, width=0.006):
    """Synthetic data for calibrating φ_c's errors: k independent runs per φ of AR(1) snapshot fractions around run means that scatter between runs
    (between-run variance = ratio × within-run variance: the regime near φ_c); χ ∝ a peak at phi_c. ``k``: runs
    per φ, one number or one per φ (a campaign's design: several seeds nearest the peak, one further out).
    ``background``: χ far from the peak over its height (0.2: a weak peak; the campaign's curves rise 10-450-fold)."""
    shape = np.exp(-(((phi - phi_c) / width) ** 2))
    ks = np.broadcast_to(np.asarray(k, dtype=int), np.shape(phi))
    out = []
    for j in range(phi.size):
        v = 2.0 * (background + shape[j]) / n / (1 + ratio)
        runs = []
        for _ in range(int(ks[j])):
            mu = 0.5 + math.sqrt(ratio * v) * rng.standard_normal()
            e = np.empty(length)
            e[0] = rng.standard_normal()
            z = rng.standard_normal(length)
            for t in range(1, length):
                e[t] = rho * e[t - 1] + math.sqrt(1 - rho**2) * z[t]
            runs.append(mu + math.sqrt(v) * e)
        out.append(runs)
    return out
