"""The paper's Fig. 10 from the committed rigidity results alone (no simulation): φ_c(α) and φ_J^μ(α) per
condition, every curve's numbers, and the verdicts on the paper's claims (a)-(e) (:mod:`analysis.fig10`).

    python scripts/fig10_report.py [results/rigidity] [--out results/fig10]

Reads ``fits.json`` and ``points.csv`` (run ``python scripts/rigidity_report.py`` first when points were
added); writes ``table.md`` (one row per curve: α, φ_c, φ_J^μ, b, φ_J^μ − φ_c, the issue's per-curve
requirements, CPU-h; then the claims), ``claims.json`` and ``fig10.png`` (two panels, one line per
condition). Without arguments it also rewrites RESULTS.md's block ``fig10-table``.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from analysis import fig10  # noqa: E402
from analysis.campaign import update_results_md  # noqa: E402


def _pm(x, e, d=4):
    return f"{x:.{d}f} ± {e:.{d}f}" if math.isfinite(x) else "–"


def _phi_c_cell(r) -> str:
    if math.isfinite(r["phi_c"]):
        notes = (["single-seed error: a lower bound"] if "lower bound" in r["phi_c_error_level"] else []) + (
            [f"parabola over ±{r['phi_c_half_width']:g} of the maximum, narrowed {r['phi_c_narrowed']}"]
            if r.get("phi_c_narrowed") else [])
        ci = r.get("phi_c_ci68")
        if ci is not None:  # a lopsided interval is shown (the claims use its half-width, phi_c_err)
            lo, hi = r["phi_c"] - ci[0], ci[1] - r["phi_c"]
            if min(lo, hi) <= 0 or max(lo, hi) > 1.5 * min(lo, hi):
                notes = [f"68 %: {ci[0]:.4f}-{ci[1]:.4f}"] + notes
        return _pm(r["phi_c"], r["phi_c_err"]) + (f" ({'; '.join(notes)})" if notes else "")
    chi = r.get("edge_chi") or []
    at = f" (χ = {', '.join(f'{c:.0f}' for c in chi)}{' by seed' if len(chi) > 1 else ''})" if chi else ""
    if r.get("jammed_next") is not None:
        return f"not bracketed: χ largest at {r['edge_phi']:.4f}{at}, the last flowing φ ({r['jammed_next']:.4f} jams)"
    if r.get("edge_phi") is not None:
        return f"not bracketed: χ largest at {r['edge_phi']:.4f}{at}, an edge of the grid"
    return r["phi_c_status"]


def table(rows, cl) -> str:
    head = ["curve (N = 1000)", "α", "σ", "k_n", "φ_c", "φ_J^μ (Maron-Pierce)", "b", "φ_J^μ − φ_c",
            "points (within ±0.01 of the χ max)", "seeds at the 3 nearest", "MP points with φ_J − φ ≥ 0.02",
            "complete", "CPU h"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        rng = r["mp_range"]
        phij = _pm(r["phi_j"], r["phi_j_err"]) + (f" (φ {rng[0]:g}-{rng[1]:g}, χ²/dof {r['mp_chi2_red']:.1f})"
                                                   if rng else "")
        out.append(f"| {r['sizes']} | {r['alpha']:.3f} | {r['sigma']:g} | {r['kn']:g} | {_phi_c_cell(r)} | {phij} | "
                   f"{_pm(r['b'], r['b_err'], 2)} | {_pm(r['gap'], r['gap_err'])} | {r['n_points']} ({r['near']}) | "
                   f"{r['seeds_near']} | {r['far_points']} | {'yes' if r['complete'] else 'no'} | "
                   f"{r['cpu_hours']:.2f} |")
    have = {(r["sigma"], r["kn"], r["sizes"]) for r in rows}
    missing = [f"{s} at σ = {sg:g}, k_n = {k:g}" for sg, k in fig10.CONDITIONS for s in
               ("normal-0.108", "normal-0.2", "normal-0.28", "normal-0.4", "normal-0.48", "lognormal-0.448")
               if (sg, k, s) not in have]
    mixed = [f"{r['sizes']} at σ = {r['sigma']:g}, k_n = {r['kn']:g}, φ = {p:.4f}: {k} of {m}"
             for r in rows for p, k, m in r.get("mixed") or []]
    out += ["", f"Not run yet ({len(missing)} of 18 curves): " + ("; ".join(missing) if missing else "none") + ".",
            "", "Points where seeds disagree (runs that jammed or failed, of the runs there; χ and the fits use the "
            "flowing seeds only): " + ("; ".join(mixed) if mixed else "none") + ".",
            ""] + edge_table(rows) + [
            "", "| claim | the paper | verdict | the numbers |", "|---|---|---|---|"]
    for name in ("a", "b", "c", "d", "e"):
        parts = cl[name] if name != "d" else {"φ_J^μ − φ_c at σ = 100": cl["d"]}
        for sub, v in parts.items():
            label = sub.replace("phi_c", "φ_c").replace("phi_j", "φ_J^μ").replace("|", ", ")
            out.append(f"| ({name}) {label} | {fig10.CLAIMS[name] if sub == next(iter(parts)) else '〃'} | "
                       f"**{v['verdict']}**{_provisional(v)}{fig10.window_mark(v)} | {v['why']} |")
    return "\n".join(out) + "\n" + window_table(rows, cl)


def window_table(rows, cl) -> str:
    """φ_J^μ per curve over the common windows of :func:`analysis.fig10.window_fits`, and the orderings of
    claims (b), (c), (e) recomputed in each: whether a verdict is the conditions' differing fit windows."""
    highs = sorted({h for r in rows for h in (r.get("mp_windows") or {})})
    if not highs:
        return ""
    rng = [f"φ {fig10.WINDOW_LOW:g}-{float(h):g}" for h in highs]
    out = ["", "Maron-Pierce over common φ windows (φ_J^μ, its error scaled by √(χ²/dof); the curve's own window "
           "in the table above): the conditions' own windows end where their runs stop flowing, σ = 25 / "
           "k_n = 2000's earliest, so the orderings are recomputed with every curve fitted over the same φ "
           "(a fit's own φ range is shown where the curve's points do not span the window).", "",
           "| curve | α | σ | k_n | " + " | ".join(rng) + " | own window |", "|" + "---|" * (5 + len(highs))]
    for r in rows:
        cells = []
        for h in highs:
            w = r["mp_windows"].get(h, {})
            rng = w.get("phi_range")  # the fit's own φ range where the curve's points do not span the window
            narrower = (f", φ {rng[0]:g}-{rng[1]:g}" if rng and (rng[0] > fig10.WINDOW_LOW + 1e-9
                                                                 or rng[1] < float(h) - 1e-9) else "")
            fit = (f" ({w['n_points']} pts{narrower}, χ²/dof {w['chi2_red']:.1f})" if "n_points" in w else "")
            cells.append(f"{w['phi_j']:.4f} ± {w['phi_j_err']:.4f}{fit}" if "phi_j" in w
                         else "– (" + w.get("status", "no fit") + ")")
        own = f"{r['phi_j']:.4f} ± {r['phi_j_err']:.4f}" if math.isfinite(r["phi_j"]) else "–"
        out.append(f"| {r['sizes']} | {r['alpha']:.3f} | {r['sigma']:g} | {r['kn']:g} | " + " | ".join(cells)
                   + f" | {own} |")
    out += ["", "| claim | window | verdict | the numbers |", "|---|---|---|---|"]
    for name in ("b", "c", "e"):
        v = cl[name]["phi_j"]
        for h, w in v.get("windows", {}).items():
            out.append(f"| ({name}) φ_J^μ | φ {fig10.WINDOW_LOW:g}-{float(h):g} | **{w['verdict']}** | {w['why']} |")
    return "\n".join(out) + "\n"


