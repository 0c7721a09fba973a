"""Command-line entry point (also ``python -m jaxsusp``).

* ``jaxsusp demo [--out DIR]`` — the main job on the small built-in default scene:
  N = 200 bidisperse twin of the α = 0.133 normal row, φ = 0.76, σ = 100;
  simulate, write the HDF5 trajectory, print the steady η_r, save a snapshot
  figure coloured by contact state and a rheology plot. ``--packing-only``
  just builds and draws the initial packing.
* ``jaxsusp analyse RUN.h5 [...]`` — per run φ, f_rig, χ, η_r (table + figures).
* ``jaxsusp run CONFIG.toml`` — one run described by a TOML file (schema in
  docs/conventions.md, "Run configuration"); resumes if its output exists.
* ``jaxsusp sweep SWEEP.toml`` — a grid of runs as ensembles, locally or on a
  Dask cluster (schema in docs/conventions.md, "Sweep configuration"); resumes.
* ``jaxsusp export RUN.h5 --format lfdem|gsd [--out DIR_OR_FILE]`` — a trajectory as LF-DEM's
  par_/int_/data_ files (older layout) or as a HOOMD GSD file (``jaxsusp.export``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from .config import RUN_KEYS, config_to_scene, load_toml as _load_toml, script_main, settings_table  # noqa: F401

DEFAULT_SCENE = {"preset": "bidisperse-normal-0.2", "n": 200, "phi": 0.76, "sigma": 100.0, "strain": 1.0, "seed": 0}


def _out_folder(out) -> Path:
    """``--out`` as a folder (created), or a clear error when it names a file."""
    p = Path(out)
    if p.exists() and not p.is_dir():
        raise ValueError(f"--out {out} is an existing file; give a folder (it will hold run.h5, summary.json and "
                         f"the figures)")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ValueError(f"--out {out}: cannot create this folder ({e.strerror or e})") from None
    return p


def _demo(args) -> int:
    import h5py
    import numpy as np

    from . import __version__, sizes
    from .packing import pack
    from .plotting import draw_configuration

    out = _out_folder(args.out)
    t0 = time.perf_counter()
    radii = sizes.preset(args.preset, args.n, seed=args.seed)
    res = pack(radii, args.phi, seed=args.seed)
    mean, sd, skew = sizes.moments(radii)
    summary = {
        "preset": args.preset,
        "n": args.n,
        "phi": args.phi,
        "seed": args.seed,
        "box": [float(res.box.lx), float(res.box.ly)],
        "radii_mean": mean,
        "radii_sd": sd,
        "radii_skewness": skew,
        "max_overlap_ratio": res.max_overlap_ratio,
        "converged": bool(res.converged),
        "fire_iterations": res.n_iterations,
        "seconds": time.perf_counter() - t0,
        "jaxsusp_version": __version__,
    }
    with h5py.File(out / "packing.h5", "w") as f:
        f.attrs["jaxsusp_version"] = __version__
        f.attrs["scene"] = json.dumps({k: summary[k] for k in ("preset", "n", "phi", "seed")})
        g = f.create_group("particles/suspension")
        g.create_dataset("position", data=res.positions)
        g.create_dataset("radius", data=radii)
        g.create_dataset("box/edges", data=np.array([[res.box.lx, 0.0], [0.0, res.box.ly]]))
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    a = np.asarray(radii)
    draw_configuration(
        res.positions,
        radii,
        res.box,
        colors=np.where(a > mean, "tab:orange", "tab:blue"),
        path=str(out / "packing.png"),
        title=f"{args.preset}, N={args.n}, φ={args.phi}",
    )
    print(json.dumps(summary, indent=2))
    print(f"wrote {out / 'packing.h5'}, {out / 'summary.json'}, {out / 'packing.png'}")
    return 0 if res.converged else 1


def _run(args) -> int:
    from .runner import run

    scene, kw = config_to_scene(_load_toml(args.config))
    strain = kw.pop("strain")
    out = kw.pop("out")
    res = run(scene, strain, out, progress=not args.quiet, **kw)
    print(f"eta_r = {res.eta_r:.4g} ± {res.eta_r_err:.2g}  (strain {res.strain:.3f}, {res.n_steps} steps, "
          f"{res.steps_per_strain:.0f} steps/strain, {res.seconds:.1f} s) -> {res.path}")
    return 0


def _sweep(args) -> int:
    if args.host_devices:
        import os

        # read when the CPU backend starts (first computation), which has not happened yet here
        os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "")
                                   + f" --xla_force_host_platform_device_count={args.host_devices}").strip()
    from .sweep import load_config, sweep_from_config

    cfg = load_config(args.config)
    if args.dask_scheduler:
        cfg["sweep"]["dask_scheduler"] = args.dask_scheduler
    if args.dask_local_workers:
        cfg["sweep"]["dask_local_workers"] = args.dask_local_workers
    res = sweep_from_config(cfg, progress=not args.quiet)
    print(res.table())
    print(f"index: {res.index}")
    return 0 if all(r["status"] == "done" for r in res.rows) else 1


def _simulate_demo(args) -> int:
    import h5py
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from .lees_edwards import Box
    from .runner import run
    from .scene import Scene

    out = _out_folder(args.out)
    scene = Scene(n=args.n, phi=args.phi, sizes=args.preset, sigma=args.sigma, seed=args.seed)
    res = run(scene, args.strain, out / "run.h5", snapshot_interval=max(args.strain / 20, 1e-3), progress=True)
    with h5py.File(out / "run.h5") as f:
        rh = {k: f["rheology"][k][()] for k in ("strain", "eta_r", "n_contacts", "n_nonsliding")}
        last = sorted(k for k in f["snapshots"] if k.isdigit())[-1]
        g = f["snapshots"][last]
        pos, rad, box = g["positions"][()], g["radii"][()], g["box"][()]
        ci, cj, cs = g["contacts/i"][()], g["contacts/j"][()], g["contacts/state"][()]
    from analysis.snapshots import analyze_snapshot, plot_snapshot  # the CLI sits on top of both layers

    from .presets import describe

    rig = analyze_snapshot(pos, rad, tuple(box), np.stack([ci, cj], axis=1), cs)
    plot_snapshot(pos, rad, Box(*box), rig, path=str(out / "snapshot.png"),
                  title=(f"{describe(args.preset)}\nN = {args.n}, φ = {args.phi}, σ = {args.sigma:g}, strain "
                         f"{box[2]:.2f}\nf_rig = {rig.f_rig:.3f} (boundary rule; in rigid clusters: {rig.f_rig_all:.3f})"))
    s = rh["strain"]
    tr = 0.5 * (s[-1] - s[0])  # run()'s default transient: the steady value averages the second half
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    ax.plot(s, rh["eta_r"], lw=0.6, c="0.4", label=r"$\eta_r$ per step")
    ax.axvspan(s[0] + tr, s[-1], color="C0", alpha=0.12, lw=0, label="averaging window")
    ax.axhline(res.eta_r, c="C3", lw=1.2, label=rf"steady $\eta_r$ = {res.eta_r:.1f} ± {res.eta_r_err:.1f}")
    ax.axhspan(res.eta_r - res.eta_r_err, res.eta_r + res.eta_r_err, color="C3", alpha=0.2, lw=0)
    ax.set_xlabel("strain")
    ax.set_ylabel(r"$\eta_r$")
    ax.set_yscale("log")
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title(f"{describe(args.preset)}, N = {args.n}, φ = {args.phi}, σ = {args.sigma:g}", fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "rheology.png", dpi=120)
    plt.close(fig)
    summary = dict(eta_r=res.eta_r, eta_r_err=res.eta_r_err, strain=res.strain, steps=res.n_steps,
                   steps_per_strain=res.steps_per_strain, seconds=res.seconds, scene=json.loads(scene.to_json()))
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(f"steady eta_r = {res.eta_r:.2f} ± {res.eta_r_err:.2f} (strain {res.strain:.2f}, {res.seconds:.0f} s)")
    print(f"wrote {out / 'run.h5'}, {out / 'summary.json'}, {out / 'snapshot.png'}, {out / 'rheology.png'}")
    return 0


def _export(args) -> int:
    from .export import export
    from .run_file import check_run_file

    check_run_file(args.run)
    try:
        paths = export(args.run, args.format, args.out)
    except ImportError as e:  # the optional gsd package
        print(f"jaxsusp: error: {e}", file=sys.stderr)
        return 2
    for p in paths:
        print(f"wrote {p}")
    return 0


class _Help(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Defaults shown, descriptions kept as written."""


