"""Pair correlation of a particle subset, correlation length ξ, and velocity correlation C_vy(r).

All functions work on arrays of positions (and velocities) in a Lees-Edwards box
(:class:`jaxsusp.lees_edwards.Box`, periodic images on the sliding-brick lattice with edges
(lx, 0) and (γ ly mod lx, ly)); distances use the rule of
:func:`jaxsusp.lees_edwards.minimum_image` (a numpy copy, tested equal), which is exact for
|r| < min(lx, ly)/2, so ``r_max`` is limited to that.

* g(r) of a subset (e.g. rigid particles, paper Sec. IV B): per snapshot with n subset
  particles in area A, the ideal-gas expectation of unordered pairs in the shell
  [r1, r2) is ½ n (n − 1)/A · π (r2² − r1²), so g ≡ 1 exactly (in expectation) for uniform
  points; the density is that of the subset ("normalised by the number density of rigid
  particles"). Snapshots are combined as a ratio of sums (pairs / expected pairs), which
  weights snapshots by n(n − 1); the error is a jackknife over snapshots (Poisson counting
  error for a single snapshot). Lengths are in the unit of the positions.
* ξ (paper recipe): fit g(r) − 1 = A exp(B r) on the tail, ξ = ln(level/A)/B where
  g − 1 = level (0.01), error propagated from the fit covariance of (A, B).
* C_vy(r) (paper appendix): ⟨(1/N) Σ_{i<j} v_y,i v_y,j δ(r − r_ij)⟩, binned: δ → 1/Δr on the
  bin, units velocity²/length. Also the pair-averaged ⟨v_y,i v_y,j⟩ at distance r and the
  same divided by ⟨v_y²⟩. The affine flow u∞ = γ̇ y e_x has no y component and the
  Lees-Edwards velocity jump is along x, so v_y needs no correction for the shear.

Brute-force O(n²) pairs in chunks of ``chunk_pairs`` pairs (fine for n <= 8000).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from scipy.optimize import curve_fit

from jaxsusp.lees_edwards import Box

from ._checks import _as_1d, _check_int, _check_positive
from .correlated import autocorrelation_time

__all__ = [
    "SeriesCorrelationLength",
    "CorrelationLength",
    "PairCorrelation",
    "PairHistogram",
    "VelocityCorrelation",
    "block_histogram",
    "concat_histograms",
    "correlation_length",
    "correlation_length_from_histogram",
    "kdtree_pairs",
    "min_image_np",
    "pair_correlation",
    "pair_correlation_from_histogram",
    "pair_distances",
    "pair_histogram",
    "tail_window",
    "velocity_correlation",
]

DEFAULT_CHUNK_PAIRS = 2_000_000


# --------------------------------------------------------------------------------------
# input handling


def _as_snapshots(positions) -> np.ndarray:
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim == 2:
        p = p[None]
    if p.ndim != 3 or p.shape[-1] != 2 or p.shape[0] < 1:
        raise ValueError(
            f"positions must have shape (N, 2) or (S, N, 2), got {np.shape(positions)}"
        )
    if not np.all(np.isfinite(p)):
        raise ValueError("positions must be finite (found NaN or inf)")
    return p


def _as_boxes(box, n_snap: int) -> list[Box]:
    if isinstance(box, Box):
        boxes = [box] * n_snap
    else:
        boxes = list(box)
        if len(boxes) != n_snap:
            raise ValueError(
                f"box must be a Box or one Box per snapshot ({n_snap}), got {len(boxes)}"
            )
    out = []
    for b in boxes:
        if not isinstance(b, Box):
            raise ValueError(
                f"box entries must be jaxsusp.lees_edwards.Box, got {type(b).__name__}"
            )
        lx, ly, g = float(b.lx), float(b.ly), float(b.strain)
        if not (lx > 0 and ly > 0 and math.isfinite(lx) and math.isfinite(ly) and math.isfinite(g)):
            raise ValueError(f"box must have finite lx, ly > 0 and finite strain, got {b}")
        out.append(Box(lx, ly, g))
    return out


def _as_subsets(subset, shape) -> np.ndarray:
    s, n = shape
    if subset is None:
        return np.ones((s, n), bool)
    a = np.asarray(subset)
    if a.dtype != bool:
        raise ValueError("subset must be a boolean mask of shape (N,) or (S, N)")
    if a.shape == (n,):
        a = np.broadcast_to(a, (s, n))
    if a.shape != (s, n):
        raise ValueError(f"subset must have shape ({n},) or ({s}, {n}), got {a.shape}")
    return a


def _bins(boxes, r_max, n_bins) -> np.ndarray:
    lim = min(min(b.lx, b.ly) for b in boxes) / 2.0
    if r_max is None:
        r_max = lim
    r_max = _check_positive("r_max", r_max)
    if r_max > lim * (1 + 1e-12):
        raise ValueError(f"r_max must be <= min(lx, ly)/2 = {lim:.6g} (minimum image), got {r_max}")
    return np.linspace(0.0, r_max, _check_int("n_bins", n_bins, 1) + 1)


def min_image_np(box: Box, dr: np.ndarray) -> np.ndarray:
    """numpy copy of :func:`jaxsusp.lees_edwards.minimum_image` (the same sliding-brick rule:
    remove the y image k = round(dy/ly) with its x offset k·s, then the x image). Calling
    the jax.numpy version eagerly on chunks of changing shape recompiles each primitive per
    shape; tests/test_structure.py checks that both agree."""
    s = float(np.mod(box.strain * box.ly, box.lx))
    dx, dy = dr[..., 0], dr[..., 1]
    k = np.round(dy / box.ly)
    dy = dy - k * box.ly
    dx = dx - k * s
    dx = dx - box.lx * np.round(dx / box.lx)
    return np.stack([dx, dy], axis=-1)


def pair_distances(points, box: Box, *, chunk_pairs: int = DEFAULT_CHUNK_PAIRS):
    """Yield (i, j, r_ij) chunks over unordered pairs i < j (minimum image in ``box``)."""
    pts = np.asarray(points, dtype=np.float64)
    n = pts.shape[0]
    rows = max(1, chunk_pairs // max(n, 1))
    for a in range(0, n - 1, rows):
        b = min(a + rows, n - 1)
        dr = pts[None, a:, :] - pts[a:b, None, :]  # (rows, n - a, 2): j - i
        d = np.sqrt(np.sum(min_image_np(box, dr) ** 2, axis=-1))
        ii = np.arange(a, b)[:, None]
        jj = np.arange(a, n)[None, :]
        upper = jj > ii
        ib, jb = np.broadcast_arrays(ii, jj)
        yield ib[upper], jb[upper], d[upper]


def kdtree_pairs(positions, radii, box: Box, h_cut: float, skin: float) -> set[tuple[int, int]]:
    """Every pair i < j with r_ij < (a_i + a_j)(1 + h_cut/2) + skin in the Lees-Edwards ``box``, by scipy's
    KD-tree over the 5 × 3 images of the sliding-brick lattice: an oracle for neighbour lists that shares
    nothing with jaxsusp's cell list (exact while the cutoff is below min(lx, ly)/2)."""
    from scipy.spatial import cKDTree

    pos, rad = np.asarray(positions, dtype=np.float64), np.asarray(radii, dtype=np.float64)
    n = len(pos)
    s = (float(box.strain) * float(box.ly)) % float(box.lx)
    shifts = np.array([(kx * float(box.lx) + ky * s, ky * float(box.ly)) for ky in (-1, 0, 1) for kx in (-2, -1, 0, 1, 2)])
    images = (pos[None] + shifts[:, None]).reshape(-1, 2)
    owner = np.tile(np.arange(n), len(shifts))
    out = set()
    for i, hits in enumerate(cKDTree(images).query_ball_point(pos, 2 * rad.max() * (1 + h_cut / 2) + skin)):
        hits = np.asarray(hits, dtype=int)
        j = owner[hits]
        r = np.linalg.norm(images[hits] - pos[i], axis=-1)
        keep = (j > i) & (r < (rad[i] + rad[j]) * (1 + h_cut / 2) + skin)
        out.update((i, int(jj)) for jj in j[keep])
    return out


