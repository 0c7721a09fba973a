"""Dense random initial configurations in the periodic (unsheared) box.

Protocol (cf. LF-DEM's generator, docs/conventions.md): uniform random
positions at the target area fraction, then minimisation of the soft overlap
energy U = ½ Σ_ij ⟨(1+ε)(a_i+a_j) − r_ij⟩₊² with FIRE (Bitzek et al., PRL 97,
170201, 2006), radii inflated by ε (default 1 %) so that the true overlaps
vanish before U does. Minimisation stops when the largest overlap
(a_i + a_j − r_ij) is below ``max_overlap`` × min(a_i, a_j) for every pair.

Runs as jit-compiled chunks of FIRE steps (``lax.while_loop``) between which
the host rebuilds the neighbour list when the Verlet criterion asks.
"""

from __future__ import annotations

import time
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import neighbours as nb
from ._warnings import warn as _warn
from ._precision import check_dtype
from ._validation import check_finite, check_phi, check_positive_array
from .lees_edwards import Box, box_for_phi, minimum_image, wrap

__all__ = ["PackingResult", "random_packing", "pack", "overlaps", "max_overlap_ratio"]


class PackingResult(NamedTuple):
    """Outcome of :func:`pack`: configuration plus an honest report."""

    positions: np.ndarray
    box: Box
    radii: np.ndarray
    phi: float
    max_overlap_ratio: float  # max_ij (a_i + a_j − r_ij)/min(a_i, a_j), ≤ 0 if no overlap
    converged: bool
    n_iterations: int
    n_rebuilds: int
    seconds: float


class _Fire(NamedTuple):
    x: jax.Array
    v: jax.Array
    dt: jax.Array
    alpha: jax.Array
    n_pos: jax.Array
    it: jax.Array
    worst: jax.Array
    fmax: jax.Array


_F_INC, _F_DEC, _ALPHA0, _F_ALPHA, _N_MIN = 1.1, 0.5, 0.1, 0.99, 5


def _forces(x, radii, inflate, box, nl):
    valid = nl.mask
    i = jnp.where(valid, nl.i, 0)
    j = jnp.where(valid, nl.j, 0)
    dr, _ = minimum_image(box, x[j] - x[i])
    r = jnp.sqrt(jnp.sum(dr * dr, axis=-1))
    r_safe = jnp.where(r > 0, r, 1.0)
    sum_a = radii[i] + radii[j]
    ov = (1.0 + inflate) * sum_a - r
    ov = jnp.where(valid & (ov > 0), ov, 0.0)
    f = (ov / r_safe)[:, None] * dr  # force on j (repulsive)
    n = x.shape[0]
    force = jax.ops.segment_sum(f, j, n) - jax.ops.segment_sum(f, i, n)
    true_ov = jnp.where(valid, sum_a - r, -jnp.inf)
    worst = jnp.max(true_ov / jnp.minimum(radii[i], radii[j]))
    return force, worst


@partial(jax.jit, static_argnums=(0,))
def _fire_chunk(spec, state: _Fire, radii, inflate, box, nl, tol, ftol, dt_max, max_it):
    def cond(s):
        stale = nb.needs_rebuild(spec, nl, s.x, box)
        return (s.it < max_it) & (s.worst >= tol) & (s.fmax >= ftol) & ~stale

    def body(s):
        f, _ = _forces(s.x, radii, inflate, box, nl)
        v = s.v + s.dt * f
        x, _ = wrap(box, s.x + s.dt * v)
        f_new, worst = _forces(x, radii, inflate, box, nl)
        p = jnp.sum(f_new * v)
        vn = jnp.sqrt(jnp.sum(v * v))
        fn = jnp.sqrt(jnp.sum(f_new * f_new))
        mixed = (1.0 - s.alpha) * v + s.alpha * vn * f_new / jnp.where(fn > 0, fn, 1.0)
        up = p > 0
        n_pos = jnp.where(up, s.n_pos + 1, 0)
        grow = up & (n_pos > _N_MIN)
        dt = jnp.where(grow, jnp.minimum(s.dt * _F_INC, dt_max), jnp.where(up, s.dt, s.dt * _F_DEC))
        alpha = jnp.where(grow, s.alpha * _F_ALPHA, jnp.where(up, s.alpha, _ALPHA0))
        v = jnp.where(up, mixed, 0.0)
        fmax = jnp.sqrt(jnp.max(jnp.sum(f_new * f_new, axis=-1)))
        return _Fire(x, v, dt, alpha, n_pos, s.it + 1, worst, fmax)

    return jax.lax.while_loop(cond, body, state)


def overlaps(positions, radii, box: Box):
    """Overlap a_i + a_j − r_ij of every pair in contact (exact neighbour search), host arrays.

    Returns ``(i, j, overlap)`` for the pairs with overlap > 0.
    """
    spec, nl = nb.allocate(positions, radii, box, h_cut=0.0, skin=0.0)
    m = np.asarray(nl.mask)
    i, j = np.asarray(nl.i)[m], np.asarray(nl.j)[m]
    pos = jnp.asarray(positions)
    dr, _ = minimum_image(box, pos[j] - pos[i])
    r = np.sqrt(np.sum(np.asarray(dr) ** 2, axis=-1))
    a = np.asarray(radii)
    return i, j, a[i] + a[j] - r


