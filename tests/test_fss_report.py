"""scripts/fss_report.py on campaign-style files of known scaling: three sizes generated from the exact
finite-size forms of 2D percolation (φ_c∞ = 0.80, ν = 4/3, β/ν = 5/48, γ/ν = 43/24, with a χ peak that
shifts as L^(−1/ν)): φ_c(N), the extrapolation, the collapses and the percolation-vs-Ising verdict."""

import csv
import json
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

PHI_C, NU, BN, GN = 0.80, 4.0 / 3.0, 5.0 / 48.0, 43.0 / 24.0
X0, WX = -0.2, 0.15  # the χ peak sits at x = (φ − φ_c∞) L^(1/ν) = X0: φ_c(L) = φ_c∞ + X0 L^(−1/ν)
GP = 1.3  # the largest cluster's susceptibility grows as L^GP (deliberately not γ/ν: read separately)
RHO = -0.7  # the correlation of the rest of the rigid particles with the largest cluster


def _write_family(root: Path, rng, sizes=(500, 1000, 2000), n_samples=300):
    (root / "series").mkdir(parents=True)
    rows = []
    for n in sizes:
        L = math.sqrt(n)
        for phi in np.arange(0.755, 0.8201, 0.005):
            x = (phi - PHI_C) * L ** (1 / NU)
            f = L**-BN * 1.2 / (1 + math.exp(-1.5 * x))
            chi = L**GN * 0.004 * math.exp(-0.5 * ((x - X0) / WX) ** 2)
            m = f + math.sqrt(chi / n) * rng.standard_normal(n_samples)
            # the largest cluster's fraction, with a susceptibility of its own growth (GP, not γ/ν)
            p = np.clip(0.8 * f + math.sqrt(L**GP * 0.004 * math.exp(-0.5 * ((x - X0) / WX) ** 2) / n)
                        * rng.standard_normal(n_samples), 0.0, 1.0)
            name = f"normal-0.2_sigma100_kn2000_n{n}_phi{phi:.4f}_seed0_rs0.6608"
            with open(root / "series" / f"{name}.csv", "w", newline="") as fh:
                w = csv.writer(fh)
                # f_rig_incl: the largest cluster plus a rest that moves against it with correlation RHO
                rest = 0.1 * f * (1 + 0.3 * (RHO * (p - p.mean()) / (p.std() + 1e-12)
                                              + math.sqrt(1 - RHO**2) * rng.standard_normal(n_samples)))
                w.writerow(["strain", "f_rig", "f_rig_lfdem", "largest_cluster", "f_rig_incl"])
                w.writerows([[1 + 0.02 * k, v, v, round(q * n), q + t]
                             for k, (v, q, t) in enumerate(zip(m, p, rest))])
            c = n * np.var(m)
            rows.append(dict(sizes="normal-0.2", sigma=100, kn=2000, n=n, phi=round(phi, 4), seed=0,
                             radius_scale=0.6608, outcome="done", series=f"series/{name}.csv", f_rig=m.mean(),
                             f_rig_err=m.std() / math.sqrt(n_samples), chi=c, chi_err=c * math.sqrt(2 / n_samples),
                             n_snapshots=n_samples, n_independent=n_samples, cpu_seconds=1.0,
                             largest_cluster=m.mean(), largest_cluster_err=m.std() / math.sqrt(n_samples)))
            if n == sizes[-1] and abs(phi - 0.805) < 1e-9:  # one cluster-size file: n_s ∝ s^(−2.05) exactly
                from analysis.points import ClusterBlocks, write_clusters_csv

                (root / "clusters").mkdir(exist_ok=True)
                s = np.arange(10, n // 10 + 1)
                p = s**-2.05 / np.sum(s**-2.05)
                counts = np.zeros((10, n + 1), np.int64)
                for b in range(10):
                    counts[b] += np.bincount(rng.choice(s, size=300, p=p), minlength=n + 1)
                write_clusters_csv(root / "clusters" / f"{name}.csv",
                                   ClusterBlocks(n, np.arange(10.0), np.arange(10.0) + 0.9, np.full(10, 30), counts))
    with open(root / "points.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def _report(argv):
    """scripts/fss_report.py run as a process; (extrapolation, collapses) from the fits.json it wrote."""
    import subprocess

    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "fss_report.py"), *argv], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    fits = json.loads((Path(argv[argv.index("--out") + 1]) / "fits.json").read_text())
    return fits["extrapolation"], fits["collapses"]