def _histograms(points, box, edges, values=None, chunk_pairs=DEFAULT_CHUNK_PAIRS):
    """Pair counts per bin and (optionally) Σ v_i v_j per bin, over pairs i < j."""
    n_bins = edges.shape[0] - 1
    r_max = edges[-1]
    counts = np.zeros(n_bins)
    sums = np.zeros(n_bins)
    for i, j, d in pair_distances(points, box, chunk_pairs=chunk_pairs):
        keep = d < r_max
        k = np.minimum((d[keep] / r_max * n_bins).astype(np.int64), n_bins - 1)
        counts += np.bincount(k, minlength=n_bins)
        if values is not None:
            sums += np.bincount(k, weights=values[i[keep]] * values[j[keep]], minlength=n_bins)
    return counts, sums


# --------------------------------------------------------------------------------------
# g(r)


class PairCorrelation(NamedTuple):
    """g(r) of a subset averaged over snapshots.

    ``g_err``: jackknife over snapshots (Poisson for one snapshot). ``counts``: unordered
    pairs per bin, summed over snapshots. ``density``: mean subset number density n/A.
    """

    r: np.ndarray
    edges: np.ndarray
    g: np.ndarray
    g_err: np.ndarray
    counts: np.ndarray
    n_mean: float
    density: float
    n_snapshots: int


