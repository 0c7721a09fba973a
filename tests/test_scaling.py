"""Finite-size scaling: collapse quality against a direct implementation of the
Houdayer-Hartmann definition, recovery of known (φ_c∞, ν, β/ν, γ/ν) from synthetic scaling
data, 2D site percolation (exact exponents), φ_c(L) extrapolation, validation."""

import math

import numpy as np
import pytest

from analysis import scaling as fss

PC, NU, BN, GN = 0.795, 4.0 / 3.0, 5.0 / 48.0, 43.0 / 24.0
SIZES = (16.0, 32.0, 64.0, 128.0)


def _E(x):
    return 0.5 * (1 + np.tanh(x)) + 0.3


def _F(x):
    return 1.0 / (1.0 + x * x)


def _synthetic(rng, quantity="order", rel=0.01, sizes=SIZES, n=12):
    """Data exactly of the scaling form plus noise; phi grids jittered per L (so the scaled
    grids never coincide exactly, as with real data)."""
    data = {}
    for L in sizes:
        x = np.linspace(-2, 2, n) + rng.uniform(-0.15, 0.15, n)
        phi = PC + x / L ** (1 / NU)
        if quantity == "order":
            y = L ** (-BN) * _E(x)
        elif quantity == "susceptibility":
            y = L**GN * _F(x)
        else:
            y = L * _F(x)
        e = rel * y
        data[L] = (phi, y + e * rng.standard_normal(n), e)
    return data


def _hh_reference(scaled):
    """Direct transcription of Houdayer & Hartmann's S (loops, no vectorisation)."""
    sizes = sorted(scaled)
    total, count = 0.0, 0
    for L in sizes:
        x, y, dy = scaled[L]
        for p in range(len(x)):
            pts = []
            for L2 in sizes:
                if L2 == L:
                    continue
                x2, y2, dy2 = scaled[L2]
                for j in range(len(x2) - 1):
                    if x2[j] <= x[p] < x2[j + 1]:
                        pts += [(x2[j], y2[j], dy2[j]), (x2[j + 1], y2[j + 1], dy2[j + 1])]
                        break
            if not pts:
                continue
            xs, ys, ds = (np.array(v) for v in zip(*pts))
            w = 1 / ds**2
            A = np.array([[w.sum(), (w * xs).sum()], [(w * xs).sum(), (w * xs * xs).sum()]])
            cov = np.linalg.inv(A)
            a, b = cov @ np.array([(w * ys).sum(), (w * xs * ys).sum()])
            Y = a + b * x[p]
            dY2 = cov[0, 0] + 2 * x[p] * cov[0, 1] + x[p] ** 2 * cov[1, 1]
            total += (y[p] - Y) ** 2 / (dy[p] ** 2 + dY2)
            count += 1
    return total / count, count


def test_quality_matches_reference_implementation():
    rng = np.random.default_rng(0)
    data = _synthetic(rng, rel=0.02)
    for params in ((PC, NU, BN), (PC + 0.003, 1.1, 0.2), (PC - 0.01, 2.0, 0.0)):
        q = fss.collapse_quality(data, "order", *params)
        ref = _hh_reference(fss.scaled_variables(data, "order", *params))
        assert q.S == pytest.approx(ref[0], rel=1e-10)
        assert q.n_terms == ref[1]


def test_scaled_variables_formulae():
    phi = np.array([0.79, 0.80])
    v = np.array([2.0, 3.0])
    data = {16.0: (phi, v, 0.1 * v), 25.0: (phi, v, 0.1 * v)}
    sc = fss.scaled_variables(data, "susceptibility", 0.795, 2.0, 1.75)
    np.testing.assert_allclose(sc[25.0][0], (phi - 0.795) * 5.0)
    np.testing.assert_allclose(sc[25.0][1], v * 25.0**-1.75)
    sc = fss.scaled_variables(data, "order", 0.795, 2.0, 0.125)
    np.testing.assert_allclose(sc[16.0][1], v * 16.0**0.125)
    np.testing.assert_allclose(sc[16.0][2], 0.1 * v * 16.0**0.125)
    sc = fss.scaled_variables(data, "correlation_length", 0.795, 2.0)
    np.testing.assert_allclose(sc[16.0][1], v / 16.0)


def test_quality_is_one_at_truth_and_large_elsewhere():
    rng = np.random.default_rng(1)
    data = _synthetic(rng)
    s_true = fss.collapse_quality(data, "order", PC, NU, BN).S
    assert 0.5 < s_true < 2.2
    assert fss.collapse_quality(data, "order", PC, 0.8, BN).S > 10 * s_true
    assert fss.collapse_quality(data, "order", PC + 0.01, NU, BN).S > 10 * s_true


