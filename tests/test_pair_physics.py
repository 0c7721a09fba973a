"""The pair formulas written once (jaxsusp.pair_physics): the JAX engine traces them over arrays, the host
engine compiles the same source per pair with numba. Here: the module keeps to the jax.numpy functions the
host engine knows, and every formula gives the same numbers both ways (the numba side on scalars, the JAX
side on arrays), edge cases of the overloaded functions included. The physics of each formula is tested
against its oracles where it is used (test_lubrication, test_resistance, test_contact, test_repulsion,
test_host_step, test_reference_trajectories)."""

import ast
import inspect

import jax.numpy as jnp
import numpy as np
import pytest

from jaxsusp import pair_physics as pp


def test_the_module_uses_only_the_jax_numpy_functions_the_host_engine_compiles():
    tree = ast.parse(inspect.getsource(pp))
    used = {n.attr for n in ast.walk(tree)
            if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name) and n.value.id == "jnp"}
    assert used <= set(pp.JNP_FUNCTIONS), used - set(pp.JNP_FUNCTIONS)
    assert used  # the walk sees the module's calls
    imports = {a.name for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom)) for a in n.names}
    assert imports <= {"annotations", "jax.numpy"}, imports  # plain arithmetic: no other library


numba = pytest.importorskip("numba")
from jaxsusp import _numba_physics  # noqa: E402,F401  (teaches numba the jnp functions)


def _flat(x):
    if isinstance(x, tuple):
        return [v for e in x for v in _flat(e)]
    return [x]


def _nb(f):
    return numba.njit(lambda *a: f(*a))


def _cases(rng, m=40):
    ai = rng.uniform(0.3, 1.7, m)
    aj = rng.uniform(0.3, 1.7, m)
    th = rng.uniform(0, 2 * np.pi, m)
    return ai, aj, np.cos(th), np.sin(th)


def _agree(f, args_arrays, n_flags=0, flags=()):
    """f on arrays (the JAX engine's use) against numba's f on each row's scalars (the host engine's)."""
    jax_out = [np.asarray(v) for v in _flat(f(*[jnp.asarray(a) for a in args_arrays], *flags))]
    g = _nb(f)
    m = len(args_arrays[0])
    for k in range(m):
        host = _flat(g(*[float(a[k]) for a in args_arrays], *flags))
        want = [np.broadcast_to(v, (m,))[k] for v in jax_out]
        np.testing.assert_allclose(host, want, rtol=1e-13, atol=1e-15)


def test_scalar_formulas_agree_between_the_engines():
    rng = np.random.default_rng(0)
    ai, aj, nx, ny = _cases(rng)
    h = rng.uniform(-0.05, 1.5, ai.size)
    r = ai + aj + 0.5 * (ai + aj) * h
    _agree(pp.leading_g, [aj / ai])
    _agree(pp.pair_scalars, [ai, aj])
    _agree(pp.gap_multipliers, [h, np.full_like(h, 1e-3)])
    _agree(pp.relative_overlap, [ai, aj, r])
    for flag in (True, False):
        _agree(pp.spring_stiffness, [np.full_like(h, 2000.0), 0.5 * (ai + aj)], flags=(flag,))
        _agree(pp.repulsion_magnitude, [np.ones_like(h), np.full_like(h, 0.02), np.ones_like(h), ai, aj, r, h],
               flags=(flag,))
        for tangential in (True, False):
            _agree(pp.dashpot_multipliers, [rng.uniform(1e3, 3e3, h.size), 0.5 * (ai + aj), np.full_like(h, 0.5),
                                            np.full_like(h, 1e-3)], flags=(flag, tangential))
    tau = pp.relaxation_time
    _agree(tau, [rng.uniform(0.1, 1, h.size), rng.uniform(1, 1e3, h.size), ai, aj, rng.uniform(1e3, 3e3, h.size)])
    vmax = np.concatenate([[0.0, 0.0], rng.uniform(0, 10, h.size - 2)])
    gdot = np.concatenate([[0.0, -2.0], rng.normal(size=h.size - 2)])
    _agree(pp.step_length, [vmax, gdot, np.full_like(h, 1e-3), np.full_like(h, 5e-3)])
    # minimum image: separations across the sheared boundaries, half-integers included (rounding half to even)
    m = h.size
    dx = np.concatenate([[0.5 * 10.0, -1.5 * 10.0, 2.5 * 10.0], rng.uniform(-25, 25, m - 3)])
    dy = np.concatenate([[0.5 * 8.0, -2.5 * 8.0, 1.5 * 8.0], rng.uniform(-20, 20, m - 3)])
    _agree(pp.minimum_image, [dx, dy, np.full(m, 10.0), np.full(m, 8.0), rng.uniform(0, 10, m)])
    _agree(pp.verlet_stale, [rng.uniform(0, 0.2, m), rng.normal(scale=0.1, size=m), np.full(m, 3.0),
                             np.full(m, 0.4)])


