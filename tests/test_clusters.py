"""Cluster radii of gyration in a Lees-Edwards box and the second-moment correlation length."""

import math

import numpy as np
import pytest

from analysis.clusters import ClusterGeometry, cluster_correlation_length, cluster_geometry
from jaxsusp.lees_edwards import Box


def _square(d=1.0, origin=(0.0, 0.0)):
    o = np.asarray(origin)
    return o + d * np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)


def test_square_cluster_closed_form_and_the_same_across_the_sheared_boundary():
    box = Box(10.0, 8.0, 0.37)
    d = 1.3
    pos = _square(d, (3.0, 3.0))
    ring = [(0, 1), (1, 2), (2, 3), (3, 0)]
    g = cluster_geometry(pos, box, [0, 0, 0, 0], ring)
    assert g.size.tolist() == [4] and not g.wraps[0]
    assert g.rg2[0] == pytest.approx(d**2 / 2, rel=1e-12)  # corners at d/√2 from the centre
    # the same square straddling the corner of the box (x and y wrapped, the y image shifted by the tilt)
    s = (box.strain * box.ly) % box.lx
    shifted = _square(d, (box.lx - 0.5, box.ly - 0.6))
    wrapped = shifted.copy()
    top = wrapped[:, 1] >= box.ly
    wrapped[top] -= [s, box.ly]
    wrapped[:, 0] %= box.lx
    assert np.any(top) and np.any(wrapped[:, 0] < 1.0)
    g2 = cluster_geometry(wrapped, box, [5, 5, 5, 5], ring)
    assert not g2.wraps[0] and g2.rg2[0] == pytest.approx(d**2 / 2, rel=1e-9)
    # second-moment length of this one finite cluster: ξ² = 2 R² s² / s² = d²
    res = cluster_correlation_length([g2], n_blocks=2)
    assert res.xi == pytest.approx(d, rel=1e-9) and math.isnan(res.xi_err)


def test_a_cluster_that_wraps_the_box_is_left_out():
    box = Box(4.0, 4.0, 0.0)
    chain = np.array([[0.5 + k, 2.0] for k in range(4)])  # spans x with spacing 1: closes through the boundary
    bonds = [(0, 1), (1, 2), (2, 3), (3, 0)]
    pos = np.vstack([chain, _square(0.8, (0.5, 0.2))])
    lab = [0, 0, 0, 0, 1, 1, 1, 1]
    g = cluster_geometry(pos, box, lab, bonds + [(4, 5), (5, 6), (6, 7)])
    assert g.wraps.tolist() == [True, False]
    res = cluster_correlation_length([g], n_blocks=2)
    assert res.n_wrapping == 1 and res.n_clusters == 1
    assert res.xi == pytest.approx(0.8, rel=1e-9)
    # exclude_largest drops the largest cluster of the snapshot as well (here the wrapping one: same answer)
    assert cluster_correlation_length([g], exclude_largest=True).xi == pytest.approx(0.8, rel=1e-9)


def test_bad_input_is_a_clear_error():
    box = Box(5.0, 5.0)
    with pytest.raises(ValueError, match="not connected"):
        cluster_geometry(_square(), box, [0, 0, 0, 0], [(0, 1), (2, 3)])
    with pytest.raises(ValueError, match="particle_cluster"):
        cluster_geometry(_square(), box, [0, 0, 0], [])
    with pytest.raises(ValueError, match="contacts must index"):
        cluster_geometry(_square(), box, [0, 0, 0, 0], [(0, 7)])
    with pytest.raises(ValueError, match="n_blocks"):
        cluster_correlation_length([cluster_geometry(_square(), box, [0] * 4, [(0, 1), (1, 2), (2, 3)])], n_blocks=1)


def test_block_jackknife_covers_the_truth_on_correlated_synthetic_snapshots():
    """Synthetic 'snapshots' of known truth: cluster sizes s ~ 1 + Poisson, R_s² = c s (1 + noise), with
    an AR(1) factor common to each snapshot (τ_int ≈ 4.5 snapshots; blocks must be several τ_int long). Truth: ξ² = 2 c E[s³(1+ε)]/E[s²]
    = 2 c E[s³]/E[s²]. 68 % coverage of the block-jackknife interval over 300 replicas."""
    rng = np.random.default_rng(11)
    lam, c, rho = 3.0, 0.5, 0.8  # tau_int = (1 + rho) / (2 (1 - rho)) = 4.5 snapshots
    # moments of s = 1 + Poisson(lam)
    k = np.arange(0, 60)
    pk = np.exp(-lam + k * np.log(lam) - np.array([math.lgamma(v + 1) for v in k]))
    s = 1 + k
    truth = math.sqrt(2 * c * np.sum(pk * s**3) / np.sum(pk * s**2))
    hits, pulls = 0, []
    n_rep, n_snap = 300, 400  # blocks of 40 snapshots: about 9 tau_int
    for _ in range(n_rep):
        a = 0.0
        geoms = []
        for _t in range(n_snap):
            a = rho * a + math.sqrt(1 - rho**2) * rng.standard_normal()
            m = rng.integers(5, 15)
            size = 1 + rng.poisson(lam, m)
            eps = 0.3 * a + 0.2 * rng.standard_normal(m)  # correlated in time, mean zero
            rg2 = c * size * (1 + eps)
            geoms.append(ClusterGeometry(np.arange(m), size, rg2, np.zeros(m, bool)))
        res = cluster_correlation_length(geoms, n_blocks=10)
        pulls.append((res.xi - truth) / res.xi_err)
        hits += abs(res.xi - truth) <= res.xi_err
    cover = hits / n_rep
    se = math.sqrt(0.68 * 0.32 / n_rep)
    assert abs(cover - 0.68) < 3.5 * se + 0.03, (cover, np.std(pulls))
    # the same data without blocking (one snapshot per block) would under-cover: the blocks matter
    naive = []
    for _ in range(60):
        a, geoms = 0.0, []
        for _t in range(n_snap):
            a = rho * a + math.sqrt(1 - rho**2) * rng.standard_normal()
            m = rng.integers(5, 15)
            size = 1 + rng.poisson(lam, m)
            geoms.append(ClusterGeometry(np.arange(m), size, c * size * (1 + 0.3 * a + 0.2 * rng.standard_normal(m)),
                                         np.zeros(m, bool)))
        res = cluster_correlation_length(geoms, n_blocks=n_snap)
        naive.append(abs(res.xi - truth) <= res.xi_err)
    assert np.mean(naive) < cover - 0.1
