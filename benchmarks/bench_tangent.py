"""Cost of derivatives (jaxsusp.tangent): compile time against window length, the tangent step against the
plain step, and the tangent's growth rate, from a steady stress-controlled run.

    python benchmarks/bench_tangent.py [--n 200] [--phi 0.76] [--windows 2] [--steps 50,200]
                                       [--wrt mu,kn,sigma] [--runs ~/jaxsusp-runs/tangent] [--fd]

The steady run (host engine where numba is installed, else the JAX engine) is made once under ``--runs``
and reused. For each window length the tangent step's compile cache is cleared first, so every row's
``compile s`` is a fresh compile: the claim is that it does not grow with the window. Run it on an idle
core (``taskset -c 1``); the printed table goes to BENCHMARKS.md, "Derivatives".
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

import h5py
import jax
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import jaxsusp  # noqa: E402
from jaxsusp import Scene, tangent  # noqa: E402
from jaxsusp.config import script_parser  # noqa: E402
from jaxsusp.dynamics import jitted_step  # noqa: E402
from jaxsusp.run_file import read_state  # noqa: E402
from jaxsusp.state import stack_trees  # noqa: E402

ARGS = [
    ("--n", dict(type=int, default=200, help="particles")),
    ("--phi", dict(type=float, default=0.76, help="area fraction")),
    ("--sigma", dict(type=float, default=100.0, help="shear stress (sigma_0)")),
    ("--strain", dict(type=float, default=1.0, help="strain of the steady run")),
    ("--windows", dict(type=int, default=2, help="windows per call (vmapped)")),
    ("--steps", dict(default="50,200", help="window lengths in steps, comma-separated")),
    ("--wrt", dict(default="mu,kn,sigma", help="parameters, comma-separated")),
    ("--strategy", dict(default="auto", help="windows: auto | vmap | sequential (jaxsusp.tangent.default_strategy)")),
    ("--repeats", dict(type=int, default=20, help="plain steps timed (median)")),
    ("--runs", dict(default="~/jaxsusp-runs/tangent", help="folder of the steady run")),
    ("--fd", dict(action="store_true", help="also a central difference of the first window (shortest length) per "
                                           "parameter, run by the plain step (h = 1e-6 relative)")),
    ("--json", dict(default=None, help="write the rows here as JSON")),
]


def main(argv=None):
    a = script_parser(__doc__, ARGS).parse_args(argv)
    runs = Path(os.path.expanduser(a.runs))
    runs.mkdir(parents=True, exist_ok=True)
    try:
        from jaxsusp.host_solver import available
        host = available()
    except ImportError:
        host = False
    scene = Scene(n=a.n, phi=a.phi, sigma=a.sigma, **(dict(engine="host", solver="numba") if host else {}))
    path = runs / f"steady_n{a.n}_phi{a.phi:.4f}_sigma{a.sigma:g}.h5"
    t = time.perf_counter()
    jaxsusp.run(scene, a.strain, path, snapshot_interval=0.02, progress=False)
    print(f"# steady run {path.name} ({'host' if host else 'jax'} engine): {time.perf_counter() - t:.0f} s")
    jscene = replace(scene, engine="jax", solver="sequential")
    with h5py.File(path, "r") as f:
        _, spec = read_state(f["checkpoint"])
        strains = f["snapshots/strain"][()]
        picks = np.round(np.linspace(len(strains) // 2, len(strains) - 1, a.windows)).astype(int)
        starts = [tangent.window_start(jscene, spec, f[f"snapshots/{i:06d}"]) for i in picks]
    model, params = jscene.dynamics(spec)
    step = jitted_step(model)
    t = time.perf_counter()
    jax.block_until_ready(step(starts[0], params))
    plain_compile = time.perf_counter() - t
    s = starts[0]
    times = []
    for _ in range(a.repeats):
        t = time.perf_counter()
        s, rec = step(s, params)
        jax.block_until_ready(s.positions)
        times.append(time.perf_counter() - t)
    plain = statistics.median(times)
    names = tuple(x for x in a.wrt.split(",") if x)
    rows = []
    for n_steps in (int(x) for x in a.steps.split(",")):
        jaxsusp.clear_caches()  # a fresh compile for every window length
        wd = tangent.window_derivatives(model, params, stack_trees(starts), names, n_steps, strategy=a.strategy)
        lam = wd.lyapunov()
        rows.append(dict(n=a.n, phi=a.phi, windows=a.windows, k=len(names), n_steps=n_steps, strategy=a.strategy,
                         window_strain=float(np.mean(wd.strain)), compile_s=wd.compile_s,
                         tangent_step_s=wd.run_s / n_steps, plain_step_s=plain, plain_compile_s=plain_compile,
                         ratio=wd.run_s / n_steps / (a.windows * plain),
                         lyapunov=float(np.nanmean(lam)), sliding=float(wd.n_sliding.mean())))
    print("\n| N | φ | windows × params (strategy) | steps | strain | compile s (tangent / plain) | s per step (tangent / "
          "plain) | tangent ÷ (windows × plain) | λ per strain |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['n']} | {r['phi']} | {r['windows']} × {r['k']} ({r['strategy']}) | {r['n_steps']} | {r['window_strain']:.3g} | "
              f"{r['compile_s']:.0f} / {r['plain_compile_s']:.0f} | {r['tangent_step_s']:.3g} / "
              f"{r['plain_step_s']:.3g} | {r['ratio']:.2f} | {r['lyapunov']:.3g} |")
    if a.fd:
        n_steps = min(int(x) for x in a.steps.split(","))
        wd = tangent.window_derivatives(model, params, stack_trees(starts[:1]), names, n_steps)
        user = {"mu": scene.mu, "kn": scene.kn, "sigma": scene.sigma, "F0": 1.0, "tau_n": scene.tau_n,
                "kt_ratio": scene.kt_ratio, "delta": scene.delta, "debye_length": scene.debye_length}

        def window_value(p):
            st, num, den = starts[0], 0.0, 0.0
            for _ in range(n_steps):
                st, rec = step(st, p)
                num += float(rec.sigma_xy) * float(rec.dt)
                den += float(rec.shear_rate) * float(rec.dt)
            return num / (den * float(tangent.ETA0))

        print("\n| parameter | d eta_r / d theta (tangent) | central difference | relative difference | steps |")
        print("|---|---|---|---|---|")
        for k, name in enumerate(names):
            h = 1e-6 * user[name]
            scale = tangent.PARAMETERS[name][1]
            v = [window_value(tangent.with_parameters(params, (name,), [(user[name] + sg * h) * scale])) for sg in (1, -1)]
            fd = (v[0] - v[1]) / (2 * h)
            ad = float(wd.derivative[0, k])
            rows.append(dict(fd_parameter=name, ad=ad, fd=fd, rel=abs(ad - fd) / abs(fd), n_steps=n_steps))
            print(f"| {name} | {ad:.8g} | {fd:.8g} | {abs(ad - fd) / abs(fd):.1e} | {n_steps} |")
    if a.json:
        Path(a.json).parent.mkdir(parents=True, exist_ok=True)
        Path(a.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
