import math

import numpy as np
import pytest
from scipy import integrate, stats

from jaxsusp import sizes


def _quad_moments(pdf, lo, hi):
    """(mean, sd, skewness) of a density by adaptive quadrature: independent oracle."""
    z = integrate.quad(pdf, lo, hi, limit=200)[0]
    m = [integrate.quad(lambda a: a**k * pdf(a), lo, hi, limit=200)[0] / z for k in (1, 2, 3)]
    var = m[1] - m[0] ** 2
    return m[0], math.sqrt(var), (m[2] - 3 * m[0] * m[1] + 2 * m[0] ** 3) / var**1.5


def test_moments_match_scipy_population_definitions():
    a = np.random.default_rng(1).gamma(3.0, 0.5, size=777)
    mean, sd, s = sizes.moments(a)
    assert mean == pytest.approx(np.mean(a), rel=1e-14)
    assert sd == pytest.approx(np.std(a, ddof=0), rel=1e-14)
    assert s == pytest.approx(stats.skew(a, bias=True), rel=1e-12)
    assert sizes.polydispersity(a) == pytest.approx(np.std(a) / np.mean(a), rel=1e-14)


def test_equivalent_bidisperse_reproduces_moments_and_paper_values():
    # the paper's log-normal row (Table II) and the twin values issue 1 quoted (the paper's source prints none)
    a_s, a_l, p = sizes.equivalent_bidisperse(1.197, 0.448, 0.694)
    assert (a_s, a_l, p) == pytest.approx((0.878, 1.827, 0.336), abs=1e-3)
    for mean, sd, s in [(1.5, 0.2, 0.0), (1.197, 0.448, 0.694), (2.0, 0.3, -0.8), (1.0, 0.1, 2.5)]:
        a_s, a_l, p = sizes.equivalent_bidisperse(mean, sd, s)
        # moments of the two-point distribution from their definitions
        m = (1 - p) * a_s + p * a_l
        var = (1 - p) * (a_s - m) ** 2 + p * (a_l - m) ** 2
        m3 = (1 - p) * (a_s - m) ** 3 + p * (a_l - m) ** 3
        assert m == pytest.approx(mean, rel=1e-12)
        assert math.sqrt(var) == pytest.approx(sd, rel=1e-12)
        assert m3 / var**1.5 == pytest.approx(s, abs=1e-12)
        assert a_s < a_l
    assert sizes.equivalent_bidisperse(1.5, 0.2, 0.0)[2] == pytest.approx(0.5)


@pytest.mark.parametrize("mean,sd,skew", [(1.5, 0.108, 0.0), (1.5, 0.48, 0.0), (1.5, 0.2, 0.3), (1.5, 0.2, -0.4)])
def test_truncated_normal_moments_by_quadrature(mean, sd, skew):
    d = sizes.truncated_normal(mean, sd, skew)
    pdf = lambda a: math.exp(-0.5 * ((a - d.mu) / d.sigma) ** 2)  # noqa: E731
    got = _quad_moments(pdf, d.lower, d.upper)
    assert got == pytest.approx((mean, sd, skew), abs=1e-8)
    assert d.lower > 0


def test_truncated_lognormal_paper_row_by_quadrature():
    mean, sd, skew = 1.197, 0.448, 0.694
    # untruncated log-normal with this mean and sd is far more skewed
    assert sizes.untruncated_lognormal_skewness(mean, sd) == pytest.approx(1.175, abs=1e-3)
    d = sizes.truncated_lognormal(mean, sd, skew)
    assert np.isfinite(d.upper)
    pdf = lambda a: math.exp(-0.5 * ((math.log(a) - d.mu) / d.sigma) ** 2) / a  # noqa: E731
    got = _quad_moments(pdf, 1e-12, d.upper)
    assert got == pytest.approx((mean, sd, skew), abs=1e-8)
    # the quantile function is the inverse of the truncated CDF
    q = np.array([0.01, 0.3, 0.5, 0.9, 0.999])
    a = d.ppf(q)
    cdf = stats.lognorm.cdf(a, d.sigma, scale=math.exp(d.mu)) / stats.lognorm.cdf(d.upper, d.sigma, scale=math.exp(d.mu))
    assert cdf == pytest.approx(q, abs=1e-12)


