"""Report of the stability grid (``scripts/stability_grid.py``): tables and heat maps from the committed CSV.

``write_report(results_dir, docs_dir)`` reads ``results_dir/cells.csv`` and writes
``results_dir/table.md`` (every cell), the heat maps ``docs_dir/figures/stability_plane.png`` (the
φ × σ plane: outcome, largest overlap, steps per strain, η_r) and ``stability_lines.png`` (the lines
through the corners), and replaces the block between ``<!-- grid-table -->`` and
``<!-- /grid-table -->`` in ``docs_dir/stability.md`` with the summary tables. Nothing is simulated.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

OUTCOMES = ["done", "jammed", "budget", "failed", "refused"]
_NUM = ["phi", "sigma", "kn", "kn_ratio", "mu", "strain", "steps", "steps_per_strain", "nonfinite", "recoveries",
        "cg_failures", "max_overlap", "overlap_p99", "dt_min", "power_residual", "power_residual_exact", "eta_r",
        "eta_r_err", "z", "cpu_seconds"]  # fmt: skip


def load_cells(path) -> list[dict]:
    """Rows of cells.csv with numbers parsed (empty -> NaN)."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        for k in _NUM:
            v = r.get(k, "")
            try:
                r[k] = float(v) if v not in ("", None) else math.nan
            except ValueError:
                r[k] = math.nan
    return rows


def _g(v, fmt="{:.3g}"):
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else fmt.format(v)


def summary(rows: list[dict]) -> dict:
    """Counts per outcome, and the totals a reader checks first (non-finite values, recoveries)."""
    out = {o: sum(r["outcome"] == o for r in rows) for o in OUTCOMES}
    accepted = [r for r in rows if r["outcome"] != "refused"]
    out["cells"] = len(rows)
    out["nonfinite_cells"] = sum((r["nonfinite"] or 0) > 0 for r in accepted)
    out["recoveries"] = int(np.nansum([r["recoveries"] for r in accepted])) if accepted else 0
    out["cpu_hours"] = float(np.nansum([r["cpu_seconds"] for r in rows])) / 3600.0
    return out


