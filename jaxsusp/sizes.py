"""Particle-size distributions of the paper (Section II, Eqs. 10-12, Table II).

Moments are number-weighted population moments (paper Eqs. 10-12)::

    <a> = (1/N) Σ a_i,   s.d. = ((1/N) Σ a_i² − <a>²)^{1/2},
    s   = ((1/N) Σ (a_i − <a>)³) / s.d.³,          α = s.d./<a>.

Samplers return radii whose *realised* moments equal the targets (to ~1e-12):
stratified quantile sampling of the target distribution, followed by a small
monotone polynomial correction (see :func:`_match_moments`). Radii are in the
units of Table II (see docs/conventions.md).

Truncation (paper ambiguity A4). A truncated normal is cut at μ ± c σ of the
underlying normal (``width`` = c, default 2.5) on the side that is kept
wider; for a non-zero skewness target the other bound is solved for. A
truncated log-normal keeps its natural lower bound 0 and is cut above at b;
(μ, σ, b) are solved to reproduce (mean, s.d., skewness). The paper's row
(1.197, 0.448, 0.694) has untruncated skewness 1.175 and needs b ≈ 2.61 (μ ≈ 0.129, σ ≈ 0.402).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize, special, stats

from ._validation import check_finite, check_n, check_positive, check_positive_array
from .presets import MOMENT_NAME_FORMS, PRESETS, TABLE_II, PresetSpec, describe, preset_spec, preset_table  # noqa: F401  (re-exported)

__all__ = [
    "moments",
    "polydispersity",
    "equivalent_bidisperse",
    "bidisperse_radii",
    "TruncatedNormal",
    "TruncatedLogNormal",
    "truncated_normal",
    "truncated_lognormal",
    "sample",
    "preset",
    "preset_spec",
    "check_sizes",
    "PRESETS",
    "MOMENT_NAME_FORMS",
    "describe",
    "preset_table",
    "TABLE_II",
]


def moments(radii) -> tuple[float, float, float]:
    """(mean, s.d., skewness) of ``radii`` as paper Eqs. 10-12 (population moments)."""
    a = check_positive_array("radii", radii, min_len=2)
    mean = float(np.mean(a))
    d = a - mean
    sd = float(np.sqrt(np.mean(d**2)))
    skew = float(np.mean(d**3) / sd**3) if sd > 0 else 0.0
    return mean, sd, skew


def polydispersity(radii) -> float:
    """Polydispersity index α = s.d./<a>."""
    mean, sd, _ = moments(radii)
    return sd / mean


def _check_targets(mean, sd, skewness, sd_required=True):
    mean = check_positive("mean", mean)
    sd = check_positive("sd", sd) if sd_required else check_finite("sd", sd)
    skewness = check_finite("skewness", skewness)
    return mean, sd, skewness


def equivalent_bidisperse(mean: float, sd: float, skewness: float) -> tuple[float, float, float]:
    """Bidisperse radii (a_small, a_large, p_large) with the given mean, s.d. and skewness.

    Closed form: for a two-point distribution with number fraction p of large
    particles, skewness s = (1 − 2p)/√(p(1−p)), hence
    p = (1 − s/√(4 + s²))/2, Δ = a_l − a_s = sd/√(p(1−p)), a_s = mean − pΔ.
    """
    mean, sd, s = _check_targets(mean, sd, skewness)
    p = 0.5 * (1.0 - s / math.sqrt(4.0 + s * s))
    delta = sd / math.sqrt(p * (1.0 - p))
    a_s = mean - p * delta
    a_l = a_s + delta
    if a_s <= 0:
        raise ValueError(
            f"equivalent_bidisperse: targets (mean={mean}, sd={sd}, skewness={s}) give a "
            f"non-positive small radius a_small={a_s:.4g}; need mean > p*sd/sqrt(p(1-p))"
        )
    return a_s, a_l, p


def bidisperse_radii(mean: float, sd: float, skewness: float, n: int, seed: int = 0) -> np.ndarray:
    """N radii of the statistically equivalent bidisperse system, in random order.

    The number of large particles is round(p N); a_s and a_l are then re-solved
    for that realised fraction so that mean and s.d. are exact (the skewness
    differs from the target only through the rounding of pN).
    """
    n = check_n(n)
    a_s, a_l, p = equivalent_bidisperse(mean, sd, skewness)
    n_large = int(round(p * n))
    n_large = min(max(n_large, 1), n - 1)
    q = n_large / n
    delta = sd / math.sqrt(q * (1.0 - q))
    a_s = mean - q * delta
    if a_s <= 0:
        raise ValueError(f"n={n} too small to realise the bidisperse targets with positive radii")
    a = np.full(n, a_s)
    a[:n_large] = a_s + delta
    rng = np.random.default_rng(seed)
    rng.shuffle(a)
    return a


# ---------------------------------------------------------------------------
# Truncated normal
# ---------------------------------------------------------------------------


def _std_trunc_normal_moments(alpha: float, beta: float) -> tuple[float, float, float]:
    """(mean, sd, skewness) of the standard normal truncated to [alpha, beta]."""
    m, v, s = stats.truncnorm.stats(alpha, beta, moments="mvs")
    return float(m), float(math.sqrt(v)), float(s)


@dataclass(frozen=True)
class TruncatedNormal:
    """Normal(mu, sigma) truncated to [lower, upper] (radii units)."""

    mu: float
    sigma: float
    lower: float
    upper: float

    def ppf(self, q):
        a = (self.lower - self.mu) / self.sigma
        b = (self.upper - self.mu) / self.sigma
        return stats.truncnorm.ppf(q, a, b, loc=self.mu, scale=self.sigma)

    def moments(self) -> tuple[float, float, float]:
        a = (self.lower - self.mu) / self.sigma
        b = (self.upper - self.mu) / self.sigma
        m, sd, s = _std_trunc_normal_moments(a, b)
        return self.mu + self.sigma * m, self.sigma * sd, s


def truncated_normal(mean: float, sd: float, skewness: float = 0.0, width: float = 2.5) -> TruncatedNormal:
    """Truncated normal with the requested (mean, s.d., skewness).

    The wider side is cut at ``width`` underlying standard deviations; for
    skewness ≠ 0 the other cut is solved for (a positive skewness needs the
    lower tail cut closer). Raises ``ValueError`` if the targets cannot be
    reached or the support would include non-positive radii.
    """
    mean, sd, s = _check_targets(mean, sd, skewness)
    width = check_positive("width", width)
    if width < 0.5 or width > 8:
        raise ValueError(f"width must be in [0.5, 8] standard deviations, got {width}")
    if s == 0.0:
        alpha, beta = -width, width
    else:
        sign = 1.0 if s > 0 else -1.0
        # cut the tail opposite to the skew at z = -sign*t, the other at sign*width

        def f(t):
            a, b = (-t, width) if sign > 0 else (-width, t)
            return _std_trunc_normal_moments(a, b)[2] - s

        t_lo, t_hi = 1e-3, width
        if f(t_lo) * f(t_hi) > 0:
            _, _, s_max = _std_trunc_normal_moments(*((-t_lo, width) if sign > 0 else (-width, t_lo)))
            raise ValueError(
                f"skewness={s} is not reachable by a normal truncated at width={width} "
                f"(|skewness| must be < {abs(s_max):.3f}); use the log-normal family"
            )
        t = optimize.brentq(f, t_lo, t_hi, xtol=1e-14)
        alpha, beta = (-t, width) if sign > 0 else (-width, t)
    m_std, sd_std, _ = _std_trunc_normal_moments(alpha, beta)
    sigma = sd / sd_std
    mu = mean - sigma * m_std
    lower, upper = mu + alpha * sigma, mu + beta * sigma
    if lower <= 0:
        raise ValueError(
            f"truncated normal (mean={mean}, sd={sd}, width={width}) would include non-positive "
            f"radii (lower cut {lower:.4g}); reduce width or sd (need sd/mean below ~1/width)"
        )
    return TruncatedNormal(mu=mu, sigma=sigma, lower=lower, upper=upper)


# ---------------------------------------------------------------------------
# Truncated log-normal
# ---------------------------------------------------------------------------


def _lognormal_raw_moment(k: int, mu: float, sigma: float, zb: float) -> float:
    """E[a^k] for a = exp(X), X ~ N(mu, sigma²) conditioned on (X − mu)/sigma < zb."""
    log_ratio = special.log_ndtr(zb - k * sigma) - special.log_ndtr(zb)
    return math.exp(k * mu + 0.5 * k * k * sigma * sigma + log_ratio)


def _lognormal_shape(sigma: float, zb: float) -> tuple[float, float]:
    """(CV, skewness) of the upper-truncated log-normal (independent of mu)."""
    m1, m2, m3 = (_lognormal_raw_moment(k, 0.0, sigma, zb) for k in (1, 2, 3))
    var = m2 - m1 * m1
    sd = math.sqrt(max(var, 1e-300))
    mu3 = m3 - 3 * m1 * m2 + 2 * m1**3
    return sd / m1, mu3 / sd**3


@dataclass(frozen=True)
class TruncatedLogNormal:
    """a = exp(X), X ~ Normal(mu, sigma²), truncated to (0, upper] (radii units)."""

    mu: float
    sigma: float
    upper: float

    @property
    def zb(self) -> float:
        return (math.log(self.upper) - self.mu) / self.sigma

    def ppf(self, q):
        q = np.asarray(q, dtype=float)
        return np.exp(self.mu + self.sigma * special.ndtri(q * special.ndtr(self.zb)))

    def moments(self) -> tuple[float, float, float]:
        m1, m2, m3 = (_lognormal_raw_moment(k, self.mu, self.sigma, self.zb) for k in (1, 2, 3))
        var = m2 - m1 * m1
        sd = math.sqrt(var)
        return m1, sd, (m3 - 3 * m1 * m2 + 2 * m1**3) / sd**3


def untruncated_lognormal_skewness(mean: float, sd: float) -> float:
    """Skewness of the log-normal with this mean and s.d.: (cv² + 3) cv."""
    cv = sd / mean
    return (cv * cv + 3.0) * cv


def truncated_lognormal(mean: float, sd: float, skewness: float) -> TruncatedLogNormal:
    """Upper-truncated log-normal reproducing (mean, s.d., skewness).

    Upper truncation can only lower the skewness, so the target must lie below
    the untruncated value (cv² + 3)cv and above the small-sigma limit.
    """
    mean, sd, s = _check_targets(mean, sd, skewness)
    cv = sd / mean
    s_full = untruncated_lognormal_skewness(mean, sd)
    if s >= s_full:
        if abs(s - s_full) < 1e-9:
            sigma = math.sqrt(math.log1p(cv * cv))
            mu = math.log(mean) - 0.5 * sigma * sigma
            return TruncatedLogNormal(mu=mu, sigma=sigma, upper=math.inf)
        raise ValueError(
            f"skewness={s} too large for a log-normal with mean={mean}, sd={sd}: an upper "
            f"truncation can only reduce it below the untruncated {s_full:.4f}"
        )

    def resid(p):
        log_sigma, zb = p
        c, g = _lognormal_shape(math.exp(log_sigma), zb)
        return [math.log(c / cv), g - s]

    best = None
    for zb0 in (1.0, 1.5, 2.0, 3.0):
        sol = optimize.least_squares(
            resid, x0=[math.log(math.sqrt(math.log1p(cv * cv))) + 0.3, zb0], method="lm", xtol=1e-15, ftol=1e-15
        )
        if best is None or sol.cost < best.cost:
            best = sol
    if best.cost > 1e-20:
        raise ValueError(
            f"no upper-truncated log-normal reproduces (mean={mean}, sd={sd}, skewness={s}); "
            f"skewness must lie in roughly (0, {s_full:.4f})"
        )
    sigma, zb = math.exp(best.x[0]), float(best.x[1])
    m1_unit = _lognormal_raw_moment(1, 0.0, sigma, zb)
    mu = math.log(mean / m1_unit)
    return TruncatedLogNormal(mu=mu, sigma=sigma, upper=math.exp(mu + sigma * zb))


# ---------------------------------------------------------------------------
# Finite-N realisations
# ---------------------------------------------------------------------------


def _match_moments(a: np.ndarray, mean: float, sd: float, skewness: float) -> np.ndarray:
    """Monotone correction a → mean + sd·z(c), z = standardise(u + c(u² − 1)), u = standardise(a).

    c is solved so that the skewness is exact; mean and s.d. are exact by the
    affine standardisation. |c| stays O(1/N) for quantile samples, so the
    shape of the distribution is untouched at that order.
    """
    u = (a - a.mean()) / a.std()

    def z_of(c):
        w = u + c * (u * u - 1.0)
        return (w - w.mean()) / w.std()

    def skew_err(c):
        z = z_of(c)
        return float(np.mean(z**3)) - skewness

    c = 0.0
    if abs(skew_err(0.0)) > 1e-13:
        try:
            c = optimize.brentq(skew_err, -0.2, 0.2, xtol=1e-15)
        except ValueError:
            c = 0.0
    z = z_of(c)
    # keep the map monotone on the sample (derivative 1 + 2cu > 0)
    if np.any(1.0 + 2.0 * c * u <= 0):
        z = u
    return mean + sd * z


def sample(dist, n: int, seed: int = 0, match_moments: bool = True) -> np.ndarray:
    """N radii from ``dist`` (a distribution with ``ppf`` and ``moments``) by stratified sampling.

    One uniform draw per stratum [(k)/N, (k+1)/N), mapped by the quantile
    function, shuffled; seeded and reproducible. With ``match_moments`` the
    realised (mean, s.d., skewness) are corrected to the distribution's exact
    moments (see :func:`_match_moments`).
    """
    n = check_n(n)
    rng = np.random.default_rng(seed)
    q = (np.arange(n) + rng.uniform(size=n)) / n
    a = np.asarray(dist.ppf(q), dtype=np.float64)
    if match_moments:
        a = _match_moments(a, *dist.moments())
    rng.shuffle(a)
    if np.any(a <= 0) or not np.all(np.isfinite(a)):
        raise ValueError("sampling produced non-positive radii; the target distribution is too wide")
    return a


# ---------------------------------------------------------------------------
# Presets: Table II and the equivalent bidisperse twins
# ---------------------------------------------------------------------------

@functools.lru_cache(maxsize=256)
def _distribution(name: str):
    spec = preset_spec(name)
    if spec.family == "bidisperse":
        return spec, equivalent_bidisperse(spec.mean, spec.sd, spec.skewness)
    if spec.family == "normal":
        return spec, truncated_normal(spec.mean, spec.sd, spec.skewness)
    return spec, truncated_lognormal(spec.mean, spec.sd, spec.skewness)


def check_sizes(name: str) -> PresetSpec:
    """The spec of a size name (a preset or a name by moments, :data:`jaxsusp.presets.MOMENT_NAME_FORMS`),
    after checking that its moments are reachable by its family: a clear ``ValueError`` naming the sizes
    and the limit, where sampling would fail later."""
    if not isinstance(name, str):
        raise ValueError(f"sizes must be a string (a preset name or a name by moments), got {type(name).__name__}")
    try:
        return _distribution(name)[0]
    except ValueError as e:
        msg = str(e)
        raise ValueError(msg if msg.startswith(("unknown sizes", "sizes ")) else f"sizes {name!r}: {msg}") from None


def preset(name: str, n: int, seed: int = 0) -> np.ndarray:
    """N radii for a Table II row (e.g. ``"normal-0.2"``), its twin (``"bidisperse-normal-0.2"``) or a size
    name by moments (``"normal-m1.5-sd0.35"``, :data:`jaxsusp.presets.MOMENT_NAME_FORMS`)."""
    spec = check_sizes(name)
    n = check_n(n)
    if spec.family == "bidisperse":
        return bidisperse_radii(spec.mean, spec.sd, spec.skewness, n, seed)
    return sample(_distribution(name)[1], n, seed)
