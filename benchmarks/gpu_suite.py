"""One prepared GPU benchmark: single systems N = 1000-8000 and vmapped ensembles of 8-64 members of N = 1000.

    python benchmarks/gpu_suite.py                 # on a CUDA machine: the full table, < 8 minutes
    python benchmarks/gpu_suite.py --tiny          # CPU smoke test (CI): N = 64, ensembles of 2

Scene: bidisperse twin of the α = 0.133 row, φ = 0.78 (ensembles: φ spread over 0.74-0.80), σ = 100,
k_n = 2000, μ = 0.5, float64, the fast step setting (disp_max 2e-3, CG rtol 1e-4). Each system is packed,
sheared ``--warmup`` steps (contacts form), then ``--steps`` steps are timed (median of 3 blocks).
Reported: ms per step, CG iterations per step, member-steps per second and, from the measured strain
per step, strain units per hour (early-strain figure: the steady state takes ~1.5-2× more steps per
strain). Single systems are timed with two sequential CGs, one fused two-RHS CG, and the cluster
preconditioner (``Scene(preconditioner="clusters")``).
A time budget (``--budget``, default 420 s) skips the rest of the table, saying so, rather than overrun.
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import jaxsusp  # noqa: E402,F401
from _timing import median_blocks, prepare, single  # noqa: E402
from jaxsusp import Scene  # noqa: E402
from jaxsusp import neighbours as nb  # noqa: E402
from jaxsusp.ensemble import members_chunk  # noqa: E402
from jaxsusp.state import stack_trees  # noqa: E402


def ensemble(m, args, n=1000):
    phis = np.linspace(0.74, 0.80, m)
    scenes = [Scene(n=n, phi=float(p), sizes="bidisperse-normal-0.2", sigma=100, kn=2000, seed=k, disp_max=2e-3,
                    cg_rtol=1e-4) for k, p in enumerate(phis)]
    st0, spec = prepare(scenes[-1])
    spec = replace(spec, capacity=nb.capacity_bucket(1.4 * spec.capacity), cell_capacity=spec.cell_capacity + 4)
    states = [prepare(sc, spec)[0] for sc in scenes]
    model, _ = scenes[0].dynamics(spec)
    params = [jax.tree.map(lambda v: jnp.asarray(v, jnp.float64), sc.dynamics(spec)[1]) for sc in scenes]
    bs, bp = stack_trees(states), stack_trees(params)
    active = np.ones(m, bool)
    bs, _ = members_chunk(model, bs, bp, active, args.warmup, 1)
    jax.block_until_ready(bs)
    s0 = np.asarray(bs.box.strain)
    wall, (new, rec) = median_blocks(lambda: members_chunk(model, bs, bp, active, args.steps, 1))
    dstrain = float(np.sum(np.asarray(new.box.strain) - s0))
    it = np.asarray(rec.cg_iterations, float)
    return 1e3 * wall / args.steps, m * args.steps / wall, dstrain / args.steps, it.max(axis=1).sum() / it.mean(axis=1).sum()


def main(argv=None):
    from jaxsusp.config import script_parser
    ap = script_parser(__doc__, [])
    ap.add_argument("--tiny", action="store_true", help="CPU smoke test sizes")
    ap.add_argument("--budget", type=float, default=420.0, help="seconds; the rest of the table is skipped")
    ap.add_argument("--warmup", type=int, default=200)
    ap.add_argument("--steps", type=int, default=100)
    args = ap.parse_args(argv)
    sizes, members, n_ens = [1000, 2000, 4000, 8000], [8, 16, 32, 64], 1000
    if args.tiny:
        sizes, members, n_ens, args.warmup, args.steps = [64], [2], 64, 10, 10
    t0 = time.perf_counter()
    dev = jax.devices()[0]
    print(f"# jax {jax.__version__}, backend {jax.default_backend()}, device {getattr(dev, 'device_kind', dev)}, "
          f"float64, bidisperse-normal-0.2, sigma 100, disp_max 2e-3, cg_rtol 1e-4", flush=True)
    print("| system | solver | ms / step | CG it / step | member-steps / s | strain / h (early) | lockstep |")
    print("|---|---|---|---|---|---|---|", flush=True)
    for n in sizes:
        for solver, prec in (("sequential", "block_jacobi"), ("fused", "block_jacobi"), ("sequential", "clusters")):
            label = solver if prec == "block_jacobi" else f"{solver}, {prec}"
            if time.perf_counter() - t0 > args.budget:
                print(f"| N = {n} | {label} | skipped (budget {args.budget:.0f} s) | | | | |", flush=True)
                continue
            ms, it, dg = single(n, solver, args, prec)
            print(f"| N = {n} | {label} | {ms:.2f} | {it:.0f} | {1e3 / ms:.1f} | {3.6e6 * dg / ms:.1f} | — |", flush=True)
    for m in members:
        if time.perf_counter() - t0 > args.budget:
            print(f"| {m} × {n_ens} (vmap) | sequential | skipped (budget {args.budget:.0f} s) | | | | |", flush=True)
            continue
        ms, msps, dg, lock = ensemble(m, args, n_ens)
        print(f"| {m} × {n_ens} (vmap) | sequential | {ms:.2f} | | {msps:.1f} | {3.6e6 * dg / ms:.1f} (aggregate) | "
              f"{lock:.2f} |", flush=True)
    print(f"# total {time.perf_counter() - t0:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
