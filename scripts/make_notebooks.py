"""Write the four generated notebooks of notebooks/ and execute them at their stored size, figures included.

    python scripts/make_notebooks.py            # write + execute at SIZE = "small" (stores outputs and figures)
    python scripts/make_notebooks.py --no-run   # write only

Each notebook has one switch in its first code cell, ``SIZE``: ``"small"`` (the stored outputs: a few
minutes on one core, large enough for the figures to mean something), ``"tiny"`` (what CI executes:
tests/test_notebooks.py runs every notebook top to bottom at this size and checks that the stored code
cells are the ones this script writes) and ``"paper"`` (the paper's sizes: hours to days on a CPU).
Figures are shown inline from the PNG each figure cell writes (``IPython.display.Image``).
"""

from __future__ import annotations

from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

HERE = Path(__file__).resolve().parents[1] / "notebooks"

QUICKSTART = [
    new_markdown_cell("""# Quickstart: one stress-controlled run, its rheology and a snapshot

One `jaxsusp.Scene` (paper defaults: μ = 0.5, k_t = 0.9 k_n, δ = 1e-3, λ = 0.05 a; LF-DEM conventions),
simulated with `jaxsusp.run`, which writes an HDF5 trajectory (schema: docs/conventions.md).
`SIZE` picks the scene: `"small"` (stored here: N = 200 for 2 strain units with the compiled host engine),
`"tiny"` (what CI executes), `"paper"` (N = 1000 for 5 strain units)."""),
    new_code_cell("""SIZE = "small"  # "tiny" (CI), "small" (stored outputs, minutes), "paper" (hours)

import jaxsusp
from jaxsusp import Scene
from jaxsusp.host_solver import available as numba_available

# the compiled host engine where numba is installed (pip install -e ".[fast-cpu]"): same equations, ~10 x faster on a CPU
fast = dict(solver="numba", preconditioner="clusters", engine="host", disp_max=2e-3, cg_rtol=1e-4) if numba_available() else {}
twin = dict(sizes="bidisperse-normal-0.2", sigma=100.0, kn=2000.0)
scene, strain, chunk = {
    "tiny": (Scene(n=40, phi=0.74, **twin, **fast), 0.05, 20),
    "small": (Scene(n=200, phi=0.78, **twin, **fast), 2.0, 50),
    "paper": (Scene(n=1000, phi=0.78, **twin, **fast), 5.0, 100),
}[SIZE]
scene"""),
    new_code_cell("""res = jaxsusp.run(scene, strain=strain, out="out/quickstart.h5", snapshot_interval=strain / 20, chunk=chunk,
                  progress=False, resume=False)
print(f"steady eta_r = {res.eta_r:.3g} ± {res.eta_r_err:.2g} over the second half of {res.strain:.3f} strain")
print(f"{res.n_steps} steps, {res.steps_per_strain:.0f} steps per strain, {res.seconds:.1f} s")"""),
    new_code_cell("""import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Image, display
from analysis.trajectory import read_rheology, iter_snapshots

rh = read_rheology(res.path)
s = rh["strain"]
fig, ax = plt.subplots(1, 2, figsize=(9, 3.2))
ax[0].plot(s, rh["eta_r"], lw=0.6, c="0.4", label=r"$\\eta_r$ per step")
ax[0].axvspan(s[0] + 0.5 * (s[-1] - s[0]), s[-1], color="C0", alpha=0.12, label="averaging window (second half)")
ax[0].axhline(res.eta_r, c="C3", label=rf"steady $\\eta_r$ = {res.eta_r:.3g} ± {res.eta_r_err:.2g}")
ax[0].set(xlabel="strain", ylabel=r"$\\eta_r$", yscale="log")
ax[0].legend(fontsize=7)
ax[1].plot(s, rh["n_nonsliding"], label="non-sliding")
ax[1].plot(s, rh["n_sliding"], label="sliding")
ax[1].set(xlabel="strain", ylabel="contacts")
ax[1].legend(fontsize=7)
fig.suptitle(f"N = {scene.n}, φ = {scene.phi}, σ = {scene.sigma:g}, {scene.sizes}", fontsize=9)
fig.tight_layout()
fig.savefig("out/quickstart_rheology.png", dpi=100)
plt.close(fig)
display(Image("out/quickstart_rheology.png"))"""),
    new_code_cell("""from jaxsusp import Box
from analysis.snapshots import analyze_snapshot, plot_snapshot

snap = list(iter_snapshots(res.path))[-1]
rig = analyze_snapshot(snap.positions, snap.radii, snap.box, snap.pairs, snap.states)
plot_snapshot(snap.positions, snap.radii, Box(*snap.box), rig, path="out/quickstart_snapshot.png",
              title=f"N = {scene.n}, φ = {scene.phi}, σ = {scene.sigma:g}, strain {snap.strain:.2f}\\n"
                    f"f_rig = {rig.f_rig:.3f} (boundary rule; in rigid clusters: {rig.f_rig_all:.3f})")
plt.close("all")
print(f"{len(snap.states)} frictional contacts, {int(np.sum(snap.states == 2))} non-sliding; "
      f"largest rigid cluster {rig.largest_cluster} of {scene.n} particles")
display(Image("out/quickstart_snapshot.png"))"""),
]

