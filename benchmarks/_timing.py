"""Shared helpers of the benchmark scripts (a module, not a script: the benchmarks import it, never each other):
median wall times, a packed state of a scene, the GPU suite's single-system timing, a run file's checkpoint."""

import statistics
import time
from dataclasses import replace

import h5py
import jax
import jax.numpy as jnp
import numpy as np

from jaxsusp import Scene
from jaxsusp import neighbours as nb
from jaxsusp.dynamics import init_state, run_chunk
from jaxsusp.lees_edwards import Box
from jaxsusp.packing import pack
from jaxsusp.run_file import read_state


def median_time(fn, repeats: int) -> float:
    jax.block_until_ready(fn())
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def load(path):
    """(scene, state, spec) of a run file's checkpoint."""
    with h5py.File(path, "r") as f:
        scene = Scene.from_json(f.attrs["scene"])
        state, spec = read_state(f["checkpoint"])
    return scene, state, spec


def prepare(sc: Scene, spec=None):
    """A packed initial state of the scene (and its neighbour spec; ``spec`` given: rebuilt into it)."""
    r = sc.particle_radii()
    res = pack(r, sc.phi, seed=sc.seed)
    box = Box(res.box.lx, res.box.ly, 0.0)
    if spec is None:
        spec, nl = nb.allocate(res.positions, r, box, h_cut=sc.h_cut, skin=sc.skin)
    else:
        spec, nl = nb.rebuild(spec, jnp.asarray(res.positions), jnp.asarray(r), box)
    return init_state(jnp.asarray(res.positions), jnp.asarray(r), box, spec, nl), spec


def median_blocks(fn, blocks=3):
    """(median wall time of ``blocks`` calls, the last output); no compile call first."""
    walls, out = [], None
    for _ in range(blocks):
        t = time.perf_counter()
        out = fn()
        jax.block_until_ready(out)
        walls.append(time.perf_counter() - t)
    return statistics.median(walls), out


def single(n, solver, args, preconditioner="block_jacobi"):
    """ms per step, mean CG iterations and strain per step of the suite's scene at N = ``n`` after ``args.warmup``
    steps, over ``args.steps`` (median of 3 blocks); ``solver`` "host" is ``engine="host"``."""
    engine = "host" if solver == "host" else "jax"  # "host": the whole step on the host (engine="host")
    sc = Scene(n=n, phi=0.78, sizes="bidisperse-normal-0.2", sigma=100, kn=2000, seed=1, disp_max=2e-3, cg_rtol=1e-4,
               solver="numba" if engine == "host" else solver, preconditioner=preconditioner, engine=engine)
    st, spec = prepare(sc)
    spec = replace(spec, capacity=nb.capacity_bucket(1.3 * spec.capacity))  # room for the sheared network
    _, nl = nb.rebuild(spec, st.positions, st.radii, st.box)
    st = st._replace(nlist=nl, stretch=jnp.zeros(spec.capacity))
    model, params = sc.dynamics(spec)
    st, _ = run_chunk(model, st, params, args.warmup)
    jax.block_until_ready(st)
    box0 = float(st.box.strain)
    wall, (st2, rec) = median_blocks(lambda: run_chunk(model, st, params, args.steps))
    dstrain = float(st2.box.strain) - box0
    return 1e3 * wall / args.steps, float(np.mean(np.asarray(rec.cg_iterations))), dstrain / args.steps
