"""Frictional contacts: linear springs with Coulomb friction and tangential-stretch history.

Paper Eqs. 4-5. For a pair with scaled gap h < 0 (overlap δ_ij = a_i + a_j − r):

    normal:     F_n = K_n δ_ij, pushing j along +n and i along −n,
                K_n = k_n ā (``spring_scaling="lfdem"``) or k_n/ā ("paper": k_n |h|);
    tangential: F_t = K_t s t on i (−F_t on j), K_t = (k_t/k_n) K_n, with the
                stretch s carried per contact along t = e_z × n;
    Coulomb:    |K_t s| ≤ μ F_n; beyond it the contact slides and s is
                rescaled onto the cone (state SLIDING), else NON_SLIDING; a stretch
                on the cone within 64 eps (relative) is SLIDING, so the label is a
                property of the state: re-evaluating a rescaled stretch keeps it;
    torques:    a_i (n × F_t)_z on i and a_j (n × F_t)_z on j.

The normal dashpot is implicit (in :mod:`jaxsusp.resistance`). In 2D the
stretch is a scalar along t, so it rotates with the contact normal exactly.
The stretch grows with the relative sliding velocity at the contact point,
ds/dt = (U_j − U_i)·t − (a_i ω_i + a_j ω_j) (total velocities, Lees-Edwards
jump included), see :func:`advance_stretch`.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from .geometry import PairGeometry
from .pair_physics import coulomb, spring_stiffness
from .model import ForceModel, ForceParams
from .neighbours import NeighbourList

__all__ = [
    "NO_CONTACT",
    "SLIDING",
    "NON_SLIDING",
    "ContactForces",
    "contact_forces",
    "advance_stretch",
    "remap_history",
    "pair_virial",
]

NO_CONTACT, SLIDING, NON_SLIDING = 0, 1, 2
# relative tolerance at the Coulomb cone, in units of the working precision's eps (64 eps: 1.4e-14 in float64)
CONE_RTOL_ULPS = 64.0


class ContactForces(NamedTuple):
    """Spring forces and contact states.

    force: (N, 3) forces and torques on particles; state: (P,) int8 contact
    state per pair slot; f_n: (P,) normal spring force magnitude (≥ 0);
    f_t: (P,) signed tangential force on i along t; stretch: (P,) stretch after
    the Coulomb projection (0 where not in contact); f_pair: (P, 2) total spring
    force on j (for the virial).
    """

    force: jax.Array
    state: jax.Array
    f_n: jax.Array
    f_t: jax.Array
    stretch: jax.Array
    f_pair: jax.Array


def _normal_stiffness(model: ForceModel, params: ForceParams, geom: PairGeometry):
    return spring_stiffness(params.kn, geom.a_mean, model.spring_scaling == "lfdem")


def contact_forces(
    model: ForceModel, params: ForceParams, geom: PairGeometry, stretch, n_particles: int
) -> ContactForces:
    """Spring forces, Coulomb projection of the stretch and states (rate-independent part)."""
    touching = geom.valid & (geom.h < 0)
    overlap = jnp.where(touching, geom.a_i + geom.a_j - geom.r, 0.0)
    k_n = _normal_stiffness(model, params, geom)
    f_n = k_n * overlap
    zero = jnp.zeros_like(f_n)
    if model.friction:
        k_t = params.kt_ratio * k_n
        s = jnp.where(touching, stretch, 0.0)
        # on the cone within a few ulps counts as sliding: a stretch rescaled onto the cone by the
        # previous evaluation stays SLIDING when re-evaluated (snapshot, restart, dt = 0 step)
        f_t, s, slides = coulomb(s, k_t, params.mu * f_n, CONE_RTOL_ULPS * jnp.finfo(f_n.dtype).eps)
        slides = touching & slides
        state = jnp.where(touching, jnp.where(slides, SLIDING, NON_SLIDING), NO_CONTACT)
    else:
        f_t, s = zero, zero
        state = jnp.where(touching, SLIDING, NO_CONTACT)
    n, t = geom.n, geom.t
    f_on_j = f_n[:, None] * n - f_t[:, None] * t
    torque = f_t  # (n × f_t t)_z = f_t
    fi = jnp.concatenate([-f_on_j, (geom.a_i * torque)[:, None]], axis=-1)
    fj = jnp.concatenate([f_on_j, (geom.a_j * torque)[:, None]], axis=-1)
    force = jax.ops.segment_sum(fi, geom.i, n_particles) + jax.ops.segment_sum(fj, geom.j, n_particles)
    return ContactForces(force, state.astype(jnp.int8), f_n, f_t, s, f_on_j)


def advance_stretch(stretch, geom: PairGeometry, u_total, lees_edwards_dvx, dt):
    """s ← s + dt [(U_j − U_i + Δ_LE)·t − (a_i ω_i + a_j ω_j)] for pairs in contact; 0 otherwise.

    ``u_total``: (N, 3) total velocities (affine part included, unwrapped per
    particle); ``lees_edwards_dvx``: (P,) the Lees-Edwards jump of u_x for the
    image used (−k γ̇ ly, see :func:`jaxsusp.lees_edwards.velocity_jump`).
    """
    touching = geom.valid & (geom.h < 0)
    du = u_total[geom.j, :2] - u_total[geom.i, :2]
    du = du.at[:, 0].add(lees_edwards_dvx)
    slip = jnp.sum(du * geom.t, axis=-1) - (geom.a_i * u_total[geom.i, 2] + geom.a_j * u_total[geom.j, 2])
    return jnp.where(touching, stretch + dt * slip, 0.0)


def remap_history(old: NeighbourList, new: NeighbourList, history, fill=0.0):
    """Carry per-pair history (stretch, ...) from the slots of ``old`` to those of ``new``.

    Pairs are matched by key i (N+1) + j (both lists are sorted by it); pairs
    absent from ``old`` get ``fill``. ``history`` has shape (P_old, ...).
    """
    n = old.reference.shape[-2]
    dt = jnp.int64 if jax.config.jax_enable_x64 else jnp.int32
    k_old = old.i.astype(dt) * (n + 1) + old.j
    k_new = new.i.astype(dt) * (n + 1) + new.j
    pos = jnp.clip(jnp.searchsorted(k_old, k_new), 0, k_old.shape[0] - 1)
    found = (k_old[pos] == k_new) & (new.i < n)
    taken = history[pos]
    mask = found.reshape(found.shape + (1,) * (history.ndim - 1))
    return jnp.where(mask, taken, fill)


def pair_virial(geom: PairGeometry, f_on_j, n_particles: int):
    """Per-particle stress −½ r n ⊗ f (xx, xy, yy, zz), split half/half: −Σ r_ij ⊗ f_j in total
    (``n_particles=None``: that total, (1, 4)).

    Sign: a repulsive pair force under positive shear (n along the compression
    axis) gives a positive σ_xy contribution.
    """
    r = geom.r[:, None] * geom.n
    s = -0.5 * jnp.stack(
        [
            r[:, 0] * f_on_j[:, 0],
            0.5 * (r[:, 0] * f_on_j[:, 1] + r[:, 1] * f_on_j[:, 0]),
            r[:, 1] * f_on_j[:, 1],
            jnp.zeros_like(r[:, 0]),
        ],
        axis=-1,
    )
    s = jnp.where(geom.valid[:, None], s, 0.0)
    if n_particles is None:  # the total over particles, (1, 4), without the scatter
        return 2.0 * jnp.sum(s, axis=0, keepdims=True)
    return jax.ops.segment_sum(s, geom.i, n_particles) + jax.ops.segment_sum(s, geom.j, n_particles)
