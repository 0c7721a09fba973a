"""analysis.fig10: the Fig. 10 verdicts on synthetic fits whose truth is known (a minimum or a monotonic trend,
differences of a known sign), and the report from committed-style files."""

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from analysis import fig10
from analysis.fig10 import _rms_scale

ROWS = ("normal-0.108", "normal-0.2", "normal-0.28", "lognormal-0.448")


def _fits(values: dict) -> dict:
    """values: (sizes, σ, k_n) → (φ_c or None, φ_J); errors 0.001 each."""
    out = {}
    for (sizes, sigma, kn), (pc, pj) in values.items():
        key = f"{sizes}|sigma={sigma:g}|kn={kn:g}|n=1000|rs={_rms_scale(sizes):.4f}"
        out[key] = {
            "phi_c": ({"status": "ok", "phi_c": pc, "phi_c_err": 0.001, "error_level": "seeds"} if pc is not None
                      else {"status": "peak not bracketed", "edge_phi": 0.80, "jammed_next": 0.8025}),
            "maron_pierce": {"status": "ok", "phi_J": pj, "phi_J_err": 0.001, "b": 2.0, "b_err": 0.02,
                             "chi2_red": 1.0, "phi_range": [0.76, 0.80]},
            "n_seeds": 2, "cpu_hours": 1.0,
        }
    # entries that must not count: a twin, another step setting, another N, the radius_scale-1 reading, a check
    out["bidisperse-normal-0.2|sigma=100|kn=2000|n=1000|rs=0.6608"] = out[f"normal-0.2|sigma=100|kn=2000|n=1000|rs={_rms_scale('normal-0.2'):.4f}"]
    out["normal-0.2|sigma=100|kn=2000|n=1000|rs=0.6608|disp=0.001|cg=0.001"] = out["bidisperse-normal-0.2|sigma=100|kn=2000|n=1000|rs=0.6608"]
    out["normal-0.2|sigma=100|kn=2000|n=2000|rs=0.6608"] = out["bidisperse-normal-0.2|sigma=100|kn=2000|n=1000|rs=0.6608"]
    out["normal-0.2|sigma=100|kn=2000|n=1000|rs=1.0000"] = out["bidisperse-normal-0.2|sigma=100|kn=2000|n=1000|rs=0.6608"]
    out["replicate_check"] = {"chi": {}}
    return out


def _paper_like():
    """σ = 100 a minimum at α = 0.133 in both; σ = 25 φ_c higher and φ_J lower; k_n = 500 both higher except
    at the smallest α; the gap φ_J − φ_c constant at σ = 100; at σ = 25 both higher at k_n = 500 than 2000."""
    v = {}
    for sizes, base in zip(ROWS, (0.806, 0.800, 0.803, 0.810)):
        v[(sizes, 100.0, 2000.0)] = (base, base + 0.025)
        v[(sizes, 25.0, 2000.0)] = (base + 0.006, base + 0.015)
        v[(sizes, 25.0, 500.0)] = ((base + 0.012, base + 0.035) if sizes == "normal-0.108" else
                                   (base + 0.010, base + 0.033))
    return v


def test_the_paper_like_truth_is_supported_claim_by_claim():
    rows = fig10.curve_rows(_fits(_paper_like()))
    assert len(rows) == 12 and {r["sizes"] for r in rows} == set(ROWS)  # nothing but the 12 poly curves
    assert rows[0]["alpha"] == pytest.approx(0.108 / 1.5)
    cl = fig10.claims(rows)
    for k, v in cl["a"].items():
        assert v["verdict"] == "supported", (k, v)
        assert v["alpha_min"] == pytest.approx(0.2 / 1.5)
    assert cl["b"]["phi_c"]["verdict"] == "supported" and cl["b"]["phi_j"]["verdict"] == "supported"
    assert cl["c"]["phi_c"]["verdict"] == "supported" and cl["c"]["phi_j"]["verdict"] == "supported"
    assert len(cl["c"]["phi_c"]["differences"]) == 3  # α < 0.1 (normal-0.108) left out, as the paper says
    # with normal-0.108 absent, no other α is dropped in its place
    rows2 = [r for r in rows if r["sizes"] != "normal-0.108"]
    assert len(fig10.claims(rows2)["c"]["phi_c"]["differences"]) == 3
    assert cl["d"]["verdict"] == "supported" and cl["d"]["mean_gap"] == pytest.approx(0.025)
    # (e): softer contacts at the same stress, every α (no exception for the smallest)
    assert cl["e"]["phi_c"]["verdict"] == "supported" and len(cl["e"]["phi_c"]["differences"]) == 4
    assert cl["e"]["phi_j"]["differences"][0]["diff"] == pytest.approx(0.020)


