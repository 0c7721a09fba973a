"""One campaign point from its trajectory: the per-snapshot rigidity series and the row of statistics.

Used by the rigidity campaigns (``scripts/rigidity_campaign.py``; data format ``results/rigidity/``,
docs/conventions.md "Campaign data"). Everything here reads the HDF5 file through
:mod:`analysis.trajectory`, so it needs nothing from the simulator.

Per snapshot (steady state: strain ≥ ``transient``):

* ``f_rig`` (boundary rule), ``f_rig_incl`` (every particle of a rigid cluster), ``n_rigid``,
  ``n_contacts`` (frictional contacts), ``n_sliding``, ``largest_cluster`` (particles);
* ``f_rig_lfdem``: the same snapshot with each sliding contact relabelled non-sliding with
  probability ``LFDEM_RELABEL`` (the rate at which LF-DEM's written states mislabel sliding
  contacts, ``../shared/reference/lfdem_n500/README.md``: 1 − 0.063/0.180), seeded per snapshot;
* ``f_rig_nosliding``: every sliding contact relabelled (the bound of that artefact);
* ``xi2_num``, ``xi2_den``: Σ 2 R_s² s² and Σ s² over the finite (not box-wrapping) rigid clusters, and
  ``xi2_num_top``, ``xi2_den_top`` the largest cluster's share of them (0 when it wraps), so that the
  second-moment correlation length (``analysis.clusters``) can be recomputed from the committed series
  with or without the largest cluster.
* ``pairs`` (``PointSeries.pairs``): the histogram of pair distances between rigid particles (boundary
  rule) in bins of ``PAIR_BIN`` up to min(L/2, ``PAIR_RMAX``), with its ideal-gas normalisation, from
  which the paper's g(r) and its ξ follow (:func:`xi_from_pairs`; the campaign commits it as
  ``pairs/<member>.csv``, :func:`write_pairs_csv`).
* ``cluster_sizes`` (``PointSeries.cluster_sizes``): the sizes (particles) of every rigid cluster of the
  snapshot, from which the cluster-size distribution n_s and its exponent τ follow
  (:mod:`analysis.cluster_exponents`); the campaign commits it summed over ``CLUSTER_BLOCKS`` consecutive
  blocks of snapshots as ``clusters/<member>.csv`` (:func:`write_clusters_csv`), so that its errors can be
  block-bootstrapped.

Per point: means with errors from Sokal's τ_int (``analysis.critical``), χ = N Var(m) with a
moving-block bootstrap error, Eq. 13 as written, η_r from the rheology (8 strain blocks), the
number of independent samples S/(2τ_int), and ``xi_cluster`` = √(Σ xi2_num / Σ xi2_den) with a block
jackknife error (10 blocks of snapshots).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

import warnings

from jaxsusp.lees_edwards import Box

from .clusters import ClusterGeometry, cluster_correlation_length, cluster_geometry
from .correlated import autocorrelation_time
from .order import order_parameter
from .snapshots import STATE_NONSLIDING, STATE_SLIDING, analyze_snapshot
from .structure import (PairHistogram, SeriesCorrelationLength, concat_histograms, correlation_length_from_histogram,
                        pair_correlation_from_histogram, pair_histogram, tail_window)
from .trajectory import iter_snapshots, read_rheology

__all__ = ["CLUSTER_BLOCKS", "ClusterBlocks", "LFDEM_RELABEL", "PAIR_BIN", "PAIR_RMAX", "SERIES_COLUMNS", "PointSeries",
           "cluster_blocks", "point_cluster_sizes", "point_pairs", "point_series", "point_row", "read_clusters_csv",
           "read_pairs_csv", "steady_eta", "write_clusters_csv", "write_pairs_csv", "xi_from_pairs", "xi_from_series"]

LFDEM_RELABEL = 1.0 - 0.063 / 0.180  # ≈ 0.65: fraction of sliding contacts LF-DEM writes as non-sliding

SERIES_COLUMNS = (
    "strain", "f_rig", "f_rig_incl", "n_rigid", "n_contacts", "n_sliding", "largest_cluster",
    "f_rig_lfdem", "f_rig_nosliding", "xi2_num", "xi2_den", "xi2_num_top", "xi2_den_top",
)  # fmt: skip


PAIR_BIN = 0.5  # bin width of the rigid-pair histogram (length unit of the positions)
PAIR_RMAX = 40.0  # its largest distance (or L/2, the minimum-image limit, if smaller)
XI_GR_R_LO = 4.0  # the tail of g(r) − 1 starts here, in rms radii (two diameters: past the contact shells)
XI_GR_MIN_TAIL = 4.0  # and spans at least this many rms radii (two diameters), else "no tail"


class PointSeries(NamedTuple):
    n_particles: int
    columns: dict  # name -> (S,) array, SERIES_COLUMNS
    pairs: PairHistogram | None = None  # rigid-pair histogram per snapshot (rows as columns["strain"])
    a_rms: float = float("nan")  # rms radius of the particles (length unit of the positions)
    cluster_sizes: list | None = None  # per snapshot, the sizes of its rigid clusters (particles)


def _pair_edges(box: Box) -> np.ndarray:
    r_max = min(PAIR_RMAX, 0.5 * min(box.lx, box.ly))
    return np.arange(0.0, math.floor(r_max / PAIR_BIN + 1e-9) * PAIR_BIN + 0.5 * PAIR_BIN, PAIR_BIN)


def _a_rms(snap) -> float:
    return float(np.sqrt(np.mean(np.asarray(snap.radii, float) ** 2)))


def relabel_states(states: np.ndarray, rate: float, rng) -> np.ndarray:
    st = states.copy()
    sl = st == STATE_SLIDING
    flip = sl & (rng.random(st.shape[0]) < rate)
    st[flip] = STATE_NONSLIDING
    return st


def point_series(path, transient: float, *, relabel_rate: float = LFDEM_RELABEL, seed: int = 0) -> PointSeries:
    """Per-snapshot rigidity series of a trajectory over strain ≥ ``transient``."""
    cols = {k: [] for k in SERIES_COLUMNS}
    n = None
    hists, a_rms, sizes = [], float("nan"), []
    for k, snap in enumerate(iter_snapshots(path, min_strain=transient)):
        n = snap.radii.shape[0]
        a_rms = _a_rms(snap)
        r = analyze_snapshot(snap.positions, snap.radii, None, snap.pairs, snap.states)
        hists.append(_rigid_pairs(snap, r))
        sizes.append(np.asarray(r.cluster_sizes, dtype=np.int64))
        rng = np.random.default_rng([seed, k])
        r_lf = analyze_snapshot(snap.positions, snap.radii, None, snap.pairs, relabel_states(snap.states, relabel_rate, rng))
        r_ns = analyze_snapshot(snap.positions, snap.radii, None, snap.pairs, relabel_states(snap.states, 1.0, rng))
        fr = snap.states > 0
        cols["strain"].append(snap.strain)
        cols["f_rig"].append(r.f_rig)
        cols["f_rig_incl"].append(r.f_rig_all)
        cols["n_rigid"].append(r.rigidity.n_rigid_particles)
        cols["n_contacts"].append(int(fr.sum()))
        cols["n_sliding"].append(int((snap.states == STATE_SLIDING).sum()))
        cols["largest_cluster"].append(r.largest_cluster)
        cols["f_rig_lfdem"].append(r_lf.f_rig)
        cols["f_rig_nosliding"].append(r_ns.f_rig)
        for key, v in zip(("xi2_num", "xi2_den", "xi2_num_top", "xi2_den_top"), _xi2_terms(snap, r.rigidity)):
            cols[key].append(v)
    if n is None:
        raise ValueError(f"{path}: no snapshot at strain >= {transient}")
    return PointSeries(n, {k: np.asarray(v, dtype=float) for k, v in cols.items()}, concat_histograms(hists), a_rms,
                       sizes)


def _rigid_pairs(snap, r) -> PairHistogram:
    box = Box(*snap.box)
    return pair_histogram(snap.positions, box, subset=np.asarray(r.n_i) == 1, edges=_pair_edges(box))


def point_pairs(path, transient: float) -> tuple[np.ndarray, PairHistogram, float, dict]:
    """(strain, rigid-pair histogram, a_rms, xi2 sums) of a trajectory over strain ≥ ``transient``: the
    ``pairs`` of :func:`point_series` and its ``xi2_*`` columns alone (one pebble game per snapshot), for
    run files recorded before they existed."""
    strain, hists, a_rms = [], [], float("nan")
    xi2 = {k: [] for k in ("xi2_num", "xi2_den", "xi2_num_top", "xi2_den_top")}
    for snap in iter_snapshots(path, min_strain=transient):
        a_rms = _a_rms(snap)
        r = analyze_snapshot(snap.positions, snap.radii, None, snap.pairs, snap.states)
        hists.append(_rigid_pairs(snap, r))
        for key, v in zip(xi2, _xi2_terms(snap, r.rigidity)):
            xi2[key].append(v)
        strain.append(snap.strain)
    if not hists:
        raise ValueError(f"{path}: no snapshot at strain >= {transient}")
    return np.asarray(strain, float), concat_histograms(hists), a_rms, {k: np.asarray(v, float) for k, v in xi2.items()}


def _bin_name(lo: float, hi: float) -> str:
    return f"bin_{lo:g}_{hi:g}"


def write_pairs_csv(path, strain, hist: PairHistogram, a_rms: float) -> None:
    """One row per snapshot: ``strain, a_rms, norm, n_rigid, density`` and the pair count of each bin
    (columns ``bin_<lo>_<hi>``); the committed form of :attr:`PointSeries.pairs`."""
    import csv

    e = hist.edges
    head = ["strain", "a_rms", "norm", "n_rigid", "density"] + [_bin_name(e[k], e[k + 1]) for k in range(e.size - 1)]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(head)
        for k in range(hist.counts.shape[0]):
            w.writerow([f"{float(strain[k]):.8g}", f"{a_rms:.8g}", f"{hist.norm[k]:.10g}", int(hist.n_subset[k]),
                        f"{hist.density[k]:.10g}"] + [int(c) for c in hist.counts[k]])


def read_pairs_csv(path) -> tuple[np.ndarray, PairHistogram, float]:
    """(strain, histogram, a_rms) from :func:`write_pairs_csv`'s file."""
    import csv

    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    head, data = rows[0], np.array(rows[1:], dtype=float)
    if (head[:5] != ["strain", "a_rms", "norm", "n_rigid", "density"] or len(head) < 6 or data.ndim != 2
            or data.shape[0] < 1):
        raise ValueError(f"{path}: not a pairs file of write_pairs_csv")
    bins = [tuple(float(v) for v in h.split("_")[1:]) for h in head[5:]]
    edges = np.array([b[0] for b in bins] + [bins[-1][1]])
    hist = PairHistogram(edges, data[:, 5:], data[:, 2], data[:, 3], data[:, 4], np.ones(data.shape[0]))
    return data[:, 0], hist, float(data[0, 1])


