import numpy as np
import pytest

import jax
import jax.numpy as jnp

from jaxsusp import neighbours as nb
from jaxsusp import sizes
from jaxsusp.lees_edwards import Box, box_for_phi, minimum_image, wrap

from analysis.structure import kdtree_pairs
from jaxsusp.packing import random_packing

STRAINS = [0.0, 0.3, 0.5, 0.99, 7.3]


def brute_pairs(pos, rad, box, h_cut, skin):
    """All i<j with r_ij < (a_i+a_j)(1+h_cut/2) + skin: explicit search over 5 x 3 image cells
    (numpy, independent of jaxsusp.minimum_image)."""
    n = len(pos)
    s = (box.strain * box.ly) % box.lx
    shifts = np.array([(kx * box.lx + ky * s, ky * box.ly) for ky in (-1, 0, 1) for kx in (-2, -1, 0, 1, 2)])
    out = set()
    for i in range(n - 1):
        d = pos[i + 1 :] - pos[i]
        r = np.min(np.linalg.norm(d[None, :, :] + shifts[:, None, :], axis=-1), axis=0)
        rc = (rad[i] + rad[i + 1 :]) * (1 + h_cut / 2) + skin
        for j in np.nonzero(r < rc)[0]:
            out.add((i, i + 1 + int(j)))
    return out


def listed(nl):
    m = np.asarray(nl.mask)
    return set(zip(np.asarray(nl.i)[m].tolist(), np.asarray(nl.j)[m].tolist()))


@pytest.fixture(scope="module")
def packing_8000():
    rad = sizes.preset("lognormal-0.448", 8000, seed=2)
    pos, box = random_packing(rad, 0.8, seed=2)
    return pos, rad, box


@pytest.mark.slow
@pytest.mark.parametrize("strain", STRAINS)
def test_cell_list_matches_brute_force_n8000(packing_8000, strain):
    pos, rad, box = packing_8000
    box = box.with_strain(strain)
    spec, nl = nb.allocate(pos, rad, box, h_cut=0.5, skin=0.3)
    assert spec.method == "cell"
    assert not bool(nl.overflow)
    got = listed(nl)
    assert len(got) == int(nl.count)
    assert got == kdtree_pairs(pos, rad, box, 0.5, 0.3)


@pytest.mark.parametrize("strain", STRAINS)
@pytest.mark.parametrize("preset", ["normal-0.48", "bidisperse-lognormal-0.448"])
def test_cell_and_brute_methods_agree_with_oracle(strain, preset):
    rad = sizes.preset(preset, 600, seed=1)
    box = box_for_phi(rad, 0.7, aspect=1.6).with_strain(strain)
    pos = np.random.default_rng(3).uniform(size=(600, 2)) * [box.lx, box.ly]
    ref = brute_pairs(pos, rad, box, 1.0, 0.2)
    assert ref == kdtree_pairs(pos, rad, box, 1.0, 0.2)  # the two oracles agree
    for method in ("cell", "brute"):
        spec, nl = nb.allocate(pos, rad, box, h_cut=1.0, skin=0.2, method=method)
        assert spec.method == method
        assert listed(nl) == ref
    # sorted by (i, j), padded with the sentinel n
    i, j = np.asarray(nl.i), np.asarray(nl.j)
    key = i.astype(np.int64) * 601 + j
    assert np.all(np.diff(key) > 0) or np.all(np.diff(key[: int(nl.count)]) > 0)
    assert np.all(i[int(nl.count) :] == 600)


def test_cutoff_is_gap_based_and_size_aware():
    """With skin 0 a pair is listed iff its scaled gap h = 2(r - a_i - a_j)/(a_i + a_j) < h_cut."""
    rad = sizes.preset("normal-0.48", 400, seed=5)
    box = box_for_phi(rad, 0.6)
    pos = np.random.default_rng(8).uniform(size=(400, 2)) * [box.lx, box.ly]
    spec, nl = nb.allocate(pos, rad, box, h_cut=0.5, skin=0.0)
    i, j = np.triu_indices(400, 1)
    d = np.asarray(minimum_image(box, jnp.asarray(pos[j] - pos[i]))[0])
    r = np.linalg.norm(d, axis=-1)
    h = 2 * (r - rad[i] - rad[j]) / (rad[i] + rad[j])
    assert listed(nl) == set(zip(i[h < 0.5].tolist(), j[h < 0.5].tolist()))


