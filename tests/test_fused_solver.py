"""The fused two-right-hand-side CG (``linalg.cg_fused``, ``DynamicsModel(solver="fused")``) against dense
solves and against two separate CG runs."""

from dataclasses import replace

import jax
import jax.numpy as jnp
import numpy as np

import jaxsusp  # noqa: F401
from jaxsusp import linalg


def _spd(n, seed, cond=1e3):
    rng = np.random.default_rng(seed)
    q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return (q * np.logspace(0, np.log10(cond), n)) @ q.T


def test_cg_fused_equals_dense_and_separate_runs():
    a = _spd(60, 1)
    rng = np.random.default_rng(2)
    b = rng.normal(size=(2, 20, 3))
    x0 = b + 0.1 * rng.normal(size=b.shape)
    am = jnp.asarray(a)

    def mv(u):
        return (am @ u.reshape(-1)).reshape(u.shape)

    def mvb(u):
        return jnp.stack([mv(u[k]) for k in range(u.shape[0])])

    x, info = linalg.cg_fused(mvb, jnp.asarray(b), jnp.asarray(x0), rtol=1e-12, maxiter=500)
    for k in range(2):
        ref = np.linalg.solve(a, b[k].reshape(-1)).reshape(20, 3)
        np.testing.assert_allclose(np.asarray(x[k]), ref, rtol=1e-9, atol=1e-10)
        xs, inf1 = linalg.cg(mv, jnp.asarray(b[k]), jnp.asarray(x0[k]), rtol=1e-12, maxiter=500)
        np.testing.assert_allclose(np.asarray(x[k]), np.asarray(xs), rtol=1e-10, atol=1e-12)
    # the same recurrence per right-hand side: after 10 iterations the fused and the separate iterates agree
    # to round-off (one more iteration moves them by ≈ 0.1). Iteration counts at convergence are not
    # compared: beyond n = 60 iterations they are set by round-off (155 against 158 with one numpy build)
    xf, _ = linalg.cg_fused(mvb, jnp.asarray(b), jnp.asarray(x0), rtol=1e-30, maxiter=10)
    for k in range(2):
        xs, inf1 = linalg.cg(mv, jnp.asarray(b[k]), jnp.asarray(x0[k]), rtol=1e-30, maxiter=10)
        x11, _ = linalg.cg(mv, jnp.asarray(b[k]), jnp.asarray(x0[k]), rtol=1e-30, maxiter=11)
        scale = np.max(np.abs(np.asarray(xs)))
        assert int(inf1.iterations) == 10
        assert np.max(np.abs(np.asarray(xf[k]) - np.asarray(xs))) < 1e-12 * scale
        assert np.max(np.abs(np.asarray(x11) - np.asarray(xs))) > 1e-3 * scale  # the check can see one step
    assert bool(np.all(np.asarray(info.converged)))


def test_cg_fused_freezes_a_converged_right_hand_side():
    a = _spd(30, 3, cond=10.0)
    am = jnp.asarray(a)
    mvb = jax.vmap(lambda u: am @ u)
    b = jnp.asarray(np.stack([np.linalg.eigh(a)[1][:, 0], np.random.default_rng(4).normal(size=30)]))
    x, info = linalg.cg_fused(mvb, b, rtol=1e-12)
    assert int(info.iterations[0]) < int(info.iterations[1])  # an eigenvector converges in one step
    np.testing.assert_allclose(np.asarray(am @ x[0]), np.asarray(b[0]), atol=1e-10)


def test_cg_fused_gradient_is_the_dense_one():
    a = _spd(12, 5, cond=50.0)
    am = jnp.asarray(a)
    mvb = jax.vmap(lambda u: am @ u)
    w = jnp.asarray(np.random.default_rng(6).normal(size=(2, 12)))

    def loss(b):
        x, _ = linalg.cg_fused(mvb, b, rtol=1e-13)
        return jnp.sum(w * x)

    b = jnp.asarray(np.random.default_rng(7).normal(size=(2, 12)))
    g = jax.grad(loss)(b)
    ref = np.linalg.solve(a, np.asarray(w).T).T  # A symmetric: d/db (w·A⁻¹b) = A⁻¹w
    np.testing.assert_allclose(np.asarray(g), ref, rtol=1e-8, atol=1e-10)


def test_fused_step_equals_sequential_step():
    from jaxsusp import Scene
    from jaxsusp import neighbours as nb
    from jaxsusp.dynamics import evaluate, init_state
    from jaxsusp.lees_edwards import Box
    from jaxsusp.packing import pack

    sc = Scene(n=60, phi=0.78, sizes="bidisperse-normal-0.2", sigma=100, kn=2000, seed=1, cg_rtol=1e-10)
    r = sc.particle_radii()
    res = pack(r, sc.phi, seed=1)
    box = Box(res.box.lx, res.box.ly, 0.0)
    spec, nl = nb.allocate(res.positions, r, box)
    st = init_state(jnp.asarray(res.positions), jnp.asarray(r), box, spec, nl)
    st = st._replace(stretch=jnp.zeros_like(st.stretch))
    model, params = sc.dynamics(spec)
    e1 = evaluate(model, st, params)
    e2 = evaluate(replace(model, solver="fused"), st, params)
    np.testing.assert_allclose(np.asarray(e2.u), np.asarray(e1.u), rtol=1e-9, atol=1e-12)
    assert abs(float(e2.shear_rate) - float(e1.shear_rate)) < 1e-10 * abs(float(e1.shear_rate))
    assert int(e2.info_rate.iterations) == int(e1.info_rate.iterations)
