"""The two velocity solves of a step as compiled host code (``Scene(solver="numba")``; CPU only).

On XLA:CPU one R_FU product inside the CG loop costs 0.1-0.2 ms at N = 1000 (a gather, a batched 6 × 6
dot and a scatter-add, each a separate kernel), while a plain loop over the pair slots reads the 1 MB of
blocks once in ≈ 0.05 ms, close to the memory-bandwidth floor (BENCHMARKS.md, "A compiled host solver").
This module runs exactly the algorithm of :func:`jaxsusp.linalg.cg` with block-Jacobi preconditioning —
the same warm-start scaling, the same true-residual refresh every ``stabilise_every`` iterations with the
same restart rule, the same stopping test and the same failure semantics (a non-SPD block or a non-positive
curvature poisons the iterate, the loop stops, ``converged`` is False) — as loops compiled by numba, called
from the jitted step through :func:`jax.pure_callback` (one call for both solves of a step).

What it does not do: derivatives (a ``pure_callback`` has none: differentiate with the default solver),
accelerators (the arrays would travel to the host and back: use the default solver on a GPU). Under ``vmap``
(ensembles) the members are solved one after the other on the host. numba is an optional dependency
(``pip install 'jaxsusp[fast-cpu]'``); :func:`available` says whether it is importable.
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from .linalg import CGInfo

__all__ = ["available", "solve_pair", "pcg"]

_STABILISE_EVERY = 10  # as jaxsusp.linalg.cg's default
_RESTART_DRIFT = 0.1  # as jaxsusp.linalg._RESTART_DRIFT


def available() -> bool:
    """Whether numba can be imported (the ``fast-cpu`` extra)."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


@functools.cache
def _kernels():
    import numba

    njit = numba.njit(cache=True, nogil=True)

    @njit
    def matvec(blocks, pi, pj, drag, x, out):
        n = x.shape[0]
        for a in range(n):
            for c in range(3):
                out[a, c] = drag[a, c] * x[a, c]
        for p in range(blocks.shape[0]):
            i = pi[p]
            j = pj[p]
            u0, u1, u2, u3, u4, u5 = x[i, 0], x[i, 1], x[i, 2], x[j, 0], x[j, 1], x[j, 2]
            for r in range(3):
                q = r + 3
                out[i, r] += (blocks[p, r, 0] * u0 + blocks[p, r, 1] * u1 + blocks[p, r, 2] * u2
                              + blocks[p, r, 3] * u3 + blocks[p, r, 4] * u4 + blocks[p, r, 5] * u5)
                out[j, r] += (blocks[p, q, 0] * u0 + blocks[p, q, 1] * u1 + blocks[p, q, 2] * u2
                              + blocks[p, q, 3] * u3 + blocks[p, q, 4] * u4 + blocks[p, q, 5] * u5)

    @njit
    def dot(a, b):
        s = 0.0
        for k in range(a.shape[0]):
            for c in range(3):
                s += a[k, c] * b[k, c]
        return s

    @njit
    def block_jacobi(blocks, pi, pj, drag, minv):
        """Inverse 3 × 3 diagonal blocks of R_FU (symmetrised); NaN where a block is not SPD."""
        n = drag.shape[0]
        d = np.zeros((n, 3, 3))
        for a in range(n):
            for c in range(3):
                d[a, c, c] = drag[a, c]
        for p in range(blocks.shape[0]):
            i = pi[p]
            j = pj[p]
            for r in range(3):
                for c in range(3):
                    d[i, r, c] += blocks[p, r, c]
                    d[j, r, c] += blocks[p, r + 3, c + 3]
        for k in range(n):
            a, b, c = d[k, 0, 0], 0.5 * (d[k, 0, 1] + d[k, 1, 0]), 0.5 * (d[k, 0, 2] + d[k, 2, 0])
            e, f, i = d[k, 1, 1], 0.5 * (d[k, 1, 2] + d[k, 2, 1]), d[k, 2, 2]
            m00, m01, m02 = e * i - f * f, c * f - b * i, b * f - c * e
            m11, m12, m22 = a * i - c * c, b * c - a * f, a * e - b * b
            det = a * m00 + b * m01 + c * m02
            if not (a > 0.0 and a * e - b * b > 0.0 and det > 0.0):  # Sylvester: SPD or nothing
                det = np.nan
            minv[k, 0, 0], minv[k, 0, 1], minv[k, 0, 2] = m00 / det, m01 / det, m02 / det
            minv[k, 1, 0], minv[k, 1, 1], minv[k, 1, 2] = m01 / det, m11 / det, m12 / det
            minv[k, 2, 0], minv[k, 2, 1], minv[k, 2, 2] = m02 / det, m12 / det, m22 / det

    @njit
    def pcg(blocks, pi, pj, drag, minv, b, x0, rtol, maxiter, stabilise_every, x):
        """Block-Jacobi PCG into ``x``; returns (iterations, ‖r‖/‖b‖, converged)."""
        n = b.shape[0]
        r = np.empty((n, 3))
        z = np.empty((n, 3))
        p = np.zeros((n, 3))
        ap = np.empty((n, 3))
        bnorm = math.sqrt(dot(b, b))
        tol = rtol * bnorm
        matvec(blocks, pi, pj, drag, x0, ap)
        x0ax0 = dot(x0, ap)
        scale = dot(x0, b) / x0ax0 if x0ax0 > 0.0 else 0.0
        for a in range(n):
            for c in range(3):
                x[a, c] = scale * x0[a, c]
                r[a, c] = b[a, c] - scale * ap[a, c]
        rnorm = math.sqrt(dot(r, r))
        gamma_old = 1.0
        k = 0
        while rnorm > tol and k < maxiter and math.isfinite(rnorm):
            k_start = k
            while rnorm > tol and k < maxiter and math.isfinite(rnorm) and k - k_start < stabilise_every:
                for a in range(n):
                    for c in range(3):
                        z[a, c] = minv[a, c, 0] * r[a, 0] + minv[a, c, 1] * r[a, 1] + minv[a, c, 2] * r[a, 2]
                gamma = dot(r, z)
                beta = gamma / gamma_old
                for a in range(n):
                    for c in range(3):
                        p[a, c] = z[a, c] + beta * p[a, c]
                matvec(blocks, pi, pj, drag, p, ap)
                pap = dot(p, ap)
                alpha = dot(p, r) / pap if pap > 0.0 else np.nan  # not SPD: poison, stop, report
                for a in range(n):
                    for c in range(3):
                        x[a, c] += alpha * p[a, c]
                        r[a, c] -= alpha * ap[a, c]
                gamma_old = gamma
                rnorm = math.sqrt(dot(r, r))
                k += 1
            # true residual; restart the directions if the recursive one had drifted
            matvec(blocks, pi, pj, drag, x, ap)
            drift = 0.0
            for a in range(n):
                for c in range(3):
                    t = b[a, c] - ap[a, c]
                    drift += (t - r[a, c]) ** 2
                    r[a, c] = t
            rnorm = math.sqrt(dot(r, r))
            if math.sqrt(drift) > _RESTART_DRIFT * rnorm:
                for a in range(n):
                    for c in range(3):
                        p[a, c] = 0.0
                gamma_old = 1.0
        return k, rnorm / (bnorm if bnorm > 0.0 else 1.0), rnorm <= tol

    return matvec, block_jacobi, pcg


