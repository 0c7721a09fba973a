"""Issue 28's velocity numbers from the committed files alone (no simulation): the paper's appendix C_vy(r)
(Fig. 11, poly against its bidisperse twin at φ = 0.74, 0.75) and the rigid / non-rigid speeds (Fig. 6).

    python scripts/velocity_report.py [results/velocity]

Reads ``points.csv`` and ``velocity/<member>.csv`` (``analysis.velocity``), pools the seeds of each scene,
writes ``cvy.csv`` (``sizes, phi, sigma, n, r, c_vy, c_vy_err``: seeds pooled, errors from the block scatter),
``summary.json`` (per scene: seeds, blocks, the block lag-1 correlation, the first zero crossing, the
anticorrelation minimum (flagged when it sits at the box edge) and the far-field mean, with block-bootstrap errors, the rigid / non-rigid speeds; per φ: poly against twin,
short and long range), ``table.md``, ``cvy.png`` and ``maps.png`` (Fig. 6: the rigid particles of one
snapshot per scene coloured by speed, ``velocity_maps/<member>.csv``, beside the pooled speed distributions). Without an argument it also rewrites RESULTS.md's
block ``velocity-table`` (both tables).
"""

from __future__ import annotations

import csv
import json
import sys

import numpy as np
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from analysis import velocity as vel  # noqa: E402
from analysis.campaign import update_results_md  # noqa: E402


def _fmt(x, e, d=3):
    return f"{x:.{d}f} ± {e:.{d}f}"


def _maps(folder: Path, groups: dict, plt) -> None:
    """maps.png: per φ with rigid particles, poly and twin (the lowest seed's map: its last steady snapshot),
    rigid particles coloured by |v| / γ̇a on one scale, the others grey; and the pooled speed distributions."""
    from matplotlib.collections import EllipseCollection

    maps = {}
    for p in sorted((folder / "velocity_maps").glob("*.csv")) if (folder / "velocity_maps").is_dir() else []:
        maps[p.stem] = vel.read_map_csv(p)
    phis = sorted({k[1] for k, runs in groups.items() if vel.speed_summary(runs)["rigid_fraction"] >= 0.01})
    for phi in phis:
        keys = sorted((k for k in groups if k[1] == phi), key=lambda k: k[0].startswith("bidisperse-"))
        chosen = []
        for k in keys:
            sizes, _, sigma, n = k
            cand = sorted(m for m in maps if m.startswith(f"{sizes}_sigma{sigma:g}_") and f"_n{n}_phi{phi:.4f}_" in m)
            if cand:
                chosen.append((k, cand[0], maps[cand[0]]))
        if not chosen:
            continue
        vmax = float(np.quantile(np.concatenate([np.hypot(*m.velocities[m.rigid].T) for _, _, m in chosen]), 0.99))
        fig, axes = plt.subplots(1, len(chosen) + 1, figsize=(4.6 * (len(chosen) + 1), 4.4))
        for ax, (k, member, m) in zip(axes, chosen):
            speed = np.hypot(m.velocities[:, 0], m.velocities[:, 1])
            lx, ly = m.box[0], m.box[1]
            xy = np.column_stack([np.mod(m.positions[:, 0], lx), np.mod(m.positions[:, 1], ly)])
            d = 2 * m.radii
            ax.add_collection(EllipseCollection(d[~m.rigid], d[~m.rigid], 0, units="xy", offsets=xy[~m.rigid],
                                                transOffset=ax.transData, facecolors="0.85", edgecolors="none"))
            ec = EllipseCollection(d[m.rigid], d[m.rigid], 0, units="xy", offsets=xy[m.rigid],
                                   transOffset=ax.transData, cmap="viridis", edgecolors="none")
            ec.set_array(speed[m.rigid])
            ec.set_clim(0, vmax)
            ax.add_collection(ec)
            ax.set(xlim=(0, lx), ylim=(0, ly), aspect="equal", xticks=[], yticks=[])
            lab = "twin" if k[0].startswith("bidisperse-") else f"poly ({k[0]})"
            ax.set_title(f"{lab}, φ = {phi:g}: strain {m.strain:.2f}\nrigid {m.rigid.mean():.2f} (colour |v|/γ̇a)",
                         fontsize=8)
        fig.colorbar(ec, ax=list(axes[:-1]), shrink=0.7, label="|v| / γ̇a (rigid particles)")
        ax = axes[-1]
        for j, (k, _, _) in enumerate(chosen):
            runs = groups[k]
            edges = runs[0].speed_edges
            width = np.diff(np.log(edges))
            lab = "twin" if k[0].startswith("bidisperse-") else "poly"
            for q, ls in (("speed_rigid", "-"), ("speed_nonrigid", "--")):
                h = np.concatenate([getattr(v, q) for v in runs])  # (B, S) counts
                tot = h.sum(1, keepdims=True)
                dens = h / np.maximum(tot, 1) / width  # per block: density in ln |v|
                mean = h.sum(0) / max(h.sum(), 1) / width
                err = dens.std(0, ddof=1) / np.sqrt(h.shape[0])
                c = np.sqrt(edges[1:] * edges[:-1])
                ax.errorbar(c, mean, yerr=err, ls=ls, color=f"C{j}", lw=1, capsize=1,
                            label=f"{lab}, {'rigid' if q == 'speed_rigid' else 'non-rigid'}")
        ax.set(xscale="log", xlabel="|v| / γ̇a", ylabel="density in ln |v|", xlim=(0.05, 30),
               title="pooled over seeds and steady snapshots")
        ax.legend(fontsize=7)
        fig.savefig(folder / ("maps.png" if len(phis) == 1 else f"maps_phi{phi:.4f}.png"), dpi=120,
                    bbox_inches="tight")
        plt.close(fig)


