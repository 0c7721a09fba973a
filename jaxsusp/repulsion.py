"""Electrostatic double-layer repulsion (paper Eq. 6): central, no torque.

``repulsion_convention="lfdem"`` (default; the paper's runs were LF-DEM runs):
    |F_R| = F₀ a_i a_j/(a_i + a_j) · exp(−(r − a_i − a_j)/λ)
``"paper"`` (Eq. 6 as printed, with the scaled gap h):
    |F_R| = 2F₀ a_i a_j/(a (a_i + a_j)) · exp(−h/λ)
Constant at its contact value for overlapping pairs; zero beyond the pair
cutoff h ≥ h_cut (there exp(−h_cut ā/λ) ≈ 5e-5 for unit radii, λ = 0.05).
The force pushes j along +n and i along −n.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from . import pair_physics as _pp
from .geometry import PairGeometry
from .model import ForceModel, ForceParams

__all__ = ["RepulsiveForces", "repulsive_forces", "repulsion_magnitude"]


class RepulsiveForces(NamedTuple):
    force: jax.Array  # (N, 3), torque column zero
    magnitude: jax.Array  # (P,)
    f_pair: jax.Array  # (P, 2) force on j


def repulsion_magnitude(model: ForceModel, params: ForceParams, geom: PairGeometry):
    """|F_R| per pair slot (0 outside the cutoff and in padded slots)."""
    mag = _pp.repulsion_magnitude(params.F0, params.lam, params.a_ref, geom.a_i, geom.a_j, geom.r, geom.h,
                                  model.repulsion_convention == "lfdem")
    active = geom.valid & (geom.h < params.h_cut)
    return jnp.where(active, mag, 0.0)


def repulsive_forces(model: ForceModel, params: ForceParams, geom: PairGeometry, n_particles: int) -> RepulsiveForces:
    mag = repulsion_magnitude(model, params, geom)
    f_on_j = mag[:, None] * geom.n
    zero = jnp.zeros_like(mag)[:, None]
    fi = jnp.concatenate([-f_on_j, zero], axis=-1)
    fj = jnp.concatenate([f_on_j, zero], axis=-1)
    force = jax.ops.segment_sum(fi, geom.i, n_particles) + jax.ops.segment_sum(fj, geom.j, n_particles)
    return RepulsiveForces(force, mag, f_on_j)