@pytest.mark.parametrize(
    "quantity,ratio", [("order", BN), ("susceptibility", GN), ("correlation_length", 1.0)]
)
def test_fit_recovers_known_exponents(quantity, ratio):
    rng = np.random.default_rng(
        {"order": 2, "susceptibility": 3, "correlation_length": 4}[quantity]
    )
    # peaked scaling functions need a denser grid: HH interpolates the master curve linearly
    data = _synthetic(rng, quantity, n=12 if quantity == "order" else 24)
    fit = fss.fit_collapse(data, quantity, error_rule="curvature")  # the values; the errors are tested below
    assert fit.success and 0.4 < fit.quality < 2.0
    assert abs(fit.phi_c - PC) < 3 * fit.phi_c_err and fit.phi_c_err < 0.005
    assert abs(fit.nu - NU) < 3 * fit.nu_err and fit.nu_err < 0.2
    if quantity == "correlation_length":
        assert fit.ratio == 1.0 and fit.ratio_err == 0.0 and fit.fixed == ("ratio",)
    else:
        assert abs(fit.ratio - ratio) < 3 * fit.ratio_err and fit.ratio_err < 0.1
    assert fit.cov.shape == (3, 3) and fit.quantity == quantity


def test_fit_with_fixed_nu_and_other_error_rules():
    rng = np.random.default_rng(5)
    data = _synthetic(rng)
    fixed = fss.fit_collapse(data, "order", fix={"nu": NU}, n_boot=12)
    assert fixed.nu == NU and fixed.nu_err == 0.0 and fixed.fixed == ("nu",)
    assert abs(fixed.phi_c - PC) < 3 * fixed.phi_c_err
    boot = fss.fit_collapse(data, "order", error_rule="bootstrap", n_boot=12, seed=1)
    smin1 = fss.fit_collapse(data, "order", error_rule="smin+1")
    for f in (boot, smin1):
        assert f.phi_c == pytest.approx(fixed.phi_c, abs=0.01)
        assert np.isfinite([f.phi_c_err, f.nu_err, f.ratio_err]).all()
    # S_min + 1 (a chi^2 change of N_terms) is far wider than the curvature error
    assert smin1.nu_err > 3 * fss.fit_collapse(data, "order", error_rule="curvature").nu_err


@pytest.mark.slow  # 120 s; the collapse fit recovering known exponents runs by default in test_fss_report and the tests above
def test_site_percolation_exponents():
    """2D site percolation (exact p_c = 0.59275, ν = 4/3, β/ν = 5/48) from small lattices.

    The largest-cluster fraction has sizeable corrections to scaling at L <= 64, which bias
    β/ν upwards (~0.15 here); p_c and ν come out right.
    """
    p = np.linspace(0.57, 0.62, 11)
    data = fss.site_percolation_dataset([16, 24, 32, 48, 64], p, 200, seed=1)
    fit = fss.fit_collapse(data, "order")
    exact = fss.PERCOLATION_2D
    assert abs(fit.phi_c - exact["p_c"]) < max(3 * fit.phi_c_err, 0.002) and fit.phi_c_err < 0.01
    assert abs(fit.nu - exact["nu"]) < 3 * fit.nu_err and fit.nu_err < 0.2
    assert abs(fit.ratio - exact["beta_over_nu"]) < 0.08
    assert 0.5 < fit.quality < 2.0


def test_extrapolate_phi_c():
    rng = np.random.default_rng(6)
    L = np.sqrt([1000.0, 2000.0, 3000.0, 8000.0, 16000.0])
    err = np.full(L.size, 2e-4)
    y = 0.7946 - 0.3 * L ** (-0.75) + err * rng.standard_normal(L.size)
    fixed = fss.extrapolate_phi_c(L, y, err, nu=4 / 3)
    assert abs(fixed.phi_c_inf - 0.7946) < 3 * fixed.phi_c_inf_err
    assert abs(fixed.c + 0.3) < 3 * fixed.c_err and fixed.nu_err == 0.0
    exact = fss.extrapolate_phi_c(L, 0.7946 - 0.3 * L ** (-0.75), nu=None, nu0=1.2)
    assert exact.phi_c_inf == pytest.approx(0.7946, abs=1e-8)
    assert exact.nu == pytest.approx(4 / 3, rel=1e-5)
    with pytest.raises(ValueError, match="at least 3"):
        fss.extrapolate_phi_c(L[:2], y[:2])


def test_fss_validation():
    phi = np.linspace(0.78, 0.81, 5)
    good = (phi, np.ones(5), np.full(5, 0.1))
    with pytest.raises(ValueError, match="at least 2 system sizes"):
        fss.fit_collapse({16.0: good}, "order")
    with pytest.raises(ValueError, match="quantity"):
        fss.fit_collapse({16.0: good, 32.0: good}, "magnetisation")
    with pytest.raises(ValueError, match="value_err must be > 0"):
        fss.fit_collapse({16.0: good, 32.0: (phi, np.ones(5), np.zeros(5))}, "order")
    with pytest.raises(ValueError, match="equal lengths"):
        fss.fit_collapse({16.0: good, 32.0: (phi, np.ones(4), np.ones(5))}, "order")
    with pytest.raises(ValueError, match="p0"):
        fss.fit_collapse({16.0: good, 32.0: good}, "order", p0={"phi_c": 0.9})
    with pytest.raises(ValueError, match="fix keys"):
        fss.fit_collapse({16.0: good, 32.0: good}, "order", fix={"beta": 0.1})
    with pytest.raises(ValueError, match="phi_window"):
        fss.fit_collapse({16.0: good, 32.0: good}, "order", phi_window=(0.805, 0.806))
    with pytest.raises(ValueError, match="ratio"):
        fss.collapse_quality({16.0: good, 32.0: good}, "order", 0.79, 1.0)
    with pytest.raises(ValueError, match="finite"):
        fss.fit_collapse({16.0: good, math.inf: good}, "order")


