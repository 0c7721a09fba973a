"""The stability grid (issue 15): its design — where the simulator works, where it needs a smaller step, where it
refuses — and the running and measuring of one cell. The command line is ``scripts/stability_grid.py`` (its help
has the design and the recorded quantities); the report from the committed CSV is :mod:`analysis.stability`.
"""

from __future__ import annotations

import csv
import json
import time
import warnings
from pathlib import Path

import numpy as np

from jaxsusp import Scene, run
from jaxsusp import sizes as jsizes

__all__ = ["PHIS", "SIGMAS", "SETTINGS", "BASE", "COLUMNS", "cell_id", "design", "make_scene", "measure", "run_cell",
           "read_cells", "write_cells", "refused_by_scene"]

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
    """The cell's name (its run file and its cells.csv key)."""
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
    """The cell's Scene (radii scaled by a = √⟨a²⟩ of the preset, k_n = kn_ratio · σ)."""
    disp, rtol = SETTINGS[c["setting"]]
    r = jsizes.preset(c["sizes"], c["n"], seed=0)
    return Scene(n=c["n"], phi=c["phi"], sizes=c["sizes"], radius_scale=float(1.0 / np.sqrt(np.mean(r**2))),
                 sigma=c["sigma"], kn=c["kn_ratio"] * c["sigma"], mu=c["mu"], disp_max=disp, cg_rtol=rtol,
                 precision=c["precision"], seed=0, allow_soft_contacts=allow_soft)


def _clear_caches():
    """Each cell compiles its own programs: drop them after it (one process runs the whole grid)."""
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
    """Run one cell (resuming its run file in ``runs``) for its strain or ``budget`` CPU seconds, and measure it:
    its cells.csv row."""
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


def read_cells(path: Path) -> list[dict]:
    """The rows of a cells.csv as strings (none if it does not exist)."""
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def write_cells(path: Path, rows: list[dict]):
    """Rows under :data:`COLUMNS`, replaced atomically."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    tmp.replace(path)


def refused_by_scene(c: dict) -> bool:
    """Whether Scene refuses the cell as designed (it is then also measured with allow_soft_contacts)."""
    try:
        make_scene(c)
    except ValueError:
        return True
    return False


