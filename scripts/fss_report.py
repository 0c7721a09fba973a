"""Finite-size scaling of the rigidity transition from the committed campaign files alone (issue 16).

    python scripts/fss_report.py [RESULTS] [--out results/fss] [--family KEY]

RESULTS (default results/rigidity) holds the campaign's points.csv, series/, pairs/ and clusters/. The FSS family
(default: the `normal-0.2` preset, α = 0.133, σ = 100, k_n = 2000, a = rms radius, the campaigns' first step setting) is
every curve whose key equals ``--family`` once its ``|n=<N>`` is removed. Per size: φ_c(N) by the rigidity
report's method (parabola in log χ, bootstrap over snapshots and window). Then:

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
import math
import sys
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from analysis import campaign as rr  # noqa: E402  (the campaign's method)

from analysis.scaling import extrapolate_phi_c, fit_collapse  # noqa: E402

FAMILY = "normal-0.2|sigma=100|kn=2000|rs=0.6608"
CLASSES = {
    "2D percolation": {"nu": 4.0 / 3.0, "order": 5.0 / 48.0, "susceptibility": 43.0 / 24.0},
    "2D Ising": {"nu": 1.0, "order": 1.0 / 8.0, "susceptibility": 7.0 / 4.0},
}
PAPER = {"phi_c_inf": 0.7946, "nu": 1.33, "beta_over_nu": 0.14 / 1.33, "gamma_over_nu": 2.4 / 1.33}
#: the collapses: (name, scaling quantity, points.csv / ξ column, its error)
COLLAPSES = (
    ("f_rig", "order", "f_rig", "f_rig_err"),
    ("chi", "susceptibility", "chi", "chi_err"),
    ("xi_gr", "correlation_length", "xi_gr", "xi_gr_err"),
    ("xi_cluster", "correlation_length", "xi_cluster", "xi_cluster_err"),
)


def family_of(key: str) -> str:
    return "|".join(p for p in key.split("|") if not p.startswith("n="))


def sizes_of(results: Path, family: str = FAMILY) -> dict:
    """{N: (points, φ_c fit, ξ per φ)} of the family's curves (points pooled over seeds per φ)."""
    out = {}
    for key, pts in rr.load(results).items():
        if family_of(key) != family:
            continue
        n = int(pts[0][0]["n"])
        fit = rr.fit_curve_phi_c(pts, "f_rig", n)
        out[n] = (pts, fit, rr.curve_xi(results, pts))
    return dict(sorted(out.items()))


def lfdem_label_sizes(sizes: dict) -> dict:
    """The same sizes with φ_c(N) from the LF-DEM-style labels (f_rig_lfdem: sliding contacts relabelled
    non-sliding at LF-DEM's measured rate), for the written-label transition's own extrapolation."""
    return {n: (pts, rr.fit_curve_phi_c(pts, "f_rig_lfdem", n), xi) for n, (pts, _, xi) in sizes.items()}


def lfdem_label_table(sizes_lf: dict, ext_lf: dict) -> list[str]:
    lines = ["", "LF-DEM-style labels (the written-state artefact), per size:", "",
             "| N | φ_c^LF(N) | window | status |", "|---|---|---|---|"]
    for n, (_, f, _) in sizes_lf.items():
        if f.get("status") == "ok":
            lines.append(f"| {n} | {f['phi_c']:.4f} ± {f['phi_c_err']:.4f} | {f['window'][0]:.4f}-{f['window'][1]:.4f} | ok |")
        else:
            lines.append(f"| {n} | – | | {f.get('status')} |")
    for name in ("sqrt_N",):
        for label, e in ext_lf.get(name, {}).items():
            if e.get("status") == "ok":
                lines.append(f"| ∞ ({name}, {label}) | {e['phi_c_inf']:.4f} ± {e['phi_c_inf_err']:.4f} | "
                             f"χ²/dof {e['chi2_red']:.2f} | amplitude {e['amplitude']:.3g} ± {e['amplitude_err']:.2g} |")
    if ext_lf.get("status") != "ok":
        lines.append(f"| ∞ | – | | {ext_lf.get('status')} |")
    return lines