def pcg(blocks, pi, pj, drag, b, x0, rtol, maxiter, stabilise_every=_STABILISE_EVERY):
    """Host (numpy) entry: one block-Jacobi PCG solve of R_FU x = b. Returns ``(x, iterations, residual,
    converged)``; padded pair slots (index ≥ N) must have been dropped or pointed at zero blocks."""
    _, bj, solve = _kernels()
    blocks = np.ascontiguousarray(blocks, dtype=np.float64)
    drag = np.ascontiguousarray(drag, dtype=np.float64)
    pi, pj = np.ascontiguousarray(pi, dtype=np.int64), np.ascontiguousarray(pj, dtype=np.int64)
    minv = np.empty((drag.shape[0], 3, 3))
    bj(blocks, pi, pj, drag, minv)
    x = np.empty((drag.shape[0], 3))
    k, res, ok = solve(blocks, pi, pj, drag, minv, np.ascontiguousarray(b, dtype=np.float64),
                       np.ascontiguousarray(x0, dtype=np.float64), float(rtol), int(maxiter), int(stabilise_every), x)
    return x, k, res, ok


def _host_pair(blocks, pi, pj, drag, b1, b0, x1, x0, rtol, maxiter):
    _, bj, solve = _kernels()
    dtype = b1.dtype
    blocks = np.ascontiguousarray(blocks, dtype=np.float64)
    drag = np.ascontiguousarray(drag, dtype=np.float64)
    pi, pj = np.ascontiguousarray(pi, dtype=np.int64), np.ascontiguousarray(pj, dtype=np.int64)
    minv = np.empty((drag.shape[0], 3, 3))
    bj(blocks, pi, pj, drag, minv)  # one preconditioner for both solves
    out = []
    for b, x0_ in ((b1, x1), (b0, x0)):
        x = np.empty((drag.shape[0], 3))
        k, res, ok = solve(blocks, pi, pj, drag, minv, np.ascontiguousarray(b, dtype=np.float64),
                           np.ascontiguousarray(x0_, dtype=np.float64), float(rtol), int(maxiter), _STABILISE_EVERY, x)
        out += [x.astype(dtype), np.int32(k), np.asarray(res, dtype), np.bool_(ok)]
    return tuple(out)


def solve_pair(op, b1, b0, x1, x0, *, rtol, maxiter: int):
    """U'_1 and U'_0 (R_FU U' = b1, b0; warm starts x1, x0) in one host call; returns
    ``(u1, u0, info1, info0)`` as :func:`jaxsusp.mobility.solve_velocities` would, without derivatives."""
    n = op.drag.shape[0]
    # padded slots point at particle 0 with zero blocks (pair_geometry): harmless in the loops
    vec = jax.ShapeDtypeStruct(b1.shape, b1.dtype)
    it, res, ok = (jax.ShapeDtypeStruct((), jnp.int32), jax.ShapeDtypeStruct((), b1.dtype),
                   jax.ShapeDtypeStruct((), jnp.bool_))
    u1, k1, r1, c1, u0, k0, r0, c0 = jax.pure_callback(
        _host_pair, (vec, it, res, ok, vec, it, res, ok), op.blocks, jnp.minimum(op.i, n - 1),
        jnp.minimum(op.j, n - 1), op.drag, b1, b0, x1, x0, jnp.asarray(rtol, b1.dtype), jnp.asarray(maxiter, jnp.int32),
        vmap_method="sequential",
    )
    return u1, u0, CGInfo(k1, r1, c1), CGInfo(k0, r0, c0)