class PairHistogram(NamedTuple):
    """Unordered pairs of a subset per distance bin, one row per snapshot (or per block of snapshots).

    ``counts``: (S, B) pairs in [edges[k], edges[k + 1]); ``norm``: (S,) ½ n (n − 1)/A summed over the
    row's snapshots, so that the ideal-gas expectation of a bin is ``norm · π (r2² − r1²)``;
    ``n_subset``: (S,) subset particles and ``density``: (S,) their n/A, both summed over a row's
    snapshots; ``n_snapshots``: (S,) snapshots per row. Rows add: the histogram of a block is the sum of its snapshots' rows.
    """

    edges: np.ndarray
    counts: np.ndarray
    norm: np.ndarray
    n_subset: np.ndarray
    density: np.ndarray
    n_snapshots: np.ndarray


def pair_histogram(
    positions,
    box: Box | Sequence[Box],
    *,
    subset=None,
    edges=None,
    r_max: float | None = None,
    n_bins: int = 100,
    chunk_pairs: int = DEFAULT_CHUNK_PAIRS,
) -> PairHistogram:
    """Per-snapshot pair histogram of the particles selected by ``subset`` ((N,) or (S, N) bool).

    ``edges``: explicit increasing bin edges from 0 (e.g. a fixed bin width shared by systems of other
    sizes), else ``n_bins`` uniform bins on [0, r_max), r_max <= min(lx, ly)/2 (default). A snapshot with
    fewer than 2 subset particles gives a zero row (it carries no pairs and no expectation).
    """
    pos = _as_snapshots(positions)
    boxes = _as_boxes(box, pos.shape[0])
    sub = _as_subsets(subset, pos.shape[:2])
    if edges is None:
        edges = _bins(boxes, r_max, n_bins)
    else:
        edges = np.asarray(edges, dtype=np.float64)
        lim = min(min(b.lx, b.ly) for b in boxes) / 2.0
        if edges.ndim != 1 or edges.shape[0] < 2 or edges[0] != 0.0 or np.any(np.diff(edges) <= 0):
            raise ValueError("edges must be an increasing 1-D array starting at 0 with at least 2 entries")
        if edges[-1] > lim * (1 + 1e-12):
            raise ValueError(f"edges must end at <= min(lx, ly)/2 = {lim:.6g} (minimum image), got {edges[-1]}")
        if not np.allclose(np.diff(edges), edges[1] - edges[0]):
            raise ValueError("edges must be uniform (equal bin widths)")
    counts = np.zeros((pos.shape[0], edges.shape[0] - 1))
    norm = np.zeros(pos.shape[0])
    ns = np.zeros(pos.shape[0])
    dens = np.zeros(pos.shape[0])
    for k, (p, b, m) in enumerate(zip(pos, boxes, sub)):
        pts = p[m]
        n = pts.shape[0]
        ns[k] = n
        dens[k] = n / (b.lx * b.ly)
        if n < 2:
            continue
        counts[k], _ = _histograms(pts, b, edges, chunk_pairs=chunk_pairs)
        norm[k] = 0.5 * n * (n - 1) / (b.lx * b.ly)
    return PairHistogram(edges, counts, norm, ns, dens, np.ones(pos.shape[0]))


