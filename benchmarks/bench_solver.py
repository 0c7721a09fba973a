"""Resistance matvec and mobility solve: time, CG iterations, float32 error, vs scipy sparse direct.

    python benchmarks/bench_solver.py [--n 1000 4000 8000] [--phi 0.70 0.76 0.80 0.82] [--repeats 5]
    python benchmarks/bench_solver.py --skips      # what each "skip" of the force model saves
    python benchmarks/bench_solver.py --ensemble   # vmap over 8 φ vs a sequential loop

Scene: log-normal preset packing at φ, radii swollen by 0.5 % (so contacts and
dashpots exist), strain 0.3, LF-DEM default force model. Right-hand side:
rate-proportional strain forcing plus repulsion. Times are medians of
``repeats`` calls after a compile call; "warm" starts CG from the solution of
a 1e-3-perturbed operator (δ → 1.001 δ), as a time step would.
"""

from __future__ import annotations

import os
import statistics
import time

import jax
import jax.numpy as jnp
import numpy as np

import jaxsusp  # noqa: F401
from _timing import median_time
from jaxsusp import neighbours as nb
from jaxsusp import sizes
from jaxsusp.contact import contact_forces
from jaxsusp.geometry import pair_geometry
from jaxsusp.mobility import solve_velocities
from jaxsusp.model import ForceModel, ForceParams
from jaxsusp.packing import random_packing
from jaxsusp.repulsion import repulsive_forces
from jaxsusp.resistance import resistance_operator, strain_forcing


def _scene(n, phi, seed=0):
    rad = sizes.preset("lognormal-0.448", n, seed) * 1.005
    pos, box = random_packing(rad / 1.005, phi, seed)
    box = box.with_strain(0.3)
    spec, nl = nb.allocate(pos, rad, box, h_cut=0.5, skin=0.2)
    return jnp.asarray(pos), jnp.asarray(rad), box, nl


def _system(model, params, x, rad, box, nl, dtype):
    x, rad = x.astype(dtype), rad.astype(dtype)
    params = jax.tree.map(lambda v: jnp.asarray(v, dtype), params)
    box = jax.tree.map(lambda v: jnp.asarray(v, dtype), box)
    geom = pair_geometry(x, rad, box, nl)
    op = resistance_operator(model, params, geom, rad)
    n = x.shape[0]
    rhs = strain_forcing(model, params, geom, n) + repulsive_forces(model, params, geom, n).force
    return op, rhs


