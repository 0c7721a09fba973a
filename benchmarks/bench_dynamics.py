"""Wall time per step and per unit strain of stress-controlled shear (paper's mode).

    python benchmarks/bench_dynamics.py [--n 1000] [--phi 0.76 0.78] [--sigma 100] [--steps 200]
                                        [--disp-max 1e-3] [--cg-rtol 1e-8]

Scene: bidisperse twin of the α = 0.133 normal row, μ = 0.5, k_n = 2000, LF-DEM
defaults (forward Euler, disp_max 1e-3). The packing is first sheared for
``--warmup`` steps so that contacts exist; then ``--steps`` steps are timed in
chunks of 50 (median chunk time). Steps per unit strain come from the strain
advanced in the timed steps (an early-strain estimate: it grows as the
contact network builds up).
"""

from __future__ import annotations

import os
import statistics
import time

import jax
import numpy as np

import jaxsusp  # noqa: F401
from jaxsusp import neighbours as nb
from jaxsusp.dynamics import init_state, run_chunk
from jaxsusp.packing import pack
from jaxsusp.scene import Scene


def main():
    from jaxsusp.config import scene_flags, script_parser
    ap = script_parser(__doc__, scene_flags(n=1000, phi=[0.76, 0.78], sigma=100.0, disp_max=0.001, cg_rtol=1e-08, many=('phi',)))
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--warmup", type=int, default=300)
    args = ap.parse_args()
    print(f"# jax {jax.__version__} on {jax.default_backend()}, {os.cpu_count()} cores, float64, "
          f"disp_max {args.disp_max:g}, cg_rtol {args.cg_rtol:g}")
    print(f"{'N':>6}{'phi':>6}{'ms/step':>9}{'CG it/step':>11}{'steps/strain':>13}{'s/strain':>10}{'contacts':>9}")
    chunk = 50
    for phi in args.phi:
        sc = Scene(n=args.n, phi=phi, sigma=args.sigma, sizes="bidisperse-normal-0.2", disp_max=args.disp_max,
                   cg_rtol=args.cg_rtol)
        radii = sc.particle_radii()
        res = pack(radii, phi, seed=0)
        spec, nl = nb.allocate(res.positions, radii, res.box, h_cut=sc.h_cut, skin=sc.skin)
        model, params = sc.dynamics(spec)
        state = init_state(res.positions, radii, res.box, spec, nl)
        for _ in range(max(1, args.warmup // chunk)):
            state, rec = run_chunk(model, state, params, chunk)
        times, its, strains, steps = [], [], [], 0
        for _ in range(max(1, args.steps // chunk)):
            s0 = float(state.box.strain)
            t = time.perf_counter()
            state, rec = run_chunk(model, state, params, chunk)
            jax.block_until_ready(state.positions)
            times.append((time.perf_counter() - t) / chunk)
            strains.append(float(state.box.strain) - s0)
            its.append(float(np.mean(rec.cg_iterations)))
            steps += chunk
        ms = 1e3 * statistics.median(times)
        sps = steps / sum(strains)
        print(f"{args.n:>6}{phi:>6.2f}{ms:>9.2f}{statistics.median(its):>11.0f}{sps:>13.0f}{ms * sps / 1e3:>10.0f}"
              f"{int(rec.n_contacts[-1]):>9}", flush=True)


if __name__ == "__main__":
    main()
