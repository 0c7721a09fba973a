"""Throughput of the plain-Python (3, 3) pebble game on frictional contact networks.

Contact networks come from bidisperse disk packings in a periodic box (random positions relaxed
by overlap removal with SciPy, then the pairs with the smallest gaps are taken as contacts so that
the mean contact number is z); each contact is non-sliding with probability ``p_ns`` and sliding
otherwise. The isostatic contact number of the (3, 3) game is z_iso = 6 / (2 - (1 - p_ns)), since a
non-sliding contact is two bonds and a sliding one is one (3N - 3 bonds make N bodies rigid).

Run:  python benchmarks/bench_pebble.py [--sizes 1000 3000 8000] [--repeats 5]
Prints, per N and z: the median wall time over the repeats of one full snapshot analysis
(``rigid_clusters``: validation, pebble game, rigid-cluster decomposition, stressed contacts;
then ``rigid_fraction``), f_rig with the paper's boundary rule, the rigid fraction without it
(f_all) and the largest cluster.
"""

from __future__ import annotations

import os
import statistics
import sys
import time

import numpy as np
from scipy.spatial import cKDTree

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from analysis.order import rigid_fraction  # noqa: E402
from analysis.pebble import rigid_clusters  # noqa: E402


def packing(n: int, phi: float = 0.84, seed: int = 0, iters: int = 300):
    """Bidisperse (1 : 1.4, equal numbers) disks relaxed to small overlaps in a periodic square."""
    rng = np.random.default_rng(seed)
    radii = np.where(np.arange(n) % 2 == 0, 0.5, 0.7)
    side = float(np.sqrt(np.pi * np.sum(radii**2) / phi))
    x = rng.uniform(0, side, (n, 2))
    cut = 2 * radii.max()
    for _ in range(iters):
        tree = cKDTree(x, boxsize=side)
        pairs = tree.query_pairs(cut, output_type="ndarray")
        i, j = pairs[:, 0], pairs[:, 1]
        d = x[i] - x[j]
        d -= side * np.round(d / side)
        r = np.sqrt((d**2).sum(1))
        ov = radii[i] + radii[j] - r
        m = ov > 0
        if not m.any():
            break
        f = (ov[m] / np.maximum(r[m], 1e-12))[:, None] * d[m] * 0.5
        np.add.at(x, i[m], f)
        np.add.at(x, j[m], -f)
        x %= side
    return x, radii, side


def contact_network(x, radii, side, z: float, p_ns: float, seed: int = 0):
    """The round(z N / 2) pairs with the smallest gaps as contacts, states drawn at random."""
    n = len(x)
    tree = cKDTree(x, boxsize=side)
    pairs = tree.query_pairs(2.0 * radii.max() + 0.5, output_type="ndarray")
    d = x[pairs[:, 0]] - x[pairs[:, 1]]
    d -= side * np.round(d / side)
    gap = np.sqrt((d**2).sum(1)) - radii[pairs[:, 0]] - radii[pairs[:, 1]]
    order = np.argsort(gap)[: int(round(z * n / 2))]
    rng = np.random.default_rng(seed)
    sliding = rng.random(len(order)) >= p_ns
    return [(int(a), int(b), bool(s)) for (a, b), s in zip(pairs[order], sliding)]


def main(argv=None) -> None:
    from jaxsusp.config import scene_flags, script_parser
    ap = script_parser(__doc__, scene_flags(sizes=[1000, 3000, 8000], many=('sizes',)))
    ap.add_argument("--z", type=float, nargs="+", default=[2.5, 3.0, 3.3, 3.6, 4.0, 5.0])
    ap.add_argument("--p-ns", type=float, default=0.8, help="probability a contact is non-sliding")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    z_iso = 6.0 / (2.0 - (1.0 - args.p_ns))
    print(f"(3,3) pebble game, CPython {sys.version.split()[0]}; p_ns = {args.p_ns}, "
          f"z_iso = {z_iso:.3f}; median of {args.repeats} repeats")
    print(f"{'N':>6} {'z':>5} {'z/z_iso':>7} {'contacts':>8} {'bonds':>6} {'redund':>6} "
          f"{'f_rig':>6} {'f_all':>6} {'largest':>7} {'s/snapshot':>10}")
    for n in args.sizes:
        x, radii, side = packing(n, seed=n)
        for z in args.z:
            contacts = contact_network(x, radii, side, z, args.p_ns, seed=int(10 * z))
            times = []
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                res = rigid_clusters(n, contacts)
                frac = rigid_fraction(res, contacts)
                times.append(time.perf_counter() - t0)
            f_all = res.n_rigid_particles / n
            print(f"{n:>6} {z:>5.2f} {z / z_iso:>7.2f} {len(contacts):>8} {res.n_bonds:>6} "
                  f"{res.n_redundant_bonds:>6} {frac.f_rig:>6.3f} {f_all:>6.3f} "
                  f"{res.largest_cluster_size:>7} {statistics.median(times):>10.4f}")


if __name__ == "__main__":
    main()
