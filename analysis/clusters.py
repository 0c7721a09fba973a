"""Geometry of rigid clusters: radii of gyration in a Lees-Edwards box and the second-moment correlation length.

The paper's ξ (``analysis.structure.correlation_length``) reads g(r) − 1 of the rigid particles at an
arbitrary level (1 %). Percolation theory's own definition needs no level (Stauffer & Aharony, ch. 2):
the correlation length is the mean distance between two sites of the same *finite* cluster,

    ξ² = Σ_s 2 R_s² s² n_s / Σ_s s² n_s,

with R_s² the radius of gyration (mean squared distance from the cluster's centre) of a cluster of s
particles. Here the sums run over the clusters of every snapshot (a ratio of sums over snapshots).
Clusters that wrap around the periodic box have no finite radius — they are the spanning ("infinite")
cluster and are left out; ``exclude_largest`` also leaves out each snapshot's largest cluster, the usual
finite-size convention above the threshold.

Radii of gyration are computed on unwrapped positions: each cluster is walked along its own contacts
(breadth first), every step by the minimum-image displacement of the contact (``analysis.structure``'s
sliding-brick rule, exact for contacts shorter than half the box). A contact that closes a loop with an
unwrapped displacement different from its minimum image marks a wrapping cluster.

Error of ξ: block jackknife over contiguous blocks of snapshots (``n_blocks``), so that correlated
snapshots of one trajectory are not counted as independent; tested for coverage on synthetic snapshots
of known truth (``tests/test_clusters.py``).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable, Sequence
from typing import NamedTuple

import numpy as np

from jaxsusp.lees_edwards import Box

from ._checks import _check_int
from .structure import min_image_np

__all__ = ["ClusterGeometry", "ClusterCorrelationLength", "cluster_geometry", "cluster_correlation_length"]


class ClusterGeometry(NamedTuple):
    """Per cluster of one snapshot: ``size`` (s), ``rg2`` (R_s², NaN when wrapping), ``wraps``."""

    label: np.ndarray
    size: np.ndarray
    rg2: np.ndarray
    wraps: np.ndarray


class ClusterCorrelationLength(NamedTuple):
    xi: float
    xi_err: float
    n_snapshots: int
    n_clusters: int  # finite clusters used
    n_wrapping: int  # clusters left out because they wrap the box
    n_blocks: int


def _pairs(contacts: Iterable[Sequence], n: int) -> np.ndarray:
    out = [(int(c[0]), int(c[1])) for c in contacts]
    arr = np.asarray(out, dtype=np.int64).reshape(-1, 2)
    if arr.size and (arr.min() < 0 or arr.max() >= n):
        raise ValueError(f"contacts must index particles 0 … {n - 1}")
    return arr


def cluster_geometry(positions, box: Box, particle_cluster, contacts, *, tol: float = 1e-6) -> ClusterGeometry:
    """Size, radius of gyration and wrapping flag of every cluster of one snapshot.

    ``positions`` (N, 2); ``particle_cluster`` (N,) cluster label per particle (−1: in none, as
    :class:`analysis.pebble.RigidityResult`'s ``particle_cluster``); ``contacts`` items ``(i, j, ...)``,
    the contacts that hold the clusters together (the network given to the pebble game). A cluster is
    walked along the contacts whose two ends carry its label. ``tol``: mismatch (in length units) above
    which a closed loop counts as wrapping."""
    x = np.asarray(positions, dtype=float)
    if x.ndim != 2 or x.shape[1] != 2:
        raise ValueError(f"positions must be (N, 2), got shape {x.shape}")
    n = x.shape[0]
    lab = np.asarray(particle_cluster, dtype=np.int64).reshape(-1)
    if lab.shape[0] != n:
        raise ValueError(f"particle_cluster must have N = {n} entries, got {lab.shape[0]}")
    pairs = _pairs(contacts, n)
    labels = np.unique(lab[lab >= 0])
    adj: dict[int, list[tuple[int, np.ndarray]]] = {}
    if pairs.size:
        same = (lab[pairs[:, 0]] >= 0) & (lab[pairs[:, 0]] == lab[pairs[:, 1]])
        p = pairs[same]
        d = min_image_np(box, x[p[:, 1]] - x[p[:, 0]])
        for (i, j), dij in zip(p.tolist(), d):
            adj.setdefault(i, []).append((j, dij))
            adj.setdefault(j, []).append((i, -dij))
    size = np.zeros(labels.size, dtype=np.int64)
    rg2 = np.full(labels.size, np.nan)
    wraps = np.zeros(labels.size, dtype=bool)
    for c, label in enumerate(labels.tolist()):
        members = np.nonzero(lab == label)[0]
        size[c] = members.size
        unwrapped = {int(members[0]): x[members[0]].copy()}
        queue = deque([int(members[0])])
        while queue:
            i = queue.popleft()
            for j, dij in adj.get(i, ()):
                want = unwrapped[i] + dij
                if j not in unwrapped:
                    unwrapped[j] = want
                    queue.append(j)
                elif np.max(np.abs(unwrapped[j] - want)) > tol:
                    wraps[c] = True
        if len(unwrapped) != members.size:
            raise ValueError(f"cluster {label} is not connected by the given contacts "
                             f"({len(unwrapped)} of {members.size} members reached)")
        if not wraps[c]:
            u = np.array(list(unwrapped.values()))
            rg2[c] = float(np.mean(np.sum((u - u.mean(axis=0)) ** 2, axis=1)))
    return ClusterGeometry(labels, size, rg2, wraps)


def _sums(geoms: Sequence[ClusterGeometry], exclude_largest: bool):
    num = np.zeros(len(geoms))
    den = np.zeros(len(geoms))
    used = wrapped = 0
    for k, g in enumerate(geoms):
        keep = ~g.wraps
        if exclude_largest and g.size.size:
            keep &= np.arange(g.size.size) != int(np.argmax(g.size))
        s, r2 = g.size[keep].astype(float), g.rg2[keep]
        num[k] = np.sum(2.0 * r2 * s**2)
        den[k] = np.sum(s**2)
        used += int(keep.sum())
        wrapped += int(g.wraps.sum())
    return num, den, used, wrapped


def cluster_correlation_length(
    geometries: Sequence[ClusterGeometry], *, exclude_largest: bool = False, n_blocks: int = 10
) -> ClusterCorrelationLength:
    """ξ = √(Σ 2 R_s² s² / Σ s²) over the finite clusters of all snapshots (``geometries``: one
    :func:`cluster_geometry` per snapshot, in time order), error by a block jackknife over ``n_blocks``
    contiguous blocks of snapshots (fewer when there are fewer snapshots; NaN for one)."""
    geoms = list(geometries)
    if not geoms:
        raise ValueError("geometries must hold at least one snapshot")
    n_blocks = _check_int("n_blocks", n_blocks, 2)
    num, den, used, wrapped = _sums(geoms, exclude_largest)
    if den.sum() <= 0:
        return ClusterCorrelationLength(float("nan"), float("nan"), len(geoms), used, wrapped, 0)
    xi = math.sqrt(num.sum() / den.sum())
    b = min(n_blocks, len(geoms))
    if b < 2:
        return ClusterCorrelationLength(xi, float("nan"), len(geoms), used, wrapped, b)
    block = np.array_split(np.arange(len(geoms)), b)
    bn = np.array([num[ix].sum() for ix in block])
    bd = np.array([den[ix].sum() for ix in block])
    loo = []
    for k in range(b):
        dd = bd.sum() - bd[k]
        loo.append(math.sqrt((bn.sum() - bn[k]) / dd) if dd > 0 else np.nan)
    loo = np.asarray(loo)
    err = math.sqrt((b - 1) / b * np.nansum((loo - np.nanmean(loo)) ** 2))
    return ClusterCorrelationLength(xi, err, len(geoms), used, wrapped, b)
