"""Cluster block-Jacobi preconditioners for the lubrication-dominated resistance operator.

Block-Jacobi on single particles leaves the stiff couplings between near-contact neighbours (squeeze
∝ 1/(h+δ)) to the iteration. Here the particles are grouped into clusters of up to 2 (``"pairs"``) or
4 (``"clusters"``) particles joined by the stiffest pair blocks, and the preconditioner is the exact
inverse of each cluster's (3K × 3K) diagonal block of R_FU — an SPD block-diagonal M, rebuilt every
evaluation from the current operator, so CG stays exact (only the iteration count changes).

Grouping without sequential code (jit, vmap): a greedy *handshake matching* — in each round every
unmatched node proposes to its unmatched neighbour of largest weight and mutual proposals are matched
(ties broken by the pair slot), a few rounds — first on particles (weights: the squeeze stiffness of the
pair block), then on the matched pairs (contracted graph; weight: the stiffest pair between them).
Measured on a steady N = 1000 state (BENCHMARKS.md): CG iterations at rtol 1e-4, warm started,
20 / 33 (block-Jacobi) → 13 / 23 (pairs) → 8 / 18 (clusters of ≤ 4, host greedy grouping).
"""

from __future__ import annotations

from typing import Callable, Literal

import jax
import jax.numpy as jnp
from jax import lax

__all__ = ["PreconditionerKind", "handshake_matching", "cluster_partition", "cluster_grouping", "cluster_block_jacobi", "spd_inverse"]

PreconditionerKind = Literal["block_jacobi", "pairs", "clusters", "jacobi", "none"]


def handshake_matching(a, b, w, n_nodes: int, rounds: int = 4):
    """Greedy parallel matching: ``mate`` (n_nodes,) int, −1 where unmatched.

    ``a, b`` (E,) endpoint node ids of the edges (a == b or w <= 0: ignored); ``w`` (E,) weights.
    Each round every unmatched node picks its heaviest edge to an unmatched node (ties: lowest slot);
    an edge picked by both ends is matched."""
    e = a.shape[0]
    slot = jnp.arange(e)
    ok0 = (a != b) & (w > 0)

    def one_round(_, mate):
        free = ok0 & (mate[a] < 0) & (mate[b] < 0)
        key = jnp.where(free, w, -jnp.inf)
        best_a = jax.ops.segment_max(key, a, n_nodes)
        best_b = jax.ops.segment_max(key, b, n_nodes)
        best = jnp.maximum(best_a, best_b)
        # the edge each node picks: its heaviest; ties → lowest slot
        cand = free & (key == best[a]) & (key == best[b])
        big = jnp.iinfo(jnp.int32).max
        pick_a = jax.ops.segment_min(jnp.where(free & (key == best[a]), slot, big), a, n_nodes)
        pick_b = jax.ops.segment_min(jnp.where(free & (key == best[b]), slot, big), b, n_nodes)
        pick = jnp.minimum(pick_a, pick_b)
        matched = cand & (pick[a] == slot) & (pick[b] == slot)
        mate = mate.at[jnp.where(matched, a, n_nodes)].set(jnp.where(matched, b, -1).astype(mate.dtype), mode="drop")
        return mate.at[jnp.where(matched, b, n_nodes)].set(jnp.where(matched, a, -1).astype(mate.dtype), mode="drop")

    return lax.fori_loop(0, rounds, one_round, -jnp.ones(n_nodes, jnp.int32))


def cluster_partition(i, j, w, n: int, levels: int = 2, rounds: int = 4):
    """(group (N,), slot (N,)): particles grouped into clusters of ≤ 2**levels by two matchings.

    ``group`` is the smallest particle index of the cluster, ``slot`` the particle's place in it
    (0 … 2**levels − 1)."""
    idx = jnp.arange(n, dtype=jnp.int32)
    mate = handshake_matching(i, j, w, n, rounds)
    rep = jnp.where(mate >= 0, jnp.minimum(idx, mate), idx)
    slot = jnp.where((mate >= 0) & (idx > mate), 1, 0).astype(jnp.int32)
    if levels >= 2:
        ga, gb = rep[i], rep[j]
        mate2 = handshake_matching(ga, gb, jnp.where(ga != gb, w, 0.0), n, rounds)
        rep2 = jnp.where(mate2[rep] >= 0, jnp.minimum(rep, mate2[rep]), rep)
        slot = slot + jnp.where(rep2 != rep, 2, 0).astype(jnp.int32)
        rep = rep2
    return rep, slot


def spd_inverse(a):
    """Inverses of a batch (B, d, d) of SPD matrices by Gauss-Jordan elimination without pivoting
    (stable for SPD), unrolled over the small static d and vectorised over B: on XLA:CPU several
    times faster than a batched Cholesky + solve for d ≤ 12. Symmetrised; a block that is not SPD
    gives non-finite values, which CG reports as non-convergence."""
    b, d, _ = a.shape
    m = jnp.concatenate([a, jnp.broadcast_to(jnp.eye(d, dtype=a.dtype), a.shape)], axis=2)
    for k in range(d):
        row = m[:, k, :] / m[:, k, k][:, None]
        m = m - m[:, :, k][:, :, None] * row[:, None, :]
        m = m.at[:, k, :].set(row)
    inv = m[:, :, d:]
    return 0.5 * (inv + jnp.swapaxes(inv, 1, 2))


def _pair_weight(blocks):
    """Stiffness of a pair block: the summed magnitude of its translational i–j coupling."""
    return jnp.sum(jnp.abs(blocks[:, 0:2, 3:5]), axis=(1, 2))