def concat_histograms(hists: Sequence[PairHistogram]) -> PairHistogram:
    """The rows of several histograms (snapshots of one run, or runs of other seeds) in order, one
    histogram; their bins must be equal."""
    if not hists:
        raise ValueError("concat_histograms needs at least one histogram")
    if not all(np.array_equal(h.edges, hists[0].edges) for h in hists):
        raise ValueError("histograms with different bins cannot be concatenated")
    return PairHistogram(hists[0].edges, *(np.concatenate([getattr(h, f) for h in hists]) for f in
                                          ("counts", "norm", "n_subset", "density", "n_snapshots")))


def block_histogram(hist: PairHistogram, n_blocks: int) -> PairHistogram:
    """Sums of ``n_blocks`` runs of consecutive rows (as equal as possible): correlated snapshots become
    blocks that can be treated as independent once a block is longer than the correlation time."""
    s = hist.counts.shape[0]
    n_blocks = _check_int("n_blocks", n_blocks, 1)
    if n_blocks > s:
        raise ValueError(f"n_blocks must be <= the number of rows ({s}), got {n_blocks}")
    cuts = np.linspace(0, s, n_blocks + 1).round().astype(int)

    def add(a):
        return np.add.reduceat(a, cuts[:-1], axis=0)

    return PairHistogram(hist.edges, add(hist.counts), add(hist.norm), add(hist.n_subset), add(hist.density),
                         add(hist.n_snapshots))


def pair_correlation_from_histogram(hist: PairHistogram) -> PairCorrelation:
    """g(r) as a ratio of sums over the rows of ``hist``, error a jackknife over its rows (rows without
    pairs left out; Poisson counting error when one row remains). Rows are snapshots or blocks
    (:func:`block_histogram`): over correlated snapshots, pass blocks."""
    keep = hist.norm > 0
    if not np.any(keep):
        raise ValueError("subset must select at least 2 particles in at least one snapshot")
    edges = hist.edges
    shell = np.pi * (edges[1:] ** 2 - edges[:-1] ** 2)
    H = hist.counts[keep]
    E = hist.norm[keep][:, None] * shell[None, :]
    g = H.sum(0) / E.sum(0)
    s = H.shape[0]
    if s > 1:
        g_jk = (H.sum(0)[None] - H) / (E.sum(0)[None] - E)
        g_err = np.sqrt((s - 1) / s * np.sum((g_jk - g_jk.mean(0)) ** 2, axis=0))
    else:
        g_err = np.sqrt(H[0]) / E[0]
    r = 0.5 * (edges[1:] + edges[:-1])
    n_snap = float(np.sum(hist.n_snapshots[keep]))
    n_mean = float(np.sum(hist.n_subset[keep]) / n_snap)
    dens = float(np.sum(hist.density[keep]) / n_snap)
    return PairCorrelation(r, edges, g, g_err, H.sum(0), n_mean, dens, int(n_snap))


def pair_correlation(
    positions,
    box: Box | Sequence[Box],
    *,
    subset=None,
    r_max: float | None = None,
    n_bins: int = 100,
    chunk_pairs: int = DEFAULT_CHUNK_PAIRS,
) -> PairCorrelation:
    """g(r) of the particles selected by ``subset`` ((N,) or (S, N) bool; default all).

    ``positions``: (N, 2) or (S, N, 2); ``box``: one Box or one per snapshot (the strain
    changes along a run). Bins are uniform on [0, r_max), r_max <= min(lx, ly)/2 (default).
    Snapshots with fewer than 2 subset particles are skipped. The error is a jackknife over
    snapshots: for correlated snapshots use :func:`pair_histogram`, :func:`block_histogram` and
    :func:`pair_correlation_from_histogram`.
    """
    hist = pair_histogram(positions, box, subset=subset, r_max=r_max, n_bins=n_bins, chunk_pairs=chunk_pairs)
    return pair_correlation_from_histogram(hist)


