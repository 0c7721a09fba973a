"""Order parameter, susceptibility, critical point and exponents of the rigidity transition.

Inputs are plain arrays. The basic datum is the per-snapshot rigid fraction

    m_s = (1/N) Σ_i n_i,        n_i ∈ {0, 1}  (1: particle i is in a rigid cluster)

one 1-D array of m_s per packing fraction φ (snapshots in time order, so that the
autocorrelation of m along the trajectory can be accounted for).

Definitions (dimensionless):

* order parameter (paper Eq. 12):   f_rig = ⟨m⟩
* standard susceptibility (default): χ = N (⟨m²⟩ − ⟨m⟩²) = N Var_s(m)
* paper Eq. 13 *as written*:        χ_13 = N ⟨(1/N) Σ_i (n_i − f_rig)²⟩
  Because n_i² = n_i for n_i ∈ {0, 1}, the snapshot average of (1/N) Σ_i (n_i − f)² is
  ⟨m⟩ − 2 f ⟨m⟩ + f² = f (1 − f), so χ_13 = N f (1 − f) *identically*: it carries no
  fluctuation information, peaks where f = 1/2 and grows like N (see
  /work/shared/reference/paper_ambiguities.md, A1). Both are provided; χ is the physical one.

Uncertainties are "honest": correlated snapshots are handled by the estimators of
:mod:`analysis.correlated` (blocking with the Jonsson 2018 plateau test, Sokal's windowed integrated
autocorrelation time — the default error of f_rig, least biased — and a moving-block bootstrap; re-exported
here).
φ_c is found as the vertex of a parabola fitted to log χ(φ) near its peak (paper, Sec. IV A);
its error comes from a bootstrap over snapshots (or over φ points), not from the parabola's
covariance alone (which is also reported, as ``phi_c_err_fit``; ambiguity A10).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np

from ._checks import (
    DEFAULT_N_BOOT,
    DEFAULT_SEED,
    _as_1d,
    _check_errors,
    _check_int,
    _check_n_boot,
    _check_same_length,
    _rng,
)
from .correlated import (  # the three estimators are re-exported: analysis.critical was their first home
    AutocorrelationTime,
    BlockingResult,
    BootstrapResult,
    _block_length_arg,
    _resample_indices,
    autocorrelation_time,
    block_average,
    bootstrap,
)

__all__ = [
    "AutocorrelationTime",
    "BlockingResult",
    "BootstrapResult",
    "CriticalPoint",
    "Crossing",
    "Estimate",
    "OrderParameter",
    "OrderParameterScan",
    "PowerLawFit",
    "autocorrelation_time",
    "binder_cumulant",
    "binomial_susceptibility",
    "block_average",
    "bootstrap",
    "crossing_points",
    "fit_beta",
    "fit_gamma",
    "fit_phi_c",
    "log_chi_parabola",
    "order_parameter",
    "order_parameter_scan",
    "phi_at_level",
    "phi_c_inflection",
    "phi_c_window_scan",
    "susceptibility",
    "susceptibility_eq13",
]

# --------------------------------------------------------------------------------------
# order parameter and susceptibility


def susceptibility(m, n_particles: int, axis: int = -1):
    """Standard susceptibility χ = N (⟨m²⟩ − ⟨m⟩²) of snapshot fractions ``m`` (dimensionless).

    The variance is the population (1/S) one, as in the definition.
    """
    n = _check_int("n_particles", n_particles, 1)
    m = np.asarray(m, dtype=np.float64)
    return n * np.var(m, axis=axis)


def susceptibility_eq13(n_indicators) -> float:
    """Paper Eq. 13 as written: χ_13 = N ⟨(1/N) Σ_i (n_i − f_rig)²⟩, f_rig = ⟨m⟩.

    ``n_indicators``: (S, N) array of per-particle indicators of S snapshots. For
    n_i ∈ {0, 1} this equals :func:`binomial_susceptibility` N f (1 − f) exactly.
    """
    a = np.asarray(n_indicators, dtype=np.float64)
    if a.ndim != 2 or a.shape[0] < 1 or a.shape[1] < 1:
        raise ValueError(f"n_indicators must be a non-empty (S, N) array, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError("n_indicators must be finite (found NaN or inf)")
    n = a.shape[1]
    f = a.mean()
    return float(n * np.mean(np.mean((a - f) ** 2, axis=1)))


def binomial_susceptibility(f, n_particles: int):
    """N f (1 − f): what paper Eq. 13 reduces to for 0/1 indicators (ambiguity A1)."""
    n = _check_int("n_particles", n_particles, 1)
    f = np.asarray(f, dtype=np.float64)
    return n * f * (1.0 - f)


class OrderParameter(NamedTuple):
    """f_rig = ⟨m⟩ and χ = N Var(m) at one φ, with errors.

    ``f_err`` (default): sqrt(2 τ_int Var(m) / S) with Sokal's τ_int; ``f_err_block``:
    blocking (Jonsson's level; ~5-10 % low for strongly correlated series);
    ``f_err_boot`` and ``chi_err``: moving-block bootstrap; ``chi_eq13`` = N f (1 − f)
    (paper Eq. 13 as written).
    """

    f: float
    f_err: float
    f_err_block: float
    f_err_boot: float
    chi: float
    chi_err: float
    chi_eq13: float
    tau_int: float
    block_length: int
    n_snapshots: int
    n_particles: int


def order_parameter(
    m,
    n_particles: int,
    *,
    n_boot: int = DEFAULT_N_BOOT,
    block_length: int | str = "auto",
    seed=DEFAULT_SEED,
) -> OrderParameter:
    """Order parameter and susceptibility from time-ordered snapshot fractions ``m`` (S,)."""
    m = _as_1d("m", m, min_len=2)
    n = _check_int("n_particles", n_particles, 1)
    if np.any(m < 0) or np.any(m > 1):
        raise ValueError("m must be rigid fractions in [0, 1]")
    blk = block_average(m)
    act = autocorrelation_time(m)
    b = _block_length_arg(m, block_length)
    n_boot = _check_int("n_boot", n_boot, 2)
    idx = _resample_indices(m.shape[0], n_boot, b, _rng(seed))
    mb = m[idx]
    f = float(m.mean())
    return OrderParameter(
        f=f,
        f_err=act.err_mean,
        f_err_block=blk.err,
        f_err_boot=float(mb.mean(axis=1).std(ddof=1)),
        chi=float(susceptibility(m, n)),
        chi_err=float(susceptibility(mb, n, axis=1).std(ddof=1)),
        chi_eq13=float(binomial_susceptibility(f, n)),
        tau_int=act.tau_int,
        block_length=b,
        n_snapshots=int(m.shape[0]),
        n_particles=n,
    )


class OrderParameterScan(NamedTuple):
    """:class:`OrderParameter` fields as arrays over a φ scan (sorted by φ)."""

    phi: np.ndarray
    f: np.ndarray
    f_err: np.ndarray
    f_err_block: np.ndarray
    f_err_boot: np.ndarray
    chi: np.ndarray
    chi_err: np.ndarray
    chi_eq13: np.ndarray
    tau_int: np.ndarray
    block_length: np.ndarray
    n_snapshots: np.ndarray
    n_particles: int


def _check_samples(phi: np.ndarray, m_samples) -> list[np.ndarray]:
    if len(m_samples) != phi.shape[0]:
        raise ValueError(
            f"m_samples must hold one array per phi ({phi.shape[0]}), got {len(m_samples)}"
        )
    return [_as_1d(f"m_samples[{i}]", s, min_len=2) for i, s in enumerate(m_samples)]


def order_parameter_scan(
    phi,
    m_samples: Sequence,
    n_particles: int,
    *,
    n_boot: int = DEFAULT_N_BOOT,
    block_length: int | str = "auto",
    seed=DEFAULT_SEED,
) -> OrderParameterScan:
    """:func:`order_parameter` at each φ; ``m_samples[i]`` are the snapshot fractions at phi[i]."""
    phi = _as_1d("phi", phi)
    samples = _check_samples(phi, m_samples)
    rng = _rng(seed)
    res = [
        order_parameter(s, n_particles, n_boot=n_boot, block_length=block_length, seed=rng)
        for s in samples
    ]
    order = np.argsort(phi)

    def col(k):
        return np.array([getattr(r, k) for r in res])[order]

    return OrderParameterScan(
        phi[order],
        col("f"),
        col("f_err"),
        col("f_err_block"),
        col("f_err_boot"),
        col("chi"),
        col("chi_err"),
        col("chi_eq13"),
        col("tau_int"),
        col("block_length"),
        col("n_snapshots"),
        int(n_particles),
    )


# --------------------------------------------------------------------------------------
# critical point from the peak of log χ


class CriticalPoint(NamedTuple):
    """φ_c from the vertex of log χ = c0 + c1 u + c2 u², u = φ − center.

    ``phi_c_err``: half-width of ``ci68``, the 16th-84th percentile interval of the
    bootstrap replicates (``resample`` says over what). The vertex −c1/(2 c2) is a ratio
    with heavy tails, so this is used rather than the replicates' standard deviation
    (which over-covers: 83 % instead of 68 % in a synthetic test, against 71 %).
    ``phi_c_err_fit``: from the parabola's covariance alone (what the paper quoted).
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

    Replicates whose parabola has no maximum or whose vertex leaves the φ range of the data
    are dropped (counted in ``n_boot_ok``).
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

    with np.errstate(divide="ignore"):
        y = np.log(chi)
    sig = None if err is None else err / np.where(chi > 0, chi, 1.0)
    center = float(phi[idx][np.argmax(y[idx])])
    coeffs, cov, phi_c = _fit_parabola(
        phi[idx] - center, y[idx], sig[idx] if sig is not None else None
    )
    if coeffs[2] >= 0:
        raise ValueError(
            f"log chi has no maximum in the window (curvature {coeffs[2]:.3g} >= 0); widen or move window"
        )
    lo_w, hi_w = float(phi[idx[0]]), float(phi[idx[-1]])
    if not lo_w <= phi_c + center <= hi_w:
        raise ValueError(
            f"parabola vertex {phi_c + center:.5f} lies outside the window [{lo_w:.5f}, {hi_w:.5f}]; "
            "choose a window around the peak of chi"
        )
    g = np.array([0.0, -1.0 / (2 * coeffs[2]), coeffs[1] / (2 * coeffs[2] ** 2)])
    err_fit = float(np.sqrt(g @ cov @ g)) if cov is not None else float("nan")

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
        )
        good = reps[np.isfinite(reps) & (reps >= phi[0]) & (reps <= phi[-1])]
        if good.size < 2:
            raise ValueError(
                "bootstrap failed: fewer than 2 replicates with a maximum inside the data"
            )
        ci = (float(np.percentile(good, 16)), float(np.percentile(good, 84)))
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
    return np.where(C[:, 2] < 0, v, np.nan)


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
            ii = _resample_indices(r.shape[0], int(sel.sum()), _block_length_arg(r, block_length), rng)
            x = r[ii]
            s1[sel] += x.sum(axis=1)
            s2[sel] += (x * x).sum(axis=1)
            size[sel] += r.shape[0]
    mean = s1 / size
    return n_particles * np.maximum(s2 / size - mean * mean, 0.0)


def _phi_c_replicates(
    phi, y, sig, idx, center, coeffs, samples, n_particles, resample, block_length, n_boot, rng, groups=None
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
                    if len(runs) > 1:  # the bootstrap of k runs has (k − 1)/k of their variance: undo that
                        ys = y[c] + math.sqrt(len(runs) / (len(runs) - 1)) * (ys - y[c])
                    Y[:, j] = ys
                    continue
                s = samples[c]
                ii = _resample_indices(s.shape[0], n_boot, _block_length_arg(s, block_length), rng)
                Y[:, j] = np.log(susceptibility(s[ii], n_particles, axis=1))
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
        e = _check_errors("f_err", f_err, phi.shape[0])[order]
        rng = _rng(seed)
        fb = f[None, :] + e[None, :] * rng.standard_normal(
            (_check_int("n_boot", n_boot, 2), f.size)
        )
        reps = np.array([_first_crossing(phi, row, level) for row in fb])
        reps = reps[np.isfinite(reps)]
        err = float(reps.std(ddof=1)) if reps.size > 1 else float("nan")
    return Estimate(value, err)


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
