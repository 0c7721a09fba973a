"""Lees-Edwards periodic box for simple shear u∞ = γ̇ y e_x in 2D.

The box is the rectangle [0, lx) × [0, ly). Its periodic images form the
sliding-brick lattice with edge vectors (lx, 0) and (s, ly), where the offset
s = (γ ly) mod lx and γ is the accumulated strain. Crossing the top boundary
(y → y − ly) shifts x by −s; a particle's affine velocity jumps by −γ̇ ly e_x
there. For a pair whose minimum image of r_j − r_i has y-image index k (see
:func:`minimum_image`), the image of j sits at r_j − k(s, ly), so the affine
relative velocity is γ̇ (y_j − y_i) e_x − k γ̇ ly e_x = γ̇ Δy_min e_x.

Lengths are in the same unit as the radii (see docs/conventions.md).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from . import pair_physics as _pp
from ._validation import check_finite, check_phi, check_positive_array


class Box(NamedTuple):
    """Lees-Edwards box: side lengths and accumulated shear strain.

    All leaves may be Python floats or JAX scalars, so a stacked ``Box`` with
    leading ensemble axis works under ``vmap``.
    """

    lx: float
    ly: float
    strain: float = 0.0

    @property
    def offset(self):
        """Sliding-brick offset s = (γ ly) mod lx, in [0, lx)."""
        return jnp.mod(self.strain * self.ly, self.lx)

    @property
    def area(self):
        return self.lx * self.ly

    def with_strain(self, strain) -> "Box":
        return Box(self.lx, self.ly, strain)

    def tilt(self):
        """Equivalent triclinic tilt t ∈ [−lx/(2 ly), lx/(2 ly)]: edges (lx,0), (t ly, ly)."""
        s = self.offset
        return (s - self.lx * jnp.round(s / self.lx)) / self.ly


def minimum_image(box: Box, dr):
    """Sliding-brick minimum image of separation vectors ``dr`` (..., 2).

    Returns ``(dr_min, k)``: ``dr_min = dr − k (s, ly) − m (lx, 0)`` for integers
    k (the y-image index, needed for the Lees-Edwards velocity jump) and m.
    Exact (the nearest image) whenever |dr_min| < min(lx, ly)/2; always a valid
    lattice image.
    """
    dx, dy, k = _pp.minimum_image(dr[..., 0], dr[..., 1], box.lx, box.ly, box.offset)
    return jnp.stack([dx, dy], axis=-1), k


def displacement(box: Box, ri, rj):
    """Minimum-image vector from particle i to particle j, r_j − r_i, (..., 2)."""
    return minimum_image(box, jnp.asarray(rj) - jnp.asarray(ri))[0]


def wrap(box: Box, positions):
    """Map positions into [0, lx) × [0, ly) with the Lees-Edwards x shift.

    Returns ``(wrapped, k)`` where k (N,) counts crossings of the y boundary
    (positive: crossed the top). The affine velocity of a particle that crossed
    changes by −k γ̇ ly e_x (see :func:`velocity_jump`).
    """
    x, y = positions[..., 0], positions[..., 1]
    k = jnp.floor(y / box.ly)
    y = y - k * box.ly
    x = x - k * box.offset
    x = jnp.mod(x, box.lx)
    # mod can return lx exactly for tiny negative inputs in floating point
    x = jnp.where(x >= box.lx, x - box.lx, x)
    y = jnp.where(y >= box.ly, y - box.ly, y)
    return jnp.stack([x, y], axis=-1), k


def velocity_jump(box: Box, shear_rate, k):
    """Lees-Edwards velocity jump −k γ̇ ly e_x, shape (..., 2).

    Add it to u_j − u_i for the image of j with y-image index k returned by
    :func:`minimum_image`.
    """
    vx = -k * shear_rate * box.ly
    return jnp.stack([vx, jnp.zeros_like(vx)], axis=-1)


def affine_velocity(positions, shear_rate):
    """Imposed flow u∞ = γ̇ y e_x at ``positions`` (..., 2)."""
    y = positions[..., 1]
    return jnp.stack([shear_rate * y, jnp.zeros_like(y)], axis=-1)


def area_fraction(radii, box: Box):
    """2D area fraction φ = π Σ a_i² / (lx ly)."""
    radii = jnp.asarray(radii)
    return jnp.pi * jnp.sum(radii**2, axis=-1) / (box.lx * box.ly)


def box_for_phi(radii, phi: float, aspect: float = 1.0) -> Box:
    """Unsheared box with area fraction ``phi`` and lx/ly = ``aspect``."""
    radii = check_positive_array("radii", radii)
    check_phi(phi)
    check_finite("aspect", aspect)
    if not 0.25 <= aspect <= 4.0:
        raise ValueError(f"aspect must be in [0.25, 4], got {aspect}")
    area = math.pi * float(np.sum(radii**2)) / phi
    ly = math.sqrt(area / aspect)
    return Box(lx=aspect * ly, ly=ly, strain=0.0)
