"""φ_c's seed-bootstrap replicates recentred at every φ against raw (docs/conventions.md, "φ_c's replicates are
recentred"): on synthetic seed-scattered curves of known φ_c (``analysis.phi_c.seed_scattered_runs``) with a
campaign's design — three seeds at the three points nearest the peak, one elsewhere — and, for contrast, seeds on
one side of the peak only (where the pooled χ of a single-seed point misses the between-seed variance that a
multi-seed point holds, so the estimator itself is biased: neither interval can cover) — the coverage of the true
φ_c by the 68 % interval, how often the point lies outside its own interval, the mean share of replicates below
the point (0.5 for an interval centred on it) and the median half-width against the estimates' spread.

    python scripts/phi_c_recenter_check.py [--realisations 150]
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from analysis.order import susceptibility  # noqa: E402
from analysis.phi_c import _seed_level_chi, fit_phi_c, seed_scattered_runs  # noqa: E402
from jaxsusp.config import script_parser  # noqa: E402


def main(argv=None):
    ap = script_parser(__doc__, [])
    ap.add_argument("--realisations", type=int, default=150)
    args = ap.parse_args(argv)
    phi = 0.7925 + 0.0025 * np.arange(7)  # to 0.8075
    # the mechanism: per φ, the mean of the seed bootstrap's log χ* minus the data's log χ (before the √(k/(k−1))
    # scaling), over 20 realisations of the campaign's design with the peak at 0.8008
    ks = np.array([1, 1, 3, 3, 3, 1, 1])
    rng = np.random.default_rng(3)
    off = np.mean([[np.mean(np.log(_seed_level_chi(g, 1000, "auto", 400, rng)))
                    - np.log(susceptibility(np.concatenate(g), 1000)) for g in seed_scattered_runs(rng, phi, 0.8008, k=ks)]
                   for _ in range(20)], axis=0)
    print("seeds per φ " + " ".join(map(str, ks)) + "; mean log χ* − log χ: " + " ".join(f"{o:+.3f}" for o in off))
    print()
    print("| χ background / peak | true φ_c | window | seeds per φ | replicates | fits | coverage | point outside its interval | "
          "share of replicates below the point | median finite half-width / half the estimates' 16-84 spread (finite share) | mean estimate − truth |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    symmetric = [(b, t, w, None) for b in (0.2, 0.02)
                 for t, w in ((0.8008, (phi[1], phi[-2])), (0.8040, (phi[2], phi[-1])), (0.806, (phi[3], phi[-1])))]
    one_sided = [(0.02, 0.8008, (phi[1], phi[-2]), np.array([1, 1, 1, 1, 3, 3, 3]))]  # seeds right of the peak only
    for background, truth, win, ks in symmetric + one_sided:
        if ks is None:  # the campaign's design: the three points nearest the peak
            near = np.argsort(np.abs(phi - truth), kind="stable")[:3]
            ks = np.where(np.isin(np.arange(phi.size), near), 3, 1)
        for recenter in (False, True):
            rng = np.random.default_rng(11)
            est, ci, below = [], [], []
            for r in range(args.realisations):
                try:
                    cp = fit_phi_c(phi, seed_samples=seed_scattered_runs(rng, phi, truth, k=ks, background=background), n_particles=1000,
                                   window=win, resample="seeds", n_boot=300, seed=r, recenter=recenter)
                except ValueError:
                    continue
                est.append(cp.phi_c)
                ci.append(cp.ci68)
                n_all = cp.samples.size / max(1e-12, 1 - cp.censored_below - cp.censored_above)
                below.append((np.sum(cp.samples < cp.phi_c) + cp.censored_below * n_all) / n_all)
            est, ci = np.array(est), np.array(ci)
            cover = np.mean((ci[:, 0] <= truth) & (truth <= ci[:, 1]))
            outside = np.mean((est < ci[:, 0]) | (est > ci[:, 1]))
            finite = np.isfinite(ci).all(axis=1)
            hw = 0.5 * (ci[finite, 1] - ci[finite, 0])
            print(f"| {background} | {truth} | {win[0]:.4f}-{win[1]:.4f} | {''.join(map(str, ks))} | "
                  f"{'recentred' if recenter else 'raw'} | {est.size} | {cover:.2f} | {outside:.2f} | "
                  f"{np.mean(below):.2f} | {np.median(hw) / (0.5 * np.subtract(*np.percentile(est, [84, 16]))):.2f} "
                  f"({finite.mean():.2f}) | "
                  f"{est.mean() - truth:+.5f} |", flush=True)


if __name__ == "__main__":
    from jaxsusp.config import script_main

    raise SystemExit(script_main(main))
