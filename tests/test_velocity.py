"""analysis.velocity: C_vy(r) and the rigid / non-rigid speeds of a run's steady snapshots against a brute-force
pair loop over the Lees-Edwards images, the CSV round trip, the campaign hook, and the pooled errors and derived
numbers (zero crossing, minimum) on synthetic data of known truth."""

import math

import numpy as np
import pytest

import jaxsusp  # noqa: F401
from analysis import velocity as vel
from analysis.snapshots import analyze_snapshot
from analysis.trajectory import iter_snapshots, read_rheology
from jaxsusp import Scene, run


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    sc = Scene(n=60, phi=0.76, sizes="bidisperse-normal-0.2", sigma=100, kn=2000, seed=2, disp_max=2e-3, cg_rtol=1e-4)
    out = tmp_path_factory.mktemp("vel") / "v.h5"
    run(sc, 0.12, out, snapshot_interval=0.005, chunk=8, progress=False)
    return out


def _brute_cvy(pos, vy, lx, ly, strain, edges):
    """(1/N) Σ_{i<j} v_yi v_yj δ(r − r_ij) by a double loop over the nearest Lees-Edwards image."""
    n = pos.shape[0]
    off = (strain * ly) % lx
    out = np.zeros(edges.size - 1)
    for i in range(n):
        for j in range(i + 1, n):
            best = math.inf
            for ny in (-1, 0, 1):
                for nx in (-1, 0, 1):
                    dx = pos[j, 0] - pos[i, 0] + nx * lx + ny * off
                    dy = pos[j, 1] - pos[i, 1] + ny * ly
                    for sx in (-lx, 0.0, lx):  # the offset may carry the image past one more period
                        best = min(best, math.hypot(dx + sx, dy))
            k = np.searchsorted(edges, best, side="right") - 1
            if 0 <= k < out.size:
                out[k] += vy[i] * vy[j]
    return out / (n * np.diff(edges))


def test_point_velocity_equals_a_brute_force_pair_loop(run_file):
    vb = vel.point_velocity(run_file, 0.05, n_blocks=3, r_max=5.0, n_bins=10)
    snaps = list(iter_snapshots(run_file, 0.05))
    rh = read_rheology(run_file)
    parts = np.array_split(np.arange(len(snaps)), 3)
    assert vb.n_snapshots.tolist() == [p.size for p in parts] and vb.n_snapshots.sum() == len(snaps)
    c, spr, spn, nr = [], [], [], []
    for s in snaps:
        k = s.step - 1  # the step that ended at the snapshot (its rate is the one its velocities carry)
        assert abs(rh["strain"][k] + rh["dt"][k] * rh["shear_rate"][k] - s.strain) < 1e-12
        v = s.velocities[:, :2] / rh["shear_rate"][k]
        lx, ly, strain = s.box
        c.append(_brute_cvy(s.positions, v[:, 1], lx, ly, strain, vb.r_edges))
        rigid = analyze_snapshot(s.positions, s.radii, s.box, s.pairs, s.states).n_i > 0
        speed = np.hypot(v[:, 0], v[:, 1])
        spr.append(speed[rigid].sum())
        spn.append(speed[~rigid].sum())
        nr.append(rigid.sum())
    c = np.array(c)
    for b, p in enumerate(parts):
        np.testing.assert_allclose(vb.c_vy[b], c[p].mean(0), rtol=1e-10, atol=1e-14)
        assert vb.sum_speed_rigid[b] == pytest.approx(np.sum(np.array(spr)[p]), rel=1e-12, abs=1e-14)
        assert vb.sum_speed_nonrigid[b] == pytest.approx(np.sum(np.array(spn)[p]), rel=1e-12)
        assert vb.n_rigid[b] == np.sum(np.array(nr)[p])
        assert vb.speed_rigid[b].sum() + vb.speed_nonrigid[b].sum() <= 60 * p.size  # speeds outside the bins drop
    assert np.any(c != 0)


def test_velocity_csv_round_trip_and_the_campaign_hook(run_file, tmp_path):
    vb = vel.point_velocity(run_file, 0.05, n_blocks=3, r_max=5.0, n_bins=10)
    vel.write_velocity_csv(tmp_path / "v.csv", vb)
    back = vel.read_velocity_csv(tmp_path / "v.csv")
    for a, b in zip(vb, back):
        np.testing.assert_allclose(np.asarray(b, float), np.asarray(a, float), rtol=1e-7, atol=1e-12)

    from analysis import campaign_driver

    cfg = {"campaign": {"name": "v", "runs": str(tmp_path / "runs"), "transient": 0.05, "velocity": True}}
    st = campaign_driver.settings(cfg, tmp_path)
    from analysis.trajectory import read_scene

    sc = Scene.from_dict(read_scene(run_file))
    with pytest.raises(ValueError, match="fewer than n_blocks"):
        vel.point_velocity(run_file, 0.115)
    campaign_driver.record(st, sc, run_file, "done", float("nan"))
    name = campaign_driver.member_name(sc)
    got = vel.read_velocity_csv(st["results"] / "velocity" / f"{name}.csv")
    assert got.c_vy.shape == (vel.VELOCITY_BLOCKS, vel.N_BINS) and got.n_snapshots.sum() == len(
        list(iter_snapshots(run_file, 0.05)))
    assert vel.read_map_csv(st["results"] / "velocity_maps" / f"{name}.csv").strain == pytest.approx(
        list(iter_snapshots(run_file, 0.05))[-1].strain, rel=1e-9)