def test_collapse_fit_does_not_depend_on_its_start():
    """The issue's failure: a start at the median of the p values used to be returned unchanged."""
    import warnings

    import numpy as np

    from analysis import scaling

    p = np.linspace(0.56, 0.63, 15)
    data = scaling.site_percolation_dataset([16, 32, 48], p, 120, seed=5)
    fits = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for p0 in (None, {"phi_c": 0.565}, {"phi_c": 0.595}, {"phi_c": 0.625, "nu": 2.5, "ratio": 0.5}):
            fits.append(scaling.fit_collapse(data, "order", p0=p0, error_rule="curvature"))
    pcs = np.array([f.phi_c for f in fits])
    assert np.ptp(pcs) < 1e-5, pcs  # one answer from every start
    assert abs(pcs[0] - 0.5927) < 0.03  # (L ≤ 48: corrections to scaling; accuracy is tested elsewhere)
    assert abs(pcs[0] - 0.595) > 1e-6  # not the median of the p values


def test_collapse_fit_warns_at_the_window_edge():
    import numpy as np
    import pytest

    from analysis import scaling

    p = np.linspace(0.62, 0.75, 8)  # p_c = 0.5927 lies below the window
    data = scaling.site_percolation_dataset([16, 32], p, 60, seed=6)
    with pytest.warns(RuntimeWarning, match="edge of the phi window"):  # noqa: PT031
        scaling.fit_collapse(data, "order", error_rule="curvature")


@pytest.mark.slow
def test_default_error_rule_covers_on_synthetic_data():
    """Coverage calibration (scripts/calibrate_collapse.py has the full study): over 32 synthetic data sets
    of known truth the default rule's (the globally refitted bootstrap) 68 % interval for φ_c contains the
    truth in 73 ± 6 % of them. The band is ±2σ binomial at n = 32 around 0.68: a change that shrinks or
    inflates the errors fails it. (≈ 5 CPU-minutes: in the slow set.)"""
    assert fss.DEFAULT_ERROR_RULE == "bootstrap"
    hits = []
    for i in range(32):
        data = _synthetic(np.random.default_rng([16, i]))
        fit = fss.fit_collapse(data, "order", seed=i, n_boot=20)
        assert fit.error_rule == fss.DEFAULT_ERROR_RULE
        hits.append(abs(fit.phi_c - PC) <= fit.phi_c_err)
    assert 0.52 <= np.mean(hits) <= 0.84, np.mean(hits)


@pytest.mark.slow  # 80 s; the default error rule is also exercised by test_smin1_interval_contains_the_optimum and test_fss_report
def test_default_errors_are_not_the_curvature_rule_s_and_pull_sensibly():
    """Quick guard in the default suite: on 5 synthetic data sets the default (bootstrap) errors of φ_c are
    larger than the curvature rule's (which under-covers, 55 %), and the RMS pull is of order 1."""
    pulls, ratio = [], []
    for i in range(5):
        data = _synthetic(np.random.default_rng([17, i]))
        fits = fss.compare_error_rules(data, "order", ("curvature", "bootstrap"), n_boot=6, seed=i)
        b, c = fits["bootstrap"], fits["curvature"]
        pulls.append((b.phi_c - PC) / b.phi_c_err)
        ratio.append(b.phi_c_err / c.phi_c_err)
    assert np.median(ratio) > 1.05, ratio
    assert 0.3 < np.sqrt(np.mean(np.square(pulls))) < 2.0, pulls


def test_smin1_interval_contains_the_optimum():
    rng = np.random.default_rng(5)
    data = _synthetic(rng)
    fit = fss.fit_collapse(data, "order", error_rule="smin+1")
    for k in ("phi_c", "nu", "ratio"):
        lo, hi = fss.smin1_interval(data, fit, k)
        best = getattr(fit, k)
        assert np.isfinite([lo, hi]).all() and lo < best < hi
        assert 0.5 * (hi - lo) == pytest.approx(getattr(fit, k + "_err"), rel=1e-9)
        for edge in (lo, hi):  # S reaches S_min + 1 at both ends
            p = {"phi_c": fit.phi_c, "nu": fit.nu, "ratio": fit.ratio, k: edge}
            S = fss.collapse_quality(data, "order", p["phi_c"], p["nu"], p["ratio"]).S
            assert S == pytest.approx(fit.quality + 1.0, abs=1e-6)
    with pytest.raises(ValueError, match="free parameter"):
        fss.smin1_interval(data, fss.fit_collapse(data, "order", fix={"nu": NU}), "nu")
