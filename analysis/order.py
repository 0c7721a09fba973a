"""The rigidity order parameter of one snapshot: n_i and f_rig (paper Sec. III, Eq. for f_rig).

n_i = 1 when particle i belongs to a rigid cluster (pebble game, :mod:`analysis.pebble`), else 0;
f_rig = (1/N) sum_i n_i. With the paper's boundary rule (``exclude_boundary=True``) a rigid
particle in contact with at least one particle that is in no rigid cluster is discounted
(n_i = 0): the boundary layer of each cluster is not counted. Over snapshots (this module's second half): ``order_parameter`` (f_rig = ⟨m⟩ with a correlated-data
error, and χ), ``susceptibility`` = N Var(m), ``susceptibility_eq13`` = Eq. 13 as written (identically
N f (1 − f), ambiguity A1), ``binomial_susceptibility``, ``order_parameter_scan`` over φ.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, NamedTuple, Sequence

import numpy as np

from .pebble import RigidityResult
from ._checks import DEFAULT_N_BOOT, DEFAULT_SEED, _as_1d, _check_int, _check_samples, _rng
from .correlated import block_length_arg, resample_indices, autocorrelation_time, block_average

__all__ = ["RigidFraction", "rigid_fraction", "OrderParameter", "OrderParameterScan", "binomial_susceptibility",
           "order_parameter", "order_parameter_scan", "susceptibility", "susceptibility_eq13"]


@dataclass(frozen=True)
class RigidFraction:
    """``n_i`` (int8, one per particle), ``f_rig`` = mean of n_i (NaN for N = 0), the number of
    particles in rigid clusters ``n_rigid`` and of those discounted by the boundary rule
    ``n_boundary`` (0 when ``exclude_boundary`` is False)."""

    n_i: np.ndarray
    f_rig: float
    n_particles: int
    n_rigid: int
    n_boundary: int
    exclude_boundary: bool


def _pairs(contacts: Iterable[Sequence], n: int) -> np.ndarray:
    """Contact items ``(i, j, ...)`` as an (M, 2) integer array, checked against ``n``."""
    rows = [(c[0], c[1]) for c in contacts]
    pairs = np.asarray(rows, dtype=np.int64).reshape(-1, 2)
    if pairs.size and (pairs.min() < 0 or pairs.max() >= n):
        raise ValueError(f"contact index out of range for n_particles = {n}")
    return pairs


def rigid_fraction(
    result: RigidityResult, contacts: Iterable[Sequence], exclude_boundary: bool = True
) -> RigidFraction:
    """n_i and f_rig of one snapshot from its rigid-cluster decomposition.

    ``contacts``: the contacts that define "in contact with" for the boundary rule, items
    ``(i, j)`` or ``(i, j, sliding)`` — normally the same list given to
    :func:`analysis.pebble.rigid_clusters`.
    """
    n = result.n_particles
    rigid = np.asarray(result.particle_cluster, dtype=np.int64).reshape(n) >= 0
    n_i = rigid.copy()
    if exclude_boundary:
        pairs = _pairs(contacts, n)
        if pairs.size:
            i, j = pairs[:, 0], pairs[:, 1]
            touches_floppy = np.zeros(n, dtype=bool)
            touches_floppy[i[~rigid[j]]] = True
            touches_floppy[j[~rigid[i]]] = True
            n_i &= ~touches_floppy
    n_rigid = int(rigid.sum())
    kept = int(n_i.sum())
    return RigidFraction(
        n_i=n_i.astype(np.int8),
        f_rig=kept / n if n else float("nan"),
        n_particles=n,
        n_rigid=n_rigid,
        n_boundary=n_rigid - kept,
        exclude_boundary=bool(exclude_boundary),
    )


# --------------------------------------------------------------------------------------
# order parameter and susceptibility


def susceptibility(m, n_particles: int, axis: int = -1):
    """Standard susceptibility χ = N (⟨m²⟩ − ⟨m⟩²) of snapshot fractions ``m`` (dimensionless).

    The variance is the population (1/S) one, as in the definition.
    """
    n = _check_int("n_particles", n_particles, 1)
    m = np.asarray(m, dtype=np.float64)
    return n * np.var(m, axis=axis)


def susceptibility_eq13(n_indicators) -> float:
    """Paper Eq. 13 as written: χ_13 = N ⟨(1/N) Σ_i (n_i − f_rig)²⟩, f_rig = ⟨m⟩.

    ``n_indicators``: (S, N) array of per-particle indicators of S snapshots. For
    n_i ∈ {0, 1} this equals :func:`binomial_susceptibility` N f (1 − f) exactly.
    """
    a = np.asarray(n_indicators, dtype=np.float64)
    if a.ndim != 2 or a.shape[0] < 1 or a.shape[1] < 1:
        raise ValueError(f"n_indicators must be a non-empty (S, N) array, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError("n_indicators must be finite (found NaN or inf)")
    n = a.shape[1]
    f = a.mean()
    return float(n * np.mean(np.mean((a - f) ** 2, axis=1)))


def binomial_susceptibility(f, n_particles: int):
    """N f (1 − f): what paper Eq. 13 reduces to for 0/1 indicators (ambiguity A1)."""
    n = _check_int("n_particles", n_particles, 1)
    f = np.asarray(f, dtype=np.float64)
    return n * f * (1.0 - f)


class OrderParameter(NamedTuple):
    """f_rig = ⟨m⟩ and χ = N Var(m) at one φ, with errors.

    ``f_err`` (default): sqrt(2 τ_int Var(m) / S) with Sokal's τ_int; ``f_err_block``:
    blocking (Jonsson's level; ~5-10 % low for strongly correlated series);
    ``f_err_boot`` and ``chi_err``: moving-block bootstrap; ``chi_eq13`` = N f (1 − f)
    (paper Eq. 13 as written).
    """

    f: float
    f_err: float
    f_err_block: float
    f_err_boot: float
    chi: float
    chi_err: float
    chi_eq13: float
    tau_int: float
    block_length: int
    n_snapshots: int
    n_particles: int


def order_parameter(
    m,
    n_particles: int,
    *,
    n_boot: int = DEFAULT_N_BOOT,
    block_length: int | str = "auto",
    seed=DEFAULT_SEED,
) -> OrderParameter:
    """Order parameter and susceptibility from time-ordered snapshot fractions ``m`` (S,)."""
    m = _as_1d("m", m, min_len=2)
    n = _check_int("n_particles", n_particles, 1)
    if np.any(m < 0) or np.any(m > 1):
        raise ValueError("m must be rigid fractions in [0, 1]")
    blk = block_average(m)
    act = autocorrelation_time(m)
    b = block_length_arg(m, block_length)
    n_boot = _check_int("n_boot", n_boot, 2)
    idx = resample_indices(m.shape[0], n_boot, b, _rng(seed))
    mb = m[idx]
    f = float(m.mean())
    return OrderParameter(
        f=f,
        f_err=act.err_mean,
        f_err_block=blk.err,
        f_err_boot=float(mb.mean(axis=1).std(ddof=1)),
        chi=float(susceptibility(m, n)),
        chi_err=float(susceptibility(mb, n, axis=1).std(ddof=1)),
        chi_eq13=float(binomial_susceptibility(f, n)),
        tau_int=act.tau_int,
        block_length=b,
        n_snapshots=int(m.shape[0]),
        n_particles=n,
    )


class OrderParameterScan(NamedTuple):
    """:class:`OrderParameter` fields as arrays over a φ scan (sorted by φ)."""

    phi: np.ndarray
    f: np.ndarray
    f_err: np.ndarray
    f_err_block: np.ndarray
    f_err_boot: np.ndarray
    chi: np.ndarray
    chi_err: np.ndarray
    chi_eq13: np.ndarray
    tau_int: np.ndarray
    block_length: np.ndarray
    n_snapshots: np.ndarray
    n_particles: int


def order_parameter_scan(
    phi,
    m_samples: Sequence,
    n_particles: int,
    *,
    n_boot: int = DEFAULT_N_BOOT,
    block_length: int | str = "auto",
    seed=DEFAULT_SEED,
) -> OrderParameterScan:
    """:func:`order_parameter` at each φ; ``m_samples[i]`` are the snapshot fractions at phi[i]."""
    phi = _as_1d("phi", phi)
    samples = _check_samples(phi, m_samples)
    rng = _rng(seed)
    res = [
        order_parameter(s, n_particles, n_boot=n_boot, block_length=block_length, seed=rng)
        for s in samples
    ]
    order = np.argsort(phi)

    def col(k):
        return np.array([getattr(r, k) for r in res])[order]

    return OrderParameterScan(
        phi[order],
        col("f"),
        col("f_err"),
        col("f_err_block"),
        col("f_err_boot"),
        col("chi"),
        col("chi_err"),
        col("chi_eq13"),
        col("tau_int"),
        col("block_length"),
        col("n_snapshots"),
        int(n_particles),
    )