def collapse_data(sizes: dict, column: str, err_column: str) -> dict:
    """{L = √N: (φ, value, error)} over the finished points with a finite, positive error."""
    data = {}
    for n, (pts, _, xi) in sizes.items():
        phi, v, e = [], [], []
        for r, s in pts:
            if s is None:
                continue
            src = xi.get(f"{rr.to_float(r['phi']):.4f}", {}) if column.startswith("xi") else r
            val, err = rr.to_float(src.get(column)), rr.to_float(src.get(err_column))
            if math.isfinite(val) and math.isfinite(err) and err > 0:
                phi.append(rr.to_float(r["phi"]))
                v.append(val)
                e.append(err)
        if len(phi) >= 3:
            data[math.sqrt(n)] = (np.array(phi), np.array(v), np.array(e))
    return data


def _fit_entry(fit) -> dict:
    return {"phi_c": fit.phi_c, "phi_c_err": fit.phi_c_err, "nu": fit.nu, "nu_err": fit.nu_err,
            "ratio": fit.ratio, "ratio_err": fit.ratio_err, "S": fit.quality, "n_terms": fit.n_terms,
            "fixed": list(fit.fixed), "error_rule": fit.error_rule, "success": bool(fit.success)}


def collapses(sizes: dict, n_boot: int = 50) -> dict:
    out = {}
    for name, quantity, col, ecol in COLLAPSES:
        data = collapse_data(sizes, col, ecol)
        if len(data) < 2:
            out[name] = {"status": f"{len(data)} sizes with >= 3 points: a collapse needs 2"}
            continue
        entry = {"status": "ok", "sizes_L": sorted(data)}
        for which, fix in [("free", None)] + [
                (cls, {"nu": ex["nu"]} if quantity == "correlation_length" else {"nu": ex["nu"], "ratio": ex[quantity]})
                for cls, ex in CLASSES.items()]:
            with warnings.catch_warnings(record=True) as caught:  # the fitter's edge warnings go into the entry
                warnings.simplefilter("always")
                entry[which] = _fit_entry(fit_collapse(data, quantity, fix=fix, n_boot=n_boot))
            entry[which]["warnings"] = [str(w.message) for w in caught]
        sp, si = entry["2D percolation"], entry["2D Ising"]
        entry["delta_S_ising_minus_percolation"] = si["S"] - sp["S"]
        # 𝒩 S is a χ² over the collapse terms: 𝒩 ΔS < 1 is no preference at all
        lr = entry["delta_S_ising_minus_percolation"] * min(sp["n_terms"], si["n_terms"])
        entry["likelihood_ratio_stat"] = lr
        entry["prefers"] = "neither (𝒩 ΔS < 1)" if abs(lr) < 1 else ("2D percolation" if lr > 0 else "2D Ising")
        out[name] = entry
    return out


def _a_rms(xi: dict) -> float:
    """The rms radius of a size's particles, from its pair files (1.0, the a = rms-radius unit, without them)."""
    return next((float(e["a_rms"]) for e in xi.values() if "a_rms" in e), 1.0)


def extrapolations(sizes: dict) -> dict:
    ok = [(n, f) for n, (_, f, _) in sizes.items() if f.get("status") == "ok"]
    out = {"phi_c_N": {str(n): {"phi_c": f["phi_c"], "phi_c_err": f["phi_c_err"], "window": f["window"]}
                       for n, f in ok}}
    if len(ok) < 2:
        out["status"] = f"{len(ok)} sizes with a phi_c: the extrapolation needs 2 (nu fixed) or 4 (nu free)"
        return out
    n = np.array([k for k, _ in ok], float)
    pc = np.array([f["phi_c"] for _, f in ok])
    pe = np.array([f["phi_c_err"] for _, f in ok])
    a2 = np.array([_a_rms(sizes[int(k)][2]) ** 2 for k in n])  # ⟨a²⟩ in the positions' unit (1 for a = rms radius)
    lengths = {"sqrt_N": np.sqrt(n), "box_side": np.sqrt(np.pi * n * a2 / pc)}
    for name, L in lengths.items():
        fits = {}
        runs = [("free", None)] if len(ok) >= 4 else []
        if len(ok) < 4:  # three parameters through three points: no error, no test, often no solution
            fits["free"] = {"status": f"nu free needs 4 sizes (3 parameters, 1 degree of freedom); {len(ok)} here"}
        runs += [("nu=4/3", 4.0 / 3.0), ("nu=1", 1.0)]
        for label, nu in runs:
            try:
                e = extrapolate_phi_c(L, pc, pe, nu=nu, nu0=1.2)
            except ValueError as err:
                fits[label] = {"status": str(err)}
                continue
            fits[label] = {"status": "ok", "phi_c_inf": e.phi_c_inf, "phi_c_inf_err": e.phi_c_inf_err,
                           "amplitude": e.c, "amplitude_err": e.c_err, "nu": e.nu,
                           "nu_err": e.nu_err, "chi2_red": e.chi2_red}
            if nu is None and not (abs(e.c) > e.c_err and e.nu_err < e.nu):
                # φ_c(L) flat within errors: ν (and with it φ_c∞) is not determined; say so, keep the numbers
                fits[label] = {"status": f"not determined: no shift of phi_c with L is resolved (amplitude "
                                         f"{e.c:.3g} ± {e.c_err:.3g}, nu {e.nu:.3g} ± {e.nu_err:.3g})",
                               "raw": fits[label]}
        out[name] = fits
    out["status"] = "ok"
    return out


