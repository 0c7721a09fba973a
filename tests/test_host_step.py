"""The host engine (``engine="host"``, :mod:`jaxsusp.host_step`): a second implementation of the step,
checked against the JAX step (itself tested against dense assemblies, closed forms and conservation laws)
output by output, for every force-model switch, and over chunks with neighbour rebuilds and overflow. Whole
runs and resuming across engines: tests/test_host_solver.py (which compiles the JAX runs they compare with)."""

from dataclasses import replace

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from _scenes import random_velocities, scene

pytest.importorskip("numba")
from jaxsusp import Scene, host_step  # noqa: E402
from jaxsusp import dynamics as dyn  # noqa: E402
from jaxsusp.engines import run_chunk  # noqa: E402
from jaxsusp.state import flag_overflow, refresh_jitted  # noqa: E402
from jaxsusp import neighbours as nb  # noqa: E402
from jaxsusp.contact import NON_SLIDING, SLIDING  # noqa: E402
from jaxsusp.model import ForceModel, ForceParams  # noqa: E402


def _state(n=60, swell=1.004, strain=0.3, seed=0):
    """Contacts (sliding and not: stretches drawn on both sides of the Coulomb cone), lubricating pairs,
    pairs across the Lees-Edwards boundary, padded slots, warm starts."""
    pos, rad, box, _, geom = scene(n=n, swell=1.0, strain=strain)
    rad = rad * swell
    spec, nl = nb.allocate(pos, rad, box, h_cut=0.5, skin=0.1)
    st = dyn.init_state(jnp.asarray(pos), jnp.asarray(rad), box, spec, nl)
    rng = np.random.default_rng(seed)
    return spec, st._replace(stretch=jnp.asarray(rng.normal(scale=2e-3, size=spec.capacity)),
                             u_rate=0.1 * random_velocities(n, 1), u_0=0.1 * random_velocities(n, 2),
                             errors=jnp.asarray(0, jnp.uint32))


MODELS = {
    "default": (ForceModel(), "stress", False),
    "paper conventions, normal lubrication, YM, rate control, Einstein": (
        ForceModel(lubrication="normal", contact_damping="lubrication", spring_scaling="paper",
                   repulsion_convention="paper", rotational_stresslet="YM"), "rate", True),
    "no lubrication, no friction": (ForceModel(lubrication="none", friction=False), "stress", False),
    "no contacts, no repulsion": (ForceModel(contacts=False, friction=False, repulsion=False), "stress", False),
}
_ADVANCE: dict = {}


def _jax_advance(model):
    """The JAX step's advance for ``model`` (its preconditioner aside: one compilation per force model)."""
    key = replace(model, engine="jax", preconditioner="clusters")
    if key not in _ADVANCE:
        _ADVANCE[key] = jax.jit(dyn.make_advance(key))
    return _ADVANCE[key], key


def _compare(model_host, st, p, same_iterations=True):
    hst, hrec, hstale, hstates = host_step.advance(model_host, st, p)
    adv, jm = _jax_advance(model_host)
    jst, jrec, jstale = adv(st, p)
    for f in jrec._fields:
        a, b = np.asarray(getattr(hrec, f)), np.asarray(getattr(jrec, f))
        assert a.dtype == b.dtype, f
        if f == "cg_iterations" and not same_iterations:
            continue
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12 * max(1.0, abs(float(b))), err_msg=f)
    for f in ("positions", "angles", "stretch", "u_rate", "u_0", "shear_rate", "time", "errors", "step"):
        a, b = np.asarray(getattr(hst, f)), np.asarray(getattr(jst, f))
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * max(1.0, float(np.abs(b).max())), err_msg=f)
    np.testing.assert_allclose(float(hst.box.strain), float(jst.box.strain), rtol=1e-12)
    assert hstale == bool(jstale)
    if model_host.force.contacts:
        ev = jax.jit(lambda s: dyn.contact_forces(jm.force, p.force, dyn.pair_geometry(
            s.positions, s.radii, s.box, s.nlist), s.stretch, s.positions.shape[0]).state)(st)
        np.testing.assert_array_equal(hstates, np.asarray(ev))
    return hrec, hstates


@pytest.mark.parametrize("name", list(MODELS))  # every force-model setting in the default set
def test_one_host_step_equals_the_jax_step(name):
    fm, control, einstein = MODELS[name]
    spec, st = _state()
    model = dyn.DynamicsModel(force=fm, spec=spec, control=control, einstein=einstein, solver="numba",
                              preconditioner="clusters", engine="host")
    p = dyn.DynamicsParams(force=ForceParams(), cg_rtol=1e-12, shear_rate=0.7)
    rec, states = _compare(model, st, p)
    assert int(np.sum(~np.asarray(st.nlist.mask))) > 0  # padded slots present
    if fm.contacts:
        assert int(rec.n_contacts) > 10
    if fm.friction:  # both contact states exercised
        assert np.sum(states == SLIDING) > 3 and np.sum(states == NON_SLIDING) > 3
    if not fm.contacts:
        assert int(rec.n_sliding) == 0 and int(rec.n_contacts) > 0  # overlaps counted without contacts


