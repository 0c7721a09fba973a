"""The rigidity campaign pipeline: a point's series and statistics row, the driver's config expansion, and the
report that regenerates fits and figures from committed files alone."""

import csv
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import jaxsusp  # noqa: F401
from analysis.points import SERIES_COLUMNS, point_row, point_series
from jaxsusp import Scene, run

ROOT = Path(__file__).resolve().parents[1]


def test_point_series_and_row(tmp_path):
    sc = Scene(n=80, phi=0.80, sizes="bidisperse-normal-0.2", sigma=100, kn=2000, seed=3, disp_max=2e-3, cg_rtol=1e-4)
    out = tmp_path / "p.h5"
    run(sc, 0.25, out, snapshot_interval=0.01, chunk=20)
    ser = point_series(out, 0.1)
    c = ser.columns
    assert set(c) == set(SERIES_COLUMNS) and c["strain"].min() >= 0.1 and c["strain"].size >= 5
    assert np.all(c["n_sliding"] <= c["n_contacts"]) and np.all(c["f_rig"] <= c["f_rig_incl"] + 1e-12)
    row = point_row(ser, out, 0.1)
    n = 80
    assert row["chi"] == pytest.approx(n * np.var(c["f_rig"]))
    assert row["chi_eq13"] == pytest.approx(n * row["f_rig"] * (1 - row["f_rig"]))
    assert row["z"] == pytest.approx(np.mean(2 * c["n_contacts"] / n))
    assert row["n_snapshots"] == c["strain"].size and row["eta_r"] > 0 and row["eta_r_err"] > 0
    # the second-moment ξ from the committed per-snapshot sums = ξ computed from the snapshots directly
    from analysis.clusters import cluster_correlation_length, cluster_geometry
    from analysis.snapshots import analyze_snapshot
    from analysis.trajectory import iter_snapshots
    from jaxsusp.lees_edwards import Box

    geoms = []
    for snap in iter_snapshots(out, min_strain=0.1):
        r = analyze_snapshot(snap.positions, snap.radii, None, snap.pairs, snap.states)
        geoms.append(cluster_geometry(snap.positions, Box(*snap.box), r.rigidity.particle_cluster, snap.pairs))
    direct = cluster_correlation_length(geoms)
    assert sum(g.size.size for g in geoms) > 0  # the scene has rigid clusters
    assert row["xi_cluster"] == pytest.approx(direct.xi, rel=1e-9)
    assert row["xi_cluster_err"] == pytest.approx(direct.xi_err, rel=1e-9)
    # the rigid-pair histogram: brute-force distances of one snapshot's boundary-rule rigid particles,
    # the same from point_pairs alone, and a lossless round trip through the committed CSV
    from analysis.points import PAIR_BIN, point_pairs, read_pairs_csv, write_pairs_csv

    h = ser.pairs
    assert h.counts.shape == (c["strain"].size, h.edges.size - 1) and np.allclose(np.diff(h.edges), PAIR_BIN)
    k = int(np.argmax(h.n_subset))
    snap = list(iter_snapshots(out, min_strain=0.1))[k]
    rig = np.asarray(analyze_snapshot(snap.positions, snap.radii, None, snap.pairs, snap.states).n_i) == 1
    assert h.n_subset[k] == rig.sum() >= 2
    box = Box(*snap.box)
    pts = snap.positions[rig]
    d = []
    for i in range(len(pts)):
        for j in range(i + 1, len(pts)):
            dr = pts[j] - pts[i]
            d.append(min(np.hypot(dr[0] + a * box.lx + b * box.strain * box.ly, dr[1] + b * box.ly)
                         for a in (-2, -1, 0, 1, 2) for b in (-1, 0, 1)))
    np.testing.assert_array_equal(h.counts[k], np.histogram(d, bins=h.edges)[0])
    assert h.norm[k] == pytest.approx(0.5 * rig.sum() * (rig.sum() - 1) / (box.lx * box.ly))
    strain, h2, a2, xi2 = point_pairs(out, 0.1)
    np.testing.assert_array_equal(h2.counts, h.counts)
    np.testing.assert_allclose(strain, c["strain"])
    for key, v in xi2.items():
        np.testing.assert_array_equal(v, c[key])
    write_pairs_csv(tmp_path / "pairs.csv", strain, h, ser.a_rms)
    s3, h3, a3 = read_pairs_csv(tmp_path / "pairs.csv")
    np.testing.assert_array_equal(h3.counts, h.counts)
    np.testing.assert_allclose(h3.edges, h.edges)
    np.testing.assert_allclose(h3.norm, h.norm, rtol=1e-9)
    np.testing.assert_allclose(s3, strain, rtol=1e-7)  # as the series files (8 significant digits)
    assert a3 == pytest.approx(np.sqrt(np.mean(snap.radii**2)), rel=1e-7)
    # cluster sizes: per snapshot they account for every rigid-cluster particle and the largest cluster; the
    # blocks sum them without loss, point_cluster_sizes gives the same, the committed CSV round-trips
    from analysis.points import cluster_blocks, point_cluster_sizes, read_clusters_csv, write_clusters_csv

    for k, sz in enumerate(ser.cluster_sizes):
        assert (sz.max() if sz.size else 0) == c["largest_cluster"][k]
    s4, sizes4, n4 = point_cluster_sizes(out, 0.1)
    assert n4 == n and all(np.array_equal(a, b) for a, b in zip(sizes4, ser.cluster_sizes))
    blocks = cluster_blocks(c["strain"], ser.cluster_sizes, n, n_blocks=3)
    assert blocks.counts.shape == (3, n + 1) and blocks.n_snapshots.sum() == c["strain"].size
    total = np.bincount(np.concatenate(ser.cluster_sizes), minlength=n + 1)
    np.testing.assert_array_equal(blocks.counts.sum(axis=0), total)
    assert blocks.strain_from[0] == c["strain"][0] and blocks.strain_to[-1] == c["strain"][-1]
    write_clusters_csv(tmp_path / "clusters.csv", blocks)
    back = read_clusters_csv(tmp_path / "clusters.csv")
    np.testing.assert_array_equal(back.counts, blocks.counts)
    np.testing.assert_array_equal(back.n_snapshots, blocks.n_snapshots)
    assert back.n_particles == n
    with pytest.raises(ValueError, match="must lie in 1..80"):
        cluster_blocks([0.1], [np.array([81])], n)


def test_config_expansion_orders_points_and_takes_the_longest_strain():
    from analysis import campaign_driver as rc

    cfg = {"campaign": {"strain": 2.0}, "scene": {"n": 100, "sigma": 100, "radius_scale": "rms"},
           "points": [{"sizes": ["normal-0.2", "bidisperse-normal-0.2"], "phi": [0.79, 0.80]},
                      {"sizes": ["normal-0.2"], "phi": [0.80], "strain": 6.0}]}
    pts = rc.expand(cfg, with_strain=True)
    assert [(s.sizes, s.phi, t) for s, t in pts] == [
        ("normal-0.2", 0.79, 2.0), ("bidisperse-normal-0.2", 0.79, 2.0), ("normal-0.2", 0.80, 6.0),
        ("bidisperse-normal-0.2", 0.80, 2.0)]
    a = pts[0][0]
    assert a.radius_scale == pytest.approx(1 / np.sqrt(1.5**2 + 0.2**2), rel=1e-6)  # mean 1.5, s.d. 0.2 exactly
    # the campaigns' setting (disp_max 2e-3, cg_rtol 1e-4) is not named; any other setting is
    assert rc.member_name(a) == "normal-0.2_sigma100_kn2000_n100_phi0.7900_seed0_rs0.6608_disp0.001_cg1e-08"
    fast = replace(a, disp_max=2e-3, cg_rtol=1e-4)
    assert rc.member_name(fast) == "normal-0.2_sigma100_kn2000_n100_phi0.7900_seed0_rs0.6608"
    assert rc.member_name(replace(fast, cg_rtol=1e-3)).endswith("_rs0.6608_disp0.002_cg0.001")


