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

from .geometry import PairGeometry
from .lubrication import PairCoefficients, gap_multipliers, pair_coefficients
from .model import ForceModel, ForceParams

__all__ = [
    "PairModes",
    "pair_modes",
    "ResistanceOperator",
    "resistance_operator",
    "strain_forcing",
    "velocity_stresslets",
    "strain_stresslets",
    "drag_diagonal",
]

# index order of the 4-component coefficient arrays
_11, _12, _21, _22 = 0, 1, 2, 3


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


def _spring_length(model: ForceModel, a_mean):
    return a_mean if model.spring_scaling == "lfdem" else 1.0 / a_mean


def pair_modes(model: ForceModel, params: ForceParams, geom: PairGeometry) -> PairModes:
    """Which pairs lubricate / carry dashpots, and with which multipliers."""
    h = geom.h
    zero = jnp.zeros_like(h)
    in_contact = geom.valid & (h <= 0)
    if model.lubrication == "none":
        lub = jnp.zeros_like(geom.valid)
    elif model.contacts:
        lub = geom.valid & (h > 0) & (h < params.h_cut)
    else:
        lub = geom.valid & (h < params.h_cut)
    c_x, c_y = gap_multipliers(h, params.delta)
    cx = jnp.where(lub, c_x, zero)
    cy = jnp.where(lub, c_y, zero) if model.lubrication == "tangential" else zero
    m_x, m_y = cx, cy
    dash = jnp.zeros_like(geom.valid)
    if model.contacts:
        dash = in_contact
        if model.contact_damping == "relaxation":
            stiff = params.kn * _spring_length(model, geom.a_mean)
            mx_d = 4.0 * params.tau_n * stiff / geom.a_mean
        else:
            mx_d = 1.0 / params.delta + zero
        my_d = -jnp.log(params.delta) + zero if model.lubrication == "tangential" else zero
        m_x = jnp.where(dash, mx_d, m_x)
        m_y = jnp.where(dash, my_d, m_y)
    return PairModes(lub, dash, m_x, m_y, cx, cy)


def _blocks(coef: PairCoefficients, m_x, m_y, n, t, tangential: bool = True):
    """(P, 6, 6) pair blocks K_p in the order (u_x, u_y, ω)_i, (u_x, u_y, ω)_j.

    ``tangential=False`` (static) builds the squeeze (XA nn) part only: the Y-type terms are not traced.
    The 36 entries are computed as (P,) arrays and stacked once (one fused kernel, no chain of
    scatter-updates into a zero array).
    """
    xa = coef.XA * m_x[:, None]
    zero = jnp.zeros_like(m_x)
    nx, ny = n[:, 0], n[:, 1]
    tx, ty = t[:, 0], t[:, 1]
    if tangential:
        ya = coef.YA * m_y[:, None]
        yb = coef.YB * m_y[:, None]
        yc = coef.YC * m_y[:, None]
    else:
        ya = yb = yc = jnp.zeros_like(xa)

    def a(k):  # 2x2 block XA_k nn + YA_k tt, as rows
        x, y = xa[:, k], ya[:, k]
        return ((x * nx * nx + y * tx * tx, x * nx * ny + y * tx * ty),
                (x * ny * nx + y * ty * tx, x * ny * ny + y * ty * ty))

    a11, a12, a21, a22 = a(_11), a(_12), a(_21), a(_22)
    b11, b12, b21, b22 = yb[:, _11], yb[:, _12], yb[:, _21], yb[:, _22]
    # R[F_α, ω_β] = −YB_βα t ; R[T_α, U_β] = −YB_αβ tᵀ ; R[T_α, ω_β] = YC_αβ
    rows = [
        [a11[0][0], a11[0][1], -b11 * tx, a12[0][0], a12[0][1], -b21 * tx],
        [a11[1][0], a11[1][1], -b11 * ty, a12[1][0], a12[1][1], -b21 * ty],
        [-b11 * tx, -b11 * ty, yc[:, _11], -b12 * tx, -b12 * ty, yc[:, _12]],
        [a21[0][0], a21[0][1], -b12 * tx, a22[0][0], a22[0][1], -b22 * tx],
        [a21[1][0], a21[1][1], -b12 * ty, a22[1][0], a22[1][1], -b22 * ty],
        [-b21 * tx, -b21 * ty, yc[:, _21], -b22 * tx, -b22 * ty, yc[:, _22]],
    ]
    if not tangential:
        rows = [[e if e is not None else zero for e in r] for r in rows]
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
    blocks = _blocks(coef, modes.m_x, modes.m_y, geom.n, geom.t, model.lubrication == "tangential")
    return ResistanceOperator(blocks, geom.i, geom.j, drag_diagonal(radii))


