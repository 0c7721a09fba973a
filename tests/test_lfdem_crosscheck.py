"""jaxsusp against LF-DEM's reference runs (``../shared/reference/lfdem_n500``), configuration by configuration.

* The force-based classifier of :mod:`analysis.lfdem` reproduces the sliding fractions measured with an
  instrumented LF-DEM build (0.180 at every step of φ = 0.80, against 0.063 as written).
* One LF-DEM snapshot rebuilt as a jaxsusp state (positions, radii, box and shear offset, stretches
  from the spring-only tangential forces): jaxsusp's non-affine velocities and angular velocities
  equal LF-DEM's ``par_`` values, and its stress-controlled shear rate LF-DEM's.
* The dashpot formula of the classifier equals the tangential row of jaxsusp's own dashpot blocks.
"""

from __future__ import annotations

import glob
from pathlib import Path

import numpy as np
import pytest

import jaxsusp  # noqa: F401
from analysis import lfdem

SHARED = Path(__file__).resolve().parents[2] / "shared" / "reference" / "lfdem_n500"
pytestmark = pytest.mark.skipif(not SHARED.exists(), reason="../shared/reference/lfdem_n500 not present")


def _files(phi):
    d = SHARED / f"phi{phi}"
    return glob.glob(str(d / "par_*"))[0], glob.glob(str(d / "int_*"))[0]


@pytest.fixture(scope="module")
def phi080():
    par, it = _files("0.80")
    return lfdem.read_par(par), lfdem.read_int(it)


def test_classifier_reproduces_the_instrumented_sliding_fraction(phi080):
    pars, ints = phi080
    raw, forces = [], []
    for p, c in zip(pars, ints):
        assert abs(p.strain - c.strain) < 1e-9
        s_raw = lfdem.classify_contacts(c, p, kn=2000.0, states="raw")
        s_f = lfdem.classify_contacts(c, p, kn=2000.0)
        fr = s_raw > 0
        assert np.array_equal(fr, s_f > 0)  # the classifier only relabels frictional contacts
        raw.append(np.mean(s_raw[fr] == 1))
        forces.append(np.mean(s_f[fr] == 1))
        # written "sliding" contacts are on the cone: the classifier keeps every one of them
        assert np.all(s_f[c.state == 3] == 1)
    assert abs(np.mean(raw) - 0.063) < 0.005
    assert abs(np.mean(forces) - 0.180) < 0.01  # instrumented build: 0.180 at every step


def test_spring_force_never_exceeds_the_cone(phi080):
    pars, ints = phi080
    for p, c in zip(pars[:10], ints[:10]):
        ft = lfdem.spring_tangential_force(c, p)
        fr = np.isfinite(ft)
        a = 0.5 * (p.radii[c.pairs[fr, 0]] + p.radii[c.pairs[fr, 1]])
        ratio = np.abs(ft[fr]) / (0.5 * 2000.0 * a**2 * (-c.gap[fr]))
        # the files carry 6 significant digits: the cone is resolved to ~2e-4 (hence tol = 1e-3)
        assert ratio.max() < 1.0 + 1e-3  # without the dashpot subtraction: up to 1.3


def test_dashpot_formula_matches_the_simulator_blocks():
    import jax.numpy as jnp

    from jaxsusp.lubrication import pair_coefficients
    from jaxsusp.resistance import pair_blocks

    rng = np.random.default_rng(3)
    m = 20
    a_i, a_j = rng.uniform(0.6, 1.6, m), rng.uniform(0.6, 1.6, m)
    th = rng.uniform(0, 2 * np.pi, m)
    n = np.stack([np.cos(th), np.sin(th)], 1)
    t = np.stack([-n[:, 1], n[:, 0]], 1)
    u_i, u_j = rng.normal(size=(m, 2)), rng.normal(size=(m, 2))
    w_i, w_j = rng.normal(size=m), rng.normal(size=m)
    delta = 1e-3
    k = np.asarray(pair_blocks(pair_coefficients(jnp.asarray(a_i), jnp.asarray(a_j)), jnp.zeros(m),
                           jnp.full(m, -np.log(delta)), jnp.asarray(n), jnp.asarray(t)))
    up = np.concatenate([u_i, w_i[:, None], u_j, w_j[:, None]], axis=1)
    f_i = -np.einsum("pab,pb->pa", k, up)[:, :2]
    ref = np.sum(f_i * t, axis=1)
    got = lfdem.dashpot_tangential_force(a_i, a_j, n, u_i, u_j, w_i, w_j, delta=delta)
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12)


