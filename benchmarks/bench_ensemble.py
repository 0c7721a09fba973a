"""Ensemble strategies: aggregate strain units per hour for M members of N particles.

    python benchmarks/bench_ensemble.py --n 1000 --members 1 4 8 16 --strategies vmap sequential
    python benchmarks/bench_ensemble.py --n 1000 --members 1 4 8 16 --strategies shard --host-devices 2

Members: φ evenly spaced in [--phi-min, --phi-max] (default 0.74-0.80), σ = 100, bidisperse twin of the
α = 0.133 row, one seed each, one common neighbour spec. Each member is first sheared ``--warmup`` steps
alone (contacts form), then every strategy runs ``--chunks`` timed chunks of ``--chunk`` steps after one
compile chunk. Aggregate strain/hour = Σ_members strain advanced / wall × 3600 (an early-strain figure: the
steps per strain grow as the contact network builds up). "CG lockstep" = Σ max-over-members iterations /
Σ mean iterations per step: the factor by which a vmapped CG loop runs longer than its average member.
``--host-devices D`` sets ``--xla_force_host_platform_device_count=D`` (before JAX starts) for "shard".
"""

from __future__ import annotations

import os
import statistics
import sys
import time


def main():
    from jaxsusp.config import scene_flags, script_parser
    ap = script_parser(__doc__, scene_flags(n=1000, sigma=100.0))
    ap.add_argument("--members", type=int, nargs="+", default=[1, 4, 8, 16])
    ap.add_argument("--strategies", nargs="+", default=["vmap", "sequential"])
    ap.add_argument("--phi-min", type=float, default=0.74)
    ap.add_argument("--phi-max", type=float, default=0.80)
    ap.add_argument("--chunk", type=int, default=20)
    ap.add_argument("--chunks", type=int, default=3)
    ap.add_argument("--warmup", type=int, default=200)
    ap.add_argument("--host-devices", type=int, default=0)
    ap.add_argument("--cache", default="/tmp/jaxsusp_bench_ensemble")
    args = ap.parse_args()
    if args.host_devices:
        os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") +
                                   f" --xla_force_host_platform_device_count={args.host_devices}").strip()
    import jax
    import jax.numpy as jnp
    import numpy as np

    import jaxsusp  # noqa: F401
    from jaxsusp import neighbours as nb
    from jaxsusp.dynamics import init_state, run_chunk
    from jaxsusp.ensemble import members_chunk
    from jaxsusp.state import stack_trees
    from jaxsusp.packing import pack
    from jaxsusp.scene import Scene

    m_max = max(args.members)
    phis = np.linspace(args.phi_min, args.phi_max, m_max) if m_max > 1 else np.array([0.5 * (args.phi_min + args.phi_max)])
    scenes = [Scene(n=args.n, phi=float(p), sizes="bidisperse-normal-0.2", sigma=args.sigma, seed=k)
              for k, p in enumerate(phis)]
    print(f"# jax {jax.__version__} on {jax.default_backend()}, {len(jax.devices())} device(s), "
          f"{os.cpu_count()} cores, float64, N = {args.n}, sigma = {args.sigma}", flush=True)
    # packings and a common spec (cached between processes)
    os.makedirs(args.cache, exist_ok=True)
    pos, rad, boxes = [], [], []
    for sc in scenes:
        f = os.path.join(args.cache, f"pack_n{sc.n}_phi{sc.phi:.5f}_s{sc.seed}.npz")
        if not os.path.exists(f):
            r = sc.particle_radii()
            res = pack(r, sc.phi, seed=sc.seed)
            np.savez(f, pos=res.positions, rad=r, box=np.array([res.box.lx, res.box.ly]))
        d = np.load(f)
        pos.append(d["pos"])
        rad.append(d["rad"])
        boxes.append(jaxsusp.Box(float(d["box"][0]), float(d["box"][1]), 0.0))
    box_all = jaxsusp.Box(jnp.asarray([b.lx for b in boxes]), jnp.asarray([b.ly for b in boxes]), jnp.zeros(m_max))
    spec, nl = nb.allocate(np.stack(pos), np.stack(rad), box_all, h_cut=0.5, skin=0.3)
    spec = spec.__class__(**{**spec.__dict__, "capacity": nb.capacity_bucket(1.3 * spec.capacity)})
    states = []
    model, _ = scenes[0].dynamics(spec)
    params = [jax.tree.map(lambda v: jnp.asarray(v, jnp.float64), sc.dynamics(spec)[1]) for sc in scenes]
    t = time.perf_counter()
    for k in range(m_max):
        _, nlk = nb.rebuild(spec, jnp.asarray(pos[k]), jnp.asarray(rad[k]), boxes[k])
        st = init_state(pos[k], rad[k], boxes[k], spec, nlk)
        for _ in range(args.warmup // 50):
            st, _ = run_chunk(model, st, params[k], 50)
        states.append(st)
    print(f"# warm-up {args.warmup} steps per member: {time.perf_counter() - t:.0f} s", flush=True)
    print(f"{'strategy':>11}{'M':>4}{'s/chunk':>9}{'member-steps/s':>16}{'strain/h (aggr.)':>18}"
          f"{'per member':>12}{'CG lockstep':>13}{'compile s':>11}", flush=True)
    for strategy in args.strategies:
        for m in args.members:
            sts = states[:m] if m < m_max else states
            if m < m_max:  # spread the φ range evenly over the m members
                pick = np.round(np.linspace(0, m_max - 1, m)).astype(int)
                sts = [states[i] for i in pick]
                prs = [params[i] for i in pick]
            else:
                prs = params
            if strategy == "sequential":
                tc = time.perf_counter()
                for s, p in zip(sts, prs):
                    jax.block_until_ready(run_chunk(model, s, p, args.chunk))
                compile_s = time.perf_counter() - tc
                walls, dstrain = [], 0.0
                cur = list(sts)
                for _ in range(args.chunks):
                    tc = time.perf_counter()
                    out = [run_chunk(model, s, p, args.chunk) for s, p in zip(cur, prs)]
                    jax.block_until_ready(out)
                    walls.append(time.perf_counter() - tc)
                    dstrain += sum(float(o[0].box.strain - s.box.strain) for o, s in zip(out, cur))
                    cur = [o[0] for o in out]
                lockstep = 1.0
            else:
                n_dev = len(jax.devices()) if strategy == "shard" else 1
                bs, bp = stack_trees(sts), stack_trees(prs)
                active = np.ones(m, bool)
                tc = time.perf_counter()
                jax.block_until_ready(members_chunk(model, bs, bp, active, args.chunk, n_dev))
                compile_s = time.perf_counter() - tc
                walls, dstrain, its_max, its_mean = [], 0.0, 0.0, 0.0
                for _ in range(args.chunks):
                    tc = time.perf_counter()
                    new, rec = members_chunk(model, bs, bp, active, args.chunk, n_dev)
                    jax.block_until_ready(new)
                    walls.append(time.perf_counter() - tc)
                    dstrain += float(np.sum(np.asarray(new.box.strain - bs.box.strain)))
                    it = np.asarray(rec.cg_iterations, float)
                    its_max += it.max(axis=1).sum()
                    its_mean += it.mean(axis=1).sum()
                    bs = new
                lockstep = its_max / its_mean
            wall = statistics.median(walls)
            total = sum(walls)
            print(f"{strategy:>11}{m:>4}{wall:>9.2f}{m * args.chunk / wall:>16.1f}{3600 * dstrain / total:>18.2f}"
                  f"{3600 * dstrain / total / m:>12.3f}{lockstep:>13.2f}{compile_s:>11.1f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