def test_overflow_is_flagged_and_recovered():
    rad = sizes.preset("normal-0.2", 500, seed=0)
    box = box_for_phi(rad, 0.8).with_strain(0.3)
    pos = np.random.default_rng(0).uniform(size=(500, 2)) * [box.lx, box.ly]
    ref = brute_pairs(pos, rad, box, 0.5, 0.3)
    spec = nb.make_spec(500, rad.max(), [box], 0.5, 0.3, capacity=64, cell_capacity=2)
    nl = nb.build(spec, jnp.asarray(pos), jnp.asarray(rad), box)
    assert bool(nl.overflow)
    assert int(nl.count) > spec.capacity or int(nl.max_occupancy) > spec.cell_capacity
    assert len(listed(nl)) < len(ref)  # incomplete, and it says so
    spec2, nl2 = nb.rebuild(spec, jnp.asarray(pos), jnp.asarray(rad), box)
    assert spec2.capacity > spec.capacity and spec2.cell_capacity > spec.cell_capacity
    assert spec2.capacity % 256 == 0
    assert not bool(nl2.overflow)
    assert listed(nl2) == ref


def test_rebuild_raises_when_it_cannot_recover():
    rad = np.ones(50)
    box = Box(30.0, 30.0)
    pos = np.random.default_rng(0).uniform(size=(50, 2)) * 30.0
    pos[:, :] = 15.0  # all on one point: every pair listed, one cell holds all
    spec = nb.make_spec(50, 1.0, [box], 0.5, 0.3, capacity=8, cell_capacity=1)
    with pytest.raises(nb.NeighbourOverflowError):
        nb.rebuild(spec, jnp.asarray(pos), jnp.asarray(rad), box, headroom=1.0, max_tries=1)


def test_vmap_over_ensemble_with_different_boxes():
    n = 400
    phis = [0.6, 0.72, 0.8]
    rads, poss, lxs, lys = [], [], [], []
    for m, phi in enumerate(phis):
        r = sizes.preset("normal-0.28", n, seed=m)
        b = box_for_phi(r, phi)
        rads.append(r)
        poss.append(np.random.default_rng(m).uniform(size=(n, 2)) * [b.lx, b.ly])
        lxs.append(b.lx)
        lys.append(b.ly)
    boxes = Box(jnp.asarray(lxs), jnp.asarray(lys), jnp.asarray([0.0, 0.3, 7.3]))
    spec, nl = nb.allocate(np.stack(poss), np.stack(rads), boxes, h_cut=0.5, skin=0.3)
    assert nl.i.shape == (3, spec.capacity)
    for m in range(3):
        b = Box(lxs[m], lys[m], float(boxes.strain[m]))
        one = jax.tree_util.tree_map(lambda x: x[m], nl)
        assert listed(one) == brute_pairs(poss[m], rads[m], b, 0.5, 0.3)


def test_needs_rebuild_is_conservative_under_shear():
    """Whenever the Verlet criterion says 'keep', the old list contains every pair within cutoff."""
    rng = np.random.default_rng(9)
    rad = sizes.preset("bidisperse-normal-0.4", 500, seed=9)
    box0 = box_for_phi(rad, 0.75).with_strain(0.2)
    pos0 = rng.uniform(size=(500, 2)) * [box0.lx, box0.ly]
    skin = 0.6
    spec, nl = nb.allocate(pos0, rad, box0, h_cut=0.5, skin=skin)
    kept = rebuilt = 0
    for trial in range(40):
        dgam = rng.uniform(-0.1, 0.1)
        step = rng.normal(scale=rng.uniform(0.0, 0.1), size=(500, 2))
        x = pos0 + np.stack([dgam * pos0[:, 1], np.zeros(500)], axis=1) + step
        box = box0.with_strain(0.2 + dgam)
        x = np.asarray(wrap(box, jnp.asarray(x))[0])
        if bool(nb.needs_rebuild(spec, nl, jnp.asarray(x), box)):
            rebuilt += 1
            continue
        kept += 1
        assert brute_pairs(x, rad, box, 0.5, 0.0) <= listed(nl)
    assert kept > 5 and rebuilt > 5
    # moving by more than half the skin always triggers
    x = pos0.copy()
    x[0] += [0.5 * skin + 1e-3, 0.0]
    assert bool(nb.needs_rebuild(spec, nl, jnp.asarray(x), box0))


def test_bad_input():
    rad = np.ones(10)
    box = Box(20.0, 20.0)
    pos = np.random.default_rng(0).uniform(size=(10, 2)) * 20
    bad = pos.copy()
    bad[3, 0] = np.nan
    with pytest.raises(ValueError, match="positions"):
        nb.allocate(bad, rad, box)
    with pytest.raises(ValueError, match="radii"):
        nb.allocate(pos, -rad, box)
    with pytest.raises(ValueError, match="box too small"):
        nb.allocate(pos, rad, Box(5.0, 5.0))
    with pytest.raises(ValueError, match="h_cut"):
        nb.allocate(pos, rad, box, h_cut=-1.0)
    with pytest.raises(ValueError, match="skin"):
        nb.allocate(pos, rad, box, skin=-1.0)
