"""Velocities of a campaign point: the gradient-direction velocity correlation C_vy(r) (the paper's appendix,
Eq. (A1), Fig. 11) and the speeds of rigid against non-rigid particles (the quantitative form of Fig. 6, the issue's "Fig. 5"), in
blocks of consecutive steady snapshots.

Units: lengths in the scene's length a (the campaigns take a = the rms radius), velocities in units of γ̇ a —
each snapshot's non-affine velocities (the run file's ``velocities``: the flow u_x = γ̇ y taken off) divided by
that snapshot's shear rate, since stress control lets γ̇ fluctuate from step to step and a few slow snapshots
would otherwise dominate. C_vy(r) = (1/N) Σ_{i<j} v_yi v_yj δ(r − r_ij) per snapshot
(:func:`analysis.structure.velocity_correlation`), averaged over a block's snapshots. Rigid particles are those
of a rigid cluster by the boundary rule (``n_i > 0``, :mod:`analysis.snapshots`).

Per point the blocks go to ``<results>/velocity/<member>.csv`` (one row per block and bin: ``block,
strain_from, strain_to, n_snapshots, quantity, lo, hi, value``; quantities ``c_vy`` (per r bin),
``speed_rigid`` and ``speed_nonrigid`` (counts of |v| / γ̇a per log bin) and the scalars ``v2_y``,
``n_rigid``, ``n_nonrigid``, ``sum_speed_rigid``, ``sum_speed_nonrigid``). :func:`pool_cvy` pools blocks over
seeds into C_vy(r) with block errors; :func:`crossing` and :func:`minimum` give the zero crossing and the
anticorrelation minimum with a block-bootstrap error. :func:`velocity_map` keeps one snapshot (the last steady
one) for a Fig. 6-style map: ``<results>/velocity_maps/<member>.csv`` (:func:`write_map_csv`).
"""

from __future__ import annotations

import csv
import math
import os
from typing import NamedTuple, Sequence

import numpy as np

from jaxsusp import Box

from .snapshots import analyze_snapshot
from .structure import velocity_correlation
from .trajectory import iter_snapshots, read_rheology

__all__ = ["VELOCITY_BLOCKS", "R_MAX", "N_BINS", "SPEED_EDGES", "VelocityBlocks", "point_velocity",
           "write_velocity_csv", "read_velocity_csv", "PooledCvy", "pool_cvy", "crossing", "minimum", "plateau",
           "speed_summary", "SPEED_QUANTILES", "histogram_quantile", "VelocityMap", "velocity_map", "write_map_csv", "read_map_csv"]

VELOCITY_BLOCKS = 10  # blocks of consecutive steady snapshots per point (0.3 strain each at 4 strain, 0.02 apart)
R_MAX = 30.0  # in units of a: below half the box side (32.6 at N = 1000, φ = 0.74, a = rms radius)
N_BINS = 120
SPEED_EDGES = np.logspace(-3, 1.5, 46)  # |v| / (γ̇ a)


class VelocityBlocks(NamedTuple):
    strain_from: np.ndarray  # (B,)
    strain_to: np.ndarray
    n_snapshots: np.ndarray  # (B,) int
    r_edges: np.ndarray  # (R + 1,)
    c_vy: np.ndarray  # (B, R) block mean of C_vy(r), (γ̇ a)² per unit length
    v2_y: np.ndarray  # (B,) block mean of <v_y²>
    speed_edges: np.ndarray
    speed_rigid: np.ndarray  # (B, S) counts
    speed_nonrigid: np.ndarray
    n_rigid: np.ndarray  # (B,) particle-snapshots
    n_nonrigid: np.ndarray
    sum_speed_rigid: np.ndarray  # (B,)
    sum_speed_nonrigid: np.ndarray


def _shear_rates(path, strains: np.ndarray) -> np.ndarray:
    """The shear rate a snapshot's velocities carry: that of the step that ended at its strain (a record holds
    the strain a step starts from, its dt and its rate: strain + dt · rate is where it ends)."""
    rh = read_rheology(path)
    s, g = np.asarray(rh["strain"]), np.asarray(rh["shear_rate"])
    end = s + np.asarray(rh["dt"]) * g
    k = np.clip(np.searchsorted(end, strains), 0, end.size - 1)
    k = np.where((k > 0) & (np.abs(end[k - 1] - strains) < np.abs(end[k] - strains)), k - 1, k)
    bad = np.abs(end[k] - strains) > 1e-9 * np.maximum(1.0, np.abs(strains))
    if np.any(bad):
        raise ValueError(f"{path}: no recorded step ends at snapshot strain {strains[bad][0]:.8g}")
    return g[k]


