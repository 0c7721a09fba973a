"""The scalar physics of one pair, written once for both engines.

Every formula here is plain arithmetic on the values of one pair (or one step) plus a handful of
:mod:`jax.numpy` functions — ``where``, ``log``, ``exp``, ``sqrt``, ``abs``, ``sign``, ``maximum``,
``minimum``, ``round`` (:data:`JNP_FUNCTIONS`) — so that

* the JAX engine (:mod:`jaxsusp.lubrication`, :mod:`jaxsusp.resistance`, :mod:`jaxsusp.contact`,
  :mod:`jaxsusp.repulsion`, :mod:`jaxsusp.dynamics`) traces them over arrays of pair slots (differentiable,
  vmappable, any precision), and
* the host engine (:mod:`jaxsusp.host_step`) compiles the *same functions* per pair with numba, which is
  taught those nine functions on scalars (:mod:`jaxsusp._numba_physics`).

A change of the physics is therefore made here once and reaches both engines; the engines keep only the
loops, the solves and the bookkeeping. Switches are arguments: a Python ``bool`` in the JAX engine (static:
the untaken branch is never traced) and an integer flag in the host engine (a runtime branch). Functions
return tuples (rows of tuples for matrices) so that neither engine pays for an intermediate array.

Sources of the formulas: :mod:`jaxsusp.lubrication` (the Jeffrey-Onishi leading terms and their
dimensional forms), :mod:`jaxsusp.resistance` (the pair blocks), :mod:`jaxsusp.contact` (springs and the
Coulomb cone), :mod:`jaxsusp.repulsion` and docs/conventions.md.
"""

from __future__ import annotations

import jax.numpy as jnp

__all__ = [
    "JNP_FUNCTIONS",
    "leading_g",
    "pair_scalars",
    "gap_multipliers",
    "spring_stiffness",
    "dashpot_multipliers",
    "pair_block",
    "strain_forcing",
    "velocity_stresslet",
    "strain_stresslet",
    "coulomb",
    "repulsion_magnitude",
    "relative_overlap",
    "relaxation_time",
    "step_length",
    "minimum_image",
    "verlet_stale",
]

# the only jax.numpy names this module may use: the host engine compiles each of them on scalars
# (tests/test_pair_physics.py checks the module against this list)
JNP_FUNCTIONS = ("where", "log", "exp", "sqrt", "abs", "sign", "maximum", "minimum", "round")


def leading_g(b):
    """Leading singular coefficients g(β), β = a_j/a_i, in the order XA11, YA11, YB11, YC11, YC12,
    XG11, YG11, YH11, YH12, XM11, XM12, YM11, YM12 (normalisation: :func:`jaxsusp.lubrication.
    leading_coefficients`)."""
    q = 1.0 + b
    q2 = q * q
    q3 = q2 * q
    bb = b * b
    return (
        2 * bb / q3,
        (4 / 15) * b * (2 + b + 2 * bb) / q3,
        -(1 / 5) * b * (4 + b) / q2,
        (2 / 5) * b / q,
        (4 / 5) * bb / (q2 * q2),
        3 * bb / q3,
        (1 / 10) * b * (4 - b + 7 * bb) / q3,
        (1 / 10) * b * (2 - b) / q2,
        (1 / 20) * bb * (1 + 7 * b) / q2,
        (6 / 5) * bb / q3,
        (6 / 5) * bb * b / q3,
        (6 / 25) * b * (1 - b + 4 * bb) / q3,
        (3 / 50) * bb * (7 - 10 * b + 7 * bb) / q3,
    )


def pair_scalars(ai, aj):
    """Every 11/12/21/22 resistance scalar of pair (i, j) in units of 6πη₀, before the gap multiplier:
    nine rows XA, YA, YB, YC, XG, YG, YH, XM, YM of four (11, 12, 21, 22). Dimensional forms (LF-DEM's,
    docs/conventions.md): A: a_i g; B, G: (2/3) a_i² g; C, H: (4/3) a_i³ g (YC12: (a_i + a_j)³/6 g);
    M: (10/9) a_i³ g; "22" and "21" from β → 1/β and the Jeffrey-Onishi symmetry rules."""
    gi = leading_g(aj / ai)
    gj = leading_g(ai / aj)
    ai2, aj2 = ai * ai, aj * aj
    ai3, aj3 = ai2 * ai, aj2 * aj
    xa = ai * gi[0]
    ya = ai * gi[1]
    ybi, ybj = (2 / 3) * ai2 * gi[2], (2 / 3) * aj2 * gj[2]
    s = ai + aj
    yc12 = s * s * s / 6 * gi[4]
    xgi, xgj = (2 / 3) * ai2 * gi[5], (2 / 3) * aj2 * gj[5]
    ygi, ygj = (2 / 3) * ai2 * gi[6], (2 / 3) * aj2 * gj[6]
    xm12 = (10 / 9) * ai3 * gi[10]
    ym12 = (10 / 9) * ai3 * gi[12]
    return (
        (xa, -xa, -xa, aj * gj[0]),
        (ya, -ya, -ya, aj * gj[1]),
        (ybi, -ybi, ybj, -ybj),
        ((4 / 3) * ai3 * gi[3], yc12, yc12, (4 / 3) * aj3 * gj[3]),
        (xgi, -xgi, xgj, -xgj),
        (ygi, -ygi, ygj, -ygj),
        ((4 / 3) * ai3 * gi[7], (4 / 3) * ai3 * gi[8], (4 / 3) * aj3 * gj[8], (4 / 3) * aj3 * gj[7]),
        ((10 / 9) * ai3 * gi[9], xm12, xm12, (10 / 9) * aj3 * gj[9]),
        ((10 / 9) * ai3 * gi[11], ym12, ym12, (10 / 9) * aj3 * gj[11]),
    )


