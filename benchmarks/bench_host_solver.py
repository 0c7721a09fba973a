"""Whole steps with the default JAX solver against the compiled host solver (``solver="numba"``), side by side.

    python benchmarks/bench_host_solver.py RUN.h5 [RUN2.h5 ...] [--steps 200] [--repeats 3] [--cg-rtol R ...]

Each RUN.h5 is any jaxsusp run file (its checkpoint is the state stepped: e.g. a campaign point or
``scripts/steady_speed.py``'s file). For each file and CG tolerance the two solvers advance the same
state by ``--steps`` jitted steps, alternately (JAX, host, JAX, host, …) ``--repeats`` times; printed are
the medians of ms per step, the ratio, and the mean CG iterations per step of each (the two trajectories
part by rounding, so the iteration counts differ a little). For one core: ``taskset -c 0 env
XLA_FLAGS="--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1" python ...``; the ratio is
only meaningful when both columns come from the same run under the same load.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

import jax
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import jaxsusp  # noqa: F401,E402
from jaxsusp.dynamics import run_chunk  # noqa: E402
from profile_step import load  # noqa: E402  (a run file's scene and checkpointed state)


def time_steps(model, params, state, steps):
    jax.block_until_ready(run_chunk(model, state, params, 5))  # compile
    t = time.perf_counter()
    new, rec = run_chunk(model, state, params, steps)
    jax.block_until_ready(new)
    dt = time.perf_counter() - t
    return 1e3 * dt / steps, float(np.mean(np.asarray(rec.cg_iterations)))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="+")
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cg-rtol", type=float, nargs="*", default=None)
    args = ap.parse_args(argv)
    print("| state | N | cg_rtol | JAX ms / step | host ms / step | ratio | CG it / step (JAX / host) |")
    print("|---|---|---|---|---|---|---|")
    for path in args.files:
        scene, state, spec = load(path)
        for rtol in args.cg_rtol or [scene.cg_rtol]:
            model, params = scene.dynamics(spec)
            params = params._replace(cg_rtol=rtol)
            host = replace(model, solver="numba")
            tj, th, ij, ih = [], [], [], []
            for _ in range(args.repeats):
                a, b = time_steps(model, params, state, args.steps)
                c, d = time_steps(host, params, state, args.steps)
                tj.append(a), ij.append(b), th.append(c), ih.append(d)
            mj, mh = statistics.median(tj), statistics.median(th)
            print(f"| {Path(path).name} | {scene.n} | {rtol:g} | {mj:.2f} | {mh:.2f} | {mj / mh:.2f} | "
                  f"{np.mean(ij):.1f} / {np.mean(ih):.1f} |", flush=True)


if __name__ == "__main__":
    main()
