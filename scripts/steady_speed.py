"""Measured steady-state cost per unit strain and steady η_r: the LF-DEM bar's scene.

    python scripts/steady_speed.py [--n 1000] [--phi 0.78] [--sigma 100] [--kn 2000] [--ratio 1.4]
                                   [--transient 1] [--strain 3] [--disp-max 1e-3] [--cg-rtol 1e-8]
                                   [--solver numba] [--preconditioner clusters] [--engine host] [--analyse]
                                   [--out out/speed]

Scene: the bar's system (bidisperse 1:ratio, equal numbers, smaller radius 1; μ = 0.5). The run goes
to ``--transient`` first, then continues (from the file's checkpoint) to ``--strain``: the second leg
is timed, so compilation and the transient are not in the per-strain cost. For a one-core figure
comparable with LF-DEM's, run it as
``taskset -c 0 env XLA_FLAGS="--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1" python ...``.
"""

import os
import time
from pathlib import Path

import numpy as np

import jaxsusp  # noqa: F401
from jaxsusp import Scene, run


def main():
    from jaxsusp.config import scene_flags, script_parser
    ap = script_parser(__doc__, scene_flags(n=1000, phi=0.78, sigma=100.0, kn=2000.0, disp_max=0.001, cg_rtol=1e-08, seed=0, solver='sequential', preconditioner='block_jacobi'))
    ap.add_argument("--ratio", type=float, default=1.4)
    ap.add_argument("--transient", type=float, default=1.0)
    ap.add_argument("--strain", type=float, default=3.0)
    ap.add_argument("--engine", default="jax", choices=["jax", "host"],
                    help="host: the whole step as compiled host code (needs --solver numba)")
    ap.add_argument("--analyse", action="store_true",
                    help="also report Z, sliding fraction and f_rig of the timed leg (snapshots every 0.02)")
    ap.add_argument("--out", default="out/speed")
    args = ap.parse_args()
    if not 0 < args.transient < args.strain:
        raise SystemExit("need 0 < --transient < --strain")
    rng = np.random.default_rng(args.seed)
    radii = np.where(np.arange(args.n) < args.n // 2, 1.0, args.ratio)
    rng.shuffle(radii)
    sc = Scene(n=args.n, phi=args.phi, sigma=args.sigma, kn=args.kn, sizes=None, radii=tuple(radii), disp_max=args.disp_max,
               cg_rtol=args.cg_rtol, seed=args.seed, solver=args.solver, preconditioner=args.preconditioner,
               engine=args.engine)
    path = Path(args.out) / (f"n{args.n}_phi{args.phi:.3f}_s{args.sigma:g}_disp{args.disp_max:g}"
                             f"_cg{args.cg_rtol:g}{'' if args.solver == 'sequential' else '_' + args.solver}"
                             f"{'' if args.preconditioner == 'block_jacobi' else '_' + args.preconditioner}"
                             f"{'' if args.engine == 'jax' else '_' + args.engine}.h5")
    path.parent.mkdir(parents=True, exist_ok=True)
    threads = os.environ.get("XLA_FLAGS", "")
    print(f"# {path}  cores visible {len(os.sched_getaffinity(0))}  XLA_FLAGS={threads!r}", flush=True)
    snap = 0.02 if args.analyse else 0.1
    leg1 = run(sc, args.transient, path, transient=0.0, progress=False, snapshot_interval=snap)
    t = time.perf_counter()
    leg2 = run(sc, args.strain, path, transient=args.transient, progress=False, snapshot_interval=snap)
    wall = time.perf_counter() - t
    # Steps taken in the timed leg (from the transient's end to the final strain).
    steps = leg2.n_steps - leg1.n_steps
    dstrain = leg2.strain - leg1.strain
    print(f"disp_max {args.disp_max:g} cg_rtol {args.cg_rtol:g}: eta_r = {leg2.eta_r:.1f} ± {leg2.eta_r_err:.1f} "
          f"(strain {args.transient:g}-{leg2.strain:.2f}); timed leg: {steps} steps over strain {dstrain:.3f}: "
          f"{1e3 * wall / steps:.2f} ms/step, {steps / dstrain:.0f} steps/strain, {wall / dstrain:.0f} s/strain "
          f"(first leg incl. compilation {leg1.seconds:.0f} s)", flush=True)
    if args.analyse:
        import sys

        sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
        from analysis.points import point_row, point_series

        row = point_row(point_series(path, args.transient), path, args.transient)
        print("network (strain {:.2f}-{:.2f}, {} snapshots, {:.0f} independent): Z = {:.3f} ± {:.3f}, sliding "
              "fraction = {:.4f} ± {:.4f}, f_rig = {:.4f} ± {:.4f}, f_rig (all) = {:.4f} ± {:.4f}, chi = {:.3f} ± {:.3f}"
              .format(row["strain_from"], row["strain_to"], row["n_snapshots"], row["n_independent"], row["z"],
                      row["z_err"], row["sliding_fraction"], row["sliding_fraction_err"], row["f_rig"],
                      row["f_rig_err"], row["f_rig_incl"], row["f_rig_incl_err"], row["chi"], row["chi_err"]),
              flush=True)


if __name__ == "__main__":
    from jaxsusp.config import script_main

    raise SystemExit(script_main(main))
