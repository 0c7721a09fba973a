"""Coverage of the error rules of `analysis.scaling.fit_collapse` on data of known truth.

    taskset -c 1 python scripts/calibrate_collapse.py            # the committed study
    taskset -c 1 python scripts/calibrate_collapse.py --quick    # a 2-minute smoke run

For every replica one collapse is fitted (`compare_error_rules`) and its errors are computed by every
rule ("curvature", "smin+1", "bootstrap"). The coverage of a rule's 68 % interval for a parameter is the
fraction of replicas with |estimate − truth| <= error (NaN errors count as misses); its uncertainty is
binomial, √(c(1 − c)/n). Two kinds of data:

* ``synthetic``: exactly of the scaling form y = L^(−β/ν) E((φ − φ_c) L^(1/ν)), E(x) = ½(1 + tanh x) + 0.3,
  φ_c = 0.795, ν = 4/3, β/ν = 5/48, L = 16, 32, 64, 128, 12 φ per L (x ∈ [−2, 2] jittered by ±0.15 per L),
  Gaussian noise of known σ = 1 % of y (the σ given to the fitter);
* ``percolation``: the repository's 2D site-percolation generator (largest-cluster fraction, open L × L
  lattices, L = 32, 64, 128, 12 p in [0.55, 0.635], 200 samples per point; error = std/√n). Truth: the exact
  p_c = 0.5927460, ν = 4/3 (β/ν = 5/48 is reported but carries corrections to scaling at these L).

Writes results/fss_calibration/coverage.json and table.md and prints the table.
"""

from __future__ import annotations

import json
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from analysis import scaling as fss  # noqa: E402

RULES = fss.ERROR_RULES
PARAMS = ("phi_c", "nu", "ratio")

SYN_TRUTH = {"phi_c": 0.795, "nu": 4.0 / 3.0, "ratio": 5.0 / 48.0}
SYN_SIZES = (16.0, 32.0, 64.0, 128.0)
PERC_TRUTH = {
    "phi_c": fss.PERCOLATION_2D["p_c"],
    "nu": fss.PERCOLATION_2D["nu"],
    "ratio": fss.PERCOLATION_2D["beta_over_nu"],
}
PERC_SIZES = (32, 64, 128)
PERC_P = np.linspace(0.55, 0.635, 12)
PERC_SAMPLES = 200


def synthetic_dataset(rng, *, sizes=SYN_SIZES, n=12, rel=0.01, truth=SYN_TRUTH):
    """{L: (phi, y, sigma)}: y = L^(−β/ν) E(x) + N(0, σ²), σ = rel·(noiseless y)."""
    pc, nu, bn = truth["phi_c"], truth["nu"], truth["ratio"]
    data = {}
    for L in sizes:
        x = np.linspace(-2.0, 2.0, n) + rng.uniform(-0.15, 0.15, n)
        phi = pc + x / L ** (1.0 / nu)
        y = L ** (-bn) * (0.5 * (1.0 + np.tanh(x)) + 0.3)
        sig = rel * y
        data[float(L)] = (phi, y + sig * rng.standard_normal(n), sig)
    return data


def percolation_dataset(seed):
    return fss.site_percolation_dataset(PERC_SIZES, PERC_P, PERC_SAMPLES, seed=seed)


def run_kind(kind, n_rep, n_boot, base_seed):
    truth = SYN_TRUTH if kind == "synthetic" else PERC_TRUTH
    rows = []
    t0, c0 = time.perf_counter(), time.process_time()
    for i in range(n_rep):
        seed = [base_seed, i]
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", RuntimeWarning)
            if kind == "synthetic":
                data = synthetic_dataset(np.random.default_rng(seed))
            else:
                data = percolation_dataset(np.random.default_rng(seed))
            fits = fss.compare_error_rules(data, "order", RULES, n_boot=n_boot, seed=i)
        f0 = fits[RULES[0]]
        row = {
            "replica": i,
            "est": {k: getattr(f0, k) for k in PARAMS},
            "S": f0.quality,
            "warned": any("fit_collapse" in str(w.message) for w in caught),
            "err": {r: {k: getattr(fits[r], k + "_err") for k in PARAMS} for r in RULES},
        }
        rows.append(row)
        el = time.perf_counter() - t0
        print(
            f"  {kind} {i + 1}/{n_rep}: phi_c = {f0.phi_c:.5f}, nu = {f0.nu:.3f}, S = {f0.quality:.2f}  "
            f"({el:.0f} s)",
            flush=True,
        )
    s = summarise(kind, rows, truth, n_boot, time.perf_counter() - t0)
    s["cpu_seconds"] = round(time.process_time() - c0, 1)
    return s


