"""Preconditioned conjugate gradient for the SPD resistance operator.

Solves ``A x = b`` for a symmetric positive-definite, matrix-free ``A`` given
as ``matvec: (N, 3) -> (N, 3)`` (any array shape works; inner products run
over all elements). Algorithm (preconditioned CG, ``M ≈ A⁻¹`` fixed)::

    r = b − A x0;  p = 0;  γ_prev = 1
    repeat:   z = M r;  γ = r·z;  p = z + (γ/γ_prev) p;  γ_prev = γ
              α = (p·r) / (p·A p);  x += α p;  r −= α A p
    every ``stabilise_every`` iterations, and always before stopping:
              r = b − A x          (the true residual)
              if it moved by more than 10 %: p = 0 (restart from x)
    stop when ‖r‖ ≤ max(rtol ‖b‖, atol) on a *true* residual, or at maxiter.

In exact arithmetic p·r = γ; the p·r form is an exact line search along p, so
a step cannot raise the energy error even when r has just been replaced. The
restart drops a search direction that was built from a residual that had
drifted far from the true one. Without these two safeguards, replacing the
residual every 10 iterations made float32 (and some ill-conditioned float64)
solves diverge once they reached their attainable accuracy; with them the
float64 iteration counts are unchanged on well-behaved problems.

The loop is two nested ``lax.while_loop``\\ s (an inner run of up to
``stabilise_every`` recursive updates, then an unconditional true-residual
recompute), not a ``lax.cond`` on the iteration count: under ``vmap`` such a
``cond`` has a batched predicate, turns into ``select`` and would pay the extra
matvec on every iteration.

Convergence is only ever declared on a recomputed residual, so float32 drift of
the recursive residual cannot fake convergence, and :class:`CGInfo` reports the
true relative residual at exit (evaluated in the working precision, hence itself
uncertain by about eps·‖A‖‖x‖/‖b‖). Non-convergence is returned, never hidden:
check ``info.converged`` in the caller, or call :func:`check` on the host.

Gradients: :func:`cg` is wrapped in ``lax.custom_linear_solve(symmetric=True)``,
so ``jax.grad``/``jax.jvp`` with respect to ``b`` and to any array that
``matvec`` *closes over* use implicit differentiation (one more CG solve with
the same operator, tolerance and preconditioner) instead of differentiating
through the loop. The adjoint (reverse-mode) solve starts cold and returns NaN
if it does not converge, so a failed backward solve cannot give a silently
wrong gradient. The derivatives are exact only to the extent both solves
converged.

Warm start: ``x0`` is rescaled by the energy-optimal factor
``s = (x0·b)/(x0·A x0)`` (Hegedüs' trick; ``s ≈ 1`` for a good guess), which
never gives a larger A-norm error than a cold start. This matters because JAX
reuses the primal solve, ``x0`` included, for forward-mode tangent solves,
whose right-hand side has nothing to do with ``x0``.
"""

from __future__ import annotations

from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

__all__ = [
    "CGInfo",
    "SolverError",
    "cg",
    "cg_multi",
    "cg_fused",
    "jacobi",
    "block_jacobi",
    "check",
]

_STRATEGIES = ("sequential", "unroll", "vmap")
# Relative change of r at a true-residual recompute above which CG restarts.
# 0.3 still let float32 solves diverge in tests; 0.01..0.1 behaved the same.
RESTART_DRIFT = 0.1  # CG restarts when the updated residual drifts this far from the true one (also the host CG's)
_RESTART_DRIFT = RESTART_DRIFT


class CGInfo(NamedTuple):
    """Convergence report of :func:`cg` (per-RHS fields after :func:`cg_multi`).

    ``iterations``: int32, CG iterations taken (matvecs ≈ iterations ×
    (1 + 1/stabilise_every), plus one for a warm start);
    ``residual``: true relative residual ‖b − A x‖/‖b‖ recomputed at exit
    (‖b − A x‖ when b = 0);
    ``converged``: bool, ‖b − A x‖ ≤ max(rtol ‖b‖, atol).
    """

    iterations: jax.Array
    residual: jax.Array
    converged: jax.Array


class SolverError(RuntimeError):
    """A linear solve did not converge (raised by :func:`check`)."""


class _State(NamedTuple):
    x: jax.Array
    r: jax.Array
    p: jax.Array
    gamma: jax.Array  # r·z of the previous iteration, for β
    rnorm: jax.Array
    k: jax.Array


