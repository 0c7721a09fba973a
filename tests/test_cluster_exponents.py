"""analysis.cluster_exponents against known truth: exact discrete power-law samples (the MLE is unbiased and its
errors cover at the stated rate; the block jackknife of correlated blocks is larger than the Fisher error),
2D site percolation at p_c on a periodic lattice (τ = 187/91 and D = 91/48 come back within their errors), and exact power laws for D."""

import math

import numpy as np
import pytest
from scipy import ndimage

from analysis.cluster_exponents import D_PERCOLATION, TAU_PERCOLATION, fit_tau, fractal_dimension


def _power_law_counts(rng, tau, s_min, s_max, n, size):
    s = np.arange(s_min, s_max + 1)
    p = s**-tau / np.sum(s**-tau)
    return np.bincount(rng.choice(s, size=n, p=p), minlength=size)


def test_tau_mle_is_unbiased_and_its_fisher_error_covers():
    rng = np.random.default_rng(0)
    fits = [fit_tau(_power_law_counts(rng, 2.05, 5, 2000, 800, 2001), 5, 2000) for _ in range(300)]
    tau = np.array([f.tau for f in fits])
    err = np.array([f.err for f in fits])
    assert abs(tau.mean() - 2.05) < 3 * tau.std() / math.sqrt(tau.size)
    assert np.std(tau) == pytest.approx(np.median(err), rel=0.15)
    assert 0.6 < np.mean(np.abs(tau - 2.05) < err) < 0.76


def test_block_jackknife_sees_correlated_blocks():
    # each block repeats one sample four times (four strongly correlated snapshots): the Fisher error counts
    # 4x the independent clusters and is half the truth; the jackknife over blocks is not fooled
    rng = np.random.default_rng(1)
    taus, jack, fisher = [], [], []
    for _ in range(150):
        blocks = np.array([4 * _power_law_counts(rng, 2.05, 5, 1000, 100, 1001) for _ in range(10)])
        f = fit_tau(blocks, 5, 1000)
        taus.append(f.tau), jack.append(f.err), fisher.append(f.fisher_err)
    assert np.median(fisher) == pytest.approx(0.5 * np.std(taus), rel=0.2)
    assert np.median(jack) == pytest.approx(np.std(taus), rel=0.25)


def _periodic_sizes(occ):
    """Cluster sizes of a periodic lattice (as the simulation's box): 4-neighbour labels, then the labels
    that meet across opposite edges joined."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    lab, n = ndimage.label(occ)
    a = np.concatenate([lab[0], lab[:, 0]])
    b = np.concatenate([lab[-1], lab[:, -1]])
    m = (a > 0) & (b > 0)
    _, comp = connected_components(coo_matrix((np.ones(m.sum()), (a[m] - 1, b[m] - 1)), shape=(n, n)),
                                   directed=False)
    return np.bincount(comp, weights=np.bincount(lab.ravel())[1:]).astype(np.int64)


def _percolation_clusters(L, n_samples, rng, p=0.5927460):
    counts = np.zeros(L * L + 1, np.int64)
    largest = []
    for _ in range(n_samples):
        sizes = _periodic_sizes(rng.random((L, L)) < p)
        counts += np.bincount(sizes, minlength=L * L + 1)
        largest.append(sizes.max())
    return counts, np.array(largest)


def test_site_percolation_at_pc_gives_tau_and_D():
    rng = np.random.default_rng(2)
    # periodic boundaries (open ones cut the large clusters: tau_eff 1.87 here) and s >= 50 (below it the
    # corrections to scaling pull tau_eff down: 1.94-1.97 from s = 10)
    counts, _ = _percolation_clusters(512, 6, rng)
    f = fit_tau(counts, 50, 5000)
    assert abs(f.tau - TAU_PERCOLATION) < 3 * f.err and f.err < 0.07, f
    assert fit_tau(counts, 10, 500).tau < f.tau
    Ls, M, E = [], [], []
    for L in (16, 32, 64, 128):
        _, big = _percolation_clusters(L, 200, rng)
        Ls.append(L), M.append(big.mean()), E.append(big.std(ddof=1) / math.sqrt(big.size))
    d = fractal_dimension(Ls, M, E)
    assert abs(d.D - D_PERCOLATION) < max(3 * d.err, 0.04), d
    assert len(d.local) == 3 and all(1.6 < s < 2.1 for _, _, s, _ in d.local)


def test_fractal_dimension_of_exact_power_laws():
    L = np.array([20.0, 30.0, 45.0, 60.0, 90.0])
    d = fractal_dimension(L, 3.0 * L**1.9, 0.01 * 3.0 * L**1.9)
    assert d.D == pytest.approx(1.9, abs=1e-12) and d.chi2 == pytest.approx(0, abs=1e-18)
    # a compact cluster (D = 2) is told apart from percolation by data of 2 % errors
    d2 = fractal_dimension(L, 0.4 * L**2, 0.02 * 0.4 * L**2)
    assert abs(d2.D - 2) < 1e-12 and (2 - D_PERCOLATION) / d2.err > 3


@pytest.mark.parametrize("args, match", [
    ((np.ones(2), 1, 1), "counts must be"),
    ((np.ones(10), 5, 3), "need 1 <= s_min < s_max"),
    ((-np.ones(10), 1, 5), "non-negative"),
])
def test_fit_tau_refuses_bad_input(args, match):
    with pytest.raises(ValueError, match=match):
        fit_tau(*args)


def test_fractal_dimension_refuses_bad_input():
    with pytest.raises(ValueError, match="positive"):
        fractal_dimension([10, 20], [1, -1], [0.1, 0.1])
    with pytest.raises(ValueError, match="length >= 2"):
        fractal_dimension([10], [1], [0.1])