CLUSTER_BLOCKS = 10  # consecutive blocks of snapshots in the committed cluster-size file


class ClusterBlocks(NamedTuple):
    """The committed cluster-size distribution of one point: ``n_particles``, per block of consecutive
    snapshots ``strain_from``, ``strain_to``, ``n_snapshots`` (B,) and ``counts`` (B, N + 1): the number of
    rigid clusters of each size (particles) summed over the block's snapshots."""

    n_particles: int
    strain_from: np.ndarray
    strain_to: np.ndarray
    n_snapshots: np.ndarray
    counts: np.ndarray


def cluster_blocks(strain, sizes, n_particles: int, n_blocks: int = CLUSTER_BLOCKS) -> ClusterBlocks:
    """Sum per-snapshot cluster sizes (a list of integer arrays) over ``n_blocks`` consecutive blocks."""
    strain = np.asarray(strain, float)
    if len(sizes) != strain.size or strain.size == 0:
        raise ValueError(f"sizes ({len(sizes)} snapshots) and strain ({strain.size}) must match and be non-empty")
    edges = np.linspace(0, strain.size, min(n_blocks, strain.size) + 1).round().astype(int)
    counts = np.zeros((edges.size - 1, n_particles + 1), np.int64)
    for b in range(edges.size - 1):
        for k in range(edges[b], edges[b + 1]):
            s = np.asarray(sizes[k], np.int64)
            if s.size and (s.min() < 1 or s.max() > n_particles):
                raise ValueError(f"cluster sizes must lie in 1..{n_particles}, got {s.min()}..{s.max()}")
            counts[b] += np.bincount(s, minlength=n_particles + 1)
    return ClusterBlocks(n_particles, strain[edges[:-1]], strain[edges[1:] - 1], np.diff(edges), counts)


