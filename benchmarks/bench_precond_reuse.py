"""Can the cluster preconditioner be reused across steps? Iterations and set-up costs on a steady state.

    python benchmarks/bench_precond_reuse.py RUN.h5 [--steps 100] [--every 10]

RUN.h5: a steady run file (its checkpoint is the start; e.g. ``scripts/steady_speed.py``'s bar scene). The
run is continued ``--steps`` steps with the scene's own step (block-Jacobi); every ``--every`` steps the two
solves of that state are repeated with (a) block-Jacobi, (b) clusters of ≤ 4 grouped and inverted now,
(c) clusters whose *grouping* dates from the start but whose blocks are the current operator's, and
(d) the whole preconditioner (grouping and block inverses) from the start. Then the set-up costs and the
time of both solves with each preconditioner at rtol 1e-4, 1e-3 and 1e-8 (medians). For one core:
``taskset -c 1 env XLA_FLAGS="--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1" python ...``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import median_time  # noqa: E402
from _timing import load  # noqa: E402

from jaxsusp import preconditioners as P  # noqa: E402
from jaxsusp.contact import contact_forces  # noqa: E402
from jaxsusp.dynamics import jitted_step  # noqa: E402
from jaxsusp.geometry import pair_geometry  # noqa: E402
from jaxsusp.linalg import cg  # noqa: E402
from jaxsusp.mobility import build_preconditioner  # noqa: E402
from jaxsusp.repulsion import repulsive_forces  # noqa: E402
from jaxsusp.resistance import resistance_operator, strain_forcing  # noqa: E402


def main():
    from jaxsusp.config import script_parser
    ap = script_parser(__doc__, [])
    ap.add_argument("run")
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--every", type=int, default=10)
    ap.add_argument("--repeats", type=int, default=10)
    args = ap.parse_args()
    scene, state, spec = load(args.run)
    model, params = scene.dynamics(spec)
    fm, fp = model.force, params.force
    n = state.positions.shape[0]

    def ops(s):
        geom = pair_geometry(s.positions, s.radii, s.box, s.nlist)
        b0 = contact_forces(fm, fp, geom, s.stretch, n).force + repulsive_forces(fm, fp, geom, n).force
        return resistance_operator(fm, fp, geom, s.radii), strain_forcing(fm, fp, geom, n), b0

    def two_solves(op, b1, b0, s, prec, rtol):
        _, i1 = cg(op.matvec, b1, s.u_rate, preconditioner=prec, rtol=rtol, maxiter=2000)
        _, i0 = cg(op.matvec, b0, s.u_0, preconditioner=prec, rtol=rtol, maxiter=2000)
        return i1.iterations + i0.iterations

    rtol = float(params.cg_rtol)

    @jax.jit
    def iterations(s, s_start, g_start):
        op, b1, b0 = ops(s)
        precs = (build_preconditioner(op, "block_jacobi"), P.cluster_block_jacobi(op, 2),
                 P.cluster_block_jacobi(op, 2, grouping=g_start), P.cluster_block_jacobi(ops(s_start)[0], 2))
        return jnp.stack([two_solves(op, b1, b0, s, pc, rtol) for pc in precs])

    op0 = jax.jit(lambda s: ops(s)[0])(state)
    g_start = jax.jit(lambda o: P.cluster_grouping(o, 2))(op0)
    step = jitted_step(model)
    print(f"iterations (both solves, rtol {rtol:g}) every {args.every} steps: "
          "block-Jacobi | clusters now | grouping from step 0 | whole preconditioner from step 0")
    s = state
    for k in range(args.steps + 1):
        if k % args.every == 0:
            print(f"  step {k:4d}: " + " | ".join(f"{int(v):4d}" for v in np.asarray(iterations(s, state, g_start))),
                  flush=True)
        s, _ = step(s, params)

    op, b1, b0 = jax.jit(ops)(state)
    r = jnp.ones((n, 3))
    print("set-up + one application, ms (median):")
    for name, fn in (("block-Jacobi", lambda o, g: build_preconditioner(o, "block_jacobi")(r)),
                     ("grouping, clusters", lambda o, g: P.cluster_grouping(o, 2)),
                     ("clusters, grouping given", lambda o, g: P.cluster_block_jacobi(o, 2, grouping=g)(r)),
                     ("pairs, grouping given", lambda o, g: P.cluster_block_jacobi(o, 1, grouping=g)(r))):
        f = jax.jit(fn)
        g = g_start if "clusters" in name else jax.jit(lambda o: P.cluster_grouping(o, 1))(op)
        jax.block_until_ready(f(op, g))
        print(f"  {name:26s} {1e3 * median_time(lambda: f(op, g), args.repeats):6.2f}")
    g1 = jax.jit(lambda o: P.cluster_grouping(o, 1))(op)
    print("both solves incl. set-up (grouping given), ms (median) and iterations:")
    for rt in (1e-4, 1e-3, 1e-8):
        row = []
        for name, lv, g in (("block-Jacobi", 0, None), ("pairs", 1, g1), ("clusters", 2, g_start)):
            def full(op, b1, b0, s, g, lv=lv, rt=rt):
                pc = build_preconditioner(op, "block_jacobi") if lv == 0 else P.cluster_block_jacobi(op, lv, grouping=g)
                return two_solves(op, b1, b0, s, pc, rt)
            f = jax.jit(full)
            it = int(f(op, b1, b0, state, g))
            row.append(f"{name} {1e3 * median_time(lambda: f(op, b1, b0, state, g), args.repeats):6.2f} ({it})")
        print(f"  rtol {rt:g}: " + " | ".join(row))


if __name__ == "__main__":
    main()
