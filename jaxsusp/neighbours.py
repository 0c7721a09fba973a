"""Fixed-capacity, size-aware neighbour lists in a Lees-Edwards box.

A pair (i < j) is listed when its centre distance is below its own cutoff plus
a Verlet skin::

    r_ij < (a_i + a_j)(1 + h_cut/2) + skin,

i.e. scaled gap h_ij = 2(r_ij − a_i − a_j)/(a_i + a_j) < h_cut at build time
(lubrication uses h_cut up to 0.5..1). The list holds indices only;
displacements are recomputed with the minimum image every step.

Search: an O(N) cell list in the fractional coordinates of the sheared
lattice (edges (lx, 0) and (t ly, ly), |t| ≤ lx/(2 ly)). Cells are sized for
the worst tilt, so one static grid serves every strain, and for an ensemble
the grid is sized on the smallest box. Where the box holds fewer than 3
cells a side, an O(N²) search is used instead (chosen at allocation, stated
in :class:`NeighbourSpec`).

Overflow is never silent: :func:`build` sets ``overflow`` when the pair
capacity or a cell's capacity is exceeded; the host functions
:func:`allocate` and :func:`rebuild` re-allocate and redo the work.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import partial
from typing import NamedTuple, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from . import pair_physics as _pp
from ._validation import check_finite, check_positions, check_positive_array
from .lees_edwards import Box, minimum_image

__all__ = [
    "NeighbourSpec",
    "NeighbourList",
    "NeighbourOverflowError",
    "make_spec",
    "build",
    "allocate",
    "rebuild",
    "needs_rebuild",
    "pair_cutoffs",
    "capacity_bucket",
]

_CAPACITY_BUCKET = 256


class NeighbourOverflowError(RuntimeError):
    """Raised when re-allocation cannot make the neighbour list fit."""


@dataclass(frozen=True)
class NeighbourSpec:
    """Static (shape-determining) description of a neighbour list.

    ``ncx, ncy``: cell grid in fractional coordinates (0, 0 means O(N²) search);
    ``cell_capacity``: slots per cell; ``capacity``: pair slots;
    ``h_cut``: scaled-gap cutoff; ``skin``: Verlet skin (length units);
    ``r_cut_max``: largest pair cutoff without skin, 2 a_max (1 + h_cut/2).
    """

    n: int
    capacity: int
    h_cut: float
    skin: float
    r_cut_max: float
    ncx: int = 0
    ncy: int = 0
    cell_capacity: int = 0

    @property
    def method(self) -> str:
        return "cell" if self.ncx >= 3 and self.ncy >= 3 else "brute"

    @property
    def r_list(self) -> float:
        return self.r_cut_max + self.skin


class NeighbourList(NamedTuple):
    """Pair list i < j of fixed capacity; padded slots hold the sentinel ``n``.

    ``count`` is the number of pairs found (it may exceed the capacity, in
    which case ``overflow`` is set and the list is incomplete);
    ``max_occupancy`` the fullest cell (cell search only); ``reference`` and
    ``reference_strain`` the positions and strain at build time (skin check).
    """

    i: jax.Array
    j: jax.Array
    count: jax.Array
    overflow: jax.Array
    max_occupancy: jax.Array
    reference: jax.Array
    reference_strain: jax.Array

    @property
    def mask(self) -> jax.Array:
        return self.i < self.reference.shape[-2]


def capacity_bucket(x: float, bucket: int = _CAPACITY_BUCKET) -> int:
    return int(max(bucket, bucket * math.ceil(x / bucket)))


def pair_cutoffs(radii_i, radii_j, h_cut):
    """Centre-distance cutoff (a_i + a_j)(1 + h_cut/2) for scaled gap h_cut."""
    return (radii_i + radii_j) * (1.0 + 0.5 * h_cut)


def make_spec(
    n: int,
    radii_max: float,
    boxes: Sequence[Box],
    h_cut: float = 0.5,
    skin: float = 0.5,
    capacity: int | None = None,
    cell_capacity: int | None = None,
    method: str = "auto",
    number_density: float | None = None,
) -> NeighbourSpec:
    """A :class:`NeighbourSpec` valid for every box in ``boxes`` (any strain).

    The cell grid is sized on the smallest lx and ly at the worst tilt. Initial
    capacities are estimates; :func:`allocate` grows them on overflow.
    """
    h_cut = check_finite("h_cut", h_cut)
    if not 0.0 <= h_cut <= 4.0:
        raise ValueError(f"h_cut must be in [0, 4], got {h_cut}")
    skin = check_finite("skin", skin)
    if skin < 0:
        raise ValueError(f"skin must be >= 0, got {skin}")
    if method not in ("auto", "cell", "brute"):
        raise ValueError(f"method must be 'auto', 'cell' or 'brute', got {method!r}")
    lx = min(float(b.lx) for b in boxes)
    ly = min(float(b.ly) for b in boxes)
    r_cut_max = 2.0 * float(radii_max) * (1.0 + 0.5 * h_cut)
    r_list = r_cut_max + skin
    if r_list >= 0.5 * min(lx, ly):
        raise ValueError(
            f"box too small for the neighbour cutoff: r_list = {r_list:.4g} must be < "
            f"min(lx, ly)/2 = {0.5 * min(lx, ly):.4g}; use more particles, or a smaller h_cut/skin"
        )
    t_max = max(float(b.lx) / (2.0 * float(b.ly)) for b in boxes)
    ncx = int(math.floor(lx / (r_list * math.sqrt(1.0 + t_max * t_max))))
    ncy = int(math.floor(ly / r_list))
    use_cells = ncx >= 3 and ncy >= 3 and method != "brute"
    if method == "cell" and not use_cells:
        raise ValueError(f"method='cell' needs >= 3 cells a side, box allows {ncx} x {ncy}")
    rho = number_density if number_density is not None else n / (lx * ly)
    if capacity is None:
        # expected pairs within r_list for a homogeneous system, with headroom
        capacity = capacity_bucket(1.3 * 0.5 * n * rho * math.pi * r_list**2 + 64)
    if not use_cells:
        return NeighbourSpec(n, int(capacity), h_cut, skin, r_cut_max)
    if cell_capacity is None:
        mean_occ = n / (ncx * ncy)
        cell_capacity = int(math.ceil(mean_occ + 4.0 * math.sqrt(mean_occ) + 4))
    return NeighbourSpec(n, int(capacity), h_cut, skin, r_cut_max, ncx, ncy, int(cell_capacity))


def _compact(spec: NeighbourSpec, i_cand, j_cand, mask):
    """Fixed-capacity compaction of candidate pairs, sorted by key i (n+1) + j."""
    n = spec.n
    flat = mask.ravel()
    count = jnp.sum(flat, dtype=jnp.int32)
    (idx,) = jnp.nonzero(flat, size=spec.capacity, fill_value=0)
    valid = jnp.arange(spec.capacity) < count
    i = jnp.where(valid, i_cand.ravel()[idx], n).astype(jnp.int32)
    j = jnp.where(valid, j_cand.ravel()[idx], n).astype(jnp.int32)
    key = i.astype(jnp.int64 if jax.config.jax_enable_x64 else jnp.int32) * (n + 1) + j
    order = jnp.argsort(key)
    return i[order], j[order], count


def _within(spec, positions, radii, box, i, j):
    dr, _ = minimum_image(box, positions[j] - positions[i])
    r2 = jnp.sum(dr * dr, axis=-1)
    rc = pair_cutoffs(radii[i], radii[j], spec.h_cut) + spec.skin
    return r2 < rc * rc


def _build_brute(spec, positions, radii, box):
    n = spec.n
    ii, jj = jnp.triu_indices(n, k=1)
    mask = _within(spec, positions, radii, box, ii, jj)
    i, j, count = _compact(spec, ii, jj, mask)
    return i, j, count, jnp.int32(0), jnp.asarray(False)


def _cell_index(spec, positions, box):
    t = box.tilt()
    x, y = positions[:, 0], positions[:, 1]
    u = jnp.mod((x - t * y) / box.lx, 1.0)
    v = jnp.mod(y / box.ly, 1.0)
    cx = jnp.clip(jnp.floor(u * spec.ncx).astype(jnp.int32), 0, spec.ncx - 1)
    cy = jnp.clip(jnp.floor(v * spec.ncy).astype(jnp.int32), 0, spec.ncy - 1)
    return cx, cy


def _build_cells(spec, positions, radii, box):
    n, ncx, ncy, m = spec.n, spec.ncx, spec.ncy, spec.cell_capacity
    ncells = ncx * ncy
    cx, cy = _cell_index(spec, positions, box)
    cell = cy * ncx + cx
    order = jnp.argsort(cell)
    sorted_cell = cell[order]
    start = jnp.searchsorted(sorted_cell, jnp.arange(ncells, dtype=sorted_cell.dtype))
    rank = jnp.arange(n) - start[sorted_cell]
    max_occ = jnp.max(rank) + 1
    table = jnp.full((ncells, m), n, dtype=jnp.int32)
    table = table.at[sorted_cell, rank].set(order.astype(jnp.int32), mode="drop")
    offs = jnp.array([(dx, dy) for dy in (-1, 0, 1) for dx in (-1, 0, 1)], dtype=jnp.int32)
    ncx_ = jnp.mod(cx[:, None] + offs[None, :, 0], ncx)
    ncy_ = jnp.mod(cy[:, None] + offs[None, :, 1], ncy)
    cand = table[ncy_ * ncx + ncx_].reshape(n, 9 * m)
    i_cand = jnp.broadcast_to(jnp.arange(n, dtype=jnp.int32)[:, None], cand.shape)
    real = cand < n
    jc = jnp.where(real, cand, 0)
    mask = real & (jc > i_cand) & _within(spec, positions, radii, box, i_cand, jc)
    i, j, count = _compact(spec, i_cand, jc, mask)
    return i, j, count, max_occ.astype(jnp.int32), max_occ > m


@partial(jax.jit, static_argnums=0)
def build(spec: NeighbourSpec, positions, radii, box: Box) -> NeighbourList:
    """Build the pair list (jit; vmap-able over positions, radii and box).

    ``overflow`` is set if ``count > spec.capacity`` or a cell overflowed; the
    list is then incomplete and must be rebuilt with a larger spec (see
    :func:`allocate`).
    """
    positions = jnp.asarray(positions)
    radii = jnp.asarray(radii, dtype=positions.dtype)
    if spec.method == "cell":
        i, j, count, max_occ, cell_over = _build_cells(spec, positions, radii, box)
    else:
        i, j, count, max_occ, cell_over = _build_brute(spec, positions, radii, box)
    overflow = (count > spec.capacity) | cell_over
    strain = jnp.asarray(box.strain, dtype=positions.dtype)
    return NeighbourList(i, j, count, overflow, max_occ, positions, strain)


@partial(jax.jit, static_argnums=0)
def needs_rebuild(spec: NeighbourSpec, nlist: NeighbourList, positions, box: Box):
    """Verlet criterion under shear: True when a pair outside the list may now be within cutoff.

    With D the largest non-affine displacement since the build (minimum image
    of x − x₀ − Δγ y₀ e_x) and Δγ the strain increment, a pair's separation
    changed by at most 2D + |Δγ| (r_cut_max + 2D); the list is safe while that
    stays below the skin.
    """
    dgam = box.strain - nlist.reference_strain
    x0 = nlist.reference
    affine = jnp.stack([dgam * x0[:, 1], jnp.zeros_like(x0[:, 1])], axis=-1)
    d, _ = minimum_image(box, positions - x0 - affine)
    d2 = jnp.max(jnp.sum(d * d, axis=-1))
    dmax = jnp.sqrt(jnp.where(d2 > 0, d2, 1.0)) * (d2 > 0)
    return _pp.verlet_stale(dmax, dgam, spec.r_cut_max, spec.skin)


def _grow(spec: NeighbourSpec, nlist: NeighbourList, headroom: float) -> NeighbourSpec:
    count = int(np.max(np.asarray(nlist.count)))
    occ = int(np.max(np.asarray(nlist.max_occupancy)))
    capacity = spec.capacity
    if count > spec.capacity:
        capacity = capacity_bucket(headroom * count)
    cell_capacity = spec.cell_capacity
    if spec.method == "cell" and occ > spec.cell_capacity:
        cell_capacity = int(math.ceil(headroom * occ)) + 1
    return replace(spec, capacity=capacity, cell_capacity=cell_capacity)


def rebuild(
    spec: NeighbourSpec,
    positions,
    radii,
    box: Box,
    headroom: float = 1.25,
    max_tries: int = 8,
    batched: bool = False,
) -> tuple[NeighbourSpec, NeighbourList]:
    """Host-side build that never drops pairs: on overflow, grow the spec and retry.

    ``batched=True`` builds for a stacked ensemble (leading axis on positions,
    radii and box leaves) with one shared capacity. Returns the (possibly
    larger) spec and the list. Capacities are rounded up to multiples of 256
    so that re-allocations reuse compiled programs.
    """
    fn = jax.vmap(build, in_axes=(None, 0, 0, 0)) if batched else build
    for _ in range(max_tries):
        nlist = fn(spec, positions, radii, box)
        if not bool(np.any(np.asarray(nlist.overflow))):
            return spec, nlist
        spec = _grow(spec, nlist, headroom)
    raise NeighbourOverflowError(
        f"neighbour list still overflowing after {max_tries} re-allocations "
        f"(capacity {spec.capacity}, cell capacity {spec.cell_capacity}); "
        "positions may be non-finite or collapsed onto each other"
    )


def allocate(
    positions,
    radii,
    box: Box,
    h_cut: float = 0.5,
    skin: float = 0.5,
    capacity: int | None = None,
    method: str = "auto",
    headroom: float = 1.25,
) -> tuple[NeighbourSpec, NeighbourList]:
    """Choose a spec for this system and build a complete list (host side).

    ``positions`` (N, 2) or (M, N, 2) for an ensemble of M members that share N
    (then ``radii`` is (M, N) or (N,), and ``box`` a Box whose leaves have
    shape (M,)). The returned capacity has ``headroom`` over the count.
    """
    pos = np.asarray(positions, dtype=np.float64)
    batched = pos.ndim == 3
    n = pos.shape[-2]
    if batched:
        rad = np.broadcast_to(np.asarray(radii, dtype=np.float64), pos.shape[:-1])
        for p, r in zip(pos, rad):
            check_positions(p, n)
            check_positive_array("radii", r)
        lxs = np.broadcast_to(np.asarray(box.lx, dtype=float), (pos.shape[0],))
        lys = np.broadcast_to(np.asarray(box.ly, dtype=float), (pos.shape[0],))
        boxes = [Box(float(a), float(b)) for a, b in zip(lxs, lys)]
        strains = np.broadcast_to(np.asarray(box.strain, dtype=float), (pos.shape[0],))
        box = Box(jnp.asarray(lxs), jnp.asarray(lys), jnp.asarray(strains))
        rad_arg = jnp.asarray(rad)
    else:
        check_positions(pos, n)
        rad = check_positive_array("radii", radii)
        if rad.shape[0] != n:
            raise ValueError(f"radii must have length {n}, got {rad.shape[0]}")
        boxes = [box]
        rad_arg = jnp.asarray(rad)
    spec = make_spec(n, float(np.max(rad)), boxes, h_cut, skin, capacity, method=method)
    spec, nlist = rebuild(spec, jnp.asarray(pos), rad_arg, box, headroom, batched=batched)
    count = int(np.max(np.asarray(nlist.count)))
    if capacity is None and spec.capacity > capacity_bucket(headroom * count):
        # the density estimate (from the largest radius) is generous for polydisperse systems: every pair
        # kernel and matvec runs over the capacity, so keep only the headroom (overflow re-allocates)
        spec = replace(spec, capacity=capacity_bucket(headroom * count))
        spec, nlist = rebuild(spec, jnp.asarray(pos), rad_arg, box, headroom, batched=batched)
    return spec, nlist