def test_a_verdict_resting_on_an_incomplete_curve_names_it():
    rows = fig10.curve_rows(_fits(_paper_like()))
    assert all(not v["incomplete"] for v in fig10.claims(rows)["a"].values())  # no flag: complete
    for r in rows:
        r["complete"] = not (r["sizes"] == "normal-0.28" and r["sigma"] == 100.0)
    cl = fig10.claims(rows)
    assert cl["d"]["verdict"] == "supported" and cl["d"]["incomplete"] == ["normal-0.28 σ = 100 k_n = 2000"]
    assert cl["a"]["phi_c|sigma=100|kn=2000"]["incomplete"] == ["normal-0.28 σ = 100 k_n = 2000"]
    assert cl["a"]["phi_c|sigma=25|kn=2000"]["incomplete"] == []
    assert cl["b"]["phi_c"]["incomplete"] == ["normal-0.28 σ = 100 k_n = 2000"]  # a difference uses both curves
    # φ_J^μ's completeness is its own (Maron-Pierce points far from jamming), the gap needs both
    for r in rows:
        r["complete"] = True
        r["complete_phi_j"] = not (r["sizes"] == "lognormal-0.448" and r["sigma"] == 100.0)
    cl = fig10.claims(rows)
    assert cl["a"]["phi_c|sigma=100|kn=2000"]["incomplete"] == []
    assert cl["a"]["phi_j|sigma=100|kn=2000"]["incomplete"] == ["lognormal-0.448 σ = 100 k_n = 2000"]
    assert cl["d"]["incomplete"] == ["lognormal-0.448 σ = 100 k_n = 2000"]
    for r in rows:
        r["complete_phi_j"] = True
    # claim (c) leaves out the smallest α, and so its curve's completeness
    for r in rows:
        r["complete"] = not (r["sizes"] == "normal-0.108")
    assert fig10.claims(rows)["c"]["phi_c"]["incomplete"] == []


def test_a_monotonic_trend_and_one_counterexample_contradict():
    v = _paper_like()
    for sizes, base in zip(ROWS, (0.800, 0.804, 0.807, 0.810)):  # σ = 100: φ_c rising with α, no minimum
        v[(sizes, 100.0, 2000.0)] = (base, base + 0.025 + (0.01 if sizes == "lognormal-0.448" else 0.0))
    v[("normal-0.28", 25.0, 2000.0)] = (0.795, 0.83)  # one α where σ = 25's φ_c is the lower, by 5 σ
    v[("normal-0.2", 25.0, 500.0)] = (0.810, 0.810)  # one α where the softer contacts jam earlier, by 3.5 σ
    cl = fig10.claims(fig10.curve_rows(_fits(v)))
    assert cl["a"]["phi_c|sigma=100|kn=2000"]["verdict"] == "contradicted"
    assert cl["b"]["phi_c"]["verdict"] == "contradicted"
    assert cl["d"]["verdict"] == "contradicted" and cl["d"]["p_value"] < 1e-6
    assert cl["e"]["phi_j"]["verdict"] == "contradicted" and cl["e"]["phi_c"]["verdict"] == "supported"


def test_an_end_tied_with_an_interior_alpha_is_a_flat_bottom_not_a_contradiction():
    """Lowest at an end, the other end far above, but an interior α level with the end: an interior minimum
    is not excluded (not resolved); the same end with every interior α significantly above: contradicted."""
    v = _paper_like()
    for sizes, base in zip(ROWS, (0.8000, 0.8005, 0.8050, 0.8100)):  # α = 0.133 within 0.4 σ of α = 0.072
        v[(sizes, 100.0, 2000.0)] = (base, base + 0.025)
    got = fig10.claims(fig10.curve_rows(_fits(v)))["a"]["phi_c|sigma=100|kn=2000"]
    assert got["verdict"] == "not resolved" and got["z_right"] > 2 and got["z_interior"] < 2
    assert "closest interior α (0.133) 0.4 σ above it" in got["why"]
    v[("normal-0.2", 100.0, 2000.0)] = (0.8040, 0.829)  # now 2.8 σ above the end: monotonic within errors
    got = fig10.claims(fig10.curve_rows(_fits(v)))["a"]["phi_c|sigma=100|kn=2000"]
    assert got["verdict"] == "contradicted" and got["z_interior"] > 2