def cell_table(rows: list[dict]) -> str:
    head = ("| group | sizes | φ | σ | k_n/σ | μ | setting | prec. | outcome | strain | non-finite | recov. | "
            "max overlap | dt_min | steps/strain | power resid. (run / exact) | η_r | Z |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in rows:
        lines.append(
            f"| {r['group']} | {r['sizes']} | {r['phi']:.2f} | {r['sigma']:g} | {r['kn_ratio']:g} | {r['mu']:g} | "
            f"{r['setting']} | {r['precision'][-2:]} | {r['outcome']} | {_g(r['strain'], '{:.3f}')} | "
            f"{_g(r['nonfinite'], '{:.0f}')} | {_g(r['recoveries'], '{:.0f}')} | {_g(r['max_overlap'])} | "
            f"{_g(r['dt_min'], '{:.2g}')} | {_g(r['steps_per_strain'], '{:.3g}')} | "
            f"{_g(r['power_residual'], '{:.1e}')} / {_g(r['power_residual_exact'], '{:.1e}')} | "
            f"{_g(r['eta_r'], '{:.4g}')} | {_g(r['z'], '{:.2f}')} |")
    return "\n".join(lines) + "\n"


def _plane(rows):
    plane = [r for r in rows if r["group"] == "plane"]
    phis = sorted({r["phi"] for r in plane})
    sigmas = sorted({r["sigma"] for r in plane})
    return plane, phis, sigmas


def plane_figure(rows: list[dict], path):
    """Four heat maps over φ × σ (k_n = 20σ, μ = 0.5): outcome, largest overlap, steps per strain, η_r."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import BoundaryNorm, ListedColormap, LogNorm

    plane, phis, sigmas = _plane(rows)
    if not plane:
        return None
    grid = {k: np.full((len(sigmas), len(phis)), np.nan) for k in ("outcome", "max_overlap", "steps_per_strain",
                                                                    "eta_r")}
    for r in plane:
        i, j = sigmas.index(r["sigma"]), phis.index(r["phi"])
        grid["outcome"][i, j] = OUTCOMES.index(r["outcome"]) if r["outcome"] in OUTCOMES else np.nan
        for k in ("max_overlap", "steps_per_strain", "eta_r"):
            grid[k][i, j] = r[k]
    fig, axes = plt.subplots(1, 4, figsize=(17, 3.6), constrained_layout=True)
    colours = ListedColormap(["#4daf4a", "#377eb8", "#ff7f00", "#e41a1c", "#999999"])
    specs = [("outcome", "outcome", dict(cmap=colours, norm=BoundaryNorm(np.arange(-0.5, 5.5), 5))),
             ("max_overlap", "largest overlap / smaller radius", dict(cmap="viridis", vmin=0, vmax=0.2)),
             ("steps_per_strain", "steps per strain", dict(cmap="magma", norm=LogNorm())),
             ("eta_r", "steady η_r", dict(cmap="cividis", norm=LogNorm()))]
    for ax, (key, title, kw) in zip(axes, specs):
        data = np.ma.masked_invalid(grid[key])
        if key in ("steps_per_strain", "eta_r"):
            data = np.ma.masked_where(~(grid[key] > 0) | ~np.isfinite(grid[key]), grid[key])
        im = ax.imshow(data, origin="lower", aspect="auto", **kw)
        ax.set_xticks(range(len(phis)), [f"{p:.2f}" for p in phis], rotation=45)
        ax.set_yticks(range(len(sigmas)), [f"{s:g}" for s in sigmas])
        ax.set_xlabel("φ")
        ax.set_ylabel("σ (k_n = 20σ)")
        ax.set_title(title, fontsize=10)
        cb = fig.colorbar(im, ax=ax, shrink=0.85)
        if key == "outcome":
            cb.set_ticks(range(5), labels=OUTCOMES)
        for i in range(len(sigmas)):
            for j in range(len(phis)):
                v = grid[key][i, j]
                if key != "outcome" and np.isfinite(v):
                    ax.text(j, i, f"{v:.2g}", ha="center", va="center", fontsize=6, color="w")
    fig.suptitle("Stability grid, φ × σ plane (N = 200, bidisperse-normal-0.2, μ = 0.5, fast setting)", fontsize=11)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def lines_figure(rows: list[dict], path):
    """Largest overlap (bars) and outcome of the cells on the lines through the corners, per group."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lines = [r for r in rows if r["group"] != "plane"]
    if not lines:
        return None
    groups = sorted({r["group"] for r in lines})
    fig, axes = plt.subplots(1, len(groups), figsize=(3.2 * len(groups), 3.4), constrained_layout=True, squeeze=False)
    colour = dict(zip(OUTCOMES, ["#4daf4a", "#377eb8", "#ff7f00", "#e41a1c", "#999999"]))
    for ax, g in zip(axes[0], groups):
        rs = [r for r in lines if r["group"] == g]
        labels = [f"φ{r['phi']:.2f} σ{r['sigma']:g}\n{_line_value(r)}" for r in rs]
        ov = [r["max_overlap"] if math.isfinite(r["max_overlap"]) else 0.0 for r in rs]
        ax.bar(range(len(rs)), ov, color=[colour.get(r["outcome"], "k") for r in rs])
        ax.axhline(0.1, color="k", lw=0.6, ls="--")
        ax.set_xticks(range(len(rs)), labels, rotation=90, fontsize=6)
        ax.set_title(g, fontsize=10)
        ax.set_ylabel("largest overlap / smaller radius")
    handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in colour.values()]
    fig.legend(handles, OUTCOMES, loc="upper right", fontsize=7)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _line_value(r):
    g = r["group"]
    return {"kn": f"k_n/σ {r['kn_ratio']:g}", "mu": f"μ {r['mu']:g}", "sizes": r["sizes"][:9],
            "setting": r["setting"], "float32": "float32"}.get(g, "")


def write_report(results_dir, docs_dir) -> dict:
    results_dir, docs_dir = Path(results_dir), Path(docs_dir)
    rows = load_cells(results_dir / "cells.csv")
    s = summary(rows)
    table = cell_table(rows)
    (results_dir / "table.md").write_text(table)
    plane_figure(rows, docs_dir / "figures" / "stability_plane.png")
    lines_figure(rows, docs_dir / "figures" / "stability_lines.png")
    block = (f"{s['cells']} cells: " + ", ".join(f"{s[o]} {o}" for o in OUTCOMES) +
             f"; accepted cells with non-finite values: **{s['nonfinite_cells']}**; recoveries (retries with a "
             f"smaller step): {s['recoveries']}; {s['cpu_hours']:.2f} CPU-hours.\n\n" + table)
    page = docs_dir / "stability.md"
    if page.exists():
        text = page.read_text()
        a, b = "<!-- grid-table -->", "<!-- /grid-table -->"
        if a in text and b in text:
            text = text[: text.index(a) + len(a)] + "\n" + block + text[text.index(b):]
            page.write_text(text)
    print(block.splitlines()[0])
    return s