# --------------------------------------------------------------------------------------
# correlation length


class CorrelationLength(NamedTuple):
    """ξ where the fitted A exp(B r) equals ``level``; ``decay_length`` = −1/B."""

    xi: float
    xi_err: float
    A: float
    B: float
    cov: np.ndarray
    decay_length: float
    decay_length_err: float
    window: tuple[float, float]
    n_points: int
    level: float


def _exp_model(r, A, B):
    return A * np.exp(B * r)


def correlation_length(
    r,
    g,
    *,
    g_err=None,
    window: tuple[float, float] | None = None,
    level: float = 0.01,
    absolute: bool = True,
) -> CorrelationLength:
    """ξ from the tail of g(r) (paper Sec. IV B): fit g − 1 = A e^{B r}, ξ = ln(level/A)/B.

    ``window`` = (r_lo, r_hi) of the tail (default: from the maximum of g to the last r;
    choose it explicitly for real data). The fit is nonlinear least squares on g − 1
    (weighted by ``g_err`` if given, then taken as absolute errors unless ``absolute=False``:
    relative weights, the covariance scaled by the residuals), so points where g − 1 <= 0 by
    noise are kept. σ_ξ² = ∇ξᵀ C ∇ξ with C the covariance of (A, B).
    """
    r = _as_1d("r", r, min_len=3)
    g = _as_1d("g", g)
    if g.shape != r.shape:
        raise ValueError(f"r and g must have equal lengths, got {r.shape[0]} and {g.shape[0]}")
    e = None if g_err is None else _as_1d("g_err", g_err)
    if e is not None and (e.shape != r.shape or np.any(e <= 0)):
        raise ValueError("g_err must have the length of r and be > 0")
    level = _check_positive("level", level)
    if window is None:
        window = (float(r[np.argmax(g)]), float(r[-1]))
    lo, hi = (float(v) for v in window)
    if not lo < hi:
        raise ValueError(f"window must satisfy r_lo < r_hi, got {window!r}")
    sel = (r >= lo) & (r <= hi)
    n = int(sel.sum())
    if n < 3:
        raise ValueError(f"window must contain at least 3 r points, got {n}")
    x, y = r[sel], g[sel] - 1.0
    pos = y > 0
    if pos.sum() >= 2:
        B0, lnA0 = np.polyfit(x[pos], np.log(y[pos]), 1)
    else:
        B0, lnA0 = -1.0 / (hi - lo), 0.0
    if B0 >= 0:
        B0 = -1.0 / (hi - lo)
    try:
        popt, pcov = curve_fit(
            _exp_model,
            x,
            y,
            p0=[math.exp(lnA0), B0],
            sigma=None if e is None else e[sel],
            absolute_sigma=e is not None and absolute,
            maxfev=20000,
        )
    except RuntimeError as exc:
        raise ValueError(f"exponential fit of g(r) - 1 failed in window {window}: {exc}") from None
    A, B = (float(v) for v in popt)
    if not (A > 0 and B < 0):
        raise ValueError(
            f"g(r) - 1 does not decay in the window (A={A:.3g}, B={B:.3g}); choose the tail"
        )
    xi = math.log(level / A) / B
    grad = np.array([-1.0 / (A * B), -math.log(level / A) / B**2])
    xi_err = float(np.sqrt(grad @ pcov @ grad))
    return CorrelationLength(
        xi, xi_err, A, B, pcov, -1.0 / B, float(np.sqrt(pcov[1, 1])) / B**2, (lo, hi), n, level
    )