def test_phi_j_errors_are_scaled_by_the_fit_quality_once():
    """fits.json's φ_J error comes scaled by √(χ²/dof) from the campaign's fit; Fig. 10 must not scale it again.
    The oracle: the bare Gauss-Newton error of :func:`analysis.rheology.fit_maron_pierce` on the same points."""
    import numpy as np

    from analysis.campaign import curve_maron_pierce
    from analysis.rheology import fit_maron_pierce

    rng = np.random.default_rng(3)
    phi = np.array([0.74, 0.76, 0.78, 0.79, 0.80, 0.805])
    eta = (1 - phi / 0.83) ** -2.0 * np.exp(0.08 * rng.standard_normal(phi.size))  # scatter 4 × the errors below
    err = 0.02 * eta
    bare = fit_maron_pierce(phi, eta, err)
    assert bare.chi2_red > 4  # the case that matters: a fit whose χ²/dof exceeds 1
    mp = curve_maron_pierce([(dict(phi=p, eta_r=e, eta_r_err=s), {}) for p, e, s in zip(phi, eta, err)])
    fits = _fits(_paper_like())
    key = next(k for k in fits if k.startswith("normal-0.2|sigma=100"))
    fits[key] = dict(fits[key], maron_pierce=mp)
    row = next(r for r in fig10.curve_rows(fits) if r["key"] == key)
    assert row["phi_j"] == pytest.approx(float(bare.phi_J))
    assert row["phi_j_err"] == pytest.approx(float(bare.phi_J_err) * math.sqrt(float(bare.chi2_red)), rel=1e-9)
    assert row["phi_j_err_fit"] == pytest.approx(float(bare.phi_J_err), rel=1e-9)
    # a fit with χ²/dof below 1 keeps its bare error
    fits[key] = dict(fits[key], maron_pierce=dict(mp, chi2_red=0.5, phi_J_err=0.001))
    row = next(r for r in fig10.curve_rows(fits) if r["key"] == key)
    assert row["phi_j_err"] == pytest.approx(0.001) and row["phi_j_err_fit"] == pytest.approx(0.001)


def test_small_differences_are_not_resolved_and_missing_curves_not_testable():
    v = {k: val for k, val in _paper_like().items() if k[1] == 100.0}
    for sizes, pc in zip(ROWS, (0.806, 0.8055, 0.8058, 0.8065)):  # a minimum by 0.4-0.7 σ only
        v[(sizes, 100.0, 2000.0)] = (pc, pc + 0.025)
    v[("lognormal-0.448", 25.0, 2000.0)] = (None, 0.82)  # φ_c not bracketed
    cl = fig10.claims(fig10.curve_rows(_fits(v)))
    assert cl["a"]["phi_c|sigma=100|kn=2000"]["verdict"] == "not resolved"
    assert cl["a"]["phi_c|sigma=25|kn=2000"]["verdict"] == "not testable yet"
    assert cl["b"]["phi_c"]["verdict"] == "not testable yet"  # the one σ = 25 curve is not bracketed
    assert cl["b"]["phi_j"]["verdict"] == "consistent at 1 α (3 needed)"
    assert cl["c"]["phi_j"]["verdict"] == "not testable yet"
    assert cl["e"]["phi_c"]["verdict"] == "not testable yet" and cl["e"]["phi_j"]["verdict"] == "not testable yet"