def test_a_campaign_without_its_run_files_skips_what_points_csv_holds(tmp_path):
    from analysis import campaign_driver as rc

    cfg = {"campaign": {"name": "c", "runs": str(tmp_path / "runs"), "strain": 4.0},
           "scene": {"n": 100, "sigma": 100, "radius_scale": 1.0, "disp_max": 2e-3, "cg_rtol": 1e-4},
           "points": [{"sizes": ["normal-0.2"], "phi": [0.79, 0.80, 0.81, 0.82]}]}
    st = rc.settings(cfg, tmp_path)
    st["results"].mkdir(parents=True)
    scenes = [s for s, _ in rc.expand(cfg, with_strain=True)]
    base = {"sizes": "normal-0.2", "sigma": "100", "kn": "2000", "n": "100", "seed": "0", "radius_scale": "1",
            "disp_max": "0.002", "cg_rtol": "0.0001"}
    rows = [dict(base, phi="0.79", strain_to="4.0012", outcome="done"),      # finished: skipped
            dict(base, phi="0.8", strain_to="2.5", outcome="done"),          # shorter than the config: rerun
            dict(base, phi="0.81", strain_to="", outcome="jammed"),          # jammed: skipped
            dict(base, phi="0.82", strain_to="4.0", outcome="done", cg_rtol="1e-08")]  # another setting: rerun
    rc.write_csv(st["results"] / "points.csv", list(rows[0]) + ["strain_to", "outcome"], rows)
    assert [rc.committed(st, s, 4.0) is not None for s in scenes] == [True, False, True, False]
    assert rc.committed(st, scenes[0], 6.0) is None  # extending the strain re-creates the point
    ran = []

    def fake_run(sc, target, h5, **kw):
        ran.append(sc.phi)
        raise RuntimeError("stop")

    with pytest.raises(RuntimeError):
        rc.run_points(cfg, tmp_path, simulate=fake_run)
    assert ran == [0.80]  # 0.79 was skipped, 0.80 is the first point to simulate
    # a committed point is skipped with its run file present too (no re-analysis, no new commit: the
    # `analyse` command re-analyses kept run files)
    (st["runs"] / f"{rc.member_name(scenes[0])}.h5").write_bytes(b"")
    ran.clear()
    with pytest.raises(RuntimeError):
        rc.run_points(cfg, tmp_path, simulate=fake_run)
    assert ran == [0.80]
    # [campaign] overlap_abort reaches the run (the widest Table II rows); absent, the run's default applies
    kws = []

    def fake_kw(sc, target, h5, **kw):
        kws.append(kw)
        raise RuntimeError("stop")

    with pytest.raises(RuntimeError):
        rc.run_points(cfg, tmp_path, simulate=fake_kw)
    with pytest.raises(RuntimeError):
        rc.run_points({**cfg, "campaign": {**cfg["campaign"], "overlap_abort": 1.0}}, tmp_path, simulate=fake_kw)
    assert "overlap_abort" not in kws[0] and kws[1]["overlap_abort"] == 1.0
    # a point that fails is recorded as failed and the campaign goes on; a rerun skips it
    from jaxsusp.runner import SimulationError

    tried = []

    def fail_then_stop(sc, target, h5, **kw):
        tried.append(sc.phi)
        if len(tried) == 1:
            raise SimulationError("step 9 (strain 0.1): overlap blow-up after 4 retries")
        raise RuntimeError("stop")

    with pytest.raises(RuntimeError):
        rc.run_points(cfg, tmp_path, simulate=fail_then_stop)
    assert tried == [0.80, 0.82]  # 0.80 failed and was recorded; 0.82 ran next
    failed = [r for r in rc.read_points(st["results"] / "points.csv") if r["outcome"] == "failed"]
    assert len(failed) == 1 and float(failed[0]["phi"]) == pytest.approx(0.80)
    assert rc.committed(st, scenes[1], 4.0) is not None


