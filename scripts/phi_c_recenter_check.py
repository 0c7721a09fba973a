"""φ_c's seed-bootstrap interval with its replicates centred three ways (docs/conventions.md, "φ_c's replicates are
recentred"): raw ("none"), each φ's log χ* mean or median shifted to the data's log χ ("mean", "median", the
default). Synthetic seed-scattered curves of known φ_c (``analysis.phi_c.seed_scattered_runs``) with the campaign's
design — three seeds at the three points nearest the peak, one elsewhere — at a between-seed to within-run variance
ratio of 0.2 (the campaign's curves: 0.02-0.3) and 2, and, for contrast, with seeds on one side of the peak only.
Per case: coverage of the true φ_c by the 68 % interval (open intervals count), coverage among the finite
intervals, how often the truth lies below / above the interval, the median finite half-width over the estimates'
standard deviation, and the bias of the point and of φ_c from the runs' own χ (the same estimand at every φ).

    python scripts/phi_c_recenter_check.py [--realisations 100]
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from analysis.order import susceptibility  # noqa: E402
from analysis.phi_c import fit_phi_c, seed_bootstrap_offsets, seed_scattered_runs  # noqa: E402
from jaxsusp.config import script_parser  # noqa: E402


def main(argv=None):
    ap = script_parser(__doc__, [])
    ap.add_argument("--realisations", type=int, default=100)
    args = ap.parse_args(argv)
    phi = 0.7925 + 0.0025 * np.arange(7)  # to 0.8075
    campaign = np.array([1, 1, 3, 3, 3, 1, 1])
    # the mechanism: per φ, the mean and the median of the seed bootstrap's log χ* minus the data's log χ (before
    # the √(k/(k−1)) scaling), over 20 realisations of the campaign's design with the peak at 0.8008
    for ratio in (0.2, 2.0):
        rng = np.random.default_rng(3)
        off = np.array([[(lambda d: (d.mean(), np.median(d)))(seed_bootstrap_offsets(g, 1000, n_boot=400, seed=rng))
                         for g in seed_scattered_runs(rng, phi, 0.8008, k=campaign, ratio=ratio, background=0.02)]
                        for _ in range(20)]).mean(axis=0)
        print(f"ratio {ratio}, seeds per φ {' '.join(map(str, campaign))}: log χ* − log χ mean "
              + " ".join(f"{o:+.3f}" for o in off[:, 0]) + "; median " + " ".join(f"{o:+.3f}" for o in off[:, 1]))
    print()
    print("| between / within | true φ_c | seeds per φ | centre | fits | coverage | among finite (n) | truth below / above "
          "| half-width / sd | point − truth | runs' own χ − truth |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    cases = [(r, t, w, campaign if t < 0.803 else np.array([1, 1, 1, 1, 3, 3, 3])) for r in (0.2, 2.0)
             for t, w in ((0.8008, (phi[1], phi[-2])), (0.806, (phi[3], phi[-1])))]
    cases.append((2.0, 0.8008, (phi[1], phi[-2]), np.array([1, 1, 1, 1, 3, 3, 3])))  # seeds right of the peak only
    for ratio, truth, win, ks in cases:
        for recenter in ("none", "mean", "median"):
            rng = np.random.default_rng(11)
            est, own, ci = [], [], []
            for r in range(args.realisations):
                runs = seed_scattered_runs(rng, phi, truth, k=ks, ratio=ratio, background=0.02)
                try:
                    cp = fit_phi_c(phi, seed_samples=runs, n_particles=1000, window=win, resample="seeds", n_boot=300,
                                   seed=r, recenter=recenter)
                    own.append(fit_phi_c(phi, [np.mean([susceptibility(x, 1000) for x in g]) for g in runs],
                                         window=win, n_boot=0).phi_c)
                except ValueError:
                    continue
                est.append(cp.phi_c)
                ci.append(cp.ci68)
            est, ci = np.array(est), np.array(ci)
            fin = np.isfinite(ci).all(axis=1)
            inside = (ci[:, 0] <= truth) & (truth <= ci[:, 1])
            hw = 0.5 * (ci[fin, 1] - ci[fin, 0])
            print(f"| {ratio} | {truth} | {''.join(map(str, ks))} | {recenter} | {est.size} | {inside.mean():.2f} | "
                  f"{inside[fin].mean():.2f} ({fin.sum()}) | {np.mean(truth < ci[:, 0]):.2f} / {np.mean(truth > ci[:, 1]):.2f} | "
                  f"{np.median(hw) / est.std(ddof=1):.2f} | {est.mean() - truth:+.5f} | {np.mean(own) - truth:+.5f} |",
                  flush=True)


if __name__ == "__main__":
    from jaxsusp.config import script_main

    raise SystemExit(script_main(main))
