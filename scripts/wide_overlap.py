"""Issue 28's precondition for the widest rows of Table II: the overlap rule and the step setting at a size
ratio of 10 (normal-0.48, α = 0.32: radii 0.17-1.74 in a = rms radius), with evidence.

    python scripts/wide_overlap.py run [--seeds 1,2,3] [--settings fast,fine] [--abort 2.0] [--commit]
    python scripts/wide_overlap.py report          # results/wide_overlap/table.md from the committed files

The scene: N = 500, φ = 0.78, σ = 100, k_n = 2000, μ = 0.5, k_t = 0.9 k_n, the campaign's reading
(a = rms radius, host engine). ``fast`` is the campaign's step setting (disp_max 2e-3, cg_rtol 1e-4),
``fine`` halves disp_max (1e-3). ``--abort`` is ``jaxsusp.run``'s ``overlap_abort`` (overlap / smaller
radius at which a chunk is retried with half the step and, after 4 halvings, the run fails; default run
value 0.5): 2.0 lets a smoothly creeping overlap run on, so that the runs show where overlaps go. Each
finished run is recorded like a campaign point (``results/wide_overlap/points.csv``, ``series/``: f_rig, Z,
η_r with their errors, :func:`analysis.campaign_driver.record`) and its overlap profile
(``overlaps/<member>.csv``, :func:`analysis.overlaps.overlap_profile`: the largest overlap per snapshot
over the smaller radius, over the reduced radius and absolute). A run that fails is recorded as failed
with its reason. Run files in ``~/jaxsusp-runs/wide_overlap`` (resumable).
"""

from __future__ import annotations

import csv
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import jaxsusp  # noqa: E402
from analysis import campaign_driver as cd  # noqa: E402
from analysis.overlaps import PROFILE_COLUMNS, overlap_profile  # noqa: E402
from jaxsusp import Scene  # noqa: E402
from jaxsusp.runner import SimulationError  # noqa: E402
from jaxsusp.config import script_parser  # noqa: E402

SETTINGS = {"fast": (2e-3, 1e-4), "fine": (1e-3, 1e-4)}
CFG = {"campaign": {"name": "wide_overlap", "runs": "~/jaxsusp-runs/wide_overlap", "strain": 4.0, "transient": 1.0,
                    "snapshot_interval": 0.02, "checkpoint_interval": 120, "chunk": 50}}


def scene(seed: int, setting: str) -> Scene:
    from jaxsusp.sizes import preset

    r = np.asarray(preset("normal-0.48", 500, seed=seed), float)
    d, c = SETTINGS[setting]
    return Scene(n=500, phi=0.78, sigma=100.0, kn=2000.0, mu=0.5, kt_ratio=0.9, sizes="normal-0.48",
                 radius_scale=float(1.0 / np.sqrt(np.mean(r**2))), seed=seed, disp_max=d, cg_rtol=c, engine="host",
                 solver="numba", preconditioner="clusters")