def gap_multipliers(h, delta):
    """Regularised singular factors (c_X, c_Y) at scaled gap h: c_X = 1/(h + δ), c_Y = log(1/(h + δ))
    where 1/(h + δ) > 1, else 0; an overlapping pair (h < 0) takes the value at h = 0."""
    hp = jnp.maximum(h, 0.0) + delta
    c_x = 1.0 / hp
    c_y = jnp.where(hp < 1.0, -jnp.log(hp), 0.0)
    return c_x, c_y


def spring_stiffness(kn, a_mean, lfdem_scaling):
    """K_n of a pair: k_n ā (``spring_scaling="lfdem"``) or k_n / ā (the paper's k_n |h|)."""
    return kn * (a_mean if lfdem_scaling else 1.0 / a_mean)


def dashpot_multipliers(stiffness, a_mean, tau_n, delta, relaxation, tangential):
    """(m_x, m_y) of a pair in contact (LF-DEM's dashpots, gap-independent): normal 4 τ_n K_n / ā
    (``contact_damping="relaxation"``) or 1/δ; tangential log(1/δ) when the lubrication is tangential."""
    m_x = 4.0 * tau_n * stiffness / a_mean if relaxation else 1.0 / delta
    m_y = -jnp.log(delta) if tangential else 0.0 * delta
    return m_x, m_y


def pair_block(xa, ya, yb, yc, m_x, m_y, nx, ny, tangential):
    """The 6 × 6 block K_p of a pair, rows and columns (u_x, u_y, ω)_i, (u_x, u_y, ω)_j, as six rows of
    six. ``xa, ya, yb, yc``: the pair's XA, YA, YB, YC scalars, indexable 0-3 (11, 12, 21, 22);
    ``m_x, m_y``: the multipliers of the X- and Y-type scalars; n = (nx, ny) from i to j, t = e_z × n.
    A_αβ = XA_αβ m_x nn + YA_αβ m_y tt; R[F_α, ω_β] = −YB_βα m_y t; R[T_α, U_β] = −YB_αβ m_y tᵀ;
    R[T_α, ω_β] = YC_αβ m_y. ``tangential=False``: the squeeze (XA nn) part only."""
    tx, ty = -ny, nx
    x0, x1, x2, x3 = xa[0] * m_x, xa[1] * m_x, xa[2] * m_x, xa[3] * m_x
    if tangential:
        y0, y1, y2, y3 = ya[0] * m_y, ya[1] * m_y, ya[2] * m_y, ya[3] * m_y
        b11, b12, b21, b22 = yb[0] * m_y, yb[1] * m_y, yb[2] * m_y, yb[3] * m_y
        c11, c12, c21, c22 = yc[0] * m_y, yc[1] * m_y, yc[2] * m_y, yc[3] * m_y
    else:
        z = 0.0 * m_x
        y0 = y1 = y2 = y3 = b11 = b12 = b21 = b22 = c11 = c12 = c21 = c22 = z
    return (
        (x0 * nx * nx + y0 * tx * tx, x0 * nx * ny + y0 * tx * ty, -b11 * tx,
         x1 * nx * nx + y1 * tx * tx, x1 * nx * ny + y1 * tx * ty, -b21 * tx),
        (x0 * ny * nx + y0 * ty * tx, x0 * ny * ny + y0 * ty * ty, -b11 * ty,
         x1 * ny * nx + y1 * ty * tx, x1 * ny * ny + y1 * ty * ty, -b21 * ty),
        (-b11 * tx, -b11 * ty, c11, -b12 * tx, -b12 * ty, c12),
        (x2 * nx * nx + y2 * tx * tx, x2 * nx * ny + y2 * tx * ty, -b12 * tx,
         x3 * nx * nx + y3 * tx * tx, x3 * nx * ny + y3 * tx * ty, -b22 * tx),
        (x2 * ny * nx + y2 * ty * tx, x2 * ny * ny + y2 * ty * ty, -b12 * ty,
         x3 * ny * nx + y3 * ty * tx, x3 * ny * ny + y3 * ty * ty, -b22 * ty),
        (-b21 * tx, -b21 * ty, c21, -b22 * tx, -b22 * ty, c22),
    )