def test_processes_on_one_config_share_its_queue(tmp_path, monkeypatch):
    """A point claimed by another process is skipped (two processes, one per core, on one config); the claim holds
    for all the point's legs and is released after, also on an error; a point committed by another process
    while we waited for the claim is not rerun; a run file another writer holds is skipped, not fatal."""
    import subprocess
    import sys as _sys

    from analysis import campaign_driver as rc
    from jaxsusp.lock import OutputLockedError

    cfg = {"campaign": {"name": "c", "runs": str(tmp_path / "runs"), "strain": 1.0},
           "scene": {"n": 100, "sigma": 100, "radius_scale": 1.0, "disp_max": 2e-3, "cg_rtol": 1e-4},
           "points": [{"sizes": ["normal-0.2"], "phi": [0.78, 0.79, 0.80, 0.81, 0.82]}]}
    st = rc.settings(cfg, tmp_path)
    st["runs"].mkdir(parents=True)
    st["results"].mkdir(parents=True)
    scenes = [s for s, _ in rc.expand(cfg, with_strain=True)]
    claim = [st["runs"] / f"{rc.member_name(s)}.point" for s in scenes]
    holder = subprocess.Popen([_sys.executable, "-c", "import fcntl, sys, time; f = open(sys.argv[1], 'a'); "
                               "fcntl.flock(f, fcntl.LOCK_EX); print('held', flush=True); time.sleep(60)",
                               str(claim[0])], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"  # 0.78: another live process holds it
        real_committed, asked = rc.committed, []

        def committed(st_, sc, strain):  # 0.79 is committed by another process while we take its claim
            asked.append(sc.phi)
            if sc.phi == 0.79 and asked.count(0.79) == 2:
                return {"outcome": "done"}
            return real_committed(st_, sc, strain)

        monkeypatch.setattr(rc, "committed", committed)
        legs = []

        def fake_run(sc, target, h5, **kw):
            k = scenes.index(sc)
            with pytest.raises(rc.PointClaimed):  # ours for the whole point: nobody else can take it
                with rc._claim(claim[k]):
                    pass
            legs.append((sc.phi, target))
            if sc.phi == 0.81:
                raise OutputLockedError(f"{h5} is being written by process 1")
            if sc.phi == 0.82:
                raise RuntimeError("stop")
            return type("R", (), {"outcome": "done", "strain": target, "jammed_strain": float("nan")})()

        with pytest.raises(RuntimeError, match="stop"):
            rc.run_points(cfg, tmp_path, simulate=fake_run)
        # 0.78 skipped (held), 0.79 skipped (committed meanwhile), 0.80 in two legs, 0.81 skipped (its run file
        # held by a writer without claims), 0.82 stopped the campaign
        assert legs == [(0.80, 0.5), (0.80, 1.0), (0.81, 0.5), (0.82, 0.5)]
        for k in (1, 2, 3, 4):  # released, also after the error
            with rc._claim(claim[k]):
                pass
        with pytest.raises(rc.PointClaimed):
            with rc._claim(claim[0]):
                pass
    finally:
        holder.kill()
        holder.wait()
    with rc._claim(claim[0]):  # the kernel released the dead holder's claim: nothing stale
        pass


def test_report_from_committed_style_files(tmp_path):
    """Synthetic curve with a known χ maximum at φ = 0.80: the report finds it inside its window."""

    rng = np.random.default_rng(0)
    n = 1000
    (tmp_path / "series").mkdir()
    rows = []
    for phi in (0.78, 0.79, 0.80, 0.81, 0.82):
        sd = 0.2 * np.exp(-((phi - 0.80) / 0.012) ** 2)
        m = np.clip(0.5 + sd * rng.standard_normal(400), 0, 1)
        name = f"normal-0.2_sigma100_kn2000_n1000_phi{phi:.4f}_seed0_rs0.6608"
        with open(tmp_path / "series" / f"{name}.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["strain", "f_rig", "f_rig_lfdem"])
            for k, v in enumerate(m):
                w.writerow([1 + 0.02 * k, v, min(1.0, v + 0.1)])
        chi = n * np.var(m)
        rows.append(dict(sizes="normal-0.2", sigma=100, kn=2000, n=n, phi=phi, seed=0, radius_scale=0.6608,
                         outcome="done", series=f"series/{name}.csv", f_rig=m.mean(), f_rig_err=0.01, chi=chi,
                         chi_err=0.1 * chi, chi_lfdem=chi, chi_lfdem_err=0.1 * chi, f_rig_lfdem=m.mean() + 0.1,
                         f_rig_lfdem_err=0.01, cpu_seconds=3600, strain_from=1, strain_to=9, n_snapshots=400,
                         n_independent=400, f_rig_incl=m.mean(), f_rig_incl_err=0.01, chi_eq13=1, z=3, z_err=0.01,
                         sliding_fraction=0.2, sliding_fraction_err=0.01, largest_cluster=0.3,
                         largest_cluster_err=0.01, eta_r=(1 - phi / 0.83) ** -2.0,
                         eta_r_err=0.02 * (1 - phi / 0.83) ** -2.0))
    # its bidisperse twin at two φ: one equal to the poly point, one shear-jammed (no steady window)
    rows.append(dict(rows[2], sizes="bidisperse-normal-0.2"))
    rows.append({k: "" for k in rows[0]} | dict(sizes="bidisperse-normal-0.2", sigma=100, kn=2000, n=n, phi=0.82,
                                                 seed=0, radius_scale=0.6608, outcome="jammed", cpu_seconds=60))
    # a second poly seed that jammed at a φ where seed 0 flowed: its CPU still counts
    rows.append({k: "" for k in rows[0]} | dict(sizes="normal-0.2", sigma=100, kn=2000, n=n, phi=rows[2]["phi"],
                                                 seed=1, radius_scale=0.6608, outcome="jammed", cpu_seconds=1800))
    with open(tmp_path / "points.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    # one point with a rigid-pair histogram of known ξ (g − 1 = 0.8 e^{−0.3 r}, Poisson counts, a_rms = 1)
    from analysis.points import write_pairs_csv
    from analysis.structure import PairHistogram

    edges = np.arange(0, 30.01, 0.5)
    shell = np.pi * (edges[1:] ** 2 - edges[:-1] ** 2)
    rc = 0.5 * (edges[1:] + edges[:-1])
    counts = rng.poisson(40.0 * shell * (1 + 0.8 * np.exp(-0.3 * rc)), size=(400, rc.size)).astype(float)
    (tmp_path / "pairs").mkdir()
    write_pairs_csv(tmp_path / "pairs" / Path(rows[2]["series"]).name, np.arange(400) * 0.02,
                    PairHistogram(edges, counts, np.full(400, 40.0), np.full(400, 60.0), np.full(400, 0.1),
                                  np.ones(400)), 1.0)
    import subprocess

    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "rigidity_report.py"), str(tmp_path)],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    fits = json.loads((tmp_path / "fits.json").read_text())
    f = fits["normal-0.2|sigma=100|kn=2000|n=1000|rs=0.6608"]
    xi = f["xi"]["0.8000"]
    assert abs(xi["xi_gr"] - np.log(0.01 / 0.8) / -0.3) < 4 * xi["xi_gr_err"] and xi["xi_gr_window"][0] == 4.25
    assert "xi_gr" not in f["xi"].get("0.7800", {}) and (tmp_path / "xi.png").exists()
    assert "ξ, g(r) tail" in (tmp_path / "table.md").read_text()
    mp = f["maron_pierce"]  # the rheology of the same points: η_r = (1 − φ/0.83)^−2 exactly
    assert mp["status"] == "ok" and mp["phi_J"] == pytest.approx(0.83, abs=1e-4) and mp["b"] == pytest.approx(2.0, abs=1e-2)
    assert f["phi_c"]["status"] == "ok" and abs(f["phi_c"]["phi_c"] - 0.80) < 0.004
    assert f["phi_c"]["phi_c_err"] > 0 and f["cpu_hours"] == pytest.approx(5.5)
    assert json.loads((tmp_path / "fits.json").read_text()) and (tmp_path / "f_rig_chi.png").exists()
    th = json.loads((tmp_path / "fits.json").read_text())["thirds_check"]  # stationary series: no drift flagged
    assert th["n_runs"] == 6 and len(th["flagged"]) <= 1 and "Thirds check" in (tmp_path / "table.md").read_text()
    assert not (tmp_path / "f_rig_chi_other.png").exists()  # only N = 1000 at the campaign's reading here
    comp = f["poly_vs_twin"]  # a jammed point is named as such, not given a z of nan
    assert comp["z_scores"] == {"0.8000": {"f_rig": 0.0, "chi": 0.0}} and comp["jammed"] == {"0.8200": ["twin"]}
    assert "| 0.8200 | jammed (twin) |" in (tmp_path / "table.md").read_text()
    summary = [ln for ln in (tmp_path / "table.md").read_text().splitlines() if ln.startswith("| normal-0.2, σ = 100")]
    assert len(summary) == 1 and f"| {f['phi_c']['phi_c']:.4f} ± " in summary[0] and "| not yet fitted |" in summary[0]


def test_the_issue_figure_holds_the_n1000_curves_and_other_sizes_go_to_their_own():
    from analysis import campaign as rigidity_report

    assert rigidity_report.is_main_curve("normal-0.2|sigma=100|kn=2000|n=1000|rs=0.6608")
    assert rigidity_report.is_main_curve("lognormal-0.448|sigma=25|kn=500|n=1000|rs=0.7824")
    assert not rigidity_report.is_main_curve("normal-0.2|sigma=100|kn=2000|n=2000|rs=0.6608")  # FSS size
    assert not rigidity_report.is_main_curve("normal-0.2|sigma=100|kn=2000|n=1000|rs=1")  # the A5 reading


def test_shipped_rigidity_config_is_the_issue_scene():
    from analysis import campaign_driver as rc

    from jaxsusp.config import load_toml

    cfg = load_toml(ROOT / "examples" / "rigidity_n1000_sigma100.toml")
    st = rc.settings(cfg, ROOT)
    assert st["snapshot_interval"] <= 0.02 and st["transient"] >= 1.0 and st["chunk"] <= 50
    pts = rc.expand(cfg, with_strain=True)
    assert all((s.sigma, s.kn, s.mu, s.kt_ratio, s.n) == (100.0, 2000.0, 0.5, 0.9, 1000) for s, _ in pts)
    assert {s.sizes for s, _ in pts} == {"normal-0.2", "bidisperse-normal-0.2"}
    assert all(s.radius_scale == pytest.approx(1 / np.sqrt(np.mean(s.particle_radii() ** 2 / s.radius_scale**2)))
               for s, _ in pts[:2])  # a = rms radius (A5)
    phis = sorted({s.phi for s, _ in pts if s.sizes == "normal-0.2"})
    coarse = [p for p in phis if abs(p * 100 - round(p * 100)) < 1e-9]
    assert np.all(np.diff(coarse) <= 0.0100001)
    near = [p for p in phis if abs(p - 0.805) <= 0.015]
    assert len(near) >= 7 and np.max(np.diff(near)) <= 0.005 + 1e-9


def test_runs_of_other_seeds_at_one_phi_are_pooled():
    from analysis import campaign as rigidity_report

    rng = np.random.default_rng(1)
    a, b = 0.3 + 0.02 * rng.standard_normal(100), 0.4 + 0.02 * rng.standard_normal(300)
    base = dict(sizes="normal-0.2", n="1000", phi="0.8", outcome="done", n_snapshots="0", n_independent="10",
                cpu_seconds="100", chi="0", chi_err="1.0", f_rig_err="0.01")
    ra = dict(base, seed="0", n_snapshots="100", f_rig=str(a.mean()))
    rb = dict(base, seed="1", n_snapshots="300", f_rig=str(b.mean()), f_rig_err="0.02")
    row, ser = rigidity_report.pool([(ra, {"f_rig": a}), (rb, {"f_rig": b})])
    assert row["seed"] == "0+1" and row["n_snapshots"] == "400" and float(row["cpu_seconds"]) == 200  # an integer count
    assert float(row["f_rig"]) == pytest.approx(0.25 * a.mean() + 0.75 * b.mean())
    # the larger of the combined errors and the between-seed scatter (here the scatter: means 0.3 and 0.4)
    assert float(row["f_rig_err"]) == pytest.approx(max(np.hypot(0.25 * 0.01, 0.75 * 0.02),
                                                        np.std([a.mean(), b.mean()], ddof=1) / np.sqrt(2)))
    assert float(row["f_rig_err"]) > np.hypot(0.25 * 0.01, 0.75 * 0.02)
    rc = dict(rb, f_rig=str(a.mean() + 1e-4))  # two agreeing seeds: the combined errors stand
    assert float(rigidity_report.pool([(ra, {"f_rig": a}), (rc, {"f_rig": b})])[0]["f_rig_err"]) == \
        pytest.approx(np.hypot(0.25 * 0.01, 0.75 * 0.02))
    pooled = np.concatenate([a, b])
    assert ser["f_rig"].size == 400 and float(row["chi"]) == pytest.approx(1000 * np.var(pooled))
    assert float(row["chi"]) > 1000 * max(np.var(a), np.var(b))  # the between-seed spread is part of χ
    assert rigidity_report.pool([(ra, {"f_rig": a})])[0] is ra
    # a seed that jammed where others flowed: the flowing seeds make the point, the jammed run stays with it
    rj = dict(base, seed="2", outcome="jammed", cpu_seconds="50")
    row, ser = rigidity_report.pool([(ra, {"f_rig": a}), (rj, None)])
    assert row["f_rig"] == ra["f_rig"] and ser["f_rig"] is a and row["_others"] == [rj] and "_others" not in ra
    row, _ = rigidity_report.pool([(ra, {"f_rig": a}), (rj, None), (rb, {"f_rig": b})])
    assert row["seed"] == "0+1" and row["_others"] == [rj]
    row, ser = rigidity_report.pool([(rj, None), (dict(rj, seed="3"), None)])  # none flowed: one row, both kept
    assert ser is None and row["seed"] == "2" and [r["seed"] for r in row["_others"]] == ["3"]


def test_another_step_setting_is_another_curve_and_the_settings_table_compares_to_the_finest(tmp_path):
    from analysis import campaign as rigidity_report

    base = dict(sizes="normal-0.2", sigma="100", kn="2000", n="1000", phi="0.805", seed="0", radius_scale="0.6608")
    assert rigidity_report.curve_key(base) == "normal-0.2|sigma=100|kn=2000|n=1000|rs=0.6608"  # older rows: no setting
    assert rigidity_report.curve_key(dict(base, disp_max="0.002", cg_rtol="0.0001")) == rigidity_report.curve_key(base)
    assert rigidity_report.curve_key(dict(base, disp_max="0.001", cg_rtol="0.001")).endswith("|disp=0.001|cg=0.001")
    assert rigidity_report.label(rigidity_report.curve_key(dict(base, disp_max="0.001", cg_rtol="0.001"))) == \
        "normal-0.2 (disp 0.001, rtol 0.001)"  # the legends tell the settings apart
    assert rigidity_report.label(rigidity_report.curve_key(base)) == "normal-0.2"

    cols = [c for c, _ in rigidity_report.SETTING_COLUMNS]

    def row(disp, cg, value, err):
        r = dict(base, disp_max=disp, cg_rtol=cg, outcome="done", n_independent="50", strain_to="4",
                 steps_per_strain="1000", cpu_seconds="400")
        r.update({c: str(value) for c in cols})
        r.update({c + "_err": str(err) for c in cols})
        return r

    for name, rows in (("ref", [row("0.002", "0.0001", 1.0, 0.1), row("0.001", "0.001", 2.0, 0.1)]),
                       ("chk", [row("0.001", "0.0001", 1.5, 0.1), row("0.0005", "0.001", 2.0, 0.3)])):
        (tmp_path / name).mkdir()
        with open(tmp_path / name / "points.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    text = rigidity_report.settings_table(tmp_path / "ref", tmp_path / "chk")
    lines = [ln for ln in text.splitlines() if ln.startswith("| 0.805")]
    assert [ln.split(" | ")[2:4] for ln in lines] == [["0.002", "0.0001"], ["0.001", "0.001"], ["0.001", "0.0001"],
                                                     ["0.0005", "0.001"]]  # coarsest first, all four settings
    z = [ln for ln in text.splitlines() if ln.startswith("| z (this − 0.0005/0.001)")]
    assert len(z) == 3
    assert z[0].split(" | ")[5].strip() == f"{(1.0 - 2.0) / np.hypot(0.1, 0.3):+.1f}"
    assert z[1].split(" | ")[5].strip() == "+0.0"


def test_transient_check_sees_a_drift_and_not_noise():
    from analysis import campaign as rigidity_report

    rng = np.random.default_rng(7)
    row = {"n": "1000"}

    def series(drift):
        s = np.linspace(1, 4, 151)
        return {"strain": s, "f_rig": 0.3 + 0.02 * rng.standard_normal(151),
                "n_contacts": 1500 + drift * (s - 1) + 5 * rng.standard_normal(151)}

    flat = rigidity_report.transient_check({"c": [(row, series(0.0)) for _ in range(30)]})
    assert abs(flat["z"]["mean_z"]) < 4 * flat["z"]["mean_z_err"] and abs(flat["f_rig"]["mean_z"]) < 0.8
    # a pooled point (two seeds whose levels differ) is checked run by run, not seed against seed
    pooled = [(dict(row, _series_list=[series(0.0), dict(series(0.0), f_rig=0.6 + 0.02 * rng.standard_normal(151))]),
               None) for _ in range(15)]
    for r, _ in pooled:
        r["_series_list"][1]["n_contacts"] = r["_series_list"][1]["n_contacts"] + 200
    pooled = [(r, {"strain": np.r_[s0["strain"], s0["strain"]]}) for r, _ in pooled for s0 in [r["_series_list"][0]]]
    pc = rigidity_report.transient_check({"c": pooled})
    assert pc["f_rig"]["n_runs"] == 30 and abs(pc["f_rig"]["mean_z"]) < 0.8 and pc["z"]["max_abs_z"] < 5
    rising = rigidity_report.transient_check({"c": [(row, series(20.0)) for _ in range(30)]})
    assert rising["z"]["mean_z"] < -3 and rising["z"]["frac_abs_z_gt_2"] > 0.9  # Z still rising: z < 0 everywhere


def test_replicate_check_measures_how_far_errors_under_state_the_scatter():
    from analysis import campaign as rigidity_report

    rng = np.random.default_rng(3)

    def curves(scatter_factor, n_points=200, k=2):
        pts = []
        for _ in range(n_points):
            e = rng.uniform(0.01, 0.05, size=k)  # quoted errors, different per run
            x = 0.5 + scatter_factor * e * rng.standard_normal(k)
            runs = [{c: str(v) for c in rigidity_report.REPLICATE_COLUMNS} | {c + "_err": str(s) for c in
                    rigidity_report.REPLICATE_COLUMNS} for v, s in zip(x, e)]
            pts.append(({"_rows": runs}, None))
        pts.append(({"f_rig": "0.1", "f_rig_err": "0.01"}, None))  # a single-seed point takes no part
        return {"c": pts}

    honest = rigidity_report.replicate_check(curves(1.0))
    assert honest["f_rig"]["dof"] == 200 and honest["f_rig"]["points"] == 200
    assert abs(honest["f_rig"]["birge_ratio"] - 1.0) < 0.15 and honest["f_rig"]["p_value"] > 0.01
    under = rigidity_report.replicate_check(curves(2.0, k=3))
    assert under["chi"]["dof"] == 400
    assert abs(under["chi"]["birge_ratio"] - 2.0) < 0.25 and under["chi"]["p_value"] < 1e-6


def test_a_chi_rise_cut_by_jamming_is_named_so():
    from analysis import campaign as rigidity_report

    rng = np.random.default_rng(1)
    pts = [({"phi": str(p)}, {"f_rig": 0.5 + sd * rng.standard_normal(200)})
           for p, sd in ((0.80, 0.05), (0.8025, 0.1), (0.805, 0.2))]
    pts.append(({"phi": "0.8075", "outcome": "jammed"}, None))
    fit = rigidity_report.fit_curve_phi_c(pts, "f_rig", 1000)
    st = fit["status"]
    assert st.startswith("peak not bracketed (chi maximum at phi = 0.8050") and "0.8075, shear-jammed" in st
    assert fit["edge_phi"] == 0.805 and fit["jammed_next"] == 0.8075
    st = rigidity_report.fit_curve_phi_c(pts[:3], "f_rig", 1000)["status"]  # no jammed point: the plain edge message
    assert st.endswith("the edge of the range)")


def test_the_window_scan_recovers_a_known_vertex_and_says_where_it_cannot():
    """issue 27 item 1's window sensitivity: on an exact log-parabola every window finds the vertex; a
    parabola skewed by a cubic term moves with the window (the sensitivity is not zero where it should not
    be); a window with too few points, or one that does not bracket the maximum, gives None."""
    from analysis import campaign

    phi = np.round(np.arange(0.790, 0.8176, 0.0025), 5)
    vertex = 0.8043
    chi = np.exp(5.0 - (phi - vertex) ** 2 / (2 * 0.004 ** 2))
    scan = campaign.window_scan(phi, chi)
    assert list(scan) == [f"{h:g}" for h in campaign.WINDOW_SCAN]
    assert all(v == pytest.approx(vertex, abs=1e-10) for v in scan.values())
    skewed = np.exp(np.log(chi) + 2e6 * (phi - vertex) ** 3)
    moved = [v for v in campaign.window_scan(phi, skewed).values() if v is not None]
    assert len(moved) >= 3 and max(moved) - min(moved) > 1e-4
    assert campaign.window_scan(phi, chi, half_widths=(0.001,)) == {"0.001": None}  # one point: no fit
    edge = np.exp(-((phi - 0.790) / 0.01) ** 2)  # maximum at the first point: not bracketed
    assert all(v is None for v in campaign.window_scan(phi, edge).values())
    # through the curve fit: the scan and its spread ride along with φ_c
    rng = np.random.default_rng(3)
    pts = [({"phi": str(p)}, {"f_rig": 0.5 + np.sqrt(c / 1000) * rng.standard_normal(400)})
           for p, c in zip(phi, chi)]
    fit = campaign.fit_curve_phi_c(pts, "f_rig", 1000)
    assert fit["status"] == "ok" and set(fit["window_scan"]) == set(scan)
    finite = [v for v in fit["window_scan"].values() if v is not None]
    assert fit["window_spread"] == pytest.approx(max(finite) - min(finite))
    assert abs(fit["phi_c"] - vertex) < 0.002
    assert "lower bound" in fit["error_level"]  # one seed per point: the snapshot level only
    # the error level: seeds at the three points nearest the maximum (the issue's rule) is named as such
    k = int(np.argmax([c for c in chi]))
    nearest = set(np.argsort(np.abs(phi - phi[k]), kind="stable")[:3].tolist())
    seeded = []
    for i, (row, ser) in enumerate(pts):
        if i in nearest:
            other = {"f_rig": 0.5 + np.sqrt(chi[i] / 1000) * rng.standard_normal(400)}
            row = dict(row, _series_list=[ser, other])
        seeded.append((row, ser))
    fit2 = campaign.fit_curve_phi_c(seeded, "f_rig", 1000)
    level = fit2["error_level"]
    assert level.startswith("seeds at the three points nearest the maximum") and "lower bound" not in level
    # n_seeds (fits.json) counts the same three points as the error level, not the three nearest the vertex
    assert fit["seeds_nearest"] == 1 and fit2["seeds_nearest"] == 2 and campaign.n_seeds(seeded, fit2) == 2
    # the estimand's check: with one run per φ the runs' own χ is the pooled χ, the same vertex
    assert fit["phi_c_per_run_chi"] == pytest.approx(fit["phi_c"], abs=1e-12)
    # a second seed whose mean f_rig is offset at the two points above the maximum only: the pooled χ gains that
    # between-seed spread there and its vertex moves up; the mean of the runs' own χ does not see it
    above = [i for i in np.argsort(phi) if phi[i] > phi[k]][:2]
    lopsided = []
    for i, (row, ser) in enumerate(pts):
        if i in above:
            # the same fluctuation, a mean 3 of its sd away: each run's χ unchanged, the pooled one × 3.25
            other = {"f_rig": ser["f_rig"] + 3.0 * np.std(ser["f_rig"])}
            row = dict(row, _series_list=[ser, other])
            ser = {"f_rig": np.concatenate([ser["f_rig"], other["f_rig"]])}
        lopsided.append((row, ser))
    fit3 = campaign.fit_curve_phi_c(lopsided, "f_rig", 1000)
    from analysis.phi_c import fit_phi_c

    own = np.array([np.var(s["f_rig"]) * 1000 for _, s in pts])  # each run's χ: the original series'
    oracle = fit_phi_c(phi, own, window=tuple(fit3["window"]), n_boot=0).phi_c
    assert fit3["phi_c_per_run_chi"] == pytest.approx(oracle, abs=1e-12) and abs(oracle - vertex) < 0.002
    assert fit3["phi_c"] - fit["phi_c"] > 5e-4 and fit3["phi_c"] - fit3["phi_c_per_run_chi"] > 5e-4


def test_a_peak_sharper_than_the_window_is_fitted_in_a_narrower_one_and_says_so():
    """A χ peak that rises by a step (a shoulder at 0.7975, three points below the maximum, then a narrow peak;
    the σ = 25 / k_n = 2000 normal-0.4 shape) defeats the ±0.0075 parabola; the fit narrows to the next
    half-width that brackets the maximum with >= 4 points, recovers the vertex and records why. A gentle peak
    keeps the ±0.0075 window; a coarse grid is not narrowed, and where its window fails the fit fails with the
    reason; a failure other than "no peak in the window" is not narrowed."""
    from analysis import campaign

    rng = np.random.default_rng(5)
    phi = np.round(np.arange(0.7875, 0.80751, 0.0025), 5)
    vertex = 0.8052
    log_chi = np.where(phi >= 0.80, 4.8 - (phi - vertex) ** 2 / (2 * 0.0015 ** 2), np.where(phi >= 0.7975, 2.6, -3.0))

    def points(lc, grid=phi):
        return [({"phi": str(p)}, {"f_rig": 0.5 + np.sqrt(np.exp(c) / 1000) * rng.standard_normal(400)})
                for p, c in zip(grid, lc)]

    fit = campaign.fit_curve_phi_c(points(log_chi), "f_rig", 1000)
    assert fit["half_width"] == 0.0055 and fit["window"] == [0.8, 0.8075]
    assert fit["windows_tried"]["0.0075"].startswith(("parabola vertex", "log chi has no maximum"))
    # the peak sits one grid step below the last point: the seed bootstrap does not bound it above
    assert fit["status"].startswith("interval open above") and fit["ci68"][1] is None and fit["open"] == "above"
    assert fit["censored"][1] > 0.16 and abs(fit["phi_c_point"] - vertex) < 5e-4 and fit["ci68"][0] < vertex
    gentle = campaign.fit_curve_phi_c(points(5.0 - (phi - vertex) ** 2 / (2 * 0.004 ** 2)), "f_rig", 1000)
    assert gentle["status"] == "ok" and gentle["half_width"] == 0.0075 and gentle["window_narrowed"] is None
    # a coarse grid: only ±0.0105 brackets the maximum, and its parabola's vertex falls outside
    coarse = np.array([0.77, 0.78, 0.79, 0.80, 0.8075, 0.81])
    failed = campaign.fit_curve_phi_c(points([-3, -2.0, 2.9, 3.5, -1, 2.9], coarse), "f_rig", 1000)
    assert failed["status"].startswith("fit failed: parabola vertex") and "phi_c" not in failed
    assert list(failed["windows_tried"]) == ["0.0105"]
    # a failure that is not "no peak in the window" is not narrowed: χ = 0 at a point of the window
    flat = points(log_chi)
    flat[6] = (flat[6][0], {"f_rig": np.full(400, 0.5)})  # 0.8025: every snapshot alike, χ = 0
    zero = campaign.fit_curve_phi_c(flat, "f_rig", 1000)
    assert zero["status"].startswith("fit failed: chi must be > 0") and list(zero["windows_tried"]) == ["0.0075"]


def test_results_md_blocks_are_replaced_from_table_md(tmp_path):
    from analysis import campaign as rigidity_report

    table = tmp_path / "table.md"
    table.write_text("| scene (N = 1000) | a |\n|---|---|\n| x | 1 |\n\n| curve | φ | outcome |\n|---|\n| p | 2 |\n\n"
                     "| poly vs twin | φ |\n| q | 3 |\n\n| curve | Maron-Pierce φ_J |\n| r | 4 |\n")
    md = tmp_path / "R.md"
    md.write_text("intro\n<!-- rigidity-summary:begin -->\nold\n<!-- rigidity-summary:end -->\nmiddle\n"
                  "<!-- rigidity-tables:begin -->\nold\nold\n<!-- rigidity-tables:end -->\nend\n")
    assert rigidity_report.update_results_md(md, table) == ["rigidity-summary", "rigidity-tables"]
    out = md.read_text()
    assert "old" not in out and out.startswith("intro\n<!-- rigidity-summary:begin -->\n| scene (N = 1000) | a |")
    assert "| x | 1 |\n<!-- rigidity-summary:end -->\nmiddle" in out and "| q | 3 |\n<!-- rigidity-tables:end -->\nend" in out
    assert "Maron" not in out
    again = md.read_text()
    rigidity_report.update_results_md(md, table)
    assert md.read_text() == again  # idempotent


def test_the_cost_estimate_takes_the_nearest_measured_points_and_scales_with_n():
    from analysis.campaign_driver import COST_N_EXPONENT, estimate_cpu_hours

    def row(n, phi, cpu, sizes="normal-0.2", outcome="done", strain=4.0, sigma=100):
        return {"sizes": sizes, "sigma": str(sigma), "kn": "2000", "n": str(n), "phi": str(phi), "outcome": outcome,
                "cpu_seconds": str(cpu), "strain_to": str(strain), "disp_max": "0.002", "cg_rtol": "0.0001"}

    rows = [row(1000, 0.80, 400), row(1000, 0.805, 800), row(1000, 0.81, 1200), row(1000, 0.74, 40),
            row(1000, 0.806, 99999, outcome="jammed", strain=0.5),  # a partial run: not a cost
            row(1000, 0.805, 99999, sigma=25),  # another condition
            row(4000, 0.805, 3600, sizes="bidisperse-normal-0.2"),
            dict(row(1000, 0.805, 99999), n=""),  # a row without N: ignored, not a crash
            dict(row(1000, 0.805, 99999), cg_rtol="1e-08")]  # another step setting
    sc = Scene(n=1000, phi=0.806, sizes="normal-0.2", sigma=100, kn=2000, disp_max=2e-3, cg_rtol=1e-4)
    h, basis = estimate_cpu_hours(rows, sc, 4.0)
    assert h == pytest.approx(1000 / 3600) and "2 points at N = 1000" in basis  # median of 0.805, 0.81
    assert estimate_cpu_hours(rows, sc, 4.0, nearest=3)[0] == pytest.approx(800 / 3600)  # and 0.80
    h2, _ = estimate_cpu_hours(rows, sc, 8.0)
    assert h2 == pytest.approx(2 * h)  # per unit strain
    # N = 2000: nearer (in log N) to 1000 and 4000 alike; the smaller is taken and scaled
    h3, basis3 = estimate_cpu_hours(rows, Scene(n=2000, phi=0.805, sizes="normal-0.2", sigma=100, kn=2000,
                                                disp_max=2e-3, cg_rtol=1e-4), 4.0)
    assert h3 == pytest.approx(1000 / 3600 * 2 ** COST_N_EXPONENT) and "N = 1000" in basis3  # 0.81 before 0.80
    # another size preset only where the same one has none at that N
    h4, basis4 = estimate_cpu_hours(rows, Scene(n=4000, phi=0.805, sizes="normal-0.2", sigma=100, kn=2000,
                                                disp_max=2e-3, cg_rtol=1e-4), 4.0)
    assert h4 == pytest.approx(1.0) and "other size presets" in basis4
    h5, basis5 = estimate_cpu_hours(rows, Scene(n=1000, phi=0.8, sizes="normal-0.2", sigma=50, kn=2000,
                                                disp_max=2e-3, cg_rtol=1e-4), 4.0)
    assert np.isnan(h5) and basis5 == "no measured point"
    # a preset without points of its own: the other poly preset nearest in α (cost grows with the size
    # ratio), not the nearest φ of any preset; a twin's own kind first
    rows25 = [row(1000, 0.80, 400, sizes="normal-0.28", sigma=25), row(1000, 0.80, 1600, sizes="normal-0.48", sigma=25),
              row(1000, 0.80, 99999, sizes="bidisperse-normal-0.4", sigma=25),
              row(1000, 0.78, 99999, sizes="not-a-preset", sigma=25)]  # a name that is not one: never the nearest
    for sizes, cpu, near_name in (("normal-0.4", 1600, "normal-0.48"), ("normal-m1.5-sd0.3", 400, "normal-0.28"),
                                  ("bidisperse-normal-0.28", 99999, "bidisperse-normal-0.4")):
        h6, basis6 = estimate_cpu_hours(rows25, Scene(n=1000, phi=0.78, sizes=sizes, sigma=25, kn=2000,
                                                      disp_max=2e-3, cg_rtol=1e-4), 4.0)
        assert h6 == pytest.approx(cpu / 3600), sizes
        assert f"the nearest in α, {near_name}, α" in basis6 and "φ 0.8" in basis6


def test_the_list_totals_only_what_it_could_estimate_and_says_what_it_could_not(tmp_path):
    import csv

    from analysis.campaign_driver import list_points

    cfg = {"campaign": {"name": "t", "runs": str(tmp_path / "runs")},
           "scene": {"n": 100, "sigma": 100, "kn": 2000, "disp_max": 2e-3, "cg_rtol": 1e-4},
           "points": [{"sizes": ["bidisperse-normal-0.2"], "phi": [0.70, 0.72]}]}
    lines = list_points(cfg, tmp_path)
    assert len(lines) == 3 and all("cost not estimated (no measured point)" in ln for ln in lines[:2])
    assert lines[2] == "# to run: 2 points, none estimated (no measured point of their σ, k_n and setting)"
    # one measured point of the same condition (φ = 0.74, not in the list): both estimated from it
    (tmp_path / "results" / "t").mkdir(parents=True)
    row = {"sizes": "bidisperse-normal-0.2", "sigma": "100", "kn": "2000", "n": "100", "phi": "0.74",
           "outcome": "done", "cpu_seconds": "360", "strain_to": "4.0", "disp_max": "0.002", "cg_rtol": "0.0001",
           "seed": "0", "radius_scale": "1.0"}
    with open(tmp_path / "results" / "t" / "points.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(row))
        w.writeheader()
        w.writerow(row)
    lines = list_points(cfg, tmp_path)
    assert all("≈ 0.10 CPU-h (1 point at N = 100, φ 0.74)" in ln for ln in lines[:2])
    assert lines[2].startswith("# to run: 2 points, ≈ 0.2 CPU-h if every one flows") and "not estimated" not in lines[2]
    # another condition added to the list: counted, left out of the total, and named as such
    cfg["points"].append({"sizes": ["bidisperse-normal-0.2"], "phi": [0.70], "sigma": 25})
    lines = list_points(cfg, tmp_path)
    assert "≈ 0.2 CPU-h for the 2 estimated" in lines[-1] and "1 without a measured point" in lines[-1]
    # a new campaign without points of its own (a new material): estimated from the other campaigns' points
    cfg2 = {**cfg, "campaign": {"name": "new", "runs": str(tmp_path / "runs")},
            "points": [{"sizes": ["normal-m1.5-sd0.3"], "phi": [0.73]}]}
    # a run file in progress: how far it got (read beside the writer); one without rows says so
    import h5py

    (tmp_path / "runs").mkdir(exist_ok=True)
    name = lines[0].split()[0]
    with h5py.File(tmp_path / "runs" / f"{name}.h5", "w") as f:
        f.create_dataset("rheology/strain", data=[0.5, 1.25])
    got = list_points(cfg, tmp_path)
    assert got[0] == (f"{name}  exists (at strain 1.25 of 4)  ≈ 0.07 CPU-h (1 point at N = 100, φ 0.74; for the "
                      "2.75 strain left)")  # 360 CPU-s over 4 strain units: 90 s a unit, 2.75 units left
    assert got[-1].startswith("# to run: 3 points, ≈ 0.2 CPU-h for the 2 estimated")
    with h5py.File(tmp_path / "runs" / f"{name}.h5", "w") as f:
        f.create_group("rheology")
    assert list_points(cfg, tmp_path)[0].startswith(f"{name}  exists (no rows yet)")
    from analysis.campaign_driver import _claim

    with _claim(tmp_path / "runs" / f"{name}.point"):  # a campaign process holds the point: said so
        assert list_points(cfg, tmp_path)[0].startswith(f"{name}  exists, running now in another process (no rows")
    assert "running now" not in list_points(cfg, tmp_path)[0]  # released (and list took no claim of its own)
    lines = list_points(cfg2, tmp_path)
    assert ("≈ 0.10 CPU-h (1 point at N = 100 (other size presets: the nearest in α, bidisperse-normal-0.2, "
            "α 0.133 against 0.200), φ 0.74, from the other campaigns' points)") in lines[0]


def test_long_runs_are_judged_and_short_ones_left_out():
    """analysis.campaign.long_runs (issue 27 item 5): a run extended to strain 8 with a transient in its first
    window is called a transient with its start inside the first window; a strain-4 run is not listed."""
    from analysis import campaign

    rng = np.random.default_rng(5)
    g = np.round(np.arange(1.0, 8.0001, 0.02), 4)
    noise = np.empty(g.size)
    noise[0] = rng.standard_normal()
    for t in range(1, g.size):
        noise[t] = 0.8 * noise[t - 1] + rng.standard_normal()
    f = 0.5 + 0.06 * noise + 0.5 * np.exp(-(g - 1) / 0.5)
    long_row = {"phi": "0.8025", "seed": "0", "n": "1000"}
    short = g <= 4.0
    curves = {"normal-0.2|sigma=100": [(long_row, {"strain": g, "f_rig": f}),
                                       ({"phi": "0.805", "seed": "0", "n": "1000"}, {"strain": g[short], "f_rig": f[short]})]}
    out = campaign.long_runs(curves)
    assert len(out) == 1 and out[0]["phi"] == 0.8025 and out[0]["verdict"] == "transient"
    assert 1.0 < out[0]["start"] < 4.0 and out[0]["rest"]["f_rig"] < out[0]["first"]["f_rig"]
    assert out[0]["whole"]["chi"] == pytest.approx(1000 * np.var(f))


def test_every_committed_campaign_config_expands_to_valid_scenes():
    """Each examples/*.toml with [[points]] builds every point's Scene (sizes names, ranges, the rms reading)
    and its settings — a typo in a config is found here, not hours into a campaign. Member names are unique
    per config (one run file per point)."""
    import tomllib

    from analysis import campaign_driver as driver

    root = Path(__file__).resolve().parents[1]
    configs = [p for p in sorted((root / "examples").glob("*.toml")) if "points" in tomllib.loads(p.read_text())]
    assert len(configs) >= 10
    for p in configs:
        cfg = tomllib.loads(p.read_text())
        pts = driver.expand(cfg, with_strain=True)
        assert pts, p.name
        names = [driver.member_name(sc) for sc, _ in pts]
        assert len(set(names)) == len(names), p.name
        assert all(s > driver.settings(cfg, root)["transient"] for _, s in pts), p.name
    # every committed queue names configs that exist and expand
    from analysis.campaign_queue import queue_entries

    queues = sorted((root / "examples").glob("queue_*.toml"))
    assert queues and all(queue_entries(tomllib.loads(q.read_text()), q.parent) for q in queues)


def test_a_points_table_takes_single_values_and_names_a_wrong_field():
    """``sizes = "normal-0.2"`` is one name (not its letters), ``phi = 0.8`` one φ; a φ or strain that is not a
    number, or a table without sizes / phi, is refused naming the table and the field."""
    from analysis import campaign_driver as driver

    cfg = {"campaign": {"name": "t"}, "scene": {"n": 100, "sigma": 25, "kn": 2000},
           "points": [{"sizes": "normal-0.2", "phi": 0.8}]}
    (sc,) = driver.expand(cfg)
    assert (sc.sizes, sc.phi, sc.n) == ("normal-0.2", 0.8, 100)
    assert driver.expand({**cfg, "points": [{"sizes": ["normal-0.2"], "phi": [0.8]}]}) == [sc]
    for table, msg in (({"sizes": "normal-0.2", "phi": ["0.8"]}, "[[points]] table 2: phi must be a number, got '0.8'"),
                       ({"sizes": "normal-0.2", "phi": 0.8, "strain": "4"}, "table 2: strain must be a number"),
                       ({"sizes": "normal-0.2", "phi": True}, "phi must be a number, got True"),
                       ({"phi": 0.8}, "table 2: every [[points]] table needs 'sizes' and 'phi'")):
        with pytest.raises(ValueError) as e:
            driver.expand({**cfg, "points": [cfg["points"][0], table]})
        assert msg in str(e.value)


def test_a_packing_seed_that_jammed_skips_its_higher_points(tmp_path):
    """``skip_above_jam = true`` (a [[points]] table's rule): a point is skipped where its packing seed (every
    scene field and the step setting but φ) is recorded jammed at a lower φ, also when that lower point jams
    earlier in the same run; another seed, another condition or an unconditional listing still runs; while the
    lower point runs in another process, the point waits at the end of the queue for it; `list` says which
    points will be skipped and leaves them out of what remains. A non-boolean value names its table."""
    import subprocess
    import sys as _sys

    from analysis import campaign_driver as rc

    scene = {"n": 100, "sigma": 25, "kn": 2000, "radius_scale": 1.0, "disp_max": 2e-3, "cg_rtol": 1e-4}
    cfg = {"campaign": {"name": "c", "runs": str(tmp_path / "runs"), "strain": 1.0}, "scene": scene,
           "points": [{"sizes": "normal-0.2", "phi": [0.80, 0.81], "seed": [0, 1, 2], "skip_above_jam": True},
                      {"sizes": "normal-0.2", "phi": 0.82, "seed": 0}]}
    pts = rc.expand(cfg, with_rules=True)
    assert [(sc.phi, sc.seed, c) for sc, _, c in pts] == [
        (0.80, 0, True), (0.80, 1, True), (0.80, 2, True), (0.81, 0, True), (0.81, 1, True), (0.81, 2, True),
        (0.82, 0, False)]
    # listed again without the rule: unconditional
    again = {**cfg, "points": cfg["points"] + [{"sizes": "normal-0.2", "phi": 0.81, "seed": 2}]}
    assert [c for sc, _, c in rc.expand(again, with_rules=True) if (sc.phi, sc.seed) == (0.81, 2)] == [False]
    assert rc.expand(cfg) == [sc for sc, _, _ in pts] and rc.expand(cfg, with_strain=True)[0] == (pts[0][0], 1.0)
    with pytest.raises(ValueError, match=r"\[\[points\]\] table 2: skip_above_jam must be true or false, got 'yes'"):
        rc.expand({**cfg, "points": [cfg["points"][1], {**cfg["points"][1], "skip_above_jam": "yes"}]})

    st = rc.settings(cfg, tmp_path)
    st["runs"].mkdir(parents=True)
    st["results"].mkdir(parents=True)
    base = {"sizes": "normal-0.2", "sigma": "25", "kn": "2000", "n": "100", "radius_scale": "1",
            "disp_max": "0.002", "cg_rtol": "0.0001"}
    rows = [dict(base, phi="0.8", seed="0", outcome="jammed", jammed_strain="0.7"),
            dict(base, phi="0.79", seed="1", outcome="jammed", sigma="100"),   # another condition
            dict(base, phi="0.79", seed="2", outcome="done", strain_to="1.0")]  # flowed below
    rc.write_csv(st["results"] / "points.csv", list(rows[0]) + ["seed", "strain_to", "outcome", "jammed_strain"],
                 rows)
    by = {(sc.phi, sc.seed): sc for sc, _, _ in pts}
    assert float(rc.jammed_below(st, by[0.81, 0])["phi"]) == 0.8 and rc.jammed_below(st, by[0.82, 0]) is not None
    assert rc.jammed_below(st, by[0.80, 0]) is None  # the jam itself is not below it
    assert rc.jammed_below(st, by[0.81, 1]) is None and rc.jammed_below(st, by[0.81, 2]) is None
    lines = rc.list_points(cfg, tmp_path)
    assert "(skipped: its packing seed jammed at φ = 0.8; skip_above_jam)" in lines[3]
    assert "runs unless its seed jams at a lower φ first" in lines[1] and lines[-1].startswith("# to run: 5 points")

    # seed 2's 0.80 is running in another process: its 0.81 waits at the end, after the unconditional 0.82
    claim = st["runs"] / f"{rc.member_name(by[0.80, 2])}.point"
    holder = subprocess.Popen([_sys.executable, "-c", "import fcntl, sys, time; f = open(sys.argv[1], 'a'); "
                               "fcntl.flock(f, fcntl.LOCK_EX); print('held', flush=True); time.sleep(3)",
                               str(claim)], stdout=subprocess.PIPE, text=True)
    ran = []

    def fake_run(sc, target, h5, **kw):
        ran.append((sc.phi, sc.seed))
        out = "jammed" if (sc.phi, sc.seed) == (0.80, 1) else "done"  # seed 1 jams at 0.80 in this run
        return type("R", (), {"outcome": out, "strain": target, "jammed_strain": 0.4 if out == "jammed" else
                              float("nan")})()

    try:
        assert holder.stdout.readline().strip() == "held"
        rc.run_points(cfg, tmp_path, simulate=fake_run)
    finally:
        holder.kill()
        holder.wait()
    # 0.80 seed 0 committed (jammed), seed 2 held elsewhere; 0.81 seed 0 and seed 1 (jammed just now) skipped;
    # 0.82 seed 0 unconditional; then 0.81 seed 2 once the other process let its 0.80 go (it recorded nothing:
    # not jammed, so it runs)
    assert list(dict.fromkeys(ran)) == [(0.80, 1), (0.82, 0), (0.81, 2)]  # each in legs of 0.5
    # the lower point jams in the other process while this one waits: the waiting point is then skipped
    cfg3 = {**cfg, "points": [{"sizes": "normal-0.2", "phi": [0.80, 0.81], "seed": 3, "skip_above_jam": True}]}
    by3 = {sc.phi: sc for sc in rc.expand(cfg3)}
    row = dict(base, phi="0.8", seed="3", outcome="jammed", jammed_strain="0.6")
    script = ("import fcntl, sys, time; sys.path.insert(0, sys.argv[3]); from analysis import campaign_driver as rc; "
              "f = open(sys.argv[1], 'a'); fcntl.flock(f, fcntl.LOCK_EX); print('held', flush=True); time.sleep(2); "
              "p = rc.Path(sys.argv[2]); rows = rc.read_points(p) + [eval(sys.argv[4])]; "
              "rc.write_csv(p, list(rows[0]) + ['seed', 'strain_to', 'outcome', 'jammed_strain'], rows)")
    holder = subprocess.Popen([_sys.executable, "-c", script, str(st["runs"] / f"{rc.member_name(by3[0.80])}.point"),
                               str(st["results"] / "points.csv"), str(Path(__file__).resolve().parents[1]),
                               repr(row)], stdout=subprocess.PIPE, text=True)
    ran.clear()
    try:
        assert holder.stdout.readline().strip() == "held"
        rc.run_points(cfg3, tmp_path, simulate=fake_run)
    finally:
        holder.kill()
        holder.wait()
    assert ran == [] and float(rc.jammed_below(st, by3[0.81])["phi"]) == 0.8


def test_end_by_starts_only_the_points_that_fit_before_it(tmp_path, capsys):
    """``end_by``: a point starts only if its estimated cost (from the measured points, for the strain its run
    file has left) fits in the time left; one that does not, or cannot be estimated, is skipped for this run
    and named, and the queue goes on to cheaper points. ``--end-by``'s clock time is the next such time."""
    import argparse
    import datetime
    import time

    import h5py

    from analysis import campaign_driver as rc
    from jaxsusp.config import end_time

    scene = {"n": 100, "sigma": 25, "kn": 2000, "radius_scale": 1.0, "disp_max": 2e-3, "cg_rtol": 1e-4}
    cfg = {"campaign": {"name": "c", "runs": str(tmp_path / "runs"), "strain": 4.0}, "scene": scene,
           "points": [{"sizes": "normal-0.2", "phi": [0.80, 0.81, 0.74]},
                      {"sizes": "normal-0.4", "phi": 0.80, "sigma": 50}]}  # no measured point of its σ
    st = rc.settings(cfg, tmp_path)
    st["results"].mkdir(parents=True)
    base = {"sizes": "normal-0.2", "sigma": "25", "kn": "2000", "n": "100", "radius_scale": "1", "seed": "0",
            "disp_max": "0.002", "cg_rtol": "0.0001", "outcome": "done", "strain_to": "4.0"}
    # measured: 0.815 costs 3600 CPU-s a strain unit (4 h to strain 4), 0.70 costs 36 (0.04 h)
    rows = [dict(base, phi="0.815", cpu_seconds="14400"), dict(base, phi="0.7", cpu_seconds="144")]
    rc.write_csv(st["results"] / "points.csv", list(rows[0]) + ["cpu_seconds"], rows)
    ran = []

    def fake_run(sc, target, h5, **kw):
        ran.append((sc.sizes, sc.phi))
        return type("R", (), {"outcome": "done", "strain": target, "jammed_strain": float("nan")})()

    # the median of the two nearest (both): 2.02 h a point, which 1 h left does not fit
    rc.run_points(cfg, tmp_path, simulate=fake_run, end_by=time.time() + 3600)
    out = capsys.readouterr().out
    assert ran == [] and out.count("h left before --end-by: skipped for this run") == 4
    assert "≈ 2.02 CPU-h (2 points at N = 100, φ 0.7, 0.815)" in out and "cost not estimated (no measured point)" in out
    orig = rc.estimate_cpu_hours
    try:  # the nearest one point: 0.74 takes 0.70's cost (0.04 h) and fits; 0.80 and 0.81 take 0.815's (4 h)
        rc.estimate_cpu_hours = lambda r, sc, strain, nearest=1: orig(r, sc, strain, nearest)
        rc.run_points(cfg, tmp_path, simulate=fake_run, end_by=time.time() + 3600)
        assert list(dict.fromkeys(ran)) == [("normal-0.2", 0.74)]  # after the two that did not fit; legs of 0.5
        # a run file at strain 3: 0.80's 1 strain unit left costs 1 h, which fits in 2 h (from the start, 4 h,
        # or for the strain reached, 3 h, would not); 0.81 (4 h) still does not
        with h5py.File(st["runs"] / f"{rc.member_name(rc.expand(cfg)[0])}.h5", "w") as f:
            f.create_dataset("rheology/strain", data=[1.0, 3.0])
        ran.clear()
        capsys.readouterr()
        rc.run_points(cfg, tmp_path, simulate=fake_run, end_by=time.time() + 2 * 3600)
        out = capsys.readouterr().out
        assert list(dict.fromkeys(ran)) == [("normal-0.2", 0.80), ("normal-0.2", 0.74)]  # (the fake writes no
        # run file, so 0.74's row holds no strain and it runs again)
        assert "phi0.8100_seed0_rs1.0000: ≈ 4.00 CPU-h (1 point at N = 100, φ 0.815), 2.00 h left" in out
    finally:
        rc.estimate_cpu_hours = orig
    # a deferred point (skip_above_jam, its lower point running elsewhere) that does not fit is skipped
    # without waiting for that run to end
    import subprocess
    import sys as _sys

    cfg2 = {**cfg, "points": [{"sizes": "normal-0.2", "phi": [0.77, 0.78], "seed": 5, "skip_above_jam": True}]}
    low = rc.expand(cfg2)[0]
    holder = subprocess.Popen([_sys.executable, "-c", "import fcntl, sys, time; f = open(sys.argv[1], 'a'); "
                               "fcntl.flock(f, fcntl.LOCK_EX); print('held', flush=True); time.sleep(60)",
                               str(st["runs"] / f"{rc.member_name(low)}.point")], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        capsys.readouterr()
        ran.clear()
        rc.run_points(cfg2, tmp_path, simulate=fake_run, end_by=time.time() + 600)
        assert holder.poll() is None  # returned while the lower point was still held
    finally:
        holder.kill()
        holder.wait()
    out = capsys.readouterr().out
    assert ran == [] and "deferred to the end" in out and "phi0.7800_seed5_rs1.0000: ≈ 2.02 CPU-h" in out
    # once the time has passed the run stops, saying so
    ran.clear()
    rc.run_points(cfg, tmp_path, simulate=fake_run, end_by=time.time() - 1)
    assert ran == [] and capsys.readouterr().out.strip() == "# --end-by reached"
    # without end_by every point runs
    ran.clear()
    (st["results"] / "points.csv").unlink()
    rc.run_points(cfg, tmp_path, simulate=fake_run)
    assert list(dict.fromkeys(ran)) == [("normal-0.2", 0.80), ("normal-0.2", 0.81), ("normal-0.2", 0.74),
                                        ("normal-0.4", 0.80)]
    # the command line's clock time: the next such time, today or tomorrow; a bad one names the format
    now = datetime.datetime(2026, 12, 25, 3, 0)
    assert end_time("04:30", now) == datetime.datetime(2026, 12, 25, 4, 30).timestamp()
    assert end_time("02:30", now) == datetime.datetime(2026, 12, 26, 2, 30).timestamp()
    assert end_time("2026-12-27T01:15", now) == datetime.datetime(2026, 12, 27, 1, 15).timestamp()
    for bad in ("25:00", "2026-12-27"):  # a date alone is not an end time
        with pytest.raises(argparse.ArgumentTypeError, match=rf"expected HH:MM or YYYY-MM-DDTHH:MM, got '{bad}'"):
            end_time(bad, now)
    with pytest.raises(argparse.ArgumentTypeError, match=r"'2026-12-24T23:00' has passed \(it is 2026-12-25T03:00"):
        end_time("2026-12-24T23:00", now)


def test_a_queue_defers_a_waiting_point_to_its_end_not_its_entrys(tmp_path):
    """A ``skip_above_jam`` point whose lower point another process runs waits at the end of the whole queue:
    the later entries' points run first (before, the process blocked at the end of the point's own entry,
    idle while runnable points waited behind it); a point two entries share and defer runs once."""
    import subprocess
    import sys as _sys

    from analysis import campaign_driver as driver, campaign_queue as cq

    scene = {"n": 100, "sigma": 25, "kn": 2000, "radius_scale": 1.0, "disp_max": 2e-3, "cg_rtol": 1e-4}
    (tmp_path / "a.toml").write_text(
        f'[campaign]\nname = "a"\nruns = "{tmp_path / "runs"}"\nstrain = 1.0\n[scene]\n'
        + "".join(f"{k} = {v}\n" for k, v in scene.items())
        + '[[points]]\nsizes = ["normal-0.2"]\nphi = [0.80, 0.81]\nseed = 0\nskip_above_jam = true\n')
    (tmp_path / "b.toml").write_text(
        f'[campaign]\nname = "b"\nruns = "{tmp_path / "runs"}"\nstrain = 1.0\n[scene]\n'
        + "".join(f"{k} = {v}\n" for k, v in scene.items())
        + '[[points]]\nsizes = ["normal-0.4"]\nphi = 0.70\nseed = 0\n')
    low = next(sc for sc in driver.expand(cq.queue_entries({"run": [{"config": "a.toml"}]}, tmp_path)[0][0])
               if sc.phi == 0.80)
    (tmp_path / "runs").mkdir()
    claim = tmp_path / "runs" / f"{driver.member_name(low)}.point"
    holder = subprocess.Popen([_sys.executable, "-c", "import fcntl, sys, time; f = open(sys.argv[1], 'a'); "
                               "fcntl.flock(f, fcntl.LOCK_EX); print('held', flush=True); time.sleep(3)",
                               str(claim)], stdout=subprocess.PIPE, text=True)
    ran = []

    def fake_run(sc, target, h5, **kw):
        ran.append((sc.sizes, sc.phi, driver._held(claim)))  # whether the other process still holds 0.80
        return type("R", (), {"outcome": "done", "strain": target, "jammed_strain": float("nan")})()

    try:
        assert holder.stdout.readline().strip() == "held"
        cq.run_queue({"run": [{"config": "a.toml"}, {"config": "b.toml"}, {"config": "a.toml"}]}, tmp_path, tmp_path,
                     simulate=fake_run)
    finally:
        holder.kill()
        holder.wait()
    # 0.80 is held elsewhere (skipped), 0.81 deferred; b's point runs while 0.80 is still held; a again defers
    # 0.81 (once more in the list); then the queue's end waits for 0.80's holder and runs 0.81 once
    assert list(dict.fromkeys(ran)) == [("normal-0.4", 0.70, True), ("normal-0.2", 0.81, False)]


def test_a_queue_runs_its_configs_in_order_and_names_a_bad_entry(tmp_path):
    """``analysis.campaign_queue``: a queue file's [[run]] entries run one after the other (configs relative to
    the queue file, ``only`` / ``skip`` as the run command takes them, a point already committed skipped);
    every entry is read and expanded before the first point runs, and a bad one names its entry and field."""
    from analysis import campaign_driver as driver, campaign_queue as cq

    scene = {"n": 100, "sigma": 25, "kn": 2000, "radius_scale": 1.0, "disp_max": 2e-3, "cg_rtol": 1e-4}
    for name, sizes in (("a", "normal-0.2"), ("b", "normal-0.4")):
        (tmp_path / f"{name}.toml").write_text(
            f'[campaign]\nname = "{name}"\nruns = "{tmp_path / "runs" / name}"\nstrain = 1.0\n[scene]\n'
            + "".join(f"{k} = {v}\n" for k, v in scene.items())
            + f'[[points]]\nsizes = ["{sizes}"]\nphi = [0.70, 0.72]\nseed = [0, 1]\n')
    ran = []

    def fake_run(sc, target, h5, **kw):
        ran.append((sc.sizes, sc.phi, sc.seed))
        return type("R", (), {"outcome": "done", "strain": target, "jammed_strain": float("nan")})()

    queue = {"run": [{"config": "b.toml", "only": "seed1"}, {"config": "a.toml", "skip": "phi0.7200"},
                     {"config": "b.toml"}]}
    # ``list`` of the queue: entry by entry, filtered as run filters, a point two entries share counted once
    lines = cq.list_queue(queue, tmp_path, tmp_path)
    heads = [ln for ln in lines if ln.startswith("# entry")]
    assert heads == ["# entry 1: b.toml --only seed1", "# entry 2: a.toml --skip phi0.7200", "# entry 3: b.toml"]
    body = [ln.split("  ")[0] for ln in lines if not ln.startswith("#")]
    assert [b.split("_")[0] + "/" + b.split("_phi")[1][:6] + "/" + b.split("_seed")[1][0] for b in body] == [
        "normal-0.4/0.7000/1", "normal-0.4/0.7200/1", "normal-0.2/0.7000/0", "normal-0.2/0.7000/1",
        "normal-0.4/0.7000/0", "normal-0.4/0.7000/1", "normal-0.4/0.7200/0", "normal-0.4/0.7200/1"]
    assert sum("(listed above, entry 1)" in ln for ln in lines) == 2
    assert lines[-1].startswith("# to run: 6 points, none estimated")
    with pytest.raises(ValueError, match=r"no \[\[points\]\] tables \(it is a queue file .*`queue` or `list`"):
        driver.list_points(queue, tmp_path)  # a queue given where a config belongs: said, not an empty listing
    cq.run_queue(queue, tmp_path, tmp_path, simulate=fake_run)
    assert list(dict.fromkeys(ran)) == [("normal-0.4", 0.70, 1), ("normal-0.4", 0.72, 1),   # b, only seed 1
                                        ("normal-0.2", 0.70, 0), ("normal-0.2", 0.70, 1),   # a without 0.72
                                        ("normal-0.4", 0.70, 0), ("normal-0.4", 0.72, 0)]   # b's rest
    bad = [({"run": [{"config": "a.toml"}, {"config": "a.toml", "onyl": "x"}]},
            r"\[\[run\]\] entry 2: unknown field 'onyl' \(allowed: config, only, skip\)"),
           ({"run": [{"config": "c.toml"}]}, r"\[\[run\]\] entry 1: config 'c.toml': no such file"),
           ({"run": [{"config": "a.toml", "skip": [1]}]}, r"entry 1: only must be a string and skip a string or a list"),
           ({"run": [{"only": "x"}]}, r"entry 1: config must be the path of a campaign config, got None"),
           ({"campaign": {}}, r"a queue file holds \[\[run\]\] tables only .*; got campaign")]
    (tmp_path / "d.toml").write_text((tmp_path / "a.toml").read_text().replace("normal-0.2", "normal-9"))
    bad.append(({"run": [{"config": "a.toml"}, {"config": "d.toml"}]}, r"\[\[run\]\] entry 2 \(d.toml\): .*normal-9"))
    for q, msg in bad:
        ran.clear()
        with pytest.raises(ValueError, match=msg):
            cq.run_queue(q, tmp_path, tmp_path, simulate=fake_run)
        assert ran == []  # nothing ran before the bad entry was found
