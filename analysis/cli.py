"""``jaxsusp analyse RUN.h5|LFDEM_FOLDER|LFDEM_FILE ...``: the table (φ, f_rig, χ, η_r) and the figures of a set
of runs, jaxsusp HDF5 trajectories and LF-DEM output folders alike (one row interface, two readers)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from jaxsusp.run_file import check_run_file, steady_eta_r

from .order import order_parameter
from .trajectory import read_rheology, read_scene, rigidity_series



def analyse_run(path, transient: float | None = None) -> dict:
    """Steady η_r and rigidity statistics of one trajectory (snapshots after the transient). A transient that
    leaves no step is a ``ValueError`` naming the run's length."""
    check_run_file(path)
    scene = read_scene(path)
    rh = read_rheology(path)
    s, gd, dt, sig = rh["strain"], rh["shear_rate"], rh["dt"], rh["sigma_xy"]
    if s.size == 0:
        raise ValueError(f"{path}: the run has no steps yet")
    tr = 0.5 * (s[-1] - s[0]) if transient is None else transient
    keep = s >= s[0] + tr
    if not keep.any():
        raise ValueError(f"{path}: transient = {tr:g} leaves no steady window (the run spans strain "
                         f"{s[0]:.3f} to {s[-1]:.3f}); give --transient below {s[-1] - s[0]:.3f}")
    eta, _, _ = steady_eta_r(s, gd, dt, sig, tr)
    strains, rig = rigidity_series(path, min_strain=s[0] + tr)
    m = np.array([r.f_rig for r in rig])
    row = dict(path=str(path), phi=scene["phi"], n=scene["n"], sizes=scene.get("sizes"), sigma=scene.get("sigma"),
               eta_r=eta, strain=float(s[-1]), n_snapshots=int(m.size))
    if m.size >= 2:
        op = order_parameter(m, scene["n"])
        row.update(f_rig=op.f, f_rig_err=op.f_err, chi=op.chi, chi_eq13=op.chi_eq13)
    else:
        row.update(f_rig=float(m.mean()) if m.size else float("nan"), f_rig_err=float("nan"), chi=float("nan"),
                   chi_eq13=float("nan"))
    return row


def analyse_lfdem_run(run: dict, transient: float | None = None, states: str = "forces") -> dict:
    """The same row as :func:`analyse_run` for an LF-DEM run (``analysis.lfdem.find_runs``); ``labels`` says
    how the sliding contacts were classified (default: from the forces, LF-DEM's column being unreliable)."""
    from . import lfdem

    src = run.get("par") or run.get("int") or run.get("data")
    meta = lfdem.read_header(src)["meta"]
    n = int(meta.get("np", 0))
    strains = [p.strain for p in lfdem.read_par(run["par"])] if run.get("par") else []
    tr = (0.5 * (strains[-1] - strains[0]) + strains[0]) if (transient is None and strains) else (transient or 0.0)
    row = dict(path=str(src), phi=float(meta.get("VF", float("nan"))), n=n, sizes="LF-DEM", sigma=None,
               eta_r=float("nan"), strain=float(strains[-1]) if strains else float("nan"), n_snapshots=0,
               format="lfdem", f_rig=float("nan"), f_rig_err=float("nan"), chi=float("nan"), chi_eq13=float("nan"))
    if run.get("data"):
        row["eta_r"], row["eta_r_err"] = lfdem.steady_viscosity(run["data"], tr)
    if run.get("par") and run.get("int"):
        _, rig, info = lfdem.rigidity_series(run, tr, states=states)
        row.update(labels=info)
        m = np.array([r.f_rig for r in rig])
        row["n_snapshots"] = int(m.size)
        if m.size >= 2:
            op = order_parameter(m, n)
            row.update(f_rig=op.f, f_rig_err=op.f_err, chi=op.chi, chi_eq13=op.chi_eq13)
    return row


def _rows(paths, transient, lfdem_states):
    from . import lfdem

    for p in paths:
        if Path(p).suffix in (".h5", ".hdf5"):
            yield analyse_run(p, transient)
        else:
            for run in lfdem.find_runs(p):
                yield analyse_lfdem_run(run, transient, lfdem_states)


def _check_out(out: Path, overwrite: bool) -> None:
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} is a file; give a folder for the table and the figures")
    if out.is_dir() and (out / "table.json").exists() and not overwrite:
        raise ValueError(f"--out {out} already holds an analysis (table.json); give another folder or --overwrite")