def test_report_from_committed_style_files(tmp_path):
    v = _paper_like()
    v[("normal-0.2", 25.0, 2000.0)] = (None, v[("normal-0.2", 25.0, 2000.0)][1])  # cut by jamming at 0.8025
    fits = _fits(v)
    (tmp_path / "fits.json").write_text(json.dumps(fits))
    cols = ["sizes", "sigma", "kn", "n", "phi", "seed", "radius_scale", "outcome", "chi", "disp_max", "cg_rtol",
            "eta_r", "eta_r_err", "n_snapshots", "n_independent", "cpu_seconds"]
    with open(tmp_path / "points.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols, restval="")
        w.writeheader()
        for phi in (0.795, 0.80, 0.8025, 0.805, 0.8075, 0.81):
            for seed in ((0, 1) if abs(phi - 0.8) < 0.004 else (0,)):
                eta = (1 - phi / 0.825) ** -2.0  # η_r for the common-window fits (σ = 100 only)
                w.writerow(dict(sizes="normal-0.2", sigma=100, kn=2000, n=1000, phi=phi, seed=seed,
                                radius_scale=f"{_rms_scale('normal-0.2'):.6f}", outcome="done",
                                chi=100 - 1e4 * (phi - 0.8) ** 2, disp_max="", cg_rtol="", eta_r=eta,
                                eta_r_err=0.02 * eta, n_snapshots=100, n_independent=10, cpu_seconds=60))
        for phi, seed, outcome, chi in ((0.80, 0, "done", 70.4), (0.80, 1, "done", 55.0), (0.8025, 0, "jammed", ""),
                                        (0.795, 0, "done", 40.0), (0.795, 1, "jammed", ""), (0.795, 2, "failed", "")):
            w.writerow(dict(sizes="normal-0.2", sigma=25, kn=2000, n=1000, phi=phi, seed=seed,
                            radius_scale=f"{_rms_scale('normal-0.2'):.6f}", outcome=outcome, chi=chi,
                            disp_max="", cg_rtol=""))
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, str(root / "scripts" / "fig10_report.py"), str(tmp_path), "--out",
                          str(tmp_path / "fig10")], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    text = (tmp_path / "fig10" / "table.md").read_text()
    assert "**supported**" in text and "Not run yet (6 of 18 curves)" in text
    got = json.loads((tmp_path / "fig10" / "claims.json").read_text())
    row = next(r for r in got["curves"] if r["sizes"] == "normal-0.2" and r["sigma"] == 100)
    assert row["near"] == 6 and row["seeds_near"] == 1 and row["complete"] is False  # 0.795, among the three nearest, has one seed
    assert math.isclose(row["gap"], 0.025, abs_tol=1e-9)
    # every curve here lacks its points.csv rows but normal-0.2 at σ = 100, which lacks a second seed: each
    # verdict that rests on curves says so, by name
    assert "**supported** (provisional:" in text and "normal-0.2 σ = 100 k_n = 2000" in text
    assert "**not testable yet** (provisional" not in text
    # the unbracketed curve: its last flowing φ and χ there, seed by seed (the record)
    assert "| not bracketed: χ largest at 0.8000 (χ = 70, 55 by seed), the last flowing φ (0.8025 jams) |" in text
    # a φ where seeds disagree is listed, not silently reduced to its flowing seed; one that all jam is not mixed
    assert ("seeds disagree (runs that jammed or failed, of the runs there; χ and the fits use the flowing seeds "
            "only): normal-0.2 at σ = 25, k_n = 2000, φ = 0.7950: 2 of 3.") in text
    assert (tmp_path / "fig10" / "fig10.png").exists()
    # the common-window table: every curve's row, a window without enough η_r points said so
    assert "Maron-Pierce over common φ windows" in text and "| φ 0.74-0.7975 | φ 0.74-0.8 | φ 0.74-0.805 |" in text
    # σ = 100's η_r from 0.795: too few below 0.80, and over 0.74-0.805 a fit narrower than the window, said so
    assert ("| normal-0.2 | 0.133 | 100 | 2000 | – (1 points with eta_r: too few) | – (2 points with eta_r: too few) | "
            "0.8250 ± 0.001") in text and "(4 pts, φ 0.795-0.805, χ²/dof 0.0) | 0.8250 ± 0.0010 |" in text
    assert "| normal-0.2 | 0.133 | 25 | 2000 | – (0 points with eta_r: too few) |" in text
    assert "window-sensitive" not in text  # no window has a testable difference here