def _unit_strain(nx, ny):
    """n·E·n, E·n and the torque shape (n × E·n)_z for the unit-rate strain E = (e_x e_y + e_y e_x)/2."""
    nen = nx * ny
    return nen, 0.5 * ny, 0.5 * nx, 0.5 * (nx * nx - ny * ny)


def strain_forcing(xg, yg, yh, c_x, c_y, nx, ny):
    """R_FE:E∞ of a lubricating pair at unit rate, (F_x, F_y, T) on i then on j:
    F_α = Σ_β [XG_βα c_X (n·E·n) n + 2 YG_βα c_Y (E·n − (n·E·n) n)], T_α = Σ_β 2 YH_βα c_Y (n × E·n)_z.
    ``xg, yg, yh``: the pair's XG, YG, YH scalars, indexable 0-3 (11, 12, 21, 22)."""
    nen, enx, eny, tshape = _unit_strain(nx, ny)
    tgx, tgy = enx - nen * nx, eny - nen * ny
    xi, xj = (xg[0] + xg[2]) * c_x, (xg[1] + xg[3]) * c_x
    yi, yj = (yg[0] + yg[2]) * c_y, (yg[1] + yg[3]) * c_y
    return (xi * nen * nx + 2 * yi * tgx, xi * nen * ny + 2 * yi * tgy, 2 * (yh[0] + yh[2]) * c_y * tshape,
            xj * nen * nx + 2 * yj * tgx, xj * nen * ny + 2 * yj * tgy, 2 * (yh[1] + yh[3]) * c_y * tshape)


def _stresslet_of(xa, xb, ya, yb, ra, rb, nx, ny, tx, ty, ui, uj):
    nui = nx * ui[0] + ny * ui[1]
    nuj = nx * uj[0] + ny * uj[1]
    xs = xa * nui + xb * nuj
    rs = ra * ui[2] + rb * uj[2]
    third = 1.0 / 3.0
    # tshape(v) = n v + v n − 2 nn (n·v), components (xx, xy, yy); q = n t + t n
    return (
        -(xs * (nx * nx - third) + ya * (2 * nx * ui[0] - 2 * nx * nx * nui)
          + yb * (2 * nx * uj[0] - 2 * nx * nx * nuj) + rs * 2 * nx * tx),
        -(xs * nx * ny + ya * (nx * ui[1] + ny * ui[0] - 2 * nx * ny * nui)
          + yb * (nx * uj[1] + ny * uj[0] - 2 * nx * ny * nuj) + rs * (nx * ty + ny * tx)),
        -(xs * (ny * ny - third) + ya * (2 * ny * ui[1] - 2 * ny * ny * nui)
          + yb * (2 * ny * uj[1] - 2 * ny * ny * nuj) + rs * 2 * ny * ty),
        xs * third,
    )


def velocity_stresslet(xg, yg, yr, c_x, c_y, nx, ny, ui, uj):
    """−R_SU · U' of a lubricating pair, components (xx, xy, yy, zz) on i then on j:
    S_α = −Σ_β [XG_αβ c_X (nn − I/3)(n·U_β) + YG_αβ c_Y (n U_β + U_β n − 2 nn (n·U_β))
    + YR_αβ c_Y ω_β (n t + t n)], YR = YH or YM (the rotational stresslet convention).
    ``ui, uj``: (u_x, u_y, ω) of i and j (non-affine), indexable 0-2."""
    tx, ty = -ny, nx
    s_i = _stresslet_of(xg[0] * c_x, xg[1] * c_x, yg[0] * c_y, yg[1] * c_y, yr[0] * c_y, yr[1] * c_y,
                        nx, ny, tx, ty, ui, uj)
    s_j = _stresslet_of(xg[2] * c_x, xg[3] * c_x, yg[2] * c_y, yg[3] * c_y, yr[2] * c_y, yr[3] * c_y,
                        nx, ny, tx, ty, ui, uj)
    return s_i, s_j