def point_velocity(path, transient: float, *, n_blocks: int = VELOCITY_BLOCKS, r_max: float | None = None,
                   n_bins: int = N_BINS) -> VelocityBlocks:
    """C_vy(r) and rigid / non-rigid speeds of a run file's steady snapshots (strain ≥ ``transient``), in
    ``n_blocks`` blocks of consecutive snapshots (the last ones fewer if the count does not divide).
    ``r_max`` defaults to :data:`R_MAX` or half the smaller box side, whichever is smaller."""
    snaps = list(iter_snapshots(path, transient))
    if len(snaps) < n_blocks:
        raise ValueError(f"{path}: {len(snaps)} steady snapshots, fewer than n_blocks = {n_blocks}")
    strains = np.array([s.strain for s in snaps])
    rates = _shear_rates(path, strains)
    if not np.all(np.isfinite(rates) & (rates > 0)):
        raise ValueError(f"{path}: a steady snapshot has a non-positive or non-finite shear rate")
    if r_max is None:
        lx, ly, _ = snaps[0].box
        r_max = min(R_MAX, 0.5 * min(lx, ly))
    edges = np.linspace(0.0, r_max, n_bins + 1)
    c_snap, v2, sp_r, sp_n, nr, nn, sr, sn = [], [], [], [], [], [], [], []
    for snap, rate in zip(snaps, rates):
        v = snap.velocities[:, :2] / rate
        box = Box(*snap.box)
        vc = velocity_correlation(snap.positions, v, box, component=1, r_max=r_max, n_bins=n_bins)
        c_snap.append(vc.c)
        v2.append(float(np.mean(v[:, 1] ** 2)))
        rig = analyze_snapshot(snap.positions, snap.radii, snap.box, snap.pairs, snap.states)
        mask = np.asarray(rig.n_i) > 0
        speed = np.hypot(v[:, 0], v[:, 1])
        sp_r.append(np.histogram(speed[mask], SPEED_EDGES)[0])
        sp_n.append(np.histogram(speed[~mask], SPEED_EDGES)[0])
        nr.append(int(mask.sum()))
        nn.append(int((~mask).sum()))
        sr.append(float(speed[mask].sum()))
        sn.append(float(speed[~mask].sum()))
    parts = np.array_split(np.arange(len(snaps)), n_blocks)

    def block(x, reduce=np.mean):
        x = np.asarray(x)
        return np.array([reduce(x[p], axis=0) for p in parts])

    return VelocityBlocks(
        np.array([strains[p[0]] for p in parts]), np.array([strains[p[-1]] for p in parts]),
        np.array([p.size for p in parts]), edges, block(c_snap), block(v2), SPEED_EDGES.copy(),
        block(sp_r, np.sum), block(sp_n, np.sum), block(nr, np.sum), block(nn, np.sum), block(sr, np.sum),
        block(sn, np.sum))


_SCALARS = ("v2_y", "n_rigid", "n_nonrigid", "sum_speed_rigid", "sum_speed_nonrigid")


class VelocityMap(NamedTuple):
    """One snapshot for a Fig. 6-style map: positions and radii (units of a), non-affine velocities in units
    of γ̇ a, the rigid mask (boundary rule), the box (lx, ly, strain) and the snapshot's strain and γ̇."""

    strain: float
    shear_rate: float
    box: tuple
    positions: np.ndarray  # (N, 2)
    radii: np.ndarray  # (N,)
    velocities: np.ndarray  # (N, 2) / (γ̇ a)
    rigid: np.ndarray  # (N,) bool


_MAP_COLUMNS = ("x", "y", "radius", "vx", "vy", "rigid")