def test_tensor_formulas_agree_between_the_engines():
    """pair_block / forcing / stresslets take 4-rows of scalars: arrays of rows (JAX) or one row (numba)."""
    rng = np.random.default_rng(1)
    ai, aj, nx, ny = _cases(rng, 12)
    rows = [np.stack(r) for r in pp.pair_scalars(ai, aj)]  # 9 × (4, m)
    mx, my = rng.uniform(1, 1e3, ai.size), rng.uniform(0, 7, ai.size)
    ui, uj = rng.normal(size=(3, ai.size)), rng.normal(size=(3, ai.size))
    cases = [
        (pp.pair_block, lambda k: (rows[0][:, k], rows[1][:, k], rows[2][:, k], rows[3][:, k], mx[k], my[k], nx[k],
                                   ny[k]), lambda: (rows[0], rows[1], rows[2], rows[3], mx, my, nx, ny)),
        (pp.strain_forcing, lambda k: (rows[4][:, k], rows[5][:, k], rows[6][:, k], mx[k], my[k], nx[k], ny[k]),
         lambda: (rows[4], rows[5], rows[6], mx, my, nx, ny)),
        (pp.velocity_stresslet, lambda k: (rows[4][:, k], rows[5][:, k], rows[8][:, k], mx[k], my[k], nx[k], ny[k],
                                           ui[:, k], uj[:, k]), lambda: (rows[4], rows[5], rows[8], mx, my, nx, ny, ui, uj)),
        (pp.strain_stresslet, lambda k: (rows[7][:, k], rows[8][:, k], mx[k], my[k], nx[k], ny[k]),
         lambda: (rows[7], rows[8], mx, my, nx, ny)),
    ]
    for f, one, whole in cases:
        extra = (True,) if f is pp.pair_block else ()
        for flags in ([extra, (False,)] if extra else [()]):
            jax_out = [np.broadcast_to(np.asarray(v), ai.shape) for v in
                       _flat(f(*[jnp.asarray(a) for a in whole()], *flags))]
            g = _nb(f)
            for k in range(ai.size):
                host = _flat(g(*[np.ascontiguousarray(a) if np.ndim(a) else float(a) for a in one(k)], *flags))
                np.testing.assert_allclose(host, [v[k] for v in jax_out], rtol=1e-12, atol=1e-13, err_msg=f.__name__)


def test_the_overloaded_functions_match_jax_at_their_edges():
    """sign(0) = 0, where on both branches, maximum/minimum with NaN propagate (as jnp's), log/exp/sqrt/abs."""
    def probe(x, y):
        return (jnp.sign(x), jnp.where(x > y, x, y), jnp.maximum(x, y), jnp.minimum(x, y), jnp.abs(x),
                jnp.exp(-jnp.abs(x)), jnp.sqrt(jnp.abs(x)), jnp.log(jnp.abs(x) + 1.0), jnp.round(x + 0.5))
    g = numba.njit(probe)
    xs = [0.0, -0.0, 1.5, -2.0, np.nan, 3.0]
    ys = [0.0, 1.0, np.nan, -3.0, 1.0, 3.0]
    for x, y in zip(xs, ys):
        want = [float(v) for v in probe(jnp.asarray(x), jnp.asarray(y))]
        np.testing.assert_allclose(g(x, y), want, rtol=1e-15, atol=0, equal_nan=True, err_msg=f"{x}, {y}")