def _unit_strain(geom: PairGeometry):
    """n, n_x, n_y, n·E·n and E·n for the unit-rate strain E = (e_x e_y + e_y e_x)/2."""
    n = geom.n
    nx, ny = n[:, 0], n[:, 1]
    return n, nx, ny, nx * ny, 0.5 * jnp.stack([ny, nx], axis=-1)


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
    n, nx, ny, nen, en = _unit_strain(geom)
    tang = en - nen[:, None] * n
    torque_shape = 0.5 * (nx * nx - ny * ny)
    xg = coef.XG * modes.cx[:, None]
    yg = coef.YG * modes.cy[:, None]
    yh = coef.YH * modes.cy[:, None]
    f_i = (xg[:, _11] + xg[:, _21])[:, None] * nen[:, None] * n + 2 * (yg[:, _11] + yg[:, _21])[:, None] * tang
    f_j = (xg[:, _12] + xg[:, _22])[:, None] * nen[:, None] * n + 2 * (yg[:, _12] + yg[:, _22])[:, None] * tang
    t_i = 2 * (yh[:, _11] + yh[:, _21]) * torque_shape
    t_j = 2 * (yh[:, _12] + yh[:, _22]) * torque_shape
    out = _segment_pairs(
        jnp.concatenate([f_i, t_i[:, None]], axis=-1), jnp.concatenate([f_j, t_j[:, None]], axis=-1), geom, n_particles
    )
    if model.contacts:
        k = _blocks(
            coef, jnp.where(modes.dash, modes.m_x, 0.0), jnp.where(modes.dash, modes.m_y, 0.0), n, geom.t,
            model.lubrication == "tangential",
        )
        zero = jnp.zeros_like(geom.dy)
        u_inf = jnp.stack([zero, zero, zero - 0.5, geom.dy, zero, zero - 0.5], axis=-1)
        fd = -jnp.einsum("pab,pb->pa", k, u_inf)
        out = out + _segment_pairs(fd[:, :3], fd[:, 3:], geom, n_particles)
    return out


def _sym(a, b):
    """Components (xx, xy, yy, zz) of a b + b a for in-plane vectors, (P, 4)."""
    return jnp.stack(
        [2 * a[:, 0] * b[:, 0], a[:, 0] * b[:, 1] + a[:, 1] * b[:, 0], 2 * a[:, 1] * b[:, 1], jnp.zeros_like(a[:, 0])],
        axis=-1,
    )


def _nn_traceless(n):
    third = jnp.full_like(n[:, 0], 1.0 / 3.0)
    return jnp.stack([n[:, 0] ** 2 - third, n[:, 0] * n[:, 1], n[:, 1] ** 2 - third, -third], axis=-1)


def _nn(n):
    return jnp.stack([n[:, 0] ** 2, n[:, 0] * n[:, 1], n[:, 1] ** 2, jnp.zeros_like(n[:, 0])], axis=-1)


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
    n, t = geom.n, geom.t
    ui, uj = u[geom.i], u[geom.j]
    xg = coef.XG * modes.cx[:, None]
    yg = coef.YG * modes.cy[:, None]
    yr = (coef.YH if model.rotational_stresslet == "YH" else coef.YM) * modes.cy[:, None]
    q = _sym(n, t)
    d0 = _nn_traceless(n)
    nn = _nn(n)

    def tshape(v):
        return _sym(n, v) - 2 * nn * jnp.sum(n * v, axis=-1)[:, None]

    def s_of(a, b, va, vb):
        return -(
            (xg[:, a] * jnp.sum(n * va[:, :2], -1) + xg[:, b] * jnp.sum(n * vb[:, :2], -1))[:, None] * d0
            + yg[:, a, None] * tshape(va[:, :2])
            + yg[:, b, None] * tshape(vb[:, :2])
            + (yr[:, a] * va[:, 2] + yr[:, b] * vb[:, 2])[:, None] * q
        )

    s_i = s_of(_11, _12, ui, uj)
    s_j = s_of(_21, _22, ui, uj)
    return _segment_pairs(s_i, s_j, geom, n_particles)


def strain_stresslets(model: ForceModel, params: ForceParams, geom: PairGeometry, n_particles: int) -> jax.Array:
    """Per-particle R_SE:E∞ at unit rate, (N, 4) (``n_particles=None``: the sum over particles, (1, 4)):

    S_α = Σ_β [XM_αβ (3/2)(nn − I/3)(n·E·n) + YM_αβ (n(E·n) + (E·n)n − 2nn(n·E·n))].
    """
    modes = pair_modes(model, params, geom)
    coef = pair_coefficients(geom.a_i, geom.a_j)
    n, nx, ny, nen, en = _unit_strain(geom)
    xm = coef.XM * modes.cx[:, None]
    ym = coef.YM * modes.cy[:, None]
    shape_x = 1.5 * _nn_traceless(n) * nen[:, None]
    shape_y = _sym(n, en) - 2 * _nn(n) * nen[:, None]
    s_i = (xm[:, _11] + xm[:, _12])[:, None] * shape_x + (ym[:, _11] + ym[:, _12])[:, None] * shape_y
    s_j = (xm[:, _21] + xm[:, _22])[:, None] * shape_x + (ym[:, _21] + ym[:, _22])[:, None] * shape_y
    return _segment_pairs(s_i, s_j, geom, n_particles)