def test_fss_report_recovers_known_scaling_and_prefers_the_true_class(tmp_path):
    _write_family(tmp_path / "rig", np.random.default_rng(3))
    ext, col = _report([str(tmp_path / "rig"), "--out", str(tmp_path / "fss"), "--n-boot", "4"])
    # φ_c(N): the χ maximum of each size, where the exact form puts it
    for n, f in ext["phi_c_N"].items():
        truth = PHI_C + X0 * math.sqrt(float(n)) ** (-1 / NU)
        assert abs(f["phi_c"] - truth) < max(4 * f["phi_c_err"], 0.002), (n, f, truth)
    e = ext["sqrt_N"]["nu=4/3"]
    assert e["status"] == "ok" and abs(e["phi_c_inf"] - PHI_C) < max(4 * e["phi_c_inf_err"], 0.003)
    assert "box_side" in ext
    # three sizes do not determine φ_c∞, A and ν with an error: said so, not fitted
    assert ext["sqrt_N"]["free"]["status"].startswith("nu free needs 4 sizes")
    # collapses: the free fit finds the exponents, and the true class collapses better than Ising
    chi = col["chi"]
    assert chi["status"] == "ok" and abs(chi["free"]["ratio"] - GN) < 0.25 and abs(chi["free"]["nu"] - NU) < 0.35
    assert chi["prefers"] == "2D percolation" and chi["likelihood_ratio_stat"] > 1
    assert not chi["free"]["warnings"]  # an interior optimum
    assert col["f_rig"]["status"] == "ok" and abs(col["f_rig"]["2D percolation"]["phi_c"] - PHI_C) < 0.01
    assert col["xi_gr"]["status"].startswith("0 sizes")  # no pairs files here: said, not faked
    out = json.loads((tmp_path / "fss" / "fits.json").read_text())
    assert out["sizes"] == [500, 1000, 2000]
    assert (tmp_path / "fss" / "collapse_chi.png").exists() and (tmp_path / "fss" / "phi_c_L.png").exists()
    assert "prefers" in (tmp_path / "fss" / "table.md").read_text()
    # exponents beside the collapses: the largest cluster M = f N read at φ_c(N) grows as L^(2 − β/ν) (the
    # percolation D); τ from the one cluster file; χ's grid maximum grows as L^(γ/ν) (coarse grid: loosely)
    ce = out["cluster_exponents"]
    d = ce["D_at_phi_c"]
    assert abs(d["D"] - (2 - BN)) < max(3 * d["err"], 0.05), d
    t = ce["per_size"]["2000"]["tau"]["10"]
    assert abs(t["tau"] - 2.05) < 3 * t["err"] and t["blocks"] == 10
    assert "tau" not in ce["per_size"]["500"] and ce["per_size"]["500"]["cluster_files"] == 0
    assert abs(ce["gamma_over_nu_chi_max"]["D"] - GN) < 0.3
    w = ce["minus_inv_nu_chi_fwhm"]  # χ's peak narrows as L^(−1/ν) (three sizes on a coarse grid: loosely)
    assert all(ce["per_size"][k]["chi_fwhm"] > 0 for k in ce["per_size"])
    assert abs(w["D"] + 1 / NU) < max(3 * w["err"], 0.2) and w["err"] < 1.5, w
    h = ce["gamma_over_nu_chi_peak"]  # and its height grows as L^(γ/ν)
    assert abs(h["D"] - GN) < max(3 * h["err"], 0.3), h
    assert "Cluster exponents" in (tmp_path / "fss" / "table.md").read_text()
    # χ_P = N Var(s_max/N) is read from the largest-cluster series, not from χ: its own growth, its own φ_c
    g = ce["gamma_over_nu_largest_peak"]
    assert abs(g["D"] - GP) < max(3 * g["err"], 0.3) and abs(g["D"] - GN) > 0.2, g
    for n, e in ce["per_size"].items():
        truth = PHI_C + X0 * math.sqrt(float(n)) ** (-1 / NU)
        assert abs(e["phi_c_largest"] - truth) < max(4 * e["phi_c_largest_err"], 0.003), (n, e["phi_c_largest"])
    table = (tmp_path / "fss" / "table.md").read_text()
    assert "χ_P = N Var(P)" in table
    # the LF-DEM-label rows say where their errors come from: one seed per point here, so a lower bound
    lf = table.split("LF-DEM-style labels")[1].split("Cluster exponents")[0]
    # (a size whose seed-bootstrap interval is open on one side prints that status instead of an error)
    assert "interval open" in lf and "±0.003: " in lf
    assert lf.count("single-seed points: a lower bound") >= 2
    # √Var(P)/⟨P⟩ at χ_P's maximum: here ∝ L^(GP/2 − 1) · L^(β/ν) (P ∝ L^(−β/ν), Var(P) ∝ L^(GP − 2))
    r = ce["largest_rel_fluct"]
    assert abs(r["D"] - (GP / 2 - 1 + BN)) < max(3 * r["err"], 0.15), r
    for e in ce["per_size"].values():  # where P fluctuates (the largest size's 0.805 is past its peak)
        if "largest_rest_corr" in e and e["largest_rest_corr_err"] < 0.1:
            assert abs(e["largest_rest_corr"] - RHO) < max(4 * e["largest_rest_corr_err"], 0.1), e
    assert sum("largest_rest_corr" in e for e in ce["per_size"].values()) >= 2


