"""Time random_packing: N = 1000 and 8000 at φ = 0.80 (and others on request).

    python benchmarks/bench_packing.py [--n 1000 8000] [--phi 0.80] [--repeats 3]

Prints one row per (preset, N, φ): cold time (first call, includes JIT
compilation), median warm time over the repeats (new seed each, same shapes
hit the compile cache where capacities match), FIRE iterations, neighbour
rebuilds and the achieved max overlap / min radius.
"""

from __future__ import annotations

import os
import platform
import statistics
import time

import jax

import jaxsusp  # noqa: F401  (enables float64)
from jaxsusp import sizes
from jaxsusp.packing import pack


def main() -> None:
    from jaxsusp.config import scene_flags, script_parser
    ap = script_parser(__doc__, scene_flags(n=[1000, 8000], phi=[0.8], many=('n', 'phi')))
    ap.add_argument("--presets", nargs="+", default=["bidisperse-normal-0.2", "normal-0.48", "lognormal-0.448"])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print(f"# jax {jax.__version__} on {jax.default_backend()}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, float64")
    print(f"{'preset':<24}{'N':>6}{'phi':>6}{'cold s':>9}{'warm s (med)':>14}{'iters':>8}{'rebuilds':>9}{'max ovl':>10}")
    for preset in args.presets:
        for n in args.n:
            for phi in args.phi:
                radii = sizes.preset(preset, n, seed=0)
                t = time.perf_counter()
                res = pack(radii, phi, seed=0)
                cold = time.perf_counter() - t
                warm, iters, rebuilds, ovl = [], [], [], []
                for seed in range(1, args.repeats + 1):
                    t = time.perf_counter()
                    r = pack(radii, phi, seed=seed)
                    warm.append(time.perf_counter() - t)
                    iters.append(r.n_iterations)
                    rebuilds.append(r.n_rebuilds)
                    ovl.append(r.max_overlap_ratio)
                print(f"{preset:<24}{n:>6}{phi:>6.2f}{cold:>9.2f}{statistics.median(warm):>14.2f}"
                      f"{int(statistics.median(iters)):>8}{int(statistics.median(rebuilds)):>9}{max(ovl + [res.max_overlap_ratio]):>10.2e}",
                      flush=True)


if __name__ == "__main__":
    main()
