"""Finite-size scaling of the rigidity transition from the committed campaign files alone (issue 16).

    python scripts/fss_report.py [RESULTS] [--out results/fss] [--family KEY]

RESULTS (default results/rigidity) holds the campaign's points.csv, series/, pairs/ and clusters/. The FSS family
(default: the `normal-0.2` preset, α = 0.133, σ = 100, k_n = 2000, a = rms radius, the campaigns' first step setting) is
every curve whose key equals ``--family`` once its ``|n=<N>`` is removed. Per size: φ_c(N) by the rigidity
report's method (parabola in log χ, bootstrap over seeds, snapshots and window), with the seeds per point in its window
and the window sensitivity (φ_c through the points within ±0.003-0.0105 of the χ maximum). Then:

* φ_c∞ and ν from φ_c(L) = φ_c∞ + A L^(−1/ν), with L = √N (the paper's choice) and with L = the box side at
  φ_c, √(π N ⟨a²⟩/φ_c) (ν is free from 4 sizes on — three parameters and at least one degree of freedom; ν is always
  also held at 4/3 and at 1);
* collapses (``analysis.scaling.fit_collapse``, Houdayer-Hartmann S, bootstrap errors of global refits)
  of f_rig (β/ν), χ (γ/ν) and ξ/L (ν; ξ from the g(r) tail and from finite rigid clusters), with free
  exponents, and with the exponents fixed at 2D percolation (ν = 4/3, β/ν = 5/48, γ/ν = 43/24) and at 2D
  Ising (1, 1/8, 7/4), φ_c∞ free: S of each, and which class the data prefer (ΔS = S_Ising − S_perc;
  𝒩 S is a χ² over the 𝒩 collapse terms, so 𝒩 ΔS is the likelihood-ratio statistic: below 1, neither).
  A fit that ends at the edge of its φ window or of a bound is flagged in the table (the fitter's warning).

* exponents that do not go through χ's fit (``analysis.cluster_exponents``): the fractal dimension D of the
  largest rigid cluster (M ∝ L^D, at φ = 0.805 and at φ_c(N)), τ of the cluster-size distribution where
  cluster files are committed, and χ at its grid maximum against L with local slopes (γ/ν's effective value).

Writes ``fits.json``, ``table.md``, ``phi_c_L.png`` and ``collapse_<quantity>.png`` under ``--out``. With
fewer than 2 sizes it writes what it has and says what is missing.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
# the method lives in analysis.fss (over analysis.campaign); this script writes its tables and figures
from analysis.fss import (COLLAPSES, FAMILY, PAPER, cluster_exponents, collapse_data, collapses, extrapolations,  # noqa: E402
                          lfdem_label_sizes, rate_response, sizes_of)
from analysis.campaign import update_results_md  # noqa: E402

def lfdem_label_table(sizes_lf: dict, ext_lf: dict) -> list[str]:
    lines = ["", "LF-DEM-style labels (the written-state artefact), per size:", "",
             "| N | φ_c^LF(N) | window | seeds per point in the window | error from | φ_c^LF with the window's "
             "half-width |", "|---|---|---|---|---|---|"]
    for n, (_, f, _) in sizes_lf.items():
        if f.get("status") == "ok":
            seeds = ", ".join(str(k) for k in f.get("seeds_in_window") or [])
            scan = " / ".join(f"±{h}: " + ("–" if v is None else f"{v:.4f}") for h, v in (f.get("window_scan") or {}).items())
            lines.append(f"| {n} | {f['phi_c']:.4f} ± {f['phi_c_err']:.4f} | {f['window'][0]:.4f}-{f['window'][1]:.4f} | "
                         f"{seeds} | {f.get('error_level', '')} | {scan} |")
        else:
            lines.append(f"| {n} | – | | | {f.get('status')} | |")
    for name in ("sqrt_N",):
        for label, e in ext_lf.get(name, {}).items():
            if e.get("status") == "ok":
                lines.append(f"| ∞ ({name}, {label}) | {e['phi_c_inf']:.4f} ± {e['phi_c_inf_err']:.4f} | "
                             f"χ²/dof {e['chi2_red']:.2f} | | amplitude {e['amplitude']:.3g} ± {e['amplitude_err']:.2g} | |")
    if ext_lf.get("status") != "ok":
        lines.append(f"| ∞ | – | | | {ext_lf.get('status')} | |")
    else:
        lines.append(no_shift_row(ext_lf["constant"], 6))
    return lines


def rate_table(resp: dict) -> list[str]:
    """φ_c against the relabelling rate (0: correct labels, 0.65: LF-DEM's, 1: every sliding contact), and the
    rate the paper's φ_c∞ would need."""
    rates = list(resp["pooled"]) or [f"{r:.3f}" for r in (0.0, resp["lfdem_rate"], 1.0)]

    def cell(e: dict) -> str:
        if "phi_c" not in e:
            return "– (" + str(e.get("status", "")).split(" (")[0] + ")"
        lb = " (lower bound)" if "lower bound" in str(e.get("error_level", "")) else ""
        return f"{e['phi_c']:.4f} ± {e['phi_c_err']:.4f}{lb}"

    lines = ["", "φ_c against the rate at which sliding contacts are relabelled non-sliding "
             "(0: correct labels; LF-DEM writes 0.65 ± 0.006):", "",
             "| N | " + " | ".join(f"rate {float(r):.2f}" for r in rates) + " |", "|---|" + "---|" * len(rates)]
    for n, row in resp["sizes"].items():
        lines.append(f"| {n} | " + " | ".join(cell(row.get(r, {})) for r in rates) + " |")
    pooled = []
    for r in rates:
        p = resp["pooled"].get(r, {})
        extra = f", χ²/dof {p['chi2']:.1f}/{p['dof']}" if "chi2" in p else ""
        pooled.append(cell(p) + f" ({p.get('n_sizes', 0)} sizes{extra})")
    lines.append("| pooled | " + " | ".join(pooled) + " |")
    h = resp["rate_for_target"]
    if h["status"] == "ok":
        lines.append(f"| rate for φ_c = {resp['target']:.4f} (the paper's) | {h['rate']:.3f} ± {h['rate_err']:.3f} "
                     f"(linear between rates {h['between'][0]:.2f} and {h['between'][1]:.2f}"
                     + (f"; {h['rate_quadratic']:.3f} through all three" if h.get("rate_quadratic") is not None else "")
                     + "); LF-DEM's "
                     f"{resp['lfdem_rate']:.3f} ± {resp['lfdem_rate_err']:.3f} is {abs(h['z_against_lfdem_rate']):.1f} σ "
                     f"{'above' if h['z_against_lfdem_rate'] < 0 else 'below'} it |" + " |" * (len(rates) - 1))
    else:
        lines.append(f"| rate for φ_c = {resp['target']:.4f} | {h['status']} |" + " |" * (len(rates) - 1))
    return lines


def no_shift_row(c: dict, columns: int) -> str:
    """The no-shift model's row (φ_c(N) = const): its value, χ²/dof and p."""
    return (f"| no shift (φ_c(N) = const) | {c['phi_c']:.4f} ± {c['phi_c_err']:.4f} | χ²/dof {c['chi2']:.1f}/{c['dof']} "
            f"(p = {c['p']:.2f}) |" + " |" * (columns - 3))


def write_table(out: Path, ext: dict, col: dict) -> str:
    lines = ["| N | φ_c(N) | window | seeds per point in the window | φ_c with the window's half-width "
             "(point estimates: the window sensitivity) |", "|---|---|---|---|---|"]
    for n, f in ext["phi_c_N"].items():
        scan = " / ".join(f"±{h}: " + ("–" if v is None else f"{v:.4f}") for h, v in (f.get("window_scan") or {}).items())
        seeds = ", ".join(str(k) for k in f.get("n_seeds") or [])
        lines.append(f"| {n} | {f['phi_c']:.4f} ± {f['phi_c_err']:.4f} | {f['window'][0]:.4f}-{f['window'][1]:.4f} | "
                     f"{seeds} | {scan} |")
    if ext.get("status") != "ok":
        lines += ["", f"φ_c∞: {ext.get('status')}"]
    else:
        lines += ["", "| L | fit | φ_c∞ | ν | χ²/dof |", "|---|---|---|---|---|"]
        for name in ("sqrt_N", "box_side"):
            for label, e in ext[name].items():
                if e.get("status") == "ok":
                    lines.append(f"| {name} | {label} | {e['phi_c_inf']:.4f} ± {e['phi_c_inf_err']:.4f} | "
                                 f"{e['nu']:.2f} ± {e['nu_err']:.2f} | {e['chi2_red']:.2f} |")
                else:
                    lines.append(f"| {name} | {label} | {e.get('status')} | | |")
        c = ext["constant"]
        lines.append(f"| – | no shift (φ_c(N) = const) | {c['phi_c']:.4f} ± {c['phi_c_err']:.4f} | | "
                     f"{c['chi2_red']:.2f} (p = {c['p']:.2f}) |")
    lines += ["", f"(paper: φ_c∞ ≈ {PAPER['phi_c_inf']}, ν ≈ {PAPER['nu']}, β/ν ≈ {PAPER['beta_over_nu']:.3f}, "
              f"γ/ν ≈ {PAPER['gamma_over_nu']:.3f}, chosen by eye)", "",
              "| collapse | exponents | φ_c∞ | ν | ratio (β/ν, γ/ν, or 1) | S (𝒩 terms) |", "|---|---|---|---|---|---|"]
    for name, c in col.items():
        if c.get("status") != "ok":
            lines.append(f"| {name} | {c.get('status')} | | | | |")
            continue
        for which in ("free", "2D percolation", "2D Ising"):
            f = c[which]
            flag = " (at a window or bound edge: not a fit)" if f.get("warnings") else ""
            lines.append(f"| {name} | {which}{flag} | {f['phi_c']:.4f} ± {f['phi_c_err']:.4f} | {f['nu']:.2f} ± "
                         f"{f['nu_err']:.2f} | {f['ratio']:.3f} ± {f['ratio_err']:.3f} | {f['S']:.2f} ({f['n_terms']}) |")
        lines.append(f"| {name} | prefers **{c['prefers']}** | S_Ising − S_perc = "
                     f"{c['delta_S_ising_minus_percolation']:+.2f} (𝒩 ΔS = {c['likelihood_ratio_stat']:+.1f}) | | | |")
    text = "\n".join(lines) + "\n"
    (out / "table.md").write_text(text)
    return text


def figures(out: Path, sizes: dict, ext: dict, col: dict, ext_lf: dict | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from analysis.figures import plot_fss_collapse
    from analysis.scaling import CollapseFit

    if ext["phi_c_N"]:
        fig, ax = plt.subplots(figsize=(5, 4))
        n = np.array([float(k) for k in ext["phi_c_N"]])
        pc = np.array([v["phi_c"] for v in ext["phi_c_N"].values()])
        pe = np.array([v["phi_c_err"] for v in ext["phi_c_N"].values()])
        ax.errorbar(n ** -0.5, pc, pe, fmt="o", color="k", label="φ_c(N)")
        e = next((v for v in ext.get("sqrt_N", {}).values() if v.get("status") == "ok"), None)
        if e:
            x = np.linspace(0, n.min() ** -0.5 * 1.1, 50)
            with np.errstate(divide="ignore"):
                ax.plot(x, e["phi_c_inf"] + e["amplitude"] * x ** (1.0 / e["nu"]), "-",
                        label=f"φ_c∞ = {e['phi_c_inf']:.4f}, ν = {e['nu']:.2f}")
        if ext_lf and ext_lf.get("phi_c_N"):
            nl = np.array([float(k) for k in ext_lf["phi_c_N"]])
            ax.errorbar(nl ** -0.5, [v["phi_c"] for v in ext_lf["phi_c_N"].values()],
                        [v["phi_c_err"] for v in ext_lf["phi_c_N"].values()], fmt="o", mfc="none", color="C1",
                        label="φ_c(N), LF-DEM-style labels")
        ax.axhline(PAPER["phi_c_inf"], ls=":", c="0.5", lw=0.8, label=f"paper's φ_c∞ ≈ {PAPER['phi_c_inf']} (extrapolated)")
        ax.set_xlabel("1/√N"), ax.set_ylabel("φ_c"), ax.legend(fontsize=7)
        ax.set_title("φ_c against size, normal α = 0.133, σ = 100", fontsize=9)
        fig.tight_layout()
        fig.savefig(out / "phi_c_L.png", dpi=120)
        plt.close(fig)
    for name, quantity, c_, e_ in COLLAPSES:
        c = col.get(name, {})
        if c.get("status") != "ok":
            continue
        f = c["free"]
        fit = CollapseFit(f["phi_c"], f["phi_c_err"], f["nu"], f["nu_err"], f["ratio"], f["ratio_err"], f["S"],
                          f["n_terms"], np.zeros((3, 3)), f["error_rule"], quantity, tuple(f["fixed"]), f["success"])
        fig = plot_fss_collapse(collapse_data(sizes, c_, e_), quantity, fit)
        fig.savefig(out / f"collapse_{name}.png", dpi=120)
        plt.close(fig)


def cluster_table(ce: dict) -> list[str]:
    lines = ["", f"Cluster exponents and χ_max(L) (φ = {ce['phi']} is the grid point nearest every φ_c(N)):", "",
             "| N | ⟨largest⟩ at φ | at φ_c(N) | χ max (at φ); the parabola's peak | τ (s_min = 10 / 20 / 50, s ≤ N/10) | width of the f_rig rise (0.25 → 0.75) | FWHM of χ's peak (log-χ parabola, the narrowest window; at ±0.003 / ±0.0055 / ±0.0075 / ±0.0105) |",
             "|---|---|---|---|---|---|---|"]
    for n, e in ce["per_size"].items():
        tau = " / ".join(f"{t['tau']:.2f} ± {t['err']:.2f}" for t in e.get("tau", {}).values()) or "no cluster file"
        lines.append(f"| {n} | {e.get('largest', float('nan')):.0f} ± {e.get('largest_err', float('nan')):.0f} | "
                     f"{e.get('largest_at_phi_c', float('nan')):.0f} ± {e.get('largest_at_phi_c_err', float('nan')):.0f} | "
                     f"{e.get('chi_max', float('nan')):.0f} ± {e.get('chi_max_err', float('nan')):.0f} "
                     f"({e.get('chi_max_phi', float('nan')):.4f})"
                     + (f"; {e['chi_peak']:.0f} ± {e['chi_peak_err']:.0f}" if "chi_peak" in e else "") + f" | {tau} | "
                     + (f"{e['width']:.5f} ± {e['width_err']:.5f} |" if "width" in e else "not crossed |")
                     + (f" {e['chi_fwhm']:.5f} ± {e['chi_fwhm_err']:.5f} ("
                        + " / ".join("–" if v is None else f"{v:.4f}" for v in e["chi_fwhm_scan"].values())
                        + ") |" if "chi_fwhm" in e else " – |"))
    for name, what in (("D_at_phi", "D (largest cluster at φ)"), ("D_at_phi_c", "D (largest cluster at φ_c(N))"),
                       ("gamma_over_nu_chi_max", "γ/ν (χ at its grid maximum)"),
                       ("gamma_over_nu_chi_peak", "γ/ν (the parabola's peak height, narrowest window)"),
                       ("minus_inv_nu_width", "−1/ν (width of the f_rig rise ∝ L^(−1/ν))"),
                       ("minus_inv_nu_chi_fwhm", "−1/ν (FWHM of χ's peak ∝ L^(−1/ν))"),
                       ("gamma_over_nu_largest_max", "γ/ν (χ_P = N Var(s_max/N) at its grid maximum)"),
                       ("gamma_over_nu_largest_peak", "γ/ν (χ_P's parabola peak height)"),
                       ("largest_rel_fluct", "slope of √Var(P)/⟨P⟩ at χ_P's max (0 critical, −1 self-averaging)")):
        f = ce.get(name, {"status": "not computed"})
        if "D" not in f:
            lines.append(f"| {what} | {f['status']} | | | | | |")
            continue
        local = ", ".join(f"{s:.2f} ± {e:.2f}" for _, _, s, e in f["local"])
        nu = {"minus_inv_nu_width": "nu_width", "minus_inv_nu_chi_fwhm": "nu_chi_fwhm"}.get(name)
        extra = f"ν = {ce[nu]['nu']:.2f} ± {ce[nu]['err']:.2f}" if nu in ce else ""
        lines.append(f"| {what} | {f['D']:.2f} ± {f['err']:.2f} | χ²/dof {f['chi2']:.1f}/{f['dof']} | "
                     f"local: {local} | | {extra} | |")
    lines.append(f"| 2D percolation | D = {ce['percolation']['D']:.3f} | | γ/ν = 1.792 | τ = {ce['percolation']['tau']:.3f} | "
                 "ν = 4/3: −1/ν = −0.75 (2D Ising ν = 1) | |")
    lines += ["", "The largest rigid cluster's fraction P = s_max/N (percolation's order parameter in a finite box; "
              "f_rig counts every rigid cluster): its susceptibility χ_P = N Var(P), seeds pooled as χ's:", "",
              "| N | χ_P max (at φ) | χ_P's parabola peak (vertex; window) | φ_c from χ_P's maximum | √Var(P)/⟨P⟩ at χ_P's max | χ max (at φ), for comparison | corr(P, f_incl − P) at φ = " + f"{ce['phi']} |",
              "|---|---|---|---|---|---|---|"]
    for n, e in ce["per_size"].items():
        if "chi_largest_max" not in e:
            lines.append(f"| {n} | no largest-cluster series | | | | | |")
            continue
        peak = (f"{e['chi_largest_peak']:.0f} ± {e['chi_largest_peak_err']:.0f} ({e['chi_largest_vertex']:.4f}; "
                f"±{e['chi_largest_window']:g})" if "chi_largest_peak" in e else "no window fits")
        pc = (f"{e['phi_c_largest']:.4f} ± {e['phi_c_largest_err']:.4f}" if "phi_c_largest" in e else "not fitted")
        lines.append(f"| {n} | {e['chi_largest_max']:.0f} ± {e['chi_largest_max_err']:.0f} ({e['chi_largest_max_phi']:.4f}) | "
                     f"{peak} | {pc} | "
                     + (f"{e['largest_rel_fluct']:.3f} ± {e['largest_rel_fluct_err']:.3f}" if "largest_rel_fluct" in e else "–")
                     + f" | {e.get('chi_max', float('nan')):.0f} ({e.get('chi_max_phi', float('nan')):.4f}) | "
                     + (f"{e['largest_rest_corr']:.2f} ± {e['largest_rest_corr_err']:.2f}" if "largest_rest_corr" in e else "–")
                     + " |")
    return lines


def main(argv=None):
    from jaxsusp.config import script_parser

    args = script_parser(__doc__, [
        ("results", {"nargs": "?", "default": str(ROOT / "results" / "rigidity")}),
        ("--out", {"default": str(ROOT / "results" / "fss")}),
        ("--family", {"default": FAMILY}),
        ("--n-boot", {"type": int, "default": 50}),
    ]).parse_args(argv)  # fmt: skip
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    sizes = sizes_of(Path(args.results), args.family)
    ext, col = extrapolations(sizes), collapses(sizes, n_boot=args.n_boot)
    sizes_lf = lfdem_label_sizes(sizes)
    ext_lf = extrapolations(sizes_lf)
    ce = cluster_exponents(Path(args.results), sizes)
    resp = rate_response(sizes, fits={"f_rig": {n: f for n, (_, f, _) in sizes.items()},
                                      "f_rig_lfdem": {n: f for n, (_, f, _) in sizes_lf.items()}})
    (out / "fits.json").write_text(json.dumps({"family": args.family, "sizes": sorted(sizes),
                                               "extrapolation": ext, "extrapolation_lfdem_labels": ext_lf,
                                               "collapses": col, "cluster_exponents": ce, "label_rate_response": resp,
                                               "paper": PAPER},
                                              indent=1, default=float))
    text = write_table(out, ext, col)
    text += "\n".join(lfdem_label_table(sizes_lf, ext_lf) + rate_table(resp) + cluster_table(ce)) + "\n"
    (out / "table.md").write_text(text + "\n(end of table)\n")
    print(text)
    figures(out, sizes, ext, col, ext_lf)
    print(f"wrote {out}/fits.json, table.md and figures ({len(sizes)} sizes: {sorted(sizes)})")
    if Path(args.results) == ROOT / "results" / "rigidity" and out == ROOT / "results" / "fss":
        names = update_results_md(ROOT / "RESULTS.md", out / "table.md", {"fss-table": ("| N | φ_c(N) |", "(end of table)")})
        print(f"RESULTS.md blocks rewritten: {names}")
    return ext, col


if __name__ == "__main__":
    from jaxsusp.config import script_main

    raise SystemExit(script_main(main))
