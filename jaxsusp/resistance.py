"""Matrix-free resistance operator R_FU, strain forcing R_FE:E∞ and stresslets R_SU, R_SE.

Paper Eqs. 1-3 and 8-9. Each particle has three degrees of freedom
(u_x, u_y, ω_z); the spheres' 3D two-body resistance functions act in the plane
(LF-DEM's monolayer). Unknowns are the non-affine velocities
U' = (U − U∞(x), Ω − Ω∞) with U∞ = γ̇ y e_x, Ω∞ = −γ̇/2.

For a pair (1 = i, 2 = j) with n from i to j and t = e_z × n, the hydrodynamic
force/torque is −K_p · (U'_i, ω'_i, U'_j, ω'_j), with the 6×6 block

    A_αβ = XA_αβ nn + YA_αβ tt          (force–velocity)
    R[F_α, ω_β] = −YB_βα t,  R[T_α, U_β] = −YB_αβ tᵀ   (pump coupling)
    R[T_α, ω_β] = YC_αβ                  (rotation)

X-type coefficients × c_X = 1/(h+δ), Y-type × c_Y = log(1/(h+δ)). Every block
annihilates rigid translations and rigid rotations of the pair and is positive
semi-definite, so R_FU = Stokes drag + Σ_p K_p is SPD by construction.

Pairs in contact (h ≤ 0) carry contact dashpots instead (LF-DEM): the same
XA, YA, YB, YC blocks with gap-independent multipliers (normal 4 τ_n K/ā,
tangential log(1/δ)), acting on the *total* relative velocity, so their
affine part enters the right-hand side (:func:`strain_forcing`).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import pair_physics as _pp
from .geometry import PairGeometry
from .lubrication import PairCoefficients, gap_multipliers, pair_coefficients
from .model import ForceModel, ForceParams

__all__ = [
    "PairModes",
    "pair_blocks",
    "pair_modes",
    "ResistanceOperator",
    "resistance_operator",
    "strain_forcing",
    "velocity_stresslets",
    "strain_stresslets",
    "drag_diagonal",
]



class PairModes(NamedTuple):
    """Per-pair multipliers and masks.

    lub: lubricating pair (0 < h < h_cut, or h ≤ 0 when contacts are off);
    dash: pair in contact carrying a dashpot; m_x, m_y: multipliers of the
    X-type and Y-type coefficients in R_FU; cx, cy: lubrication multipliers
    (zero where not lubricating), used for R_FE, R_SU, R_SE.
    """

    lub: jax.Array
    dash: jax.Array
    m_x: jax.Array
    m_y: jax.Array
    cx: jax.Array
    cy: jax.Array


def pair_modes(model: ForceModel, params: ForceParams, geom: PairGeometry) -> PairModes:
    """Which pairs lubricate / carry dashpots, and with which multipliers
    (:mod:`jaxsusp.pair_physics`' gap and dashpot multipliers)."""
    h = geom.h
    zero = jnp.zeros_like(h)
    in_contact = geom.valid & (h <= 0)
    tangential = model.lubrication == "tangential"
    if model.lubrication == "none":
        lub = jnp.zeros_like(geom.valid)
    elif model.contacts:
        lub = geom.valid & (h > 0) & (h < params.h_cut)
    else:
        lub = geom.valid & (h < params.h_cut)
    c_x, c_y = gap_multipliers(h, params.delta)
    cx = jnp.where(lub, c_x, zero)
    cy = jnp.where(lub, c_y, zero) if tangential else zero
    m_x, m_y = cx, cy
    dash = jnp.zeros_like(geom.valid)
    if model.contacts:
        dash = in_contact
        stiff = _pp.spring_stiffness(params.kn, geom.a_mean, model.spring_scaling == "lfdem")
        mx_d, my_d = _pp.dashpot_multipliers(stiff, geom.a_mean, params.tau_n, params.delta,
                                              model.contact_damping == "relaxation", tangential)
        m_x = jnp.where(dash, mx_d, m_x)
        m_y = jnp.where(dash, my_d, m_y)
    return PairModes(lub, dash, m_x, m_y, cx, cy)


def pair_blocks(coef: PairCoefficients, m_x, m_y, n, t, tangential: bool = True):
    """(P, 6, 6) pair blocks K_p in the order (u_x, u_y, ω)_i, (u_x, u_y, ω)_j
    (:func:`jaxsusp.pair_physics.pair_block` over the slots; ``t`` is e_z × n, implied by ``n``).

    ``tangential=False`` (static) builds the squeeze (XA nn) part only: the Y-type terms are not traced.
    The 36 entries are computed as (P,) arrays and stacked once (one fused kernel, no chain of
    scatter-updates into a zero array).
    """
    del t  # e_z × n
    rows = _pp.pair_block(coef.XA.T, coef.YA.T, coef.YB.T, coef.YC.T, m_x, m_y, n[:, 0], n[:, 1], tangential)
    return jnp.stack([jnp.stack(r, axis=-1) for r in rows], axis=-2)


def drag_diagonal(radii):
    """One-body Stokes drag in units of 6πη₀: (a, a, (4/3)a³) per particle, (N, 3)."""
    radii = jnp.asarray(radii)
    return jnp.stack([radii, radii, (4.0 / 3.0) * radii**3], axis=-1)


class ResistanceOperator(NamedTuple):
    """R_FU = diag(drag) + Σ_p K_p, applied matrix-free to (N, 3) velocity arrays."""

    blocks: jax.Array  # (P, 6, 6)
    i: jax.Array  # (P,)
    j: jax.Array  # (P,)
    drag: jax.Array  # (N, 3)

    def matvec(self, u):
        n = self.drag.shape[0]
        up = jnp.concatenate([u[self.i], u[self.j]], axis=-1)
        fp = jnp.einsum("pab,pb->pa", self.blocks, up)
        # one scatter-add of both halves (measured faster on XLA:CPU than two)
        idx = jnp.concatenate([self.i, self.j])
        return self.drag * u + jax.ops.segment_sum(jnp.concatenate([fp[:, :3], fp[:, 3:]]), idx, n)

    def matvec_batched(self, u):
        """R_FU applied to K velocity arrays (K, N, 3): the K products unrolled in one program
        (on XLA:CPU one batched gather/einsum/scatter over (P, K, ·) is 3-4× slower than K single ones,
        BENCHMARKS.md), so a fused solve shares the loop and the reductions, not the pass."""
        return jnp.stack([self.matvec(u[k]) for k in range(u.shape[0])])

    def block_diagonal(self):
        """3×3 diagonal blocks (N, 3, 3), for block-Jacobi preconditioning."""
        n = self.drag.shape[0]
        d = jax.vmap(jnp.diag)(self.drag)
        d = d + jax.ops.segment_sum(self.blocks[:, :3, :3], self.i, n)
        return d + jax.ops.segment_sum(self.blocks[:, 3:, 3:], self.j, n)

    def dense(self) -> np.ndarray:
        """Dense (3N, 3N) numpy assembly of the same operator (tests, small N only)."""
        m = np.diag(np.asarray(self.drag).ravel()).astype(np.float64)
        blocks = np.asarray(self.blocks)
        for p, (a, b) in enumerate(zip(np.asarray(self.i), np.asarray(self.j))):
            idx = np.r_[3 * a : 3 * a + 3, 3 * b : 3 * b + 3]
            m[np.ix_(idx, idx)] += blocks[p]
        return m


def resistance_operator(
    model: ForceModel, params: ForceParams, geom: PairGeometry, radii
) -> ResistanceOperator:
    """Assemble the per-pair blocks of R_FU (lubrication + contact dashpots) and the drag."""
    modes = pair_modes(model, params, geom)
    coef = pair_coefficients(geom.a_i, geom.a_j)
    blocks = pair_blocks(coef, modes.m_x, modes.m_y, geom.n, geom.t, model.lubrication == "tangential")
    return ResistanceOperator(blocks, geom.i, geom.j, drag_diagonal(radii))


def _segment_pairs(f_i, f_j, geom, n_particles):
    """Per-particle sums of the pairs' contributions to i and j, (N, ·); ``n_particles=None``: their total
    over all particles as one row (1, ·), summed over the pair slots without the scatter (the bulk stress
    needs only that; at N = 8000 the scatters made the stress stage grow 8 × for 4 × the particles)."""
    if n_particles is None:
        return jnp.sum(jnp.where(geom.valid[:, None], f_i + f_j, 0.0), axis=0, keepdims=True)
    return jax.ops.segment_sum(f_i, geom.i, n_particles) + jax.ops.segment_sum(f_j, geom.j, n_particles)


def strain_forcing(
    model: ForceModel, params: ForceParams, geom: PairGeometry, n_particles: int
) -> jax.Array:
    """Rate-proportional right-hand side at unit shear rate, (N, 3).

    R_FE:E∞ of lubricating pairs (E∞ = (e_x e_y + e_y e_x)/2):
      F_α = Σ_β [XG_βα (n·E·n) n + 2 YG_βα (E·n − (n·E·n) n)],
      T_α = Σ_β 2 YH_βα (n × E·n)_z;
    plus −K_dash · u∞ of dashpot pairs (affine relative motion dy e_x, Ω∞ = −1/2).
    """
    modes = pair_modes(model, params, geom)
    coef = pair_coefficients(geom.a_i, geom.a_j)
    n = geom.n
    f = _pp.strain_forcing(coef.XG.T, coef.YG.T, coef.YH.T, modes.cx, modes.cy, n[:, 0], n[:, 1])
    out = _segment_pairs(jnp.stack(f[:3], axis=-1), jnp.stack(f[3:], axis=-1), geom, n_particles)
    if model.contacts:
        k = pair_blocks(
            coef, jnp.where(modes.dash, modes.m_x, 0.0), jnp.where(modes.dash, modes.m_y, 0.0), n, geom.t,
            model.lubrication == "tangential",
        )
        zero = jnp.zeros_like(geom.dy)
        u_inf = jnp.stack([zero, zero, zero - 0.5, geom.dy, zero, zero - 0.5], axis=-1)
        fd = -jnp.einsum("pab,pb->pa", k, u_inf)
        out = out + _segment_pairs(fd[:, :3], fd[:, 3:], geom, n_particles)
    return out


def velocity_stresslets(
    model: ForceModel, params: ForceParams, geom: PairGeometry, u, n_particles: int
) -> jax.Array:
    """Per-particle stresslet −R_SU · U' of lubricating pairs, components (xx, xy, yy, zz), (N, 4)
    (``n_particles=None``: the sum over particles, (1, 4)).

    S_α = −Σ_β [XG_αβ (nn − I/3)(n·U_β) + YG_αβ (n U_β + U_β n − 2nn(n·U_β))
                + YH_αβ ω_β (n t + t n)]   (YM instead of YH with rotational_stresslet="YM").
    """
    modes = pair_modes(model, params, geom)
    coef = pair_coefficients(geom.a_i, geom.a_j)
    yr = coef.YH if model.rotational_stresslet == "YH" else coef.YM
    s_i, s_j = _pp.velocity_stresslet(coef.XG.T, coef.YG.T, yr.T, modes.cx, modes.cy, geom.n[:, 0], geom.n[:, 1],
                                      u[geom.i].T, u[geom.j].T)
    return _segment_pairs(jnp.stack(s_i, axis=-1), jnp.stack(s_j, axis=-1), geom, n_particles)


def strain_stresslets(model: ForceModel, params: ForceParams, geom: PairGeometry, n_particles: int) -> jax.Array:
    """Per-particle R_SE:E∞ at unit rate, (N, 4) (``n_particles=None``: the sum over particles, (1, 4)):

    S_α = Σ_β [XM_αβ (3/2)(nn − I/3)(n·E·n) + YM_αβ (n(E·n) + (E·n)n − 2nn(n·E·n))].
    """
    modes = pair_modes(model, params, geom)
    coef = pair_coefficients(geom.a_i, geom.a_j)
    s_i, s_j = _pp.strain_stresslet(coef.XM.T, coef.YM.T, modes.cx, modes.cy, geom.n[:, 0], geom.n[:, 1])
    return _segment_pairs(jnp.stack(s_i, axis=-1), jnp.stack(s_j, axis=-1), geom, n_particles)
