"""The stability grid (issue 15): where the simulator works, where it needs a smaller step, where it refuses
(the command line of :mod:`analysis.stability_grid`).

    python scripts/stability_grid.py run [--tiny] [--only SUBSTR] [--budget 300] [--runs DIR] [--out DIR]
    python scripts/stability_grid.py report [--out results/stability]   # table + heat maps, no simulation
    python scripts/stability_grid.py list [--tiny]
    python scripts/stability_grid.py big [--n 8000] [--phi 0.82] [--strain 0.1]   # capacity growth at large N

Design (sparse, covers every corner; N = 200, 1 strain unit per cell, stress control):
  plane   φ ∈ {0.40, 0.60, 0.70, 0.76, 0.80, 0.82, 0.84, 0.86} × σ ∈ {1, 10, 100, 1000} at k_n = 20σ, μ = 0.5,
          bidisperse-normal-0.2, the fast setting (disp_max 2e-3, cg_rtol 1e-4), float64;
  lines   through the corners (φ ∈ {0.40, 0.86}) × (σ ∈ {1, 1000}) and the paper's point (0.80, 100):
          k_n/σ ∈ {2, 200}; μ ∈ {0, 1, 10}; sizes lognormal-0.448; the LF-DEM accuracy setting
          (1e-3, 1e-8); float32.
Radii are scaled by a = √⟨a²⟩ of the preset (the campaigns' reading). ``--tiny``: six corner cells at
N = 40 for 0.05 strain (the CI tests use the same code).

Per cell (``results/stability/cells.csv``, one row per cell, written as each cell finishes; run files
in ``--runs``, default ``~/jaxsusp-runs/stability``, resumable): outcome (done | jammed | failed |
refused | budget; a cell that Scene refuses is also run with ``allow_soft_contacts=True``, its
numbers recorded as the evidence for the rule), non-finite values in the rheology (must be 0), recoveries (retries with a smaller
step, and how many were CG non-convergence), the largest overlap / smaller radius, the smallest dt,
steps per strain, the power-balance residual of the last state (at the run's cg_rtol and at 1e-12),
steady η_r (after strain 0.5) and mean Z = 2 N_contacts / N, CPU seconds. ``budget``: the cell ran out
of ``--budget`` CPU seconds before 1 strain unit (the strain reached is recorded).

``big``: one large system (default the issue's N = 8000 at φ = 0.82, σ = 100, k_n = 2000, fast setting) for
``--strain``, started with the list sized to the pairs of the initial packing *with no headroom*, so that
the first new pair overflows it; afterwards the run file's ``capacity_growth`` log and, at the final state,
the list against a KD-tree search of every pair within the cutoff (none may be missing) →
``results/stability/big_n<N>.json``.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import jaxsusp  # noqa: E402,F401  (float64)
from analysis.stability_grid import BASE, design, make_scene, read_cells, refused_by_scene, run_cell, write_cells  # noqa: E402
from analysis.structure import kdtree_pairs  # noqa: E402
from jaxsusp import run, run_file  # noqa: E402
from jaxsusp.config import command_parser  # noqa: E402
def cmd_run(args):
    runs = Path(args.runs).expanduser()
    runs.mkdir(parents=True, exist_ok=True)
    out = Path(args.out) / ("cells_tiny.csv" if args.tiny else "cells.csv")
    for c in design(args.tiny):
        if args.only and args.only not in c["cell"]:
            continue
        done = {r["cell"]: r for r in read_cells(out)}
        if c["cell"] in done and done[c["cell"]]["outcome"] in ("done", "jammed", "failed", "refused") \
                and not args.redo and not (refused_by_scene(c) and done[c["cell"]]["outcome"] != "refused"):
            continue
        t0 = time.perf_counter()
        row = run_cell(c, runs, args.budget)
        rows = [r for r in read_cells(out) if r["cell"] != c["cell"]] + [row]
        write_cells(out, rows)
        num = {k: float(row[k]) if row.get(k, "") != "" else math.nan for k in ("strain", "max_overlap", "eta_r")}
        print(f"# {c['cell']}: {row['outcome']} strain {num['strain']:.3f} overlap {num['max_overlap']:.3g} "
              f"nonfinite {row.get('nonfinite')} recoveries {row.get('recoveries')} eta_r {num['eta_r']:.4g} "
              f"({time.perf_counter() - t0:.0f} s)", flush=True)


def cmd_list(args):
    for c in design(args.tiny):
        print(c["cell"])


def cmd_big(args):
    import h5py
    import jax.numpy as jnp

    import jaxsusp.runner as runner
    from jaxsusp import neighbours as nb

    real = nb.allocate

    def no_headroom(*a, **k):  # the list holds exactly the initial pairs: the first new pair overflows it
        spec, nl = real(*a, **k)
        spec = spec.__class__(**{**spec.__dict__, "capacity": int(nl.count)})
        return spec, nb.build(spec, nl.reference, jnp.asarray(a[1]), a[2])

    runner.nb.allocate = no_headroom
    sc = make_scene({**BASE, "phi": args.phi, "sigma": 100.0, "kn_ratio": 20.0, "n": args.n})
    runs = Path(args.runs).expanduser()
    runs.mkdir(parents=True, exist_ok=True)
    h5 = runs / f"big_n{args.n}_phi{args.phi:.2f}.h5"
    t0 = time.process_time()
    res = run(sc, args.strain, h5, chunk=50, checkpoint_interval=300.0, snapshot_interval=0.05)
    cpu = time.process_time() - t0
    with h5py.File(h5, "r") as f:
        growth = json.loads(f["checkpoint"].attrs.get("capacity_growth", "[]"))
        errors = f["rheology/errors"][()]
        strain = f["rheology/strain"][()]
        state, spec = run_file.read_state(f["checkpoint"])
    m = np.asarray(state.nlist.mask)
    have = set(zip(np.asarray(state.nlist.i)[m].tolist(), np.asarray(state.nlist.j)[m].tolist()))
    pos, rad = np.asarray(state.positions), np.asarray(state.radii)
    need = kdtree_pairs(pos, rad, state.box, spec.h_cut, 0.0)  # within the cutoff now: must all be listed
    ref = kdtree_pairs(np.asarray(state.nlist.reference), rad,
                        state.box._replace(strain=state.nlist.reference_strain), spec.h_cut, spec.skin)
    out = {
        "scene": json.loads(sc.to_json()), "strain": float(strain[-1]), "steps": int(strain.size),
        "outcome": res.outcome if hasattr(res, "outcome") else "done",
        "initial_capacity": growth[0]["capacity_from"] if growth else spec.capacity, "final_capacity": spec.capacity,
        "pairs_listed": len(have), "capacity_growth": growth,
        "overflow_steps": int(np.sum((errors & 1) != 0)),
        "pairs_within_cutoff": len(need), "missing_within_cutoff": len(need - have),
        "kdtree_at_build_not_listed": len(ref - have), "listed_not_in_kdtree_at_build": len(have - ref),
        "cpu_seconds": round(cpu, 1),
    }
    Path(args.out).mkdir(parents=True, exist_ok=True)
    dest = Path(args.out) / f"big_n{args.n}.json"
    dest.write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps({k: v for k, v in out.items() if k not in ("scene", "capacity_growth")}, indent=1))
    print(f"{len(growth)} growth events; written {dest}")
    if out["missing_within_cutoff"] or out["kdtree_at_build_not_listed"] or out["overflow_steps"]:
        raise SystemExit("pairs were dropped: see " + str(dest))


def cmd_report(args):
    from analysis.stability import write_report

    write_report(Path(args.out), ROOT / "docs")


def main(argv=None):
    ap = command_parser(__doc__, {
        "run": [("--tiny", {"action": "store_true"}), ("--only", {"default": ""}),
                ("--budget", {"type": float, "default": 300.0, "help": "CPU seconds per cell"}),
                ("--redo", {"action": "store_true"}),
                ("--runs", {"default": "~/jaxsusp-runs/stability"}),
                ("--out", {"default": str(ROOT / "results" / "stability")})],
        "report": [("--out", {"default": str(ROOT / "results" / "stability")})],
        "list": [("--tiny", {"action": "store_true"})],
        "big": [("--n", {"type": int, "default": 8000}), ("--phi", {"type": float, "default": 0.82}),
                ("--strain", {"type": float, "default": 0.1}), ("--runs", {"default": "~/jaxsusp-runs/stability"}),
                ("--out", {"default": str(ROOT / "results" / "stability")})],
    })  # fmt: skip
    args = ap.parse_args(argv)
    {"run": cmd_run, "report": cmd_report, "list": cmd_list, "big": cmd_big}[args.command](args)


if __name__ == "__main__":
    from jaxsusp.config import script_main

    raise SystemExit(script_main(main))
