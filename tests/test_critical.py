"""Tests of analysis.critical against independent oracles (exact identities, AR(1) theory,
known variances, synthetic data with known φ_c and exponents)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.signal import lfilter

from analysis import critical as cr
from analysis.critical import fit_phi_c
from analysis.phi_c import seed_scattered_runs


def _ar1(rng, rho, n, reps, burn=2000):
    """Stationary AR(1) x_t = rho x_{t-1} + e_t, e ~ N(0, 1); shape (reps, n)."""
    e = rng.standard_normal((reps, n + burn))
    return lfilter([1.0], [1.0, -rho], e, axis=1)[:, burn:]


def _ar1_var_of_mean(rho, n):
    """Exact variance of the mean of n samples of the AR(1) above."""
    s2 = 1.0 / (1.0 - rho**2)
    return s2 / n * ((1 + rho) / (1 - rho) - 2 * rho * (1 - rho**n) / (n * (1 - rho) ** 2))


# --------------------------------------------------------------------------------------
# susceptibilities


@settings(max_examples=25, deadline=None)
@given(
    s=st.integers(1, 40),
    n=st.integers(1, 300),
    p=st.floats(0.0, 1.0),
    seed=st.integers(0, 2**31 - 1),
)
def test_eq13_equals_binomial_identically(s, n, p, seed):
    """Paper Eq. 13 as written == N f (1 - f) for any 0/1 indicators (ambiguity A1)."""
    rng = np.random.default_rng(seed)
    p_snap = np.clip(p + 0.2 * rng.standard_normal(s), 0, 1)  # fluctuating snapshot fractions
    ind = (rng.random((s, n)) < p_snap[:, None]).astype(float)
    f = ind.mean()
    assert cr.susceptibility_eq13(ind) == pytest.approx(
        float(cr.binomial_susceptibility(f, n)), rel=1e-12, abs=1e-12
    )


def test_eq13_differs_from_standard_chi():
    rng = np.random.default_rng(0)
    n, s = 1000, 400
    m = np.clip(rng.normal(0.3, 0.05, s), 0, 1)  # the A1 example
    ind = (rng.random((s, n)) < m[:, None]).astype(float)
    m_obs = ind.mean(axis=1)
    chi13 = cr.susceptibility_eq13(ind)
    chi = float(cr.susceptibility(m_obs, n))
    assert chi13 == pytest.approx(n * m_obs.mean() * (1 - m_obs.mean()), rel=1e-12)
    # standard chi = N Var(m) = N (0.05^2 + binomial noise p(1-p)/N) ~ 2.5 + 0.2
    assert chi == pytest.approx(n * (np.mean(m_obs**2) - np.mean(m_obs) ** 2), rel=1e-12)
    assert 1.5 < chi < 4.5 and chi13 > 150


def test_eq13_rejects_bad_input():
    with pytest.raises(ValueError, match="n_indicators"):
        cr.susceptibility_eq13(np.zeros(5))
    with pytest.raises(ValueError, match="n_particles"):
        cr.susceptibility([0.1, 0.2], 0)


# --------------------------------------------------------------------------------------
# errors of correlated series


def test_autocorrelation_time_ar1_matches_theory():
    rng = np.random.default_rng(1)
    rho, n = 0.8, 2**13
    x = _ar1(rng, rho, n, 32)
    res = [cr.autocorrelation_time(row) for row in x]
    tau_exact = (1 + rho) / (2 * (1 - rho))  # 4.5
    taus = np.array([r.tau_int for r in res])
    assert taus.mean() == pytest.approx(tau_exact, rel=0.08)
    # the quoted tau error is the right size: scatter of estimates ~ tau_err
    assert 0.6 < taus.std() / np.mean([r.tau_err for r in res]) < 1.6
    err2 = np.mean([r.err_mean**2 for r in res])
    assert err2 == pytest.approx(_ar1_var_of_mean(rho, n), rel=0.12)


def test_block_average_ar1_vs_integrated_autocorrelation():
    rng = np.random.default_rng(2)
    rho, n = 0.9, 2**14
    x = _ar1(rng, rho, n, 32)
    res = [cr.block_average(row) for row in x]
    ratio = math.sqrt(np.mean([r.err**2 for r in res]) / _ar1_var_of_mean(rho, n))
    # blocking is known to be slightly low (finite block size): documented 5-10 %
    assert 0.82 < ratio < 1.05
    tau = np.mean([r.tau_int for r in res])
    assert tau == pytest.approx((1 + rho) / (2 * (1 - rho)), rel=0.25)
    # uncorrelated data: tau = 1/2 and the naive error
    iid = rng.standard_normal(4096)
    b = cr.block_average(iid)
    assert b.err == pytest.approx(iid.std(ddof=1) / 64, rel=0.1)
    # fixed block size
    bf = cr.block_average(x[0], block_size=512)
    assert bf.n_blocks == n // 512 and bf.err > 0


def test_block_average_constant_series_and_validation():
    b = cr.block_average(np.full(100, 0.25))
    assert b.err == 0.0 and b.mean == 0.25
    with pytest.raises(ValueError, match="block_size"):
        cr.block_average(np.arange(10.0), block_size=6)
    with pytest.raises(ValueError, match="x must be finite"):
        cr.block_average([1.0, np.nan, 2.0])
    with pytest.raises(ValueError, match="at least 2"):
        cr.block_average([1.0])


def test_bootstrap_known_variance():
    rng = np.random.default_rng(3)
    sigma, n = 2.0, 400
    x = rng.normal(0.0, sigma, n)
    b = cr.bootstrap(x, np.mean, n_boot=2000, seed=1)
    assert b.err == pytest.approx(x.std(ddof=1) / math.sqrt(n), rel=0.05)
    assert b.err == pytest.approx(sigma / math.sqrt(n), rel=0.12)
    # standard error of the (population) variance of normal data: sigma^2 sqrt(2/(n-1))
    v = cr.bootstrap(x, np.var, n_boot=2000, seed=2)
    assert v.err == pytest.approx(sigma**2 * math.sqrt(2 / (n - 1)), rel=0.15)


def test_moving_block_bootstrap_ar1():
    rng = np.random.default_rng(4)
    rho, n = 0.9, 2**13
    x = _ar1(rng, rho, n, 16)
    errs = [
        cr.bootstrap(row, np.mean, n_boot=400, block_length="auto", seed=i).err
        for i, row in enumerate(x)
    ]
    ratio = math.sqrt(np.mean(np.square(errs)) / _ar1_var_of_mean(rho, n))
    assert 0.8 < ratio < 1.1
    iid_err = cr.bootstrap(x[0], np.mean, n_boot=400, block_length=1, seed=0).err
    assert iid_err < 0.4 * math.sqrt(_ar1_var_of_mean(rho, n))  # iid bootstrap is wrong here


def test_order_parameter_fields():
    rng = np.random.default_rng(5)
    n = 2000
    m = np.clip(0.4 + 0.02 * _ar1(rng, 0.5, 600, 1)[0] * math.sqrt(1 - 0.25), 0, 1)
    op = cr.order_parameter(m, n, n_boot=300)
    assert op.f == pytest.approx(m.mean())
    assert op.chi == pytest.approx(n * m.var())
    assert op.chi_eq13 == pytest.approx(n * op.f * (1 - op.f))
    assert op.f_err > 0 and op.f_err_block > 0 and op.f_err_boot > 0 and op.chi_err > 0
    # AR(1) with rho = 0.5: tau_int = 1.5 and the errors exceed the naive one
    assert op.f_err > 1.2 * m.std(ddof=1) / math.sqrt(m.size)
    scan = cr.order_parameter_scan([0.79, 0.78], [m, m[::-1]], n, n_boot=50)
    assert np.all(np.diff(scan.phi) > 0) and scan.f.shape == (2,)
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        cr.order_parameter(m + 1.0, n)


# --------------------------------------------------------------------------------------
# phi_c


PHI = np.round(np.arange(0.780, 0.8001, 0.002), 4)
PHI_C_TRUE = 0.7905


def _synthetic_snapshots(rng, n_particles=4000, s=400, rho=0.5):
    """m_s at each φ: AR(1) fluctuations with Var(m) = χ_true(φ)/N (log χ exactly parabolic)."""
    chi_true = 40.0 * np.exp(-((PHI - PHI_C_TRUE) ** 2) / (2 * 0.005**2))
    out = []
    for c in chi_true:
        x = _ar1(rng, rho, s, 1, burn=200)[0] * math.sqrt(1 - rho**2)
        out.append(0.5 + math.sqrt(c / n_particles) * x)
    return out


def test_fit_phi_c_bootstrap_is_calibrated():
    """Across realisations the truth lies within phi_c_err about 68 % of the time."""
    rng = np.random.default_rng(6)
    est, err, err_fit = [], [], []
    for r in range(40):
        cp = cr.fit_phi_c(
            PHI,
            m_samples=_synthetic_snapshots(rng),
            n_particles=4000,
            n_points=5,
            n_boot=300,
            seed=r,
        )
        est.append(cp.phi_c)
        err.append(cp.phi_c_err)
        err_fit.append(cp.phi_c_err_fit)
        assert cp.window[0] <= cp.phi_c <= cp.window[1] and cp.n_points == 5
    est, err = np.array(est), np.array(err)
    cover = np.mean(np.abs(est - PHI_C_TRUE) < err)
    assert 0.5 <= cover <= 0.88
    assert 0.6 < est.std() / np.sqrt(np.mean(err**2)) < 1.6
    assert np.all(np.isfinite(err_fit))


def test_fit_phi_c_exact_parabola_and_resampling_modes():
    logchi = 3.0 - ((PHI - 0.7913) ** 2) / (2 * 0.004**2)
    chi = np.exp(logchi)
    cp = cr.fit_phi_c(PHI, chi, chi_err=0.05 * chi, n_points=7, n_boot=200)
    assert cp.phi_c == pytest.approx(0.7913, abs=1e-10)
    assert cp.resample == "points" and cp.phi_c_err > 0
    np.testing.assert_allclose(np.exp(cr.log_chi_parabola(cp, PHI)), chi, rtol=1e-9)
    # explicit window selects points by phi
    cw = cr.fit_phi_c(PHI, chi, window=(0.786, 0.796), n_boot=0)
    assert cw.n_points == 6 and cw.phi_c == pytest.approx(0.7913, abs=1e-10)
    assert np.isnan(cw.phi_c_err)
    # window-choice systematic
    scan = cr.phi_c_window_scan(PHI, chi, (3, 5, 7))
    np.testing.assert_allclose(scan, 0.7913, atol=1e-9)
    # snapshot and "both" resampling
    ms = _synthetic_snapshots(np.random.default_rng(7))
    both = cr.fit_phi_c(PHI, m_samples=ms, n_particles=4000, resample="both", n_boot=200)
    snap = cr.fit_phi_c(PHI, m_samples=ms, n_particles=4000, resample="snapshots", n_boot=200)
    assert both.phi_c == snap.phi_c and both.phi_c_err > 0 and snap.phi_c_err > 0


def test_fit_phi_c_validation():
    chi = np.exp(-((PHI - 0.79) ** 2) / 2e-5)
    with pytest.raises(ValueError, match="at least 3"):
        cr.fit_phi_c(PHI, chi, window=(0.7895, 0.7905))
    with pytest.raises(ValueError, match="no maximum"):
        cr.fit_phi_c(PHI, np.exp((PHI - 0.79) ** 2 / 2e-5), window=(0.782, 0.798), n_boot=0)
    with pytest.raises(ValueError, match="outside the window"):
        cr.fit_phi_c(PHI, chi, window=(0.78, 0.786), n_boot=0)
    with pytest.raises(ValueError, match="chi must be >= 0"):
        cr.fit_phi_c(PHI, -chi)
    with pytest.raises(ValueError, match="inside the fit window"):
        cr.fit_phi_c(PHI, np.where(PHI == 0.788, 0.0, chi), n_points=5, n_boot=0)
    # chi = 0 far from the peak (no rigid particles at low phi) is fine
    ok = cr.fit_phi_c(PHI, np.where(PHI < 0.783, 0.0, chi), n_points=5, n_boot=0)
    assert ok.phi_c == pytest.approx(0.79, abs=1e-9)
    with pytest.raises(ValueError, match="needs m_samples"):
        cr.fit_phi_c(PHI, chi, resample="snapshots")
    with pytest.raises(ValueError, match="n_boot"):
        cr.fit_phi_c(PHI, chi, n_boot=1)
    with pytest.raises(ValueError, match="phi must be finite"):
        cr.fit_phi_c(np.where(PHI > 0.79, np.nan, PHI), chi)
    with pytest.raises(ValueError, match="equal lengths"):
        cr.fit_phi_c(PHI, chi[:-1])


# --------------------------------------------------------------------------------------
# alternative estimators


def test_level_crossing_and_inflection():
    phi = np.linspace(0.76, 0.82, 31)
    f = 0.5 * (1 + np.tanh((phi - 0.7912) / 0.01))
    e = np.full_like(f, 0.01)
    half = cr.phi_at_level(phi, f, 0.5, f_err=e, n_boot=300)
    assert half.value == pytest.approx(0.7912, abs=2e-5)  # linear interpolation of tanh
    assert 0 < half.err < 2e-3
    infl = cr.phi_c_inflection(phi, f, f_err=e, n_points=7, n_boot=200)
    assert infl.value == pytest.approx(0.7912, abs=3e-4)
    assert infl.err > 0
    with pytest.raises(ValueError, match="level"):
        cr.phi_at_level(phi, f, 1.5)


def test_binder_cumulant_limits_and_crossing():
    rng = np.random.default_rng(8)
    pm = rng.choice([-0.3, 0.3], size=10_000)
    assert cr.binder_cumulant(pm) == pytest.approx(2 / 3, abs=1e-12)
    gauss = rng.normal(0.4, 0.02, 200_000)
    assert cr.binder_cumulant(gauss, centered=True) == pytest.approx(0.0, abs=0.02)
    # curves of a size-independent scaling function cross exactly at phi_c
    phi = np.linspace(0.77, 0.81, 81)

    def G(x):
        return 0.5 + 0.3 * np.tanh(x)

    curves = {L: G((phi - 0.7931) * L**0.75) for L in (20.0, 40.0, 80.0)}
    for c in cr.crossing_points(phi, curves):
        assert c.phi == pytest.approx(0.7931, abs=2e-4)
    assert [(c.L1, c.L2) for c in cr.crossing_points(phi, curves)] == [(20.0, 40.0), (40.0, 80.0)]


# --------------------------------------------------------------------------------------
# power laws


def test_fit_beta_recovers_exponent():
    rng = np.random.default_rng(9)
    phi_c, beta, A = 0.79, 0.14, 0.9
    phi = np.linspace(0.775, 0.83, 30)
    t = phi - phi_c
    f_true = np.where(t > 0, A * np.abs(t) ** beta, 0.05)
    f_err = 0.01 * f_true
    f = f_true + f_err * rng.standard_normal(phi.size)
    fit = cr.fit_beta(phi, f, phi_c, f_err=f_err, window=(2e-3, 0.05), n_boot=300)
    assert abs(fit.exponent - beta) < 3 * fit.exponent_err
    assert fit.window[0] >= 2e-3 and fit.window[1] <= 0.05 and fit.n_points >= 3
    assert fit.prefactor == pytest.approx(A, rel=0.1)
    assert 0.3 < fit.chi2_red < 3.0
    # an uncertain phi_c widens the total error
    fit2 = cr.fit_beta(phi, f, phi_c, f_err=f_err, phi_c_err=2e-3, window=(2e-3, 0.05), n_boot=300)
    assert fit2.exponent_err_total > 1.5 * fit2.exponent_err
    # pooled fit: two data sets with different phi_c (paper's pooled beta)
    phi_b = phi + 0.01
    pooled = cr.fit_beta(
        np.r_[phi, phi_b],
        np.r_[f, f],
        np.r_[np.full(30, phi_c), np.full(30, phi_c + 0.01)],
        f_err=np.r_[f_err, f_err],
        window=(2e-3, 0.05),
        n_boot=50,
    )
    assert abs(pooled.exponent - beta) < 3 * pooled.exponent_err
    assert pooled.n_points == 2 * fit.n_points


def test_fit_gamma_both_sides():
    rng = np.random.default_rng(10)
    phi_c = 0.7946
    phi = np.linspace(0.76, 0.83, 36)
    t = np.abs(phi - phi_c)
    g_below, g_above = 2.4, 1.8
    chi = np.where(phi < phi_c, 0.02 * t**-g_below, 0.5 * t**-g_above)
    chi_err = 0.02 * chi
    chi_n = chi + chi_err * rng.standard_normal(phi.size)
    below = cr.fit_gamma(
        phi, chi_n, phi_c, chi_err=chi_err, side="below", window=(3e-3, 0.05), n_boot=0
    )
    above = cr.fit_gamma(
        phi, chi_n, phi_c, chi_err=chi_err, side="above", window=(3e-3, 0.05), n_boot=0
    )
    assert abs(below.exponent - g_below) < 3 * below.exponent_err
    assert abs(above.exponent - g_above) < 3 * above.exponent_err
    assert below.side == "below" and np.isnan(below.exponent_err_total)
    # no errors given: error from the residual scatter
    nb = cr.fit_gamma(phi, chi_n, phi_c, side="below", window=(3e-3, 0.05), n_boot=100)
    assert abs(nb.exponent - g_below) < 4 * nb.exponent_err and nb.exponent_err_total > 0


def test_power_law_validation():
    phi = np.linspace(0.78, 0.80, 10)
    f = np.linspace(0.1, 0.5, 10)
    with pytest.raises(ValueError, match="phi_c must lie within"):
        cr.fit_beta(phi, f, 0.9)
    with pytest.raises(ValueError, match="at least 3 points"):
        cr.fit_beta(phi, f, 0.799)
    with pytest.raises(ValueError, match="window"):
        cr.fit_beta(phi, f, 0.785, window=(0.01, 0.001))
    with pytest.raises(ValueError, match="side"):
        cr.fit_gamma(phi, f, 0.79, side="left")
    with pytest.raises(ValueError, match="> 0"):
        cr.fit_beta(phi, f - 0.3, 0.781)


_synthetic_runs = seed_scattered_runs  # analysis.phi_c: the generator the calibration script shares


def test_seed_bootstrap_covers_the_scatter_of_independent_realisations():
    """Synthetic curves of known φ_c with runs that scatter between seeds: the two-level (seeds, then
    snapshots) bootstrap error matches the spread of φ_c over independent realisations and covers ≈ 68 %;
    the snapshot-only error ("both") of the same pooled data falls short."""
    phi = 0.7925 + 0.0025 * np.arange(7)
    rng = np.random.default_rng(1)
    est, err = {"seeds": [], "both": []}, {"seeds": [], "both": []}
    for r in range(120):
        runs = _synthetic_runs(rng, phi, 0.8008)
        for how in est:
            try:
                cp = fit_phi_c(phi, seed_samples=runs, n_particles=1000, window=(phi[1], phi[-2]), resample=how,
                               n_boot=300, seed=r)
            except ValueError:  # this realisation's parabola has no vertex inside the window
                continue
            est[how].append(cp.phi_c)
            # the replicates' percentiles among those with a vertex inside the data (the interval conditional on
            # a defined fit; the reported ci68 keeps the censored ones too: the next test)
            q = np.percentile(cp.samples, [16, 84])
            err[how].append(0.5 * (q[1] - q[0]))
    e, s = np.array(est["seeds"]), np.array(err["seeds"])
    assert e.size > 60
    spread = e.std(ddof=1)
    assert 0.8 < s.mean() / spread < 1.4
    assert 0.6 < np.mean(np.abs(e - e.mean()) < s) < 0.85
    assert np.mean(err["both"]) / spread < 0.8  # one level of resampling under-states it


def test_a_peak_at_the_edge_of_the_data_keeps_its_censored_replicates_in_the_interval():
    """A χ peak just below the last flowing φ (true φ_c = 0.806, data to 0.8075): many seed-bootstrap
    replicates put the vertex beyond the data or have no maximum. Dropping them (the conditional percentiles of
    ``samples``) cuts the interval on that side and covers the truth in well under half the realisations;
    ``ci68`` keeps them beyond the range (censored_above > censored_below) and covers it, open above where
    they reach the 84th percentile."""
    phi = 0.7925 + 0.0025 * np.arange(7)
    rng = np.random.default_rng(7)
    truth, kept, dropped, above, below = 0.806, [], [], [], []
    for r in range(60):
        runs = _synthetic_runs(rng, phi, truth)
        try:
            cp = fit_phi_c(phi, seed_samples=runs, n_particles=1000, window=(phi[3], phi[-1]), resample="seeds",
                           n_boot=200, seed=r)
        except ValueError:
            continue
        kept.append(cp.ci68[0] <= truth <= cp.ci68[1])
        q = np.percentile(cp.samples, [16, 84])
        dropped.append(q[0] <= truth <= q[1])
        above.append(cp.censored_above)
        below.append(cp.censored_below)
        assert cp.phi_c_err == 0.5 * (cp.ci68[1] - cp.ci68[0])
        assert math.isinf(cp.ci68[1]) == (not math.isfinite(cp.phi_c_err)) or math.isinf(cp.ci68[0])
    assert len(kept) > 30
    assert np.mean(dropped) < 0.5 and np.mean(kept) >= 0.68
    assert np.mean(above) > 1.5 * np.mean(below)  # 0.28 / 0.10 raw; recentred they move closer (2026-12-25)


def test_recentred_seed_bootstrap_is_still_conservative_and_closer_to_the_nominal_rate():
    """The campaign's design (three seeds at the three points nearest the peak, one further out) on synthetic
    seed-scattered curves of known φ_c in the campaign's regime (between-seed variance 0.2 of the within-run one,
    so the pooled χ is the same estimand at every φ): the raw replicates' interval over-covers; recentred at
    every φ (``recenter="median"``, the default) it covers less but still at least the nominal 68 %
    (scripts/phi_c_recenter_check.py: 0.95 against 0.86 over 100 realisations). A bad ``recenter`` is refused."""
    phi = 0.7925 + 0.0025 * np.arange(7)
    ks = np.array([1, 1, 3, 3, 3, 1, 1])
    hits = {"none": [], "median": []}
    for recenter in hits:
        rng = np.random.default_rng(11)
        for r in range(60):
            runs = _synthetic_runs(rng, phi, 0.8008, k=ks, ratio=0.2, background=0.02)
            try:
                cp = fit_phi_c(phi, seed_samples=runs, n_particles=1000, window=(phi[1], phi[-2]), resample="seeds",
                               n_boot=200, seed=r, recenter=recenter)
            except ValueError:
                continue
            hits[recenter].append(cp.ci68[0] <= 0.8008 <= cp.ci68[1])
    raw, rec = np.mean(hits["none"]), np.mean(hits["median"])
    assert len(hits["median"]) > 50 and 0.7 < rec < raw, (raw, rec)
    with pytest.raises(ValueError, match="recenter must be 'median', 'mean' or 'none'"):
        fit_phi_c(phi, seed_samples=runs, n_particles=1000, window=(phi[1], phi[-2]), resample="seeds", recenter=True)


def test_seed_bootstrap_offsets_keep_k_minus_one_over_k_of_a_between_run_variance():
    """Runs whose spread is all between them (means 0, 1, 2, …; a tiny within-run noise): drawing k runs with
    replacement keeps (k − 1)/k of their variance on average, so the mean of χ*/χ = exp(offset) is (k − 1)/k — the
    shift that ``recenter`` removes. A run of one value has χ = 0: refused as no run."""
    from analysis.phi_c import seed_bootstrap_offsets

    rng = np.random.default_rng(4)
    for k in (2, 3, 4):
        runs = [j + 1e-3 * rng.standard_normal(200) for j in range(k)]
        d = seed_bootstrap_offsets(runs, 1000, n_boot=4000, seed=1)
        assert np.mean(np.exp(d)) == pytest.approx((k - 1) / k, abs=0.02)
    with pytest.raises(ValueError, match="at least one run"):
        seed_bootstrap_offsets([], 1000)


def test_seed_bootstrap_input_checks():
    phi = np.array([0.79, 0.80, 0.81])
    rng = np.random.default_rng(0)
    m = [0.5 + sd * rng.standard_normal(50) for sd in (0.01, 0.05, 0.01)]
    with pytest.raises(ValueError, match="resample='seeds' needs seed_samples"):
        fit_phi_c(phi, m_samples=m, n_particles=100, n_points=3, resample="seeds")
    with pytest.raises(ValueError, match="one list of runs per phi"):
        fit_phi_c(phi, seed_samples=[[m[0]]], n_particles=100, n_points=3, resample="seeds")


def test_transition_width_is_the_distance_between_two_levels_and_recovers_nu_from_its_scaling():
    from analysis.cluster_exponents import fit_power_law

    # an exact logistic on a fine grid: φ(0.75) − φ(0.25) = 2 s ln 3
    phi = np.linspace(0.78, 0.83, 401)
    s = 0.002
    f = 1 / (1 + np.exp(-(phi - 0.805) / s))
    w = cr.transition_width(phi, f)
    assert w.value == pytest.approx(2 * s * np.log(3), rel=1e-3) and np.isnan(w.err)
    # levels not reached: NaN, not a number from the edge; bad levels refused
    assert np.isnan(cr.transition_width(phi, 0.5 * f).value)
    with pytest.raises(ValueError, match="lo must be below hi"):
        cr.transition_width(phi, f, lo=0.75, hi=0.25)
    # widths ∝ L^(−1/ν) (ν = 4/3) on a campaign-like grid (Δφ = 0.001) with noisy f: the fitted slope is −1/ν
    rng = np.random.default_rng(5)
    grid = np.arange(0.78, 0.83, 0.001)
    L, W, E = [], [], []
    for n in (500, 1000, 2000, 4000, 8000):
        sl = 0.03 * np.sqrt(n) ** (-0.75)
        e = np.full(grid.size, 0.01)
        fn = 1 / (1 + np.exp(-(grid - 0.805) / sl)) + e * rng.standard_normal(grid.size)
        est = cr.transition_width(grid, fn, e, n_boot=300, seed=1)
        L.append(np.sqrt(n)), W.append(est.value), E.append(est.err)
    fit = fit_power_law(L, W, E)
    assert abs(fit.D + 0.75) < 3 * fit.err + 0.03, fit  # the grid's interpolation bias is ≤ a few %
    assert 0 < fit.err < 0.2


def test_chi_peak_is_the_gaussian_height_and_fwhm_and_its_errors_cover():
    """analysis.phi_c.chi_peak: on a Gaussian χ(φ) (log χ exactly a parabola) the height A, the FWHM 2 s √(2 ln 2)
    and the vertex, with the maximum between grid points; with 10 % χ errors on a campaign-like grid its
    parametric errors cover the truth at the 1σ rate."""
    from analysis.phi_c import chi_peak

    phi = np.round(np.arange(0.7975, 0.81001, 0.0025), 5)
    s, truth, top = 0.002, 2 * 0.002 * np.sqrt(2 * np.log(2)), 200.0
    chi = top * np.exp(-(phi - 0.8043) ** 2 / (2 * s**2))
    pk = chi_peak(phi, chi, 0.1 * chi, window=(0.7975, 0.81), n_boot=50)
    assert pk.fwhm == pytest.approx(truth, rel=1e-9) and pk.height == pytest.approx(top, rel=1e-9)
    assert pk.vertex == pytest.approx(0.8043, abs=1e-12) and pk.fwhm_err > 0 and pk.height_err > 0
    assert pk.height > chi.max()  # the peak, not its nearest grid point
    rng = np.random.default_rng(2)
    hits_w = hits_h = 0
    n = 150
    for i in range(n):
        noisy = chi * np.exp(0.1 * rng.standard_normal(phi.size))
        est = chi_peak(phi, noisy, 0.1 * noisy, window=(0.7975, 0.81), n_boot=200, seed=i)
        hits_w += abs(est.fwhm - truth) < est.fwhm_err
        hits_h += abs(est.height - top) < est.height_err
    assert 0.58 < hits_w / n < 0.78 and 0.58 < hits_h / n < 0.78, (hits_w / n, hits_h / n)
    # no maximum (a dip) or too few points in the window: NaN, not a number
    dip = 1 / chi
    assert np.isnan(chi_peak(phi, dip, 0.1 * dip, window=(0.79, 0.82)).fwhm)
    assert np.isnan(chi_peak(phi, chi, 0.1 * chi, window=(0.80, 0.8026)).height)
