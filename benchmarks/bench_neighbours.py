"""Neighbour-list build time: cell list vs O(N²) search, in a sheared box.

    python benchmarks/bench_neighbours.py [--n 1000 2000 8000] [--repeats 20]

Median of ``repeats`` jitted builds (after a warm-up/compile call) on a packing
at φ = 0.80 of the log-normal preset, h_cut = 0.5, skin = 0.3, strain 0.3.
The O(N²) search is skipped above N = 4000 (memory).
"""

from __future__ import annotations

import os

import jax
import jax.numpy as jnp

import jaxsusp  # noqa: F401
from _timing import median_time
from jaxsusp import neighbours as nb
from jaxsusp import sizes
from jaxsusp.packing import random_packing


def main() -> None:
    from jaxsusp.config import scene_flags, script_parser
    ap = script_parser(__doc__, scene_flags(n=[1000, 2000, 8000], many=('n',)))
    ap.add_argument("--repeats", type=int, default=20)
    args = ap.parse_args()
    print(f"# jax {jax.__version__} on {jax.default_backend()}, {os.cpu_count()} cores, float64")
    print(f"{'N':>6}{'pairs':>8}{'cell ms':>10}{'brute ms':>10}{'ratio':>8}")
    for n in args.n:
        radii = sizes.preset("lognormal-0.448", n, seed=0)
        pos, box = random_packing(radii, 0.80, seed=0)
        box = box.with_strain(0.3)
        x, a = jnp.asarray(pos), jnp.asarray(radii)
        spec, nl = nb.allocate(pos, radii, box, h_cut=0.5, skin=0.3, method="cell")
        t_cell = median_time(lambda: nb.build(spec, x, a, box), args.repeats)
        t_brute = float("nan")
        if n <= 4000:
            sb, _ = nb.allocate(pos, radii, box, h_cut=0.5, skin=0.3, method="brute")
            t_brute = median_time(lambda: nb.build(sb, x, a, box), max(3, args.repeats // 4))
        print(f"{n:>6}{int(nl.count):>8}{1e3 * t_cell:>10.2f}{1e3 * t_brute:>10.2f}{t_brute / t_cell:>8.1f}", flush=True)


if __name__ == "__main__":
    main()
