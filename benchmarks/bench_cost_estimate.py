"""How well the campaign's cost estimate predicts a point's CPU time: leave-one-out over the committed points.

``analysis.campaign_driver.estimate_cpu_hours`` is what ``rigidity_campaign.py list`` totals and what
``run --end-by`` starts a point by. Here each finished point of every ``results/*/points.csv`` is estimated
from all the others (the point itself left out) and its measured ``cpu_seconds`` divided by the estimate:
a ratio above 1 is a point that took longer than estimated. Reads committed files only (no simulation).

Run:  python benchmarks/bench_cost_estimate.py [--nearest 1 2 3 5]
Prints, per group (all points; σ = 25 / k_n = 2000 by φ band, the jamming edge's conditions) and per
``nearest`` (how many of the nearest-in-φ points the median takes; the driver uses 3): the number of
points, the median ratio, its 10 % and 90 % quantiles, and the median |ln ratio| (the typical factor off).
"""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, os.fspath(ROOT))

from analysis.campaign import to_float  # noqa: E402
from analysis.campaign_driver import estimate_cpu_hours, read_points  # noqa: E402
from jaxsusp import Scene  # noqa: E402
from jaxsusp.config import script_parser  # noqa: E402

SCENE_KEYS = ("n", "sigma", "kn", "phi", "seed", "radius_scale", "disp_max", "cg_rtol")


def finished_rows(root: Path) -> list[dict]:
    """Every committed point that ran to its strain with a measured CPU time."""
    rows = []
    for path in sorted(root.glob("results/*/points.csv")):
        rows += read_points(path)
    return [r for r in rows if (r.get("outcome") or "done") == "done" and to_float(r.get("cpu_seconds")) > 0
            and to_float(r.get("strain_to")) > 0]


def scene_of(row: dict) -> Scene | None:
    """The point's scene (the fields the estimate reads), None where the row cannot give one."""
    try:
        d = {k: to_float(row[k]) for k in SCENE_KEYS}
        d["n"], d["seed"] = int(d["n"]), int(d["seed"])
        return Scene.from_dict({"sizes": row["sizes"], **d})
    except (KeyError, ValueError, TypeError):
        return None


def leave_one_out(rows: list[dict], nearest: int) -> list[tuple[dict, float]]:
    """(row, measured / estimated CPU time) for each row that the others can estimate."""
    out = []
    for i, r in enumerate(rows):
        sc = scene_of(r)
        if sc is None:
            continue
        est, _ = estimate_cpu_hours(rows[:i] + rows[i + 1:], sc, to_float(r["strain_to"]), nearest=nearest)
        if math.isfinite(est) and est > 0:
            out.append((r, to_float(r["cpu_seconds"]) / 3600.0 / est))
    return out


def summary(ratios: list[float]) -> str:
    a = np.asarray(ratios)
    if a.size == 0:
        return "     0        -       -       -        -"
    q10, q50, q90 = np.quantile(a, [0.1, 0.5, 0.9])
    return f"{a.size:6d}   {q50:6.2f}  {q10:6.2f}  {q90:6.2f}   {np.median(np.abs(np.log(a))):6.2f}"


GROUPS = {
    "all": lambda r: True,
    "σ 25 / k_n 2000, φ < 0.80": lambda r: _cond(r, 25, 2000) and to_float(r["phi"]) < 0.7999,
    "σ 25 / k_n 2000, φ 0.80-0.805": lambda r: _cond(r, 25, 2000) and 0.7999 < to_float(r["phi"]) < 0.8051,
    "σ 25 / k_n 2000, φ ≥ 0.8075": lambda r: _cond(r, 25, 2000) and to_float(r["phi"]) > 0.8074,
}


def _cond(r: dict, sigma: float, kn: float) -> bool:
    return math.isclose(to_float(r["sigma"]), sigma) and math.isclose(to_float(r["kn"]), kn)


def main(argv=None) -> None:
    ap = script_parser(__doc__, [("--nearest", {"type": int, "nargs": "+", "default": [1, 2, 3, 5]})])
    args = ap.parse_args(argv)
    rows = finished_rows(ROOT)
    print(f"# {len(rows)} finished points with a measured CPU time; ratio = measured / estimated")
    print(f"{'group':32s} {'nearest':>7s}  {'points':>6s}   {'median':>6s}  {'q10':>6s}  {'q90':>6s}   |ln r|")
    for nearest in args.nearest:
        got = leave_one_out(rows, nearest)
        for name, keep in GROUPS.items():
            print(f"{name:32s} {nearest:7d}  {summary([x for r, x in got if keep(r)])}")


if __name__ == "__main__":
    main()
