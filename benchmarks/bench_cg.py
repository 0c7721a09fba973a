"""CG micro benchmark on a synthetic, resistance-like block-sparse SPD operator.

    python benchmarks/bench_cg.py [--n 1000 4000] [--delta 1e-3] [--repeats 5]

Operator: N discs on a jittered square lattice, pairs to the right, upper and
diagonal neighbours (~4N pairs); per pair three modes (squeeze ∝ 1/(h+δ),
shear ∝ log(1/(h+δ)) coupling translation and rotation, a weak rolling mode),
K_p = B_pᵀ diag(c_p) B_p as precomputed (P, 6, 6) blocks, plus Stokes drag
(6πa, 6πa, 8πa³). Matvec: gather + einsum + segment_sum.

Tables (median wall time of ``repeats`` jitted solves after a compile call):
1. preconditioner none / jacobi / block_jacobi, cold start;
2. warm start from the solution of an operator perturbed by 1e-4..1e-2;
3. float64 vs float32 (block-Jacobi): reported vs true residual, error vs f64;
4. two right-hand sides: cg_multi strategies sequential / unroll / vmap.
Times are for information only (noisy on shared CPUs); nothing is asserted.
"""

from __future__ import annotations

import statistics
import time
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

import jaxsusp  # noqa: F401  (x64)
from jaxsusp import linalg


def make_operator(n, delta, seed=0, perturb=0.0):
    """numpy ingredients (i, j, K (P,6,6), drag (N,3)) of a lubrication-like operator."""
    rng = np.random.default_rng(seed)
    side = int(np.ceil(np.sqrt(n)))
    idx = np.arange(n)
    gx, gy = idx % side, idx // side
    a = rng.uniform(0.5, 0.7, size=n)  # radii
    pairs = []
    for dx, dy in ((1, 0), (0, 1), (1, 1), (-1, 1)):
        ok = (gx + dx >= 0) & (gx + dx < side) & (gy + dy < side)
        jj = (gy + dy) * side + gx + dx
        ok &= jj < n
        pairs.append(np.stack([idx[ok], jj[ok]], axis=1))
    pairs = np.concatenate(pairs)
    i, j = pairs[:, 0], pairs[:, 1]
    p = len(i)
    theta = np.arctan2(gy[j] - gy[i], gx[j] - gx[i]) + rng.normal(0, 0.2, size=p)
    nvec = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    tvec = np.stack([-nvec[:, 1], nvec[:, 0]], axis=1)
    gap = rng.uniform(0.0, 0.5, size=p) ** 2  # many near-contacts
    ai, aj = a[i], a[j]
    # modes acting on (u_i, ω_i, u_j, ω_j) laid out as [ux, uy, w]_i [ux, uy, w]_j
    bmat = np.zeros((p, 3, 6))
    bmat[:, 0, 0:2], bmat[:, 0, 3:5] = -nvec, nvec
    bmat[:, 1, 0:2], bmat[:, 1, 3:5] = -tvec, tvec
    bmat[:, 1, 2], bmat[:, 1, 5] = -ai, -aj
    bmat[:, 2, 2], bmat[:, 2, 5] = ai, -aj
    red = ai * aj / (ai + aj)
    coef = np.stack(
        [
            6 * np.pi * red**2 / (gap + delta),
            np.pi * red * np.log(1.0 / (gap + delta)),
            0.1 * np.pi * red**3 * np.log(1.0 / (gap + delta)),
        ],
        axis=1,
    )
    coef = np.maximum(coef, 1e-3)
    if perturb:
        coef *= 1 + perturb * rng.normal(size=coef.shape)
    k = np.einsum("pki,pk,pkj->pij", bmat, coef, bmat)
    drag = np.stack([6 * np.pi * a, 6 * np.pi * a, 8 * np.pi * a**3], axis=1)
    return dict(i=i, j=j, K=k, drag=drag)


def to_jax(op, dtype):
    return dict(
        i=jnp.asarray(op["i"]),
        j=jnp.asarray(op["j"]),
        K=jnp.asarray(op["K"], dtype),
        drag=jnp.asarray(op["drag"], dtype),
    )


def matvec(op, u):
    n = u.shape[0]
    uij = jnp.concatenate([u[op["i"]], u[op["j"]]], axis=1)
    f = jnp.einsum("pij,pj->pi", op["K"], uij)
    out = jax.ops.segment_sum(f[:, :3], op["i"], num_segments=n)
    out = out + jax.ops.segment_sum(f[:, 3:], op["j"], num_segments=n)
    return out + op["drag"] * u


def preconditioner(op, kind):
    if kind == "none":
        return None
    n = op["drag"].shape[0]
    k = op["K"]
    blocks = jax.ops.segment_sum(k[:, :3, :3], op["i"], num_segments=n)
    blocks = blocks + jax.ops.segment_sum(k[:, 3:, 3:], op["j"], num_segments=n)
    blocks = blocks + jax.vmap(jnp.diag)(op["drag"])
    if kind == "jacobi":
        return linalg.jacobi(jnp.diagonal(blocks, axis1=1, axis2=2))
    return linalg.block_jacobi(blocks)


