"""Steady relative viscosity vs φ for a Table II preset and its bidisperse twin, with a Maron-Pierce fit.

    python scripts/rheology_sweep.py --n 200 --sigma 25 --kn 2000 --strain 3 --transient 1 \
        --phi 0.70 0.73 0.75 0.77 0.78 --sizes normal-0.2 bidisperse-normal-0.2 --out out/sweep

Each (preset, φ) is one ``jaxsusp.run`` (resumable: rerun the command to continue or extend).
Prints a table and writes ``<out>/summary.json``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

import jaxsusp
from jaxsusp import Scene


def main():
    from jaxsusp.config import scene_flags, script_parser
    ap = script_parser(__doc__, scene_flags(n=200, sigma=25.0, kn=2000.0, mu=0.5, phi=[0.7, 0.73, 0.75, 0.77, 0.78], sizes=['normal-0.2', 'bidisperse-normal-0.2'], seed=0, many=('phi', 'sizes')))
    ap.add_argument("--strain", type=float, default=3.0)
    ap.add_argument("--transient", type=float, default=1.0)
    ap.add_argument("--out", default="out/sweep")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    table = {}
    print(f"{'sizes':<24}{'phi':>6}{'eta_r':>10}{'err':>8}{'strain':>8}{'steps/strain':>13}{'s':>8}", flush=True)
    for preset in args.sizes:
        rows = []
        for phi in args.phi:
            sc = Scene(n=args.n, phi=phi, sizes=preset, sigma=args.sigma, kn=args.kn, mu=args.mu, seed=args.seed)
            t = time.perf_counter()
            r = jaxsusp.run(sc, args.strain, out / f"{preset}_phi{phi:.3f}.h5", transient=args.transient, progress=False)
            rows.append(dict(phi=phi, eta_r=r.eta_r, eta_r_err=r.eta_r_err, strain=r.strain, steps_per_strain=r.steps_per_strain))
            print(f"{preset:<24}{phi:>6.3f}{r.eta_r:>10.2f}{r.eta_r_err:>8.2f}{r.strain:>8.2f}{r.steps_per_strain:>13.0f}"
                  f"{time.perf_counter() - t:>8.0f}", flush=True)
        table[preset] = rows
    from analysis.rheology import fit_maron_pierce

    fits = {}
    for preset, rows in table.items():
        phi = np.array([r["phi"] for r in rows])
        eta = np.array([r["eta_r"] for r in rows])
        err = np.array([r["eta_r_err"] for r in rows])
        ok = np.isfinite(eta) & np.isfinite(err) & (err > 0)
        if ok.sum() >= 3:
            fit = fit_maron_pierce(phi[ok], eta[ok], err[ok])
            fits[preset] = dict(phi_J=float(fit.phi_J), phi_J_err=float(fit.phi_J_err), b=float(fit.b), b_err=float(fit.b_err))
            print(f"Maron-Pierce {preset}: phi_J = {fit.phi_J:.4f} ± {fit.phi_J_err:.4f}, b = {fit.b:.3f} ± {fit.b_err:.3f}")
    (out / "summary.json").write_text(json.dumps(dict(args=vars(args), table=table, fits=fits), indent=2))


if __name__ == "__main__":
    from jaxsusp.config import script_main

    raise SystemExit(script_main(main))