def _parser() -> argparse.ArgumentParser:
    from . import __version__
    from .presets import preset_table

    presets = "size presets (Table II rows and their bidisperse twins; α = s.d./mean):\n" + preset_table()
    parser = argparse.ArgumentParser(prog="jaxsusp", description=__doc__, formatter_class=_Help)
    parser.add_argument("--version", action="version", version=f"jaxsusp {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="{demo,analyse,run,sweep,export}")
    d = sub.add_parser("demo", help="run the main job on the built-in default scene", formatter_class=_Help,
                       description="Simulate a small scene, write run.h5, summary.json, snapshot.png (rigid / "
                                   "frictional / other, as the paper's Fig. 1b) and rheology.png.",
                       epilog=presets)
    d.add_argument("--out", default="out", help="output folder")
    d.add_argument("--preset", default=DEFAULT_SCENE["preset"], help="size preset (list below)")
    d.add_argument("--n", type=int, default=DEFAULT_SCENE["n"], help="number of particles")
    d.add_argument("--phi", type=float, default=DEFAULT_SCENE["phi"], help="area fraction")
    d.add_argument("--sigma", type=float, default=DEFAULT_SCENE["sigma"], help="shear stress (units of sigma_0)")
    d.add_argument("--strain", type=float, default=DEFAULT_SCENE["strain"], help="total strain")
    d.add_argument("--seed", type=int, default=DEFAULT_SCENE["seed"], help="packing and size-sample seed")
    d.add_argument("--packing-only", action="store_true", help="only build and draw the initial packing")
    a = sub.add_parser("analyse", help="table (phi, f_rig, chi, eta_r) and figures of runs (jaxsusp HDF5 files, "
                                        "LF-DEM output folders or files)", formatter_class=_Help)
    a.add_argument("runs", nargs="+", help="jaxsusp run files (.h5) and LF-DEM output folders or files")
    a.add_argument("--lfdem-states", choices=["forces", "raw"], default="forces",
                   help="LF-DEM sliding labels: classified from the forces or the state column as written")
    a.add_argument("--out", default="out/analysis", help="folder for table.json and the figures")
    a.add_argument("--overwrite", action="store_true", help="replace an earlier analysis in --out")
    a.add_argument("--transient", type=float, default=None, help="strain discarded (default: first half)")
    r = sub.add_parser("run", help="run a scene described by a TOML file", formatter_class=_Help,
                       description="Schema: docs/conventions.md, 'Run configuration'.", epilog=presets)
    r.add_argument("config", help="TOML file with [scene] and [run] tables")
    r.add_argument("--quiet", action="store_true", help="no progress output")
    w = sub.add_parser("sweep", help="run a grid of scenes (ensembles; local or Dask) described by a TOML file",
                       formatter_class=_Help, description="Schema: docs/conventions.md, 'Sweep configuration'.",
                       epilog=presets)
    w.add_argument("config", help="TOML file with [sweep], [base] and [grid] tables")
    w.add_argument("--dask-scheduler", default=None, help="address of a running Dask scheduler (tcp://host:8786)")
    w.add_argument("--dask-local-workers", type=int, default=None, help="start a LocalCluster with this many workers")
    w.add_argument("--host-devices", type=int, default=None,
                   help="split the CPU into this many JAX devices (for strategy = 'shard' in [sweep])")
    w.add_argument("--quiet", action="store_true", help="no progress output")
    e = sub.add_parser("export", help="write a trajectory as LF-DEM par_/int_/data_ files or a HOOMD GSD file",
                       formatter_class=_Help)
    e.add_argument("run", help="jaxsusp HDF5 trajectory")
    e.add_argument("--format", required=True, choices=["lfdem", "gsd"], help="output format")
    e.add_argument("--out", default=None,
                   help="folder for lfdem (default RUN_lfdem/), file or folder for gsd (default RUN.gsd)")
    return parser


def _dispatch(args) -> int:
    if args.command == "demo":
        return _demo(args) if args.packing_only else _simulate_demo(args)
    if args.command == "run":
        return _run(args)
    if args.command == "sweep":
        return _sweep(args)
    if args.command == "analyse":
        from analysis.cli import analyse

        analyse(args.runs, args.out, args.transient, args.lfdem_states, overwrite=args.overwrite)
        return 0
    if args.command == "export":
        return _export(args)
    return 2


def main(argv: list[str] | None = None) -> int:
    """The ``jaxsusp`` command. Every error a user can cause (bad input, a missing or foreign file, an output
    that cannot be written, a failed or locked run) ends as one line ``jaxsusp: error: ...`` and exit status 2;
    ``JAXSUSP_TRACEBACK=1`` shows the traceback instead (:func:`jaxsusp.config.script_main`, which the scripts
    share)."""
    args = _parser().parse_args(argv)  # --help and --version end here, before JAX is imported
    return script_main(lambda: _dispatch(args), prog="jaxsusp")


if __name__ == "__main__":
    raise SystemExit(main())
