"""First check of a steady derivative: ensemble sensitivity (jaxsusp.sensitivity) against a finite
difference of long steady runs, one scene, one parameter.

    python scripts/derivative_check.py [--n 200] [--phi 0.76] [--param mu] [--rel 0.2] [--strain 8]
                                       [--transient 2] [--windows 8] [--lengths 0.005,0.01,0.02,0.04]
                                       [--sizes bidisperse-normal-0.2] [--radius-scale 1 | rms] [--seed 0]
                                       [--runs ~/jaxsusp-runs/derivatives] [--out results/derivatives]

Three steady runs from the same packing (host engine where numba is installed): θ(1 − rel), θ, θ(1 + rel);
the finite-difference slope is the least-squares line through their steady η_r (block errors), its error
propagated; the three points also give the quadratic coefficient, whose term at ±rel is reported beside
the slope error (the step rule: Δθ = rel·θ with rel = 0.2 unless that term exceeds the slope's error). A
``--seed`` is an independent packing (and size sample), not a restart. At θ the ensemble sensitivity over ``--windows`` windows for each window length in
``--lengths`` (strain). Writes ``check_<scene>.json`` and a markdown table (stdout). Run files stay under
``--runs`` and are reused; the committed JSON is the result. Each window length also keeps its late
readings (the response after 1/4, 1/2, 3/4 of the window: ``Sensitivity.late``); ``--extend`` adds the lengths
not yet there and re-reads the ones committed without late readings (the same windows: checked). This is issue 30 item 3's first point, not
its study (several φ, seeds, the bias–variance curve).
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import jaxsusp  # noqa: E402
from jaxsusp import Scene  # noqa: E402
from jaxsusp.config import script_parser  # noqa: E402

ARGS = [
    ("--n", dict(type=int, default=200, help="particles")),
    ("--phi", dict(type=float, default=0.76, help="area fraction")),
    ("--sigma", dict(type=float, default=100.0, help="shear stress (sigma_0)")),
    ("--param", dict(default="mu", help="parameter (a Scene field: mu, kn, sigma)")),
    ("--rel", dict(type=float, default=0.2, help="relative step of the finite difference")),
    ("--strain", dict(type=float, default=8.0, help="strain of each run")),
    ("--transient", dict(type=float, default=2.0, help="strain discarded at the start of each run")),
    ("--windows", dict(type=int, default=8, help="windows per length")),
    ("--lengths", dict(default="0.005,0.01,0.02,0.04", help="window strains, comma-separated")),
    ("--sizes", dict(default="bidisperse-normal-0.2", help="size distribution preset")),
    ("--radius-scale", dict(default="1", help="radius scale, or 'rms' for a = sqrt(<a^2>) of the preset")),
    ("--seed", dict(type=int, default=0, help="packing seed (an independent start)")),
    ("--dry-name", dict(action="store_true", help="print the result JSON's path and stop")),
    ("--extend", dict(action="store_true", help="add the --lengths not yet in an existing result JSON (its finite "
                                                "difference kept; only the centre run is needed, re-created if gone)")),
    ("--runs", dict(default="~/jaxsusp-runs/derivatives", help="folder of the run files")),
    ("--out", dict(default="results/derivatives", help="folder of the committed JSON")),
]


LATE = (0.25, 0.5, 0.75)  # the late readings kept per window length (sensitivity(..., discard=q))


def _host() -> dict:
    try:
        from jaxsusp.host_solver import available

        return dict(engine="host", solver="numba") if available() else {}
    except ImportError:
        return {}


def main(argv=None):
    a = script_parser(__doc__, ARGS).parse_args(argv)
    if a.radius_scale == "rms":
        from jaxsusp.sizes import preset

        r = np.asarray(preset(a.sizes, a.n, seed=a.seed), dtype=float)
        scale = float(1.0 / np.sqrt(np.mean(r**2)))
    else:
        scale = float(a.radius_scale)
    base = Scene(n=a.n, phi=a.phi, sigma=a.sigma, sizes=a.sizes, radius_scale=scale, seed=a.seed, **_host())
    tag = ("" if a.sizes == "bidisperse-normal-0.2" else f"_{a.sizes}") + (f"_seed{a.seed}" if a.seed else "")
    theta = float(getattr(base, a.param))
    name = f"check_n{a.n}_phi{a.phi:.4f}_sigma{a.sigma:g}{tag}_{a.param}.json"
    if a.dry_name:
        print(Path(a.out) / name)
        return
    runs = Path(os.path.expanduser(a.runs))
    runs.mkdir(parents=True, exist_ok=True)
    lengths = [float(v) for v in a.lengths.split(",")]
    old = None
    if a.extend:
        if not (Path(a.out) / name).exists():
            raise SystemExit(f"--extend: no {Path(a.out) / name} to extend; run the check without --extend first")
        old = json.loads((Path(a.out) / name).read_text())
        have = {round(r["window"], 9) for r in old["sensitivity"] if "late" in r}  # older entries: re-read late
        lengths = [v for v in lengths if round(v, 9) not in have]
        if not lengths:
            print(f"# {name}: every window of --lengths is there already")
            return
    rows = []
    for f in ((1.0,) if old else (1 - a.rel, 1.0, 1 + a.rel)):
        sc = replace(base, **{a.param: theta * f})
        label = "centre" if f == 1.0 else f"{a.param}{theta * f:.6g}"  # the centre run serves every parameter
        path = runs / f"n{a.n}_phi{a.phi:.4f}_sigma{a.sigma:g}{tag}_{label}.h5"
        c0 = time.process_time()
        res = jaxsusp.run(sc, a.strain, path, snapshot_interval=0.01, transient=a.transient, progress=False)
        rows.append(dict(theta=theta * f, eta_r=res.eta_r, eta_r_err=res.eta_r_err, file=path.name,
                         cpu_s=time.process_time() - c0))
        print(f"# {a.param} = {theta * f:.4g}: eta_r {res.eta_r:.2f} ± {res.eta_r_err:.2f}", flush=True)
    if old:
        rows = old["finite_difference"]["points"]
    x = np.array([r["theta"] for r in rows])
    y = np.array([r["eta_r"] for r in rows])
    e = np.array([r["eta_r_err"] for r in rows])
    w = 1.0 / e**2
    xm = np.sum(w * x) / np.sum(w)
    slope = float(np.sum(w * (x - xm) * y) / np.sum(w * (x - xm) ** 2))
    slope_err = float(1.0 / math.sqrt(np.sum(w * (x - xm) ** 2)))
    # curvature: the quadratic through the three points; its term at the outer points against the slope error
    c2 = float((y[0] - 2 * y[1] + y[2]) / (2 * (theta * a.rel) ** 2))
    c2_err = float(math.sqrt(e[0] ** 2 + 4 * e[1] ** 2 + e[2] ** 2) / (2 * (theta * a.rel) ** 2))
    fd = dict(slope=slope, err=slope_err, curvature=c2, curvature_err=c2_err, rel=a.rel, strain=a.strain,
              transient=a.transient, seed=a.seed, points=rows)
    print(f"# finite difference: d eta_r / d {a.param} = {slope:.1f} ± {slope_err:.1f}", flush=True)
    centre = runs / rows[1]["file"]
    sens = list(old["sensitivity"]) if old else []
    for length in lengths:
        c0 = time.process_time()
        s = jaxsusp.sensitivity(centre, [a.param], window=length, windows=a.windows, transient=a.transient)
        d, err = s[a.param]
        lam = s.lyapunov
        late = {f"{q:g}": list(s.late(q)[a.param]) for q in LATE}
        prev = [r for r in sens if round(r["window"], 9) == round(length, 9)]
        if prev and abs(prev[0]["derivative"] - d) > 1e-6 * max(abs(d), 1e-12):
            print(f"# window {length:g}: the rerun gives {d:.8g}, the committed entry {prev[0]['derivative']:.8g} "
                  f"(kept as 'earlier'): the code's steps changed since (a chaotic window amplifies any change)")
        sens = [r for r in sens if round(r["window"], 9) != round(length, 9)]
        sens.append(dict(window=length, n_steps=s.n_steps, derivative=d, err=err, value=s.value,
                         value_err=s.value_err, lyapunov=lam[0], lyapunov_err=lam[1],
                         per_window=s.windows.derivative[:, 0].tolist(), late=late,
                         per_window_late=s.windows.late(0.5)[1][:, 0].tolist(), cpu_s=time.process_time() - c0))
        if prev and abs(prev[0]["derivative"] - d) > 1e-6 * max(abs(d), 1e-12):
            sens[-1]["earlier"] = dict(derivative=prev[0]["derivative"], err=prev[0]["err"])
        print(f"# window {length:g} ({s.n_steps} steps): {d:.4g} ± {err:.2g} (last half: {late['0.5'][0]:.4g} ± "
              f"{late['0.5'][1]:.2g}); eta_r over windows {s.value:.1f}; tangent growth {lam[0]:.3g} ± {lam[1]:.2g} "
              f"per strain; {sens[-1]['cpu_s']:.0f} CPU s", flush=True)
    sens.sort(key=lambda r: r["window"])
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / name).write_text(json.dumps(dict(scene=json.loads(base.to_json()), param=a.param, theta=theta,
                                            finite_difference=fd, sensitivity=sens), indent=1))
    print(f"\n| window (strain) | steps | d⟨η_r⟩/d{a.param} (ensemble, {a.windows} windows) | finite difference "
          f"(±{a.rel:.0%}, strain {a.transient:g}-{a.strain:g}) | tangent growth per strain |")
    print("|---|---|---|---|---|")
    for r in sens:
        print(f"| {r['window']:g} | {r['n_steps']} | {r['derivative']:.1f} ± {r['err']:.1f} | {slope:.1f} ± "
              f"{slope_err:.1f} | {r['lyapunov']:.3g} ± {r['lyapunov_err']:.2g} |")
    print(f"wrote {out / name}")


if __name__ == "__main__":
    from jaxsusp.config import script_main

    raise SystemExit(script_main(main))