def max_overlap_ratio(positions, radii, box: Box) -> float:
    """max over contacts of (a_i + a_j − r_ij)/min(a_i, a_j); 0 if nothing overlaps."""
    i, j, ov = overlaps(positions, radii, box)
    if ov.size == 0:
        return 0.0
    a = np.asarray(radii)
    return float(np.max(ov / np.minimum(a[i], a[j])))


def pack(
    radii,
    phi: float,
    seed: int = 0,
    *,
    aspect: float = 1.0,
    max_overlap: float = 1e-3,
    inflate: float = 0.01,
    max_iterations: int = 200_000,
    chunk: int = 2000,
    dtype=jnp.float64,
) -> PackingResult:
    """Random packing at area fraction ``phi`` with a full report (see module docstring)."""
    t0 = time.perf_counter()
    radii = check_positive_array("radii", radii, min_len=2)
    phi = check_phi(phi)
    max_overlap = check_finite("max_overlap", max_overlap)
    if not 0 < max_overlap < 0.5:
        raise ValueError(f"max_overlap must be in (0, 0.5), got {max_overlap}")
    inflate = check_finite("inflate", inflate)
    if not 0 <= inflate <= 0.1:
        raise ValueError(f"inflate must be in [0, 0.1], got {inflate}")
    dt_ = check_dtype(dtype)
    box = box_for_phi(radii, phi, aspect)
    rng = np.random.default_rng(seed)
    x0 = rng.uniform(size=(radii.size, 2)) * np.array([box.lx, box.ly])
    # skin of ~ a quarter of the mean radius: few rebuilds, small lists
    skin = 0.5 * float(np.mean(radii))
    rad = jnp.asarray(radii, dtype=dt_)
    x = jnp.asarray(x0, dtype=dt_)
    jbox = Box(jnp.asarray(box.lx, dt_), jnp.asarray(box.ly, dt_), jnp.asarray(0.0, dt_))
    spec, nl = nb.allocate(x, rad * (1.0 + inflate), jbox, h_cut=0.0, skin=skin)
    a_mean = float(np.mean(radii))
    dt0, dt_max = 0.05 * a_mean, 0.5 * a_mean
    state = _Fire(
        x,
        jnp.zeros_like(x),
        jnp.asarray(dt0, dt_),
        jnp.asarray(_ALPHA0, dt_),
        jnp.asarray(0, jnp.int32),
        jnp.asarray(0, jnp.int32),
        jnp.asarray(jnp.inf, dt_),
        jnp.asarray(jnp.inf, dt_),
    )
    tol = jnp.asarray(max_overlap, dt_)
    # a force residual this small means FIRE sits in a (jammed) minimum
    ftol = jnp.asarray(max(1e-11, 100 * float(jnp.finfo(dt_).eps)) * a_mean, dt_)
    rebuilds = 0
    # phase 1 with inflated radii; if that jams (above φ_J of the inflated
    # system), phase 2 relaxes the true radii from there
    phases = [(inflate, max_iterations // 4), (0.0, max_iterations)] if inflate > 0 else [(0.0, max_iterations)]
    for eps, phase_limit in phases:
        state = state._replace(worst=jnp.asarray(jnp.inf, dt_), fmax=jnp.asarray(jnp.inf, dt_))
        if eps != inflate:
            spec, nl = nb.rebuild(spec, state.x, rad * (1.0 + eps + 1e-12), jbox)
        while True:
            limit = min(int(state.it) + chunk, phase_limit)
            state = _fire_chunk(
                spec, state, rad, jnp.asarray(eps, dt_), jbox, nl, tol, ftol,
                jnp.asarray(dt_max, dt_), limit,
            )
            if not np.isfinite(np.asarray(state.x)).all():
                raise FloatingPointError("packing diverged (non-finite positions)")
            stale = bool(nb.needs_rebuild(spec, nl, state.x, jbox))
            if stale:
                spec, nl = nb.rebuild(spec, state.x, rad * (1.0 + inflate), jbox)
                rebuilds += 1
                state = state._replace(worst=jnp.asarray(jnp.inf, dt_), fmax=jnp.asarray(jnp.inf, dt_))
                continue
            if float(state.worst) < max_overlap or float(state.fmax) < float(ftol):
                break
            if int(state.it) >= phase_limit:
                break
        if float(state.worst) < max_overlap:
            break
    positions = np.asarray(state.x, dtype=np.float64)
    ratio = max_overlap_ratio(positions, radii, box)
    converged = ratio < max_overlap
    return PackingResult(
        positions, box, radii, phi, ratio, converged, int(state.it), rebuilds, time.perf_counter() - t0
    )


def random_packing(radii, phi: float, seed: int = 0, **options) -> tuple[np.ndarray, Box]:
    """Random packing of ``radii`` at area fraction ``phi``: returns ``(positions (N, 2), box)``.

    Reproducible from ``seed``. The largest overlap is below ``max_overlap``
    (default 1e-3) of the smaller radius of each pair whenever the minimiser
    converges (always observed for φ ≤ 0.80); otherwise a ``RuntimeWarning``
    reports the achieved value. Use :func:`pack` for the full report.
    Options: see :func:`pack`.
    """
    res = pack(radii, phi, seed, **options)
    if not res.converged:
        _warn(
            f"random_packing: phi={res.phi} reached max overlap {res.max_overlap_ratio:.3g} "
            f"of the smaller radius (target {options.get('max_overlap', 1e-3)}) after "
            f"{res.n_iterations} FIRE iterations"
        )
    return res.positions, res.box
