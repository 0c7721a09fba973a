"""Whole steps with the default JAX solver against the compiled host solver (``solver="numba"``), side by side.

    python benchmarks/bench_host_solver.py RUN.h5 [RUN2.h5 ...] [--steps 200] [--repeats 3] [--cg-rtol R ...]
        [--variants sequential/block_jacobi numba/block_jacobi numba/clusters ...]

Each RUN.h5 is any jaxsusp run file (its checkpoint is the state stepped: e.g. a campaign point or
``scripts/steady_speed.py``'s file). For each file and CG tolerance the two solvers advance the same
state by ``--steps`` jitted steps, alternately (JAX, host, JAX, host, …) ``--repeats`` times; printed are
the medians of ms per step, the ratio, and the mean CG iterations per step of each (the two trajectories
part by rounding, so the iteration counts differ a little). ``--variants`` (``solver/preconditioner``)
times other combinations the same way, each against the first (e.g. the host solver with the cluster
preconditioner; solver ``host``: the whole step on the host, ``engine="host"``). For one core: ``taskset -c 0 env
XLA_FLAGS="--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1" python ...``; the ratio is
only meaningful when both columns come from the same run under the same load.
"""

from __future__ import annotations

import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

import jax
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import jaxsusp  # noqa: F401,E402
from jaxsusp.engines import run_chunk  # noqa: E402
from _timing import load  # noqa: E402  (a run file's scene and checkpointed state)


def time_steps(model, params, state, steps):
    jax.block_until_ready(run_chunk(model, state, params, 5))  # compile
    t = time.perf_counter()
    new, rec = run_chunk(model, state, params, steps)
    jax.block_until_ready(new)
    dt = time.perf_counter() - t
    return 1e3 * dt / steps, float(np.mean(np.asarray(rec.cg_iterations)))


def main(argv=None):
    from jaxsusp.config import script_parser
    ap = script_parser(__doc__, [])
    ap.add_argument("files", nargs="+")
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cg-rtol", type=float, nargs="*", default=None)
    ap.add_argument("--variants", nargs="*", default=["sequential/block_jacobi", "numba/block_jacobi"],
                    help="solver/preconditioner combinations; ratios against the first")
    args = ap.parse_args(argv)
    variants = [tuple(v.split("/")) for v in args.variants]
    names = [f"{s} / {p}" for s, p in variants]
    print("| state | N | cg_rtol | " + " | ".join(f"{v} ms / step" for v in names)
          + " | " + " | ".join(f"ratio {v}" for v in names[1:]) + " | CG it / step (" + " / ".join(names) + ") |")
    print("|---" * (3 + 2 * len(names)) + "|")
    for path in args.files:
        scene, state, spec = load(path)
        for rtol in args.cg_rtol or [scene.cg_rtol]:
            model, params = scene.dynamics(spec)
            params = params._replace(cg_rtol=rtol)
            models = [replace(model, solver="numba", preconditioner=p, engine="host") if s == "host"
                      else replace(model, solver=s, preconditioner=p, engine="jax") for s, p in variants]
            times = [[] for _ in models]
            iters = [[] for _ in models]
            for _ in range(args.repeats):
                for k, m in enumerate(models):  # alternating: same load for every variant
                    t, it = time_steps(m, params, state, args.steps)
                    times[k].append(t), iters[k].append(it)
            med = [statistics.median(t) for t in times]
            print(f"| {Path(path).name} | {scene.n} | {rtol:g} | " + " | ".join(f"{t:.2f}" for t in med) + " | "
                  + " | ".join(f"{med[0] / t:.2f}" for t in med[1:]) + " | "
                  + " / ".join(f"{np.mean(i):.1f}" for i in iters) + " |", flush=True)

if __name__ == "__main__":
    main()
