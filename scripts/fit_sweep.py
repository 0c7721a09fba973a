"""Steady η_r table, Maron-Pierce fits and a figure from a ``jaxsusp sweep`` output folder.

    python scripts/fit_sweep.py OUT [--transient 1] [--by sizes] [--partial] [--fixed-b 2.0]

Reads ``OUT/index.json`` and every member's HDF5 file; η_r is recomputed from the file with
``--transient`` (default: the sweep's), so members still running can be shown with ``--partial``
(marked; never fitted). Members are grouped by the grid field ``--by``; each group with ≥ 3 finished
φ values gets a Maron-Pierce fit (``analysis.rheology.fit_maron_pierce``). For each φ that two groups
share, the difference of η_r in units of the combined error is printed. ``--fixed-b B`` adds a fit
with the exponent fixed at B and the prefactor free (η_r = A(1 − φ/φ_J)^−B, weighted least squares in
log η_r): it separates a constant factor in η_r (a unit choice) from the position of the pole. Writes ``OUT/fit.json`` and
``OUT/maron_pierce.png``.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from jaxsusp.run_file import summarise


def main():
    from jaxsusp.config import script_parser
    ap = script_parser(__doc__, [])
    ap.add_argument("out")
    ap.add_argument("--transient", type=float, default=None)
    ap.add_argument("--by", default="sizes")
    ap.add_argument("--partial", action="store_true", help="also list members that have not finished")
    ap.add_argument("--fixed-b", type=float, default=None, help="also fit A and phi_J with b fixed")
    args = ap.parse_args()
    out = Path(args.out)
    index = json.loads((out / "index.json").read_text())
    transient = index["transient"] if args.transient is None else args.transient
    groups: dict[str, list[dict]] = {}
    for m in index["members"]:
        path = out / m["file"]
        if not path.exists():
            continue
        r = summarise(path, transient, time.perf_counter())
        done = r.strain >= index["strain"]
        if not done and not args.partial:
            continue
        key = str(m["scene"].get(args.by))
        groups.setdefault(key, []).append(dict(phi=m["scene"]["phi"], eta_r=r.eta_r, eta_r_err=r.eta_r_err,
                                               strain=r.strain, steps_per_strain=r.steps_per_strain, done=done,
                                               wall=m.get("wall", float("nan"))))
    print(f"# {out}: N = {index['base'].get('n')}, transient {transient}, target strain {index['strain']}")
    print(f"{args.by:<24}{'phi':>7}{'eta_r':>10}{'err':>9}{'strain':>8}{'steps/strain':>13}{'wall s':>8}")
    for key, rows in groups.items():
        rows.sort(key=lambda r: r["phi"])
        for r in rows:
            print(f"{key:<24}{r['phi']:>7.3f}{r['eta_r']:>10.2f}{r['eta_r_err']:>9.2f}{r['strain']:>8.2f}"
                  f"{r['steps_per_strain']:>13.0f}{r['wall']:>8.0f}{'' if r['done'] else '  (running)'}")
    from analysis.rheology import fit_maron_pierce

    fits = {}
    for key, rows in groups.items():
        ok = [r for r in rows if r["done"] and np.isfinite(r["eta_r"]) and r["eta_r_err"] > 0]
        if len(ok) < 3:
            continue
        f = fit_maron_pierce(np.array([r["phi"] for r in ok]), np.array([r["eta_r"] for r in ok]),
                             np.array([r["eta_r_err"] for r in ok]))
        fits[key] = dict(phi_J=float(f.phi_J), phi_J_err=float(f.phi_J_err), b=float(f.b), b_err=float(f.b_err),
                         n_points=len(ok))
        print(f"Maron-Pierce {key} ({len(ok)} points): phi_J = {f.phi_J:.4f} ± {f.phi_J_err:.4f}, "
              f"b = {f.b:.3f} ± {f.b_err:.3f}")
        if args.fixed_b is not None:
            from scipy.optimize import curve_fit

            x = np.array([r["phi"] for r in ok])
            y = np.log([r["eta_r"] for r in ok])
            w = np.array([r["eta_r_err"] / r["eta_r"] for r in ok])
            model = lambda phi, ln_a, phi_j: ln_a - args.fixed_b * np.log(1 - phi / phi_j)  # noqa: E731
            q, cov = curve_fit(model, x, y, p0=[0.0, max(x) + 0.04], sigma=w, absolute_sigma=True,
                               bounds=([-5.0, max(x) + 1e-4], [5.0, 1.0]))
            err = np.sqrt(np.diag(cov))
            fits[key].update(fixed_b=args.fixed_b, A_fixed_b=float(np.exp(q[0])), A_fixed_b_err=float(np.exp(q[0]) * err[0]),
                             phi_J_fixed_b=float(q[1]), phi_J_fixed_b_err=float(err[1]))
            print(f"  b fixed at {args.fixed_b:g}: A = {np.exp(q[0]):.3f} ± {np.exp(q[0]) * err[0]:.3f}, "
                  f"phi_J = {q[1]:.4f} ± {err[1]:.4f}")
    keys = list(groups)
    for i, a in enumerate(keys):
        for b in keys[i + 1:]:
            pa = {r["phi"]: r for r in groups[a] if r["done"]}
            for r in (r for r in groups[b] if r["done"] and r["phi"] in pa):
                q = pa[r["phi"]]
                z = (q["eta_r"] - r["eta_r"]) / math.hypot(q["eta_r_err"], r["eta_r_err"])
                print(f"phi {r['phi']:.3f}: {a} - {b} = {q['eta_r'] - r['eta_r']:+.1f} ({z:+.2f} combined sigma)")
    if len(keys) == 2 and keys[0] in fits and keys[1] in fits:
        fa, fb = fits[keys[0]], fits[keys[1]]
        print(f"phi_J difference {fa['phi_J'] - fb['phi_J']:+.4f} "
              f"({(fa['phi_J'] - fb['phi_J']) / math.hypot(fa['phi_J_err'], fb['phi_J_err']):+.2f} sigma), "
              f"b difference {fa['b'] - fb['b']:+.3f} ({(fa['b'] - fb['b']) / math.hypot(fa['b_err'], fb['b_err']):+.2f} sigma)")
    (out / "fit.json").write_text(json.dumps(dict(transient=transient, groups=groups, fits=fits), indent=1))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 4))
    for key, rows in groups.items():
        d = [r for r in rows if r["done"]]
        if not d:
            continue
        line = ax.errorbar([r["phi"] for r in d], [r["eta_r"] for r in d], [r["eta_r_err"] for r in d], fmt="o",
                           capsize=3, label=key)
        if key in fits:
            f = fits[key]
            x = np.linspace(min(r["phi"] for r in d) - 0.01, min(f["phi_J"] - 0.005, 0.81), 100)
            ax.plot(x, (1 - x / f["phi_J"]) ** -f["b"], color=line[0].get_color(), lw=1,
                    label=f"MP φJ={f['phi_J']:.3f}, b={f['b']:.2f}")
    ax.set_yscale("log")
    ax.set_xlabel("φ")
    ax.set_ylabel("η_r")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "maron_pierce.png", dpi=120)
    print(f"wrote {out / 'fit.json'} and {out / 'maron_pierce.png'}")


if __name__ == "__main__":
    from jaxsusp.config import script_main

    raise SystemExit(script_main(main))