def _synthetic_blocks(rng, truth, n_blocks, noise):
    return vel.VelocityBlocks(
        np.arange(n_blocks, dtype=float), np.arange(n_blocks) + 0.9, np.full(n_blocks, 15), EDGES,
        truth + noise * rng.standard_normal((n_blocks, truth.size)), np.ones(n_blocks), vel.SPEED_EDGES,
        np.zeros((n_blocks, vel.SPEED_EDGES.size - 1)), np.zeros((n_blocks, vel.SPEED_EDGES.size - 1)),
        np.full(n_blocks, 100.0), np.full(n_blocks, 900.0), 100 * (0.5 + 0.05 * rng.standard_normal(n_blocks)),
        900 * (1.0 + 0.05 * rng.standard_normal(n_blocks)))


EDGES = np.linspace(0, 12, 49)
R = 0.5 * (EDGES[1:] + EDGES[:-1])
TRUTH = np.cos(R) * np.exp(-R / 4)  # crossing at π/2; minimum near r = π − atan(1/4)


def test_pooled_errors_crossing_and_minimum_cover_the_truth():
    rng = np.random.default_rng(3)
    r_min_true = math.pi - math.atan(0.25)
    hits_c, hits_x, hits_m, hits_ratio = [], [], [], []
    for _ in range(120):
        runs = [_synthetic_blocks(rng, TRUTH, 10, 0.05) for _ in range(2)]
        p = vel.pool_cvy(runs)
        hits_c.append(np.abs(p.c_vy - TRUTH) < p.c_vy_err)
        x, xe = vel.crossing(p, r_from=0.5, n_boot=100)
        hits_x.append(abs(x - math.pi / 2) < xe)
        rm, rme, cm, cme = vel.minimum(p, r_from=0.5, n_boot=100)
        hits_m.append(abs(cm - TRUTH.min()) < 2 * cme + 0.01)
        s = vel.speed_summary(runs)
        hits_ratio.append(abs(s["speed_ratio"] - 0.5) < s["speed_ratio_err"])
    cover = np.mean(hits_c)
    assert 0.6 < cover < 0.76  # one-sigma coverage of the pooled C_vy bins (68 % expected)
    assert 0.55 < np.mean(hits_x) < 0.85  # the crossing's bootstrap error (68 % expected; linear interpolation bias)
    assert np.mean(hits_m) > 0.8
    assert 0.55 < np.mean(hits_ratio) < 0.8
    assert abs(rm - r_min_true) < 0.5  # the last replica's minimum lies near the true one
    with pytest.raises(ValueError, match="different r bins"):
        vel.pool_cvy([runs[0], runs[0]._replace(r_edges=EDGES * 2)])


def test_correlated_blocks_get_a_larger_error_that_still_covers():
    """Block means correlated at lag 1 (AR(1), ρ = 0.5, shared by all bins as a slow drift of a run would be):
    the plain block error under-covers, the ρ-inflated one covers (68 % expected)."""
    rng = np.random.default_rng(11)
    hits, plain, rhos = [], [], []
    for _ in range(150):
        runs = []
        for _seed in range(2):
            x = np.zeros((20, R.size))
            x[0] = rng.standard_normal(R.size)
            for k in range(1, 20):
                x[k] = 0.5 * x[k - 1] + math.sqrt(1 - 0.25) * rng.standard_normal(R.size)
            b = _synthetic_blocks(rng, TRUTH, 20, 0.0)
            runs.append(b._replace(c_vy=TRUTH + 0.05 * x))
        p = vel.pool_cvy(runs)
        rhos.append(p.lag1)
        hits.append(np.abs(p.c_vy - TRUTH) < p.c_vy_err)
        neff = p.weights.sum() ** 2 / (p.weights**2).sum()
        plain.append(np.abs(p.c_vy - TRUTH) < p.blocks.std(0, ddof=1) / math.sqrt(neff))
    assert 0.3 < np.median(rhos) < 0.55  # the estimate (biased low by the short series, as expected)
    assert np.mean(plain) < 0.6 and 0.6 < np.mean(hits) < 0.8


