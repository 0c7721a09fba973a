"""Per-snapshot rigidity analysis: f_rig, cluster sizes, the largest cluster, and a Fig. 1b plot.

Works from arrays (positions, radii, box, contact pairs with a contact state), so it needs
nothing from the simulator; an HDF5 snapshot group is read into the same arrays by the caller.
Contact states are integer codes, by default ``STATE_NONE = 0`` (no frictional contact: no bond),
``STATE_SLIDING = 1`` (one bond) and ``STATE_NONSLIDING = 2`` (two bonds); other encodings are
passed as keyword arguments. Colours follow the paper's Fig. 1b: particles in rigid clusters red,
other particles with at least one frictional (sliding or non-sliding) contact blue, the rest grey.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

from .order import rigid_fraction
from .pebble import RigidityResult, rigid_clusters

__all__ = [
    "STATE_NONE",
    "STATE_SLIDING",
    "STATE_NONSLIDING",
    "FIG1B_COLORS",
    "SnapshotRigidity",
    "contacts_from_states",
    "analyze_contacts",
    "analyze_snapshot",
    "cluster_size_distribution",
    "snapshot_colors",
    "plot_snapshot",
]

STATE_NONE = 0
STATE_SLIDING = 1
STATE_NONSLIDING = 2

FIG1B_COLORS = {"rigid": "tab:red", "frictional": "tab:blue", "other": "tab:gray"}


@dataclass(frozen=True)
class SnapshotRigidity:
    """Rigidity of one snapshot.

    ``f_rig``: with the boundary rule (paper); ``f_rig_all``: every particle of a rigid cluster
    counted. ``n_i``: per particle, boundary rule applied. ``cluster_sizes``: sizes of the rigid
    clusters, largest first; ``largest_cluster``: its size (0 if none) and ``largest_fraction``
    that size over N. ``frictional``: per particle, in at least one frictional contact.
    ``z_frictional``: mean number of frictional contacts per particle. ``contacts``: the
    ``(i, j, sliding)`` list given to the pebble game; ``rigidity``: its full result.
    """

    n_particles: int
    f_rig: float
    f_rig_all: float
    n_i: np.ndarray
    cluster_sizes: list[int]
    largest_cluster: int
    largest_fraction: float
    frictional: np.ndarray
    z_frictional: float
    contacts: list[tuple[int, int, bool]]
    rigidity: RigidityResult

    @property
    def n_clusters(self) -> int:
        return len(self.cluster_sizes)


def contacts_from_states(
    pairs,
    states,
    *,
    none: int = STATE_NONE,
    sliding: int = STATE_SLIDING,
    non_sliding: int = STATE_NONSLIDING,
) -> list[tuple[int, int, bool]]:
    """Frictional contacts ``(i, j, sliding)`` from an (M, 2) pair array and M state codes.

    Pairs whose state is ``none`` are dropped; an unknown code is a ValueError."""
    p = np.asarray(pairs)
    st = np.asarray(states)
    if p.size == 0 and st.size == 0:
        return []
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"pairs must have shape (M, 2), got {p.shape}")
    if st.shape != (p.shape[0],):
        raise ValueError(f"states must have shape ({p.shape[0]},), got {st.shape}")
    if not np.issubdtype(p.dtype, np.integer):
        raise ValueError(f"pairs must be integers, got dtype {p.dtype}")
    known = (st == none) | (st == sliding) | (st == non_sliding)
    if not known.all():
        bad = np.unique(st[~known])
        raise ValueError(
            f"unknown contact state code(s) {bad.tolist()}; expected none={none}, "
            f"sliding={sliding}, non_sliding={non_sliding}"
        )
    keep = st != none
    return [
        (int(i), int(j), bool(s == sliding))
        for (i, j), s in zip(p[keep].tolist(), st[keep].tolist())
    ]


def analyze_contacts(
    n_particles: int, contacts: Iterable[Sequence], *, k: int = 3, l: int = 3
) -> SnapshotRigidity:
    """Rigidity of a snapshot given directly as a frictional contact list ``(i, j, sliding)``."""
    contacts = [tuple(c) for c in contacts]
    res = rigid_clusters(n_particles, contacts, k=k, l=l)
    n = res.n_particles
    rule = rigid_fraction(res, contacts, exclude_boundary=True)
    frictional = np.zeros(n, dtype=bool)
    degree = 0
    for i, j, _ in contacts:
        frictional[i] = frictional[j] = True
        degree += 2
    sizes = res.cluster_sizes
    largest = sizes[0] if sizes else 0
    return SnapshotRigidity(
        n_particles=n,
        f_rig=rule.f_rig,
        f_rig_all=res.n_rigid_particles / n if n else float("nan"),
        n_i=rule.n_i,
        cluster_sizes=sizes,
        largest_cluster=largest,
        largest_fraction=largest / n if n else float("nan"),
        frictional=frictional,
        z_frictional=degree / n if n else float("nan"),
        contacts=contacts,
        rigidity=res,
    )


def _check_configuration(positions, radii, n: int) -> None:
    pos = np.asarray(positions)
    rad = np.asarray(radii)
    if pos.shape != (n, 2):
        raise ValueError(f"positions must have shape ({n}, 2), got {pos.shape}")
    if rad.shape != (n,):
        raise ValueError(f"radii must have shape ({n},), got {rad.shape}")


def analyze_snapshot(
    positions,
    radii,
    box,
    pairs,
    states,
    *,
    k: int = 3,
    l: int = 3,
    none: int = STATE_NONE,
    sliding: int = STATE_SLIDING,
    non_sliding: int = STATE_NONSLIDING,
) -> SnapshotRigidity:
    """Rigidity of one snapshot from the simulator's arrays.

    ``positions`` (N, 2) and ``radii`` (N,) fix N and are checked (the analysis itself is
    topological); ``box`` (with ``lx``, ``ly``, ``strain``) is only needed for plotting and may
    be None. ``pairs`` (M, 2) and ``states`` (M,) are the contact list and its state codes."""
    rad = np.asarray(radii)
    if rad.ndim != 1:
        raise ValueError(f"radii must be one-dimensional, got shape {rad.shape}")
    n = rad.shape[0]
    _check_configuration(positions, rad, n)
    contacts = contacts_from_states(
        pairs, states, none=none, sliding=sliding, non_sliding=non_sliding
    )
    return analyze_contacts(n, contacts, k=k, l=l)


def cluster_size_distribution(
    snapshots: Iterable[SnapshotRigidity],
) -> tuple[np.ndarray, np.ndarray]:
    """Pooled rigid-cluster sizes over snapshots: ``(sizes, counts)``, sizes ascending."""
    allsizes = [s for snap in snapshots for s in snap.cluster_sizes]
    if not allsizes:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    sizes, counts = np.unique(np.asarray(allsizes, dtype=np.int64), return_counts=True)
    return sizes, counts


def snapshot_colors(
    snap: SnapshotRigidity, exclude_boundary: bool = False, colors: dict | None = None
) -> list[str]:
    """Per-particle colours as in Fig. 1b: rigid red, frictional contact blue, others grey.

    ``exclude_boundary=True`` paints only the particles counted in f_rig (n_i = 1) red."""
    c = {**FIG1B_COLORS, **(colors or {})}
    if exclude_boundary:
        rigid = snap.n_i.astype(bool)
    else:
        rigid = np.asarray(snap.rigidity.particle_cluster) >= 0
    return [
        c["rigid"] if r else (c["frictional"] if f else c["other"])
        for r, f in zip(rigid.tolist(), snap.frictional.tolist())
    ]


def plot_snapshot(
    positions,
    radii,
    box,
    snap: SnapshotRigidity,
    *,
    ax=None,
    path: str | None = None,
    title: str | None = None,
    exclude_boundary: bool = False,
    legend: bool = True,
    colors: dict | None = None,
):
    """Draw a snapshot coloured as Fig. 1b with :func:`jaxsusp.plotting.draw_configuration`: rigid
    particles red, other particles with a frictional (sliding or non-sliding) contact blue, the rest grey, with a
    legend saying so (``legend=False`` leaves it out; ``colors`` overrides :data:`FIG1B_COLORS`).

    Returns the matplotlib axes; writes a PNG when ``path`` is given."""
    from jaxsusp.plotting import draw_configuration

    _check_configuration(positions, radii, snap.n_particles)
    if title is None:
        title = f"f_rig = {snap.f_rig:.3f} (all rigid: {snap.f_rig_all:.3f})"
    names = {"rigid": "rigid (pebble game)", "frictional": "frictional contact, not rigid",
             "other": "no frictional contact"}
    legend = {names[k]: v for k, v in {**FIG1B_COLORS, **(colors or {})}.items()} if legend else None
    return draw_configuration(
        np.asarray(positions, dtype=float),
        np.asarray(radii, dtype=float),
        box,
        colors=snapshot_colors(snap, exclude_boundary=exclude_boundary, colors=colors),
        ax=ax,
        path=path,
        title=title,
        legend=legend,
    )
