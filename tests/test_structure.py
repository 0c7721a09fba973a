"""g(r), ξ and C_vy(r): ideal gas, lattices, Lees-Edwards invariances, brute-force images,
synthetic exponential tails, and an analytic velocity field."""

import math

import numpy as np
import pytest
from scipy.special import j0

from analysis import structure as stc
from jaxsusp.lees_edwards import Box


def _brute_distances(pts, box):
    """Min over explicit sliding-brick images (independent of minimum_image)."""
    s = (box.strain * box.ly) % box.lx
    out = {}
    n = pts.shape[0]
    for i in range(n):
        for j in range(i + 1, n):
            d = pts[j] - pts[i]
            best = np.inf
            for ky in (-2, -1, 0, 1, 2):
                for kx in range(-4, 5):
                    v = d + kx * np.array([box.lx, 0.0]) + ky * np.array([s, box.ly])
                    best = min(best, math.hypot(*v))
            out[(i, j)] = best
    return out


def test_numpy_minimum_image_equals_jaxsusp():
    """structure uses a numpy copy of the sliding-brick rule (no per-shape JAX dispatch)."""
    from jaxsusp.lees_edwards import minimum_image

    rng = np.random.default_rng(5)
    for strain in (0.0, 0.37, 1.0, 2.81, -0.6, 13.3):
        box = Box(7.0, 5.0, strain)
        dr = rng.uniform(-12, 12, (500, 2))
        np.testing.assert_allclose(
            stc.min_image_np(box, dr), np.asarray(minimum_image(box, dr)[0]), rtol=0, atol=1e-12
        )


@pytest.mark.parametrize("strain", [0.0, 0.37, 1.0, 2.81, -0.6])
def test_pair_distances_match_brute_force_images(strain):
    rng = np.random.default_rng(int(abs(strain) * 100))
    box = Box(7.0, 5.0, strain)
    pts = rng.uniform(0, 1, (40, 2)) * [box.lx, box.ly]
    ref = _brute_distances(pts, box)
    got = {}
    for i, j, d in stc.pair_distances(pts, box, chunk_pairs=150):  # several chunks
        got.update({(a, b): c for a, b, c in zip(i, j, d)})
    assert set(got) == set(ref)
    lim = min(box.lx, box.ly) / 2
    for k, v in ref.items():
        if v < lim:  # minimum image is exact below min(lx, ly)/2
            assert got[k] == pytest.approx(v, abs=1e-12)


def test_ideal_gas_is_one_and_subset_normalisation():
    rng = np.random.default_rng(0)
    L, n, s = 30.0, 800, 8
    pos = rng.uniform(0, L, (s, n, 2))
    boxes = [Box(L, L, g) for g in np.linspace(0.0, 2.1, s)]
    gr = stc.pair_correlation(pos, boxes, n_bins=30)
    pulls = (gr.g - 1) / gr.g_err
    assert abs(np.average(gr.g, weights=gr.counts) - 1) < 0.005
    # jackknife errors of the right size: E[t^2] = 7/5 for 8 snapshots
    assert 0.6 < np.mean(pulls**2) < 2.5
    # a random subset (e.g. "rigid" particles) is normalised by its own density
    sub = rng.random((s, n)) < 0.3
    gs = stc.pair_correlation(pos, boxes, subset=sub, n_bins=15)
    assert abs(np.average(gs.g, weights=gs.counts) - 1) < 0.01
    assert gs.density == pytest.approx(np.mean(sub.sum(1)) / L**2)


