"""φ_c's seed-bootstrap interval with censored replicates dropped against kept (docs/conventions.md,
"Censored replicates stay in φ_c's interval"): coverage of the true φ_c over synthetic seed-scattered curves
(``analysis.phi_c.seed_scattered_runs``, the generator ``tests/test_critical.py`` uses) with the peak inside the data and one or two grid steps below its end. The replicates are raw (``recenter="none"``),
as when RESULTS.md's table was measured, before the recentring (``scripts/phi_c_recenter_check.py``).

    python scripts/phi_c_censoring_check.py [--realisations 150]
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from analysis.phi_c import fit_phi_c, seed_scattered_runs  # noqa: E402
from jaxsusp.config import script_parser  # noqa: E402


def main(argv=None):
    ap = script_parser(__doc__, [])
    ap.add_argument("--realisations", type=int, default=150)
    args = ap.parse_args(argv)
    runs_of = seed_scattered_runs
    phi = 0.7925 + 0.0025 * np.arange(7)  # to 0.8075
    print("| true φ_c | window | fits | coverage, censored dropped | coverage, censored kept | open intervals | censored below / above |")
    print("|---|---|---|---|---|---|---|")
    for truth, win in ((0.8008, (phi[1], phi[-2])), (0.8060, (phi[3], phi[-1])), (0.8070, (phi[4], phi[-1]))):
        rng = np.random.default_rng(7)
        kept, dropped, cens = [], [], []
        for r in range(args.realisations):
            try:
                cp = fit_phi_c(phi, seed_samples=runs_of(rng, phi, truth), n_particles=1000, window=win,
                               resample="seeds", n_boot=300, seed=r, recenter="none")
            except ValueError:
                continue
            q = np.percentile(cp.samples, [16, 84])
            dropped.append(q[0] <= truth <= q[1])
            kept.append(cp.ci68)
            cens.append((cp.censored_below, cp.censored_above))
        kept, cens = np.array(kept), np.array(cens)
        print(f"| {truth} | {win[0]:.4f}-{win[1]:.4f} | {len(dropped)} | {np.mean(dropped):.2f} | "
              f"{np.mean((kept[:, 0] <= truth) & (truth <= kept[:, 1])):.2f} | {np.mean(~np.isfinite(kept).all(1)):.2f} | "
              f"{cens[:, 0].mean():.3f} / {cens[:, 1].mean():.3f} |")


if __name__ == "__main__":
    from jaxsusp.config import script_main

    raise SystemExit(script_main(main))
