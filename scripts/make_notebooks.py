"""Write the three sweep notebooks of notebooks/ and execute them at their tiny default size.

    python scripts/make_notebooks.py            # write + execute (stores outputs)
    python scripts/make_notebooks.py --no-run   # write only

Each notebook has one switch in its first code cell, ``PAPER_SIZE = False``: True selects the
paper's sizes (N = 1000, long strains; hours to days on a CPU). CI executes the tiny versions
(tests/test_notebooks.py).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

HERE = Path(__file__).resolve().parents[1] / "notebooks"

QUICKSTART = [
    new_markdown_cell("""# Quickstart: one stress-controlled run, its rheology and a snapshot

One `jaxsusp.Scene` (paper defaults: μ = 0.5, k_t = 0.9 k_n, δ = 1e-3, λ = 0.05 a; LF-DEM conventions),
simulated with `jaxsusp.run`, which writes an HDF5 trajectory (schema: docs/conventions.md).
`PAPER_SIZE = True` runs the paper's N = 1000 for 5 strain units instead of the tiny CI scene."""),
    new_code_cell("""PAPER_SIZE = False

import jaxsusp
from jaxsusp import Scene

if PAPER_SIZE:
    scene, strain, chunk = Scene(n=1000, phi=0.78, sizes="bidisperse-normal-0.2", sigma=100.0, kn=2000.0), 5.0, 100
else:
    scene, strain, chunk = Scene(n=40, phi=0.74, sizes="bidisperse-normal-0.2", sigma=100.0), 0.05, 20
scene"""),
    new_code_cell("""res = jaxsusp.run(scene, strain=strain, out="out/quickstart.h5", snapshot_interval=strain / 10, chunk=chunk,
                  progress=False)
print(f"steady eta_r = {res.eta_r:.3g} ± {res.eta_r_err:.2g} over the second half of {res.strain:.3f} strain")
print(f"{res.n_steps} steps, {res.steps_per_strain:.0f} steps per strain, {res.seconds:.1f} s")"""),
    new_code_cell("""import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from analysis.trajectory import read_rheology, iter_snapshots

rh = read_rheology(res.path)
fig, ax = plt.subplots(1, 2, figsize=(8, 3))
ax[0].plot(rh["strain"], rh["eta_r"], lw=0.6)
ax[0].set(xlabel="strain", ylabel=r"$\\eta_r$", yscale="log")
ax[1].plot(rh["strain"], rh["n_nonsliding"], label="non-sliding")
ax[1].plot(rh["strain"], rh["n_sliding"], label="sliding")
ax[1].set(xlabel="strain", ylabel="contacts")
ax[1].legend()
fig.tight_layout()
fig.savefig("out/quickstart_rheology.png", dpi=100)
print({k: float(np.mean(v)) for k, v in rh.items() if k in ("shear_rate", "n_contacts", "max_overlap")})"""),
    new_code_cell("""from jaxsusp import Box
from jaxsusp.plotting import draw_configuration

snap = list(iter_snapshots(res.path))[-1]
colour = np.full(len(snap.radii), "lightgrey", dtype=object)
for state, c in ((1, "tab:orange"), (2, "tab:blue")):
    colour[snap.pairs[snap.states == state].ravel()] = c
draw_configuration(snap.positions, snap.radii, Box(*snap.box), colors=list(colour), path="out/quickstart_snapshot.png",
                   title="blue: non-sliding, orange: sliding contacts")
print(f"snapshot at strain {snap.strain:.3f}: {len(snap.states)} contacts, {int(np.sum(snap.states == 2))} non-sliding")"""),
]

PHI_SWEEP = [
    new_markdown_cell("""# φ-sweep of the steady viscosity and a Maron-Pierce fit (optax)

`jaxsusp.phi_sweep` runs the φ values as one vmapped ensemble (one compiled program, per-member time step and
stress control) and writes one resumable HDF5 file per member plus `index.json`. The fit of
η_r = (1 − φ/φ_J)^(−b) is `analysis.rheology.fit_maron_pierce` (optax L-BFGS, weighted by the block errors).
`PAPER_SIZE = True`: the paper's N = 1000, σ = 25, k_n = 2000, φ = 0.70-0.80, 10 strain units (paper:
φ_J = 0.8221 ± 0.0017, b = 2.0)."""),
    new_code_cell("""PAPER_SIZE = False

import numpy as np
import jaxsusp
from jaxsusp import Scene

if PAPER_SIZE:
    base = Scene(n=1000, sizes="normal-0.2", sigma=25.0, kn=2000.0)
    phis, strain, transient, chunk = [0.70, 0.72, 0.74, 0.76, 0.77, 0.78, 0.79], 10.0, 2.0, 100
else:
    base = Scene(n=40, sizes="normal-0.2", sigma=25.0, kn=2000.0)
    phis, strain, transient, chunk = [0.60, 0.66, 0.70, 0.74], 0.05, 0.02, 20"""),
    new_code_cell("""res = jaxsusp.phi_sweep(base, phis, strain, "out/phi_sweep", transient=transient, ensemble_size=8,
                        snapshot_interval=strain / 10, chunk=chunk, progress=False)
print(res.table("phi"))"""),
    new_code_cell("""from analysis.rheology import fit_maron_pierce

phi = np.array([r["scene"]["phi"] for r in res.rows])
eta = np.array([r["eta_r"] for r in res.rows])
err = np.array([r["eta_r_err"] for r in res.rows])
ok = np.isfinite(eta) & np.isfinite(err) & (err > 0)
fit = fit_maron_pierce(phi[ok], eta[ok], err[ok]) if ok.sum() >= 3 else fit_maron_pierce(phi, eta)
print(f"phi_J = {fit.phi_J:.4f} ± {fit.phi_J_err:.4f}, b = {fit.b:.3f} ± {fit.b_err:.3f}")
if not PAPER_SIZE:
    print("(tiny CI scene: N = 40 and a few hundred steps; the numbers only show the pipeline works)")"""),
    new_code_cell("""import matplotlib
matplotlib.use("Agg")
from analysis.figures import plot_maron_pierce

fig = plot_maron_pierce(phi, eta, fit, eta_err=err, path="out/phi_sweep_maron_pierce.png")
print("figure: out/phi_sweep_maron_pierce.png")"""),
]