def analyse(paths, out="out/analysis", transient: float | None = None, lfdem_states: str = "forces",
            overwrite: bool = False) -> list[dict]:
    """Analyse several runs (jaxsusp HDF5 files, LF-DEM folders or files); print the table; write
    ``table.json`` and figures into ``out``. ``lfdem_states``: "forces" (classifier) or "raw" (LF-DEM's column).
    An ``out`` that already holds an analysis is refused unless ``overwrite``."""
    out = Path(out)
    _check_out(out, overwrite)
    for p in paths:
        if Path(p).suffix in (".h5", ".hdf5"):
            check_run_file(p)
    rows = sorted(_rows(paths, transient, lfdem_states), key=lambda r: r["phi"])
    out.mkdir(parents=True, exist_ok=True)
    written = [out / "table.json"]
    for r in rows:
        if "labels" in r:
            print(f"# {r['path']}: sliding labels: " + "; ".join(f"{k} {v}" for k, v in r["labels"].items() if k != "labels")
                  + f" [{r['labels']['labels']}]")
    print(f"{'phi':>7}{'f_rig':>9}{'± err':>8}{'chi':>9}{'chi_eq13':>10}{'eta_r':>10}{'snaps':>7}  file")
    for r in rows:
        print(f"{r['phi']:>7.4f}{r['f_rig']:>9.4f}{r['f_rig_err']:>8.4f}{r['chi']:>9.3f}{r['chi_eq13']:>10.2f}"
              f"{r['eta_r']:>10.2f}{r['n_snapshots']:>7}  {r['path']}")
    (out / "table.json").write_text(json.dumps(rows, indent=2))
    from .figures import plot_maron_pierce, plot_order_susceptibility

    phi = np.array([r["phi"] for r in rows])
    title = _title(rows)
    if len(rows) >= 2:
        plot_order_susceptibility(phi, np.array([r["f_rig"] for r in rows]), np.array([r["chi"] for r in rows]),
                                  f_err=np.array([r["f_rig_err"] for r in rows]), path=str(out / "rigidity.png"),
                                  title=f"rigid fraction and susceptibility: {title}")
        written.append(out / "rigidity.png")
    eta = np.array([r["eta_r"] for r in rows])
    fit = None
    if len(rows) >= 3 and np.all(np.isfinite(eta)) and len(np.unique(phi)) >= 3:
        from .rheology import fit_maron_pierce

        fit = fit_maron_pierce(phi, eta)
        print(f"Maron-Pierce: phi_J = {fit.phi_J:.4f} ± {fit.phi_J_err:.4f}, b = {fit.b:.3f} ± {fit.b_err:.3f}")
    if len(rows) >= 2 and np.any(np.isfinite(eta)):
        plot_maron_pierce(phi, eta, fit, path=str(out / "viscosity.png"), label=f"{len(rows)} runs",
                          title=f"steady viscosity: {title}")
        written.append(out / "viscosity.png")
    from jaxsusp.lees_edwards import Box

    from .snapshots import plot_snapshot
    from .trajectory import iter_snapshots

    for r in rows:
        if r.get("format") == "lfdem":
            continue  # (snapshot figures: jaxsusp files only)
        snaps = list(iter_snapshots(r["path"]))
        last = snaps[-1]
        _, rig = rigidity_series(r["path"], min_strain=last.strain)
        snap_path = out / f"snapshot_{Path(r['path']).stem}.png"
        plot_snapshot(last.positions, last.radii, Box(*last.box), rig[-1], path=str(snap_path),
                      title=(f"N = {r['n']}, φ = {r['phi']:.4f}, σ = {r['sigma']:g}, strain {last.strain:.2f}\n"
                             f"f_rig = {rig[-1].f_rig:.3f} (boundary rule; in rigid clusters: {rig[-1].f_rig_all:.3f})"))
        written.append(snap_path)
    print("wrote " + ", ".join(str(w) for w in written))
    return rows


def _title(rows) -> str:
    """What the runs share, for a figure title: sizes (with α), N, σ."""
    from jaxsusp.presets import PRESETS, describe

    parts = []
    for key, fmt in (("sizes", lambda v: describe(v) if v in PRESETS else str(v)), ("n", lambda v: f"N = {v}"), ("sigma", lambda v: f"σ = {v:g}")):
        vals = {r.get(key) for r in rows}
        if len(vals) == 1 and None not in vals:
            parts.append(fmt(vals.pop()))
    return ", ".join(parts) or f"{len(rows)} runs"
