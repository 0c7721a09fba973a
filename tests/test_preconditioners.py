"""Cluster block-Jacobi preconditioners against dense assembly, and the solves they give."""

import collections
from dataclasses import replace

import jax.numpy as jnp
import numpy as np
import pytest

import jaxsusp  # noqa: F401
from jaxsusp import Scene
from jaxsusp import neighbours as nb
from jaxsusp.dynamics import evaluate, init_state
from jaxsusp.geometry import pair_geometry
from jaxsusp.lees_edwards import Box
from jaxsusp.packing import pack
from jaxsusp.preconditioners import (_pair_weight, cluster_block_jacobi, cluster_grouping, cluster_partition,
                                     handshake_matching, spd_inverse)
from jaxsusp.resistance import resistance_operator


def _state(n=90, phi=0.80, seed=3):
    sc = Scene(n=n, phi=phi, sizes="bidisperse-normal-0.2", sigma=100, kn=2000, seed=seed, cg_rtol=1e-11)
    r = sc.particle_radii()
    res = pack(r, sc.phi, seed=seed)
    box = Box(res.box.lx, res.box.ly, 0.0)
    spec, nl = nb.allocate(res.positions, r * 1.004, box)  # slightly swollen: contacts and near-contacts
    st = init_state(jnp.asarray(res.positions), jnp.asarray(r * 1.004), box, spec, nl)
    return sc, st, spec


def test_matching_is_a_matching_and_greedy_on_a_path():
    # path 0-1-2-3 with weights 1, 5, 1: the heavy middle edge is matched, the ends stay free
    a, b, w = jnp.array([0, 1, 2]), jnp.array([1, 2, 3]), jnp.array([1.0, 5.0, 1.0])
    mate = np.asarray(handshake_matching(a, b, w, 4))
    assert mate.tolist() == [-1, 2, 1, -1]
    rng = np.random.default_rng(0)
    e = 400
    a, b = rng.integers(0, 100, e), rng.integers(0, 100, e)
    mate = np.asarray(handshake_matching(jnp.asarray(a), jnp.asarray(b), jnp.asarray(rng.random(e)), 100))
    m = mate >= 0
    assert np.all(mate[mate[m]] == np.nonzero(m)[0])  # symmetric, each node at most once


def test_partition_clusters_are_small_and_connected_by_pairs():
    sc, st, spec = _state()
    model, params = sc.dynamics(spec)
    g = pair_geometry(st.positions, st.radii, st.box, st.nlist)
    op = resistance_operator(model.force, params.force, g, st.radii)
    group, slot = (np.asarray(x) for x in cluster_partition(op.i, op.j, _pair_weight(op.blocks), sc.n, 2))
    sizes = collections.Counter(group.tolist())
    assert max(sizes.values()) <= 4 and sum(sizes.values()) == sc.n
    assert sum(1 for s in sizes.values() if s > 1) > sc.n // 5  # the grouping does group
    for gid in sizes:
        slots = slot[group == gid]
        assert len(set(slots.tolist())) == len(slots)  # one slot per member


def test_preconditioner_is_the_inverse_of_the_cluster_blocks():
    sc, st, spec = _state()
    model, params = sc.dynamics(spec)
    g = pair_geometry(st.positions, st.radii, st.box, st.nlist)
    op = resistance_operator(model.force, params.force, g, st.radii)
    a = op.dense()
    group, _ = (np.asarray(x) for x in cluster_partition(op.i, op.j, _pair_weight(op.blocks), sc.n, 2))
    m_dense = np.zeros_like(a)
    for gid in np.unique(group):
        idx = np.concatenate([np.arange(3 * p, 3 * p + 3) for p in np.nonzero(group == gid)[0]])
        m_dense[np.ix_(idx, idx)] = np.linalg.inv(a[np.ix_(idx, idx)])
    apply = cluster_block_jacobi(op, levels=2)
    r = np.random.default_rng(1).normal(size=(sc.n, 3))
    np.testing.assert_allclose(np.asarray(apply(jnp.asarray(r))).ravel(), m_dense @ r.ravel(), rtol=1e-9, atol=1e-11)


def test_spd_inverse():
    rng = np.random.default_rng(2)
    x = rng.normal(size=(5, 12, 12))
    a = x @ np.swapaxes(x, 1, 2) + 0.1 * np.eye(12)
    np.testing.assert_allclose(np.asarray(spd_inverse(jnp.asarray(a))), np.linalg.inv(a), rtol=1e-8, atol=1e-10)


@pytest.mark.slow  # 90 s; the preconditioners' solves and iteration counts are pinned by test_mobility and test_host_solver
def test_solves_agree_with_block_jacobi_in_fewer_iterations():
    sc, st, spec = _state(n=120)
    model, params = sc.dynamics(spec)
    ref = evaluate(model, st, params)
    for kind in ("pairs", "clusters"):
        e = evaluate(replace(model, preconditioner=kind), st, params)
        np.testing.assert_allclose(np.asarray(e.u), np.asarray(ref.u), rtol=1e-7, atol=1e-9)
        assert int(e.info_rate.iterations) < int(ref.info_rate.iterations)
        assert bool(e.info_rate.converged) and bool(e.info_0.converged)


def test_a_grouping_from_another_state_gives_that_grouping_s_exact_block_inverse():
    """A stale grouping (taken from another configuration) with the current operator's blocks: M is the
    inverse of the current cluster blocks of that grouping (dense oracle), singletons and compaction included."""
    sc, st, spec = _state()
    _, st2, _ = _state(seed=4)  # another packing: its grouping is arbitrary for st's operator
    model, params = sc.dynamics(spec)

    def operator(s):
        g = pair_geometry(s.positions, s.radii, s.box, s.nlist)
        return resistance_operator(model.force, params.force, g, s.radii)

    op = operator(st)
    grouping = cluster_grouping(operator(st2), levels=2)
    group = np.asarray(grouping[:, 0])
    assert 1 in collections.Counter(group.tolist()).values()  # singletons present
    a = op.dense()
    m_dense = np.zeros_like(a)
    for gid in np.unique(group):
        idx = np.concatenate([np.arange(3 * p, 3 * p + 3) for p in np.nonzero(group == gid)[0]])
        m_dense[np.ix_(idx, idx)] = np.linalg.inv(a[np.ix_(idx, idx)])
    apply = cluster_block_jacobi(op, levels=2, grouping=grouping)
    r = np.random.default_rng(5).normal(size=(sc.n, 3))
    np.testing.assert_allclose(np.asarray(apply(jnp.asarray(r))).ravel(), m_dense @ r.ravel(), rtol=1e-9, atol=1e-11)
