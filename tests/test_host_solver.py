"""The compiled host solver (``solver="numba"``) against dense solves, against jaxsusp.linalg.cg step for
step, its failure semantics, and a whole run against the default solver."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from _scenes import random_velocities, scene
from jaxsusp.model import ForceModel, ForceParams
from jaxsusp.linalg import cg
from jaxsusp.mobility import solve_velocities
from jaxsusp.preconditioners import cluster_block_jacobi
from jaxsusp.resistance import resistance_operator

pytest.importorskip("numba")
from analysis.trajectory import read_rheology  # noqa: E402
from jaxsusp import Scene, host_solver, run  # noqa: E402

P = ForceParams()


def _op():
    pos, rad, box, nl, geom = scene()
    assert int(jnp.sum(~geom.valid)) > 0  # padded slots present
    return resistance_operator(ForceModel(), P, geom, jnp.asarray(rad)), len(rad)


def _host_args(op, n):
    return op.blocks, np.minimum(np.asarray(op.i), n - 1), np.minimum(np.asarray(op.j), n - 1), op.drag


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


def test_the_packed_symmetric_product_is_r_fu():
    """The solves read the non-zero blocks packed as 21 upper-triangle entries: the product is the dense one."""
    op, n = _op()
    operator, _ = host_solver._prepare(*_host_args(op, n))
    assert operator[0].shape[1] == 21 and 0 < operator[0].shape[0] < op.blocks.shape[0]  # zero blocks dropped
    x = np.asarray(random_velocities(n, 11))
    out = np.empty_like(x)
    from jaxsusp.host_solver import _matvec

    _matvec(operator, x, out)
    ref = (op.dense() @ x.ravel()).reshape(n, 3)
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-12 * np.abs(ref).max())


def _greedy_oracle(blocks, pi, pj, n, kmax):
    """The grouping rule in plain Python: live pairs by falling weight bin (8 per octave), slot order inside a
    bin, joined while the union has ≤ kmax members."""
    import math

    w = np.abs(blocks[:, 0:2, 3:5]).sum(axis=(1, 2))
    live = [p for p in range(len(w)) if w[p] > 0 and pi[p] != pj[p]]
    lo = min(w[p] for p in live)
    order = sorted(live, key=lambda p: (-int(8.0 * math.log2(w[p] / lo)), p))
    cluster = {a: {a} for a in range(n)}
    for p in order:
        a, b = cluster[pi[p]], cluster[pj[p]]
        if a is not b and len(a) + len(b) <= kmax:
            u = a | b
            for m in u:
                cluster[m] = u
    return cluster


@pytest.mark.parametrize("kind, kmax", [("pairs", 2), ("clusters", 4)])
def test_the_greedy_grouping_against_a_plain_python_oracle(kind, kmax):
    op, n = _op()
    blocks, pi, pj, drag = (np.asarray(a) for a in _host_args(op, n))
    g = host_solver.grouping(blocks, pi, pj, drag, kind)
    cluster = _greedy_oracle(blocks, pi, pj, n, kmax)
    sizes = np.bincount(g[:, 0], minlength=n)
    assert sizes.max() == kmax and (sizes >= 2).sum() > 3  # real clusters formed, none too large
    for a in range(n):
        members = sorted(cluster[a])
        assert g[a, 0] == members[0] and g[a, 1] == members.index(a), a
    # maximal: no live pair joins two clusters whose union would still fit
    w = np.abs(blocks[:, 0:2, 3:5]).sum(axis=(1, 2))
    for p in np.flatnonzero(w > 0):
        if g[pi[p], 0] != g[pj[p], 0]:
            assert sizes[g[pi[p], 0]] + sizes[g[pj[p], 0]] > kmax


@pytest.mark.parametrize("kind, levels", [("pairs", 1), ("clusters", 2)])
def test_cluster_pcg_against_dense_and_the_jax_cg_with_the_same_clusters(kind, levels):
    """Exact cluster inverses: the same iteration as jaxsusp.linalg.cg with cluster_block_jacobi on the host's
    grouping (counts within 1, answers to rounding), fewer iterations than block-Jacobi, the dense answer."""
    op, n = _op()
    args = _host_args(op, n)
    a = op.dense()
    m = cluster_block_jacobi(op, levels=levels, grouping=jnp.asarray(host_solver.grouping(*args, kind)))
    b = random_velocities(n, 8)
    for x0 in (jnp.zeros_like(b), b + 0.1 * random_velocities(n, 9)):
        for rtol in (1e-4, 1e-8, 1e-12):
            x, k, res, ok = host_solver.pcg(*args, np.asarray(b), np.asarray(x0), rtol, 5000, preconditioner=kind)
            xj, ij = cg(op.matvec, b, x0, preconditioner=m, rtol=rtol, maxiter=5000)
            _, kbj, _, _ = host_solver.pcg(*args, np.asarray(b), np.asarray(x0), rtol, 5000)
            assert ok and res <= rtol and bool(ij.converged)
            assert abs(k - int(ij.iterations)) <= 1, (rtol, k, int(ij.iterations))
            assert k < kbj
            np.testing.assert_allclose(x, np.asarray(xj), rtol=0, atol=10 * rtol * float(jnp.abs(xj).max()))
    ref = np.linalg.solve(a, np.asarray(b).ravel()).reshape(n, 3)
    x, k, res, ok = host_solver.pcg(*args, np.asarray(b), np.zeros((n, 3)), 1e-12, 5000, preconditioner=kind)
    np.testing.assert_allclose(x, ref, rtol=0, atol=1e-9 * np.abs(ref).max())


def test_a_cluster_that_is_not_spd_is_reported():
    op, n = _op()
    blocks, pi, pj, drag = (np.asarray(a).copy() for a in _host_args(op, n))
    g = host_solver.grouping(blocks, pi, pj, drag, "clusters")
    a = int(np.flatnonzero(np.bincount(g[:, 0], minlength=n) >= 2)[0])  # a particle in a cluster of ≥ 2
    drag[a] = -1e6
    b = np.asarray(random_velocities(n, 10))
    x, k, res, ok = host_solver.pcg(blocks, pi, pj, drag, b, np.zeros_like(b), 1e-10, 100, preconditioner="clusters")
    assert not ok and not np.isfinite(res)
    with pytest.raises(ValueError, match="preconditioner must be one of"):
        host_solver.pcg(blocks, pi, pj, drag, b, np.zeros_like(b), 1e-10, 100, preconditioner="ilu")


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
    with pytest.raises(ValueError, match="preconditioner must be 'block_jacobi', 'pairs' or 'clusters'"):
        Scene(n=50, phi=0.7, sizes="bidisperse-normal-0.2", sigma=10.0, solver="numba", preconditioner="ilu")
    with pytest.raises(ValueError, match="solver must be"):
        Scene(n=50, phi=0.7, sizes="bidisperse-normal-0.2", sigma=10.0, solver="magic")


@pytest.mark.slow  # heavy (80 s): test_host_step and the iteration-for-iteration tests cover it; CI's budget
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
    # the cluster preconditioner: the same trajectory to the tolerance, in fewer iterations
    run(Scene(**kw, solver="numba", preconditioner="clusters"), strain=0.02, out=tmp_path / "c.h5",
        snapshot_interval=0.01, progress=False)
    sc = read_rheology(tmp_path / "c.h5")
    assert len(sc["strain"]) == len(sa["strain"])
    assert sc["cg_iterations"].sum() < 0.8 * sa["cg_iterations"].sum()
    np.testing.assert_allclose(sc["sigma_xy"], sa["sigma_xy"], rtol=1e-6)
    np.testing.assert_allclose(sc["shear_rate"], sa["shear_rate"], rtol=1e-6)
    # the whole step on the host (engine="host", tests/test_host_step.py): the cluster run's trajectory, with
    # its neighbour rebuilds, records and snapshots, to rounding
    run(Scene(**kw, solver="numba", preconditioner="clusters", engine="host"), strain=0.02, out=tmp_path / "d.h5",
        snapshot_interval=0.01, progress=False)
    sd = read_rheology(tmp_path / "d.h5")
    assert len(sd["strain"]) == len(sc["strain"])
    np.testing.assert_allclose(sd["cg_iterations"], sc["cg_iterations"], atol=1)
    for f in ("sigma_xy", "shear_rate", "n_contacts", "max_overlap"):
        np.testing.assert_allclose(sd[f], sc[f], rtol=1e-6, err_msg=f)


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
    # and on with the whole step on the host: continued again
    res = run(Scene(**kw, solver="numba", engine="host"), strain=0.03, out=tmp_path / "r.h5", snapshot_interval=0.01,
              progress=False, chunk=10)
    third = read_rheology(tmp_path / "r.h5")["sigma_xy"]
    assert res.strain > 0.025 and third.size > after.size
    np.testing.assert_array_equal(third[: after.size], after)
    with pytest.raises(ValueError, match="different scene"):
        run(Scene(**dict(kw, sigma=50.0), solver="numba"), strain=0.04, out=tmp_path / "r.h5", progress=False)