def velocity_map(path, transient: float) -> VelocityMap:
    """The map of the run's **last** steady snapshot (a fixed rule, not a chosen snapshot)."""
    snap = None
    for snap in iter_snapshots(path, transient):
        pass
    if snap is None:
        raise ValueError(f"{path}: no snapshot after strain {transient:g}")
    rate = float(_shear_rates(path, np.array([snap.strain]))[0])
    if not (math.isfinite(rate) and rate > 0):
        raise ValueError(f"{path}: the last snapshot's shear rate is {rate}")
    rig = analyze_snapshot(snap.positions, snap.radii, snap.box, snap.pairs, snap.states)
    return VelocityMap(snap.strain, rate, tuple(float(b) for b in snap.box), np.asarray(snap.positions[:, :2]),
                       np.asarray(snap.radii), np.asarray(snap.velocities[:, :2]) / rate, np.asarray(rig.n_i) > 0)


def write_map_csv(path, m: VelocityMap) -> None:
    """One row per particle; the first line a comment with the strain, shear rate and box."""
    tmp = f"{path}.tmp"
    with open(tmp, "w", newline="") as f:
        f.write(f"# strain={m.strain:.10g} shear_rate={m.shear_rate:.10g} lx={m.box[0]:.10g} ly={m.box[1]:.10g} "
                f"box_strain={m.box[2]:.10g}\n")
        w = csv.writer(f)
        w.writerow(_MAP_COLUMNS)
        for (x, y), r, (vx, vy), q in zip(m.positions, m.radii, m.velocities, m.rigid):
            w.writerow([f"{x:.8g}", f"{y:.8g}", f"{r:.8g}", f"{vx:.6g}", f"{vy:.6g}", int(q)])
    os.replace(tmp, path)


def read_map_csv(path) -> VelocityMap:
    with open(path, newline="") as f:
        head = f.readline()
        if not head.startswith("# "):
            raise ValueError(f"{path}: no '# strain=...' header line")
        meta = dict(kv.split("=") for kv in head[2:].split())
        rows = list(csv.DictReader(f))
    col = {c: np.array([float(r[c]) for r in rows]) for c in _MAP_COLUMNS}
    return VelocityMap(float(meta["strain"]), float(meta["shear_rate"]),
                       (float(meta["lx"]), float(meta["ly"]), float(meta["box_strain"])),
                       np.stack([col["x"], col["y"]], axis=1), col["radius"], np.stack([col["vx"], col["vy"]], axis=1),
                       col["rigid"].astype(bool))


def write_velocity_csv(path, vb: VelocityBlocks) -> None:
    """One row per block and bin (long format), replaced atomically."""
    tmp = f"{path}.tmp"
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["block", "strain_from", "strain_to", "n_snapshots", "quantity", "lo", "hi", "value"])
        for b in range(vb.strain_from.size):
            head = [b, f"{vb.strain_from[b]:.10g}", f"{vb.strain_to[b]:.10g}", int(vb.n_snapshots[b])]
            for q, edges, vals in (("c_vy", vb.r_edges, vb.c_vy[b]), ("speed_rigid", vb.speed_edges, vb.speed_rigid[b]),
                                   ("speed_nonrigid", vb.speed_edges, vb.speed_nonrigid[b])):
                for k, v in enumerate(vals):
                    w.writerow(head + [q, f"{edges[k]:.10g}", f"{edges[k + 1]:.10g}", f"{v:.8g}"])
            for q in _SCALARS:
                w.writerow(head + [q, "", "", f"{float(getattr(vb, q)[b]):.10g}"])
    os.replace(tmp, path)


def read_velocity_csv(path) -> VelocityBlocks:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{path}: no rows")
    nb = 1 + max(int(r["block"]) for r in rows)
    meta = {int(r["block"]): r for r in rows}
    by = {}
    for r in rows:
        by.setdefault(r["quantity"], {}).setdefault(int(r["block"]), []).append(r)

    def edges(q):
        rr = by[q][0]
        return np.array([float(r["lo"]) for r in rr] + [float(rr[-1]["hi"])])

    def arr(q):
        return np.array([[float(r["value"]) for r in by[q][b]] for b in range(nb)])

    def scal(q):
        return np.array([float(by[q][b][0]["value"]) for b in range(nb)])

    return VelocityBlocks(
        np.array([float(meta[b]["strain_from"]) for b in range(nb)]),
        np.array([float(meta[b]["strain_to"]) for b in range(nb)]),
        np.array([int(meta[b]["n_snapshots"]) for b in range(nb)]), edges("c_vy"), arr("c_vy"), scal("v2_y"),
        edges("speed_rigid"), arr("speed_rigid"), arr("speed_nonrigid"), scal("n_rigid"), scal("n_nonrigid"),
        scal("sum_speed_rigid"), scal("sum_speed_nonrigid"))