def write_table(out: Path, ext: dict, col: dict) -> str:
    lines = ["| N | φ_c(N) | window |", "|---|---|---|"]
    for n, f in ext["phi_c_N"].items():
        lines.append(f"| {n} | {f['phi_c']:.4f} ± {f['phi_c_err']:.4f} | {f['window'][0]:.4f}-{f['window'][1]:.4f} |")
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


PHI_AT_PEAK = 0.805  # the grid point nearest every size's φ_c(N) (0.8041-0.8047): D is also read off here


def _pooled_at(pts, phi):
    for r, ser in pts:
        if ser is not None and abs(rr.to_float(r["phi"]) - phi) < 1e-6:
            return r, ser
    return None, None


def _largest_at_phi_c(pts, fit, n):
    """⟨largest rigid cluster⟩ (particles) at φ_c(N): ln M linear in φ between the grid points either side,
    its error from theirs and from φ_c(N)'s (the slope times φ_c_err): the last dominates near φ_c."""
    rows = sorted(((rr.to_float(r["phi"]), rr.to_float(r.get("largest_cluster")) * n, rr.to_float(r.get("largest_cluster_err")) * n)
                   for r, ser in pts if ser is not None), key=lambda t: t[0])
    rows = [t for t in rows if math.isfinite(t[1]) and math.isfinite(t[2])]
    pc, pe = fit["phi_c"], fit["phi_c_err"]
    for (p0, m0, e0), (p1, m1, e1) in zip(rows, rows[1:]):
        if p0 <= pc <= p1 and m0 > 0 and m1 > 0:
            t = (pc - p0) / (p1 - p0)
            slope = (math.log(m1) - math.log(m0)) / (p1 - p0)
            m = math.exp((1 - t) * math.log(m0) + t * math.log(m1))
            rel = math.sqrt(((1 - t) * e0 / m0) ** 2 + (t * e1 / m1) ** 2 + (slope * pe) ** 2)
            return m, m * rel
    return float("nan"), float("nan")