def _jaxsusp_state(p: lfdem.ParSnapshot, c: lfdem.IntSnapshot, kt_ratio=0.9, kn=2000.0):
    """A jaxsusp state at LF-DEM's snapshot: positions shifted from LF-DEM's centred box into [0, L)."""
    import jax.numpy as jnp

    from jaxsusp import neighbours as nb
    from jaxsusp.dynamics import init_state
    from jaxsusp.lees_edwards import Box

    lx, ly = p.lx, p.ly
    pos = np.mod(p.positions + [0.5 * lx, 0.5 * ly], [lx, ly])
    box = Box(lx, ly, p.strain)
    spec, nl = nb.allocate(pos, p.radii, box, h_cut=0.5, skin=0.3)
    st = init_state(jnp.asarray(pos), jnp.asarray(p.radii), box, spec, nl)
    # stretches: spring-only tangential force / K_t, K_t = kt_ratio k_n ā, into the list's slots
    ft = lfdem.spring_tangential_force(c, p)
    fr = np.isfinite(ft)
    pairs = c.pairs[fr]
    lo, hi = np.minimum(pairs[:, 0], pairs[:, 1]), np.maximum(pairs[:, 0], pairs[:, 1])
    # F_i·t is the same for either order of the pair (n, t and the force all change sign)
    abar = 0.5 * (p.radii[lo] + p.radii[hi])
    s = ft[fr] / (kt_ratio * kn * abar)
    key = {(int(a), int(b)): v for a, b, v in zip(lo, hi, s)}
    li, lj = np.asarray(nl.i), np.asarray(nl.j)
    stretch = np.array([key.get((int(a), int(b)), 0.0) for a, b in zip(li, lj)])
    assert sum(1 for a, b in zip(li, lj) if (int(a), int(b)) in key) == len(key)  # every contact is listed
    return st._replace(stretch=jnp.asarray(stretch)), spec


def _lfdem_geometry(state, c: lfdem.IntSnapshot):
    """jaxsusp's pair geometry with LF-DEM's written gaps and normals for its interacting pairs.

    The par_ positions carry 6 significant digits (1e-4 absolute for a box of 51), which moves the
    scaled gaps of near-contact pairs by ~1e-4, a tenth of δ: the written gaps are exact to 6 digits
    relative. Pairs LF-DEM does not list keep jaxsusp's geometry (they are beyond the cut-off)."""
    import jax.numpy as jnp

    from jaxsusp.geometry import pair_geometry

    g = pair_geometry(state.positions, state.radii, state.box, state.nlist)
    gi, gj = np.asarray(g.i), np.asarray(g.j)
    h, n, r = np.asarray(g.h).copy(), np.asarray(g.n).copy(), np.asarray(g.r).copy()
    lf = {}
    for (a, b), gap, nv in zip(c.pairs, c.gap, c.normal):
        lf[(int(a), int(b))] = (gap, nv)
        lf[(int(b), int(a))] = (gap, -nv)
    ai, aj = np.asarray(g.a_i), np.asarray(g.a_j)
    for k, (a, b) in enumerate(zip(gi, gj)):
        hit = lf.get((int(a), int(b)))
        if hit is not None and bool(g.valid[k]):
            h[k] = hit[0]
            n[k] = hit[1] / np.linalg.norm(hit[1])
            r[k] = (1.0 + 0.5 * hit[0]) * (ai[k] + aj[k])
    return g._replace(h=jnp.asarray(h), n=jnp.asarray(n), r=jnp.asarray(r))


@pytest.mark.parametrize("k", [10, 25])
def test_velocities_match_lfdem_par(phi080, k):
    """One configuration: jaxsusp's U' and ω' from LF-DEM's state equal LF-DEM's written velocities."""

    from jaxsusp import Scene
    from jaxsusp.dynamics import evaluate
    from dataclasses import replace

    pars, ints = phi080
    p, c = pars[k], ints[k]
    state, spec = _jaxsusp_state(p, c)
    sc = Scene(n=p.radii.size, phi=0.8, sizes=None, radii=tuple(p.radii), sigma=100.0, kn=2000.0, mu=0.5,
               kt_ratio=0.9, cg_rtol=1e-12)
    model, params = sc.dynamics(spec)
    model = replace(model, force=replace(model.force, rotational_stresslet="YM"))
    ev = evaluate(model, state, params, geom=_lfdem_geometry(state, c))
    gdot_lf = p.shear_rate
    # non-affine velocities in LF-DEM's centred frame (U∞ = γ̇ z), ω' = ω + γ̇/2 in jaxsusp's sign
    u_lf = p.velocities - np.stack([gdot_lf * p.positions[:, 1], 0 * p.positions[:, 1]], 1)
    w_lf = p.omega + 0.5 * gdot_lf
    # (a) the mobility solve at LF-DEM's rate
    u = np.asarray(gdot_lf * ev.u_rate + ev.u_0)
    err_u = np.linalg.norm(u[:, :2] - u_lf) / np.linalg.norm(u_lf)
    err_w = np.linalg.norm(u[:, 2] - w_lf) / np.linalg.norm(w_lf)
    # measured (snapshots 10 and 25 of φ = 0.80): 1.1e-3 and 5.5e-3; the ω residual is the dashpot-torque
    # split for unequal radii (docs/conventions.md, "Contacts"), the rest the files' 6 digits
    assert err_u < 3e-3, err_u
    assert err_w < 1.5e-2, err_w
    # (b) stress control: the same shear rate (measured 8e-4)
    assert abs(float(ev.shear_rate) - gdot_lf) / gdot_lf < 3e-3