def strain_stresslet(xm, ym, c_x, c_y, nx, ny):
    """R_SE:E∞ of a lubricating pair at unit rate, (xx, xy, yy, zz) on i then on j:
    S_α = Σ_β [XM_αβ c_X (3/2)(nn − I/3)(n·E·n) + YM_αβ c_Y (n(E·n) + (E·n)n − 2 nn (n·E·n))]."""
    nen, enx, eny, _ = _unit_strain(nx, ny)
    third = 1.0 / 3.0
    sx = 1.5 * nen
    x0, y0 = sx * (nx * nx - third), 2 * nx * enx - 2 * nx * nx * nen
    x1, y1 = sx * nx * ny, nx * eny + ny * enx - 2 * nx * ny * nen
    x2, y2 = sx * (ny * ny - third), 2 * ny * eny - 2 * ny * ny * nen
    x3 = sx * (-third)
    xi, xj = (xm[0] + xm[1]) * c_x, (xm[2] + xm[3]) * c_x
    yi, yj = (ym[0] + ym[1]) * c_y, (ym[2] + ym[3]) * c_y
    return ((xi * x0 + yi * y0, xi * x1 + yi * y1, xi * x2 + yi * y2, xi * x3),
            (xj * x0 + yj * y0, xj * x1 + yj * y1, xj * x2 + yj * y2, xj * x3))


def coulomb(stretch, k_t, limit, cone_rtol):
    """The Coulomb projection of a tangential spring: trial force f = k_t s against the limit μ F_n.

    Returns (f_t, s', slides): beyond the cone the force is set on it (sign kept) and the stretch rescaled
    to match (SLIDING); on the cone within ``cone_rtol`` (relative) also counts as sliding, so a rescaled
    stretch stays SLIDING when re-evaluated; inside, the trial force stands (NON_SLIDING)."""
    f_trial = k_t * stretch
    at_cone = (jnp.abs(f_trial) >= limit * (1.0 - cone_rtol)) & (limit > 0)
    slides = (jnp.abs(f_trial) > limit) | at_cone
    f_t = jnp.where(slides, jnp.sign(f_trial) * limit, f_trial)
    s = jnp.where(slides, f_t / jnp.where(k_t > 0, k_t, 1.0), stretch)
    return f_t, s, slides


def repulsion_magnitude(f0, lam, a_ref, ai, aj, r, h, lfdem_convention):
    """|F_R| of a pair inside the cutoff: F0 a_i a_j/(a_i + a_j) e^{−(r − a_i − a_j)/λ} (LF-DEM's
    convention) or 2 F0 a_i a_j/(a_ref (a_i + a_j)) e^{−h/λ} (the paper's), flat for overlaps."""
    if lfdem_convention:
        amp = f0 * ai * aj / (ai + aj)
        arg = (r - ai - aj) / lam
    else:
        amp = 2.0 * f0 * ai * aj / (a_ref * (ai + aj))
        arg = h / lam
    return amp * jnp.exp(-jnp.maximum(arg, 0.0))


def relative_overlap(ai, aj, r):
    """Overlap a_i + a_j − r relative to the smaller radius (the overlap diagnostic and abort rule)."""
    return (ai + aj - r) / jnp.minimum(ai, aj)


def relaxation_time(xa11, m_x, ai, aj, stiffness):
    """Relaxation time of a contact spring against its normal resistance: (XA11 m_x + min(a_i, a_j)) / K_n
    (the bound the step takes a fraction ``spring_dt`` of)."""
    return (xa11 * m_x + jnp.minimum(ai, aj)) / stiffness


def step_length(vmax, shear_rate, disp_max, dt_max):
    """The time step of the displacement rule: no particle (nor contact point) moves more than
    ``disp_max``, the affine flow included (|γ̇| bound), capped at ``dt_max``."""
    dt = jnp.minimum(disp_max / jnp.maximum(vmax, 1e-300), disp_max / jnp.maximum(jnp.abs(shear_rate), 1e-300))
    return jnp.minimum(dt, dt_max)


def minimum_image(dx, dy, lx, ly, offset):
    """Sliding-brick (Lees-Edwards) minimum image of a separation (dx, dy) in a box lx × ly whose images
    above are shifted by ``offset`` = (strain · ly) mod lx: (dx', dy', k) with k the y-image index (the
    velocity jump's multiplier); rounding half to even, as ``jnp.round``."""
    k = jnp.round(dy / ly)
    dy = dy - k * ly
    dx = dx - k * offset
    dx = dx - lx * jnp.round(dx / lx)
    return dx, dy, k


def verlet_stale(d_max, d_strain, r_cut_max, skin):
    """Verlet criterion under shear: with D the largest non-affine displacement since the list was built
    and Δγ the strain since then, a pair's separation changed by at most 2D + |Δγ| (r_cut_max + 2D); the
    list must be rebuilt once that reaches the skin."""
    return 2.0 * d_max + jnp.abs(d_strain) * (r_cut_max + 2.0 * d_max) >= skin
