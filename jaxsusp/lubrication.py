"""Pairwise lubrication: leading singular terms of the two-sphere resistance functions.

Paper Section II (Eq. 2 and the text after it): squeeze ∝ 1/(h + δ), shear and
pump ∝ log(1/(h + δ)), δ = 1e-3, with h = 2(r − a_i − a_j)/(a_i + a_j) the
scaled gap (J&O's ξ). Only the leading singular term of each function is kept,
as in LF-DEM (Jeffrey & Onishi 1984, J. Fluid Mech. 139, 261; Jeffrey 1992,
Phys. Fluids A 4, 16; corrections Townsend 2023, Phys. Fluids 35, 127126).

Three layers (JAX-MD style):

* :func:`leading_coefficients` — g(β), β = a_j/a_i, in the normalisation of the
  reference table (self terms self-scaled; XA12, YA12, YB12, YC12 in J&O's
  (a_1+a_2) scaling; YH12, XM12, YM12 self-scaled as tabulated);
* :func:`pair_coefficients` — every 11/12/21/22 scalar of a pair in units of
  6πη₀ (force = coefficient × velocity), before the gap multiplier;
* :func:`gap_multipliers` — the regularised singular factors c_X = 1/(h+δ),
  c_Y = log(1/(h+δ)) (0 where 1/(h+δ) ≤ 1).

The tensor algebra (pair blocks of R_FU, R_FE, R_SU, R_SE) lives in
:mod:`jaxsusp.resistance`.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from . import pair_physics as _pp
from .pair_physics import leading_g, pair_scalars

__all__ = [
    "COEFFICIENT_NAMES",
    "leading_coefficients",
    "PairCoefficients",
    "pair_coefficients",
    "gap_multipliers",
]

COEFFICIENT_NAMES = (
    "XA11", "XA12", "YA11", "YA12", "YB11", "YB12", "YC11", "YC12",
    "XG11", "YG11", "YH11", "YH12", "XM11", "XM12", "YM11", "YM12",
)  # fmt: skip


_G_ORDER = ("XA11", "YA11", "YB11", "YC11", "YC12", "XG11", "YG11", "YH11", "YH12", "XM11", "XM12",
            "YM11", "YM12")  # the order of pair_physics.leading_g


def _g(beta):
    return dict(zip(_G_ORDER, leading_g(beta)))


def leading_coefficients(beta) -> dict[str, object]:
    """Leading singular coefficients g(β) of the reference table, β = a_j/a_i.

    X-type functions multiply 1/ξ, Y-type ln(1/ξ). Normalisation: "11" terms
    by the self scales 6πηa₁ (A), 4πηa₁² (B, G), 8πηa₁³ (C, H), (20/3)πηa₁³ (M);
    XA12, YA12 by 3πη(a₁+a₂), YB12 by πη(a₁+a₂)², YC12 by πη(a₁+a₂)³ (J&O);
    YH12, XM12, YM12 by the self scale, as tabulated. Works on arrays.
    """
    beta = jnp.asarray(beta)
    g = _g(beta)
    two = 2.0 / (1.0 + beta)
    out = dict(g)
    out["XA12"] = -two * g["XA11"]
    out["YA12"] = -two * g["YA11"]
    out["YB12"] = -(two**2) * g["YB11"]
    return {k: out[k] for k in COEFFICIENT_NAMES}


class PairCoefficients(NamedTuple):
    """Per-pair resistance scalars in units of 6πη₀ (index order 11, 12, 21, 22).

    Each field has shape (..., 4). Multiply X-type fields by c_X and Y-type by
    c_Y (:func:`gap_multipliers`). XC and ZM have no singular term and are absent.
    """

    XA: jnp.ndarray
    YA: jnp.ndarray
    YB: jnp.ndarray
    YC: jnp.ndarray
    XG: jnp.ndarray
    YG: jnp.ndarray
    YH: jnp.ndarray
    XM: jnp.ndarray
    YM: jnp.ndarray


def pair_coefficients(a_i, a_j) -> PairCoefficients:
    """All 11/12/21/22 leading coefficients of pair (i, j) in units of 6πη₀.

    Dimensional forms (LF-DEM's, docs/conventions.md): A: a_i g; B, G: (2/3)a_i² g;
    C, H: (4/3)a_i³ g (YC12: (a_i+a_j)³/6 g); M: (10/9)a_i³ g. "22" and "21"
    terms follow from β → 1/β and the J&O symmetry rules. The formulas are
    :func:`jaxsusp.pair_physics.pair_scalars` (shared with the host engine).
    """
    rows = pair_scalars(jnp.asarray(a_i), jnp.asarray(a_j))
    return PairCoefficients(*(jnp.stack(r, axis=-1) for r in rows))


def gap_multipliers(h, delta):
    """Regularised singular factors (c_X, c_Y) at scaled gap ``h``.

    c_X = 1/(h + δ), c_Y = log(1/(h + δ)) where 1/(h + δ) > 1, else 0. For
    overlapping pairs (h < 0) the value at h = 0 is used (1/δ, log(1/δ)).
    (:func:`jaxsusp.pair_physics.gap_multipliers`, shared with the host engine.)
    """
    return _pp.gap_multipliers(h, delta)