def edge_table(rows) -> list[str]:
    """Seed by seed, where the runs of a curve stop flowing (:func:`analysis.fig10.edge_rows`): the issue's
    record for a rise that shear jamming cuts, and the seeds behind a φ where they disagree."""
    body = []
    for r in rows:
        for e in fig10.edge_rows(r):
            top = f"{e['top_phi']:.4f}" if e["top_phi"] is not None else "none"
            chi = f"{e['chi']:.3g} ± {e['chi_err']:.2g}" if e["chi"] is not None else "–"
            if e["next_phi"] is None:
                nxt, how = "–", "not run above"
            else:
                at = f" at strain {e['next_strain']:.2f}" if e["next_strain"] is not None else ""
                nxt, how = f"{e['next_phi']:.4f}", f"{e['next_outcome']}{at}"
            below = ", ".join(f"{p:.4f}" for p in e["stopped_below"]) or "–"
            body.append(f"| {r['sizes']} | {r['sigma']:g} | {r['kn']:g} | {e['seed']} | {top} | {chi} | {nxt} | "
                        f"{how} | {below} |")
    if not body:
        return ["Where runs stop flowing, seed by seed: no curve has an unbracketed χ rise or seeds that disagree."]
    return ["Where runs stop flowing, seed by seed (curves whose χ rise is not bracketed or whose seeds disagree "
            "somewhere; each seed is a different packing at each φ; seeds run only on the flank are left out):", "",
            "| curve | σ | k_n | seed | highest flowing φ | χ there | next φ it ran | how that run ended | "
            "φ below where it did not flow |", "|" + "---|" * 9] + body