def test_completeness_counts_seeds_at_the_chi_maximum_and_its_neighbours(tmp_path):
    """The three points nearest the χ maximum (as φ_c's error level and n_seeds count them), not the three
    nearest the vertex: normal-0.108's vertex 0.8072 lies nearer 0.81 (one seed) than 0.8025 (three)."""
    from analysis import fig10

    cols = ["sizes", "sigma", "kn", "n", "phi", "seed", "radius_scale", "outcome", "chi", "disp_max", "cg_rtol"]
    rs = f"{_rms_scale('normal-0.108'):.6f}"
    with open(tmp_path / "points.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        for phi, chi in ((0.80, 20), (0.8025, 60), (0.805, 92), (0.8075, 88), (0.81, 62), (0.8125, 17)):
            for seed in ((0, 1, 2) if 0.802 < phi < 0.808 else (0,)):
                w.writerow(dict(sizes="normal-0.108", sigma=100, kn=2000, n=1000, phi=phi, seed=seed, radius_scale=rs,
                                outcome="done", chi=chi, disp_max="", cg_rtol=""))
    row = dict(key=f"normal-0.108|sigma=100|kn=2000|n=1000|rs={float(rs):.4f}", phi_c=0.8072, phi_max=0.805,
               phi_j=0.835)
    got = fig10.completeness(tmp_path / "points.csv", row)
    assert got["seeds_near"] == 3 and got["near"] == 6 and got["complete"]
    got = fig10.completeness(tmp_path / "points.csv", dict(row, phi_max=None))  # no centre given: the largest χ
    assert got["seeds_near"] == 3
    # an unbracketed curve records χ at its last flowing φ, seed by seed (the "last flowing φ and χ there")
    got = fig10.completeness(tmp_path / "points.csv", dict(row, edge_phi=0.8075))
    assert got["edge_chi"] == [88.0, 88.0, 88.0]
    # χ largest at an edge of the grid with nothing jammed above: the rise is still to be followed, not complete;
    # the same edge where the next φ jammed is the "not bracketed" record, which completes the curve
    assert not got["complete"]
    assert fig10.completeness(tmp_path / "points.csv", dict(row, edge_phi=0.8075, jammed_next=0.81))["complete"]
    assert fig10.completeness(tmp_path / "points.csv", row)["edge_chi"] == []
    assert got["mixed"] == []  # every run here flowed


def _cut(v: dict, bounds: dict) -> list[dict]:
    """Rows of ``v`` with the σ = 25 / k_n = 2000 curves made unbracketed (their rise cut by jamming: the
    fixture's ``jammed_next``) and given the lower bounds ``bounds`` (sizes → φ)."""
    v = dict(v)
    for sizes in bounds:
        v[(sizes, 25.0, 2000.0)] = (None, v[(sizes, 25.0, 2000.0)][1])
    rows = fig10.curve_rows(_fits(v))
    for r in rows:
        if r["sigma"] == 25.0 and r["kn"] == 2000.0 and r["sizes"] in bounds:
            r["phi_c_low"] = bounds[r["sizes"]]
    return rows


def test_a_lower_bound_can_support_b_and_contradict_e_but_not_the_other_way():
    """Where jamming cuts the σ = 25 / k_n = 2000 rise, φ_c there is only bounded below. (b) wants it above
    σ = 100's φ_c: a bound 4 errors above σ = 100's supports it at that α; (e) wants it below k_n = 500's: a
    bound cannot show that, only its opposite."""
    v = _paper_like()
    base = dict(zip(ROWS, (0.806, 0.800, 0.803, 0.810), strict=True))
    cl = fig10.claims(_cut(v, {s: b + 0.004 for s, b in base.items()}))
    assert cl["b"]["phi_c"]["verdict"] == "supported", cl["b"]["phi_c"]
    assert [d["decides"] for d in cl["b"]["phi_c"]["bounds"]] == ["for"] * 4
    assert cl["b"]["phi_c"]["bounds"][0]["z"] == pytest.approx(4.0)
    e = cl["e"]["phi_c"]  # k_n = 500's φ_c is base + 0.010 (base + 0.012 at α = 0.072): the bound lies below it
    assert e["verdict"] == "not testable: shear jamming cuts the χ rise, and no bound decides", e
    assert "φ_c(σ = 25, k_n = 2000) > 0.8100 against 0.8180 ± 0.0010" in e["why"]
    assert cl["a"]["phi_c|sigma=25|kn=2000"]["verdict"] == "not testable: shear jamming cuts the χ rise"
    # one bound 3 errors above k_n = 500's φ_c contradicts (e): a softer packing that jams below the stiffer's bound
    cl = fig10.claims(_cut(v, {**{s: b + 0.004 for s, b in base.items()}, "normal-0.28": 0.803 + 0.013}))
    assert cl["e"]["phi_c"]["verdict"] == "contradicted"
    assert [d["decides"] for d in cl["e"]["phi_c"]["bounds"]] == [None, None, "against", None]
    # bounds below σ = 100's φ_c (jamming cuts the rise early) decide nothing
    cl = fig10.claims(_cut(v, {s: b - 0.002 for s, b in base.items()}))
    assert cl["b"]["phi_c"]["verdict"] == "not testable: shear jamming cuts the χ rise, and no bound decides"
    # a bracketed row's difference and an undecided bound together: not resolved; a decisive one: supported
    cl = fig10.claims(_cut(v, {"normal-0.2": 0.800 - 0.002}))
    assert cl["b"]["phi_c"]["verdict"] == "not resolved" and len(cl["b"]["phi_c"]["differences"]) == 3
    cl = fig10.claims(_cut(v, {"normal-0.2": 0.800 + 0.004}))
    assert cl["b"]["phi_c"]["verdict"] == "supported" and cl["b"]["phi_c"]["why"].count("α = ") == 4
    # without a bound (an unbracketed curve with no flowing φ below its edge) nothing changes
    assert fig10.claims(_cut(v, {"normal-0.2": None}))["b"]["phi_c"] == fig10.claims(
        [r for r in fig10.curve_rows(_fits(v)) if not (r["sizes"] == "normal-0.2" and r["sigma"] == 25)])["b"]["phi_c"]


def test_completeness_gives_the_bound_only_at_the_upper_edge(tmp_path):
    """The bound is the highest flowing φ whose χ lies significantly (2 combined errors) below the edge's:
    0.8025's χ (105 ± 10) is within 2 errors of 0.805's (128 ± 8, the mean of two seeds), 0.80's is not."""
    cols = ["sizes", "sigma", "kn", "n", "phi", "seed", "radius_scale", "outcome", "chi", "chi_err", "disp_max",
            "cg_rtol"]
    rs = f"{_rms_scale('normal-0.28'):.6f}"
    with open(tmp_path / "points.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        for phi, seed, outcome, chi, err in ((0.79, 0, "done", 10, 2), (0.80, 0, "done", 41, 5),
                                             (0.8025, 0, "done", 105, 10), (0.805, 0, "done", 120, 8),
                                             (0.805, 1, "done", 136, 14), (0.8075, 0, "jammed", "", "")):
            w.writerow(dict(sizes="normal-0.28", sigma=25, kn=2000, n=1000, phi=phi, seed=seed, radius_scale=rs,
                            outcome=outcome, chi=chi, chi_err=err, disp_max="", cg_rtol=""))
    row = dict(key=f"normal-0.28|sigma=25|kn=2000|n=1000|rs={float(rs):.4f}", phi_c=math.nan, phi_j=0.82,
               edge_phi=0.805, phi_max=0.805)
    assert fig10.completeness(tmp_path / "points.csv", row)["phi_c_low"] == 0.80
    assert fig10.completeness(tmp_path / "points.csv", dict(row, edge_phi=0.79))["phi_c_low"] is None  # lower edge
    assert fig10.completeness(tmp_path / "points.csv", dict(row, edge_phi=None))["phi_c_low"] is None


def test_a_material_named_by_its_moments_enters_fig10_at_its_alpha():
    """A new material (a size name by moments, not a Table II row) is a curve of its own at α = s.d. / mean:
    a minimum at α = 0.2 / 1.5 is found through it as through the Table II row with the same moments."""
    v = {(s, 100.0, 2000.0): (pc, pc + 0.025) for s, pc in
         (("normal-m1.5-sd0.108", 0.806), ("normal-m1.5-sd0.2", 0.800), ("normal-m1.5-sd0.35", 0.804))}
    rows = [r for r in fig10.curve_rows(_fits({**v, ("normal-0.2", 100.0, 2000.0): (0.8, 0.825)}))  # (_fits'
            if r["sizes"] != "normal-0.2"]                                                           # fillers)
    assert [r["sizes"] for r in rows] == ["normal-m1.5-sd0.108", "normal-m1.5-sd0.2", "normal-m1.5-sd0.35"]
    assert [r["alpha"] for r in rows] == pytest.approx([0.108 / 1.5, 0.2 / 1.5, 0.35 / 1.5])
    trend = fig10.claims(rows)["a"]["phi_c|sigma=100|kn=2000"]
    assert trend["verdict"] == "supported" and trend["alpha_min"] == pytest.approx(0.2 / 1.5)


def test_common_shift_covers_its_truth_and_its_p_value_is_uniform():
    """Synthetic shifts of known truth (six α with unequal errors, as the φ_J^μ differences): the weighted mean's
    1-σ interval covers the truth 68 % of the time and p < 0.05 in 5 % of the sets; a shift that varies with α
    is flagged by its p; one α gives no common shift."""
    import numpy as np

    rng = np.random.default_rng(7)
    err = np.array([0.0105, 0.005, 0.003, 0.005, 0.0032, 0.0016])
    trials = 4000
    vals = 0.01 + err * rng.standard_normal((trials, err.size))
    res = [fig10.common_shift(v, err) for v in vals]
    cover = np.mean([abs(r["mean"] - 0.01) < r["err"] for r in res])
    low_p = np.mean([r["p_value"] < 0.05 for r in res])
    assert abs(cover - 0.683) < 0.025
    assert abs(low_p - 0.05) < 0.012
    assert res[0]["dof"] == 5
    trend = 0.01 + np.linspace(-0.02, 0.02, err.size)  # a shift that changes sign over α: not one number
    assert fig10.common_shift(trend, err)["p_value"] < 1e-3
    assert fig10.common_shift([0.01], [0.001]) is None


def test_the_claims_carry_the_common_shift_of_their_differences():
    """The paper-like truth: φ_J^μ at σ = 100 exceeds σ = 25's by 0.010 at every α (errors 0.001 each, combined
    √2 · 0.001), so (b)'s common shift is +0.010 ± 0.001 · √2 / 2 over four α with χ² = 0; (d)'s mean gap is the
    same helper's."""
    rows = fig10.curve_rows(_fits(_paper_like()))
    for r in rows:
        r.update(n_points=9, near=7, seeds_near=2, far_points=6, complete=True, complete_phi_j=True)
    cl = fig10.claims(rows)
    cs = cl["b"]["phi_j"]["common_shift"]
    assert cs["mean"] == pytest.approx(0.010, abs=1e-12)
    assert cs["err"] == pytest.approx(math.sqrt(2) * 0.001 / 2)
    assert cs["chi2"] == pytest.approx(0.0, abs=1e-12) and cs["dof"] == 3
    assert "one shift over the 4 α: +0.0100" in cl["b"]["phi_j"]["why"]
    assert cl["d"]["mean_gap"] == pytest.approx(0.025) and cl["d"]["dof"] == 3


def test_the_jamming_edge_is_recorded_seed_by_seed(tmp_path):
    """Where jamming cuts a rise: each seed's highest flowing φ and χ there, the next φ it ran and how that run
    ended (jammed at its jam strain, failed at the strain it reached), a φ below where the seed did not flow;
    a seed run only on the flank is not shown; a bracketed curve whose seeds all flowed shows none."""
    cols = ["sizes", "sigma", "kn", "n", "phi", "seed", "radius_scale", "outcome", "chi", "chi_err", "jammed_strain",
            "strain_to", "disp_max", "cg_rtol"]
    rs = f"{_rms_scale('normal-0.28'):.6f}"
    runs = ((0.80, 0, "done", 41, 5, "", 4.0), (0.8025, 0, "done", 105, 10, "", 4.0),
            (0.805, 0, "jammed", "", "", 1.7, 1.72),
            (0.80, 1, "done", 44, 6, "", 4.0), (0.8025, 1, "jammed", "", "", 0.4, 0.42),
            (0.805, 1, "done", 120, 8, "", 4.0), (0.8075, 1, "failed", "", "", "", 3.51),
            (0.76, 2, "done", 3, 1, "", 4.0))
    with open(tmp_path / "points.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        for phi, seed, outcome, chi, err, js, st in runs:
            w.writerow(dict(sizes="normal-0.28", sigma=25, kn=2000, n=1000, phi=phi, seed=seed, radius_scale=rs,
                            outcome=outcome, chi=chi, chi_err=err, jammed_strain=js, strain_to=st, disp_max="",
                            cg_rtol=""))
    row = dict(key=f"normal-0.28|sigma=25|kn=2000|n=1000|rs={float(rs):.4f}", phi_c=math.nan, phi_j=0.82,
               edge_phi=0.805, phi_max=0.805)
    row.update(fig10.completeness(tmp_path / "points.csv", row))
    by = {e["seed"]: e for e in row["seed_edges"]}
    assert set(by) == {0, 1, 2}
    assert (by[0]["top_phi"], by[0]["chi"], by[0]["chi_err"]) == (0.8025, 105.0, 10.0)
    assert (by[0]["next_phi"], by[0]["next_outcome"], by[0]["next_strain"]) == (0.805, "jammed", 1.7)
    assert (by[1]["top_phi"], by[1]["next_phi"], by[1]["next_outcome"], by[1]["next_strain"]) == (
        0.805, 0.8075, "failed", 3.51)
    assert by[1]["stopped_below"] == [0.8025]  # this seed's packing at 0.8025 jammed, its 0.805 flowed
    assert by[2]["next_phi"] is None and by[2]["top_phi"] == 0.76
    assert [e["seed"] for e in fig10.edge_rows(row)] == [0, 1]  # seed 2 is on the flank only
    assert fig10.edge_rows(dict(row, phi_c=0.806, mixed=[])) == []  # bracketed, every seed flowed
    assert [e["seed"] for e in fig10.edge_rows(dict(row, phi_c=0.806))] == [0, 1]  # bracketed, seeds disagree


def test_window_fits_recover_a_known_divergence_in_every_common_window(tmp_path):
    """η_r exactly (1 − φ/φ_J)^(−b) (two seeds at one φ, a jammed run, another curve beside it): each common
    window's fit returns φ_J and b, whatever the window; a window with too few points says so."""
    import numpy as np

    phi_j, b = 0.826, 1.9
    rs = f"{_rms_scale('normal-0.28'):.6f}"
    cols = ["sizes", "sigma", "kn", "n", "phi", "seed", "radius_scale", "outcome", "eta_r", "eta_r_err",
            "n_snapshots", "n_independent", "cpu_seconds", "disp_max", "cg_rtol"]
    with open(tmp_path / "points.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        for phi in (0.74, 0.76, 0.78, 0.79, 0.7975, 0.80, 0.8025, 0.805, 0.81):
            eta = float((1 - phi / phi_j) ** -b)
            for seed in ((0, 1) if phi == 0.79 else (0,)):
                w.writerow(dict(sizes="normal-0.28", sigma=25, kn=2000, n=1000, phi=phi, seed=seed, radius_scale=rs,
                                outcome="done", eta_r=eta, eta_r_err=0.02 * eta, n_snapshots=100, n_independent=10,
                                cpu_seconds=60, disp_max="", cg_rtol=""))
        w.writerow(dict(sizes="normal-0.28", sigma=25, kn=2000, n=1000, phi=0.8125, seed=0, radius_scale=rs,
                        outcome="jammed", eta_r="", eta_r_err="", n_snapshots=0, n_independent=0, cpu_seconds=60,
                        disp_max="", cg_rtol=""))
        w.writerow(dict(sizes="normal-0.28", sigma=100, kn=2000, n=1000, phi=0.80, seed=0, radius_scale=rs,
                        outcome="done", eta_r=1.0, eta_r_err=0.1, n_snapshots=100, n_independent=10, cpu_seconds=60,
                        disp_max="", cg_rtol=""))  # another curve: not pooled with this one
    row = dict(key=f"normal-0.28|sigma=25|kn=2000|n=1000|rs={_rms_scale('normal-0.28'):.4f}")
    got = fig10.window_fits(tmp_path / "points.csv", row, highs=(0.7975, 0.805, 0.7801))
    for high, n in (("0.7975", 5), ("0.8050", 8)):
        assert got[high]["n_points"] == n and got[high]["phi_range"] == [0.74, float(high)]
        assert got[high]["phi_j"] == pytest.approx(phi_j, abs=1e-5) and got[high]["phi_j_err"] < 1e-3
    assert "too few" in got["0.7801"]["status"]  # three points (0.74-0.78) for a two-parameter fit and its errors
    assert np.isfinite(got["0.8050"]["chi2_red"])


def test_a_phi_j_ordering_that_a_common_window_loses_is_marked_window_sensitive():
    """claims() recomputes (b), (c), (e) for φ_J^μ over each common window in the rows' ``mp_windows``: one
    window where an α falls within 2 σ makes the own-window verdict window-sensitive, and the report says so."""
    rows = fig10.curve_rows(_fits(_paper_like()))
    for r in rows:  # the paper-like truth in both windows, errors 0.001 ...
        r["mp_windows"] = {h: dict(phi_j=r["phi_j"], phi_j_err=0.001) for h in ("0.8000", "0.8050")}
    cl = fig10.claims(rows)
    assert cl["b"]["phi_j"]["verdict"] == "supported" and cl["b"]["phi_j"]["window_robust"]
    assert set(cl["b"]["phi_j"]["windows"]) == {"0.8000", "0.8050"}
    assert fig10.window_mark(cl["b"]["phi_j"]) == ""
    for r in rows:  # ... but in the narrower window σ = 25's φ_J at α = 0.187 comes within 1 σ of σ = 100's
        if r["sizes"] == "normal-0.28" and r["sigma"] == 25.0 and r["kn"] == 2000.0:
            r["mp_windows"]["0.8000"] = dict(phi_j=r["phi_j"] + 0.009, phi_j_err=0.001)
    cl = fig10.claims(rows)
    assert cl["b"]["phi_j"]["verdict"] == "supported" and not cl["b"]["phi_j"]["window_robust"]
    assert cl["b"]["phi_j"]["windows"]["0.8000"]["verdict"] == "not resolved"
    assert cl["b"]["phi_j"]["windows"]["0.8050"]["verdict"] == "supported"
    assert fig10.window_mark(cl["b"]["phi_j"]) == " (window-sensitive: not resolved in a common window, below)"
    for r in rows:  # a window where no α has a fit in both conditions says nothing: not a change of verdict
        r["mp_windows"]["0.8000"] = {"status": "3 points with eta_r: too few"}
    cl = fig10.claims(rows)
    assert cl["b"]["phi_j"]["windows"]["0.8000"]["verdict"] == "not testable yet"
    assert cl["b"]["phi_j"]["window_robust"] and fig10.window_mark(cl["b"]["phi_j"]) == ""