@partial(jax.jit, static_argnums=(3,))
def solve(op, b, x0, kind, rtol):
    pre = preconditioner(op, kind)
    return linalg.cg(partial(matvec, op), b, x0, preconditioner=pre, rtol=rtol, maxiter=20000)


@partial(jax.jit, static_argnums=(2,))
def solve2(op, bs, strategy, rtol):
    return linalg.cg_multi(
        partial(matvec, op),
        bs,
        strategy=strategy,
        preconditioner=preconditioner(op, "block_jacobi"),
        rtol=rtol,
        maxiter=20000,
    )


def timed(fn, repeats):
    out = jax.block_until_ready(fn())
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        ts.append(time.perf_counter() - t)
    return out, 1e3 * statistics.median(ts)


def dense_residual(op, x, b):
    """‖b − A x‖/‖b‖ in float64 numpy."""
    x = np.asarray(x, np.float64)
    b = np.asarray(b, np.float64)
    u = np.concatenate([x[op["i"]], x[op["j"]]], axis=1)
    f = np.einsum("pij,pj->pi", op["K"], u)
    ax = op["drag"] * x
    np.add.at(ax, op["i"], f[:, :3])
    np.add.at(ax, op["j"], f[:, 3:])
    return np.linalg.norm(b - ax) / np.linalg.norm(b)


def main() -> None:
    from jaxsusp.config import scene_flags, script_parser
    ap = script_parser(__doc__, scene_flags(n=[1000, 4000], delta=0.001, many=('n',)))
    ap.add_argument("--rtol", type=float, default=1e-8)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    rtol = args.rtol
    print(f"# jax {jax.__version__}, {jax.devices()[0].platform}, δ = {args.delta}, rtol = {rtol}")
    for n in args.n:
        op_np = make_operator(n, args.delta)
        op = to_jax(op_np, jnp.float64)
        rng = np.random.default_rng(1)
        b = jnp.asarray(rng.normal(size=(n, 3)))
        print(f"\n## N = {n}, P = {len(op_np['i'])}")

        print("\n| preconditioner | iterations | time (ms) | true rel. residual |")
        print("|---|---|---|---|")
        for kind in ("none", "jacobi", "block_jacobi"):
            (x, info), ms = timed(lambda: solve(op, b, None, kind, rtol), args.repeats)
            print(
                f"| {kind} | {int(info.iterations)} | {ms:.1f} | "
                f"{dense_residual(op_np, x, b):.2e} |"
            )

        print("\n| start (block-Jacobi) | iterations | time (ms) |")
        print("|---|---|---|")
        (x_ref, info), ms = timed(lambda: solve(op, b, None, "block_jacobi", rtol), args.repeats)
        print(f"| cold | {int(info.iterations)} | {ms:.1f} |")
        for eps in (1e-4, 1e-3, 1e-2):
            # x_ref solves the unperturbed operator: the previous time step.
            op_p = to_jax(make_operator(n, args.delta, perturb=eps), jnp.float64)
            (_, info), ms = timed(lambda: solve(op_p, b, x_ref, "block_jacobi", rtol), args.repeats)
            print(f"| warm, operator perturbed by {eps:g} | {int(info.iterations)} | {ms:.1f} |")

        print(
            "\n| dtype (block-Jacobi) | rtol | iterations | time (ms) | converged | "
            "reported residual | true residual (f64) | rel. error vs f64 |"
        )
        print("|---|---|---|---|---|---|---|---|")
        x64 = np.asarray(x_ref)
        op32 = to_jax(op_np, jnp.float32)
        b32 = b.astype(jnp.float32)
        for dtype, o, bb, tol in (
            ("float64", op, b, rtol),
            ("float32", op32, b32, 1e-5),
            ("float32", op32, b32, 1e-6),
        ):
            (x, info), ms = timed(lambda: solve(o, bb, None, "block_jacobi", tol), args.repeats)
            err = np.linalg.norm(np.asarray(x, np.float64) - x64) / np.linalg.norm(x64)
            print(
                f"| {dtype} | {tol:g} | {int(info.iterations)} | {ms:.1f} | "
                f"{bool(info.converged)} | {float(info.residual):.2e} | "
                f"{dense_residual(op_np, x, b):.2e} | {err:.1e} |"
            )

        print("\n| 2 RHS (block-Jacobi) | iterations | time (ms) |")
        print("|---|---|---|")
        bs = jnp.stack([b, jnp.asarray(rng.normal(size=(n, 3)))])
        for strategy in ("sequential", "unroll", "vmap"):
            (_, infos), ms = timed(lambda: solve2(op, bs, strategy, rtol), args.repeats)
            print(f"| {strategy} | {np.asarray(infos.iterations).tolist()} | {ms:.1f} |")


if __name__ == "__main__":
    main()
