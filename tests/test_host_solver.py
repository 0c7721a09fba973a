"""The compiled host solver (``solver="numba"``) against dense solves, against jaxsusp.linalg.cg step for
step, its failure semantics, and a whole run against the default solver."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from _scenes import random_velocities, scene
from jaxsusp.model import ForceModel, ForceParams
from jaxsusp.mobility import solve_velocities
from jaxsusp.resistance import resistance_operator

pytest.importorskip("numba")
from analysis.trajectory import read_rheology  # noqa: E402
from jaxsusp import Scene, host_solver, run  # noqa: E402

P = ForceParams()


def _op():
    pos, rad, box, nl, geom = scene()
    assert int(jnp.sum(~geom.valid)) > 0  # padded slots present
    return resistance_operator(ForceModel(), P, geom, jnp.asarray(rad)), len(rad)


def test_host_pcg_solves_the_dense_system():
    op, n = _op()
    a = op.dense()
    for seed in range(2):
        b = np.asarray(random_velocities(n, seed))
        x, k, res, ok = host_solver.pcg(op.blocks, op.i, op.j, op.drag, b, np.zeros_like(b), 1e-12, 5000)
        ref = np.linalg.solve(a, b.ravel()).reshape(n, 3)
        assert ok and res <= 1e-12 and k > 5
        np.testing.assert_allclose(x, ref, rtol=0, atol=1e-9 * np.abs(ref).max())


def test_host_pcg_follows_the_jax_cg_iteration_for_iteration():
    """Same algorithm (warm-start scaling, refresh, restart, stopping test): same iteration counts and the
    same answer to rounding, cold and warm, loose and tight."""
    op, n = _op()
    b = random_velocities(n, 3)
    x_prev = random_velocities(n, 4)
    for x0 in (jnp.zeros_like(b), b + 0.1 * x_prev):
        for rtol in (1e-4, 1e-8, 1e-12):
            xj, ij = solve_velocities(op, b, x0, rtol=rtol, maxiter=5000)
            xh, k, res, ok = host_solver.pcg(op.blocks, op.i, op.j, op.drag, np.asarray(b), np.asarray(x0), rtol, 5000)
            assert ok and bool(ij.converged)
            assert abs(k - int(ij.iterations)) <= 1, (rtol, k, int(ij.iterations))
            np.testing.assert_allclose(xh, np.asarray(xj), rtol=0, atol=10 * rtol * float(jnp.abs(xj).max()))


def test_solve_pair_inside_jit_and_vmap_matches_two_solves():
    op, n = _op()
    b1, b0 = random_velocities(n, 5), random_velocities(n, 6)
    f = jax.jit(lambda op, b1, b0: host_solver.solve_pair(op, b1, b0, jnp.zeros_like(b1), jnp.zeros_like(b0),
                                                          rtol=1e-10, maxiter=5000))
    u1, u0, i1, i0 = f(op, b1, b0)
    for u, b, info in ((u1, b1, i1), (u0, b0, i0)):
        ref, iref = solve_velocities(op, b, None, rtol=1e-10, maxiter=5000)
        assert bool(info.converged) and abs(int(info.iterations) - int(iref.iterations)) <= 1
        np.testing.assert_allclose(np.asarray(u), np.asarray(ref), atol=1e-8 * float(jnp.abs(ref).max()))
    # members of an ensemble (vmap): solved one after the other on the host
    bb1, bb0 = jnp.stack([b1, 2 * b1]), jnp.stack([b0, -b0])
    vu1, vu0, vi1, _ = jax.vmap(lambda b1, b0: host_solver.solve_pair(
        op, b1, b0, jnp.zeros_like(b1), jnp.zeros_like(b0), rtol=1e-10, maxiter=5000))(bb1, bb0)
    np.testing.assert_allclose(np.asarray(vu1[1]), 2 * np.asarray(u1), atol=1e-8 * float(jnp.abs(u1).max()))
    np.testing.assert_allclose(np.asarray(vu0[1]), -np.asarray(u0), atol=1e-8 * float(jnp.abs(u0).max()))
    assert vi1.iterations.shape == (2,)


def test_failures_are_reported_not_hidden():
    op, n = _op()
    b = np.asarray(random_velocities(n, 7))
    # not enough iterations: converged False, the residual says how far
    x, k, res, ok = host_solver.pcg(op.blocks, op.i, op.j, op.drag, b, np.zeros_like(b), 1e-12, 3)
    assert not ok and k == 3 and res > 1e-12
    # an indefinite operator (negative drag on one particle): NaN and not converged, never a crash
    drag = np.asarray(op.drag).copy()
    drag[0] = -1e6
    x, k, res, ok = host_solver.pcg(op.blocks, op.i, op.j, drag, b, np.zeros_like(b), 1e-10, 100)
    assert not ok and not np.isfinite(res)


def test_scene_validation_names_the_field():
    with pytest.raises(ValueError, match="preconditioner must be 'block_jacobi'"):
        Scene(n=50, phi=0.7, sizes="bidisperse-normal-0.2", sigma=10.0, solver="numba", preconditioner="clusters")
    with pytest.raises(ValueError, match="solver must be"):
        Scene(n=50, phi=0.7, sizes="bidisperse-normal-0.2", sigma=10.0, solver="magic")


def test_a_run_with_the_host_solver_follows_the_default_one(tmp_path):
    """Same scene, same steps: the trajectories agree to the solver tolerance over a short run (they are the
    same algorithm; only the summation order differs)."""
    kw = dict(n=64, phi=0.78, sizes="bidisperse-normal-0.2", sigma=100.0, seed=2, cg_rtol=1e-10)
    run(Scene(**kw), strain=0.02, out=tmp_path / "a.h5", snapshot_interval=0.01, progress=False)
    run(Scene(**kw, solver="numba"), strain=0.02, out=tmp_path / "b.h5", snapshot_interval=0.01, progress=False)
    sa, sb = read_rheology(tmp_path / "a.h5"), read_rheology(tmp_path / "b.h5")
    assert len(sa["strain"]) == len(sb["strain"]) > 20
    np.testing.assert_allclose(sb["cg_iterations"], sa["cg_iterations"], atol=2)
    np.testing.assert_allclose(sb["sigma_xy"], sa["sigma_xy"], rtol=1e-6)
    np.testing.assert_allclose(sb["shear_rate"], sa["shear_rate"], rtol=1e-6)


def test_a_run_resumes_with_the_other_solver_but_not_as_another_scene(tmp_path):
    kw = dict(n=64, phi=0.78, sizes="bidisperse-normal-0.2", sigma=100.0, seed=2)
    run(Scene(**kw), strain=0.01, out=tmp_path / "r.h5", snapshot_interval=0.01, progress=False, chunk=10)
    first = read_rheology(tmp_path / "r.h5")["sigma_xy"]
    res = run(Scene(**kw, solver="numba"), strain=0.02, out=tmp_path / "r.h5", snapshot_interval=0.01, progress=False,
              chunk=10)
    after = read_rheology(tmp_path / "r.h5")["sigma_xy"]
    # continued, not restarted: the first leg's records are kept bit for bit (a restart would recompute them
    # with the other solver, which differs in the last digits)
    assert res.strain > 0.015 and after.size > first.size
    np.testing.assert_array_equal(after[: first.size], first)
    with pytest.raises(ValueError, match="different scene"):
        run(Scene(**dict(kw, sigma=50.0), solver="numba"), strain=0.03, out=tmp_path / "r.h5", progress=False)