def _dot(u, v):
    # HIGHEST: on GPUs a default-precision f32 dot may run in TF32.
    return jnp.vdot(u, v, precision=lax.Precision.HIGHEST)


def _norm(u):
    return jnp.sqrt(_dot(u, u))


def _cast_output(f: Callable, dtype) -> Callable:
    # Keeps the while-loop carry dtype fixed when an operator built from
    # float64 parameters is applied to float32 vectors (or vice versa).
    def g(v):
        return jnp.asarray(f(v)).astype(dtype)

    return g


def _identity(v):
    return v


def _pcg(matvec, b, x0, precond, rtol, atol, maxiter, stabilise_every):
    """Unwrapped PCG (no custom derivatives). Returns ``(x, CGInfo)``."""
    real = b.real.dtype
    bnorm = _norm(b)
    tol = jnp.maximum(jnp.asarray(rtol, real) * bnorm, jnp.asarray(atol, real))
    maxiter = jnp.asarray(maxiter, jnp.int32)

    if x0 is None:
        x = jnp.zeros_like(b)
        r = b
    else:
        ax0 = matvec(x0)
        x0ax0 = _dot(x0, ax0)
        scale = jnp.where(x0ax0 > 0, _dot(x0, b) / jnp.where(x0ax0 > 0, x0ax0, 1), 0)
        x = scale * x0
        r = b - scale * ax0

    def active(s):
        return (s.rnorm > tol) & (s.k < maxiter) & jnp.isfinite(s.rnorm)

    def iterate(s):
        z = precond(s.r)
        gamma = _dot(s.r, z)
        p = z + (gamma / s.gamma) * s.p
        ap = matvec(p)
        pap = _dot(p, ap)
        # A non-positive curvature means A (or M) is not SPD: poison the
        # iterate so that the loop stops and `converged` is False.
        alpha = jnp.where(pap > 0, _dot(p, s.r) / jnp.where(pap > 0, pap, 1), jnp.nan)
        x = s.x + alpha * p
        r = s.r - alpha * ap
        return _State(x, r, p, gamma, _norm(r), s.k + 1)

    def cycle(s):
        k_start = s.k

        def inner_active(t):
            return active(t) & (t.k - k_start < stabilise_every)

        s = lax.while_loop(inner_active, iterate, s)
        r = b - matvec(s.x)
        rnorm = _norm(r)
        restart = _norm(r - s.r) > _RESTART_DRIFT * rnorm
        return s._replace(
            r=r,
            rnorm=rnorm,
            p=jnp.where(restart, 0, s.p),
            gamma=jnp.where(restart, 1, s.gamma),
        )

    init = _State(
        x=x,
        r=r,
        p=jnp.zeros_like(b),
        gamma=jnp.ones((), b.dtype),
        rnorm=_norm(r),
        k=jnp.zeros((), jnp.int32),
    )
    s = lax.while_loop(active, cycle, init)
    info = CGInfo(
        iterations=s.k,
        residual=s.rnorm / jnp.where(bnorm > 0, bnorm, 1),
        converged=s.rnorm <= tol,
    )
    return s.x, info


def cg(
    matvec: Callable[[jax.Array], jax.Array],
    b: jax.Array,
    x0: jax.Array | None = None,
    *,
    preconditioner: Callable[[jax.Array], jax.Array] | None = None,
    rtol: float = 1e-10,
    atol: float = 0.0,
    maxiter: int = 1000,
    stabilise_every: int = 10,
) -> tuple[jax.Array, CGInfo]:
    """Solve ``matvec(x) = b`` by preconditioned CG; returns ``(x, CGInfo)``.

    ``matvec``: SPD linear map on arrays shaped like ``b`` (e.g. (N, 3)); the
    arrays it closes over are differentiable parameters.
    ``b``: right-hand side; ``x0``: warm start (default zeros), used as
    ``s x0`` with ``s = (x0·b)/(x0·A x0)`` (costs one matvec).
    ``preconditioner``: fixed SPD map ``r -> M r`` with ``M ≈ A⁻¹``
    (:func:`block_jacobi`, :func:`jacobi`), default identity.
    ``rtol``, ``atol``, ``maxiter`` may be traced values (no recompile);
    ``stabilise_every`` is static. float32 reaches ``rtol`` of about 1e-6 at
    best; the default 1e-10 is for float64.

    The output has ``b``'s dtype. Works under ``jit``, ``vmap`` and
    ``grad``/``jvp`` (implicit differentiation, see the module docstring).
    """
    b = jnp.asarray(b)
    if not jnp.issubdtype(b.dtype, jnp.inexact):
        b = b.astype(jnp.result_type(float))
    if jnp.issubdtype(b.dtype, jnp.complexfloating):
        raise TypeError("cg supports real arrays only")
    return _implicit_solve(_pcg, matvec, b, x0, preconditioner, rtol, atol, maxiter, stabilise_every)


