"""Finite-size scaling: scaled variables, collapse quality, fitted exponents, φ_c(L) extrapolation.

Scaling forms (paper Eqs. 15-17), with L = √N and t = φ − φ_c∞:

    ξ = L G(t L^{1/ν}),     f = L^{−β/ν} E(t L^{1/ν}),     χ = L^{γ/ν} F(t L^{1/ν})

so that x = t L^{1/ν} and y = ξ/L, f L^{β/ν} or χ L^{−γ/ν} collapse onto one curve. The
paper chose ν, β, γ by eye (ambiguity A3); here they are fitted by minimising the
collapse quality S of Houdayer & Hartmann, PRB 70, 014418 (2004):

    S = (1/𝒩) Σ_{L, j} (y_{L,j} − Y_{L,j})² / (dy_{L,j}² + dY_{L,j}²)

where Y, dY is the master curve at x_{L,j} estimated by a weighted straight line through
the two points of every *other* size that bracket x_{L,j}, and 𝒩 counts the terms that
have at least one such neighbour. S ≈ 1 for a collapse consistent with the errors.

Errors of the fitted parameters (``error_rule``; :func:`compare_error_rules` gives all of them
for one fit):

* ``"bootstrap"`` (default): parametric resampling value* ~ N(value, value_err), each replica refitted
  from scratch (global grid stage + local refinement, as the fit itself), cov × max(S_min, 1).
  (Until 2026-12-15 the replicas were refitted by a local search started at the optimum; it stays near
  the optimum and under-covered: 56 % on the synthetic data, 31 % on percolation.)
* ``"curvature"``: treat 𝒩 S as a χ²; a quadratic surface fitted to S around the minimum gives
  cov = 2 H⁻¹/𝒩 · max(S_min, 1) (inflated when S_min > 1); cheap and deterministic, too small;
* ``"smin+1"``: half the width of the interval where S <= S_min + 1, one parameter at a time
  (others fixed; :func:`smin1_interval` gives the interval); very conservative for ν, since S is a χ²
  *per term*, and still too small for φ_c on percolation.

Coverage of the 68 % intervals, measured by ``scripts/calibrate_collapse.py --synthetic 60
--percolation 16 --n-boot 25`` (results/fss_calibration/; fraction of data sets with
|estimate − truth| <= error, binomial ±; RMS pull in brackets):

=======================  =============  ==================  ==================  ===============
data (replicas)          rule           φ_c                 ν                   β/ν
=======================  =============  ==================  ==================  ===============
synthetic (60)           bootstrap      73 ± 6 % (0.95)     73 ± 6 % (0.93)     70 ± 6 %
                         curvature      55 ± 6 % (1.34)     58 ± 6 % (1.20)     47 ± 6 %
                         smin+1         95 ± 3 % (0.47)     100 ± 2 % (0.28)    98 ± 2 %
site percolation (16)    bootstrap      81 ± 10 % (0.80)    75 ± 11 % (1.10)    69 ± 12 %
                         curvature      31 ± 12 % (8.3)     31 ± 12 % (2.9)     25 ± 11 %
                         smin+1         38 ± 12 % (2.0)     88 ± 8 % (0.67)     38 ± 12 %
=======================  =============  ==================  ==================  ===============

(synthetic: the exact scaling form, L = 16-128, 12 points per L, 1 % Gaussian noise of known σ;
percolation: :func:`site_percolation_dataset`, L = 32, 64, 128, 12 p in [0.55, 0.635], 200
samples, exact p_c and ν; β/ν there carries corrections to scaling, +0.046 ± 0.01.) **The globally
refitted bootstrap is the one rule that covers on both**, and it is the default. The others stay for
comparison: on percolation the fitted p_c hops between nearby minima along the φ_c-ν-ratio valley (S
has kinks where the bracketing changes), which the local curvature cannot see; the spread of p_c over
independent data sets (0.0038) is 2.4× the curvature error and matched by the bootstrap's (0.0044).
Cost: ``n_boot`` global refits (≈ 0.4 s each at the synthetic data's size, one core).

Also :func:`extrapolate_phi_c` for φ_c(L) = φ_c∞ + c L^{−1/ν}, and a small exactly solved
test system, :func:`site_percolation_order` (2D site percolation: p_c = 0.5927460,
ν = 4/3, β = 5/36, β/ν = 5/48, γ/ν = 43/24).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np
from scipy.optimize import brentq, curve_fit, minimize

from ._checks import _as_1d, _check_int, _rng

__all__ = [
    "PERCOLATION_2D",
    "QUANTITIES",
    "CollapseFit",
    "CollapseQuality",
    "DEFAULT_ERROR_RULE",
    "ERROR_RULES",
    "PhiCExtrapolation",
    "collapse_quality",
    "compare_error_rules",
    "extrapolate_phi_c",
    "fit_collapse",
    "scaled_variables",
    "site_percolation_dataset",
    "site_percolation_order",
    "smin1_interval",
]

QUANTITIES = ("order", "susceptibility", "correlation_length")
_SIGN = {"order": 1.0, "susceptibility": -1.0, "correlation_length": -1.0}
_PARAMS = ("phi_c", "nu", "ratio")
ERROR_RULES = ("curvature", "smin+1", "bootstrap")
#: chosen by the coverage study (scripts/calibrate_collapse.py; module docstring): the one rule that
#: covers on both test systems (φ_c 73 ± 6 % synthetic, 81 ± 10 % site percolation, of 68 %)
DEFAULT_ERROR_RULE = "bootstrap"

#: exact 2D site-percolation values (square lattice), for tests and demonstrations
PERCOLATION_2D = {
    "p_c": 0.5927460,
    "nu": 4.0 / 3.0,
    "beta": 5.0 / 36.0,
    "beta_over_nu": 5.0 / 48.0,
    "gamma_over_nu": 43.0 / 24.0,
}

Curves = Mapping[float, tuple]


# --------------------------------------------------------------------------------------
# data handling


def _check_quantity(quantity: str) -> str:
    if quantity not in QUANTITIES:
        raise ValueError(f"quantity must be one of {QUANTITIES}, got {quantity!r}")
    return quantity


def _prepare(data: Curves) -> list[tuple[float, np.ndarray, np.ndarray, np.ndarray]]:
    """[(L, phi, value, err)] sorted by L, each sorted by phi; validated."""
    if not isinstance(data, Mapping) or len(data) < 2:
        raise ValueError("data must map at least 2 system sizes L to (phi, value, value_err)")
    out = []
    for L in sorted(data, key=float):
        Lf = float(L)
        if not (math.isfinite(Lf) and Lf > 0):
            raise ValueError(f"system sizes L must be finite and > 0, got {L!r}")
        try:
            phi, v, e = data[L]
        except (TypeError, ValueError):
            raise ValueError(f"data[{L!r}] must be a tuple (phi, value, value_err)") from None
        phi = _as_1d(f"phi (L={Lf:g})", phi, min_len=2)
        v = _as_1d(f"value (L={Lf:g})", v)
        e = _as_1d(f"value_err (L={Lf:g})", e)
        if not (phi.shape == v.shape == e.shape):
            raise ValueError(f"phi, value, value_err must have equal lengths for L={Lf:g}")
        if np.any(e <= 0):
            raise ValueError(
                f"value_err must be > 0 (L={Lf:g}); the collapse quality divides by it"
            )
        o = np.argsort(phi)
        if np.any(np.diff(phi[o]) == 0):
            raise ValueError(f"phi values must be distinct for L={Lf:g}")
        out.append((Lf, phi[o], v[o], e[o]))
    return out


def _scale(curves, quantity, phi_c, nu, ratio):
    s = _SIGN[quantity]
    res = []
    for L, phi, v, e in curves:
        fac = L ** (s * ratio)
        res.append(((phi - phi_c) * L ** (1.0 / nu), v * fac, e * fac))
    return res


def _check_exponents(quantity: str, nu, ratio):
    _check_quantity(quantity)
    if ratio is None:
        if quantity != "correlation_length":
            raise ValueError("ratio (beta/nu or gamma/nu) is required for this quantity")
        ratio = 1.0
    if not nu > 0:
        raise ValueError(f"nu must be > 0, got {nu}")
    return ratio


def scaled_variables(
    data: Curves, quantity: str, phi_c: float, nu: float, ratio: float | None = None
) -> dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """{L: (x, y, dy)} with x = (φ − φ_c) L^{1/ν} and y = value·L^{β/ν} ("order"),
    value·L^{−γ/ν} ("susceptibility", ``ratio`` = γ/ν) or value/L ("correlation_length",
    ``ratio`` defaults to 1)."""
    ratio = _check_exponents(quantity, nu, ratio)
    curves = _prepare(data)
    return {c[0]: s for c, s in zip(curves, _scale(curves, quantity, phi_c, nu, ratio))}


# --------------------------------------------------------------------------------------
# Houdayer-Hartmann quality


class CollapseQuality(NamedTuple):
    """S (≈ 1 for a good collapse) and the number of terms 𝒩 it averages."""

    S: float
    n_terms: int


class _Packed(NamedTuple):
    """Curves padded to (k, n_max); padded entries are masked."""

    phi: np.ndarray
    value: np.ndarray
    err: np.ndarray
    L: np.ndarray  # (k, 1)
    mask: np.ndarray
    lens: np.ndarray
    owner: np.ndarray  # (M,) curve of every valid point (row-major order)


def _pack(curves) -> _Packed:
    k = len(curves)
    nmax = max(c[1].shape[0] for c in curves)
    phi = np.zeros((k, nmax))
    val = np.ones((k, nmax))
    err = np.ones((k, nmax))
    mask = np.zeros((k, nmax), bool)
    for i, (_, p, v, e) in enumerate(curves):
        n = p.shape[0]
        phi[i, :n], val[i, :n], err[i, :n], mask[i, :n] = p, v, e, True
    L = np.array([c[0] for c in curves])[:, None]
    lens = mask.sum(1)
    owner = np.nonzero(mask)[0]
    return _Packed(phi, val, err, L, mask, lens, owner)


def _quality(
    pk: _Packed, quantity: str, phi_c: float, nu: float, ratio: float
) -> tuple[float, int]:
    """Houdayer-Hartmann S and 𝒩 (vectorised over points and curves; inf, 0 when no point
    has a bracketing neighbour)."""
    fac = pk.L ** (_SIGN[quantity] * ratio)
    X = np.where(pk.mask, (pk.phi - phi_c) * pk.L ** (1.0 / nu), np.inf)
    Y = pk.value * fac
    DY = pk.err * fac
    x, y, dy = X[pk.mask], Y[pk.mask], DY[pk.mask]
    k = X.shape[0]
    # index of the left bracketing point of x_p in every curve j: (M, k)
    left = (X[None, :, :] <= x[:, None, None]).sum(axis=2) - 1
    ok = (left >= 0) & (left <= pk.lens[None, :] - 2)
    ok &= pk.owner[:, None] != np.arange(k)[None, :]
    li = np.where(ok, left, 0)
    rows = np.arange(k)[None, :]
    K = Kx = Ky = Kxx = Kxy = 0.0
    for off in (0, 1):
        xb = np.where(ok, X[rows, li + off], 0.0)
        yb = Y[rows, li + off]
        wb = np.where(ok, 1.0 / DY[rows, li + off] ** 2, 0.0)
        K = K + wb.sum(1)
        Kx = Kx + (wb * xb).sum(1)
        Ky = Ky + (wb * yb).sum(1)
        Kxx = Kxx + (wb * xb * xb).sum(1)
        Kxy = Kxy + (wb * xb * yb).sum(1)
    used = ok.any(axis=1)
    n_terms = int(used.sum())
    if n_terms == 0:
        return float("inf"), 0
    K, Kx, Ky, Kxx, Kxy, xu = K[used], Kx[used], Ky[used], Kxx[used], Kxy[used], x[used]
    D = K * Kxx - Kx * Kx
    Ym = (Kxx * Ky - Kx * Kxy + xu * (K * Kxy - Kx * Ky)) / D
    dY2 = (Kxx - 2.0 * xu * Kx + xu * xu * K) / D
    terms = (y[used] - Ym) ** 2 / (dy[used] ** 2 + dY2)
    return float(terms.mean()), n_terms


def collapse_quality(
    data: Curves, quantity: str, phi_c: float, nu: float, ratio: float | None = None
) -> CollapseQuality:
    """Houdayer-Hartmann S of the collapse with the given parameters."""
    ratio = _check_exponents(quantity, nu, ratio)
    S, n = _quality(_pack(_prepare(data)), quantity, float(phi_c), float(nu), float(ratio))
    return CollapseQuality(S, n)


# --------------------------------------------------------------------------------------
# fitting the collapse


class CollapseFit(NamedTuple):
    """Fitted collapse: φ_c∞, ν, ``ratio`` (β/ν for "order", γ/ν for "susceptibility",
    the fixed 1 for "correlation_length") with errors, and S at the minimum (``quality``).
    Fixed parameters have error 0. ``cov`` is over (phi_c, nu, ratio)."""

    phi_c: float
    phi_c_err: float
    nu: float
    nu_err: float
    ratio: float
    ratio_err: float
    quality: float
    n_terms: int
    cov: np.ndarray
    error_rule: str
    quantity: str
    fixed: tuple[str, ...]
    success: bool


def _initial_guess(curves, quantity):
    phis = np.concatenate([c[1] for c in curves])
    Ls = np.array([c[0] for c in curves])
    if quantity == "susceptibility":
        big = curves[-1]
        phi_c0 = float(big[1][np.argmax(big[2])])
        peaks = np.array([c[2].max() for c in curves])
        ratio0 = float(np.polyfit(np.log(Ls), np.log(peaks), 1)[0]) if np.all(peaks > 0) else 1.75
    else:
        phi_c0 = float(np.median(phis))
        vals = np.array([np.interp(phi_c0, c[1], c[2]) for c in curves])
        if np.all(vals > 0):
            slope = float(np.polyfit(np.log(Ls), np.log(vals), 1)[0])
        else:
            slope = 0.0
        ratio0 = -slope if quantity == "order" else 1.0
    return {
        "phi_c": phi_c0,
        "nu": 1.0,
        "ratio": ratio0 if quantity != "correlation_length" else 1.0,
    }


def _objective_factory(curves, quantity, free, fixed_vals, min_terms: int = 1):
    """(params_of, S_of, n_of): S_of is 1e12 where fewer than ``min_terms`` points overlap another
    curve (a "collapse" that spreads the curves apart has a tiny but meaningless S)."""
    pk = _pack(curves)

    def params_of(z):
        p = dict(fixed_vals)
        for name, val in zip(free, z):
            p[name] = math.exp(val) if name == "nu" else val
        return p

    def S_n(z):
        p = params_of(z)
        if not (0.05 < p["nu"] < 20.0):
            return 1e12, 0
        S, n = _quality(pk, quantity, p["phi_c"], p["nu"], p["ratio"])
        return (S, n) if n > 0 and math.isfinite(S) else (1e12, n)

    def S_of(z):
        S, n = S_n(z)
        return S if n >= min_terms else 1e12

    return params_of, S_of, S_n


def _minimise(S_of, z0, scales, restarts: int = 3, xatol: float = 1e-7):
    best = None
    z = np.asarray(z0, float)
    for _ in range(restarts):  # restarts from the last optimum (Nelder-Mead can stall)
        simplex = np.vstack([z] + [z + np.eye(z.size)[i] * scales[i] for i in range(z.size)])
        r = minimize(
            S_of,
            z,
            method="Nelder-Mead",
            options={
                "initial_simplex": simplex,
                "xatol": xatol,
                "fatol": 1e-9,
                "maxiter": 4000,
                "maxfev": 8000,
            },
        )
        if best is None or r.fun < best.fun - 1e-12:
            best = r
            z = r.x
        else:
            break
    return best


def _global_starts(S_n, free, z0, phis, n_best: int = 4):
    """Global stage: a grid over every free parameter (φ_c over the data range, ν log-spaced in
    [0.5, 3], the ratio over a wide range around the data's estimate). Returns the starts of the local
    refinement (``z0`` and the ``n_best`` lowest-S grid points among those whose collapse overlaps at
    least half as many points as the best-overlapping one) and that minimum overlap."""
    grids = []
    for k, z in zip(free, z0):
        if k == "phi_c":
            grids.append(np.linspace(phis.min(), phis.max(), 21))
        elif k == "nu":
            grids.append(np.log(np.geomspace(0.5, 3.0, 9)))
        else:
            r = abs(float(z)) if np.isfinite(z) else 1.0
            sign = 1.0 if z >= 0 else -1.0
            grids.append(np.unique(np.concatenate([[z], sign * np.geomspace(0.1 * max(r, 0.05), 4.0 * max(r, 0.5), 9)])))
    mesh = np.meshgrid(*grids, indexing="ij")
    cands = np.stack([m.ravel() for m in mesh], axis=1)
    sn = [S_n(c) for c in cands]
    vals = np.array([v for v, _ in sn])
    terms = np.array([n for _, n in sn])
    min_terms = max(1, int(0.5 * terms.max()))
    vals = np.where(terms >= min_terms, vals, np.inf)
    order = np.argsort(vals)[:n_best]
    return [np.asarray(z0, float)] + [cands[k] for k in order if np.isfinite(vals[k])], min_terms


def fit_collapse(
    data: Curves,
    quantity: str,
    *,
    p0: Mapping[str, float] | None = None,
    fix: Mapping[str, float] | None = None,
    phi_window: tuple[float, float] | None = None,
    error_rule: str = DEFAULT_ERROR_RULE,
    n_boot: int = 50,
    seed=0,
) -> CollapseFit:
    """Fit φ_c∞, ν and β/ν (``quantity="order"``) or γ/ν (``"susceptibility"``) by
    minimising the Houdayer-Hartmann S; ``"correlation_length"`` fits φ_c∞ and ν (y = ξ/L).

    ``data``: {L: (phi, value, value_err)} with L = √N. ``p0``: starting values (default:
    from the data); ``fix``: parameters held fixed, e.g. ``{"nu": 4/3}``; ``phi_window``:
    only points with φ in [lo, hi] are used. ``error_rule``: "bootstrap" (default,
    :data:`DEFAULT_ERROR_RULE`; ``n_boot`` global refits, ``seed``), "curvature" or "smin+1". The
    bootstrap's 68 % interval for φ_c covered the truth in 73 ± 6 % of synthetic and 81 ± 10 % of
    site-percolation data sets; the curvature rule's in 55 % and 31 % (module docstring,
    ``scripts/calibrate_collapse.py``).
    """
    _check_rules((error_rule,))
    return compare_error_rules(
        data, quantity, (error_rule,), p0=p0, fix=fix, phi_window=phi_window, n_boot=n_boot, seed=seed,
        _stacklevel=3,
    )[error_rule]


def _check_rules(rules) -> tuple[str, ...]:
    rules = (rules,) if isinstance(rules, str) else tuple(rules)
    if not rules:
        raise ValueError("at least one error rule is required")
    for r in rules:
        if r not in ERROR_RULES:
            raise ValueError(f"error_rule must be one of {ERROR_RULES}, got {r!r}")
    return rules


def compare_error_rules(
    data: Curves,
    quantity: str,
    rules: Sequence[str] = ERROR_RULES,
    *,
    p0: Mapping[str, float] | None = None,
    fix: Mapping[str, float] | None = None,
    phi_window: tuple[float, float] | None = None,
    n_boot: int = 100,
    seed=0,
    _stacklevel: int = 2,
) -> dict[str, CollapseFit]:
    """One collapse fit (as :func:`fit_collapse`), its errors by each of ``rules``:
    {rule: CollapseFit}. The fitted values are shared; only the errors differ. Used by
    ``scripts/calibrate_collapse.py`` to measure the coverage of every rule on one fit."""
    rules = _check_rules(rules)
    _check_quantity(quantity)
    curves = _prepare(data)
    if phi_window is not None:
        lo, hi = (float(v) for v in phi_window)
        if not lo < hi:
            raise ValueError(f"phi_window must satisfy lo < hi, got {phi_window!r}")
        cut = []
        for L, phi, v, e in curves:
            m = (phi >= lo) & (phi <= hi)
            if m.sum() < 2:
                raise ValueError(
                    f"phi_window must keep at least 2 points for every L (L={L:g} has {m.sum()})"
                )
            cut.append((L, phi[m], v[m], e[m]))
        curves = cut
    fixed_vals = {} if fix is None else {k: float(v) for k, v in fix.items()}
    for k in fixed_vals:
        if k not in _PARAMS:
            raise ValueError(f"fix keys must be among {_PARAMS}, got {k!r}")
    if quantity == "correlation_length":
        fixed_vals.setdefault("ratio", 1.0)
    if "nu" in fixed_vals and not fixed_vals["nu"] > 0:
        raise ValueError(f"nu must be > 0, got {fixed_vals['nu']}")
    start = _initial_guess(curves, quantity)
    if p0 is not None:
        for k, v in p0.items():
            if k not in _PARAMS:
                raise ValueError(f"p0 keys must be among {_PARAMS}, got {k!r}")
            start[k] = float(v)
    if not start["nu"] > 0:
        raise ValueError(f"p0['nu'] must be > 0, got {start['nu']}")
    phis = np.concatenate([c[1] for c in curves])
    if not phis.min() <= start["phi_c"] <= phis.max():
        raise ValueError(
            f"p0['phi_c'] must lie within the data range [{phis.min():.5f}, {phis.max():.5f}]"
        )
    free = tuple(k for k in _PARAMS if k not in fixed_vals)
    if not free:
        raise ValueError("at least one parameter must be free")
    _, _, S_n = _objective_factory(curves, quantity, free, fixed_vals)
    z0 = np.array([math.log(start[k]) if k == "nu" else start[k] for k in free])
    starts, min_terms = _global_starts(S_n, free, z0, phis)
    params_of, S_of, _ = _objective_factory(curves, quantity, free, fixed_vals, min_terms)
    span = float(phis.max() - phis.min())
    scales = np.array(
        [
            {"phi_c": 0.1 * span, "nu": 0.2, "ratio": 0.1 * max(abs(start["ratio"]), 0.2)}[k]
            for k in free
        ]
    )
    # global stage then local refinement from the best grid points and the given start: the answer
    # does not depend on p0 (tests/test_scaling.py starts from several points)
    res = None
    for z_start in starts:
        r = _minimise(S_of, z_start, scales)
        if res is None or r.fun < res.fun - 1e-12:
            res = r
    best = params_of(res.x)
    edge = []
    if "phi_c" in free and min(best["phi_c"] - phis.min(), phis.max() - best["phi_c"]) < 0.05 * span:
        edge.append(f"phi_c = {best['phi_c']:.5f} at or beyond the edge of the phi window "
                    f"[{phis.min():.5f}, {phis.max():.5f}]")
    if "nu" in free and not 0.06 < best["nu"] < 19.0:
        edge.append(f"nu = {best['nu']:.4g} at its bound (0.05, 20)")
    if edge:
        import warnings

        warnings.warn("fit_collapse: " + "; ".join(edge) + ": widen the window or fix the parameter",
                      RuntimeWarning, stacklevel=_stacklevel)
    pk = _pack(curves)
    S_min, n_terms = _quality(pk, quantity, best["phi_c"], best["nu"], best["ratio"])

    # errors in the natural parameters (phi_c, nu, ratio)
    def S_nat(vals):
        p = dict(fixed_vals)
        p.update(dict(zip(free, vals)))
        if not (0.05 < p["nu"] < 20.0):
            return 1e12
        S, n = _quality(pk, quantity, p["phi_c"], p["nu"], p["ratio"])
        return S if n > 0 else 1e12

    x_best = np.array([best[k] for k in free])
    nat_scales = np.array(
        [
            {
                "phi_c": 1e-3 * max(span, 1e-6),
                "nu": 1e-3 * best["nu"],
                "ratio": 1e-3 * max(abs(best["ratio"]), 0.1),
            }[k]
            for k in free
        ]
    )
    out = {}
    for error_rule in rules:
        if error_rule == "curvature":
            cov_free = _curvature_cov(S_nat, x_best, S_min, n_terms, nat_scales)
        elif error_rule == "smin+1":
            cov_free = np.diag(
                [
                    _smin1_halfwidth(S_nat, x_best, S_min, i, nat_scales[i]) ** 2
                    for i in range(len(free))
                ]
            )
        else:
            cov_free = _bootstrap_cov(
                curves, quantity, free, fixed_vals, res.x, scales, n_boot, _rng(seed), S_min
            )
        cov = np.zeros((3, 3))
        ii = [_PARAMS.index(k) for k in free]
        cov[np.ix_(ii, ii)] = cov_free
        err = np.sqrt(np.maximum(np.diag(cov), 0.0))
        err = np.where(np.isnan(np.diag(cov)), np.nan, err)
        out[error_rule] = CollapseFit(
            phi_c=float(best["phi_c"]),
            phi_c_err=float(err[0]),
            nu=float(best["nu"]),
            nu_err=float(err[1]),
            ratio=float(best["ratio"]),
            ratio_err=float(err[2]),
            quality=float(S_min),
            n_terms=int(n_terms),
            cov=cov,
            error_rule=error_rule,
            quantity=quantity,
            fixed=tuple(k for k in _PARAMS if k in fixed_vals),
            success=bool(res.success),
        )
    return out


def _step_to_rise(S, x, S_min, i, h0, target) -> float:
    """Step along parameter i (both ways, averaged) at which S rises by ``target``."""
    h = h0
    e = np.zeros_like(x)
    e[i] = 1.0
    for _ in range(60):
        rise = 0.5 * (S(x + h * e) + S(x - h * e)) - S_min
        if rise >= target:
            return h
        h *= 2.0
    return h


def _quad_hessian(S, x, T, U) -> np.ndarray:
    """Hessian (in u) of a quadratic surface fitted to S(x + T u) over the design U."""
    k = x.size
    vals = np.array([S(x + T @ u) for u in U])
    iu = np.triu_indices(k)
    quad = np.stack([U[:, a] * U[:, b] * (0.5 if a == b else 1.0) for a, b in zip(*iu)], axis=1)
    X = np.hstack([np.ones((U.shape[0], 1)), U, quad])
    coef, *_ = np.linalg.lstsq(X, vals, rcond=None)
    H = np.zeros((k, k))
    H[iu] = coef[1 + k :]
    return H + H.T - np.diag(np.diag(H))


def _curvature_cov(S, x, S_min, n_terms, h0) -> np.ndarray:
    """cov = 2 H⁻¹/𝒩 · max(S_min, 1) from quadratic surfaces fitted to S around x.

    The first design uses per-parameter steps where S rises by ~2/𝒩; two more passes use
    a cloud aligned with the current covariance (±2.25 σ), which follows the tilted,
    flat valleys typical of collapse fits (φ_c against β/ν).
    """
    k = x.size
    scale = max(S_min, 1.0)
    target = 2.0 * scale / n_terms
    h = np.array([_step_to_rise(S, x, S_min, i, h0[i], target) for i in range(k)])
    rng = np.random.default_rng(12345)  # fixed design: deterministic errors
    U = rng.uniform(-1.5, 1.5, size=(max(40, 12 * k * k), k))
    U = np.vstack([U, np.eye(k), -np.eye(k)])
    T = np.diag(h)
    cov = None
    for _ in range(3):
        H = _quad_hessian(S, x, T, U)
        w = np.linalg.eigvalsh(H)
        if np.any(w <= 0):
            if cov is not None:
                break
            d = np.diag(H)
            cov_u = np.diag(
                np.where(d > 0, 2.0 / np.where(d > 0, d, 1.0) / n_terms * scale, np.nan)
            )
            return T @ cov_u @ T.T
        cov = T @ (2.0 * np.linalg.inv(H) / n_terms * scale) @ T.T
        T = 1.5 * np.linalg.cholesky(cov + 1e-300 * np.eye(k))
    return cov


def _smin1_bounds(S, x, S_min, i, h0, level: float = 1.0) -> tuple[float, float]:
    """Distances (down, up) from x along parameter i (others fixed) to the first point where S
    reaches S_min + ``level``; NaN where S stays below it out to 1e6·h0."""
    e = np.zeros_like(x)
    e[i] = 1.0
    widths = []
    for sgn in (-1.0, 1.0):

        def f(d, sgn=sgn):
            return S(x + sgn * d * e) - (S_min + level)

        h = h0
        while f(h) < 0 and h < 1e6 * h0:
            h *= 2.0
        if f(h) < 0:
            widths.append(float("nan"))
            continue
        widths.append(brentq(f, 0.0, h, xtol=1e-10 * max(h, 1e-12)) if f(0.0) < 0 else 0.0)
    return widths[0], widths[1]


def _smin1_halfwidth(S, x, S_min, i, h0) -> float:
    return 0.5 * sum(_smin1_bounds(S, x, S_min, i, h0))


def smin1_interval(
    data: Curves,
    fit: CollapseFit,
    param: str,
    *,
    phi_window: tuple[float, float] | None = None,
    level: float = 1.0,
) -> tuple[float, float]:
    """(lo, hi): the range of ``param`` around ``fit``'s optimum where S <= S_min + ``level``,
    the other parameters held at their fitted values (Houdayer-Hartmann's width of the minimum; the
    ``"smin+1"`` error is half its length). ``data`` and ``phi_window`` as given to the fit.
    Over-covers strongly (see :func:`fit_collapse`): S is a χ² per term, so S_min + 1 is a χ²
    rise of 𝒩."""
    if param not in _PARAMS or param in fit.fixed:
        raise ValueError(f"param must be a free parameter of the fit, got {param!r}")
    if not level > 0:
        raise ValueError(f"level must be > 0, got {level}")
    curves = _prepare(data)
    if phi_window is not None:
        lo_w, hi_w = (float(v) for v in phi_window)
        curves = [
            (L, ph[(ph >= lo_w) & (ph <= hi_w)], v[(ph >= lo_w) & (ph <= hi_w)],
             e[(ph >= lo_w) & (ph <= hi_w)])
            for L, ph, v, e in curves
        ]
    pk = _pack(curves)
    best = {"phi_c": fit.phi_c, "nu": fit.nu, "ratio": fit.ratio}

    def S_1(v):
        p = dict(best)
        p[param] = float(v[0])
        if not (0.05 < p["nu"] < 20.0):
            return 1e12
        S, n = _quality(pk, fit.quantity, p["phi_c"], p["nu"], p["ratio"])
        return S if n > 0 else 1e12

    x = np.array([best[param]])
    span = float(max(c[1].max() for c in curves) - min(c[1].min() for c in curves))
    h0 = {"phi_c": 1e-3 * max(span, 1e-6), "nu": 1e-3 * fit.nu,
          "ratio": 1e-3 * max(abs(fit.ratio), 0.1)}[param]
    S_min = S_1(x)
    down, up = _smin1_bounds(S_1, x, S_min, 0, h0, level)
    return float(x[0] - down), float(x[0] + up)


def _bootstrap_cov(curves, quantity, free, fixed_vals, z_best, scales, n_boot, rng, S_min: float = 1.0) -> np.ndarray:
    """Parametric bootstrap: value* ~ N(value, value_err), every replica refitted from scratch (the global
    grid stage, then local refinements from its best points and from the original optimum: a local search
    started at the optimum alone stays near it and under-states the spread), cov × max(S_min, 1) as for
    the curvature rule (the collapse's excess scatter)."""
    n_boot = _check_int("n_boot", n_boot, 2)
    reps = []
    for _ in range(n_boot):
        cb = [(L, phi, v + e * rng.standard_normal(v.shape), e) for L, phi, v, e in curves]
        _, _, S_n = _objective_factory(cb, quantity, free, fixed_vals)
        phis = np.concatenate([c[1] for c in cb])
        starts, min_terms = _global_starts(S_n, free, z_best, phis)
        params_of, S_of, _ = _objective_factory(cb, quantity, free, fixed_vals, min_terms)
        r = None
        for z in starts:
            rz = _minimise(S_of, z, scales, restarts=2, xatol=1e-6)
            if r is None or rz.fun < r.fun - 1e-12:
                r = rz
        p = params_of(r.x)
        reps.append([p[k] for k in free])
    return np.atleast_2d(np.cov(np.array(reps).T)) * max(float(S_min), 1.0)


# --------------------------------------------------------------------------------------
# φ_c(L) extrapolation


class PhiCExtrapolation(NamedTuple):
    """φ_c(L) = φ_c∞ + c L^{−1/ν} (ν fixed: ``nu_err`` = 0)."""

    phi_c_inf: float
    phi_c_inf_err: float
    c: float
    c_err: float
    nu: float
    nu_err: float
    chi2_red: float


def extrapolate_phi_c(
    L, phi_c_L, phi_c_err=None, *, nu: float | None = None, nu0: float = 1.0
) -> PhiCExtrapolation:
    """Fit φ_c(L) = φ_c∞ + c L^{−1/ν}; ν fixed if given (linear, >= 2 sizes), else free
    (>= 3 sizes, starting at ``nu0``). Errors absolute when ``phi_c_err`` is given."""
    L = _as_1d("L", L, min_len=2)
    y = _as_1d("phi_c_L", phi_c_L)
    if y.shape != L.shape:
        raise ValueError(
            f"L and phi_c_L must have equal lengths, got {L.shape[0]} and {y.shape[0]}"
        )
    if np.any(L <= 0):
        raise ValueError("L must be > 0")
    e = None if phi_c_err is None else _as_1d("phi_c_err", phi_c_err)
    if e is not None and (e.shape != L.shape or np.any(e <= 0)):
        raise ValueError("phi_c_err must have the length of L and be > 0")
    if nu is not None:
        if not nu > 0:
            raise ValueError(f"nu must be > 0, got {nu}")

        def f(LL, a, c):
            return a + c * LL ** (-1.0 / nu)

        p0 = [y[np.argmax(L)], 0.0]
    else:
        if L.shape[0] < 3:
            raise ValueError("a free nu needs at least 3 system sizes")

        def f(LL, a, c, n):
            return a + c * LL ** (-1.0 / n)

        p0 = [y[np.argmax(L)], 0.0, nu0]
    dof = L.shape[0] - len(p0)
    try:
        popt, pcov = curve_fit(f, L, y, p0=p0, sigma=e, absolute_sigma=e is not None, maxfev=20000)
    except RuntimeError as exc:
        raise ValueError(f"phi_c(L) fit failed: {exc}") from None
    r = (y - f(L, *popt)) / (1.0 if e is None else e)
    chi2r = float(np.sum(r * r) / dof) if dof > 0 else float("nan")
    err = (
        np.sqrt(np.maximum(np.diag(pcov), 0.0))
        if np.all(np.isfinite(pcov))
        else np.full(len(p0), np.nan)
    )
    nu_v, nu_e = (float(nu), 0.0) if nu is not None else (float(popt[2]), float(err[2]))
    return PhiCExtrapolation(
        float(popt[0]), float(err[0]), float(popt[1]), float(err[1]), nu_v, nu_e, chi2r
    )


# the exactly solved test system lives in analysis.percolation (re-exported here for existing callers)
from .percolation import site_percolation_dataset, site_percolation_order  # noqa: E402
