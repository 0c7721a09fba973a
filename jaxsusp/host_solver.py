"""The two velocity solves of a step as compiled host code (``Scene(solver="numba")``; CPU only).

On XLA:CPU one R_FU product inside the CG loop costs 0.1-0.2 ms at N = 1000 (a gather, a batched 6 × 6
dot and a scatter-add, each a separate kernel), while a plain loop over the pair slots reads the 1 MB of
blocks once in ≈ 0.05 ms, close to the memory-bandwidth floor (BENCHMARKS.md, "A compiled host solver").
This module runs exactly the algorithm of :func:`jaxsusp.linalg.cg` with block-Jacobi preconditioning —
the same warm-start scaling, the same true-residual refresh every ``stabilise_every`` iterations with the
same restart rule, the same stopping test and the same failure semantics (a non-SPD block or a non-positive
curvature poisons the iterate, the loop stops, ``converged`` is False) — as loops compiled by numba, called
from the jitted step through :func:`jax.pure_callback` (one call for both solves of a step).

The operator is read packed: the pair slots with a non-zero block only, each block as its 21 upper-triangle
entries. Preconditioners (set up once per step, shared by both solves): ``"block_jacobi"`` (3 × 3 per
particle, as the JAX solver), ``"pairs"`` / ``"clusters"`` — a sequential greedy grouping into clusters of
≤ 2 / ≤ 4 particles joined by their stiffest pair blocks and the exact inverse of each cluster's block of
R_FU (about half of block-Jacobi's iterations; with the JAX solver the same kinds use a parallel handshake
grouping, so the iteration counts differ while the answers agree to the tolerance).

What it does not do: derivatives (a ``pure_callback`` has none: differentiate with the default solver),
accelerators (the arrays would travel to the host and back: use the default solver on a GPU). Under ``vmap``
(ensembles) the members are solved one after the other on the host. numba is an optional dependency
(``pip install 'jaxsusp[fast-cpu]'``); :func:`available` says whether it is importable.
"""

from __future__ import annotations

import functools
import math
import types
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .linalg import RESTART_DRIFT, CGInfo

__all__ = ["available", "solve_pair", "pcg", "grouping"]