def run(seeds, settings, abort: float, commit: bool) -> None:
    st = cd.settings(CFG, ROOT)
    st["runs"].mkdir(parents=True, exist_ok=True)
    for setting in settings:
        for seed in seeds:
            sc = scene(seed, setting)
            name = cd.member_name(sc)  # one --abort per results folder: the member names do not carry it
            h5 = st["runs"] / f"{name}.h5"
            prof = st["results"] / "overlaps" / f"{name}.csv"
            if prof.exists():
                print(f"# {name}: recorded, skipped", flush=True)
                continue
            print(f"# {name}: to strain {st['strain']:g}", flush=True)
            c0, w0 = time.process_time(), time.perf_counter()
            try:
                res = jaxsusp.run(sc, st["strain"], h5, snapshot_interval=st["snapshot_interval"],
                                  checkpoint_interval=st["checkpoint_interval"], chunk=st["chunk"],
                                  transient=st["transient"], progress=False, overlap_abort=abort)
                outcome, why = res.outcome, ""
            except SimulationError as e:
                outcome, why = "failed", str(e).splitlines()[0]
            cpu = time.process_time() - c0
            cpu_file = st["runs"] / f"{name}.cpu.json"  # the campaign's CPU book (record reads it)
            before = json.loads(cpu_file.read_text())["cpu_seconds"] if cpu_file.exists() else 0.0
            cpu_file.write_text(json.dumps({"cpu_seconds": before + cpu}))
            row = cd.record(st, sc, h5, outcome, float("nan"))
            prof.parent.mkdir(parents=True, exist_ok=True)
            rows = overlap_profile(h5, 0.0)
            cd.write_csv(prof, PROFILE_COLUMNS, rows)
            peak = max((r["max_rel_min"] for r in rows if math.isfinite(r["max_rel_min"])), default=float("nan"))
            print(f"#   {outcome}{': ' + why if why else ''}; eta_r {row.get('eta_r', float('nan')):.1f}, "
                  f"f_rig {row.get('f_rig', float('nan')):.3f}, Z {row.get('z', float('nan')):.3f}; largest overlap "
                  f"{peak:.3f} of the smaller radius; {cpu:.0f} CPU s, {time.perf_counter() - w0:.0f} s wall", flush=True)
            if commit:
                cd.commit(st, f"#28: wide_overlap {name} ({outcome})")


def report() -> str:
    st = cd.settings(CFG, ROOT)
    pts = cd.read_points(st["results"] / "points.csv")
    head = ["seed", "setting (disp_max)", "outcome", "strain reached", "η_r", "Z", "f_rig",
            "largest h / a_min (steady)", "h / a_red", "h (a)", "p99 h / a_min", "worst pair radii", "CPU s"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in sorted(pts, key=lambda r: (float(r["disp_max"]), int(r["seed"]))):
        member = Path(r["series"]).stem if r.get("series") else ""
        profs = sorted((st["results"] / "overlaps").glob(f"{member}*.csv")) if member else []
        prof = []
        if profs:
            with open(profs[0], newline="") as f:
                prof = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]
        steady = [p for p in prof if p["strain"] >= st["transient"] and math.isfinite(p["max_rel_min"])]
        strain = max((p["strain"] for p in prof), default=float("nan"))
        w = max(steady, key=lambda p: p["max_rel_min"]) if steady else None

        def pm(k, d=3):
            v, e = float(r.get(k) or "nan"), float(r.get(k + "_err") or "nan")
            return f"{v:.{d}f} ± {e:.{d}f}" if math.isfinite(v) else "–"

        out.append(f"| {r['seed']} | {float(r['disp_max']):g} | {r['outcome']} | {strain:.2f} | {pm('eta_r', 1)} | "
                   f"{pm('z')} | {pm('f_rig')} | "
                   + (f"{w['max_rel_min']:.3f} | {max(p['max_rel_red'] for p in steady):.3f} | "
                      f"{max(p['max_abs'] for p in steady):.3f} | {max(p['p99_rel_min'] for p in steady):.3f} | "
                      f"{w['worst_a_min']:.2f} / {w['worst_a_max']:.2f} | " if w else "– | – | – | – | – | ")
                   + f"{float(r.get('cpu_seconds') or 'nan'):.0f} |")
    text = "\n".join(out) + "\n"
    (st["results"] / "table.md").write_text(text + "\n(end of table)\n")
    return text


def main(argv=None):
    ap = script_parser(__doc__, [])
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("run")
    p.add_argument("--seeds", default="1,2,3")
    p.add_argument("--settings", default="fast,fine")
    p.add_argument("--abort", type=float, default=2.0)
    p.add_argument("--commit", action="store_true")
    sub.add_parser("report")
    a = ap.parse_args(argv)
    if a.command == "run":
        run([int(s) for s in a.seeds.split(",")], a.settings.split(","), a.abort, a.commit)
    else:
        print(report())


if __name__ == "__main__":
    main()