def test_velocity_report_from_committed_style_files(tmp_path):
    """Poly and twin of one truth at φ = 0.74 (two seeds each), the twin shifted at short range only: the report
    finds the crossing, agrees at long range and sees the short-range difference."""
    import csv
    import json
    import subprocess
    import sys
    from pathlib import Path

    rng = np.random.default_rng(5)
    (tmp_path / "velocity").mkdir()
    rows = []
    for sizes in ("normal-0.2", "bidisperse-normal-0.2"):
        truth = TRUTH + (0.3 * (R < 2.0) if sizes.startswith("bidisperse") else 0.0)
        for seed in (0, 1):
            member = f"{sizes}_sigma100_kn2000_n1000_phi0.7400_seed{seed}_rs0.6608"
            vel.write_velocity_csv(tmp_path / "velocity" / f"{member}.csv", _synthetic_blocks(rng, truth, 10, 0.02))
            rows.append(dict(sizes=sizes, sigma=100, kn=2000, n=1000, phi=0.74, seed=seed, radius_scale=0.6608,
                             outcome="done", series=f"series/{member}.csv"))
    (tmp_path / "velocity_maps").mkdir()
    pos = rng.uniform(0, 30, (50, 2))
    vel.write_map_csv(tmp_path / "velocity_maps" / "normal-0.2_sigma100_kn2000_n1000_phi0.7400_seed0_rs0.6608.csv",
                      vel.VelocityMap(3.9, 0.1, (30.0, 30.0, 3.9), pos, np.full(50, 0.8),
                                      rng.standard_normal((50, 2)), rng.uniform(size=50) < 0.5))
    with open(tmp_path / "points.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, str(root / "scripts" / "velocity_report.py"), str(tmp_path)],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    with open(tmp_path / "cvy.csv", newline="") as f:
        got = list(csv.DictReader(f))
    assert list(got[0]) == vel.CVY_COLUMNS and len(got) == 2 * R.size
    s = json.loads((tmp_path / "summary.json").read_text())
    poly = s["scenes"]["normal-0.2|phi=0.7400|sigma=100|n=1000"]
    assert poly["n_seeds"] == 2 and poly["n_blocks"] == 20 and abs(poly["crossing"] - math.pi / 2) < 4 * poly["crossing_err"]
    cmp = s["poly_vs_twin"]["normal-0.2|phi=0.7400|sigma=100|n=1000"]
    assert cmp["short"]["mean_z2"] > 10 and cmp["long"]["mean_z2"] < 2.5
    assert (tmp_path / "cvy.png").exists() and "| poly vs twin |" in (tmp_path / "table.md").read_text()
    assert (tmp_path / "maps.png").exists() and "quantiles 10 / 50 / 90 %" in (tmp_path / "table.md").read_text()


def test_histogram_quantiles_and_their_errors_cover_the_truth():
    """Log-normal speeds (median 2, 90 % quantile 2·e^{1.2816·0.6}) binned per block like the campaign's:
    the quantiles within a bin's width of the truth, and the bootstrap error covers in ≈ 95 % of trials."""
    q50, q90 = 2.0, 2.0 * math.exp(1.2815516 * 0.6)
    hits, n_trials = 0, 60
    for t in range(n_trials):
        rng = np.random.default_rng(100 + t)
        blocks = np.array([np.histogram(np.exp(math.log(2.0) + 0.6 * rng.standard_normal(400)), vel.SPEED_EDGES)[0]
                           for _ in range(12)])
        m50, e50 = vel.histogram_quantile(vel.SPEED_EDGES, blocks, 0.5, n_boot=200, seed=t)
        m90, e90 = vel.histogram_quantile(vel.SPEED_EDGES, blocks, 0.9, n_boot=200, seed=t)
        assert 0 < e50 < 0.1 and 0 < e90 < 0.4
        hits += abs(m50 - q50) < 2 * e50
        assert abs(m90 - q90) < 5 * e90
    assert hits >= 0.85 * n_trials  # interpolation within a log bin (width 0.23 in ln) biases a little


def test_velocity_map_round_trip(run_file, tmp_path):
    m = vel.velocity_map(run_file, 0.05)
    last = list(iter_snapshots(run_file, 0.05))[-1]
    assert m.strain == last.strain and m.positions.shape == (60, 2)
    rh = read_rheology(run_file)
    np.testing.assert_allclose(m.velocities, last.velocities[:, :2] / rh["shear_rate"][last.step - 1], rtol=1e-12)
    rigid = analyze_snapshot(last.positions, last.radii, last.box, last.pairs, last.states).n_i > 0
    np.testing.assert_array_equal(m.rigid, rigid)
    vel.write_map_csv(tmp_path / "m.csv", m)
    back = vel.read_map_csv(tmp_path / "m.csv")
    assert back.strain == pytest.approx(m.strain, rel=1e-9) and back.box == pytest.approx(m.box, rel=1e-9)
    np.testing.assert_allclose(back.positions, m.positions, rtol=1e-7)
    np.testing.assert_allclose(back.velocities, m.velocities, rtol=1e-5, atol=1e-9)
    np.testing.assert_array_equal(back.rigid, m.rigid)
    with pytest.raises(ValueError, match="no snapshot after"):
        vel.velocity_map(run_file, 99.0)
