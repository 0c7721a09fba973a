"""Where a steady step's time goes: each stage of ``dynamics.evaluate`` jitted and timed on its own.

    python benchmarks/profile_step.py RUN.h5 [--repeats 20] [--cg-rtol 1e-4] [--solver ...]

RUN.h5: any jaxsusp run file (its checkpoint is the steady state profiled; e.g. a campaign point or
``scripts/steady_speed.py``'s file). Stages: pair geometry; contact + repulsion forces; operator assembly
(R_FU blocks, strain forcing); preconditioner set-up; each CG solve (warm-started from the checkpoint's
previous solutions, as in a step); the stresses; the whole step (``jitted_step``) and a neighbour-list
build for reference. Medians of ``repeats`` calls after a compile call; the CG rows also give the
iteration counts. For one core: ``taskset -c 0 env XLA_FLAGS="--xla_cpu_multi_thread_eigen=false
intra_op_parallelism_threads=1" python ...``.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import jax

sys.path.insert(0, str(Path(__file__).resolve().parent))
import jaxsusp  # noqa: F401,E402
from _timing import load, median_time  # noqa: E402,F401  (load: the run file's checkpoint)
from jaxsusp import neighbours as nb  # noqa: E402
from jaxsusp.contact import contact_forces  # noqa: E402
from jaxsusp.dynamics import stresses, jitted_step  # noqa: E402
from jaxsusp.geometry import pair_geometry  # noqa: E402
from jaxsusp.mobility import build_preconditioner, solve_velocities  # noqa: E402
from jaxsusp.repulsion import repulsive_forces  # noqa: E402
from jaxsusp.resistance import resistance_operator, strain_forcing  # noqa: E402


def profile(scene, state, spec, repeats: int, cg_rtol=None, solver=None):
    model, params = scene.dynamics(spec)
    if cg_rtol is not None:
        params = params._replace(cg_rtol=cg_rtol)
    if solver is not None:
        model = replace(model, solver=solver)
    fm, fp = model.force, params.force
    n = state.positions.shape[0]

    geo = jax.jit(lambda s: pair_geometry(s.positions, s.radii, s.box, s.nlist))
    geom = geo(state)

    @jax.jit
    def forces(geom, stretch):
        cf = contact_forces(fm, fp, geom, stretch, n)
        rf = repulsive_forces(fm, fp, geom, n)
        return cf.force + rf.force, cf, rf

    b0, cf, rf = forces(geom, state.stretch)
    assemble = jax.jit(lambda g, r: (resistance_operator(fm, fp, g, r), strain_forcing(fm, fp, g, n)))
    op, b1 = assemble(geom, state.radii)
    prec = jax.jit(lambda op: build_preconditioner(op, "block_jacobi")(b1))
    kw = dict(rtol=params.cg_rtol, maxiter=model.cg_maxiter)
    solve = jax.jit(lambda op, b, x0: solve_velocities(op, b, x0, **kw))
    u1, i1 = solve(op, b1, state.u_rate)
    u0, i0 = solve(op, b0, state.u_0)
    stress_fn = jax.jit(lambda g, u1, u0, cf, rf: stresses(model, params, g, state, u1, u0, cf, rf, n))
    step = jitted_step(model)
    build = jax.jit(lambda s: nb.build(spec, s.positions, s.radii, s.box))
    matvec = jax.jit(lambda op, u: op.matvec(u))
    rows = [
        ("pair geometry", median_time(lambda: geo(state), repeats), ""),
        ("contact + repulsion forces", median_time(lambda: forces(geom, state.stretch), repeats), ""),
        ("R_FU blocks + strain forcing", median_time(lambda: assemble(geom, state.radii), repeats), ""),
        ("block-Jacobi set-up + one apply", median_time(lambda: prec(op), repeats), ""),
        ("one matvec", median_time(lambda: matvec(op, u1), repeats), ""),
        ("CG solve, rate part (U'_1)", median_time(lambda: solve(op, b1, state.u_rate), repeats), f"{int(i1.iterations)} it"),
        ("CG solve, rate-independent (U'_0)", median_time(lambda: solve(op, b0, state.u_0), repeats), f"{int(i0.iterations)} it"),
        ("stresses", median_time(lambda: stress_fn(geom, u1, u0, cf, rf), repeats), ""),
        ("neighbour-list build (when due)", median_time(lambda: build(state), repeats), ""),
        ("whole step (jitted_step)", median_time(lambda: step(state, params), repeats), model.solver),
    ]
    if model.solver == "numba":
        from jaxsusp.host_solver import solve_pair

        both = jax.jit(lambda op, b1, b0, x1, x0: solve_pair(op, b1, b0, x1, x0, rtol=params.cg_rtol,
                                                             maxiter=model.cg_maxiter))
        _, _, h1, h0 = both(op, b1, b0, state.u_rate, state.u_0)
        rows.insert(-1, ("host solves, both (numba)", median_time(lambda: both(op, b1, b0, state.u_rate, state.u_0), repeats),
                         f"{int(h1.iterations)} + {int(h0.iterations)} it"))
    return rows, int(spec.capacity), int(state.nlist.count)


def main(argv=None):
    from jaxsusp.config import scene_flags, script_parser
    ap = script_parser(__doc__, scene_flags(cg_rtol=None))
    ap.add_argument("file")
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--solver", default=None, help="the whole-step row with another solver (e.g. numba)")
    ap.add_argument("--reallocate", action="store_true",
                    help="re-allocate the neighbour list (capacity = 1.25 x count) before profiling")
    args = ap.parse_args(argv)
    scene, state, spec = load(args.file)
    if args.reallocate:
        from jaxsusp.contact import remap_history

        spec, nl = nb.allocate(state.positions, state.radii, state.box, h_cut=spec.h_cut, skin=spec.skin)
        state = state._replace(nlist=nl, stretch=remap_history(state.nlist, nl, state.stretch))
    rows, cap, count = profile(scene, state, spec, args.repeats, args.cg_rtol, args.solver)
    print(f"# {args.file}: N = {scene.n}, phi = {scene.phi}, pairs {count} (capacity {cap}), "
          f"cg_rtol {args.cg_rtol or scene.cg_rtol:g}")
    print("| stage | ms | note |\n|---|---|---|")
    for name, t, note in rows:
        print(f"| {name} | {1e3 * t:.3f} | {note} |")


if __name__ == "__main__":
    main()