def main(argv=None):
    from jaxsusp.config import script_parser

    ap = script_parser(__doc__, [])
    ap.add_argument("folder", nargs="?", default=None, help="results folder (default results/velocity)")
    args = ap.parse_args(argv)
    folder = Path(args.folder) if args.folder else ROOT / "results" / "velocity"
    groups = vel.load_velocity_results(folder)
    if not groups:
        raise SystemExit(f"no velocity files under {folder}/velocity: run the campaign first")
    pooled, summary, rows = {}, {"scenes": {}, "poly_vs_twin": {}}, []
    for key in sorted(groups):
        sizes, phi, sigma, n = key
        runs = groups[key]
        p = vel.pool_cvy(runs)
        pooled[key] = p
        x, xe = vel.crossing(p)
        rm, rme, cm, cme = vel.minimum(p)
        r_far = min(15.0, 0.5 * float(p.r[-1]))
        pl, ple = vel.plateau(p, r_from=r_far)
        name = f"{sizes}|phi={phi:.4f}|sigma={sigma:g}|n={n}"
        summary["scenes"][name] = {"n_seeds": len(runs), "n_blocks": int(p.blocks.shape[0]),
                                   "n_snapshots": int(p.weights.sum()), "block_lag1": p.lag1,
                                   "crossing": x, "crossing_err": xe, "r_min": rm, "r_min_err": rme,
                                   "c_min": cm, "c_min_err": cme,
                                   "min_at_edge": bool(rm > 0.9 * p.r[-1]), "plateau": pl, "plateau_err": ple, "plateau_from": r_far, "c_vy_first_bin": float(p.c_vy[0]),
                                   **vel.speed_summary(runs)}
        rows += [dict(sizes=sizes, phi=phi, sigma=sigma, n=n, r=f"{r:.4g}", c_vy=f"{c:.6g}", c_vy_err=f"{e:.3g}")
                 for r, c, e in zip(p.r, p.c_vy, p.c_vy_err)]
    with open(folder / "cvy.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=vel.CVY_COLUMNS)
        w.writeheader()
        w.writerows(rows)
    for (sizes, phi, sigma, n), p in pooled.items():
        twin = ("bidisperse-" + sizes, phi, sigma, n)
        if not sizes.startswith("bidisperse-") and twin in pooled:
            summary["poly_vs_twin"][f"{sizes}|phi={phi:.4f}|sigma={sigma:g}|n={n}"] = vel.compare(p, pooled[twin])
    (folder / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")

    lines = ["| scene | seeds × blocks | block lag-1 ρ | first zero of C_vy (a) | minimum: r (a) | minimum: C_vy "
             "((γ̇a)²/a) | far field ⟨C_vy⟩, r ≥ 15 a (or half the range) | ⟨\\|v\\|⟩ rigid / non-rigid (γ̇a) | ratio | rigid fraction |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for name, s in summary["scenes"].items():
        lines.append(f"| {name.replace('|', ', ')} | {s['n_seeds']} × {s['n_blocks'] // max(s['n_seeds'], 1)} | "
                     f"{s['block_lag1']:.2f} | {_fmt(s['crossing'], s['crossing_err'], 2)} | "
                     f"{_fmt(s['r_min'], s['r_min_err'], 2)}{' (box edge)' if s['min_at_edge'] else ''} | "
                     f"{s['c_min']:.3g} ± {s['c_min_err']:.2g} | {s['plateau']:.3f} ± {s['plateau_err']:.3f} | "
                     + (f"{s['speed_rigid']:.3g} / {s['speed_nonrigid']:.3g} | "
                        f"{_fmt(s['speed_ratio'], s['speed_ratio_err'], 3)} | " if s["rigid_fraction"] >= 0.01 else
                        f"– / {s['speed_nonrigid']:.3g} | – (rigid fraction < 0.01) | ")
                     + f"{s['rigid_fraction']:.3f} |")
    lines += ["", "| poly vs twin | short range: ⟨z²⟩, frac \\|z\\| > 2 | long range: ⟨z²⟩, frac \\|z\\| > 2 |", "|---|---|---|"]
    for name, c in summary["poly_vs_twin"].items():
        sh, lo = c["short"], c["long"]
        lines.append(f"| {name.replace('|', ', ')} | {sh['mean_z2']:.2f}, {sh['frac_abs_z_gt_2']:.2f} "
                     f"(r {sh['r_range'][0]:.2f}-{sh['r_range'][1]:.2f}, {sh['n_bins']} bins) | "
                     f"{lo['mean_z2']:.2f}, {lo['frac_abs_z_gt_2']:.2f} (r {lo['r_range'][0]:.2f}-"
                     f"{lo['r_range'][1]:.2f}, {lo['n_bins']} bins) |")
    quant = [(name, sc) for name, sc in summary["scenes"].items() if sc["rigid_fraction"] >= 0.01]
    if quant:
        lines += ["", "| scene | \\|v\\| / γ̇a quantiles 10 / 50 / 90 %: rigid | non-rigid |", "|---|---|---|"]
        for name, sc in quant:
            cell = {k: " / ".join(f"{sc[f'speed_q{q}_{k}']:.2f} ± {sc[f'speed_q{q}_{k}_err']:.2f}" for q in (10, 50, 90))
                    for k in ("rigid", "nonrigid")}
            lines.append(f"| {name.replace('|', ', ')} | {cell['rigid']} | {cell['nonrigid']} |")
    table = "\n".join(lines) + "\n\n(end of table)\n"
    (folder / "table.md").write_text(table)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    phis = sorted({k[1] for k in pooled if k[1] < 0.8})
    if phis:
        fig, axes = plt.subplots(1, len(phis), figsize=(5 * len(phis), 3.8), squeeze=False)
        for ax, phi in zip(axes[0], phis):
            for key, p in pooled.items():
                if key[1] != phi:
                    continue
                lab = "twin (bidisperse)" if key[0].startswith("bidisperse-") else f"poly ({key[0]})"
                ax.plot(p.r, p.c_vy, label=f"{lab}, {len(groups[key])} seeds")
                ax.fill_between(p.r, p.c_vy - p.c_vy_err, p.c_vy + p.c_vy_err, alpha=0.3)
            ax.axhline(0, color="k", lw=0.5)
            ax.set(xlabel="r / a", ylabel="C_vy(r)  [(γ̇a)² / a]", title=f"φ = {phi:g}, σ = {key[2]:g}, N = {key[3]}")
            ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(folder / "cvy.png", dpi=120)
    _maps(folder, groups, plt)
    print(table)
    if args.folder is None:
        names = update_results_md(ROOT / "RESULTS.md", folder / "table.md",
                                  {"velocity-table": ("| scene |", "(end of table)")})
        print(f"RESULTS.md blocks rewritten: {names}")
    return 0


if __name__ == "__main__":
    from jaxsusp.config import script_main

    raise SystemExit(script_main(main))
