"""Cost versus N: ms per step, CG iterations, strain per step and peak memory for N = 1000 … 8000.

    python benchmarks/bench_scaling.py [--n 1000 2000 4000 8000] [--warmup 300] [--steps 150]
        [--variants sequential/block_jacobi numba/clusters ...] [--top-pads 0 268435456]

Scene as ``gpu_suite.py`` (``_timing.single``) (bidisperse twin of α = 0.133, φ = 0.78, σ = 100, fast setting). Each N runs
in its own process (so its peak resident memory is its own), is sheared ``--warmup`` steps and timed
over ``--steps`` (median of 3 blocks); each ``--variants`` entry (``solver/preconditioner``; solver ``host``: ``engine="host"``) in turn at
each N, so that their ratios are side by side. Fitted exponent: least squares of log(ms/step) on log N. The
strain per step is early-strain (the steady state takes more steps per strain, at every N alike).
``--top-pads`` runs every (N, variant) once per value of ``JAXSUSP_MALLOC_TOP_PAD`` (bytes; 0 = glibc's
default; jaxsusp's own default is 256 MiB, ``jaxsusp._heap``), side by side.
For one core: ``taskset -c 1 env XLA_FLAGS="--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def one(n, warmup, steps, solver="sequential", preconditioner="block_jacobi"):
    import resource

    sys.path.insert(0, str(HERE))
    from _timing import single

    ns = argparse.Namespace(warmup=warmup, steps=steps)
    ms, it, dg = single(n, solver, ns, preconditioner)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # MiB (Linux: KiB)
    print(json.dumps({"n": n, "variant": f"{solver}/{preconditioner}", "ms": ms, "it": it, "dstrain": dg,
                      "rss_mib": rss}))


def main(argv=None):
    from jaxsusp.config import scene_flags, script_parser
    ap = script_parser(__doc__, scene_flags(n=[1000, 2000, 4000, 8000], many=('n',)))
    ap.add_argument("--warmup", type=int, default=300)
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--variants", nargs="+", default=["sequential/block_jacobi"])
    ap.add_argument("--top-pads", nargs="+", default=None, help="JAXSUSP_MALLOC_TOP_PAD values to compare")
    ap.add_argument("--one", type=int, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.one:
        one(args.one, args.warmup, args.steps, *args.variants[0].split("/"))
        return 0
    import numpy as np

    rows = []
    pads = args.top_pads or [None]
    for n in args.n:
        for v in args.variants:
            for pad in pads:
                env = dict(os.environ) if pad is None else dict(os.environ, JAXSUSP_MALLOC_TOP_PAD=str(pad))
                out = subprocess.run([sys.executable, __file__, "--one", str(n), "--warmup", str(args.warmup),
                                      "--steps", str(args.steps), "--variants", v], capture_output=True, text=True,
                                     env=env)
                line = [ln for ln in out.stdout.splitlines() if ln.startswith("{")]
                if not line:
                    print(out.stderr[-2000:])
                    raise SystemExit(f"N = {n} ({v}) failed")
                row = json.loads(line[-1])
                if pad is not None:
                    row["variant"] += f", pad {int(pad) >> 20} MiB"
                rows.append(row)
                print(json.dumps(row), flush=True)
    print("| variant | N | ms / step | CG it / step | strain / step (early) | s / strain (early) | peak RSS MiB | "
          "KiB / particle |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['variant']} | {r['n']} | {r['ms']:.2f} | {r['it']:.0f} | {r['dstrain']:.2e} | "
              f"{1e-3 * r['ms'] / r['dstrain']:.0f} | {r['rss_mib']:.0f} | {1024 * r['rss_mib'] / r['n']:.0f} |")
    for v in dict.fromkeys(r["variant"] for r in rows):
        sub = [r for r in rows if r["variant"] == v]
        if len(sub) < 2:
            continue
        n = np.array([r["n"] for r in sub], float)
        t = np.array([r["ms"] for r in sub])
        p = np.polyfit(np.log(n), np.log(t), 1)
        big, small = sub[int(np.argmax(n))], sub[int(np.argmin(n))]
        print(f"{v}: fitted exponent (ms/step ~ N^x): x = {p[0]:.3f}; memory growth between N = {small['n']} and "
              f"{big['n']}: {1024 * (big['rss_mib'] - small['rss_mib']) / (big['n'] - small['n']):.1f} KiB per particle")
    return 0


if __name__ == "__main__":
    sys.exit(main())