def solver_table(ns, phis, repeats):
    model, params = ForceModel(), ForceParams()
    print(f"{'N':>6}{'phi':>6}{'pairs':>7}{'matvec ms':>11}{'it cold':>8}{'ms cold':>9}{'it warm':>8}{'ms warm':>9}"
          f"{'f32 it':>7}{'f32 err':>9}{'spsolve ms':>11}")
    for n in ns:
        for phi in phis:
            x, rad, box, nl = _scene(n, phi)
            build = jax.jit(lambda p, dt=jnp.float64: _system(model, p, x, rad, box, nl, dt))
            op, rhs = build(params)
            u = jax.random.normal(jax.random.PRNGKey(0), rhs.shape)
            mv = jax.jit(lambda o, v: o.matvec(v))
            t_mv = median_time(lambda: mv(op, u), repeats * 4)
            solve = jax.jit(lambda o, b, x0: solve_velocities(o, b, x0, rtol=1e-10))
            sol, info = solve(op, rhs, jnp.zeros_like(rhs))
            t_cold = median_time(lambda: solve(op, rhs, jnp.zeros_like(rhs)), repeats)
            op2, rhs2 = build(params._replace(delta=params.delta * 1.001))
            _, info_w = solve(op2, rhs2, sol)
            t_warm = median_time(lambda: solve(op2, rhs2, sol), repeats)
            op32, rhs32 = _system(model, params, x, rad, box, nl, jnp.float32)
            solve32 = jax.jit(lambda o, b: solve_velocities(o, b, rtol=1e-6))
            sol32, info32 = solve32(op32, rhs32)
            err32 = float(jnp.linalg.norm(sol32.astype(jnp.float64) - sol) / jnp.linalg.norm(sol))
            t_sp = float("nan")
            if n <= 4000:
                import scipy.sparse as sps
                import scipy.sparse.linalg as spla

                a = sps.csc_matrix(op.dense()) if n <= 2000 else None
                if a is not None:
                    b = np.asarray(rhs).ravel()
                    ts = []
                    for _ in range(max(1, repeats // 2)):
                        t = time.perf_counter()
                        spla.spsolve(a, b)
                        ts.append(time.perf_counter() - t)
                    t_sp = statistics.median(ts)
            print(f"{n:>6}{phi:>6.2f}{int(nl.count):>7}{1e3 * t_mv:>11.3f}{int(info.iterations):>8}{1e3 * t_cold:>9.1f}"
                  f"{int(info_w.iterations):>8}{1e3 * t_warm:>9.1f}{int(info32.iterations):>7}{err32:>9.1e}{1e3 * t_sp:>11.1f}",
                  flush=True)


def skips_table(n, phi, repeats):
    """Time of the force kernels + operator assembly (and of the whole evaluation with the solve)
    per model variant: a term that is switched off is not traced."""
    x, rad, box, nl = _scene(n, phi)
    params = ForceParams()
    variants = {
        "full (LF-DEM default)": ForceModel(),
        "mu = 0 (no tangential springs)": ForceModel(friction=False),
        "F0 = 0 (no repulsion)": ForceModel(repulsion=False),
        "squeeze-only lubrication": ForceModel(lubrication="normal"),
        "no contacts (lubrication only)": ForceModel(contacts=False, friction=False),
    }
    print(f"{'variant':<34}{'kernels ms':>11}{'ratio':>7}{'with solve ms':>14}{'ratio':>7}")
    base = None
    for name, model in variants.items():

        def kernels(x, model=model):
            geom = pair_geometry(x, rad, box, nl)
            op = resistance_operator(model, params, geom, rad)
            rhs = strain_forcing(model, params, geom, n)
            if model.repulsion:
                rhs = rhs + repulsive_forces(model, params, geom, n).force
            if model.contacts:
                rhs = rhs + contact_forces(model, params, geom, jnp.zeros(nl.i.shape), n).force
            return op, rhs

        k = jax.jit(lambda x, kernels=kernels: jax.tree.leaves(kernels(x)))
        full = jax.jit(lambda x, kernels=kernels: solve_velocities(*kernels(x), rtol=1e-8)[0])
        t_k = median_time(lambda: k(x), repeats * 4)
        t_f = median_time(lambda: full(x), repeats)
        base = base or (t_k, t_f)
        print(f"{name:<34}{1e3 * t_k:>11.2f}{t_k / base[0]:>7.2f}{1e3 * t_f:>14.1f}{t_f / base[1]:>7.2f}", flush=True)


def ensemble_table(n, repeats):
    phis = [0.70, 0.72, 0.74, 0.76, 0.77, 0.78, 0.79, 0.80]
    model, params = ForceModel(), ForceParams()
    systems = [_scene(n, phi, seed=k) for k, phi in enumerate(phis)]
    cap = max(int(s[3].i.shape[0]) for s in systems)

    def pad(nl):
        extra = cap - nl.i.shape[0]
        return nl._replace(i=jnp.pad(nl.i, (0, extra), constant_values=n), j=jnp.pad(nl.j, (0, extra), constant_values=n))

    xs = jnp.stack([s[0] for s in systems])
    rads = jnp.stack([s[1] for s in systems])
    boxes = jax.tree.map(lambda *v: jnp.stack([jnp.asarray(a) for a in v]), *[s[2] for s in systems])
    nls = jax.tree.map(lambda *v: jnp.stack(v), *[pad(s[3]) for s in systems])

    def one(x, rad, box, nl):
        geom = pair_geometry(x, rad, box, nl)
        op = resistance_operator(model, params, geom, rad)
        rhs = strain_forcing(model, params, geom, n)
        u, info = solve_velocities(op, rhs, rtol=1e-10)
        return u, info.iterations

    vm = jax.jit(jax.vmap(one))
    single = jax.jit(one)
    t_vmap = median_time(lambda: vm(xs, rads, boxes, nls), repeats)

    def loop():
        return [single(xs[k], rads[k], jax.tree.map(lambda v: v[k], boxes), jax.tree.map(lambda v: v[k], nls)) for k in range(8)]

    t_loop = median_time(loop, repeats)
    its = [int(r[1]) for r in loop()]
    print(f"# 8 members, N = {n}, phi = {phis[0]}..{phis[-1]}, CG iterations per member {its}")
    print(f"{'strategy':<12}{'ms / solve of all 8':>22}")
    print(f"{'vmap':<12}{1e3 * t_vmap:>22.1f}")
    print(f"{'sequential':<12}{1e3 * t_loop:>22.1f}")
    print(f"ratio vmap/sequential = {t_vmap / t_loop:.2f}")


def main():
    from jaxsusp.config import scene_flags, script_parser
    ap = script_parser(__doc__, scene_flags(n=[1000, 4000, 8000], phi=[0.7, 0.76, 0.8, 0.82], many=('n', 'phi')))
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--skips", action="store_true")
    ap.add_argument("--ensemble", action="store_true")
    args = ap.parse_args()
    print(f"# jax {jax.__version__} on {jax.default_backend()}, {os.cpu_count()} cores")
    if args.skips:
        skips_table(args.n[0], args.phi[0], args.repeats)
    elif args.ensemble:
        ensemble_table(args.n[0], args.repeats)
    else:
        solver_table(args.n, args.phi, args.repeats)


if __name__ == "__main__":
    main()