def _provisional(v: dict) -> str:
    """The mark of a verdict resting on curves not yet complete (their names, so a reader sees which)."""
    inc = v.get("incomplete") or []
    if not inc or v["verdict"].startswith("not testable"):
        return ""
    return f" (provisional: {len(inc)} incomplete curve{'s' if len(inc) > 1 else ''}: {', '.join(inc)})"


def figure(rows, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.6))
    for ax, q, lab in ((axes[0], "phi_c", r"$\phi_c$ (χ maximum)"), (axes[1], "phi_j", r"$\phi_J^\mu$ (Maron-Pierce)")):
        for k, (sigma, kn) in enumerate(fig10.CONDITIONS):
            pts = [r for r in rows if r["sigma"] == sigma and r["kn"] == kn and math.isfinite(r[q])]
            if pts:
                ax.errorbar([r["alpha"] for r in pts], [r[q] for r in pts], yerr=[r[q + "_err"] for r in pts],
                            marker="os^"[k], color=f"C{k}", capsize=3, label=f"σ = {sigma:g}, k_n = {kn:g}")
            if q == "phi_c":  # not bracketed: the last flowing φ as an open marker (a lower bound on nothing; shown)
                cut = [r for r in rows if r["sigma"] == sigma and r["kn"] == kn and not math.isfinite(r[q])
                       and r.get("edge_phi") is not None]
                for i, r in enumerate(cut):  # one legend entry per condition, not per curve
                    ax.plot(r["alpha"], r["edge_phi"], marker="os^"[k], mfc="none", color=f"C{k}", ls="none",
                            label=(f"σ = {sigma:g}, k_n = {kn:g}: χ largest at the top flowing φ (not bracketed)"
                                   if i == 0 else None))
                low = [r for r in cut if r.get("phi_c_low") is not None]
                for i, r in enumerate(low):  # φ_c's lower bound (analysis.fig10.completeness): φ_c lies above it
                    ax.plot(r["alpha"], r["phi_c_low"], marker=6, ms=9, color=f"C{k}", ls="none",
                            label=(f"σ = {sigma:g}, k_n = {kn:g}: φ_c's lower bound (χ 2 errors below the top)"
                                   if i == 0 else None))
        ax.set(xlabel="polydispersity index α = s.d. / ⟨a⟩", ylabel=lab, xlim=(0.03, 0.42))
        ax.margins(y=0.12)
        # below the axes, not over the points (an unbracketed marker sits at the top edge)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=1, frameon=False)
    fig.suptitle("Fig. 10 (paper Sec. IV C), N = 1000: our measurement", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv=None):
    from jaxsusp.config import script_parser

    ap = script_parser(__doc__, [])
    ap.add_argument("results", nargs="?", default=None, help="rigidity results folder (default results/rigidity)")
    ap.add_argument("--out", default=None, help="output folder (default results/fig10)")
    args = ap.parse_args(argv)
    results = Path(args.results) if args.results else ROOT / "results" / "rigidity"
    out = Path(args.out) if args.out else ROOT / "results" / "fig10"
    out.mkdir(parents=True, exist_ok=True)
    rows, cl = fig10.load(results)
    text = table(rows, cl)
    (out / "table.md").write_text(text + "\n(end of table)\n")
    (out / "claims.json").write_text(json.dumps({"curves": rows, "claims": cl}, indent=1, default=float) + "\n")
    figure(rows, out / "fig10.png")
    print(text)
    if args.results is None and args.out is None:
        names = update_results_md(ROOT / "RESULTS.md", out / "table.md", {"fig10-table": ("| curve (N = 1000) |",
                                                                                           "(end of table)")})
        print(f"RESULTS.md blocks rewritten: {names}")
    return 0


if __name__ == "__main__":
    from jaxsusp.config import script_main

    raise SystemExit(script_main(main))
