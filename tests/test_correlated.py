"""analysis.correlated.thirds_check on series of known truth: stationary AR(1) series raise the alarm at or
below the nominal rate, a drift of the size seen in campaign points is flagged."""

import numpy as np
import pytest

from analysis.correlated import thirds_check


def _ar1(rng, n, a, size):
    x = np.empty((size, n))
    x[:, 0] = rng.standard_normal(size) / np.sqrt(1 - a * a)
    for t in range(1, n):
        x[:, t] = a * x[:, t - 1] + rng.standard_normal(size)
    return x


@pytest.mark.parametrize("a, alarms", [(0.0, 0.06), (0.8, 0.08), (0.95, 0.25)])
def test_stationary_series_raise_few_false_alarms(a, alarms):
    # measured (200 series of 150 points, 200 null series each): p < 0.01 in 0.5 % (tau_int 0.5) and 0.5 %
    # (4.5) of them, 6 % at 100 null series; at tau_int = 19.5 (eight independent samples in the window) 13 %:
    # such a window cannot be judged by its thirds
    rng = np.random.default_rng(int(a * 100))
    p = np.array([thirds_check(x, n_null=100).p for x in _ar1(rng, 150, a, 100)])
    assert np.mean(p < 0.01) <= alarms, np.mean(p < 0.01)


def test_a_drift_is_flagged_and_a_noise_sized_one_is_not_always():
    rng = np.random.default_rng(1)
    x = 0.1 * np.sqrt(1 - 0.64) * _ar1(rng, 150, 0.8, 60)  # sd 0.1, tau_int 4.5
    strong = 0.45 - 0.4 * np.linspace(0, 1, 150)  # four sds across the window
    assert np.mean([thirds_check(strong + s, n_null=100).p < 0.01 for s in x]) > 0.5  # measured 0.67
    weak = 0.34 - 0.2 * np.linspace(0, 1, 150)  # two sds: thirds about 1.6 errors apart, often not flagged
    assert np.mean([thirds_check(weak + s, n_null=100).p < 0.01 for s in x]) < 0.6
    r = thirds_check(strong)
    assert r.means[0] > r.means[1] > r.means[2]


def test_thirds_check_refuses_short_series_and_is_quiet_on_constants():
    with pytest.raises(ValueError):
        thirds_check(np.ones(5))
    assert thirds_check(np.ones(30)).p == 1.0


def test_pooling_independent_runs_takes_the_larger_of_their_errors_and_their_scatter():
    """pool_runs: equal runs with honest errors keep the combined error; runs scattered beyond their errors
    take the scatter s/√k; on synthetic seeds of known truth the pooled error covers at ≥ the nominal rate."""
    from analysis.correlated import pool_runs

    m, e = pool_runs([1.0, 1.0, 1.0], [0.3, 0.3, 0.3])
    assert m == 1.0 and np.isclose(e, 0.3 / np.sqrt(3))
    m, e = pool_runs([0.0, 2.0], [0.01, 0.01])
    assert m == 1.0 and np.isclose(e, np.std([0.0, 2.0], ddof=1) / np.sqrt(2))
    m, e = pool_runs([0.0, 2.0], [0.01, 0.01], weights=[3, 1])  # weights move the mean, not the scatter rule
    assert np.isclose(m, 0.5) and np.isclose(e, np.std([0.0, 2.0], ddof=1) / np.sqrt(2))
    assert pool_runs([[1.0, np.nan]], [[0.1, 0.2]])[1].tolist() == [0.1, 0.2]  # one run: its own
    assert np.isinf(pool_runs([[1.0, np.nan], [1.0, 2.0]], [[0.1, 0.1], [0.1, 0.1]])[1][1])
    # coverage: each seed's own error understates the seed-to-seed spread by 2 (as near φ_c); 3 seeds. The
    # scatter has 2 degrees of freedom, so "1 σ" covers as Student's t_2 does (0.577), not 0.68: quote k
    rng = np.random.default_rng(3)
    hits = plain = 0
    for _ in range(4000):
        v = rng.normal(0.0, 1.0, 3)
        m, e = pool_runs(v, np.full(3, 0.5))
        hits += abs(m) < e
        plain += abs(m) < 0.5 / np.sqrt(3)
    assert 0.56 < hits / 4000 < 0.66 and plain / 4000 < 0.48


def test_an_extended_run_tells_a_transient_from_a_slow_fluctuation_and_a_persisting_drift():
    """analysis.correlated.extension_verdict (issue 27 item 5) on runs of known truth, 1-8 strain units at the
    campaign's snapshot spacing (0.02) with the first window ending at 4: AR(1) noise of sd 0.1 (τ_int 4.5),
    alone, with a transient 0.5 e^{−(γ−1)/0.5} (5 errors in the first window's first third), with a linear
    drift of 8 sd across the window, and with an oscillation of period 2 and amplitude 3 sd. Measured on 30
    series each: 29, 30, 29 and 29 classified as built."""
    from analysis.correlated import equilibration_start, extension_verdict

    g = np.round(np.arange(1.0, 8.0001, 0.02), 4)
    cases = {"stationary": 0 * g, "transient": 0.5 * np.exp(-(g - 1) / 0.5), "persisting drift": 0.8 - 0.8 * (g - 1) / 7,
             "slow fluctuation": 0.3 * np.sin(2 * np.pi * (g - 1) / 2)}
    rng = np.random.default_rng(11)
    for truth, signal in cases.items():
        noise = 0.1 * np.sqrt(1 - 0.64) * _ar1(rng, g.size, 0.8, 20)
        verdicts = [extension_verdict(signal + e, g, first_end=4.0, seed=i) for i, e in enumerate(noise)]
        hits = np.mean([v.verdict == truth for v in verdicts])
        assert hits >= 0.8, (truth, [v.verdict for v in verdicts])
        if truth == "transient":  # the start to discard to lies where the transient has decayed, inside the first window
            starts = [v.start for v in verdicts if v.verdict == truth]
            assert 1.2 < np.median(starts) < 3.6 and all(s < 4.0 for s in starts)
            assert all(v.shift_z > 3 for v in verdicts if v.verdict == truth)  # it lay above the rest
    assert equilibration_start(np.r_[np.full(100, 5.0), rng.standard_normal(251)], g) > 2.0
    with pytest.raises(ValueError, match="strain"):
        extension_verdict(np.zeros(351), g[:-1], first_end=4.0)
    with pytest.raises(ValueError, match="first_end"):
        extension_verdict(rng.standard_normal(351), g, first_end=9.0)
