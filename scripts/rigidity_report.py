"""Every table, fit and figure of a rigidity campaign from its committed files alone (no simulation).

    python scripts/rigidity_report.py [results/rigidity]

(without an argument it also rewrites RESULTS.md's marked blocks from the new table.md: ``BLOCKS``)

Reads ``points.csv`` and ``series/*.csv``; writes ``fits.json``, ``table.md`` and the figures
``f_rig.png`` (Fig. 4 style: poly and twin overlaid, LF-DEM-style labels dashed), ``chi.png`` (Fig. 5
style, fitted log-χ parabola and φ_c) and ``master.png`` (Fig. 6 style, against φ − φ_c). Per curve
(``"<sizes>|sigma=<σ>|kn=<k_n>|n=<N>"``): φ_c from the parabola in log χ around the χ maximum
(``analysis.critical.fit_phi_c`` on the points within ±0.0075 of the maximum, or ±0.0105 when the
grid there is still the coarse one; error: two-level bootstrap — the independent seeds at each φ, then
their snapshots (moving blocks) — and the fit window, ``resample="seeds"``; runs of other seeds at one φ are
pooled; where a point has one seed only its error is the snapshot level, a lower bound) with the correct labels and with LF-DEM-style labels,
and beside it the window sensitivity (``analysis.campaign.window_scan``: the vertex through the points within
±0.003, ±0.0055, ±0.0075 and ±0.0105 of the maximum; fits.json's ``window_scan``, the table its spread); β from f_rig above φ_c with
its window; and, per pair of a polydisperse curve and its bidisperse twin, Δφ_c in combined standard
errors and the point-by-point z-scores of f_rig and χ. A curve whose χ maximum is at the edge of its φ
range is reported as "peak not bracketed" (no φ_c) rather than extrapolated.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
# the method lives in analysis.campaign; this script writes its tables and figures
from analysis.campaign import (GAMMA_WINDOWS, PAPER_MP, fit_curves, format_pm, is_main_curve, label,  # noqa: E402
                               scene_of, settings_table, to_float, twin_of, update_results_md)
from analysis.phi_c import log_chi_parabola  # noqa: E402


def report(results: Path):
    curves, fits, public = fit_curves(results)
    (results / "fits.json").write_text(json.dumps(public, indent=1, default=float))
    write_table(results, curves, fits, public["transient_check"], public["replicate_check"], public["thirds_check"],
                public["long_runs"])
    figures(results, curves, fits)
    return fits


PAPER_BETA = "0.164 ± 0.025"  # pooled over all curves (Sec. IV A, Fig. 7); φ_c only in the paper's figures


def summary_table(fits) -> list[str]:
    """One row per scene at N = 1000 and the campaign's reading: poly and twin φ_c, their difference,
    β of each, φ_c with LF-DEM-style labels, next to the paper's β (issue 13's "done means" table)."""
    def pc(f):
        p = (f or {}).get("phi_c", {})
        if p.get("status") == "ok":
            return f"{p['phi_c']:.4f} ± {p['phi_c_err']:.4f}"
        if "jammed_next" in p:
            return f"not bracketed: χ largest at {p['edge_phi']:.4f}, the last flowing φ ({p['jammed_next']:.4f} jams)"
        if "edge_phi" in p:
            return f"not bracketed: χ largest at {p['edge_phi']:.4f}, an edge of the grid"
        return "not yet fitted"

    def lf(f):
        p = (f or {}).get("phi_c_lfdem_labels", {})
        return f"{p['phi_c']:.4f}" if p.get("status") == "ok" else "–"

    def bt(f):
        b = (f or {}).get("beta", {})
        return f"{b['beta']:.3f} ± {b['beta_err']:.3f}" if b.get("status") == "ok" else "–"

    out = ["| scene (N = 1000) | φ_c poly | φ_c twin | Δφ_c (poly − twin) | β poly | β twin | φ_c, LF-DEM labels "
           "(poly / twin) | paper β | CPU h |", "|---|---|---|---|---|---|---|---|---|"]
    for key, f in fits.items():
        parts = key.split("|")
        if (parts[0].startswith("bidisperse-") or "n=1000" not in parts or "rs=1.0000" in parts
                or any(q.startswith(("disp=", "cg=")) for q in parts)):
            continue
        t = fits.get(twin_of(key))
        c = f.get("poly_vs_twin", {})
        d = (f"{c['delta_phi_c']:+.4f} ({c['delta_phi_c_sigma']:+.1f} σ)" if "delta_phi_c" in c else "–")
        cpu = f["cpu_hours"] + (t["cpu_hours"] if t else 0.0)
        out.append(f"| {parts[0]}, {parts[1].replace('sigma=', 'σ = ')}, {parts[2].replace('kn=', 'k_n = ')} | {pc(f)} | "
                   f"{pc(t)} | {d} | {bt(f)} | {bt(t)} | {lf(f)} / {lf(t)} | {PAPER_BETA} | {cpu:.2f} |")
    return out


def write_table(results, curves, fits, tc=None, rc=None, th=None, lr=None):
    out = summary_table(fits) + [""] + ["| curve | φ | outcome | strain | snapshots (indep.) | f_rig | f_rig (all) | χ | χ (Eq. 13) | Z | sliding | "
           "largest cluster | η_r | f_rig, LF-DEM labels | CPU h |", "|" + "---|" * 15]
    for key, pts in curves.items():
        for r, s in pts:
            if s is None:
                out.append(f"| {key} | {to_float(r['phi']):.4f} | {r.get('outcome')} (strain {r.get('jammed_strain')}) |" + " |" * 12)
                continue
            out.append(
                f"| {key} | {to_float(r['phi']):.4f} | {r['outcome']} | {to_float(r['strain_from']):.1f}-{to_float(r['strain_to']):.1f} | "
                f"{int(to_float(r['n_snapshots']))} ({to_float(r['n_independent']):.0f}) | {format_pm(r['f_rig'], r['f_rig_err'], 4)} | "
                f"{format_pm(r['f_rig_incl'], r['f_rig_incl_err'], 4)} | {format_pm(r['chi'], r['chi_err'], 2)} | {to_float(r['chi_eq13']):.1f} | "
                f"{format_pm(r['z'], r['z_err'], 3)} | {format_pm(r['sliding_fraction'], r['sliding_fraction_err'], 3)} | "
                f"{format_pm(r['largest_cluster'], r['largest_cluster_err'], 3)} | {to_float(r['eta_r']):.0f} ± {to_float(r['eta_r_err']):.0f} | "
                f"{format_pm(r['f_rig_lfdem'], r['f_rig_lfdem_err'], 3)} | {to_float(r['cpu_seconds']) / 3600:.2f} |")
    out += ["", "| curve | φ_c | φ_c, LF-DEM-style labels | β (window in φ − φ_c) | γ far / near (window in φ_c − φ) "
            "| CPU h |", "|---|---|---|---|---|---|"]
    for key, f in fits.items():
        def show(p):
            if p.get("status") != "ok":
                return p.get("status")
            spread = p.get("window_spread")
            return (f"{p['phi_c']:.4f} ± {p['phi_c_err']:.4f} (window {p['window'][0]:.3f}-{p['window'][1]:.3f}"
                    + (f"; window sensitivity {spread:.4f}" if spread is not None else "")
                    + (f" over the windows that fit; narrowed to ±{p['half_width']:g} {p['window_narrowed']}"
                       if p.get("window_narrowed") else "")
                    + ")")
        b = f["beta"]
        bt = f"{b['beta']:.3f} ± {b['beta_err']:.3f} ({b['window'][0]:.3f}-{b['window'][1]:.3f})" if b.get("status") == "ok" else b.get("status")
        gt = " / ".join(f"{g['gamma']:.2f} ± {g['gamma_err']:.2f} ({g['window'][0]:.4f}-{g['window'][1]:.3f}, "
                        f"{g['n_points']} pts)" if g.get("status") == "ok" else g.get("status", "–")
                        for g in (f.get("gamma_below", {}).get(k, {}) for k in GAMMA_WINDOWS))
        out.append(f"| {key} | {show(f['phi_c'])} | {show(f['phi_c_lfdem_labels'])} | {bt} | {gt} | {f['cpu_hours']:.2f} |")
    comps = [(k, f["poly_vs_twin"]) for k, f in fits.items() if "poly_vs_twin" in f]
    if comps:
        out += ["", "| poly vs twin | φ | z(f_rig) | z(χ) |", "|---|---|---|---|"]
        for k, c in comps:
            for phi, z in c["z_scores"].items():
                out.append(f"| {label(k)} | {phi} | {z['f_rig']:+.2f} | {z['chi']:+.2f} |")
            for phi, which in c.get("jammed", {}).items():
                out.append(f"| {label(k)} | {phi} | jammed ({' and '.join(which)}) | |")
            if "delta_phi_c" in c:
                out.append(f"| {label(k)} | Δφ_c = {c['delta_phi_c']:+.4f} | {c['delta_phi_c_sigma']:+.2f} σ | |")
    out += ["", "| curve | Maron-Pierce φ_J (A = 1) | b | χ²/dof | points (φ range) | paper (Fig. 3) |", "|---|---|---|---|---|---|"]
    for k, f in fits.items():
        mp = f.get("maron_pierce", {})
        pap = PAPER_MP.get("|".join(k.split("|")[:2]))
        ptxt = f"{pap[0]} ± {pap[1]}, b = {pap[2]} ± {pap[3]}" if pap else ""
        if mp.get("status") == "ok":
            out.append(f"| {k} | {mp['phi_J']:.4f} ± {mp['phi_J_err']:.4f} | {mp['b']:.2f} ± {mp['b_err']:.2f} | "
                       f"{mp['chi2_red']:.1f} | {mp['n_points']} ({mp['phi_range'][0]:.3f}-{mp['phi_range'][1]:.4f}) | {ptxt} |")
        else:
            out.append(f"| {k} | {mp.get('status')} | | | | {ptxt} |")
    if tc:
        out += ["", "| transient check (first vs second half of each run's steady window) | runs | mean z | rms z | "
                "|z| > 2 | max |z| |", "|---|---|---|---|---|---|"]
        for name, t in tc.items():
            out.append(f"| {'f_rig' if name == 'f_rig' else 'Z'} | {t['n_runs']} | {t['mean_z']:+.2f} ± {t['mean_z_err']:.2f} | "
                       f"{t['rms_z']:.2f} | {100 * t['frac_abs_z_gt_2']:.0f} % | {t['max_abs_z']:.1f} |")
    if rc:
        out += ["", "| replicate check (seeds of one curve at one φ against their weighted mean) | points | dof | "
                "χ²/dof | error factor √(χ²/dof) | p (errors as quoted) |", "|---|---|---|---|---|---|"]
        names = {"f_rig": "f_rig", "chi": "χ", "z": "Z", "eta_r": "η_r"}
        for c, t in rc.items():
            out.append(f"| {names[c]} | {t['points']} | {t['dof']} | {t['chi2_per_dof']:.2f} | {t['birge_ratio']:.2f} | "
                       f"{t['p_value']:.3f} |")
    if th:
        out += ["", f"Thirds check (f_rig in the first / middle / last third of each run's steady window; p calibrated "
                f"on AR(1) series of the run's τ_int): {len(th['flagged'])} of {th['n_runs']} runs with p < "
                f"{th['p_flag']:g} (expected by chance ≈ {th['p_flag'] * th['n_runs']:.1f})", ""]
        if th["flagged"]:
            out += ["| curve | φ | seed | thirds | their errors | τ_int (snapshots) | p |", "|---|---|---|---|---|---|---|"]
            for d in th["flagged"]:
                out.append(f"| {label(d['curve'])} | {d['phi']:.4f} | {d['seed']} | "
                           f"{' / '.join(f'{v:.3f}' for v in d['thirds'])} | {' / '.join(f'{v:.3f}' for v in d['errs'])} | "
                           f"{d['tau_int']:.1f} | {d['p']:.3f} |")
    if lr:
        out += ["", f"Long runs (issue 27 item 5: strain {lr[0]['strain'][1]:.0f} where a window drifted; "
                "`analysis.correlated.extension_verdict`: thirds of the first window (to strain 4) and of the whole, "
                "the start that leaves the most independent samples, the shift before it in errors; a run rerun from its config "
                "is a new realisation from the same packing, so a transient of that state recurs in it, a fluctuation "
                "does not):", "",
                "| curve | N | φ | seed | thirds to 4 (p) | thirds of the whole (p) | start | shift (σ) | verdict | "
                "f_rig to 4 / whole / from start | χ to 4 / whole / from start |", "|" + "---|" * 11]
        for d in lr:
            w = [d[k] for k in ("first", "whole", "rest")]
            out.append(f"| {label(d['curve'])} | {d['n']} | {d['phi']:.4f} | {d['seed']} | "
                       f"{' / '.join(f'{v:.3f}' for v in d['thirds_first'])} ({d['p_first']:.3f}) | "
                       f"{' / '.join(f'{v:.3f}' for v in d['thirds_whole'])} ({d['p_whole']:.3f}) | {d['start']:.1f} | "
                       f"{d['shift_z']:+.1f} | {d['verdict']} | "
                       f"{' / '.join(format_pm(x['f_rig'], x['f_rig_err'], 3) for x in w)} | "
                       f"{' / '.join(str(round(x['chi'])) for x in w)} |")
    xs = [(k, f["xi"]) for k, f in fits.items() if f.get("xi")]
    if xs:
        out += ["", "| curve | φ | ξ, finite rigid clusters (2nd moment) | ξ, g(r) tail at g − 1 = 0.01 (± τ_int / "
                "± propagated) | tail window | decay length |", "|---|---|---|---|---|---|"]
        for k, xi in xs:
            for phi, e in sorted(xi.items()):
                xc = format_pm(e["xi_cluster"], e["xi_cluster_err"], 2) if "xi_cluster" in e else "–"
                if "xi_gr" in e:
                    xg = f"{e['xi_gr']:.2f} ± {e['xi_gr_err']:.2f} / ± {e['xi_gr_err_fit']:.2f}"
                    win, dec = f"{e['xi_gr_window'][0]:.2f}-{e['xi_gr_window'][1]:.2f}", f"{e['xi_gr_decay']:.2f}"
                else:
                    xg, win, dec = e.get("xi_gr_status", "no pairs file"), "", ""
                out.append(f"| {k} | {phi} | {xc} | {xg} | {win} | {dec} |")
    (results / "table.md").write_text("\n".join(out) + "\n")
    print("\n".join(out))


MIN_FIGURE_POINTS = 4  # curves with fewer finished points (setting checks, partial passes) stay out of figures


def figures(results, curves, fits):
    """``f_rig_chi.png`` (Figs. 4-5 style): one column per scene of the issue's curves (N = 1000, a = rms
    radius), poly and twin overlaid, f_rig above (LF-DEM-style labels dashed; inset: log-log f_rig against
    φ − φ_c above φ_c) and χ with its fitted parabola and φ_c below; ``f_rig_chi_other.png``: the same for the
    other sizes and the A5 reading; ``master.png`` (Fig. 6 style): the issue's curves against φ − φ_c."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shown = [k for k, pts in curves.items() if sum(s is not None for _, s in pts) >= MIN_FIGURE_POINTS]
    main = [k for k in shown if is_main_curve(k)]
    fig3, a3 = plt.subplots(1, 2, figsize=(11, 4.2))
    _scene_panels(results / "f_rig_chi.png", curves, fits, main, plt, master=a3)
    _scene_panels(results / "f_rig_chi_other.png", curves, fits, [k for k in shown if k not in main], plt)
    for ax, name in zip(a3, ("f_rig", "χ")):
        ax.set_xlabel("φ − φ_c"), ax.set_ylabel(name)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6)
    a3[1].set_yscale("log")
    fig3.tight_layout()
    fig3.savefig(results / "master.png", dpi=120)
    _xi_figures(results, curves, fits, plt)
    plt.close("all")