def _implicit_solve(pcg, matvec, b, x0, preconditioner, rtol, atol, maxiter, stabilise_every):
    """``pcg`` (:func:`_pcg` or :func:`_pcg_fused`) wrapped in ``custom_linear_solve``: implicit
    derivatives, a cold NaN-on-failure adjoint solve, dtype-preserving operator and preconditioner."""
    stabilise_every = int(stabilise_every)
    if stabilise_every < 1:
        raise ValueError(f"stabilise_every must be >= 1, got {stabilise_every}")
    dtype = b.dtype
    if x0 is not None:
        x0 = jnp.asarray(x0).astype(dtype)
        if x0.shape != b.shape:
            raise ValueError(f"x0 has shape {x0.shape}, b has shape {b.shape}")
    mv = _cast_output(matvec, dtype)
    precond = _identity if preconditioner is None else _cast_output(preconditioner, dtype)
    options = (rtol, atol, maxiter, stabilise_every)

    def solve(a, rhs):
        return pcg(a, rhs, x0, precond, *options)

    def adjoint_solve(a, rhs):
        x, info = pcg(a, rhs, None, precond, *options)
        ok = info.converged.reshape(info.converged.shape + (1,) * (x.ndim - info.converged.ndim))
        return jnp.where(ok, x, jnp.nan), info

    return lax.custom_linear_solve(mv, b, solve, adjoint_solve, symmetric=True, has_aux=True)


def cg_multi(
    matvec: Callable[[jax.Array], jax.Array],
    B: jax.Array,
    X0: jax.Array | None = None,
    *,
    strategy: str = "sequential",
    **kwargs: Any,
) -> tuple[jax.Array, CGInfo]:
    """Solve ``matvec(x_k) = B[k]`` for each ``k`` of a leading RHS axis.

    ``B``, ``X0``: (K, ...) ; returns ``X`` (K, ...) and a :class:`CGInfo`
    with (K,) fields. ``kwargs`` are those of :func:`cg`.

    ``strategy``: ``"sequential"`` (``lax.map``: one compiled solve, each RHS
    stops at its own iteration count), ``"unroll"`` (a Python loop over the
    static K; K copies of the loop in the program) or ``"vmap"`` (one batched
    loop that runs until the slowest RHS has converged; each matvec works on
    K vectors at once, which pays off on accelerators, rarely on CPU).
    """
    if strategy not in _STRATEGIES:
        raise ValueError(f"strategy must be one of {_STRATEGIES}, got {strategy!r}")
    B = jnp.asarray(B)
    if B.ndim < 1:
        raise ValueError("B needs a leading right-hand-side axis")
    if X0 is not None:
        X0 = jnp.asarray(X0)
        if X0.shape != B.shape:
            raise ValueError(f"X0 has shape {X0.shape}, B has shape {B.shape}")

    def one(args):
        b, x0 = args
        return cg(matvec, b, x0, **kwargs)

    if strategy == "vmap":
        return jax.vmap(one)((B, X0))
    if strategy == "sequential":
        return lax.map(one, (B, X0))
    outs = [one((B[k], None if X0 is None else X0[k])) for k in range(B.shape[0])]
    return jax.tree.map(lambda *leaves: jnp.stack(leaves), *outs)


class _MState(NamedTuple):
    x: jax.Array  # (K, ...)
    r: jax.Array
    p: jax.Array
    gamma: jax.Array  # (K,)
    rnorm: jax.Array  # (K,)
    k: jax.Array  # (K,) iterations per right-hand side


def _bdot(u, v):
    """Per-right-hand-side inner products over all but the leading axis: (K, ...) x (K, ...) -> (K,)."""
    axes = tuple(range(1, u.ndim))
    return jnp.sum(u * v, axis=axes)