def summarise(kind, rows, truth, n_boot, seconds):
    n = len(rows)
    est = {k: np.array([r["est"][k] for r in rows]) for k in PARAMS}
    summary = {
        "kind": kind,
        "n_replicas": n,
        "n_boot": n_boot,
        "seconds": round(seconds, 1),
        "truth": truth,
        "n_warned": int(sum(r["warned"] for r in rows)),
        "S_median": float(np.median([r["S"] for r in rows])),
        "estimates": {
            k: {
                "mean": float(est[k].mean()),
                "bias": float(est[k].mean() - truth[k]),
                "bias_err": float(est[k].std(ddof=1) / math.sqrt(n)),
                "spread": float(est[k].std(ddof=1)),
                "rms_dev_from_truth": float(np.sqrt(np.mean((est[k] - truth[k]) ** 2))),
            }
            for k in PARAMS
        },
        "rules": {},
        "replicas": rows,
    }
    for rule in RULES:
        out = {}
        for k in PARAMS:
            e = np.array([r["err"][rule][k] for r in rows])
            dev = np.abs(est[k] - truth[k])
            ok = np.isfinite(e)
            hit = ok & (dev <= np.where(ok, e, 0.0))
            c = float(hit.mean())
            pull = dev[ok] / e[ok]
            out[k] = {
                "coverage": c,
                "coverage_err": float(math.sqrt(max(c * (1 - c), 1.0 / n) / n)),
                "n_nan": int((~ok).sum()),
                "median_err": float(np.median(e[ok])) if ok.any() else float("nan"),
                "rms_pull": float(np.sqrt(np.mean(pull**2))) if ok.any() else float("nan"),
            }
        summary["rules"][rule] = out
    return summary


def table(summaries):
    lines = [
        "| data | replicas | rule | φ_c coverage | ν coverage | ratio (β/ν) coverage | median σ(φ_c) | "
        "median σ(ν) | RMS pull φ_c | RMS pull ν |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in summaries:
        for rule in RULES:
            r = s["rules"][rule]

            def cov(k, r=r):
                return f"{100 * r[k]['coverage']:.0f} ± {100 * r[k]['coverage_err']:.0f} %"

            lines.append(
                f"| {s['kind']} | {s['n_replicas']} | {rule}"
                + (f" (n_boot = {s['n_boot']})" if rule == "bootstrap" else "")
                + f" | {cov('phi_c')} | {cov('nu')} | {cov('ratio')} | {r['phi_c']['median_err']:.2g} | "
                f"{r['nu']['median_err']:.2g} | {r['phi_c']['rms_pull']:.2f} | {r['nu']['rms_pull']:.2f} |"
            )
    lines.append("")
    lines.append(
        "| data | spread of φ_c (bias) | spread of ν (bias) | spread of β/ν (bias) | median S | "
        "fits warned | CPU s |"
    )
    lines.append("|---|---|---|---|---|---|---|")
    for s in summaries:
        e = s["estimates"]

        def sb(k, e=e):
            return f"{e[k]['spread']:.2g} ({e[k]['bias']:+.2g} ± {e[k]['bias_err']:.1g})"

        lines.append(
            f"| {s['kind']} | {sb('phi_c')} | {sb('nu')} | {sb('ratio')} | {s['S_median']:.2f} | "
            f"{s['n_warned']} | {s['cpu_seconds']:.0f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv=None):
    from jaxsusp.config import script_parser
    ap = script_parser(__doc__, [])
    ap.add_argument("--synthetic", type=int, default=120, help="replicas of synthetic data")
    ap.add_argument("--percolation", type=int, default=32, help="replicas of site-percolation data")
    ap.add_argument("--n-boot", type=int, default=40, help="bootstrap refits per fit")
    ap.add_argument("--quick", action="store_true", help="10 + 3 replicas, n_boot = 20 (smoke run)")
    ap.add_argument("--out", default=str(ROOT / "results" / "fss_calibration"))
    a = ap.parse_args(argv)
    if a.quick:
        a.synthetic, a.percolation, a.n_boot = 10, 3, 20
    t0, c0 = time.perf_counter(), time.process_time()
    summaries = []
    if a.synthetic:
        summaries.append(run_kind("synthetic", a.synthetic, a.n_boot, 1601))
    if a.percolation:
        summaries.append(run_kind("percolation", a.percolation, a.n_boot, 1602))
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    cmd = "python scripts/calibrate_collapse.py " + " ".join(sys.argv[1:] if argv is None else argv)
    meta = {
        "command": cmd.strip(),
        "seconds": round(time.perf_counter() - t0, 1),
        "cpu_seconds": round(time.process_time() - c0, 1),
        "interval": "68 %: |estimate - truth| <= error",
        "rules": list(RULES),
        "default_error_rule": fss.DEFAULT_ERROR_RULE,
        "studies": summaries,
    }
    (out / "coverage.json").write_text(json.dumps(meta, indent=1) + "\n")
    tab = table(summaries)
    head = (
        f"Coverage of the 68 % intervals of `fit_collapse` (quantity \"order\"); command: `{meta['command']}`; "
        f"{meta['cpu_seconds']:.0f} s CPU on one core ({meta['seconds']:.0f} s wall). Coverage = fraction of replicas with |estimate − truth| <= error "
        "(binomial uncertainty).\n\n"
    )
    (out / "table.md").write_text(head + tab)
    print()
    print(tab)
    print(f"wrote {out / 'coverage.json'} and {out / 'table.md'} "
          f"({meta['cpu_seconds']:.0f} s CPU, {meta['seconds']:.0f} s wall)")


if __name__ == "__main__":
    from jaxsusp.config import script_main

    raise SystemExit(script_main(main))