@pytest.mark.parametrize("name", sizes.PRESETS)
@pytest.mark.parametrize("n", [100, 1000, 8000])
def test_presets_realised_moments_within_half_percent(name, n):
    spec = sizes.preset_spec(name)
    a = sizes.preset(name, n, seed=3)
    assert a.shape == (n,)
    assert np.all(a > 0)
    mean, sd, s = sizes.moments(a)
    assert abs(mean / spec.mean - 1) < 5e-3
    assert abs(sd / spec.sd - 1) < 5e-3
    if spec.family == "bidisperse":
        assert len(np.unique(np.round(a, 12))) == 2
        # a two-point skewness is fixed by the realised fraction q = round(pN)/N
        q = np.mean(a > spec.mean)
        assert s == pytest.approx((1 - 2 * q) / np.sqrt(q * (1 - q)), abs=1e-9)
        if n < 1000:
            return
    # skewness: relative 0.5 % of the target, or 0.005 absolute when the target is 0
    assert abs(s - spec.skewness) < max(5e-3 * abs(spec.skewness), 5e-3)


def test_sampling_is_seeded_and_follows_the_distribution():
    d = sizes.truncated_lognormal(1.197, 0.448, 0.694)
    a1 = sizes.sample(d, 2000, seed=11)
    a2 = sizes.sample(d, 2000, seed=11)
    a3 = sizes.sample(d, 2000, seed=12)
    np.testing.assert_array_equal(a1, a2)
    assert not np.array_equal(a1, a3)
    # Kolmogorov-Smirnov against the truncated CDF (independent of ppf)
    c = stats.lognorm.cdf(d.upper, d.sigma, scale=math.exp(d.mu))
    ks = stats.kstest(a1, lambda x: np.minimum(stats.lognorm.cdf(x, d.sigma, scale=math.exp(d.mu)) / c, 1.0))
    assert ks.statistic < 0.01  # stratified sampling: far tighter than i.i.d. (~0.03)
    assert a1.max() <= d.upper * (1 + 1e-3)


def test_preset_names_and_twins():
    assert len(sizes.PRESETS) == 12
    for name in sizes.TABLE_II:
        assert f"bidisperse-{name}" in sizes.PRESETS
        twin = sizes.preset(f"bidisperse-{name}", 1000)
        poly = sizes.preset(name, 1000)
        assert sizes.moments(twin)[:2] == pytest.approx(sizes.moments(poly)[:2], rel=1e-9)
    assert sizes.preset_spec("normal-0.2").alpha == pytest.approx(0.2 / 1.5)


