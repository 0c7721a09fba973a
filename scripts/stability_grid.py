"""The stability grid (issue 15): where the simulator works, where it needs a smaller step, where it refuses.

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

import csv
import json
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np

import jaxsusp  # noqa: F401  (float64)
from jaxsusp import Scene, run, run_file
from jaxsusp import sizes as jsizes
from jaxsusp.config import command_parser

from analysis.structure import kdtree_pairs

ROOT = Path(__file__).resolve().parents[1]
PHIS = [0.40, 0.60, 0.70, 0.76, 0.80, 0.82, 0.84, 0.86]
SIGMAS = [1.0, 10.0, 100.0, 1000.0]
SETTINGS = {"fast": (2e-3, 1e-4), "lfdem": (1e-3, 1e-8)}
BASE = {"sizes": "bidisperse-normal-0.2", "kn_ratio": 20.0, "mu": 0.5, "setting": "fast", "precision": "float64"}
COLUMNS = [
    "cell", "group", "phi", "sigma", "kn", "kn_ratio", "mu", "sizes", "setting", "precision", "n", "outcome",
    "message", "strain", "steps", "steps_per_strain", "nonfinite", "recoveries", "cg_failures", "max_overlap",
    "overlap_p99", "dt_min", "power_residual", "power_residual_exact", "eta_r", "eta_r_err", "z", "cpu_seconds",
]  # fmt: skip


def cell_id(c: dict) -> str:
    return (f"{c['sizes']}_phi{c['phi']:.2f}_sigma{c['sigma']:g}_knr{c['kn_ratio']:g}_mu{c['mu']:g}"
            f"_{c['setting']}_{c['precision']}_n{c['n']}")


def design(tiny: bool = False) -> list[dict]:
    """The cells in run order (cheap and informative first: the plane, then the lines)."""
    n, strain = (40, 0.05) if tiny else (200, 1.0)
    cells = []

    def add(group, **kw):
        c = dict(BASE, group=group, n=n, strain=strain)
        c.update(kw)
        c["cell"] = cell_id(c)
        if all(c["cell"] != d["cell"] for d in cells):
            cells.append(c)

    if tiny:
        for phi in (0.40, 0.86):
            for sigma in (1.0, 1000.0):
                add("corner", phi=phi, sigma=sigma)
        add("kn", phi=0.80, sigma=100.0, kn_ratio=2.0)
        add("float32", phi=0.80, sigma=100.0, precision="float32")
        return cells
    corners = [(phi, s) for phi in (0.40, 0.86) for s in (1.0, 1000.0)] + [(0.80, 100.0)]
    kn_line = [("kn", {"kn_ratio": r}) for r in (2.0, 200.0)]
    lines = ([("mu", {"mu": m}) for m in (0.0, 1.0, 10.0)]
             + [("sizes", {"sizes": "lognormal-0.448"}), ("setting", {"setting": "lfdem"}),
                ("float32", {"precision": "float32"})])
    # order: the sigma = 1 row, the k_n line (it decides the refusal rule), the rest of the plane, the lines
    for phi in PHIS:
        add("plane", phi=phi, sigma=SIGMAS[0])
    for group, kw in kn_line:
        for phi, sigma in corners:
            add(group, phi=phi, sigma=sigma, **kw)
    for sigma in SIGMAS[1:]:
        for phi in PHIS:
            add("plane", phi=phi, sigma=sigma)
    for group, kw in lines:
        for phi, sigma in corners:
            add(group, phi=phi, sigma=sigma, **kw)
    return cells


def make_scene(c: dict, allow_soft: bool = False) -> Scene:
    disp, rtol = SETTINGS[c["setting"]]
    r = jsizes.preset(c["sizes"], c["n"], seed=0)
    return Scene(n=c["n"], phi=c["phi"], sizes=c["sizes"], radius_scale=float(1.0 / np.sqrt(np.mean(r**2))),
                 sigma=c["sigma"], kn=c["kn_ratio"] * c["sigma"], mu=c["mu"], disp_max=disp, cg_rtol=rtol,
                 precision=c["precision"], seed=0, allow_soft_contacts=allow_soft)


def _clear_caches():
    import jaxsusp

    jaxsusp.clear_caches()


def measure(h5: Path, sc: Scene) -> dict:
    """The recorded quantities of one run file (see the module docstring)."""
    import h5py

    from jaxsusp.energy import power_balance
    from jaxsusp.run_file import read_state, steady_mean

    with h5py.File(h5, "r") as f:
        rh = {k: f["rheology"][k][()] for k in f["rheology"]}
        a = dict(f["checkpoint"].attrs)
        state, spec = read_state(f["checkpoint"])
    nonfinite = int(sum(np.count_nonzero(~np.isfinite(np.asarray(v, float))) for v in rh.values()))
    rec = json.loads(a.get("recoveries", "[]"))
    s, dt, gd = rh["strain"], rh["dt"], rh["shear_rate"]
    span = float(s[-1] - s[0]) if s.size > 1 else float("nan")
    out = {"outcome": str(a.get("outcome", "done")), "message": str(a.get("failure", "")),
           "strain": float(s[-1] + gd[-1] * dt[-1]) if s.size else 0.0, "steps": int(s.size),
           "steps_per_strain": s.size / span if span > 0 else float("nan"), "nonfinite": nonfinite,
           "recoveries": len(rec), "cg_failures": sum("CG" in r["reason"] for r in rec),
           "max_overlap": float(np.nanmax(rh["max_overlap"])) if s.size else float("nan"),
           "overlap_p99": float(np.nanpercentile(rh["max_overlap"], 99)) if s.size else float("nan"),
           "dt_min": float(np.nanmin(dt)) if s.size else float("nan")}
    tr = 0.5 if out["strain"] > 0.75 else 0.5 * out["strain"]
    g_mean, g_err = steady_mean(s, gd, weights=dt, transient=tr)
    sig, _ = steady_mean(s, rh["sigma_xy"], weights=dt, transient=tr)
    from jaxsusp.dynamics import ETA0

    out["eta_r"] = float(sig / (float(ETA0) * g_mean)) if g_mean > 0 else float("inf")
    out["eta_r_err"] = float(out["eta_r"] * g_err / g_mean) if g_mean > 0 else float("nan")
    z, _ = steady_mean(s, 2.0 * rh["n_contacts"] / sc.n, weights=dt, transient=tr)
    out["z"] = float(z)
    model, params = sc.dynamics(spec)
    for key, rtol in (("power_residual", sc.cg_rtol), ("power_residual_exact", 1e-12)):
        try:
            pb = power_balance(model, state, params._replace(cg_rtol=rtol))
            out[key] = float(pb.residual) if abs(pb.input) > 1e-300 else float("nan")
        except Exception as e:  # a state the balance cannot be evaluated at is a finding, not a crash
            out[key] = float("nan")
            out["message"] = (out["message"] + f" power balance: {e}").strip()
    return out


def run_cell(c: dict, runs: Path, budget: float) -> dict:
    row = {k: c.get(k, "") for k in COLUMNS}
    row["kn"] = c["kn_ratio"] * c["sigma"]
    refused = ""
    try:
        sc = make_scene(c)
    except ValueError as e:
        if "allow_soft_contacts" not in str(e):
            row.update(outcome="refused", message=str(e))
            return row
        refused = str(e)  # refused by Scene; measured anyway (allow_soft_contacts) as the rule's evidence
        sc = make_scene(c, allow_soft=True)
    h5 = runs / f"{c['cell']}.h5"
    cpu_file = runs / f"{c['cell']}.cpu.json"
    cpu = json.loads(cpu_file.read_text())["cpu_seconds"] if cpu_file.exists() else 0.0
    target, failure = 0.0, ""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the recorded numbers say it; the log would drown
        while target < c["strain"]:
            if cpu > budget:
                break
            target = min(target + c["strain"] / 10, c["strain"])
            c0 = time.process_time()
            try:
                res = run(sc, target, h5, snapshot_interval=10.0, checkpoint_interval=60.0, chunk=50, progress=False)
            except Exception as e:  # SimulationError: the file holds the last good state
                failure = f"{type(e).__name__}: {e}"
            cpu += time.process_time() - c0
            cpu_file.write_text(json.dumps({"cpu_seconds": cpu}))
            if failure or res.outcome != "done":
                break
    if h5.exists():
        row.update(measure(h5, sc))
    if failure:
        row.update(outcome="failed", message=failure[:300])
    elif row.get("outcome") == "done" and row["strain"] < c["strain"] - 1e-9:
        row["outcome"] = "budget"
    if refused:
        row["message"] = f"{refused} [measured with allow_soft_contacts=True: {row['outcome']}]"
        row["outcome"] = "refused"
    row["cpu_seconds"] = cpu
    _clear_caches()
    return row


def _read(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _write(path: Path, rows: list[dict]):
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    tmp.replace(path)


def _refused(c: dict) -> bool:
    try:
        make_scene(c)
    except ValueError:
        return True
    return False


def cmd_run(args):
    runs = Path(args.runs).expanduser()
    runs.mkdir(parents=True, exist_ok=True)
    out = Path(args.out) / ("cells_tiny.csv" if args.tiny else "cells.csv")
    for c in design(args.tiny):
        if args.only and args.only not in c["cell"]:
            continue
        done = {r["cell"]: r for r in _read(out)}
        if c["cell"] in done and done[c["cell"]]["outcome"] in ("done", "jammed", "failed", "refused") \
                and not args.redo and not (_refused(c) and done[c["cell"]]["outcome"] != "refused"):
            continue
        t0 = time.perf_counter()
        row = run_cell(c, runs, args.budget)
        rows = [r for r in _read(out) if r["cell"] != c["cell"]] + [row]
        _write(out, rows)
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
    sys.path.insert(0, str(ROOT))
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
    main()