PHI_SWEEP = [
    new_markdown_cell("""# φ-sweep of the steady viscosity and a Maron-Pierce fit (optax)

`jaxsusp.phi_sweep` runs the φ values as one vmapped ensemble (one compiled program, per-member time step and
stress control) and writes one resumable HDF5 file per member plus `index.json`. The fit of
η_r = (1 − φ/φ_J)^(−b) is `analysis.rheology.fit_maron_pierce` (optax L-BFGS, weighted by the block errors).
`SIZE`: `"small"` (stored here: N = 200, five φ, 2 strain units), `"tiny"` (CI), `"paper"` (N = 1000, σ = 25,
k_n = 2000, φ = 0.70-0.79, 10 strain units; the paper: φ_J = 0.8221 ± 0.0017, b = 2.0)."""),
    new_code_cell("""SIZE = "small"  # "tiny" (CI), "small" (stored outputs, minutes), "paper" (hours)

import numpy as np
import jaxsusp
from jaxsusp import Scene
from jaxsusp.host_solver import available as numba_available

fast = dict(solver="numba", preconditioner="clusters", engine="host", disp_max=2e-3, cg_rtol=1e-4) if numba_available() else {}
poly = dict(sizes="normal-0.2", sigma=25.0, kn=2000.0)
base, phis, strain, transient, chunk = {
    "tiny": (Scene(n=40, **poly, **fast), [0.62, 0.68, 0.74], 0.05, 0.02, 20),
    "small": (Scene(n=200, **poly, **fast), [0.70, 0.72, 0.74, 0.76, 0.77], 2.0, 1.0, 50),
    "paper": (Scene(n=1000, **poly, **fast), [0.70, 0.72, 0.74, 0.76, 0.77, 0.78, 0.79], 10.0, 2.0, 100),
}[SIZE]"""),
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
if SIZE == "tiny":
    print("(tiny CI scene: N = 40 and a few hundred steps; the numbers only show the pipeline works)")
elif SIZE == "small":
    print("(N = 200, 2 strain units: finite-size and short-run effects are large; the paper's N = 1000 gives 0.8221)")"""),
    new_code_cell("""import matplotlib
matplotlib.use("Agg")
from analysis.figures import plot_maron_pierce

from IPython.display import Image, display

fig = plot_maron_pierce(phi, eta, fit, eta_err=err, path="out/phi_sweep_maron_pierce.png", label=f"N = {base.n}",
                        title=f"{base.sizes}, σ = {base.sigma:g}, k_n = {base.kn:g}")
display(Image("out/phi_sweep_maron_pierce.png"))"""),
]

RIGIDITY = [
    new_markdown_cell("""# Rigidity sweep: f_rig and χ vs φ, and φ_c

A φ-sweep at σ = 100 (the paper's rigidity runs), each member's snapshots analysed with the (3,3) pebble game
(non-sliding contacts 2 constraints, sliding 1): the rigid fraction f_rig, its susceptibility
χ = N Var(f_rig) (the paper's Eq. 13 as written is reported too, ambiguity A1), and φ_c from the
log χ parabola (`analysis.critical.fit_phi_c`). `SIZE`: `"small"` (stored here: the normal α = 0.133 preset, N = 200,
φ = 0.785-0.81, 2 strain units, snapshots every 0.02; a member that shear-jams is reported and left out), `"tiny"` (CI, the bidisperse twin), `"paper"` (N = 1000, φ = 0.78-0.82, 4 strain units, as results/rigidity/)."""),
    new_code_cell("""SIZE = "small"  # "tiny" (CI), "small" (stored outputs, minutes), "paper" (hours)

import numpy as np
import jaxsusp
from jaxsusp import Scene
from jaxsusp.host_solver import available as numba_available

fast = dict(solver="numba", preconditioner="clusters", engine="host", disp_max=2e-3, cg_rtol=1e-4) if numba_available() else {}
twin = dict(sizes="bidisperse-normal-0.2", sigma=100.0, kn=2000.0)
poly = dict(sizes="normal-0.2", sigma=100.0, kn=2000.0)
base, phis, strain, transient, every, chunk = {
    "tiny": (Scene(n=40, **twin, **fast), [0.70, 0.74, 0.78, 0.80, 0.82], 0.04, 0.01, 0.004, 10),
    "small": (Scene(n=200, **poly, **fast), [0.785, 0.79, 0.795, 0.80, 0.8025, 0.805, 0.81], 2.0, 0.5, 0.02, 50),
    "paper": (Scene(n=1000, **poly, **fast), [0.78, 0.79, 0.795, 0.80, 0.8025, 0.805, 0.81, 0.82], 4.0, 1.0, 0.02, 50),
}[SIZE]"""),
    new_code_cell("""res = jaxsusp.phi_sweep(base, phis, strain, "out/rigidity_sweep", transient=transient, snapshot_interval=every,
                        chunk=chunk, progress=False)
print(res.table("phi"))"""),
    new_code_cell("""from analysis.cli import analyse_run

for r in res.rows:
    if r["status"] != "done":  # a member that shear-jammed has no steady window to analyse
        print(f"phi = {r['scene']['phi']}: {r['status']} at strain {r.get('jammed_strain', float('nan')):.3f}, not analysed")
rows = [analyse_run(f"out/rigidity_sweep/{r['file']}", transient=transient) for r in res.rows if r["status"] == "done"]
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
        critical = fit_phi_c(phi, chi, n_points=min(5 if SIZE == "paper" else 4, len(phi)))  # points around the maximum
        print(f"phi_c = {critical.phi_c:.4f} ± {critical.phi_c_err:.4f} (the parabola's error from one run; near phi_c "
              "the scatter between independent seeds is several times larger: RESULTS.md)")
    except ValueError as e:  # no interior peak at this size / length
        print(f"no phi_c from these points: {e}")
else:
    print("chi is zero at almost every phi (tiny scene): no phi_c fit")"""),
    new_code_cell("""import matplotlib
matplotlib.use("Agg")
from analysis.figures import plot_order_susceptibility

from IPython.display import Image, display

fig = plot_order_susceptibility(phi, f, chi, f_err=np.array([r["f_rig_err"] for r in rows]), critical=critical,
                                path="out/rigidity_sweep.png", title=f"N = {base.n}, {base.sizes}, σ = {base.sigma:g}")
display(Image("out/rigidity_sweep.png"))"""),
]

CALIBRATE = [
    new_markdown_cell("""# Calibrating friction (and stiffness) from viscosity: gradient descent on sensitivities vs a derivative-free fit

A 'material' with hidden μ and k_n (a scene we pretend not to know) gives its steady η_r at three φ (the target:
three packings pooled per φ, their own seeds, as independent samples of a measurement would be). We recover μ with k_n known, and separately
k_n with μ known, two ways: **gradient descent with optax** on χ²(θ) whose gradient comes from
`jaxsusp.sensitivity` (ensemble sensitivity over windows started from each run's steady snapshots), and a
**derivative-free** Brent search (scipy) on plain runs. Both report θ ± 1/√F (F: the fit's Fisher information)
and the CPU seconds of every run and window they made (`analysis/calibration.py`). `SIZE`: `"small"` (stored:
N = 100, three φ, three packings each for target and model, 3 strain units per run; ≈ 0.35 CPU-h of runs and windows on one core, compilation apart), `"tiny"` (what CI executes: μ only, a few
hundred steps, only shows the pipeline works), `"paper"` (N = 500, four φ, 10 strain units: a day on one core)."""),
    new_code_cell("""SIZE = "small"  # "tiny" (CI), "small" (stored outputs, ≈ 0.35 CPU-h), "paper" (a day)

import json
from dataclasses import replace

import numpy as np
from jaxsusp import Scene
from jaxsusp.host_solver import available as numba_available
from analysis import calibration as cal

fast = dict(solver="numba", preconditioner="clusters", engine="host", disp_max=2e-3, cg_rtol=1e-4) if numba_available() else {}
cfg = {
    "tiny": dict(n=40, phis=[0.70, 0.73, 0.76], strain=0.3, transient=0.1, window=0.01, windows=2, steps=2, maxiter=3,
                 seeds=1),
    "small": dict(n=100, phis=[0.70, 0.73, 0.76], strain=3.0, transient=1.0, window=0.02, windows=6, steps=8, maxiter=8,
                  seeds=3),
    "paper": dict(n=500, phis=[0.70, 0.72, 0.74, 0.76], strain=10.0, transient=2.0, window=0.02, windows=16, steps=8,
                  maxiter=14, seeds=4),
}[SIZE]
# the material: bidisperse twin of the alpha = 0.133 preset at sigma = 100; its mu and k_n are the unknowns
hidden = Scene(n=cfg["n"], phi=cfg["phis"][0], sizes="bidisperse-normal-0.2", sigma=100.0, mu=0.4, kn=1500.0,
               seed=1, **fast)
model = replace(hidden, seed=0)
# independent packings: the target's odd seeds, the model's even ones (no shared noise), pooled per phi; the
# errors then carry the packing-to-packing scatter of eta_r, which one run's block error does not
target_seeds = [2 * k + 1 for k in range(cfg["seeds"])]
model_seeds = [2 * k for k in range(cfg["seeds"])]
# starts and brackets: far from the hidden values, inside the range where every phi flows (at N = 100, mu = 1
# shear-jams phi = 0.78; a theta that jams some phi has chi2 = inf and both routes step back from it)
problems = {"mu": dict(theta0=0.9, bounds=(0.1, 1.0)), "kn": dict(theta0=4000.0, bounds=(800.0, 6000.0))}
if SIZE == "tiny":
    problems = {"mu": problems["mu"]}
runs = f"out/calibrate_{SIZE}"
run_kw = dict(strain=cfg["strain"], transient=cfg["transient"], runs=runs)"""),
    new_code_cell("""target = cal.reference(hidden, cfg["phis"], seeds=target_seeds, **run_kw)
for phi, e, de in zip(*target):
    print(f"target phi = {phi:.3f}: eta_r = {e:.1f} ± {de:.1f}")"""),
    new_code_cell("""fits = {}
for p, pr in problems.items():
    g = cal.gradient_fit(model, p, target, pr["theta0"], window=cfg["window"], windows=cfg["windows"],
                         steps=cfg["steps"], bounds=pr["bounds"], seeds=model_seeds, **run_kw)
    d = cal.derivative_free_fit(model, p, target, pr["bounds"], maxiter=cfg["maxiter"], seeds=model_seeds, **run_kw)
    fits[p] = dict(gradient=g, derivative_free=d)
    for f in (g, d):
        path = " -> ".join(f"{h.theta:.4g}" for h in f.history)
        print(f"{p} [{f.method}]: {f.theta:.4g} ± {f.theta_err:.2g} (hidden {getattr(hidden, p):g}); "
              f"{len(f.history)} evaluations, {f.cpu_s / 3600:.3f} CPU-h, converged {f.converged}\\n    path {path}")"""),
    new_code_cell("""summary = {p: {k: dict(theta=f.theta, theta_err=f.theta_err, err_sensitivity=f.err_sensitivity,
                      err_secant=f.err_secant, hidden=getattr(hidden, p), cpu_h=f.cpu_s / 3600,
                      evaluations=len(f.history), converged=f.converged,
                      path=[dict(theta=h.theta, chi2=h.chi2, cpu_s=h.cpu_s, eta_r=h.eta_r.tolist(),
                                 eta_r_err=h.eta_r_err.tolist(), derivative=h.derivative.tolist(),
                                 derivative_err=h.derivative_err.tolist()) for h in f.history])
               for k, f in v.items()} for p, v in fits.items()}
summary["target"] = dict(phi=target.phi.tolist(), eta_r=target.eta_r.tolist(), eta_r_err=target.eta_r_err.tolist())
summary["config"] = dict(cfg, size=SIZE, scene=json.loads(model.to_json()))
with open(f"out/calibrate_friction_{SIZE}.json", "w") as fh:
    json.dump(summary, fh, indent=1)
print("| parameter | route | answer | error with J from sensitivities / from the evaluations | hidden | "
      "(answer - hidden) / error | evaluations | CPU-h |")
print("|---|---|---|---|---|---|---|---|")
for p, v in fits.items():
    for f in v.values():
        h = getattr(hidden, p)
        print(f"| {p} | {f.method} | {f.theta:.4g} ± {f.theta_err:.2g} | {f.err_sensitivity:.2g} / {f.err_secant:.2g} | "
              f"{h:g} | {(f.theta - h) / f.theta_err:+.1f} | {len(f.history)} | {f.cpu_s / 3600:.3f} |")"""),
    new_code_cell("""import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
from IPython.display import Image, display

fig, axes = plt.subplots(1, len(fits), figsize=(4.6 * len(fits), 3.4), squeeze=False)
for ax, (p, v) in zip(axes[0], fits.items()):
    for f, c in zip(v.values(), ("C0", "C1")):
        cpu = np.cumsum([h.cpu_s for h in f.history]) / 3600
        ax.plot(cpu, [h.theta for h in f.history], "o-", c=c, ms=4, label=f"{f.method}: {f.theta:.3g} ± {f.theta_err:.2g}")
        ax.axhspan(f.theta - f.theta_err, f.theta + f.theta_err, color=c, alpha=0.12)
    ax.axhline(getattr(hidden, p), c="k", ls="--", lw=0.8, label=f"hidden {p} = {getattr(hidden, p):g}")
    ax.set(xlabel="CPU hours spent", ylabel=p, title=f"recovering {p} from eta_r at phi = {', '.join(map(str, cfg['phis']))}")
    ax.legend(fontsize=7)
fig.suptitle(f"N = {model.n}, {model.sizes}, sigma = {model.sigma:g} ({SIZE})", fontsize=9)
fig.tight_layout()
fig.savefig("out/calibrate_friction.png", dpi=100)
plt.close(fig)
display(Image("out/calibrate_friction.png"))"""),
]

NOTEBOOKS = {"quickstart.ipynb": QUICKSTART, "phi_sweep_maron_pierce.ipynb": PHI_SWEEP, "rigidity_sweep.ipynb": RIGIDITY,
             "calibrate_friction.ipynb": CALIBRATE}


def build(name: str):
    nb = new_notebook(cells=NOTEBOOKS[name])
    nb.metadata["kernelspec"] = {"display_name": "Python 3", "language": "python", "name": "python3"}
    nb.metadata["language_info"] = {"name": "python"}
    return nb


def main():
    from jaxsusp.config import script_parser
    ap = script_parser(__doc__, [])
    ap.add_argument("--no-run", action="store_true", help="write the notebooks without executing them")
    ap.add_argument("--only", default=None, help="just this notebook (file name)")
    ap.add_argument("--check", action="store_true",
                    help="write nothing; exit 1 naming every stored notebook whose cells differ from what this writes")
    args = ap.parse_args()
    if args.check:
        stale = [name for name in NOTEBOOKS if (not args.only or name == args.only)
                 and [(c.cell_type, c.source) for c in nbformat.read(HERE / name, as_version=4).cells]
                 != [(c.cell_type, c.source) for c in build(name).cells]]
        for name in stale:
            print(f"{name} is not what scripts/make_notebooks.py writes: run `python scripts/make_notebooks.py`")
        raise SystemExit(1 if stale else 0)
    for name in NOTEBOOKS:
        if args.only and name != args.only:
            continue
        nb = build(name)
        if not args.no_run:
            from nbclient import NotebookClient

            (HERE / "out").mkdir(exist_ok=True)
            NotebookClient(nb, timeout=1800, kernel_name="python3", resources={"metadata": {"path": str(HERE)}}).execute()
        nbformat.write(nb, HERE / name)
        print(f"wrote {HERE / name}")


if __name__ == "__main__":
    from jaxsusp.config import script_main

    raise SystemExit(script_main(main))
