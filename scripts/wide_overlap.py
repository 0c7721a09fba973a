"""Issue 28's precondition for the widest rows of Table II: the overlap rule and the step setting at a size
ratio of 10 (normal-0.48, α = 0.32: radii 0.17-1.74 in a = rms radius), with evidence.

    python scripts/wide_overlap.py run [--seeds 1,2,3] [--settings fast,fine] [--abort 2.0] [--commit]
    python scripts/wide_overlap.py report          # results/wide_overlap/table.md from the committed files
    python scripts/wide_overlap.py backfill        # the per-step peaks of runs recorded before them

The scene: N = 500, φ = 0.78, σ = 100, k_n = 2000, μ = 0.5, k_t = 0.9 k_n, the campaign's reading
(a = rms radius, host engine). ``fast`` is the campaign's step setting (disp_max 2e-3, cg_rtol 1e-4),
``fine`` halves disp_max (1e-3). ``--abort`` is ``jaxsusp.run``'s ``overlap_abort`` (overlap / smaller
radius at which a chunk is retried with half the step and, after 4 halvings, the run fails; default run
value 0.5): 2.0 lets a smoothly creeping overlap run on, so that the runs show where overlaps go. Each
finished run is recorded like a campaign point (``results/wide_overlap/points.csv``, ``series/``: f_rig, Z,
η_r with their errors, :func:`analysis.campaign_driver.record`) and its overlap profile
(``overlaps/<member>.csv``, :func:`analysis.overlaps.overlap_profile`: the largest overlap per snapshot
over the smaller radius, over the reduced radius and absolute; and ``overlaps/<member>_steps.csv``, the largest
per-step overlap / smaller radius per 0.02 strain, which is what the abort reads). A run that fails is recorded as failed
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


def step_peaks(h5, width: float = 0.02) -> list[dict]:
    """The largest per-step overlap / smaller radius (the quantity the abort reads, every step) in strain
    bins of ``width``: the snapshots alone miss the peaks between them."""
    import h5py

    with h5py.File(h5, "r") as f:
        s, ov = f["rheology/strain"][()], f["rheology/max_overlap"][()]
    k = np.floor(s / width).astype(int)
    return [dict(strain_from=float(b * width), n_steps=int(np.sum(k == b)), max_step_overlap=float(np.max(ov[k == b])))
            for b in np.unique(k)]


def write_profiles(st, name: str, h5) -> list[dict]:
    """``overlaps/<member>.csv`` (per snapshot, three normalisations) and ``overlaps/<member>_steps.csv``
    (per 0.02 strain, the largest per-step overlap / smaller radius)."""
    folder = st["results"] / "overlaps"
    folder.mkdir(parents=True, exist_ok=True)
    rows = overlap_profile(h5, 0.0)
    cd.write_csv(folder / f"{name}.csv", PROFILE_COLUMNS, rows)
    cd.write_csv(folder / f"{name}_steps.csv", ["strain_from", "n_steps", "max_step_overlap"], step_peaks(h5))
    return rows


def backfill() -> None:
    """The step peaks of runs recorded before they existed (from their run files, where kept)."""
    st = cd.settings(CFG, ROOT)
    for p in sorted((st["results"] / "overlaps").glob("*.csv")):
        if p.stem.endswith("_steps") or (p.parent / f"{p.stem}_steps.csv").exists():
            continue
        h5 = st["runs"] / f"{p.stem}.h5"
        if h5.exists():
            cd.write_csv(p.parent / f"{p.stem}_steps.csv", ["strain_from", "n_steps", "max_step_overlap"], step_peaks(h5))
            print(f"# step peaks of {p.stem}")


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
                outcome, why, jammed = res.outcome, "", res.jammed_strain
            except SimulationError as e:
                outcome, why, jammed = "failed", str(e).splitlines()[0], float("nan")
            cpu = time.process_time() - c0
            cpu_file = st["runs"] / f"{name}.cpu.json"  # the campaign's CPU book (record reads it)
            before = json.loads(cpu_file.read_text())["cpu_seconds"] if cpu_file.exists() else 0.0
            cpu_file.write_text(json.dumps({"cpu_seconds": before + cpu}))
            row = cd.record(st, sc, h5, outcome, jammed)
            rows = write_profiles(st, name, h5)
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
            "largest h / a_min, every step (steady)", "largest h / a_min, snapshots", "h / a_red", "h (a)", "p99 h / a_min", "worst pair radii", "CPU s"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in sorted(pts, key=lambda r: (float(r["disp_max"]), int(r["seed"]))):
        member = Path(r["series"]).stem if r.get("series") else ""
        path = st["results"] / "overlaps" / f"{member}.csv"
        prof, peaks = [], []
        if member and path.exists():
            with open(path, newline="") as f:
                prof = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]
        if member and path.with_name(f"{member}_steps.csv").exists():
            with open(path.with_name(f"{member}_steps.csv"), newline="") as f:
                peaks = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]
        step_peak = max((p["max_step_overlap"] for p in peaks if p["strain_from"] >= st["transient"] - 1e-9),
                        default=float("nan"))
        steady = [p for p in prof if p["strain"] >= st["transient"] and math.isfinite(p["max_rel_min"])]
        strain = max((p["strain"] for p in prof), default=float("nan"))
        w = max(steady, key=lambda p: p["max_rel_min"]) if steady else None

        def pm(k, d=3):
            v, e = float(r.get(k) or "nan"), float(r.get(k + "_err") or "nan")
            return f"{v:.{d}f} ± {e:.{d}f}" if math.isfinite(v) else "–"

        out.append(f"| {r['seed']} | {float(r['disp_max']):g} | {r['outcome']} | {strain:.2f} | {pm('eta_r', 1)} | "
                   f"{pm('z')} | {pm('f_rig')} | "
                   + f"{step_peak:.3f} | "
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
    sub.add_parser("backfill")
    a = ap.parse_args(argv)
    if a.command == "run":
        run([int(s) for s in a.seeds.split(",")], a.settings.split(","), a.abort, a.commit)
    elif a.command == "backfill":
        backfill()
    else:
        print(report())


if __name__ == "__main__":
    from jaxsusp.config import script_main

    raise SystemExit(script_main(main))
