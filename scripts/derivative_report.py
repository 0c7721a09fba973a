"""Issue 30 item 3's table and figure from the committed checks alone (no simulation).

    python scripts/derivative_report.py [results/derivatives]

Reads every ``check_*.json`` (``scripts/derivative_check.py``: the ensemble sensitivity at several window
lengths against a finite difference of long steady runs); writes ``table.md`` (one row per check and window:
the derivative over whole windows and over their last half (the late reading, where the check has it), the
finite difference, their difference in combined errors, the tangent's growth rate, the
CPU of the windows against that of the finite difference's runs) and ``bias_variance.png`` (the elasticity
d ln η_r / d ln θ against the window, the finite difference's as a band; a column per parameter, a row per
size preset, a colour per φ, seeds by marker) and the second table (the least-error estimate per check,
chosen after the fact, and the finite difference's cost at equal error) and the third (the fixed rule a user
can apply — windows of 0.32 strain read over their last half — per packing and pooled over packings, against
the finite differences, with the count within two errors). Without an argument it also
rewrites RESULTS.md's block ``derivatives-table``.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from analysis.campaign import update_results_md  # noqa: E402
from analysis.correlated import pool_runs  # noqa: E402

LABEL = {"mu": "μ", "kn": "k_n", "sigma": "σ", "F0": "F0", "tau_n": "τ_n"}


def _scene(d) -> str:
    sc = d["scene"]
    return f"{sc['sizes']}, N = {sc['n']}, φ = {sc['phi']:g}, seed {sc['seed']}"


def load(folder: Path) -> list[dict]:
    checks = []
    for p in sorted(folder.glob("check_*.json")):
        d = json.loads(p.read_text())
        if "finite_difference" in d and d.get("sensitivity"):
            d["_file"] = p.name
            checks.append(d)
    return sorted(checks, key=lambda d: (d["param"], d["scene"]["sizes"], d["scene"]["phi"], d["scene"]["seed"]))


def _z(value, err, fd) -> float:
    return (value - fd["slope"]) / math.hypot(err, fd["err"])


def table(checks) -> str:
    head = ["scene", "θ", "window (strain)", "steps", "d⟨η_r⟩/dθ (whole windows)", "z",
            "last half of the windows", "z", "finite difference", "tangent growth / strain",
            "CPU s windows / FD runs"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for d in checks:
        fd = d["finite_difference"]
        fd_cpu = sum(p.get("cpu_s", float("nan")) for p in fd.get("points", []))
        digits = 1 if abs(fd["slope"]) > 10 else 3
        for w in d["sensitivity"]:
            late = w.get("late", {}).get("0.5")
            late_s = (f"{late[0]:.{digits}f} ± {late[1]:.{digits}f} | {_z(late[0], late[1], fd):+.1f}" if late
                      else "— | —")
            cpu = f"{w['cpu_s']:.0f} / {fd_cpu:.0f}" if fd_cpu >= 10 else f"{w['cpu_s']:.0f} / (runs reused)"
            out.append(f"| {_scene(d)} | {LABEL.get(d['param'], d['param'])} | {w['window']:g} | {w['n_steps']} | "
                       f"{w['derivative']:.{digits}f} ± {w['err']:.{digits}f} | {_z(w['derivative'], w['err'], fd):+.1f} | "
                       f"{late_s} | {fd['slope']:.{digits}f} ± {fd['err']:.{digits}f} | "
                       f"{w['lyapunov']:.3g} ± {w['lyapunov_err']:.2g} | {cpu} |")
    return "\n".join(out) + "\n"


def _estimates(d):
    """(window, label, derivative, error, CPU s of the windows) of every estimate of a check: whole windows and,
    where kept, their last half."""
    for w in d["sensitivity"]:
        yield w["window"], "whole", w["derivative"], w["err"], w["cpu_s"]
        if "late" in w:
            yield w["window"], "last half", w["late"]["0.5"][0], w["late"]["0.5"][1], w["cpu_s"]


def best_table(checks) -> str:
    """Per check: the estimate of least estimated total error against the finite difference (our rule:
    rmse = √(err² + max(0, (d − FD)² − err_FD²)), the bias taken as the excess of the difference over the FD's
    error), the tangent's growth rate at the longest window (the nearest we have to the Lyapunov exponent),
    and the cost of the FD at that estimate's total error over the estimate's cost: CPU_FD · (err_FD / rmse)² /
    CPU_windows (the FD's runs on the host engine, the windows on the JAX engine: each on its fast path)."""
    head = ["scene", "θ", "finite difference", "least-error estimate (window, reading), chosen against the FD after "
            "the fact: what the best window achieves, not a rule a user can apply", "z", "est. rmse",
            "growth / strain at the longest window", "FD cost / derivative cost at equal (total) error"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for d in checks:
        fd = d["finite_difference"]
        fd_cpu = sum(p.get("cpu_s", float("nan")) for p in fd.get("points", []))
        digits = 1 if abs(fd["slope"]) > 10 else 3
        best = min(_estimates(d), key=lambda t: math.hypot(t[3], math.sqrt(max(0.0, (t[2] - fd["slope"]) ** 2
                                                                                      - fd["err"] ** 2))))
        w, lab, v, e, cpu = best
        rmse = math.hypot(e, math.sqrt(max(0.0, (v - fd["slope"]) ** 2 - fd["err"] ** 2)))
        longest = max(d["sensitivity"], key=lambda x: x["window"])
        ratio = fd_cpu * (fd["err"] / rmse) ** 2 / cpu if fd_cpu >= 10 and rmse > 0 else float("nan")
        out.append(f"| {_scene(d)} | {LABEL.get(d['param'], d['param'])} | {fd['slope']:.{digits}f} ± "
                   f"{fd['err']:.{digits}f} | {v:.{digits}f} ± {e:.{digits}f} ({w:g}, {lab}) | "
                   f"{_z(v, e, fd):+.1f} | {rmse:.{digits}f} | {longest['lyapunov']:.3g} ± {longest['lyapunov_err']:.2g} "
                   f"({longest['window']:g}) | " + (f"{ratio:.2g}" if math.isfinite(ratio) else "(runs reused)") + " |")
    return "\n".join(out) + "\n"


RULE_WINDOW = 0.32  # the README's and conventions' rule: windows of ≈ 0.3 strain, read over their last half


def _rule_estimate(d, window=RULE_WINDOW):
    """(derivative, error) of a check at the fixed rule (the window of length ``window`` read over its last
    half), or None where the check has no such reading."""
    for w in d["sensitivity"]:
        if math.isclose(w["window"], window, rel_tol=1e-9) and "late" in w:
            return tuple(w["late"]["0.5"])
    return None


def rule_table(checks, window=RULE_WINDOW) -> str:
    """The rule a user can apply, fixed before looking (windows of ``window`` strain read over their last
    half), against the finite difference: one row per scene, parameter and φ, the packings' values side by
    side and, with several packings, both pooled (``analysis.correlated.pool_runs``: the mean, its error the
    larger of the propagated one and the scatter between packings); then the count within two errors."""
    head = ["scene", "θ", "packings", f"rule ({window:g} strain, last half), per packing", "finite difference, per "
            "packing", "z per packing", "pooled rule", "pooled FD", "z pooled"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    groups: dict = {}
    for d in checks:
        sc = d["scene"]
        groups.setdefault((d["param"], str(sc["sizes"]), sc["phi"], sc["n"]), []).append(d)
    within = total = 0
    missing = []
    for (prm, sizes, phi, n), ds in groups.items():
        have = [(d, _rule_estimate(d, window)) for d in ds]
        missing += [f"{LABEL.get(prm, prm)} {sizes} φ = {phi:g} seed {d['scene']['seed']}" for d, r in have
                    if r is None]
        have = [(d, r) for d, r in have if r is not None]
        if not have:
            continue
        digits = 1 if abs(have[0][0]["finite_difference"]["slope"]) > 10 else 3
        f = f".{digits}f"
        rs = [r for _, r in have]
        fds = [(d["finite_difference"]["slope"], d["finite_difference"]["err"]) for d, _ in have]
        zs = [_z(r[0], r[1], d["finite_difference"]) for (d, _), r in zip(have, rs)]
        total += len(zs)
        within += sum(abs(z) <= 2 for z in zs)
        pooled = ["—", "—", "—"]
        if len(have) > 1:
            pr, pf = (tuple(float(x) for x in pool_runs(*zip(*pairs))) for pairs in (rs, fds))
            pooled = [f"{pr[0]:{f}} ± {pr[1]:{f}}", f"{pf[0]:{f}} ± {pf[1]:{f}}",
                      f"{(pr[0] - pf[0]) / math.hypot(pr[1], pf[1]):+.1f}"]
        seeds = ", ".join(str(d["scene"]["seed"]) for d, _ in have)
        out.append(f"| {sizes}, N = {n}, φ = {phi:g} | {LABEL.get(prm, prm)} | {seeds} | "
                   + "; ".join(f"{v:{f}} ± {e:{f}}" for v, e in rs) + " | "
                   + "; ".join(f"{v:{f}} ± {e:{f}}" for v, e in fds) + " | "
                   + ", ".join(f"{z:+.1f}" for z in zs) + " | " + " | ".join(pooled) + " |")
    out.append("")
    out.append(f"(the rule within two combined errors of the finite difference in {within} of {total} packings"
               + (f"; not read at {window:g} strain yet: {'; '.join(missing)}" if missing else "") + ")")
    return "\n".join(out) + "\n"


def _centre_eta(d) -> float:
    pts = d["finite_difference"].get("points", [])
    centre = [p["eta_r"] for p in pts if math.isclose(p["theta"], d["theta"], rel_tol=1e-9)]
    return centre[0] if centre else d["sensitivity"][0]["value"]


def figure(checks, path: Path) -> None:
    """Elasticities d ln η_r / d ln θ against the window: one column per parameter, one row per size preset
    (the bidisperse twin, the polydisperse), one colour per φ (the same in every panel), seeds by marker; the
    finite difference of each check as a band of its colour."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    params = sorted({d["param"] for d in checks})
    presets = sorted({str(d["scene"]["sizes"]) for d in checks})
    phis = sorted({d["scene"]["phi"] for d in checks})
    markers = "osD^v"
    fig, axes = plt.subplots(len(presets), len(params), figsize=(4.2 * len(params), 3.2 * len(presets)),
                             squeeze=False, sharex="col")
    for row, preset in zip(axes, presets):
        for ax, prm in zip(row, params):
            mine = [c for c in checks if c["param"] == prm and str(c["scene"]["sizes"]) == preset]
            for d in mine:
                fd = d["finite_difference"]
                col = f"C{phis.index(d['scene']['phi'])}"
                mk = markers[d["scene"]["seed"] % len(markers)]
                scale = d["theta"] / _centre_eta(d)  # d ln η_r / d ln θ: comparable across φ and parameters
                w = [x["window"] for x in d["sensitivity"]]
                ax.errorbar(w, [x["derivative"] * scale for x in d["sensitivity"]],
                            yerr=[x["err"] * scale for x in d["sensitivity"]], marker=mk, ms=3, capsize=2,
                            color=col, label=f"φ = {d['scene']['phi']:g}, seed {d['scene']['seed']}")
                late = [(x["window"], x["late"]["0.5"]) for x in d["sensitivity"] if "late" in x]
                if late:
                    ax.errorbar([v[0] * 1.06 for v in late], [v[1][0] * scale for v in late],
                                yerr=[v[1][1] * scale for v in late], marker=mk, ms=3, mfc="none", ls="--",
                                lw=0.8, capsize=2, color=col)
                ax.axhspan((fd["slope"] - fd["err"]) * scale, (fd["slope"] + fd["err"]) * scale, color=col,
                           alpha=0.12)
            ax.axhline(0.0, color="k", lw=0.6)
            ax.set_xscale("log")
            ax.set_xlabel("window (strain)")
            ax.set_ylabel(f"d ln⟨η_r⟩ / d ln {LABEL.get(prm, prm)}")
            ax.set_title(f"{LABEL.get(prm, prm)}, {preset} (N = {mine[0]['scene']['n']})" if mine
                         else f"{LABEL.get(prm, prm)}, {preset}: no check", fontsize=9)
            if mine:
                ax.legend(fontsize=6, loc="best")
    fig.text(0.5, 0.005, "filled: whole windows; open, dashed: their last half; bands: the finite differences",
             ha="center", fontsize=7)
    fig.tight_layout(rect=(0, 0.02, 1, 1))
    fig.savefig(path, dpi=130)
    plt.close(fig)


BLOCKS = {"derivatives-table": ("| scene | θ |", "(end of table)")}


def main(argv=None):
    from jaxsusp.config import script_parser

    args = script_parser(__doc__, [("folder", {"nargs": "?", "default": None,
                                               "help": "folder of the checks (default: results/derivatives, which "
                                                       "also updates RESULTS.md's marked block)"})]).parse_args(argv)
    folder = Path(args.folder) if args.folder else ROOT / "results" / "derivatives"
    checks = load(folder)
    text = table(checks) + "\n" + best_table(checks) + "\n" + rule_table(checks)
    (folder / "table.md").write_text(text + "\n(end of table)\n")
    figure(checks, folder / "bias_variance.png")
    print(text)
    print(f"wrote {folder}/table.md and bias_variance.png ({len(checks)} checks)")
    if args.folder is None:
        names = update_results_md(ROOT / "RESULTS.md", folder / "table.md", BLOCKS)
        print(f"RESULTS.md: replaced the blocks {', '.join(names) or '(none marked)'}")


if __name__ == "__main__":
    from jaxsusp.config import script_main

    raise SystemExit(script_main(main))
