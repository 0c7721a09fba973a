"""Contact labels are a property of the state: re-evaluating the same stretches (a snapshot, a restart, a
dt = 0 step as LF-DEM writes its output) gives the same network as the step that produced them."""

import jax.numpy as jnp
import numpy as np

import jaxsusp  # noqa: F401
from jaxsusp import Scene
from jaxsusp import neighbours as nb
from jaxsusp.contact import SLIDING, contact_forces
from jaxsusp.dynamics import init_state, jitted_step
from jaxsusp.geometry import pair_geometry
from jaxsusp.lees_edwards import Box
from jaxsusp.packing import pack


def _sheared_state(steps=400):
    sc = Scene(n=80, phi=0.80, sizes="bidisperse-normal-0.2", sigma=100, kn=2000, seed=4, disp_max=2e-3, cg_rtol=1e-6)
    r = sc.particle_radii()
    res = pack(r, sc.phi, seed=sc.seed)
    box = Box(res.box.lx, res.box.ly, 0.0)
    spec, nl = nb.allocate(res.positions, r, box, h_cut=sc.h_cut, skin=sc.skin)
    model, params = sc.dynamics(spec)
    st = init_state(jnp.asarray(res.positions), jnp.asarray(r), box, spec, nl)
    step = jitted_step(model)
    for _ in range(steps):
        st, rec = step(st, params)
    return sc, model, params, st


def test_reevaluating_a_rescaled_stretch_keeps_the_sliding_label():
    sc, model, params, st = _sheared_state()
    n = st.positions.shape[0]
    geom = pair_geometry(st.positions, st.radii, st.box, st.nlist)
    first = contact_forces(model.force, params.force, geom, st.stretch, n)  # what the next step uses
    n_sl = int(jnp.sum(first.state == SLIDING))
    assert n_sl > 5  # the test must see sliding contacts
    # the dt = 0 re-evaluation: same geometry, the stretches as rescaled onto the cone by `first`
    again = contact_forces(model.force, params.force, geom, first.stretch, n)
    assert np.array_equal(np.asarray(again.state), np.asarray(first.state))
    np.testing.assert_array_equal(np.asarray(again.f_t), np.asarray(first.f_t))
    # and a strict test (|F_t| > μ F_n, LF-DEM's) would have relabelled most of them
    k_t = params.force.kt_ratio * params.force.kn * geom.a_mean
    strict = (np.abs(np.asarray(k_t * first.stretch)) > np.asarray(params.force.mu * first.f_n)) & (np.asarray(first.state) > 0)
    assert strict.sum() < n_sl
