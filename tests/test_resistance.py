"""R_FU, R_FE:E, R_SU, R_SE against dense assembly, symmetry, rigid-body modes and reciprocity."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from _scenes import random_velocities, scene
from jaxsusp.geometry import PairGeometry
from jaxsusp.model import ForceModel, ForceParams
from jaxsusp.resistance import (
    pair_modes,
    resistance_operator,
    strain_forcing,
    strain_stresslets,
    velocity_stresslets,
)

MODELS = [
    ForceModel(),
    ForceModel(lubrication="normal"),
    ForceModel(contact_damping="lubrication"),
    ForceModel(contacts=False, friction=False),
]
P = ForceParams()


@pytest.mark.parametrize("model", MODELS, ids=lambda m: f"{m.lubrication}-{m.contacts}-{m.contact_damping}")
def test_matvec_equals_dense_and_is_spd(model):
    pos, rad, box, nl, geom = scene()
    modes = pair_modes(model, P, geom)
    assert int(jnp.sum(modes.lub)) > 10
    if model.contacts:
        assert int(jnp.sum(modes.dash)) > 10
    op = resistance_operator(model, P, geom, jnp.asarray(rad))
    d = op.dense()
    assert np.max(np.abs(d - d.T)) <= 1e-12 * np.max(np.abs(d))
    assert np.linalg.eigvalsh(d).min() > 0
    for seed in range(3):
        u = random_velocities(len(rad), seed)
        np.testing.assert_allclose(np.asarray(op.matvec(u)).ravel(), d @ np.asarray(u).ravel(), rtol=1e-12, atol=1e-10)
    bd = np.asarray(op.block_diagonal())
    for k in range(0, len(rad), 7):
        np.testing.assert_allclose(bd[k], d[3 * k : 3 * k + 3, 3 * k : 3 * k + 3], rtol=1e-13)


def _pair(a1, a2, gap, n=(1.0, 0.0)):
    n = np.asarray(n) / np.linalg.norm(n)
    return PairGeometry(
        i=jnp.array([0]),
        j=jnp.array([1]),
        valid=jnp.array([True]),
        n=jnp.asarray(n)[None],
        r=jnp.array([a1 + a2 + gap]),
        h=jnp.array([2 * gap / (a1 + a2)]),
        dy=jnp.array([(a1 + a2 + gap) * n[1]]),
        a_i=jnp.array([a1]),
        a_j=jnp.array([a2]),
    )


@pytest.mark.parametrize("a2", [1.0, 1.4, 2.08, 0.48])
@pytest.mark.parametrize("gap", [1e-3, 0.05, -0.01])
def test_pair_block_rigid_body_modes_and_psd(a2, gap):
    """Co-translation and rigid rotation of a pair produce no pair force or torque;
    the 6x6 pair block is positive semi-definite with exactly those 3 null modes.
    (Leading-order terms: the rotation null mode has arm a_1 + a_2, the contact distance.)"""
    a1 = 1.0
    for model in (ForceModel(), ForceModel(contacts=False, friction=False)):
        g = _pair(a1, a2, gap, n=(0.6, 0.8))
        op = resistance_operator(model, P, g, jnp.array([a1, a2]))
        k = np.asarray(op.blocks[0])
        t = np.array([-0.8, 0.6])
        r = a1 + a2
        modes = [
            np.r_[1, 0, 0, 1, 0, 0],  # translate x
            np.r_[0, 1, 0, 0, 1, 0],  # translate y
            np.r_[0, 0, 1, r * t, 1],  # rotate about particle 1's centre
        ]
        for v in modes:
            assert np.max(np.abs(k @ v)) < 1e-9 * np.max(np.abs(k))
        ev = np.linalg.eigvalsh(0.5 * (k + k.T))
        assert ev.min() > -1e-9 * ev.max()
        assert np.sum(ev > 1e-9 * ev.max()) == 3
        assert np.allclose(k, k.T, atol=1e-12 * np.abs(k).max())


@pytest.mark.parametrize("model", MODELS[:3], ids=["tangential", "normal", "lubdamp"])
def test_strain_forcing_obeys_newtons_third_law(model):
    pos, rad, box, nl, geom = scene()
    f = np.asarray(strain_forcing(model, P, geom, len(rad)))
    assert np.max(np.abs(f[:, :2].sum(0))) < 1e-10 * np.abs(f).max()
    assert np.abs(f).max() > 1.0


def test_squeeze_strain_forcing_is_the_affine_squeeze():
    """Squeeze only: R_FE:E equals −R_FU^pair applied to the affine motion of the pair brought to
    contact distance a_i + a_j (the leading-order identity XG11 + XG21 = XA11 (a_i + a_j))."""
    model = ForceModel(lubrication="normal", contacts=False, friction=False)
    pos, rad, box, nl, geom = scene(swell=1.0)
    f = np.asarray(strain_forcing(model, P, geom, len(rad)))
    op = resistance_operator(model, P, geom, jnp.asarray(rad))
    blocks, i, j = np.asarray(op.blocks), np.asarray(op.i), np.asarray(op.j)
    valid = np.asarray(geom.valid)
    r = np.where(valid, np.asarray(geom.r), 1.0)
    dy = np.where(valid, np.asarray(geom.dy) * np.asarray(geom.a_i + geom.a_j) / r, 0.0)
    ref = np.zeros_like(f)
    for p in range(len(i)):
        u = np.r_[0, 0, -0.5, dy[p], 0, -0.5]
        fp = -blocks[p] @ u
        ref[i[p]] += fp[:3]
        ref[j[p]] += fp[3:]
    mask = np.asarray(geom.valid)
    assert mask.sum() > 0
    np.testing.assert_allclose(f[:, :2], ref[:, :2], rtol=1e-10, atol=1e-9)


@pytest.mark.parametrize("model", [ForceModel(), ForceModel(contacts=False, friction=False)], ids=["dash", "lub"])
def test_stresslet_velocity_is_reciprocal_to_strain_forcing(model):
    """Onsager reciprocity of the grand resistance matrix: S(U):E∞ = −U·(R_FE:E∞) for lubricating pairs."""
    pos, rad, box, nl, geom = scene()
    n = len(rad)
    lub_only = model._replace(contacts=False, friction=False) if hasattr(model, "_replace") else model
    lub_only = ForceModel(lubrication=model.lubrication, contacts=False, friction=False)
    # compare the lubrication parts only (dashpots have no stresslet)
    geom_lub = geom._replace(valid=geom.valid & (geom.h > 0))
    f = np.asarray(strain_forcing(lub_only, P, geom_lub, n))
    for seed in range(3):
        u = random_velocities(n, seed)
        s = np.asarray(velocity_stresslets(lub_only, P, geom_lub, u, n))
        assert s[:, 1].sum() == pytest.approx(-(np.asarray(u) * f).sum(), rel=1e-10)
    # LF-DEM's YM variant breaks reciprocity (documented inconsistency)
    ym = ForceModel(contacts=False, friction=False, rotational_stresslet="YM")
    s_ym = np.asarray(velocity_stresslets(ym, P, geom_lub, u, n))
    assert abs(s_ym[:, 1].sum() + (np.asarray(u) * f).sum()) > 1e-6


def test_hydrodynamic_viscosity_is_non_negative():
    """Eq. 9: (R_SE − R_SU R_FU⁻¹ R_FE):E:E ≥ 0 (dissipation), solved densely."""
    model = ForceModel(contacts=False, friction=False)
    for seed in range(3):
        pos, rad, box, nl, geom = scene(seed=seed, swell=1.0)
        n = len(rad)
        op = resistance_operator(model, P, geom, jnp.asarray(rad))
        f = np.asarray(strain_forcing(model, P, geom, n)).ravel()
        u = np.linalg.solve(op.dense(), f).reshape(n, 3)
        s_e = np.asarray(strain_stresslets(model, P, geom, n))[:, 1].sum()
        s_u = np.asarray(velocity_stresslets(model, P, geom, jnp.asarray(u), n))[:, 1].sum()
        assert s_e > 0
        assert s_e + s_u > 0
        # = R_SE:E:E − F·R⁻¹·F by reciprocity
        assert s_e + s_u == pytest.approx(s_e - f @ u.ravel(), rel=1e-9)


def test_strain_stresslet_of_a_pair_is_the_contact_dipole():
    """Squeeze only, pair at 45°: total R_SE:E equals (2/3)(a_i+a_j)·|R_FE:E|·(nn − I/3)·(3/2)… i.e.
    the xy component of the total stresslet equals the xy component of the force dipole r n F."""
    model = ForceModel(lubrication="normal", contacts=False, friction=False)
    for a2 in (1.0, 1.4, 2.08):
        g = _pair(1.0, a2, 1e-3, n=(1.0, 1.0))
        s = np.asarray(strain_stresslets(model, P, g, 2)).sum(0)
        f = np.asarray(strain_forcing(model, P, g, 2))
        r = 1.0 + a2
        # F on 2 is −F on 1; force dipole (a_i n)(F_1) + (−a_j n)(F_2) = r n F_1, xy part n_x F_1y
        nx = 1 / np.sqrt(2)
        dipole_xy = r * nx * f[0, 1]
        assert s[1] == pytest.approx(dipole_xy, rel=1e-10)


def test_operator_is_jittable_and_vmappable():
    pos, rad, box, nl, geom = scene()
    n = len(rad)

    @jax.jit
    def apply(delta, u):
        op = resistance_operator(ForceModel(), P._replace(delta=delta), geom, jnp.asarray(rad))
        return op.matvec(u)

    u = random_velocities(n)
    out = jax.vmap(apply, in_axes=(0, None))(jnp.array([1e-3, 1e-2]), u)
    np.testing.assert_allclose(out[0], apply(1e-3, u), rtol=1e-13)
    assert not np.allclose(out[0], out[1])


def test_squeeze_only_blocks_skip_the_tangential_terms_exactly():
    """The static squeeze-only path (Y terms not traced) equals the full path with Y multipliers 0."""
    from jaxsusp.lubrication import pair_coefficients
    from jaxsusp.resistance import pair_blocks

    pos, rad, box, nl, geom = scene()
    modes = pair_modes(ForceModel(), P, geom)
    coef = pair_coefficients(geom.a_i, geom.a_j)
    full = pair_blocks(coef, modes.m_x, 0.0 * modes.m_y, geom.n, geom.t, True)
    skip = pair_blocks(coef, modes.m_x, modes.m_y, geom.n, geom.t, False)
    np.testing.assert_array_equal(np.asarray(full), np.asarray(skip))


def test_pair_forces_of_the_operator_obey_newtons_third_law():
    """Without the one-body drag, R_FU·u exerts pair forces that sum to zero for any u."""
    pos, rad, box, nl, geom = scene()
    op = resistance_operator(ForceModel(), P, geom, jnp.asarray(rad))
    op = op._replace(drag=jnp.zeros_like(op.drag))
    for seed in range(3):
        f = np.asarray(op.matvec(random_velocities(len(rad), seed)))
        assert np.max(np.abs(f[:, :2].sum(0))) < 1e-11 * np.abs(f).max()


@pytest.mark.parametrize("model", MODELS, ids=lambda m: f"{m.lubrication}-{m.contacts}-{m.contact_damping}")
def test_bulk_stress_sums_equal_the_per_particle_sums(model):
    """``n_particles=None`` (the dynamics' bulk stress: summed over pair slots, no scatter) is the sum of the
    per-particle stresslets and virials, padded slots included in the list."""
    from jaxsusp.contact import pair_virial

    pos, rad, box, nl, geom = scene()
    n = len(rad)
    assert int(jnp.sum(~geom.valid)) > 0
    u = random_velocities(n, 4)
    f = random_velocities(geom.i.shape[0], 5)[:, :2]
    pairs = [
        (strain_stresslets(model, P, geom, n), strain_stresslets(model, P, geom, None)),
        (velocity_stresslets(model, P, geom, u, n), velocity_stresslets(model, P, geom, u, None)),
        (pair_virial(geom, f, n), pair_virial(geom, f, None)),
    ]
    for per_particle, total in pairs:
        assert total.shape == (1, 4) and bool(jnp.all(jnp.isfinite(total)))
        np.testing.assert_allclose(np.asarray(total[0]), np.asarray(per_particle).sum(axis=0), rtol=1e-12,
                                   atol=1e-12 * float(jnp.abs(per_particle).sum()))