@pytest.mark.parametrize("preconditioner", ["block_jacobi", "pairs"])
def test_the_host_step_with_each_preconditioner(preconditioner):
    """Another preconditioner: other iteration counts, the same step to the (tight) tolerance."""
    spec, st = _state()
    model = dyn.DynamicsModel(force=ForceModel(), spec=spec, solver="numba", preconditioner=preconditioner,
                              engine="host")
    _compare(model, st, dyn.DynamicsParams(force=ForceParams(), cg_rtol=1e-12), same_iterations=False)


def test_the_time_step_bounds_and_error_bits_match():
    """The spring-relaxation bound off (spring_dt = 0) with dt_max binding, and the sticky error bits: a CG
    that cannot reach its tolerance, overlaps above overlap_max."""
    spec, st = _state()
    model = dyn.DynamicsModel(force=ForceModel(), spec=spec, solver="numba", preconditioner="clusters",
                              engine="host", cg_maxiter=2000)
    rec, _ = _compare(model, st, dyn.DynamicsParams(force=ForceParams(), cg_rtol=1e-30, overlap_max=1e-4))
    err = dyn.ErrorCode(int(rec.errors))
    assert err & dyn.ErrorCode.CG_NOT_CONVERGED and err & dyn.ErrorCode.OVERLAP_TOO_LARGE
    rec, _ = _compare(model, st, dyn.DynamicsParams(force=ForceParams(), cg_rtol=1e-12, spring_dt=0.0, dt_max=1e-9))
    assert float(rec.dt) == 1e-9 and not dyn.ErrorCode(int(rec.errors)) & dyn.ErrorCode.CG_NOT_CONVERGED
    _compare(model, st, dyn.DynamicsParams(force=ForceParams(), cg_rtol=1e-12, spring_dt=0.0, dt_max=float("inf")))


def test_a_host_chunk_rebuilds_the_list_where_the_jax_chunk_does():
    """Steps through several neighbour rebuilds: the host chunk against the JAX step's advance, refresh and
    overflow flag applied in sequence (what :func:`jaxsusp.dynamics.make_step` composes): the same
    trajectory to rounding, the same rebuild steps, the same records."""
    spec, st = _state(swell=1.0)
    model = dyn.DynamicsModel(force=ForceModel(), spec=spec, solver="numba", preconditioner="clusters",
                              engine="host")
    p = dyn.DynamicsParams(force=ForceParams(), cg_rtol=1e-12, disp_max=5e-3)
    hs, hr = run_chunk(model, st, p, 40)
    adv, _ = _jax_advance(model)
    refresh = refresh_jitted(spec)
    js, recs, rebuilt = st, [], []
    for k in range(40):
        js, rec, stale = adv(js, p)
        if bool(stale):
            js = refresh(js)
            rebuilt.append(k)
        js, rec = flag_overflow(js, rec)
        recs.append(rec)
    jr = dyn.stack_records(recs)
    assert len(rebuilt) >= 2
    np.testing.assert_allclose(float(hs.nlist.reference_strain), float(js.nlist.reference_strain), rtol=1e-9)
    np.testing.assert_array_equal(np.asarray(hs.nlist.i), np.asarray(js.nlist.i))
    np.testing.assert_allclose(np.asarray(hs.stretch), np.asarray(js.stretch), atol=1e-9)
    for f in jr._fields:
        a, b = np.asarray(getattr(hr, f)), np.asarray(getattr(jr, f))
        assert a.dtype == b.dtype and a.shape == b.shape == (40,), f
        np.testing.assert_allclose(a, b, rtol=1e-7, atol=1e-12, err_msg=f)
    np.testing.assert_allclose(np.asarray(hs.positions), np.asarray(js.positions), atol=1e-9)


def test_an_overflowing_list_is_flagged_as_by_the_jax_step():
    """A list built past its capacity: every step's record and the state carry PAIR_OVERFLOW (the runner
    then grows the list and repeats the chunk), as :func:`jaxsusp.state.flag_overflow` does."""
    spec, st = _state(swell=1.0)
    small = replace(spec, capacity=64)
    nl = nb.build(small, st.positions, st.radii, st.box)
    assert bool(nl.overflow)
    st = dyn.init_state(st.positions, st.radii, st.box, small, nl)
    model = dyn.DynamicsModel(force=ForceModel(), spec=small, solver="numba", engine="host")
    hs, hr = run_chunk(model, st, dyn.DynamicsParams(force=ForceParams(), cg_rtol=1e-8), 2)
    assert int(hs.errors) & dyn.ErrorCode.PAIR_OVERFLOW
    assert all(int(e) & dyn.ErrorCode.PAIR_OVERFLOW for e in np.asarray(hr.errors))


def test_bad_engine_settings_are_refused_naming_the_field(tmp_path):
    with pytest.raises(ValueError, match="engine must be"):
        Scene(engine="gpu")
    with pytest.raises(ValueError, match="needs solver='numba'"):
        Scene(engine="host")
    with pytest.raises(ValueError, match="float64 only"):
        Scene(engine="host", solver="numba", precision="float32")
    from jaxsusp import run_ensemble

    sc = Scene(n=64, phi=0.7, engine="host", solver="numba")
    with pytest.raises(ValueError, match="engine='host'"):
        run_ensemble([sc, replace(sc, phi=0.72)], 0.01, [tmp_path / "a.h5", tmp_path / "b.h5"], strategy="vmap")