RIGIDITY = [
    new_markdown_cell("""# Rigidity sweep: f_rig and χ vs φ, and φ_c

A φ-sweep at σ = 100 (the paper's rigidity runs), each member's snapshots analysed with the (3,3) pebble game
(non-sliding contacts 2 constraints, sliding 1): the rigid fraction f_rig, its susceptibility
χ = N Var(f_rig) (the paper's Eq. 13 as written is reported too, ambiguity A1), and φ_c from the
log χ parabola (`analysis.critical.fit_phi_c`). `PAPER_SIZE = True`: N = 1000, φ = 0.74-0.80, 10 strain
units, snapshots every 0.05."""),
    new_code_cell("""PAPER_SIZE = False

import numpy as np
import jaxsusp
from jaxsusp import Scene

if PAPER_SIZE:
    base = Scene(n=1000, sizes="bidisperse-normal-0.2", sigma=100.0, kn=2000.0)
    phis, strain, transient, every, chunk = [0.74, 0.75, 0.76, 0.765, 0.77, 0.775, 0.78, 0.79, 0.80], 10.0, 2.0, 0.05, 100
else:
    base = Scene(n=40, sizes="bidisperse-normal-0.2", sigma=100.0, kn=2000.0)
    phis, strain, transient, every, chunk = [0.70, 0.74, 0.78, 0.80, 0.82], 0.04, 0.01, 0.004, 10"""),
    new_code_cell("""res = jaxsusp.phi_sweep(base, phis, strain, "out/rigidity_sweep", transient=transient, snapshot_interval=every,
                        chunk=chunk, progress=False)
print(res.table("phi"))"""),
    new_code_cell("""from analysis.cli import analyse_run

rows = [analyse_run(f"out/rigidity_sweep/{r['file']}", transient=transient) for r in res.rows]
print(f"{'phi':>6}{'f_rig':>9}{'err':>8}{'chi':>9}{'snapshots':>11}")
for r in rows:
    print(f"{r['phi']:>6.3f}{r['f_rig']:>9.4f}{r['f_rig_err']:>8.4f}{r['chi']:>9.3f}{r['n_snapshots']:>11}")
phi = np.array([r["phi"] for r in rows])
f = np.array([r["f_rig"] for r in rows])
chi = np.array([r["chi"] for r in rows])"""),
    new_code_cell("""from analysis.critical import fit_phi_c

critical = None
if np.count_nonzero(chi > 0) >= 3:
    try:
        critical = fit_phi_c(phi, chi, n_points=min(5, len(phi)))
        print(f"phi_c = {critical.phi_c:.4f} ± {critical.phi_c_err:.4f}")
    except ValueError as e:  # no interior peak at this size / length
        print(f"no phi_c from these points: {e}")
else:
    print("chi is zero at almost every phi (tiny scene): no phi_c fit")"""),
    new_code_cell("""import matplotlib
matplotlib.use("Agg")
from analysis.figures import plot_order_susceptibility

fig = plot_order_susceptibility(phi, f, chi, f_err=np.array([r["f_rig_err"] for r in rows]), critical=critical,
                                path="out/rigidity_sweep.png")
print("figure: out/rigidity_sweep.png")"""),
]

NOTEBOOKS = {"quickstart.ipynb": QUICKSTART, "phi_sweep_maron_pierce.ipynb": PHI_SWEEP, "rigidity_sweep.ipynb": RIGIDITY}


def build(name: str):
    nb = new_notebook(cells=NOTEBOOKS[name])
    nb.metadata["kernelspec"] = {"display_name": "Python 3", "language": "python", "name": "python3"}
    nb.metadata["language_info"] = {"name": "python"}
    return nb


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--no-run", action="store_true")
    args = ap.parse_args()
    for name in NOTEBOOKS:
        nb = build(name)
        if not args.no_run:
            from nbclient import NotebookClient

            (HERE / "out").mkdir(exist_ok=True)
            NotebookClient(nb, timeout=1800, kernel_name="python3", resources={"metadata": {"path": str(HERE)}}).execute()
        nbformat.write(nb, HERE / name)
        print(f"wrote {HERE / name}")


if __name__ == "__main__":
    main()