def _bcast(s, like):
    return s.reshape(s.shape + (1,) * (like.ndim - 1))


def _pcg_fused(matvec, B, X0, precond, rtol, atol, maxiter, stabilise_every):
    """K independent PCG recurrences (per-RHS α, β, convergence) sharing one loop and one batched
    matvec per iteration. A right-hand side that has converged is frozen (its α is 0) while the
    others go on. Same safeguards as :func:`_pcg`: exact line search p·r, true residual every
    ``stabilise_every`` iterations and before stopping, restart on drift."""
    real = B.real.dtype
    bnorm = jnp.sqrt(_bdot(B, B))
    tol = jnp.maximum(jnp.asarray(rtol, real) * bnorm, jnp.asarray(atol, real))
    maxiter = jnp.asarray(maxiter, jnp.int32)
    if X0 is None:
        X = jnp.zeros_like(B)
        R = B
    else:
        ax0 = matvec(X0)
        x0ax0 = _bdot(X0, ax0)
        scale = jnp.where(x0ax0 > 0, _bdot(X0, B) / jnp.where(x0ax0 > 0, x0ax0, 1), 0)
        X = _bcast(scale, B) * X0
        R = B - _bcast(scale, B) * ax0

    def live(s):
        return (s.rnorm > tol) & (s.k < maxiter) & jnp.isfinite(s.rnorm)

    def iterate(s):
        on = live(s)
        z = precond(s.r)
        gamma = _bdot(s.r, z)
        beta = jnp.where(on, gamma / s.gamma, 0.0)
        p = jnp.where(_bcast(on, s.p), z + _bcast(beta, z) * s.p, s.p)
        ap = matvec(p)
        pap = _bdot(p, ap)
        alpha = jnp.where(pap > 0, _bdot(p, s.r) / jnp.where(pap > 0, pap, 1), jnp.nan)
        alpha = jnp.where(on, alpha, 0.0)
        x = s.x + _bcast(alpha, p) * p
        r = s.r - _bcast(alpha, ap) * ap
        rnorm = jnp.where(on, jnp.sqrt(_bdot(r, r)), s.rnorm)
        return _MState(x, r, p, jnp.where(on, gamma, s.gamma), rnorm, s.k + on.astype(jnp.int32))

    def cycle(s):
        k_start = jnp.max(s.k)

        def inner_active(t):
            return jnp.any(live(t)) & (jnp.max(t.k) - k_start < stabilise_every)

        s = lax.while_loop(inner_active, iterate, s)
        r = B - matvec(s.x)
        rnorm = jnp.sqrt(_bdot(r, r))
        restart = jnp.sqrt(_bdot(r - s.r, r - s.r)) > _RESTART_DRIFT * rnorm
        return s._replace(
            r=r, rnorm=rnorm, p=jnp.where(_bcast(restart, s.p), 0, s.p), gamma=jnp.where(restart, 1, s.gamma)
        )

    kk = B.shape[0]
    init = _MState(X, R, jnp.zeros_like(B), jnp.ones((kk,), B.dtype), jnp.sqrt(_bdot(R, R)), jnp.zeros((kk,), jnp.int32))
    s = lax.while_loop(lambda s: jnp.any(live(s)), cycle, init)
    info = CGInfo(iterations=s.k, residual=s.rnorm / jnp.where(bnorm > 0, bnorm, 1), converged=s.rnorm <= tol)
    return s.x, info


def cg_fused(
    matvec_batched: Callable[[jax.Array], jax.Array],
    B: jax.Array,
    X0: jax.Array | None = None,
    *,
    preconditioner: Callable[[jax.Array], jax.Array] | None = None,
    rtol: float = 1e-10,
    atol: float = 0.0,
    maxiter: int = 1000,
    stabilise_every: int = 10,
) -> tuple[jax.Array, CGInfo]:
    """Solve ``A x_k = B[k]`` for K right-hand sides with one loop and one *batched* matvec per iteration.

    ``matvec_batched``: (K, ...) -> (K, ...), applying the same SPD operator to each slice (e.g.
    :meth:`jaxsusp.resistance.ResistanceOperator.matvec_batched`: one pass over the pair blocks for all
    K vectors); ``preconditioner`` likewise batched. Each right-hand side keeps its own CG recurrence,
    tolerance test and iteration count (a converged one is frozen while the others continue), so the
    answers are those of K separate :func:`cg` calls (to the tolerance); the loop runs to the slowest.
    Returns ``X`` (K, ...) and a :class:`CGInfo` with (K,) fields. Gradients: implicit, as :func:`cg`
    (the stacked system is block-diagonal and symmetric).
    """
    B = jnp.asarray(B)
    if B.ndim < 2:
        raise ValueError("B needs a leading right-hand-side axis and at least one more")
    if not jnp.issubdtype(B.dtype, jnp.floating):
        raise TypeError("cg_fused supports real floating arrays only")
    return _implicit_solve(_pcg_fused, matvec_batched, B, X0, preconditioner, rtol, atol, maxiter, stabilise_every)