class PooledCvy(NamedTuple):
    r: np.ndarray  # bin centres
    c_vy: np.ndarray  # snapshot-weighted mean over all blocks of all seeds
    c_vy_err: np.ndarray  # its standard error: block scatter, inflated for the blocks' lag-1 correlation
    blocks: np.ndarray  # (B_total, R) the block means (for the bootstrap of derived numbers)
    weights: np.ndarray  # (B_total,) snapshots per block
    n_seeds: int
    lag1: float  # median over r of the lag-1 correlation of consecutive blocks within a seed
    seed_of_block: np.ndarray  # (B_total,) which run each block came from


def _lag1(blocks: np.ndarray, seed: np.ndarray) -> float:
    """Median over r bins of the correlation of consecutive block means of the same run (≈ 0 for independent
    blocks; pairs across two runs are left out, since runs differ in mean by their own scatter)."""
    b = blocks - blocks.mean(0)
    same = seed[1:] == seed[:-1]
    if not np.any(same):
        return float("nan")
    num = (b[1:][same] * b[:-1][same]).sum(0) / same.sum()
    den = (b * b).mean(0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return float(np.nanmedian(num / den))


def pool_cvy(runs: Sequence[VelocityBlocks]) -> PooledCvy:
    """Blocks of several seeds pooled: the mean weighted by snapshots; its error from the scatter of the block
    means (blocks of ≈ 15 snapshots, 0.3 strain), multiplied by √((1 + ρ)/(1 − ρ)) when the blocks of a run
    are positively correlated at lag 1 (ρ, the median over r; the AR(1) inflation of a mean's variance)."""
    if not runs:
        raise ValueError("pool_cvy needs at least one run")
    e = runs[0].r_edges
    if any(v.r_edges.shape != e.shape or not np.allclose(v.r_edges, e) for v in runs):
        raise ValueError("pool_cvy: the runs have different r bins")
    blocks = np.concatenate([v.c_vy for v in runs])
    w = np.concatenate([v.n_snapshots for v in runs]).astype(float)
    seed = np.concatenate([np.full(v.c_vy.shape[0], k) for k, v in enumerate(runs)])
    m = (w[:, None] * blocks).sum(0) / w.sum()
    nb = blocks.shape[0]
    rho = _lag1(blocks, seed) if nb >= 3 else float("nan")
    if nb < 2:
        err = np.full_like(m, np.nan)
    else:  # the weighted-mean error of block means
        neff = w.sum() ** 2 / (w**2).sum()
        var = (w[:, None] * (blocks - m) ** 2).sum(0) / w.sum() * nb / (nb - 1)
        inflate = (1 + rho) / (1 - rho) if math.isfinite(rho) and 0 < rho < 1 else 1.0
        err = np.sqrt(var / neff * inflate)
    return PooledCvy(0.5 * (e[1:] + e[:-1]), m, err, blocks, w, len(runs), rho, seed)


def _crossing(r: np.ndarray, c: np.ndarray, r_from: float) -> float:
    """The first r ≥ r_from where c goes from positive to negative (linear between bin centres), else nan."""
    for k in range(r.size - 1):
        if r[k] >= r_from and c[k] > 0 >= c[k + 1]:
            return float(r[k] + (r[k + 1] - r[k]) * c[k] / (c[k] - c[k + 1]))
    return float("nan")


def _minimum(r: np.ndarray, c: np.ndarray, r_from: float) -> tuple[float, float]:
    """(r, c) of the lowest value beyond r_from, refined by a parabola through it and its two neighbours."""
    idx = np.where(r >= r_from)[0]
    k = int(idx[np.argmin(c[idx])])
    if 0 < k < r.size - 1:
        y0, y1, y2 = c[k - 1], c[k], c[k + 1]
        den = y0 - 2 * y1 + y2
        if den > 0:
            d = 0.5 * (y0 - y2) / den
            h = r[1] - r[0]
            return float(r[k] + d * h), float(y1 - 0.25 * (y0 - y2) * d)
    return float(r[k]), float(c[k])


def _bootstrap(pooled: PooledCvy, stat, n_boot: int, seed: int):
    rng = np.random.default_rng(seed)
    nb = pooled.blocks.shape[0]
    out = []
    for _ in range(n_boot):
        k = rng.integers(0, nb, nb)
        w = pooled.weights[k]
        out.append(stat((w[:, None] * pooled.blocks[k]).sum(0) / w.sum()))
    return np.array(out, dtype=float)


def crossing(pooled: PooledCvy, *, r_from: float = 1.0, n_boot: int = 400, seed: int = 0) -> tuple[float, float]:
    """The first zero crossing (+ to −) of C_vy beyond ``r_from`` and its block-bootstrap error."""
    x = _crossing(pooled.r, pooled.c_vy, r_from)
    b = _bootstrap(pooled, lambda c: _crossing(pooled.r, c, r_from), n_boot, seed)
    b = b[np.isfinite(b)]
    return x, (float(np.std(b, ddof=1)) if b.size > 1 else float("nan"))


def minimum(pooled: PooledCvy, *, r_from: float = 1.0, n_boot: int = 400, seed: int = 0):
    """(r_min, r_min_err, c_min, c_min_err): the anticorrelation minimum beyond ``r_from``, block-bootstrap errors."""
    r0, c0 = _minimum(pooled.r, pooled.c_vy, r_from)
    b = _bootstrap(pooled, lambda c: np.array(_minimum(pooled.r, c, r_from)), n_boot, seed)
    return r0, float(np.std(b[:, 0], ddof=1)), c0, float(np.std(b[:, 1], ddof=1))


def plateau(pooled: PooledCvy, *, r_from: float = 15.0, n_boot: int = 400, seed: int = 0) -> tuple[float, float]:
    """The mean of C_vy over r ≥ ``r_from`` (the anticorrelated far field, which at N = 1000 runs flat to the
    box's half side: Σ v_y = 0 in a periodic box makes it negative) and its block-bootstrap error."""
    m = pooled.r >= r_from
    if not np.any(m):
        raise ValueError(f"plateau: no bin at r >= {r_from}")
    b = _bootstrap(pooled, lambda c: float(np.mean(c[m])), n_boot, seed)
    return float(np.mean(pooled.c_vy[m])), float(np.std(b, ddof=1))


def speed_summary(runs: Sequence[VelocityBlocks]) -> dict:
    """Mean |v| / γ̇a of rigid and of non-rigid particles and their ratio, pooled over the blocks of all
    ``runs``, with errors from the scatter of the block values; the rigid fraction of particle-snapshots; the
    10, 50 and 90 % quantiles of |v| of each (``speed_q50_rigid`` ..., block-bootstrap errors)."""
    sr = np.concatenate([v.sum_speed_rigid for v in runs])
    sn = np.concatenate([v.sum_speed_nonrigid for v in runs])
    nr = np.concatenate([v.n_rigid for v in runs])
    nn = np.concatenate([v.n_nonrigid for v in runs])
    nb = sr.size

    def ratio_err(num, den):
        m = num.sum() / den.sum()
        if nb < 2:
            return m, float("nan")
        # the ratio estimator's linearised error over blocks
        resid = num - m * den
        return float(m), float(math.sqrt(nb / (nb - 1) * (resid**2).sum()) / den.sum())

    vr, vr_e = ratio_err(sr, nr) if nr.sum() > 0 else (float("nan"), float("nan"))
    vn, vn_e = ratio_err(sn, nn)
    ratio, ratio_e = vr / vn, float("nan")
    if nb >= 2 and nr.sum() > 0:  # the two means share their blocks: the ratio's error by a block bootstrap
        rng = np.random.default_rng(0)
        k = rng.integers(0, nb, (400, nb))
        with np.errstate(invalid="ignore", divide="ignore"):
            boot = (sr[k].sum(1) / nr[k].sum(1)) / (sn[k].sum(1) / nn[k].sum(1))
        ratio_e = float(np.nanstd(boot, ddof=1))
    out = {"speed_rigid": vr, "speed_rigid_err": vr_e, "speed_nonrigid": vn, "speed_nonrigid_err": vn_e,
           "speed_ratio": ratio, "speed_ratio_err": ratio_e, "rigid_fraction": float(nr.sum() / (nr.sum() + nn.sum())),
           "n_blocks": int(nb)}
    hr = np.concatenate([v.speed_rigid for v in runs])
    hn = np.concatenate([v.speed_nonrigid for v in runs])
    edges = runs[0].speed_edges
    for q in SPEED_QUANTILES:
        for name, h in (("rigid", hr), ("nonrigid", hn)):
            m, e = (histogram_quantile(edges, h, q) if h.sum() > 0 else (float("nan"), float("nan")))
            out[f"speed_q{round(100 * q)}_{name}"], out[f"speed_q{round(100 * q)}_{name}_err"] = m, e
    return out


SPEED_QUANTILES = (0.1, 0.5, 0.9)


def _quantile_of_counts(edges: np.ndarray, counts: np.ndarray, q: float) -> float:
    """The q-quantile of a histogram over log-spaced bins, interpolated in log |v| within its bin."""
    c = np.cumsum(counts)
    if c[-1] <= 0:
        return float("nan")
    t = q * c[-1]
    k = int(np.searchsorted(c, t))
    below = c[k - 1] if k > 0 else 0.0
    frac = (t - below) / counts[k] if counts[k] > 0 else 0.0
    lo, hi = math.log(edges[k]), math.log(edges[k + 1])
    return float(math.exp(lo + frac * (hi - lo)))


def histogram_quantile(edges, blocks, q: float, *, n_boot: int = 400, seed: int = 0) -> tuple[float, float]:
    """The q-quantile of the pooled per-block histograms ``blocks`` (B, S) and its block-bootstrap error
    (blocks resampled with replacement). Counts outside the bins are not in the histograms: a quantile in
    the open tail would be biased, so the bins span 1e-3-30 γ̇a, beyond every measured speed."""
    blocks = np.asarray(blocks, float)
    edges = np.asarray(edges, float)
    m = _quantile_of_counts(edges, blocks.sum(0), q)
    nb = blocks.shape[0]
    if nb < 2:
        return m, float("nan")
    rng = np.random.default_rng(seed)
    boot = [_quantile_of_counts(edges, blocks[rng.integers(0, nb, nb)].sum(0), q) for _ in range(n_boot)]
    return m, float(np.nanstd(boot, ddof=1))


# --- the report: every velocity file of a campaign's results, pooled by scene, without simulating -------------

CVY_COLUMNS = ["sizes", "phi", "sigma", "n", "r", "c_vy", "c_vy_err"]
SHORT_RANGE = 3.0  # r below this (≈ 1.5 mean diameters at a = rms radius): the paper's "short distances"


def _group_key(row: dict) -> tuple:
    return (row["sizes"], round(float(row["phi"]), 4), float(row["sigma"]), int(row["n"]))


def load_velocity_results(results) -> dict:
    """``{(sizes, phi, sigma, n): [VelocityBlocks of each seed]}`` from ``<results>/points.csv`` rows whose
    ``velocity/<member>.csv`` exists."""
    from pathlib import Path

    results = Path(results)
    with open(results / "points.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    groups: dict = {}
    for r in rows:
        member = Path(r.get("series") or "").stem
        p = results / "velocity" / f"{member}.csv"
        if member and p.exists():
            groups.setdefault(_group_key(r), []).append(read_velocity_csv(p))
    return groups


def compare(a: PooledCvy, b: PooledCvy, r_split: float = SHORT_RANGE) -> dict:
    """Bin-by-bin z = (a − b)/√(err_a² + err_b²) below and above ``r_split``: the mean z², the fraction of
    |z| > 2 (≈ 1 and 0.05 when the two agree within their errors; neighbouring bins are correlated, so these
    are descriptive, not a test)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        z = (a.c_vy - b.c_vy) / np.hypot(a.c_vy_err, b.c_vy_err)
    out = {}
    for name, m in (("short", (a.r < r_split) & (a.r > 0.5)), ("long", a.r >= r_split)):
        zz = z[m & np.isfinite(z)]
        out[name] = {"r_range": [float(a.r[m].min()), float(a.r[m].max())], "mean_z2": float(np.mean(zz**2)),
                     "frac_abs_z_gt_2": float(np.mean(np.abs(zz) > 2)), "n_bins": int(zz.size)}
    return out