def point_cluster_sizes(path, transient: float) -> tuple[np.ndarray, list, int]:
    """(strain, per-snapshot rigid-cluster sizes, N) of a trajectory over strain ≥ ``transient`` (one pebble
    game per snapshot), for run files analysed before the sizes were kept."""
    strain, sizes, n = [], [], 0
    for snap in iter_snapshots(path, min_strain=transient):
        n = snap.radii.shape[0]
        r = analyze_snapshot(snap.positions, snap.radii, None, snap.pairs, snap.states)
        sizes.append(np.asarray(r.cluster_sizes, np.int64))
        strain.append(snap.strain)
    if not sizes:
        raise ValueError(f"{path}: no snapshot at strain >= {transient}")
    return np.asarray(strain, float), sizes, n


def write_clusters_csv(path, blocks: ClusterBlocks) -> None:
    """One row per block: ``strain_from, strain_to, n_snapshots, n_particles, counts`` with ``counts`` the
    non-zero entries as ``size:count`` separated by spaces; the committed form of the cluster sizes."""
    import csv

    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["strain_from", "strain_to", "n_snapshots", "n_particles", "counts"])
        for b in range(blocks.counts.shape[0]):
            nz = np.flatnonzero(blocks.counts[b])
            w.writerow([f"{blocks.strain_from[b]:.8g}", f"{blocks.strain_to[b]:.8g}", int(blocks.n_snapshots[b]),
                        blocks.n_particles, " ".join(f"{k}:{blocks.counts[b, k]}" for k in nz)])


