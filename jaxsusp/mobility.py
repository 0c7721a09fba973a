"""The mobility solve R_FU · U' = F (paper Eq. 1) and the two-sphere window onto the pair kernel."""

from __future__ import annotations

from typing import Literal

import jax
import jax.numpy as jnp

from .geometry import PairGeometry
from .linalg import CGInfo, block_jacobi, cg, cg_fused, cg_multi, jacobi
from .model import ForceModel, ForceParams
from .resistance import ResistanceOperator, resistance_operator

__all__ = ["solve_velocities", "solve_many", "pair_force", "build_preconditioner"]

Preconditioner = Literal["block_jacobi", "pairs", "clusters", "jacobi", "none"]


def build_preconditioner(op: ResistanceOperator, kind: Preconditioner):
    if kind == "block_jacobi":
        return block_jacobi(op.block_diagonal())
    if kind in ("pairs", "clusters"):
        from .preconditioners import cluster_block_jacobi

        return cluster_block_jacobi(op, levels=1 if kind == "pairs" else 2)
    if kind == "jacobi":
        return jacobi(jnp.diagonal(op.block_diagonal(), axis1=1, axis2=2))
    if kind == "none":
        return None
    raise ValueError(f"preconditioner must be 'block_jacobi', 'pairs', 'clusters', 'jacobi' or 'none', got {kind!r}")


def solve_velocities(
    op: ResistanceOperator,
    rhs,
    x0=None,
    *,
    rtol: float = 1e-10,
    maxiter: int = 2000,
    preconditioner: Preconditioner = "block_jacobi",
) -> tuple[jax.Array, CGInfo]:
    """Non-affine velocities U' (N, 3) with R_FU U' = rhs, by preconditioned CG.

    Warm start from ``x0`` (e.g. the previous step's solution). Gradients flow
    by implicit differentiation. The returned :class:`~jaxsusp.linalg.CGInfo`
    must be checked (``jaxsusp.linalg.check`` on the host): non-convergence is
    reported, never hidden.
    """
    return cg(op.matvec, rhs, x0, preconditioner=build_preconditioner(op, preconditioner), rtol=rtol, maxiter=maxiter)


def solve_many(
    op: ResistanceOperator,
    rhs,
    x0=None,
    *,
    rtol: float = 1e-10,
    maxiter: int = 2000,
    preconditioner: Preconditioner = "block_jacobi",
    strategy: str = "sequential",
) -> tuple[jax.Array, CGInfo]:
    """Several right-hand sides (K, N, 3) with one operator (stress control needs two).

    ``strategy``: ``"fused"`` (one loop, one pass over the pair blocks per iteration for all K vectors,
    :func:`jaxsusp.linalg.cg_fused`) or a :func:`jaxsusp.linalg.cg_multi` strategy."""
    if strategy == "fused":
        return cg_fused(op.matvec_batched, rhs, x0, preconditioner=build_preconditioner(op, preconditioner), rtol=rtol,
                        maxiter=maxiter)
    return cg_multi(
        op.matvec,
        rhs,
        x0,
        preconditioner=build_preconditioner(op, preconditioner),
        rtol=rtol,
        maxiter=maxiter,
        strategy=strategy,
    )


def pair_force(a1, a2, gap, rel_velocity, *, delta: float = 1e-3, h_cut: float = 0.5, lubrication: str = "tangential"):
    """Lubrication force on sphere 1 (2-vector, η₀ = 1) from the pair kernel.

    Sphere 1 at the origin, sphere 2 at (a1 + a2 + gap, 0) moving with
    ``rel_velocity`` (2-vector) relative to sphere 1; no rotation, no imposed
    flow. ``gap`` is the dimensional surface gap (> 0).
    """
    dt = jnp.result_type(float)
    a1 = jnp.asarray(a1, dt)
    a2 = jnp.asarray(a2, dt)
    gap = jnp.asarray(gap, dt)
    r = a1 + a2 + gap
    geom = PairGeometry(
        i=jnp.array([0]),
        j=jnp.array([1]),
        valid=jnp.array([True]),
        n=jnp.array([[1.0, 0.0]], dt),
        r=r[None],
        h=(2.0 * gap / (a1 + a2))[None],
        dy=jnp.zeros(1, dt),
        a_i=a1[None],
        a_j=a2[None],
    )
    model = ForceModel(lubrication=lubrication, contacts=False, friction=False, repulsion=False)
    params = ForceParams(delta=delta, h_cut=h_cut)
    op = resistance_operator(model, params, geom, jnp.stack([a1, a2]))
    u = jnp.zeros(6, dt).at[3:5].set(jnp.asarray(rel_velocity, dt))
    f = -(op.blocks[0] @ u)
    return 6.0 * jnp.pi * f[:2]
