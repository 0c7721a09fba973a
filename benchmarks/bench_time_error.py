"""Time vs error: time-step rule, CG tolerance and precision against a converged reference.

    python benchmarks/bench_time_error.py --n 200 --phi 0.76 --sigma 100 --pre 0.3 --window 0.05

From one pre-sheared state (``--pre`` strain at the defaults, so that the contact network exists) every
variant integrates the same strain window ``--window``. Error = |η_w − η_ref|/η_ref with
η_w = σ/(η₀⟨γ̇⟩_t) over the window (what a steady average is built from), and the relative error of the
window-mean contact number Z. Reference: disp_max = 1.25e-4, cg_rtol = 1e-12, float64. The trajectories
are chaotic: over a long window the error stops converging at the divergence level (printed with the
reference's own halving, "ref/2"), which is the floor below which no integrator can gain.
"""

from __future__ import annotations

import os
import time

import jax
import jax.numpy as jnp
import numpy as np

import jaxsusp  # noqa: F401
from jaxsusp import neighbours as nb
from jaxsusp.dynamics import ETA0, init_state, run_chunk
from jaxsusp.packing import pack
from jaxsusp.scene import Scene


def integrate(model, state, params, window, chunk):
    s0 = float(state.box.strain)
    recs = []
    steps = 0
    t = time.perf_counter()
    while float(state.box.strain) < s0 + window:
        state, rec = run_chunk(model, state, params, chunk)
        recs.append(jax.tree.map(np.asarray, rec))
        steps += chunk
    wall = time.perf_counter() - t
    rec = jax.tree.map(lambda *x: np.concatenate(x), *recs)
    keep = rec.strain < s0 + window
    dt = rec.dt[keep].astype(float)
    gdot = float(np.sum(rec.shear_rate[keep] * dt) / np.sum(dt))
    sig = float(np.sum(rec.sigma_xy[keep] * dt) / np.sum(dt))
    z = float(np.mean(rec.n_contacts[keep]))
    return dict(eta=sig / (float(ETA0) * gdot), z=z, steps=int(keep.sum()), wall=wall * keep.sum() / steps,
                its=float(np.mean(rec.cg_iterations[keep])), errors=int(np.bitwise_or.reduce(rec.errors)))


def main():
    from jaxsusp.config import scene_flags, script_parser
    ap = script_parser(__doc__, scene_flags(n=200, phi=0.76, sigma=100.0))
    ap.add_argument("--pre", type=float, default=0.3)
    ap.add_argument("--window", type=float, default=0.05)
    ap.add_argument("--chunk", type=int, default=50)
    args = ap.parse_args()
    print(f"# jax {jax.__version__} on {jax.default_backend()}, {os.cpu_count()} cores; N = {args.n}, "
          f"phi = {args.phi}, sigma = {args.sigma}, pre-shear {args.pre}, window {args.window}", flush=True)
    sc = Scene(n=args.n, phi=args.phi, sigma=args.sigma, sizes="bidisperse-normal-0.2")
    radii = sc.particle_radii()
    res = pack(radii, args.phi, seed=0)
    spec, nl = nb.allocate(res.positions, radii, res.box, h_cut=sc.h_cut, skin=sc.skin)
    spec = spec.__class__(**{**spec.__dict__, "capacity": nb.capacity_bucket(1.5 * spec.capacity)})
    _, nl = nb.rebuild(spec, jnp.asarray(res.positions), jnp.asarray(radii), res.box)
    model, params = sc.dynamics(spec)
    params = jax.tree.map(lambda v: jnp.asarray(v, jnp.float64), params)
    state = init_state(res.positions, radii, res.box, spec, nl)
    t = time.perf_counter()
    while float(state.box.strain) < args.pre:
        state, _ = run_chunk(model, state, params, args.chunk)
    print(f"# pre-shear: {time.perf_counter() - t:.0f} s, strain {float(state.box.strain):.3f}", flush=True)

    def variant(disp, rtol, precision="float64"):
        p = params._replace(disp_max=jnp.asarray(disp), cg_rtol=jnp.asarray(rtol))
        st = state
        if precision == "float32":
            st = jax.tree.map(lambda x: x.astype(jnp.float32) if x.dtype == jnp.float64 else x, state)
            p = jax.tree.map(lambda v: jnp.asarray(v, jnp.float32), p)
        integrate(model, st, p, 1e-9, args.chunk)  # compile
        return integrate(model, st, p, args.window, args.chunk)

    ref = variant(1.25e-4, 1e-12)
    rows = [("ref/2: disp 6.25e-5", 6.25e-5, 1e-12, "float64")]
    rows += [(f"disp {d:g}", d, 1e-8, "float64") for d in (4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4)]
    rows += [(f"disp 1e-3, cg {r:g}", 1e-3, r, "float64") for r in (1e-3, 1e-4, 1e-5, 1e-6, 1e-10)]
    rows += [(f"disp {d:g}, cg 1e-6", d, 1e-6, "float64") for d in (2e-3,)]
    rows += [("disp 1e-3, float32 (cg 2e-6)", 1e-3, 2e-6, "float32")]
    print(f"reference: eta_w = {ref['eta']:.5g}, Z = {ref['z']:.4g}, {ref['steps']} steps, {ref['wall']:.1f} s")
    print(f"{'variant':<30}{'steps':>7}{'s':>8}{'CG it/step':>11}{'|d eta|/eta':>13}{'|d Z|/Z':>10}{'errors':>8}")
    for name, d, r, prec in rows:
        v = variant(d, r, prec)
        print(f"{name:<30}{v['steps']:>7}{v['wall']:>8.1f}{v['its']:>11.0f}{abs(v['eta'] / ref['eta'] - 1):>13.2e}"
              f"{abs(v['z'] / ref['z'] - 1):>10.2e}{v['errors']:>8}", flush=True)


if __name__ == "__main__":
    main()
