"""Tests of jaxsusp.linalg (PCG, preconditioners, implicit gradients).

The operator is a synthetic resistance matrix: N particles with 3 dof, random
pairs with 6x6 blocks K_p = B_pᵀ diag(c_p) B_p (c_p > 0) plus a per-particle
drag block, applied matrix-free (gather + segment_sum) and assembled densely in
numpy as the oracle.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxsusp  # noqa: F401  (x64)
from jaxsusp import linalg

N, P = 60, 150


# --------------------------------------------------------------------- operator


def _random_pairs(rng, n, p):
    keys = set()
    while len(keys) < p:
        i, j = rng.integers(0, n, size=2)
        if i != j:
            keys.add((min(i, j), max(i, j)))
    pairs = np.array(sorted(keys))
    return pairs[:, 0], pairs[:, 1]


def make_problem(seed=0, n=N, p=P, stiff=1.0, transform=0.0):
    """Raw (numpy) ingredients: pair modes B (P,3,6), log c (P,3), drag blocks (N,3,3).

    ``transform`` > 0 applies random, badly conditioned 3x3 congruences T_i per
    particle (A -> Tᵀ A T): block-Jacobi is invariant to them, the diagonal
    preconditioner and no preconditioner are not.
    """
    rng = np.random.default_rng(seed)
    i, j = _random_pairs(rng, n, p)
    bmat = rng.normal(size=(p, 3, 6))
    logc = np.log(stiff) + rng.uniform(-1.0, 1.0, size=(p, 3))
    drag = np.einsum("nk,kl->nkl", rng.uniform(0.5, 2.0, size=(n, 3)), np.eye(3))
    if transform:
        t = np.eye(3) + transform * rng.normal(size=(n, 3, 3))
        t *= np.exp(rng.uniform(-2.0, 2.0, size=(n, 1, 1)))
        bmat = np.concatenate(
            [
                np.einsum("pkl,plm->pkm", bmat[:, :, :3], t[i]),
                np.einsum("pkl,plm->pkm", bmat[:, :, 3:], t[j]),
            ],
            axis=2,
        )
        drag = np.einsum("nlk,nlm,nmo->nko", t, drag, t)
    return dict(i=i, j=j, bmat=bmat, logc=logc, drag=drag)


def pair_blocks(bmat, logc):
    return jnp.einsum("pki,pk,pkj->pij", bmat, jnp.exp(logc), bmat)


def matvec(op, u):
    """A u for op = dict(i, j, K (P,6,6), drag (N,3,3)); u (N,3)."""
    n = u.shape[0]
    uij = jnp.concatenate([u[op["i"]], u[op["j"]]], axis=1)
    f = jnp.einsum("pij,pj->pi", op["K"], uij)
    out = jax.ops.segment_sum(f[:, :3], op["i"], num_segments=n)
    out = out + jax.ops.segment_sum(f[:, 3:], op["j"], num_segments=n)
    return out + jnp.einsum("nij,nj->ni", op["drag"], u)


def diag_blocks(op, n):
    k = op["K"]
    blocks = jax.ops.segment_sum(k[:, :3, :3], op["i"], num_segments=n)
    blocks = blocks + jax.ops.segment_sum(k[:, 3:, 3:], op["j"], num_segments=n)
    return blocks + op["drag"]


def to_op(prob, logc=None, drag=None, dtype=jnp.float64):
    logc = prob["logc"] if logc is None else logc
    drag = prob["drag"] if drag is None else drag
    return dict(
        i=jnp.asarray(prob["i"]),
        j=jnp.asarray(prob["j"]),
        K=pair_blocks(jnp.asarray(prob["bmat"], dtype), jnp.asarray(logc, dtype)),
        drag=jnp.asarray(drag, dtype),
    )


def dense(prob, logc=None, drag=None):
    """numpy assembly of the same (3N, 3N) matrix."""
    logc = prob["logc"] if logc is None else logc
    drag = prob["drag"] if drag is None else drag
    n = drag.shape[0]
    k = np.einsum("pki,pk,pkj->pij", prob["bmat"], np.exp(logc), prob["bmat"])
    a = np.zeros((n, 3, n, 3))
    for p, (i, j) in enumerate(zip(prob["i"], prob["j"])):
        idx = (i, j)
        for s in range(2):
            for t in range(2):
                a[idx[s], :, idx[t], :] += k[p, 3 * s : 3 * s + 3, 3 * t : 3 * t + 3]
    for i in range(n):
        a[i, :, i, :] += drag[i]
    return a.reshape(3 * n, 3 * n)


def build_preconditioner(op, kind):
    if kind == "none":
        return None
    blocks = diag_blocks(op, op["drag"].shape[0])
    if kind == "jacobi":
        return linalg.jacobi(jnp.diagonal(blocks, axis1=1, axis2=2))
    return linalg.block_jacobi(blocks)


@partial(jax.jit, static_argnums=(5, 6))
def _solve(op, b, x0, rtol, maxiter, kind, stabilise_every):
    return linalg.cg(
        partial(matvec, op),
        b,
        x0,
        preconditioner=build_preconditioner(op, kind),
        rtol=rtol,
        maxiter=maxiter,
        stabilise_every=stabilise_every,
    )


def solve(op, b, x0=None, rtol=1e-12, maxiter=1000, kind="block_jacobi", stabilise_every=10):
    # Positional call: jit keys its cache on which keywords were passed, and the
    # tests share compilations (rtol and maxiter are traced).
    return _solve(op, b, x0, rtol, maxiter, kind, stabilise_every)


@pytest.fixture(scope="module")
def prob():
    return make_problem(seed=0, stiff=30.0)


@pytest.fixture(scope="module")
def hard():
    return make_problem(seed=1, stiff=300.0, transform=0.3)


def _rhs(seed, n=N):
    return np.random.default_rng(100 + seed).normal(size=(n, 3))


def _true_rel_residual(a, x, b):
    b = np.asarray(b, np.float64).reshape(-1)
    x = np.asarray(x, np.float64).reshape(-1)
    return np.linalg.norm(b - a @ x) / np.linalg.norm(b)


# ------------------------------------------------------------------------ tests


def test_operator_fixture_is_spd_and_matches_dense(prob):
    a = dense(prob)
    u = _rhs(0)
    np.testing.assert_allclose(
        np.asarray(matvec(to_op(prob), jnp.asarray(u))).reshape(-1), a @ u.reshape(-1), rtol=1e-12
    )
    np.testing.assert_allclose(a, a.T, atol=1e-12)
    assert np.linalg.eigvalsh(a).min() > 0


@pytest.mark.parametrize("kind", ["none", "jacobi", "block_jacobi"])
def test_cg_matches_dense_solve(prob, kind):
    a, b = dense(prob), _rhs(0)
    x, info = solve(to_op(prob), jnp.asarray(b), kind=kind)
    x_ref = np.linalg.solve(a, b.reshape(-1))
    assert bool(info.converged)
    assert info.iterations.dtype == jnp.int32 and int(info.iterations) > 0
    err = np.linalg.norm(np.asarray(x).reshape(-1) - x_ref) / np.linalg.norm(x_ref)
    assert err < 1e-10
    true = _true_rel_residual(a, x, b)
    assert float(info.residual) <= 1e-12
    np.testing.assert_allclose(float(info.residual), true, rtol=1e-2, atol=1e-15)


def test_preconditioners_apply_inverse(prob):
    op = to_op(prob)
    blocks = np.asarray(diag_blocks(op, N))
    r = _rhs(1)
    z = np.asarray(linalg.block_jacobi(jnp.asarray(blocks))(jnp.asarray(r)))
    np.testing.assert_allclose(z, np.linalg.solve(blocks, r[..., None])[..., 0], rtol=1e-12)
    d = np.diagonal(blocks, axis1=1, axis2=2)
    np.testing.assert_allclose(np.asarray(linalg.jacobi(jnp.asarray(d))(jnp.asarray(r))), r / d)
    with pytest.raises(ValueError, match="N, d, d"):
        linalg.block_jacobi(jnp.ones((3, 3)))


def test_block_jacobi_reduces_iterations(hard):
    op, b = to_op(hard), jnp.asarray(_rhs(2))
    a = dense(hard)
    iters = {}
    for kind in ("none", "jacobi", "block_jacobi"):
        x, info = solve(op, b, rtol=1e-10, maxiter=5000, kind=kind)
        assert bool(info.converged), kind
        assert _true_rel_residual(a, x, b) < 2e-10
        iters[kind] = int(info.iterations)
    assert iters["block_jacobi"] < iters["none"]
    assert iters["block_jacobi"] < iters["jacobi"]


def test_warm_start(prob):
    op, b = to_op(prob), _rhs(3)
    x_ref = np.linalg.solve(dense(prob), b.reshape(-1)).reshape(N, 3)
    _, cold = solve(op, jnp.asarray(b))
    x, exact = solve(op, jnp.asarray(b), jnp.asarray(x_ref))
    assert bool(exact.converged) and int(exact.iterations) <= 1
    np.testing.assert_allclose(np.asarray(x), x_ref, rtol=1e-10, atol=1e-12)
    guess = x_ref * (1 + 1e-4 * np.random.default_rng(0).normal(size=x_ref.shape))
    _, warm = solve(op, jnp.asarray(b), jnp.asarray(guess))
    assert bool(warm.converged) and int(warm.iterations) < int(cold.iterations)


def test_maxiter_not_converged_and_check_raises(prob):
    x, info = solve(to_op(prob), jnp.asarray(_rhs(4)), maxiter=3)
    assert not bool(info.converged)
    assert int(info.iterations) == 3
    assert float(info.residual) == pytest.approx(_true_rel_residual(dense(prob), x, _rhs(4)))
    with pytest.raises(linalg.SolverError, match=r"velocity solve did not converge: 3 iterations"):
        linalg.check(info)
    with pytest.raises(RuntimeError, match="stress solve"):
        linalg.check(info, what="stress solve")


def test_check_batched_and_host_only():
    ok = linalg.CGInfo(jnp.array([5, 7]), jnp.array([1e-12, 2e-12]), jnp.array([True, True]))
    assert linalg.check(ok) is ok
    bad = linalg.CGInfo(
        jnp.array([[5, 1000], [7, 9]]),
        jnp.array([[1e-12, 3e-4], [2e-12, jnp.nan]]),
        jnp.array([[True, False], [True, False]]),
    )
    with pytest.raises(linalg.SolverError, match=r"2 of 4 systems.*\(0, 1\): 1000 it.*non-finite"):
        linalg.check(bad)
    with pytest.raises(TypeError, match="host-side"):
        jax.jit(lambda i: linalg.check(i).iterations)(ok)


def test_zero_rhs(prob):
    op = to_op(prob)
    z = jnp.zeros((N, 3))
    for x0 in (None, jnp.asarray(_rhs(5))):
        x, info = solve(op, z, x0)
        assert bool(info.converged) and int(info.iterations) == 0
        assert float(info.residual) == 0.0
        np.testing.assert_array_equal(np.asarray(x), 0.0)


def test_not_spd_is_reported_not_hidden():
    d = jnp.concatenate([jnp.ones(5), -jnp.ones(4)])
    b = jnp.ones(9)
    x, info = jax.jit(lambda b: linalg.cg(lambda v: d * v, b, maxiter=50))(b)
    assert not bool(info.converged)
    with pytest.raises(linalg.SolverError):
        linalg.check(info)


def test_vmap_over_ensemble_equals_loop(prob):
    rng = np.random.default_rng(7)
    m = 3
    logc = prob["logc"] + rng.uniform(-1.0, 1.0, size=(m,) + prob["logc"].shape)
    drag = prob["drag"] * rng.uniform(0.5, 2.0, size=(m, N, 1, 1))
    ops = jax.vmap(lambda lc, dr: to_op(prob, lc, dr))(jnp.asarray(logc), jnp.asarray(drag))
    bs = jnp.asarray(rng.normal(size=(m, N, 3)))
    xs, infos = jax.vmap(lambda o, b: solve(o, b))(ops, bs)
    assert infos.iterations.shape == (m,)
    for k in range(m):
        x, info = solve(jax.tree.map(lambda v: v[k], ops), bs[k])
        np.testing.assert_allclose(np.asarray(xs[k]), np.asarray(x), rtol=1e-12, atol=1e-14)
        assert int(infos.iterations[k]) == int(info.iterations)
        assert bool(infos.converged[k])


@pytest.mark.parametrize("strategy", ["sequential", "unroll", "vmap"])
def test_multi_rhs_equals_separate_solves(prob, strategy):
    op = to_op(prob)
    bs = jnp.asarray(np.stack([_rhs(8), 1e-3 * _rhs(9), _rhs(10)]))
    exact = np.linalg.solve(dense(prob), _rhs(10).reshape(-1)).reshape(N, 3)
    x0s = bs.at[2].set(jnp.asarray(exact))
    blocks = diag_blocks(op, N)

    @jax.jit
    def multi(op, bs, x0s):
        return linalg.cg_multi(
            partial(matvec, op),
            bs,
            x0s,
            strategy=strategy,
            preconditioner=linalg.block_jacobi(blocks),
            rtol=1e-12,
        )

    xs, infos = multi(op, bs, x0s)
    assert infos.converged.shape == (3,) and bool(np.all(infos.converged))
    for k in range(3):
        x, info = solve(op, bs[k], x0s[k])
        np.testing.assert_allclose(np.asarray(xs[k]), np.asarray(x), rtol=1e-12, atol=1e-15)
        assert int(infos.iterations[k]) == int(info.iterations)
    assert int(infos.iterations[2]) <= 1


def test_multi_rhs_rejects_bad_input(prob):
    mv = partial(matvec, to_op(prob))
    with pytest.raises(ValueError, match="strategy"):
        linalg.cg_multi(mv, jnp.zeros((2, N, 3)), strategy="parallel")
    with pytest.raises(ValueError, match="X0 has shape"):
        linalg.cg_multi(mv, jnp.zeros((2, N, 3)), jnp.zeros((3, N, 3)))


def test_float32_reports_true_residual(hard):
    op = to_op(hard, dtype=jnp.float32)
    b = jnp.asarray(_rhs(11), jnp.float32)
    a = dense(hard)
    # (rtol, stabilise_every): 1000 means no periodic replacement, only the
    # exit check; 1e-9 is out of float32's reach (cond(A) ~ 7e5).
    for rtol, every in ((1e-5, 10), (1e-5, 1000), (1e-9, 10)):
        x, info = solve(op, b, rtol=rtol, maxiter=800, stabilise_every=every)
        assert x.dtype == jnp.float32 and info.residual.dtype == jnp.float32
        true = _true_rel_residual(a, x, b)
        # b − A x evaluated in float32 is itself uncertain by tens of percent here.
        assert 0.5 * true <= float(info.residual) <= 2 * true
        if rtol == 1e-5:
            assert bool(info.converged) and true <= 2 * rtol
    assert not bool(info.converged) and float(info.residual) > 1e-9
    assert int(info.iterations) == 800
    with pytest.raises(linalg.SolverError, match="800 iterations"):
        linalg.check(info)


def test_dtype_follows_rhs(prob):
    op = to_op(prob)  # float64 operator, returns float64

    def mv(v):
        return matvec(op, v.astype(jnp.float64))

    x, info = linalg.cg(mv, jnp.asarray(_rhs(12), jnp.float32), rtol=1e-5)
    assert x.dtype == jnp.float32 and bool(info.converged)


# ------------------------------------------------------------------- gradients


def _loss_from_x(x, w):
    return jnp.sum(w * x) + 0.5 * jnp.sum(x * x)


@pytest.fixture(scope="module")
def grad_setup(prob):
    rng = np.random.default_rng(13)
    return dict(
        b=_rhs(13),
        w=rng.normal(size=(N, 3)),
        dlogc=rng.normal(size=prob["logc"].shape),
        ddrag=prob["drag"] * rng.normal(size=(N, 1, 1)),
    )


def _loss_dense(prob, logc, drag, b, w):
    x = np.linalg.solve(dense(prob, logc, drag), b.reshape(-1))
    return np.sum(w.reshape(-1) * x) + 0.5 * np.sum(x * x)


def _loss_cg(prob, logc, drag, b, w, x0=None, maxiter=1000):
    x, info = solve(to_op(prob, logc, drag), b, x0, 1e-13, maxiter)
    return _loss_from_x(x, w), info


@pytest.fixture(scope="module")
def value_and_grad(prob):
    # (logc, drag, b, w, maxiter) -> ((loss, info), (dlogc, ddrag, db)), not jitted
    def f(logc, drag, b, w, maxiter):
        return _loss_cg(prob, logc, drag, b, w, None, maxiter)

    return jax.value_and_grad(f, argnums=(0, 1, 2), has_aux=True)


@pytest.fixture(scope="module")
def grad_fn(value_and_grad):
    return jax.jit(value_and_grad)


def test_implicit_grad_matches_finite_differences(prob, grad_setup, grad_fn):
    g = grad_setup
    args = (jnp.asarray(prob["logc"]), jnp.asarray(prob["drag"]), jnp.asarray(g["b"]))
    (_, info), (glogc, gdrag, gb) = grad_fn(*args, jnp.asarray(g["w"]), 1000)
    assert bool(info.converged)

    h = 1e-5
    for name, grad, direction in (
        ("logc", glogc, g["dlogc"]),
        ("drag", gdrag, g["ddrag"]),
        ("b", gb, _rhs(14)),
    ):
        def shifted(eps):
            kw = dict(logc=prob["logc"], drag=prob["drag"], b=g["b"])
            kw[name] = kw[name] + eps * direction
            return _loss_dense(prob, kw["logc"], kw["drag"], kw["b"], g["w"])

        fd = (shifted(h) - shifted(-h)) / (2 * h)
        ad = float(np.sum(np.asarray(grad) * direction))
        assert ad == pytest.approx(fd, rel=1e-6), name

    # d loss / d b = A⁻¹ (w + x) exactly (A symmetric).
    a = dense(prob)
    x = np.linalg.solve(a, g["b"].reshape(-1))
    np.testing.assert_allclose(
        np.asarray(gb).reshape(-1), np.linalg.solve(a, g["w"].reshape(-1) + x), rtol=1e-9
    )


def test_failed_adjoint_solve_gives_nan_gradient(prob, grad_setup, grad_fn):
    g = grad_setup
    args = (jnp.asarray(prob["logc"]), jnp.asarray(prob["drag"]), jnp.asarray(g["b"]))
    (_, info), grads = grad_fn(*args, jnp.asarray(g["w"]), 3)
    assert not bool(info.converged)
    assert all(bool(jnp.all(jnp.isnan(gr))) for gr in grads)


def test_grad_under_vmap_equals_loop(prob, grad_setup, value_and_grad, grad_fn):
    g = grad_setup
    logcs = jnp.stack([jnp.asarray(prob["logc"]), jnp.asarray(prob["logc"]) + 0.5])
    drag, b, w = (jnp.asarray(v) for v in (prob["drag"], g["b"], g["w"]))
    (_, infos), (glogcs, _, _) = jax.jit(
        jax.vmap(value_and_grad, in_axes=(0, None, None, None, None))
    )(logcs, drag, b, w, 1000)
    assert infos.converged.shape == (2,)
    for k in range(2):
        _, (glogc, _, _) = grad_fn(logcs[k], drag, b, w, 1000)
        np.testing.assert_allclose(np.asarray(glogcs[k]), np.asarray(glogc), rtol=1e-9, atol=1e-14)


def test_forward_mode_with_warm_start(prob, grad_setup):
    g = grad_setup
    b = jnp.asarray(g["b"])
    x0 = jnp.asarray(np.linalg.solve(dense(prob), g["b"].reshape(-1)).reshape(N, 3))

    def f(logc):
        return _loss_cg(prob, logc, jnp.asarray(prob["drag"]), b, jnp.asarray(g["w"]), x0)[0]

    _, tangent = jax.jit(lambda p, t: jax.jvp(f, (p,), (t,)))(
        jnp.asarray(prob["logc"]), jnp.asarray(g["dlogc"])
    )
    h = 1e-5
    fd = (
        _loss_dense(prob, prob["logc"] + h * g["dlogc"], prob["drag"], g["b"], g["w"])
        - _loss_dense(prob, prob["logc"] - h * g["dlogc"], prob["drag"], g["b"], g["w"])
    ) / (2 * h)
    assert float(tangent) == pytest.approx(fd, rel=1e-6)