def read_clusters_csv(path) -> ClusterBlocks:
    """:func:`write_clusters_csv`'s file back as :class:`ClusterBlocks`."""
    import csv

    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows or rows[0] != ["strain_from", "strain_to", "n_snapshots", "n_particles", "counts"] or len(rows) < 2:
        raise ValueError(f"{path}: not a clusters file of write_clusters_csv")
    n = int(rows[1][3])
    counts = np.zeros((len(rows) - 1, n + 1), np.int64)
    for b, row in enumerate(rows[1:]):
        for item in row[4].split():
            k, c = item.split(":")
            counts[b, int(k)] = int(c)
    col = np.array([[float(r[0]), float(r[1]), float(r[2])] for r in rows[1:]])
    return ClusterBlocks(n, col[:, 0], col[:, 1], col[:, 2].astype(int), counts)


def xi_from_pairs(hist: PairHistogram, a_rms: float) -> SeriesCorrelationLength:
    """The paper's correlation length (g(r) of rigid particles normalised by their density, exponential fit
    of the tail of g − 1, ξ where g − 1 = 0.01) with the tail from ``XI_GR_R_LO`` rms radii to the last bin
    before g − 1, averaged over one diameter, reaches 0 (:func:`analysis.structure.tail_window`), at least
    ``XI_GR_MIN_TAIL`` rms radii long (else ValueError "no tail"); errors: influence series with τ_int,
    and the paper's propagation."""
    r_lo = XI_GR_R_LO * a_rms
    width = hist.edges[1] - hist.edges[0]
    # a tail of at least two diameters (above φ_c the rigid set is nearly uniform: no tail, say so)
    window = tail_window(pair_correlation_from_histogram(hist), r_lo, smooth=2.0 * a_rms,
                         min_points=int(math.ceil(XI_GR_MIN_TAIL * a_rms / width)) + 1)  # bin centres spanning it
    return correlation_length_from_histogram(hist, r_lo=r_lo, window=window)


def _xi2_terms(snap, rigidity) -> tuple[float, float, float, float]:
    """(Σ 2R²s², Σ s²) over the finite rigid clusters of one snapshot and the largest cluster's share."""
    try:
        g = cluster_geometry(snap.positions, Box(*snap.box), rigidity.particle_cluster, snap.pairs)
    except ValueError as e:  # a rigid cluster not connected by the snapshot's contacts: say so, record NaN
        warnings.warn(f"strain {snap.strain:.4f}: no cluster geometry ({e})", RuntimeWarning, stacklevel=3)
        return (float("nan"),) * 4
    if g.size.size == 0:
        return 0.0, 0.0, 0.0, 0.0
    fin = ~g.wraps
    s = g.size.astype(float)
    num, den = float(np.sum(2.0 * g.rg2[fin] * s[fin] ** 2)), float(np.sum(s[fin] ** 2))
    top = int(np.argmax(g.size))
    if g.wraps[top]:
        return num, den, 0.0, 0.0
    return num, den, float(2.0 * g.rg2[top] * s[top] ** 2), float(s[top] ** 2)


