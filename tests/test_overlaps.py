"""analysis.overlaps: contact overlaps under the Lees-Edwards minimum image against a brute-force loop over
the periodic images, and the per-snapshot profile of a run file against the same loop."""

import math

import numpy as np
import pytest

from analysis.overlaps import overlap_profile, snapshot_overlaps
from analysis.trajectory import iter_snapshots
from jaxsusp import Scene, run


def _brute_distance(pi, pj, lx, ly, strain):
    off = (strain * ly) % lx
    best = math.inf
    for ny in (-1, 0, 1):
        for nx in (-2, -1, 0, 1, 2):
            dx = pj[0] - pi[0] + nx * lx + ny * off
            dy = pj[1] - pi[1] + ny * ly
            best = min(best, math.hypot(dx, dy))
    return best


def test_overlaps_across_the_sheared_boundary_equal_a_brute_force_loop():
    rng = np.random.default_rng(3)
    lx, ly, strain = 10.0, 8.0, 0.37
    pos = rng.uniform(0, [lx, ly], (30, 2))
    rad = rng.uniform(0.2, 2.0, 30)
    pairs = np.array([(i, j) for i in range(30) for j in range(i + 1, 30)])
    ov = snapshot_overlaps(pos, rad, (lx, ly, strain), pairs)
    near = 0
    for k, (i, j) in enumerate(pairs):
        r = _brute_distance(pos[i], pos[j], lx, ly, strain)
        if r < 3.0:  # the sliding-brick image is the nearest one for pairs closer than ~ half the box (contacts)
            assert ov.h[k] == pytest.approx(rad[i] + rad[j] - r, abs=1e-12)
            near += 1
    assert near > 40
    assert np.any(ov.h > 0)  # some pairs overlap
    raw = np.hypot(*(pos[pairs[:, 1]] - pos[pairs[:, 0]]).T)
    crossing = (ov.h > 0) & (rad[pairs[:, 0]] + rad[pairs[:, 1]] - raw < 0)  # overlapping only through an image
    assert np.any(crossing)
    assert np.allclose(ov.a_red, rad[pairs[:, 0]] * rad[pairs[:, 1]] / (rad[pairs[:, 0]] + rad[pairs[:, 1]]))
    assert np.all(ov.a_min <= ov.a_max) and np.all(ov.a_red <= 0.5 * ov.a_max + 1e-15)


def test_profile_of_a_run_file(tmp_path):
    sc = Scene(n=40, phi=0.80, sizes="normal-0.48", sigma=100, kn=2000, seed=1, radius_scale=0.635)
    path = tmp_path / "r.h5"
    run(sc, 0.05, path, snapshot_interval=0.01, chunk=10, progress=False)
    prof = overlap_profile(path, 0.01)
    snaps = list(iter_snapshots(path, 0.01))
    assert len(prof) == len(snaps) >= 3
    assert sum(len(s.pairs) > 0 for s in snaps) >= 3
    for p, s in zip(prof, snaps):
        if len(s.pairs) == 0:
            assert p["n_contacts"] == 0 and math.isnan(p["max_rel_min"])
            continue
        lx, ly, strain = s.box
        h = np.array([s.radii[i] + s.radii[j] - _brute_distance(s.positions[i], s.positions[j], lx, ly, strain)
                      for i, j in s.pairs])
        amin = np.minimum(s.radii[s.pairs[:, 0]], s.radii[s.pairs[:, 1]])
        assert p["n_contacts"] == len(s.pairs) > 0
        assert p["max_rel_min"] == pytest.approx(np.max(h / amin), rel=1e-9)
        assert p["max_abs"] == pytest.approx(np.max(h), rel=1e-9)
        k = int(np.argmax(h / amin))
        assert p["worst_a_min"] == pytest.approx(amin[k])