def cluster_exponents(results: Path, sizes: dict) -> dict:
    """Exponents that do not go through χ's fit: D from the largest rigid cluster at φ = PHI_AT_PEAK and at
    φ_c(N); τ of n_s ∝ s^(−τ) from the committed cluster sizes (clusters/<member>.csv, block jackknife) at
    PHI_AT_PEAK, for s_min = 10, 20, 50 up to N/10; χ at its grid maximum against L (γ/ν's effective value
    between neighbouring sizes)."""
    from analysis.cluster_exponents import D_PERCOLATION, TAU_PERCOLATION, fit_power_law, fit_tau
    from analysis.points import read_clusters_csv

    out = {"phi": PHI_AT_PEAK, "percolation": {"D": D_PERCOLATION, "tau": TAU_PERCOLATION}, "per_size": {}}
    L, M, E, Lc, Mc, Ec, Lx, X, XE = ([] for _ in range(9))
    for n, (pts, fit, _) in sizes.items():
        entry = {}
        r, ser = _pooled_at(pts, PHI_AT_PEAK)
        if r is not None and math.isfinite(rr.to_float(r.get("largest_cluster"))):
            m, e = rr.to_float(r["largest_cluster"]) * n, rr.to_float(r.get("largest_cluster_err")) * n
            entry.update(largest=m, largest_err=e, seeds=str(r["seed"]))
            L.append(math.sqrt(n)), M.append(m), E.append(e)
            files = [results / "clusters" / Path(q.get("series", "")).name for q in r.get("_rows", [r])
                     if q.get("series")]
            files = [f for f in files if f.exists()]
            entry["cluster_files"] = len(files)
            if files:
                blocks = [read_clusters_csv(f) for f in files]
                counts = np.concatenate([b.counts for b in blocks], axis=0)
                entry["tau"] = {}
                for s_min in (10, 20, 50):
                    if s_min < n // 10:
                        t = fit_tau(counts, s_min, n // 10)
                        entry["tau"][str(s_min)] = t._asdict()
        if fit.get("status") == "ok":
            m, e = _largest_at_phi_c(pts, fit, n)
            if math.isfinite(m):
                entry.update(largest_at_phi_c=m, largest_at_phi_c_err=e)
                Lc.append(math.sqrt(n)), Mc.append(m), Ec.append(e)
        done = [(r, s) for r, s in pts if s is not None and math.isfinite(rr.to_float(r.get("chi_err")))]
        if done:
            r = max(done, key=lambda t: rr.to_float(t[0]["chi"]))[0]
            entry.update(chi_max=rr.to_float(r["chi"]), chi_max_err=rr.to_float(r["chi_err"]), chi_max_phi=rr.to_float(r["phi"]))
            Lx.append(math.sqrt(n)), X.append(rr.to_float(r["chi"])), XE.append(rr.to_float(r["chi_err"]))
        out["per_size"][str(n)] = entry
    for name, (a, b, c) in {"D_at_phi": (L, M, E), "D_at_phi_c": (Lc, Mc, Ec), "gamma_over_nu_chi_max": (Lx, X, XE)}.items():
        ok = [i for i in range(len(a)) if b[i] > 0 and c[i] > 0 and math.isfinite(c[i])]
        if len(ok) >= 2:
            out[name] = fit_power_law([a[i] for i in ok], [b[i] for i in ok], [c[i] for i in ok])._asdict()
        else:
            out[name] = {"status": f"{len(ok)} sizes: too few"}
    return out


def cluster_table(ce: dict) -> list[str]:
    lines = ["", f"Cluster exponents and χ_max(L) (φ = {ce['phi']} is the grid point nearest every φ_c(N)):", "",
             "| N | ⟨largest⟩ at φ | at φ_c(N) | χ max (at φ) | τ (s_min = 10 / 20 / 50, s ≤ N/10) |",
             "|---|---|---|---|---|"]
    for n, e in ce["per_size"].items():
        tau = " / ".join(f"{t['tau']:.2f} ± {t['err']:.2f}" for t in e.get("tau", {}).values()) or "no cluster file"
        lines.append(f"| {n} | {e.get('largest', float('nan')):.0f} ± {e.get('largest_err', float('nan')):.0f} | "
                     f"{e.get('largest_at_phi_c', float('nan')):.0f} ± {e.get('largest_at_phi_c_err', float('nan')):.0f} | "
                     f"{e.get('chi_max', float('nan')):.0f} ± {e.get('chi_max_err', float('nan')):.0f} "
                     f"({e.get('chi_max_phi', float('nan')):.4f}) | {tau} |")
    for name, what in (("D_at_phi", "D (largest cluster at φ)"), ("D_at_phi_c", "D (largest cluster at φ_c(N))"),
                       ("gamma_over_nu_chi_max", "γ/ν (χ at its grid maximum)")):
        f = ce[name]
        if "D" not in f:
            lines.append(f"| {what} | {f['status']} | | | |")
            continue
        local = ", ".join(f"{s:.2f} ± {e:.2f}" for _, _, s, e in f["local"])
        lines.append(f"| {what} | {f['D']:.2f} ± {f['err']:.2f} | χ²/dof {f['chi2']:.1f}/{f['dof']} | "
                     f"local: {local} | |")
    lines.append(f"| 2D percolation | D = {ce['percolation']['D']:.3f} | | γ/ν = 1.792 | τ = {ce['percolation']['tau']:.3f} |")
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
    (out / "fits.json").write_text(json.dumps({"family": args.family, "sizes": sorted(sizes),
                                               "extrapolation": ext, "extrapolation_lfdem_labels": ext_lf,
                                               "collapses": col, "cluster_exponents": ce, "paper": PAPER},
                                              indent=1, default=float))
    text = write_table(out, ext, col)
    text += "\n".join(lfdem_label_table(sizes_lf, ext_lf) + cluster_table(ce)) + "\n"
    (out / "table.md").write_text(text)
    print(text)
    figures(out, sizes, ext, col, ext_lf)
    print(f"wrote {out}/fits.json, table.md and figures ({len(sizes)} sizes: {sorted(sizes)})")
    return ext, col


if __name__ == "__main__":
    main()