def xi_from_series(columns: dict, exclude_largest: bool = False, n_blocks: int = 10):
    """Second-moment correlation length of a point from its per-snapshot sums (committed series), with the
    block-jackknife error of :func:`analysis.clusters.cluster_correlation_length`."""
    num = np.asarray(columns["xi2_num"], float) - (np.asarray(columns["xi2_num_top"], float) if exclude_largest else 0)
    den = np.asarray(columns["xi2_den"], float) - (np.asarray(columns["xi2_den_top"], float) if exclude_largest else 0)
    ok = np.isfinite(num) & np.isfinite(den)
    # one pseudo-cluster per snapshot carries the snapshot's sums: s² = den, 2R²s² = num
    geoms = [ClusterGeometry(np.zeros(1), np.array([math.sqrt(d)]), np.array([nu / (2.0 * d) if d > 0 else 0.0]),
                             np.zeros(1, bool)) for nu, d in zip(num[ok], den[ok])]
    return cluster_correlation_length(geoms, n_blocks=n_blocks)


def steady_eta(path, transient: float, n_blocks: int = 8) -> tuple[float, float, float]:
    """(η_r, error, steps per strain) over strain ≥ ``transient`` (absolute): the run file's one rule,
    :func:`jaxsusp.run_file.steady_eta_r`."""
    from jaxsusp.run_file import steady_eta_r

    rh = read_rheology(path)
    s, g, sig, dt = rh["strain"], rh["shear_rate"], rh["sigma_xy"], rh["dt"]
    m = s >= transient
    if m.sum() < 2 * n_blocks:
        return float("nan"), float("nan"), float("nan")
    eta, err, _ = steady_eta_r(s[m], g[m], dt[m], sig[m], transient=0.0, n_blocks=n_blocks)
    return eta, err, float(m.sum() / max(s[m][-1] - s[m][0], 1e-300))

def _mean_err(x: np.ndarray) -> tuple[float, float]:
    if x.shape[0] < 2:
        return float(np.mean(x)), float("nan")
    a = autocorrelation_time(x)
    return float(np.mean(x)), float(a.err_mean)


def point_row(series: PointSeries, path, transient: float) -> dict:
    """The statistics of one point (the ``points.csv`` columns that come from the trajectory)."""
    c, n = series.columns, series.n_particles
    op = order_parameter(c["f_rig"], n)
    op_lf = order_parameter(c["f_rig_lfdem"], n)
    op_ns = order_parameter(c["f_rig_nosliding"], n)
    incl, incl_err = _mean_err(c["f_rig_incl"])
    z, z_err = _mean_err(2.0 * c["n_contacts"] / n)
    nc = np.maximum(c["n_contacts"], 1)
    sl, sl_err = _mean_err(c["n_sliding"] / nc)
    lc, lc_err = _mean_err(c["largest_cluster"] / n)
    eta, eta_err, sps = steady_eta(path, transient)
    xi = xi_from_series(c)
    return {
        "strain_from": float(c["strain"][0]), "strain_to": float(c["strain"][-1]),
        "n_snapshots": int(c["strain"].shape[0]),
        "f_rig": op.f, "f_rig_err": op.f_err, "f_rig_incl": incl, "f_rig_incl_err": incl_err,
        "chi": op.chi, "chi_err": op.chi_err, "chi_eq13": op.chi_eq13,
        "tau_int": op.tau_int, "n_independent": op.n_snapshots / (2.0 * op.tau_int),
        "z": z, "z_err": z_err, "sliding_fraction": sl, "sliding_fraction_err": sl_err,
        "largest_cluster": lc, "largest_cluster_err": lc_err,
        "eta_r": eta, "eta_r_err": eta_err, "steps_per_strain": sps,
        "f_rig_lfdem": op_lf.f, "f_rig_lfdem_err": op_lf.f_err, "chi_lfdem": op_lf.chi, "chi_lfdem_err": op_lf.chi_err,
        "f_rig_nosliding": op_ns.f, "f_rig_nosliding_err": op_ns.f_err,
        "chi_nosliding": op_ns.chi, "chi_nosliding_err": op_ns.chi_err,
        "xi_cluster": xi.xi, "xi_cluster_err": xi.xi_err,
    }  # fmt: skip