def _scene_panels(path, curves, fits, shown, plt, master=None):
    """One column per scene of the curves ``shown`` (f_rig above, χ below), written to ``path``; with
    ``master`` (two axes) each curve is also drawn against φ − φ_c there."""
    if not shown:
        if path.exists():
            path.unlink()  # nothing to show: no stale figure either
        return
    scenes = list(dict.fromkeys(scene_of(k) for k in shown))
    ncol = len(scenes)
    fig, axes = plt.subplots(2, ncol, figsize=(4.6 * ncol, 7.6), squeeze=False)
    a3 = master
    for k, key in enumerate(shown):
        ok = [(r, s) for r, s in curves[key] if s is not None]
        col = scenes.index(scene_of(key))
        a1, a2 = axes[0, col], axes[1, col]
        c = "C1" if key.startswith("bidisperse-") else "C0"
        lab = "twin (bidisperse)" if key.startswith("bidisperse-") else "polydisperse"
        phi = np.array([to_float(r["phi"]) for r, _ in ok])
        for colname, ls, suffix in (("f_rig", "-", ""), ("f_rig_lfdem", "--", ", LF-DEM-style labels")):
            f = np.array([to_float(r[colname]) for r, _ in ok])
            fe = np.array([to_float(r[colname + "_err"]) for r, _ in ok])
            a1.errorbar(phi, f, fe, fmt="o" + ls, color=c, mfc="white" if ls == "--" else c, label=lab + suffix, ms=3.5)
        chi = np.array([to_float(r["chi"]) for r, _ in ok])
        ce = np.array([to_float(r["chi_err"]) for r, _ in ok])
        a2.errorbar(phi, chi, ce, fmt="o", color=c, label=lab, ms=3.5)
        jam = sorted(to_float(r["phi"]) for r, s in curves[key] if s is None and r.get("outcome") == "jammed")
        for ax in (a1, a2):  # shear-jammed points: no steady window, marked where they are
            for j, pj in enumerate(jam):
                ax.axvline(pj, color=c, ls=":", lw=1, alpha=0.7, label=f"{lab}: shear-jammed" if j == 0 and ax is a2 else None)
        p = fits[key]["phi_c"]
        if p.get("status") == "ok":
            class _CP:  # the parabola from the stored coefficients
                coeffs, center = np.array(p["coeffs"]), p["center"]
            x = np.linspace(p["window"][0], p["window"][1], 50)
            a2.plot(x, np.exp(log_chi_parabola(_CP, x)), "-", color=c)
            a2.axvline(p["phi_c"], color=c, ls=":")
            a2.text(0.02, 0.95 - 0.07 * key.startswith("bidisperse-"), f"φ_c = {p['phi_c']:.4f} ± {p['phi_c_err']:.4f}",
                    color=c, transform=a2.transAxes, fontsize=7, va="top")
            above = phi > p["phi_c"]
            if above.sum() >= 2:
                from matplotlib.ticker import LogLocator, NullFormatter

                ins = a1.inset_axes([0.2, 0.5, 0.34, 0.34]) if not hasattr(a1, "_ins") else a1._ins
                a1._ins = ins
                f = np.array([to_float(r["f_rig"]) for r, _ in ok])
                ins.loglog(phi[above] - p["phi_c"], f[above], "o", color=c, ms=3)
                ins.set_xlabel("φ − φ_c", fontsize=6, labelpad=1), ins.set_ylabel("f_rig", fontsize=6, labelpad=1)
                for axis in (ins.xaxis, ins.yaxis):
                    axis.set_major_locator(LogLocator(base=10, numticks=3))
                    axis.set_minor_formatter(NullFormatter())
                ins.tick_params(labelsize=5)
            if a3 is not None:
                a3[0].errorbar(phi - p["phi_c"], [to_float(r["f_rig"]) for r, _ in ok], [to_float(r["f_rig_err"]) for r, _ in ok],
                               fmt="o", color=f"C{k}", label=label(key), ms=4)
                a3[1].errorbar(phi - p["phi_c"], chi, ce, fmt="o", color=f"C{k}", label=label(key), ms=4)
    for col, scene in enumerate(scenes):
        a1, a2 = axes[0, col], axes[1, col]
        a1.set_title(label(scene), fontsize=8)
        a1.set_xlabel("φ"), a1.set_ylabel("f_rig (boundary rule)"), a1.legend(fontsize=6, loc="lower right")
        a2.set_xlabel("φ"), a2.set_ylabel("χ = N Var(m)"), a2.set_yscale("log"), a2.legend(fontsize=6, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def _xi_figures(results, curves, fits, plt):
    """``xi.png``: both correlation lengths against φ per curve (Fig. 8 style); ``g_r.png``: g − 1 of rigid
    particles with the fitted exponential tails, for the curves that have pair histograms (Fig. 7 style)."""
    from analysis.structure import pair_correlation_from_histogram

    have = [(k, f["xi"]) for k, f in fits.items() if any("xi_gr" in e or "xi_cluster" in e for e in f["xi"].values())]
    if not have:
        return
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    for n, (k, xi) in enumerate(have):
        phis = sorted(xi)
        for a, col, lab in ((ax[0], "xi_cluster", "clusters, 2nd moment"), (ax[1], "xi_gr", "g(r) tail, g − 1 = 0.01")):
            sel = [p for p in phis if col in xi[p] and math.isfinite(to_float(xi[p][col]))]
            if sel:
                a.errorbar([float(p) for p in sel], [xi[p][col] for p in sel], [xi[p][col + "_err"] for p in sel],
                           fmt="o-", color=f"C{n}", ms=4, label=label(k))
            a.set_title(f"ξ ({lab})", fontsize=9)
    for a in ax:
        a.set_xlabel("φ"), a.set_ylabel("ξ (rms radii)")
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(results / "xi.png", dpi=120)
    key = next((k for k, xi in have if k.startswith("normal-0.2|") and any("_g" in e for e in xi.values())), None)
    if key is None:
        return
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    xi = fits[key]["xi"]
    for n, phi in enumerate(sorted(p for p in xi if "_g" in xi[p] and "xi_gr" in xi[p])):
        e = xi[phi]
        g = pair_correlation_from_histogram(e["_g"])
        ok = g.g > 1
        ax.semilogy(g.r[ok], g.g[ok] - 1, ".", color=f"C{n % 10}", ms=3, label=f"φ = {float(phi):.4f}")
        if "xi_gr" in e:
            fit = e["_fit"]
            x = np.linspace(fit.window[0], max(fit.window[1], fit.xi), 50)
            ax.semilogy(x, fit.A * np.exp(fit.B * x), "-", color=f"C{n % 10}", lw=1)
    ax.axhline(0.01, color="k", ls=":", lw=0.8)
    ax.set_xlabel("r (rms radii)"), ax.set_ylabel("g(r) − 1, rigid particles"), ax.set_ylim(1e-3, 1e2)
    ax.set_title(key, fontsize=7), ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(results / "g_r.png", dpi=120)


def main(argv=None):
    from jaxsusp.config import script_parser

    args = script_parser(__doc__, [("results", {"nargs": "?", "default": None,
                                                "help": "campaign folder (default: results/rigidity, which also "
                                                        "updates RESULTS.md's marked blocks)"})]).parse_args(argv)
    argv = [args.results] if args.results else []
    results = Path(argv[0]) if argv else ROOT / "results" / "rigidity"
    report(results)
    print(f"wrote {results}/fits.json, table.md, f_rig_chi.png, master.png")
    if not argv:
        names = update_results_md(ROOT / "RESULTS.md", results / "table.md")
        print(f"RESULTS.md: replaced the blocks {', '.join(names) or '(none marked)'}")
    check = results.parent / "settings_check"
    if not argv and (check / "points.csv").exists():
        print(settings_table(results, check))
        print(f"wrote {check}/table.md")


if __name__ == "__main__":
    from jaxsusp.config import script_main

    raise SystemExit(script_main(main))