_STABILISE_EVERY = 10  # as jaxsusp.linalg.cg's default
_RESTART_DRIFT = RESTART_DRIFT  # a module global: numba compiles it in as a constant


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
    def pack(blocks, pi, pj):
        """The pairs with a non-zero block, each block as its 21 upper-triangle entries (R_FU is symmetric:
        the two triangles of a block differ by rounding only, ≤ 1e-16 relative), so that a product reads
        ≈ 0.4 × the bytes of all (P, 6, 6) slots (a third of the slots are padding or beyond the cut-off)."""
        npair = blocks.shape[0]
        keep = np.zeros(npair, np.bool_)
        m = 0
        for p in range(npair):
            if pi[p] != pj[p]:
                for r in range(6):
                    for c in range(6):
                        if blocks[p, r, c] != 0.0:
                            keep[p] = True
            if keep[p]:
                m += 1
        packed = np.empty((m, 21))
        qi = np.empty(m, np.int64)
        qj = np.empty(m, np.int64)
        q = 0
        for p in range(npair):
            if keep[p]:
                e = 0
                for r in range(6):
                    for c in range(r, 6):
                        packed[q, e] = 0.5 * (blocks[p, r, c] + blocks[p, c, r])
                        e += 1
                qi[q] = pi[p]
                qj[q] = pj[p]
                q += 1
        return packed, qi, qj

    @njit
    def matvec(packed, pi, pj, drag, x, out):
        """out = R_FU x from the packed symmetric blocks."""
        n = x.shape[0]
        for a in range(n):
            for c in range(3):
                out[a, c] = drag[a, c] * x[a, c]
        for p in range(packed.shape[0]):
            i = pi[p]
            j = pj[p]
            u0, u1, u2, u3, u4, u5 = x[i, 0], x[i, 1], x[i, 2], x[j, 0], x[j, 1], x[j, 2]
            k = packed[p]
            k00, k01, k02, k03, k04, k05 = k[0], k[1], k[2], k[3], k[4], k[5]
            k11, k12, k13, k14, k15 = k[6], k[7], k[8], k[9], k[10]
            k22, k23, k24, k25 = k[11], k[12], k[13], k[14]
            k33, k34, k35 = k[15], k[16], k[17]
            k44, k45 = k[18], k[19]
            k55 = k[20]
            out[i, 0] += k00 * u0 + k01 * u1 + k02 * u2 + k03 * u3 + k04 * u4 + k05 * u5
            out[i, 1] += k01 * u0 + k11 * u1 + k12 * u2 + k13 * u3 + k14 * u4 + k15 * u5
            out[i, 2] += k02 * u0 + k12 * u1 + k22 * u2 + k23 * u3 + k24 * u4 + k25 * u5
            out[j, 0] += k03 * u0 + k13 * u1 + k23 * u2 + k33 * u3 + k34 * u4 + k35 * u5
            out[j, 1] += k04 * u0 + k14 * u1 + k24 * u2 + k34 * u3 + k44 * u4 + k45 * u5
            out[j, 2] += k05 * u0 + k15 * u1 + k25 * u2 + k35 * u3 + k45 * u4 + k55 * u5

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
        return d

    @njit
    def find(parent, a):
        root = a
        while parent[root] != root:
            root = parent[root]
        while parent[a] != root:  # path compression
            up = parent[a]
            parent[a] = root
            a = up
        return root

    @njit
    def greedy_clusters(blocks, pi, pj, n, kmax, cid, slot, members, counts):
        """Sequential greedy grouping: pairs in order of falling squeeze stiffness (the summed magnitude of
        the translational i–j block, as :func:`jaxsusp.preconditioners._pair_weight`) join their particles'
        clusters while the union has ≤ ``kmax`` members. Writes, per particle, its compact cluster id (−1:
        alone) and slot (place in the cluster, members by index); per cluster its members and count.
        Returns the number of clusters of ≥ 2 particles."""
        npair = blocks.shape[0]
        w = np.empty(npair)
        live = np.empty(npair, np.int64)
        nlive = 0
        for p in range(npair):
            s = 0.0
            for r in range(2):
                for c in range(3, 5):
                    s += abs(blocks[p, r, c])
            w[p] = s
            if s > 0.0 and pi[p] != pj[p]:  # padded slots and pairs beyond the cut-off have zero blocks
                live[nlive] = p
                nlive += 1
        # falling weight to within 2^(1/8) (a counting sort on log2 w: O(P), no comparison sort; inside one
        # bin the pairs keep their slot order, so the grouping is deterministic)
        lo = np.inf
        for q in range(nlive):
            lo = min(lo, w[live[q]])
        key = np.empty(nlive, np.int64)
        nbin = 1
        for q in range(nlive):
            key[q] = int(8.0 * math.log2(w[live[q]] / lo))
            nbin = max(nbin, key[q] + 1)
        start = np.zeros(nbin + 1, np.int64)
        for q in range(nlive):
            start[nbin - key[q]] += 1  # bins in falling order
        for b in range(nbin):
            start[b + 1] += start[b]
        order = np.empty(nlive, np.int64)
        for q in range(nlive):
            b = nbin - 1 - key[q]
            order[start[b]] = live[q]
            start[b] += 1
        parent = np.arange(n)
        size = np.ones(n, np.int64)
        for q in range(nlive):
            p = order[q]
            ra = find(parent, pi[p])
            rb = find(parent, pj[p])
            if ra != rb and size[ra] + size[rb] <= kmax:
                if rb < ra:
                    ra, rb = rb, ra
                parent[rb] = ra
                size[ra] += size[rb]
        root_id = -np.ones(n, np.int64)
        nc = 0
        for a in range(n):
            r = find(parent, a)
            if size[r] < 2:
                cid[a] = -1
                slot[a] = 0
                continue
            if root_id[r] < 0:
                root_id[r] = nc
                counts[nc] = 0
                nc += 1
            c = root_id[r]
            cid[a] = c
            slot[a] = counts[c]
            members[c, counts[c]] = a
            counts[c] += 1
        return nc

    @njit
    def cluster_inverses(blocks, pi, pj, d, cid, slot, counts, nc, chol):
        """Exact inverses (in ``chol``) of each cluster's (3K × 3K) block of R_FU, by Cholesky L Lᵀ in place
        and L⁻ᵀ L⁻¹; NaN where a block is not SPD (CG then reports non-convergence)."""
        dim = chol.shape[1]
        for c in range(nc):
            for r in range(dim):
                for s in range(dim):
                    chol[c, r, s] = 0.0
        for a in range(d.shape[0]):
            c = cid[a]
            if c >= 0:
                o = 3 * slot[a]
                for r in range(3):
                    for s in range(3):
                        chol[c, o + r, o + s] = 0.5 * (d[a, r, s] + d[a, s, r])
        for p in range(blocks.shape[0]):
            i = pi[p]
            j = pj[p]
            c = cid[i]
            if i != j and c >= 0 and cid[j] == c:
                oi = 3 * slot[i]
                oj = 3 * slot[j]
                for r in range(3):
                    for s in range(3):
                        chol[c, oi + r, oj + s] += blocks[p, r, s + 3]
                        chol[c, oj + s, oi + r] += blocks[p, r, s + 3]
        li = np.zeros((dim, dim))  # L⁻¹, lower triangular
        for c in range(nc):
            k = 3 * counts[c]
            ok = True
            for r in range(k):  # in place, row by row: L[r, s] for s ≤ r
                for s in range(r + 1):
                    t = chol[c, r, s]
                    for q in range(s):
                        t -= chol[c, r, q] * chol[c, s, q]
                    if r == s:
                        if not t > 0.0:
                            ok = False
                            t = 1.0
                        chol[c, r, r] = math.sqrt(t)
                    else:
                        chol[c, r, s] = t / chol[c, s, s]
            for r in range(k):
                for t in range(r + 1):
                    v = 1.0 if r == t else 0.0
                    for q in range(t, r):
                        v -= chol[c, r, q] * li[q, t]
                    li[r, t] = v / chol[c, r, r]
            for r in range(k):  # M_c = (L Lᵀ)⁻¹ = L⁻ᵀ L⁻¹, symmetric, written over the factor
                for t in range(r + 1):
                    v = 0.0
                    for q in range(r, k):
                        v += li[q, r] * li[q, t]
                    if not ok:
                        v = np.nan
                    chol[c, r, t] = v
                    chol[c, t, r] = v

    @njit
    def precondition(minv, cid, members, counts, nc, cinv, r, z):
        """z = M r: the 3 × 3 inverse for particles alone, the cluster's inverse block for the others (an
        explicit inverse: a product vectorises, two triangular solves measured 4 × slower per application)."""
        n = r.shape[0]
        for a in range(n):
            if cid[a] < 0:
                for c in range(3):
                    z[a, c] = minv[a, c, 0] * r[a, 0] + minv[a, c, 1] * r[a, 1] + minv[a, c, 2] * r[a, 2]
        dim = cinv.shape[1]
        rc = np.empty(dim)
        for c in range(nc):
            k = counts[c]
            for s in range(k):
                a = members[c, s]
                rc[3 * s], rc[3 * s + 1], rc[3 * s + 2] = r[a, 0], r[a, 1], r[a, 2]
            for s in range(k):
                a = members[c, s]
                for e in range(3):
                    row = 3 * s + e
                    t = 0.0
                    for q in range(3 * k):
                        t += cinv[c, row, q] * rc[q]
                    z[a, e] = t

    @njit
    def pcg(blocks, pi, pj, drag, minv, cid, members, counts, nc, cinv, b, x0, rtol, maxiter, stabilise_every, x):
        """PCG into ``x`` (preconditioner: :func:`precondition`); returns (iterations, ‖r‖/‖b‖, converged)."""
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
                precondition(minv, cid, members, counts, nc, cinv, r, z)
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

    @njit
    def prepare(blocks, pi, pj, drag, kmax):
        """One step's preconditioner (block-Jacobi inverses, the greedy clusters of ≤ ``kmax`` and their
        inverses) and the packed operator: (minv, cid, slot, members, counts, nc, cinv, packed, qi, qj)."""
        n = drag.shape[0]
        minv = np.empty((n, 3, 3))
        d = block_jacobi(blocks, pi, pj, drag, minv)
        cid = -np.ones(n, np.int64)
        slot = np.zeros(n, np.int64)
        members = np.zeros((max(n // 2, 1), kmax), np.int64)
        counts = np.zeros(max(n // 2, 1), np.int64)
        nc = 0
        if kmax > 1:
            nc = greedy_clusters(blocks, pi, pj, n, kmax, cid, slot, members, counts)
        cinv = np.empty((max(nc, 1), 3 * kmax, 3 * kmax))
        if nc > 0:
            cluster_inverses(blocks, pi, pj, d, cid, slot, counts, nc, cinv)
        packed, qi, qj = pack(blocks, pi, pj)
        return minv, cid, slot, members, counts, nc, cinv, packed, qi, qj

    return types.SimpleNamespace(pack=pack, matvec=matvec, block_jacobi=block_jacobi, greedy_clusters=greedy_clusters,
                                 cluster_inverses=cluster_inverses, pcg=pcg, prepare=prepare)


CLUSTER_SIZE = {"block_jacobi": 1, "pairs": 2, "clusters": 4}  # largest preconditioner cluster per name
_CLUSTER_SIZE = CLUSTER_SIZE


class _Preconditioner(NamedTuple):
    minv: np.ndarray  # (N, 3, 3) inverse diagonal blocks (used for particles alone)
    cid: np.ndarray  # (N,) compact cluster id, −1: alone
    slot: np.ndarray  # (N,) place in the cluster
    members: np.ndarray  # (C, K)
    counts: np.ndarray  # (C,)
    nc: int
    cinv: np.ndarray  # (C, 3K, 3K) inverses of the clusters' blocks


def _prepare(blocks, pi, pj, drag, preconditioner="block_jacobi"):
    """The operator as the solves read it (packed non-zero symmetric blocks, float64) and its
    preconditioner, set up once for both solves of a step."""
    if preconditioner not in _CLUSTER_SIZE:
        raise ValueError(f"preconditioner must be one of {', '.join(_CLUSTER_SIZE)}, got {preconditioner!r}")
    kern = _kernels()
    blocks = np.ascontiguousarray(blocks, dtype=np.float64)
    drag = np.ascontiguousarray(drag, dtype=np.float64)
    pi, pj = np.ascontiguousarray(pi, dtype=np.int64), np.ascontiguousarray(pj, dtype=np.int64)
    minv, cid, slot, members, counts, nc, cinv, packed, qi, qj = kern.prepare(blocks, pi, pj, drag,
                                                                               _CLUSTER_SIZE[preconditioner])
    return (packed, qi, qj, drag), _Preconditioner(minv, cid, slot, members, counts, int(nc), cinv)


def _solve(operator, m, b, x0, rtol, maxiter, stabilise_every=_STABILISE_EVERY):
    x = np.empty(operator[3].shape)
    k, res, ok = _kernels().pcg(*operator, m.minv, m.cid, m.members, m.counts, m.nc, m.cinv,
                       np.ascontiguousarray(b, dtype=np.float64), np.ascontiguousarray(x0, dtype=np.float64),
                       float(rtol), int(maxiter), int(stabilise_every), x)
    return x, k, res, ok


def _matvec(operator, x, out):
    """out = R_FU x with a :func:`_prepare`d operator (tests)."""
    _kernels().matvec(*operator, np.ascontiguousarray(x, dtype=np.float64), out)


def grouping(blocks, pi, pj, drag, preconditioner="clusters"):
    """The host's particle clusters as :func:`jaxsusp.preconditioners.cluster_grouping` writes them: (N, 2)
    int32, column 0 the cluster's smallest member, column 1 the particle's slot (for tests and comparisons)."""
    _, m = _prepare(blocks, pi, pj, drag, preconditioner)
    rep = np.arange(m.cid.shape[0])
    inside = m.cid >= 0
    rep[inside] = m.members[m.cid[inside], 0]
    return np.stack([rep, m.slot], axis=1).astype(np.int32)


def pcg(blocks, pi, pj, drag, b, x0, rtol, maxiter, stabilise_every=_STABILISE_EVERY, preconditioner="block_jacobi"):
    """Host (numpy) entry: one PCG solve of R_FU x = b. Returns ``(x, iterations, residual, converged)``;
    padded pair slots (index ≥ N) must have been dropped or pointed at zero blocks. ``preconditioner``:
    ``"block_jacobi"`` (3 × 3 per particle), ``"pairs"`` or ``"clusters"`` (exact inverses on greedy
    clusters of ≤ 2 / ≤ 4 particles joined by their stiffest pair blocks)."""
    operator, m = _prepare(blocks, pi, pj, drag, preconditioner)
    return _solve(operator, m, b, x0, rtol, maxiter, stabilise_every)


def _host_pair(blocks, pi, pj, drag, b1, b0, x1, x0, rtol, maxiter, *, preconditioner):
    dtype = b1.dtype
    operator, m = _prepare(blocks, pi, pj, drag, preconditioner)  # one preconditioner for both solves
    out = []
    for b, x0_ in ((b1, x1), (b0, x0)):
        x, k, res, ok = _solve(operator, m, b, x0_, rtol, maxiter)
        out += [x.astype(dtype), np.int32(k), np.asarray(res, dtype), np.bool_(ok)]
    return tuple(out)


def solve_pair(op, b1, b0, x1, x0, *, rtol, maxiter: int, preconditioner: str = "block_jacobi"):
    """U'_1 and U'_0 (R_FU U' = b1, b0; warm starts x1, x0) in one host call; returns
    ``(u1, u0, info1, info0)`` as :func:`jaxsusp.mobility.solve_velocities` would, without derivatives."""
    if preconditioner not in _CLUSTER_SIZE:
        raise ValueError(f"preconditioner must be one of {', '.join(_CLUSTER_SIZE)}, got {preconditioner!r}")
    n = op.drag.shape[0]
    # padded slots point at particle n − 1 with zero blocks (pair_geometry): harmless in the loops
    vec = jax.ShapeDtypeStruct(b1.shape, b1.dtype)
    it, res, ok = (jax.ShapeDtypeStruct((), jnp.int32), jax.ShapeDtypeStruct((), b1.dtype),
                   jax.ShapeDtypeStruct((), jnp.bool_))
    u1, k1, r1, c1, u0, k0, r0, c0 = jax.pure_callback(
        functools.partial(_host_pair, preconditioner=preconditioner), (vec, it, res, ok, vec, it, res, ok),
        op.blocks, jnp.minimum(op.i, n - 1), jnp.minimum(op.j, n - 1), op.drag, b1, b0, x1, x0,
        jnp.asarray(rtol, b1.dtype), jnp.asarray(maxiter, jnp.int32), vmap_method="sequential",
    )
    return u1, u0, CGInfo(k1, r1, c1), CGInfo(k0, r0, c0)