def test_fss_report_with_one_size_says_what_is_missing(tmp_path):
    import subprocess

    _write_family(tmp_path / "rig", np.random.default_rng(4), sizes=(1000,), n_samples=50)
    ext, col = _report([str(tmp_path / "rig"), "--out", str(tmp_path / "fss"), "--n-boot", "2"])
    assert "needs 2" in ext["status"] and all("needs 2" in c["status"] for c in col.values())
    assert (tmp_path / "fss" / "table.md").exists()
    bad = subprocess.run([sys.executable, str(ROOT / "scripts" / "fss_report.py"), "--n-boot", "x"],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "--n-boot" in bad.stderr


def test_a_flat_phi_c_of_L_leaves_nu_undetermined_and_says_so():
    from analysis import fss as fss_report

    def sizes(values):
        return {n: (None, {"status": "ok", "phi_c": v, "phi_c_err": 0.0008, "window": [0.79, 0.81]}, {})
                for n, v in values.items()}

    flat = fss_report.extrapolations(sizes({500: 0.8044, 1000: 0.8047, 2000: 0.8040, 4000: 0.8046}))
    assert flat["sqrt_N"]["free"]["status"].startswith("not determined: no shift of phi_c with L is resolved")
    assert flat["sqrt_N"]["nu=4/3"]["status"] == "ok"
    # the no-shift model: the weighted mean of the four, χ² of their scatter about it (exact here)
    c, vals = flat["constant"], np.array([0.8044, 0.8047, 0.8040, 0.8046])
    assert abs(c["phi_c"] - vals.mean()) < 1e-12 and c["dof"] == 3
    assert abs(c["chi2"] - np.sum((vals - vals.mean()) ** 2) / 0.0008**2) < 1e-9 and c["p"] > 0.5
    assert abs(c["phi_c_err"] - 0.0008 / 2) < 1e-12  # χ²/dof < 1: not shrunk
    ns = (500, 1000, 2000, 4000, 8000)
    shift = fss_report.extrapolations(sizes({n: PHI_C + X0 * math.sqrt(n) ** (-1 / NU) for n in ns}))
    e = shift["sqrt_N"]["free"]
    assert e["status"] == "ok" and abs(e["nu"] - NU) < 0.3 and abs(e["phi_c_inf"] - PHI_C) < 0.003
    # a shift of 0.004-0.02 over 0.0008 errors rejects the no-shift model, and its error grows with √(χ²/dof)
    c = shift["constant"]
    assert c["p"] < 1e-6 and c["phi_c_err"] > 0.0008 / math.sqrt(5) * 3


def test_the_rate_that_would_reach_a_target_phi_c_interpolates_and_propagates_errors():
    from analysis.fss import rate_for_target

    # φ_c linear in the rate: the interpolation is exact, whichever pair brackets the target
    pts = [(0.0, 0.804, 0.0004), (0.65, 0.793, 0.0003), (1.0, 0.786, 0.0008)]
    h = rate_for_target(pts, 0.7946)
    assert h["status"] == "ok" and h["between"] == [0.0, 0.65]
    assert abs(h["rate"] - 0.65 * (0.804 - 0.7946) / 0.011) < 1e-12
    assert rate_for_target(pts, 0.790)["between"] == [0.65, 1.0]
    # the propagated error against the scatter of the interpolated rate over resampled φ_c
    rng = np.random.default_rng(3)
    draws = []
    for _ in range(4000):
        p = [(r, v + e * rng.normal(), e) for r, v, e in pts]
        draws.append(rate_for_target(p, 0.7946)["rate"])
    assert abs(np.std(draws) / h["rate_err"] - 1.0) < 0.05
    # a target outside the measured φ_c says so instead of extrapolating
    assert rate_for_target(pts, 0.81)["status"].startswith("target 0.8100 outside")


def test_rate_response_pools_sizes_per_rate_and_finds_the_rate_of_the_target(monkeypatch):
    from analysis import fss

    # φ_c(rate) = 0.804 − 0.017 rate − 0.004 rate² at every N, with the rate-1 peak unbracketed at the largest N
    truth = {"f_rig": 0.0, "f_rig_lfdem": fss.LFDEM_RELABEL, "f_rig_nosliding": 1.0}

    def fit(pts, col, n):
        if col == "f_rig_nosliding" and n == 4000:
            return {"status": "peak not bracketed (chi maximum at phi = 0.7850, the edge of the range)"}
        r = truth[col]
        return {"status": "ok", "phi_c": 0.804 - 0.017 * r - 0.004 * r**2, "phi_c_err": 0.0005}

    monkeypatch.setattr(fss.rr, "fit_curve_phi_c", fit)
    resp = fss.rate_response({n: (None, None, None) for n in (1000, 2000, 4000)}, target=0.7946)
    assert resp["pooled"]["0.000"]["n_sizes"] == 3 and resp["pooled"]["1.000"]["n_sizes"] == 2
    assert abs(resp["pooled"]["0.000"]["phi_c_err"] - 0.0005 / math.sqrt(3)) < 1e-12
    assert "status" in resp["sizes"]["4000"]["1.000"]
    h = resp["rate_for_target"]
    exact = (-0.017 + math.sqrt(0.017**2 + 4 * 0.004 * (0.804 - 0.7946))) / (2 * 0.004)
    assert abs(h["rate_quadratic"] - exact) < 1e-9  # the parabola through three rates is the truth here
    assert h["rate"] < exact  # the chord under-reads a concave φ_c(rate)
    assert h["z_against_lfdem_rate"] < -5
    # fits already made (sizes_of, lfdem_label_sizes) are used as given, not redone, with the same answer
    calls = []

    def counting(pts, col, n):
        calls.append(col)
        return fit(pts, col, n)

    monkeypatch.setattr(fss.rr, "fit_curve_phi_c", counting)
    made = {c: {n: fit(None, c, n) for n in (1000, 2000, 4000)} for c in ("f_rig", "f_rig_lfdem")}
    again = fss.rate_response({n: (None, None, None) for n in (1000, 2000, 4000)}, target=0.7946, fits=made)
    assert calls == ["f_rig_nosliding"] * 3
    assert again["rate_for_target"] == h and again["pooled"] == resp["pooled"]