def cluster_grouping(op, levels: int = 2, rounds: int = 4) -> jax.Array:
    """The clusters of :func:`cluster_block_jacobi` for a
    :class:`jaxsusp.resistance.ResistanceOperator`: (N, 2) int32, column 0 the cluster's representative
    (smallest member index), column 1 the particle's slot in it (0 … 2**levels − 1).

    The grouping may be kept over several steps (the dynamics regroup at each neighbour-list rebuild and
    each chunk start): the blocks are always those of the current operator, so a stale grouping only
    costs iterations, never accuracy."""
    n = op.drag.shape[0]
    valid = op.i < n  # padded slots hold the sentinel
    i = jnp.where(valid, op.i, 0)
    j = jnp.where(valid, op.j, 0)
    w = jnp.where(valid, _pair_weight(op.blocks), 0.0)
    group, slot = cluster_partition(i, j, w, n, levels, rounds)
    return jnp.stack([group, slot], axis=1).astype(jnp.int32)


def cluster_block_jacobi(op, levels: int = 2, rounds: int = 4, grouping=None) -> Callable[[jax.Array], jax.Array]:
    """M = blockdiag over clusters of (R_FU restricted to the cluster)⁻¹, for a
    :class:`jaxsusp.resistance.ResistanceOperator`. Works on (N, 3) and (K, N, 3) residuals.

    ``grouping``: an (N, 2) array from :func:`cluster_grouping` (possibly from an earlier step); default:
    grouped here. Clusters of one particle use their 3 × 3 block; the others are compacted into
    ⌊N/2⌋ slots (a cluster of ≥ 2 has ≥ 2 members), so the (3K × 3K) inverses cost half of one per
    particle."""
    n = op.drag.shape[0]
    k = 2**levels
    d = 3 * k
    if grouping is None:
        grouping = cluster_grouping(op, levels, rounds)
    group, slot = grouping[:, 0], grouping[:, 1]
    valid = op.i < n
    i = jnp.where(valid, op.i, 0)
    j = jnp.where(valid, op.j, 0)
    dt = op.blocks.dtype
    idx = jnp.arange(n, dtype=jnp.int32)
    size = jnp.zeros(n, jnp.int32).at[group].add(1)
    multi_rep = (group == idx) & (size > 1)  # representatives of clusters of ≥ 2
    cap = max(n // 2, 1)
    cid_of_rep = jnp.cumsum(multi_rep.astype(jnp.int32)) - 1
    multi = size[group] > 1  # (N,) the particle sits in a cluster of ≥ 2
    cid = jnp.where(multi, cid_of_rep[group], cap)  # compact cluster index; cap = dropped
    diag = op.block_diagonal()  # (N, 3, 3)
    mats = jnp.zeros((cap, d, d), dt)
    r3 = jnp.arange(3)
    rows = 3 * slot[:, None] + r3[None, :]  # (N, 3)
    mats = mats.at[cid[:, None, None], rows[:, :, None], rows[:, None, :]].add(diag, mode="drop")
    same = valid & (group[i] == group[j]) & multi[i]
    off = op.blocks[:, 0:3, 3:6]  # the i–j block of the pair
    ci = jnp.where(same, cid[i], cap)  # dropped when not in one cluster
    ri = 3 * slot[i][:, None] + r3[None, :]
    rj = 3 * slot[j][:, None] + r3[None, :]
    mats = mats.at[ci[:, None, None], ri[:, :, None], rj[:, None, :]].add(off, mode="drop")
    mats = mats.at[ci[:, None, None], rj[:, :, None], ri[:, None, :]].add(jnp.swapaxes(off, 1, 2), mode="drop")
    # empty slots (and unused compact clusters): identity on the diagonal keeps every block SPD
    occupied = jnp.zeros((cap, k), bool).at[cid, slot].set(True, mode="drop")
    occ_rows = jnp.repeat(occupied, 3, axis=1)  # (cap, d)
    mats = mats + jnp.where(occ_rows, 0.0, 1.0)[:, :, None] * jnp.eye(d, dtype=dt)[None]
    inv = spd_inverse(mats)
    single_inv = spd_inverse(jnp.where(multi[:, None, None], jnp.eye(3, dtype=dt)[None], diag))  # (N, 3, 3)
    # each particle's 3 rows of its cluster's inverse and the indices of its cluster's members:
    # z_i = Σ_m inv[c_i][slot_i, m] r_{member m} (36 multiply-adds per particle per application)
    members = jnp.full((cap + 1, k), n, jnp.int32).at[cid, slot].set(idx, mode="drop")
    cl = jnp.minimum(cid, cap - 1)
    inv_rows = jnp.where(multi[:, None, None], inv.reshape(cap, k, 3, d)[cl, slot], 0.0)  # (N, 3, d)
    mem_i = members[cid]  # (N, k); singletons: the padding row (all n)

    def apply_one(r):
        rp = jnp.concatenate([r, jnp.zeros((1, 3), r.dtype)])  # row n = padding (empty slots)
        rc = rp[mem_i].reshape(n, d)
        z = jnp.einsum("nab,nb->na", inv_rows, rc, precision=lax.Precision.HIGHEST)
        z = z + jnp.where(multi[:, None], 0.0, jnp.einsum("nab,nb->na", single_inv, r, precision=lax.Precision.HIGHEST))
        return z.astype(r.dtype)

    def apply(r):
        if r.ndim == 3:
            return jnp.stack([apply_one(r[q]) for q in range(r.shape[0])])
        return apply_one(r)

    return apply