def test_triangular_lattice_peaks_and_coordination():
    a, nx, ny = 1.0, 12, 14  # ny even: periodic in an unsheared box
    pts = np.array(
        [[(i + 0.5 * (j % 2)) * a, j * a * math.sqrt(3) / 2] for j in range(ny) for i in range(nx)]
    )
    box = Box(nx * a, ny * a * math.sqrt(3) / 2, 0.0)
    w = 0.06  # bin width: no shell on a bin edge
    gr = stc.pair_correlation(pts, box, r_max=37 * w, n_bins=37)
    n = pts.shape[0]
    per_particle = 2 * gr.counts / n  # neighbours per particle in each bin
    shells = np.array([1.0, math.sqrt(3), 2.0]) * a
    assert np.nonzero(per_particle)[0].tolist() == (shells // w).astype(int).tolist()
    np.testing.assert_allclose(per_particle[per_particle > 0], [6, 6, 6])
    # g(r) integrates to the coordination number: ρ' g 2πr dr = count
    rho = (n - 1) / (box.lx * box.ly)
    shell = np.pi * (gr.edges[1:] ** 2 - gr.edges[:-1] ** 2)
    np.testing.assert_allclose(rho * gr.g * shell, per_particle, rtol=1e-12)


def test_square_lattice_invariant_under_lattice_preserving_strain():
    a, n = 1.0, 16
    x, y = np.meshgrid(np.arange(n) * a + 0.3, np.arange(n) * a + 0.2)
    pts = np.stack([x.ravel(), y.ravel()], 1)
    w = 0.06
    ref = stc.pair_correlation(pts, Box(n * a, n * a, 0.0), r_max=66 * w, n_bins=66)
    for strain in (1.0, 2.0, -3.0, 5 / n):  # integer strain, or offset = 5 lattice spacings
        got = stc.pair_correlation(pts, Box(n * a, n * a, strain), r_max=66 * w, n_bins=66)
        np.testing.assert_array_equal(got.counts, ref.counts)
        np.testing.assert_allclose(got.g, ref.g, rtol=1e-14)
    # a generic strain breaks the lattice across the boundary (sanity of the test)
    off = stc.pair_correlation(pts, Box(n * a, n * a, 0.013), r_max=66 * w, n_bins=66)
    assert not np.array_equal(off.counts, ref.counts)
    # square-lattice shells: 1, √2, 2, √5 with 4, 4, 4, 8 neighbours
    per = 2 * ref.counts / pts.shape[0]
    for r0, c in ((1.0, 4), (math.sqrt(2), 4), (2.0, 4), (math.sqrt(5), 8)):
        assert per[int(r0 / w)] == c


def test_correlation_length_recovers_exponential_tail():
    rng = np.random.default_rng(1)
    A, B = 0.8, -0.35
    r = np.linspace(1.0, 20.0, 96)
    err = np.full_like(r, 0.004)
    xi_true = math.log(0.01 / A) / B  # 12.52
    xis, errs = [], []
    for _ in range(60):
        g = 1 + A * np.exp(B * r) + err * rng.standard_normal(r.size)
        res = stc.correlation_length(r, g, g_err=err, window=(2.0, 20.0))
        xis.append(res.xi)
        errs.append(res.xi_err)
    xis, errs = np.array(xis), np.array(errs)
    assert abs(xis.mean() - xi_true) < 3 * errs.mean() / math.sqrt(60)
    # propagated fit-covariance error matches the realisation scatter
    assert 0.75 < xis.std() / errs.mean() < 1.3
    assert res.decay_length == pytest.approx(-1 / res.B) and res.level == 0.01
    assert res.window == (2.0, 20.0) and res.n_points == int(np.sum((r >= 2) & (r <= 20)))
    # noise-free: exact
    exact = stc.correlation_length(r, 1 + A * np.exp(B * r), window=(2.0, 20.0))
    assert exact.xi == pytest.approx(xi_true, rel=1e-6)


def test_correlation_length_validation():
    r = np.linspace(1, 10, 20)
    with pytest.raises(ValueError, match="does not decay"):
        stc.correlation_length(r, 1 + 0.01 * np.exp(0.2 * r), window=(1, 10))
    with pytest.raises(ValueError, match="at least 3"):
        stc.correlation_length(r, 1 + np.exp(-r), window=(1.0, 1.5))
    with pytest.raises(ValueError, match="equal lengths"):
        stc.correlation_length(r, r[:-1])


def test_velocity_correlation_cosine_field_and_brute_force():
    rng = np.random.default_rng(2)
    L, n, s = 40.0, 1500, 3
    k = 2 * np.pi / L * 3
    pos = rng.uniform(0, L, (s, n, 2))
    vel = np.zeros_like(pos)
    vel[..., 1] = np.cos(k * pos[..., 0])
    vc = stc.velocity_correlation(pos, vel, Box(L, L, 0.0), n_bins=40)
    # <cos(k x_i) cos(k x_j)> at separation r averages to J0(k r)/2 for uniform points
    good = vc.counts > 2000
    np.testing.assert_allclose(vc.c_pair[good], 0.5 * j0(k * vc.r[good]), atol=0.03)
    np.testing.assert_allclose(vc.c_norm[good], j0(k * vc.r[good]), atol=0.06)
    # paper normalisation against an explicit double loop on a small system
    small, vs = pos[0, :60], vel[0, :60, 1]
    box = Box(L, L, 0.4)
    ref = np.zeros(10)
    dr = (L / 2) / 10
    for (i, j), d in _brute_distances(small, box).items():
        if d < L / 2:
            ref[int(d / dr)] += vs[i] * vs[j]
    ref /= 60 * dr
    got = stc.velocity_correlation(small, vel[0, :60], box, n_bins=10)
    np.testing.assert_allclose(got.c, ref, rtol=1e-10, atol=1e-12)


def test_structure_validation():
    pos = np.random.default_rng(0).uniform(0, 10, (50, 2))
    box = Box(10.0, 8.0, 0.2)
    with pytest.raises(ValueError, match="r_max must be <="):
        stc.pair_correlation(pos, box, r_max=4.5)
    with pytest.raises(ValueError, match="subset"):
        stc.pair_correlation(pos, box, subset=np.ones(49, bool))
    with pytest.raises(ValueError, match="at least 2 particles"):
        stc.pair_correlation(pos, box, subset=np.zeros(50, bool))
    with pytest.raises(ValueError, match="positions"):
        stc.pair_correlation(pos[:, :1], box)
    with pytest.raises(ValueError, match="one Box per snapshot"):
        stc.pair_correlation(np.stack([pos, pos]), [box])
    with pytest.raises(ValueError, match="component"):
        stc.velocity_correlation(pos, pos, box, component=2)


def test_histogram_route_equals_pair_correlation_and_blocks_add():
    rng = np.random.default_rng(5)
    L, n, s = 25.0, 300, 6
    pos = rng.uniform(0, L, (s, n, 2))
    boxes = [Box(L, L, g) for g in np.linspace(0.0, 1.3, s)]
    sub = rng.random((s, n)) < 0.4
    sub[2] = False  # a snapshot without pairs: a zero row, left out of g and of its jackknife
    sub[2, 7] = True
    gr = stc.pair_correlation(pos, boxes, subset=sub, n_bins=20)
    h = stc.pair_histogram(pos, boxes, subset=sub, n_bins=20)
    assert h.counts.shape == (s, 20) and h.norm[2] == 0 and h.n_subset[2] == 1
    g2 = stc.pair_correlation_from_histogram(h)
    np.testing.assert_allclose(g2.g, gr.g)
    np.testing.assert_allclose(g2.g_err, gr.g_err)
    assert g2.n_snapshots == gr.n_snapshots == s - 1
    # the brute-force count of one bin of one snapshot
    d = _brute_distances(pos[0][sub[0]], boxes[0])
    edges = h.edges
    assert h.counts[0, 3] == sum(1 for v in d.values() if edges[3] <= v < edges[4])
    b = stc.block_histogram(h, 3)
    np.testing.assert_allclose(b.counts.sum(0), h.counts.sum(0))
    np.testing.assert_allclose(b.norm, [h.norm[0:2].sum(), h.norm[2:4].sum(), h.norm[4:6].sum()])
    assert list(b.n_snapshots) == [2, 2, 2]
    np.testing.assert_allclose(stc.pair_correlation_from_histogram(b).g, gr.g)  # pooled g unchanged by blocking
    both = stc.concat_histograms([stc.pair_histogram(pos[:3], boxes[:3], subset=sub[:3], n_bins=20),
                                  stc.pair_histogram(pos[3:], boxes[3:], subset=sub[3:], n_bins=20)])
    np.testing.assert_array_equal(both.counts, h.counts)  # rows in order, as one histogram
    with pytest.raises(ValueError, match="different bins"):
        stc.concat_histograms([h, stc.pair_histogram(pos, boxes, subset=sub, n_bins=10)])
    # explicit edges of a fixed width (shared by systems of other sizes)
    e = np.arange(0, 12.01, 0.5)
    assert stc.pair_histogram(pos, boxes, edges=e).counts.shape == (s, 24)
    with pytest.raises(ValueError, match="minimum image"):
        stc.pair_histogram(pos, boxes, edges=np.arange(0, 14.0, 0.5))
    with pytest.raises(ValueError, match="increasing"):
        stc.pair_histogram(pos, boxes, edges=[1.0, 2.0])
    with pytest.raises(ValueError, match="n_blocks"):
        stc.block_histogram(h, 7)


def _synthetic_histograms(rng, s=200, tau=8.0, A=0.8, B=-0.3, norm=40.0, edges=np.arange(0, 24.01, 0.5)):
    """Per-snapshot pair counts with g − 1 = f_s A e^{B r}: Poisson counts around an amplitude f_s that
    is an AR(1) process of mean 1 (correlation time ``tau`` snapshots), so the snapshots are correlated."""
    shell = np.pi * (edges[1:] ** 2 - edges[:-1] ** 2)
    r = 0.5 * (edges[1:] + edges[:-1])
    rho = math.exp(-1.0 / tau)
    f = np.empty(s)
    f[0] = 1 + 0.3 * rng.standard_normal()
    for k in range(1, s):
        f[k] = 1 + rho * (f[k - 1] - 1) + 0.3 * math.sqrt(1 - rho**2) * rng.standard_normal()
    lam = norm * shell[None, :] * (1 + np.maximum(f, 0)[:, None] * A * np.exp(B * r)[None, :])
    counts = rng.poisson(lam).astype(float)
    return stc.PairHistogram(edges, counts, np.full(s, norm), np.full(s, 60.0), np.full(s, 0.1), np.ones(s))


def test_series_correlation_length_error_covers_on_synthetic_snapshots_of_known_xi():
    """Coverage of the ξ error (68 % nominal) on data of known ξ: independent snapshots, and correlated
    ones (τ = 3 snapshots, as the campaign's series), where ignoring τ_int under-covers."""
    A, B = 0.8, -0.3
    xi_true = math.log(0.01 / A) / B
    rng = np.random.default_rng(11)
    for tau, lo in ((0.01, 0.5), (3.0, 0.45)):
        hit, hit_naive, n_trials = 0, 0, 60
        for _ in range(n_trials):
            h = _synthetic_histograms(rng, s=150, tau=tau, A=A, B=B)
            res = stc.correlation_length_from_histogram(h, r_lo=1.0, window=(1.0, 14.0))
            assert res.n_failed == 0 and res.xi_err_fit > 0 and res.n_snapshots == 150
            hit += abs(res.xi - xi_true) <= res.xi_err
            hit_naive += abs(res.xi - xi_true) <= res.xi_err / math.sqrt(2 * res.tau_int)
        cov, cov_naive = hit / n_trials, hit_naive / n_trials
        assert lo <= cov <= 0.86, (tau, cov)  # 68 % within ±3 binomial σ (σ = 0.06); Sokal's τ_int on 150
        if tau > 1:  # snapshots is itself biased low at τ = 3 (a mean's error covers ≈ 63 %: measured)
            assert cov_naive < cov - 0.1, (cov_naive, cov)


def test_tail_window_stops_where_g_minus_one_reaches_zero():
    edges = np.arange(0, 20.01, 1.0)
    r = 0.5 * (edges[1:] + edges[:-1])
    g = 1 + np.exp(-0.4 * r) - 0.02  # a finite box: the tail crosses 0 at r = ln(50)/0.4 = 9.78
    pc = stc.PairCorrelation(r, edges, g, np.full_like(r, 0.01), np.ones_like(r), 10.0, 0.1, 5)
    assert stc.tail_window(pc, 2.0) == (2.5, 9.5)
    with pytest.raises(ValueError, match="no tail"):
        stc.tail_window(pc, 8.6)
    # shell oscillations: a dip below 0 at r = 4.5 ends the raw tail, not the one smoothed over 3 bins
    g2 = g.copy()
    g2[4] = 0.99
    pc2 = pc._replace(g=g2)
    with pytest.raises(ValueError, match="no tail"):
        stc.tail_window(pc2, 2.0)
    assert stc.tail_window(pc2, 2.0, smooth=3.0) == (2.5, 9.5)
    with pytest.raises(ValueError, match="beyond the last bin"):
        stc.tail_window(pc, 30.0)