class SeriesCorrelationLength(NamedTuple):
    """ξ of :func:`correlation_length` on the pooled g(r) of a per-snapshot histogram, with two errors.

    ``xi_err``: from the influence series — the leave-one-snapshot-out pseudo-values
    θ_s = S ξ − (S − 1) ξ_(−s), refitted in the same window with the same weights — whose mean has the
    error √(2 τ_int var/S) of a correlated series (Sokal's τ_int, ``tau_int``): correlated snapshots and
    correlated bins are both in it. ``xi_err_fit``: the paper's propagation from the fit covariance
    (Poisson-weighted, scaled by the residuals; it treats the bins as independent, so it is the
    smaller one when whole snapshots fluctuate). ``n_failed``: replicas whose fit failed (left out of
    the series; ``xi_err`` is NaN when they are more than 5 % of the snapshots)."""

    xi: float
    xi_err: float
    xi_err_fit: float
    tau_int: float
    fit: CorrelationLength
    g: PairCorrelation
    n_snapshots: int
    n_failed: int


def tail_window(g: PairCorrelation, r_lo: float, *, smooth: float = 0.0, min_points: int = 3) -> tuple[float, float]:
    """The tail of g − 1 that the exponential describes: from ``r_lo`` (past the contact shells) to the
    last bin before g − 1 first reaches 0 (beyond it a finite box's fixed pair count makes g − 1
    negative: Σ pairs = n (n − 1)/2 whatever the clustering). With ``smooth`` > 0 the zero is sought in
    the running mean of g − 1 over a window of that width (e.g. one diameter: the packing's shell
    oscillations are not the end of the tail)."""
    r_lo = _check_positive("r_lo", r_lo)
    idx = np.flatnonzero(g.r >= r_lo)
    if idx.size == 0:
        raise ValueError(f"r_lo = {r_lo} is beyond the last bin ({g.r[-1]:.4g})")
    y = g.g - 1.0
    if smooth > 0:
        w = max(1, int(round(smooth / (g.edges[1] - g.edges[0]))))
        w += 1 - w % 2  # odd: centred on the bin
        y = np.convolve(np.pad(y, w // 2, mode="edge"), np.ones(w) / w, mode="valid")
    neg = idx[y[idx] <= 0.0]
    last = (neg[0] - 1) if neg.size else idx[-1]
    if last - idx[0] + 1 < min_points:
        raise ValueError(f"g(r) - 1 reaches 0 within {min_points} bins of r_lo = {r_lo:.4g}: no tail to fit")
    return float(g.r[idx[0]]), float(g.r[last])


def correlation_length_from_histogram(
    hist: PairHistogram,
    *,
    r_lo: float,
    window: tuple[float, float] | None = None,
    level: float = 0.01,
    smooth: float = 0.0,
) -> SeriesCorrelationLength:
    """The paper's ξ (g − 1 = A e^{B r} on the tail, ξ where it equals ``level``) from a per-snapshot
    histogram (rows in time order): the window from :func:`tail_window` on the pooled g(r) unless given,
    the error from the influence series with its τ_int (:class:`SeriesCorrelationLength`)."""
    keep = hist.norm > 0
    if keep.sum() < 2:
        raise ValueError("the histogram must have at least 2 snapshots with pairs")
    h = PairHistogram(hist.edges, hist.counts[keep], hist.norm[keep], hist.n_subset[keep], hist.density[keep],
                      hist.n_snapshots[keep])
    g = pair_correlation_from_histogram(h)
    if window is None:
        window = tail_window(g, r_lo, smooth=smooth)
    shell = np.pi * (h.edges[1:] ** 2 - h.edges[:-1] ** 2)
    H, N = h.counts.sum(0), h.norm.sum()
    # weights: the pooled Poisson error, not a jackknife g_err: weights estimated from the same snapshots
    # would be noise that the replicas (which share them) cannot see
    w = np.sqrt(np.maximum(H, 1.0)) / (N * shell)
    sel = (g.r >= window[0]) & (g.r <= window[1])
    r, ww = g.r[sel], w[sel]
    fit = correlation_length(r, g.g[sel], g_err=ww, window=window, level=level, absolute=False)
    s = h.counts.shape[0]
    theta, failed = np.empty(s), 0
    for k in range(s):
        gk = (H[sel] - h.counts[k, sel]) / ((N - h.norm[k]) * shell[sel])
        try:
            theta[k] = correlation_length(r, gk, g_err=ww, window=window, level=level, absolute=False).xi
        except ValueError:
            failed += 1
            theta[k] = np.nan
    if failed > 0.05 * s or s - failed < 2:  # more than a few replicas without a fit: no honest error
        err, tau = float("nan"), float("nan")
    else:  # a few failed replicas are left out of the influence series (counted in n_failed)
        pseudo = s * fit.xi - (s - 1) * theta[np.isfinite(theta)]
        ac = autocorrelation_time(pseudo)
        err, tau = float(ac.err_mean), float(ac.tau_int)
    return SeriesCorrelationLength(fit.xi, err, fit.xi_err, tau, fit, g, s, failed)


# --------------------------------------------------------------------------------------
# velocity correlation


class VelocityCorrelation(NamedTuple):
    """Velocity correlation vs r, averaged over snapshots.

    ``c``: paper normalisation (1/N) Σ_{i<j} v_i v_j δ(r − r_ij) (per unit length);
    ``c_err``: standard error over snapshots (NaN for one snapshot);
    ``c_pair``: mean of v_i v_j over the pairs in each bin (NaN for empty bins);
    ``c_norm``: ``c_pair`` / ⟨v²⟩.
    """

    r: np.ndarray
    edges: np.ndarray
    c: np.ndarray
    c_err: np.ndarray
    c_pair: np.ndarray
    c_norm: np.ndarray
    counts: np.ndarray
    n_snapshots: int


def velocity_correlation(
    positions,
    velocities,
    box: Box | Sequence[Box],
    *,
    component: int = 1,
    subset=None,
    subtract_mean: bool = False,
    r_max: float | None = None,
    n_bins: int = 100,
    chunk_pairs: int = DEFAULT_CHUNK_PAIRS,
) -> VelocityCorrelation:
    """C_v(r) of velocity ``component`` (1: gradient direction y, the paper's C_vy).

    ``velocities`` has the shape of ``positions``. ``subtract_mean`` removes the snapshot
    mean of that component first. For component 0 (x) subtract the affine flow yourself.
    """
    pos = _as_snapshots(positions)
    vel = _as_snapshots(velocities)
    if vel.shape != pos.shape:
        raise ValueError(
            f"velocities must have the shape of positions {pos.shape}, got {vel.shape}"
        )
    if component not in (0, 1):
        raise ValueError(f"component must be 0 (x) or 1 (y), got {component!r}")
    boxes = _as_boxes(box, pos.shape[0])
    sub = _as_subsets(subset, pos.shape[:2])
    edges = _bins(boxes, r_max, n_bins)
    dr = np.diff(edges)
    C, cnt, sums, v2 = [], [], [], []
    for p, v, b, m in zip(pos, vel, boxes, sub):
        pts, vv = p[m], v[m, component]
        n = pts.shape[0]
        if n < 2:
            continue
        if subtract_mean:
            vv = vv - vv.mean()
        h, s = _histograms(pts, b, edges, values=vv, chunk_pairs=chunk_pairs)
        C.append(s / (n * dr))
        cnt.append(h)
        sums.append(s)
        v2.append(np.mean(vv * vv))
    if not C:
        raise ValueError("subset must select at least 2 particles in at least one snapshot")
    C, cnt, sums = np.array(C), np.array(cnt), np.array(sums)
    s = C.shape[0]
    c = C.mean(0)
    c_err = C.std(0, ddof=1) / math.sqrt(s) if s > 1 else np.full_like(c, np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        c_pair = np.where(cnt.sum(0) > 0, sums.sum(0) / cnt.sum(0), np.nan)
    v2m = float(np.mean(v2))
    c_norm = c_pair / v2m if v2m > 0 else np.full_like(c_pair, np.nan)
    r = 0.5 * (edges[1:] + edges[:-1])
    return VelocityCorrelation(r, edges, c, c_err, c_pair, c_norm, cnt.sum(0), s)
