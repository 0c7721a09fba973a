"""How φ_c's errors and the Fig. 10 claims that rest on them depend on the seed bootstrap's centring
(docs/conventions.md, "φ_c's replicates are recentred"): the committed campaign curves at N = 1000 refitted with
the replicates raw ("none"), mean- and median-recentred (the default), and per curve the largest offset of a φ's
log χ* replicates from the data's log χ (mean and median; the runs whose χ rests on a few excursions). Prints the
φ_c errors, claims (a) and (c) for φ_c under each centring (analysis.fig10.claims), and — for comparison, not used
by the claims — (c)'s differences and (a)'s end-to-minimum distances with the interval sides that face each other.

    python scripts/phi_c_convention_check.py [RESULTS]   (default results/rigidity; reads only the committed files)
"""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from analysis import campaign, fig10  # noqa: E402
from analysis.phi_c import seed_bootstrap_offsets  # noqa: E402
from jaxsusp.config import script_parser  # noqa: E402

CENTRES = ("none", "mean", "median")


def _offsets(pts, n):
    """Per flowing φ: (φ, seeds, mean and median of log χ* − log χ) of the two-level bootstrap, before scaling."""
    rng = np.random.default_rng(0)
    out = []
    for r, s in pts:
        if s is None:
            continue
        runs = [q["f_rig"] for q in r["_series_list"]] if "_series_list" in r else [s["f_rig"]]
        d = seed_bootstrap_offsets(runs, n, n_boot=1000, seed=rng)
        out.append((campaign.to_float(r["phi"]), len(runs), float(d.mean()), float(np.median(d))))
    return out


def _facing(rows_by_alpha_a, rows_by_alpha_b):
    """(α, a − b, the facing sides' combined error: a's lower side and b's upper side)."""
    out = []
    for sz in sorted(set(rows_by_alpha_a) & set(rows_by_alpha_b)):
        a, b = rows_by_alpha_a[sz], rows_by_alpha_b[sz]
        if math.isfinite(a["phi_c"]) and math.isfinite(b["phi_c"]) and a["phi_c_ci68"] and b["phi_c_ci68"]:
            e = math.hypot(a["phi_c"] - a["phi_c_ci68"][0], b["phi_c_ci68"][1] - b["phi_c"])
            out.append((a["alpha"], a["phi_c"] - b["phi_c"], e))
    return out


def main(argv=None):
    ap = script_parser(__doc__, [])
    ap.add_argument("results", nargs="?", default=str(ROOT / "results" / "rigidity"))
    args = ap.parse_args(argv)
    res = Path(args.results)
    committed = json.loads((res / "fits.json").read_text())
    curves = campaign.load(res)
    keys = [r["key"] for r in fig10.curve_rows(committed)]
    fits = {c: {} for c in CENTRES}
    print("| curve | φ_c | error: none / mean / median | largest |mean offset| (φ, seeds) | largest |median offset| (φ, seeds) |")
    print("|---|---|---|---|---|")
    for key in keys:
        pts = curves[key]
        n = int(pts[0][0]["n"])
        for c in CENTRES:
            fits[c][key] = dict(committed[key], phi_c=campaign.fit_curve_phi_c(pts, "f_rig", n, recenter=c))
        f = {c: fits[c][key]["phi_c"] for c in CENTRES}
        if f["median"].get("status") != "ok":
            continue
        off = _offsets(pts, n)
        m = max(off, key=lambda t: abs(t[2]))
        md = max(off, key=lambda t: abs(t[3]))
        errs = " / ".join(f"{f[c]['phi_c_err']:.4f}" if f[c].get("status") == "ok" else "open" for c in CENTRES)
        print(f"| {key.split('|rs=')[0]} | {f['median']['phi_c']:.4f} | {errs} | {m[2]:+.2f} ({m[0]:.4f}, {m[1]}) | "
              f"{md[3]:+.2f} ({md[0]:.4f}, {md[1]}) |", flush=True)
    print()
    print("| centring | (a) φ_c, σ = 100 | (a) φ_c, σ = 25 / k_n = 500 | (c) φ_c |")
    print("|---|---|---|---|")
    for c in CENTRES:
        rows = fig10.curve_rows(fits[c])
        cl = fig10.claims(rows)
        a100, a500 = cl["a"]["phi_c|sigma=100|kn=2000"], cl["a"]["phi_c|sigma=25|kn=500"]
        cc = cl["c"]["phi_c"]
        zc = ", ".join(f"{d['z']:+.2f}" for d in cc["differences"])
        at = ", ".join(f"{d['alpha']:.3f}" for d in cc["differences"])
        print(f"| {c} | {a100['verdict']} ({a100.get('z_left', math.nan):.2f} / {a100.get('z_right', math.nan):.2f} σ) | "
              f"{a500['verdict']} ({a500.get('z_left', math.nan):.2f} / {a500.get('z_right', math.nan):.2f} σ) | "
              f"{cc['verdict']} ({zc} σ at α = {at}) |")
        if c == "median":
            c100, c500 = ({r["sizes"]: r for r in rows if (r["sigma"], r["kn"]) == cond} for cond in fig10.CONDITIONS[1:])
            face = [(a, d / e) for a, d, e in _facing(c500, c100) if a >= fig10.SMALL_ALPHA]
            pts = sorted((r for r in c100.values() if math.isfinite(r["phi_c"])), key=lambda r: r["alpha"])
            k = int(np.argmin([r["phi_c"] for r in pts]))
            ends = [(pts[i]["phi_c"] - pts[k]["phi_c"]) / math.hypot(pts[i]["phi_c"] - pts[i]["phi_c_ci68"][0],
                                                                      pts[k]["phi_c_ci68"][1] - pts[k]["phi_c"])
                    for i in (0, -1)]
            print(f"| median, facing sides (for comparison) | {ends[0]:.2f} / {ends[1]:.2f} σ | | "
                  + ", ".join(f"{z:+.2f}" for _, z in face) + " σ |")


if __name__ == "__main__":
    from jaxsusp.config import script_main

    raise SystemExit(script_main(main))