@pytest.mark.parametrize(
    "call,match",
    [
        (lambda: sizes.moments([1.0, -1.0]), "radii"),
        (lambda: sizes.moments([1.0, 0.0]), "radii"),
        (lambda: sizes.moments([1.0, float("nan")]), "radii"),
        (lambda: sizes.truncated_normal(1.5, 0.0), "sd"),
        (lambda: sizes.truncated_normal(1.5, -0.1), "sd"),
        (lambda: sizes.truncated_normal(float("nan"), 0.1), "mean"),
        (lambda: sizes.truncated_normal(1.5, 0.9), "non-positive"),
        (lambda: sizes.truncated_normal(1.5, 0.2, 3.0), "skewness"),
        (lambda: sizes.truncated_lognormal(1.197, 0.448, 1.5), "skewness"),
        (lambda: sizes.equivalent_bidisperse(1.0, 2.0, 0.0), "non-positive"),
        (lambda: sizes.preset("nope", 10), "unknown sizes"),
        (lambda: sizes.preset("normal-m1.5", 10), "unknown sizes"),
        (lambda: sizes.preset("normal-m1.5-sd0.2-k3", 10), "unknown sizes"),
        (lambda: sizes.preset("normal-m0-sd0.2", 10), "mean"),
        (lambda: sizes.preset("normal-m1.5-sd0", 10), "s.d."),
        (lambda: sizes.preset("normal-m1.5-sd0.7", 10), "sizes 'normal-m1.5-sd0.7'.*non-positive"),
        (lambda: sizes.preset("normal-m1.5-sd0.2-s3", 10), "sizes .*skewness"),
        (lambda: sizes.preset("lognormal-m1.2-sd0.4-s3", 10), "sizes .*skewness"),
        (lambda: sizes.preset("bidisperse-normal-m1.0-sd2.0", 10), "sizes .*non-positive"),
        (lambda: sizes.preset("normal-0.2", 1), "n must"),
        (lambda: sizes.preset("normal-0.2", 10.5), "n must"),
    ],
)
def test_bad_input_raises_value_error_naming_the_field(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_sizes_by_moments_equal_the_table_ii_presets_they_name():
    """A name by moments is the same distribution as the Table II row with those moments: identical radii,
    seed for seed (the sampler is deterministic), for the normal and log-normal rows and a twin."""
    for by_moments, row in (("normal-m1.5-sd0.2", "normal-0.2"), ("normal-m1.5-sd0.48-s0", "normal-0.48"),
                            ("lognormal-m1.197-sd0.448-s0.694", "lognormal-0.448"),
                            ("bidisperse-normal-m1.5-sd0.28", "bidisperse-normal-0.28")):
        for seed in (0, 3):
            np.testing.assert_array_equal(sizes.preset(by_moments, 500, seed=seed), sizes.preset(row, 500, seed=seed))
        assert sizes.preset_spec(by_moments).alpha == pytest.approx(sizes.preset_spec(row).alpha, rel=1e-12)


@pytest.mark.parametrize("name,target", [
    ("normal-m1.0-sd0.25-s0.3", (1.0, 0.25, 0.3)),
    ("normal-m2-sd0.1-s-0.2", (2.0, 0.1, -0.2)),
    ("lognormal-m1.2-sd0.5-s0.9", (1.2, 0.5, 0.9)),
    ("lognormal-m1.2-sd0.5", (1.2, 0.5, (0.5 / 1.2) ** 3 + 3 * 0.5 / 1.2)),  # the untruncated log-normal's skewness
    ("bidisperse-lognormal-m1.2-sd0.5-s0.9", (1.2, 0.5, None)),
])
def test_sizes_by_moments_realise_their_targets(name, target):
    """A material that is not a Table II row: the realised (mean, s.d., skewness) are the name's, to the
    sampler's 1e-9 (the twin's skewness differs by the rounding of pN only: mean and s.d. checked)."""
    r = sizes.preset(name, 1000, seed=1)
    got = sizes.moments(r)
    assert got[0] == pytest.approx(target[0], rel=1e-9) and got[1] == pytest.approx(target[1], rel=1e-9)
    if target[2] is not None:
        assert got[2] == pytest.approx(target[2], abs=1e-8)
    assert sizes.preset_spec(name).alpha == pytest.approx(target[1] / target[0])


def test_scene_refuses_unreachable_sizes_at_construction():
    from jaxsusp import Scene

    assert Scene(n=20, sizes="normal-m1.5-sd0.35").sizes == "normal-m1.5-sd0.35"
    with pytest.raises(ValueError, match="sizes 'normal-m1.5-sd0.7'.*non-positive"):
        Scene(n=20, sizes="normal-m1.5-sd0.7")
    with pytest.raises(ValueError, match="unknown sizes 'normal-0.3'.*normal-m<mean>-sd<sd>"):
        Scene(n=20, sizes="normal-0.3")
    with pytest.raises(ValueError, match="sizes must be a string"):
        Scene(n=20, sizes=["normal-0.2"])