def jacobi(diagonal: jax.Array) -> Callable[[jax.Array], jax.Array]:
    """Diagonal preconditioner: ``r -> r / diagonal`` (``diagonal`` > 0, shaped like r)."""
    inv = 1.0 / jnp.asarray(diagonal)

    def apply(r):
        return (inv * r).astype(r.dtype)

    return apply


def block_jacobi(diag_blocks: jax.Array) -> Callable[[jax.Array], jax.Array]:
    """Block-Jacobi preconditioner from the (N, d, d) SPD diagonal blocks of A.

    The blocks are inverted once (batched Cholesky, then ``cho_solve`` against
    the identity); applying it is a batched (N, d, d)·(N, d) product. The
    inverse is symmetrised so that M is exactly symmetric, as CG assumes.
    A block that is not SPD gives NaNs, which CG reports as non-convergence.
    """
    blocks = jnp.asarray(diag_blocks)
    if blocks.ndim != 3 or blocks.shape[1] != blocks.shape[2]:
        raise ValueError(f"diag_blocks must have shape (N, d, d), got {blocks.shape}")
    chol = jnp.linalg.cholesky(blocks)
    eye = jnp.broadcast_to(jnp.eye(blocks.shape[1], dtype=blocks.dtype), blocks.shape)
    inv = jax.vmap(lambda c, e: jax.scipy.linalg.cho_solve((c, True), e))(chol, eye)
    inv = 0.5 * (inv + jnp.swapaxes(inv, 1, 2))

    def apply(r):
        if r.ndim == 3:  # (K, N, d): K right-hand sides (cg_fused)
            z = jnp.einsum("nij,knj->kni", inv, r, precision=lax.Precision.HIGHEST)
        else:
            z = jnp.einsum("nij,nj->ni", inv, r, precision=lax.Precision.HIGHEST)
        return z.astype(r.dtype)

    return apply


def check(info: CGInfo, what: str = "velocity solve") -> CGInfo:
    """Raise :class:`SolverError` unless every solve in ``info`` converged.

    Host-side (call it on the concrete ``info`` returned from a jitted
    function); works for scalar and batched (ensemble, multi-RHS) infos.
    Returns ``info`` unchanged when all converged.
    """
    if any(isinstance(leaf, jax.core.Tracer) for leaf in info):
        raise TypeError(
            "linalg.check is a host-side helper: return the CGInfo from the jitted "
            "function and check it outside, or test info.converged inside"
        )
    conv = np.asarray(info.converged, dtype=bool)
    if conv.all():
        return info
    iters = np.broadcast_to(np.asarray(info.iterations), conv.shape)
    res = np.broadcast_to(np.asarray(info.residual), conv.shape)
    bad = np.argwhere(~conv)
    hint = ""
    if not np.all(np.isfinite(res[~conv])):
        hint = (
            " (non-finite residual: NaN/inf input, or an operator/preconditioner"
            " that is not SPD)"
        )
    if conv.ndim == 0:
        raise SolverError(
            f"{what} did not converge: {int(iters)} iterations, "
            f"true relative residual {float(res):.3e}{hint}"
        )
    shown = ", ".join(
        f"{tuple(int(i) for i in idx)}: {int(iters[tuple(idx)])} it, "
        f"residual {float(res[tuple(idx)]):.3e}"
        for idx in bad[:5]
    )
    more = f", ... ({len(bad) - 5} more)" if len(bad) > 5 else ""
    raise SolverError(
        f"{what} did not converge for {len(bad)} of {conv.size} systems "
        f"(index: iterations, true relative residual) {shown}{more}{hint}"
    )
