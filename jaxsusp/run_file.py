"""The run file: format "jaxsusp-1", read and written here only.

HDF5 schema (``docs/conventions.md`` has the full table):

    /                       attrs: scene (JSON), jaxsusp_version, format = "jaxsusp-1"
    /rheology/<name>        1-D datasets, one value per step (StepRecord fields:
                            strain, time, dt, shear_rate, sigma_xy, eta_r, n_contacts, ...)
    /snapshots/strain, step 1-D, one value per snapshot
    /snapshots/NNNNNN/      positions (N,2), angles (N,), radii (N,), box (lx, ly, strain),
                            velocities (N,3) non-affine (u_x, u_y, ω_z) of the last step,
                            contacts/{i, j, state, f_n, f_t} (state 1 sliding, 2 non-sliding)
    /checkpoint/            the full simulation state at the last checkpoint

The file is only ever replaced atomically (written to ``<out>.tmp``, flushed, ``os.replace``): a killed
run leaves the last checkpoint's file intact. This module owns the format, the retry policy of a failed
chunk (:data:`MAX_RETRIES`, :func:`halve_step`) — the state as a group
(:func:`write_state`, :func:`read_state`), appending records and snapshots with the checkpoint
(:func:`write_atomic`), the checks that a path is a (resumable) run file, the scene identity rule
(:func:`same_scene`), the recorded outcome — and the one steady-η_r rule (:func:`steady_mean`,
:func:`steady_eta_r`, :func:`summarise`) that the runner, the ensemble, the sweeps, the command line and
``analysis`` share. Readers of snapshots into analysis arrays are :mod:`analysis.trajectory`'s, over this
layout.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import time
from pathlib import Path
from typing import NamedTuple

import h5py
import jax
import jax.numpy as jnp
import numpy as np

from . import neighbours as nb
from .lees_edwards import Box
from .scene import Scene
from .state import ETA0, SimState, StepRecord, init_state

__all__ = ["FORMAT", "SimulationError", "RunResult", "steady_mean", "steady_eta_r", "write_state", "read_state",
           "append", "write_atomic", "check_run_file", "check_readable", "same_scene", "read_checkpoint",
           "outcome", "summarise", "MAX_RETRIES", "halve_step"]

FORMAT = "jaxsusp-1"


class SimulationError(RuntimeError):
    pass


class OutputError(OSError):
    """The output path cannot be written (read-only file system, no permission, a file where a folder is needed)."""


class RunResult(NamedTuple):
    """Outcome of :func:`run`. ``eta_r``: steady relative viscosity σ/(η₀⟨γ̇⟩) after the transient,
    ``eta_r_err`` its block-averaging error; ``strain`` the accumulated strain where the run ended (its
    checkpoint); ``path`` the HDF5 file."""

    eta_r: float
    eta_r_err: float
    strain: float
    n_steps: int
    path: str
    seconds: float
    steps_per_strain: float
    outcome: str = "done"  # "done" | "jammed" (shear rate collapsed, see run's jam_ratio) | "failed" (ensembles)
    jammed_strain: float = float("nan")


def steady_mean(strain, values, weights=None, transient: float = 0.0, n_blocks: int = 8):
    """Mean of ``values`` over strain > strain[0] + transient, error from ``n_blocks`` strain blocks."""
    strain = np.asarray(strain)
    values = np.asarray(values, dtype=float)
    w = np.ones_like(values) if weights is None else np.asarray(weights, dtype=float)
    keep = strain >= strain[0] + transient
    if keep.sum() < 2 * n_blocks:
        return float("nan"), float("nan")
    s, v, w = strain[keep], values[keep], w[keep]
    mean = float(np.sum(w * v) / np.sum(w))
    edges = np.linspace(s[0], s[-1], n_blocks + 1)
    idx = np.clip(np.searchsorted(edges, s, side="right") - 1, 0, n_blocks - 1)
    bm = np.array([np.sum(w[idx == b] * v[idx == b]) / np.sum(w[idx == b]) for b in range(n_blocks) if np.any(idx == b)])
    err = float(np.std(bm, ddof=1) / math.sqrt(len(bm)))
    return mean, err


# -- state (de)serialisation -------------------------------------------------------------------


def write_state(g: h5py.Group, state: SimState, spec: nb.NeighbourSpec, extra: dict):
    flat, _ = jax.tree_util.tree_flatten_with_path(state)
    for path, leaf in flat:
        g.create_dataset(jax.tree_util.keystr(path), data=np.asarray(leaf))
    g.attrs["spec"] = json.dumps(spec.__dict__)
    for k, v in extra.items():
        g.attrs[k] = v


def read_state(g: h5py.Group) -> tuple[SimState, nb.NeighbourSpec]:
    spec = nb.NeighbourSpec(**json.loads(g.attrs["spec"]))
    n = g["['positions']" if "['positions']" in g else ".positions"].shape[0]
    template = init_state(
        np.zeros((n, 2)), np.ones(n), Box(1.0, 1.0), spec,
        nb.NeighbourList(
            jnp.zeros(spec.capacity, jnp.int32), jnp.zeros(spec.capacity, jnp.int32), jnp.asarray(0, jnp.int32),
            jnp.asarray(False), jnp.asarray(0, jnp.int32), jnp.zeros((n, 2)), jnp.asarray(0.0),
        ),
    )  # fmt: skip
    flat, treedef = jax.tree_util.tree_flatten_with_path(template)
    leaves = []
    for path, leaf in flat:
        # keep the stored dtype (a float32 run resumes in float32)
        leaves.append(jnp.asarray(g[jax.tree_util.keystr(path)][()]))
    return jax.tree_util.tree_unflatten(treedef, leaves), spec


# -- file handling -----------------------------------------------------------------------------


def append(g: h5py.Group, name: str, values: np.ndarray):
    values = np.asarray(values)
    if name not in g:
        g.create_dataset(name, data=values, maxshape=(None,) + values.shape[1:], chunks=True)
        return
    d = g[name]
    old = d.shape[0]
    d.resize(old + values.shape[0], axis=0)
    d[old:] = values


def _write_atomic_unguarded(path: Path, scene: Scene, rows: list, snaps: list, state, spec, meta: dict):
    tmp = path.with_name(path.name + ".tmp")
    if path.exists():
        shutil.copyfile(path, tmp)
        mode = "r+"
    else:
        mode = "w"
    with h5py.File(tmp, mode) as f:
        if mode == "w":
            from . import __version__

            f.attrs["format"] = FORMAT
            f.attrs["scene"] = scene.to_json()
            f.attrs["jaxsusp_version"] = __version__
            f.attrs["units"] = "lengths a; internal stress F0/a^2 (paper sigma = 6 pi x); time 6 pi eta0 a^2/F0"
            f.create_group("rheology")
            f.create_group("snapshots")
        rh = f["rheology"]
        if rows:
            for name in StepRecord._fields:
                append(rh, name, np.concatenate([np.asarray(getattr(r, name)) for r in rows]))
        sg = f["snapshots"]
        for snap in snaps:
            k = sg["strain"].shape[0] if "strain" in sg else 0
            grp = sg.create_group(f"{k:06d}")
            for key, val in snap.items():
                if key in ("strain_value", "step_value"):
                    continue
                grp.create_dataset(key, data=val)
            append(sg, "strain", np.array([snap["strain_value"]]))
            append(sg, "step", np.array([snap["step_value"]]))
        if "checkpoint" in f:
            del f["checkpoint"]
        write_state(f.create_group("checkpoint"), state, spec, meta)
        f.flush()
    os.replace(tmp, path)


def write_atomic(path: Path, scene: Scene, rows: list, snaps: list, state, spec, meta: dict):
    """Append rows/snapshots and replace the checkpoint: written to ``<out>.tmp``, then ``os.replace``.

    A failed write (disk full, quota, I/O error) leaves the previous file untouched, removes the
    temporary copy and raises :class:`SimulationError` naming the file."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        _write_atomic_unguarded(path, scene, rows, snaps, state, spec, meta)
    except OSError as e:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise SimulationError(f"{path}: could not write the checkpoint ({e}); the file still holds the previous "
                              f"checkpoint, from which a rerun resumes") from e


def check_run_file(path) -> None:
    """A clear ``ValueError`` naming ``path`` unless it is a readable jaxsusp run file (HDF5, "jaxsusp-1")."""
    p = Path(path)
    if not p.exists():
        raise ValueError(f"{p}: no such file")
    if p.is_dir():
        raise ValueError(f"{p}: a folder, not a jaxsusp run file (HDF5)")
    if not h5py.is_hdf5(p):
        raise ValueError(f"{p}: not an HDF5 file (jaxsusp run files are HDF5, format jaxsusp-1)")
    try:
        with h5py.File(p, "r") as f:
            missing = ([] if "scene" in f.attrs else ["attribute 'scene'"]) + [
                f"group /{k}" for k in ("rheology", "snapshots") if k not in f]
    except OSError as e:
        raise ValueError(f"{p}: cannot read this HDF5 file ({e})") from None
    if missing:
        raise ValueError(f"{p}: not a jaxsusp trajectory (an HDF5 file without {', '.join(missing)})")


def check_readable(path: Path):
    """A run file that cannot be resumed is a clear error naming it (truncated, corrupted, not a run file)."""
    try:
        with h5py.File(path, "r") as f:
            missing = [k for k in ("checkpoint", "rheology", "snapshots") if k not in f] + (
                [] if "scene" in f.attrs else ["scene attribute"])
    except OSError as e:
        raise SimulationError(f"{path}: cannot read this run file ({e}); it is truncated or corrupted. Files are "
                              f"only ever replaced whole, so this is damage from outside the run: move it away "
                              f"or pass resume=False to start again") from None
    if missing:
        raise SimulationError(f"{path}: not a resumable jaxsusp run file (missing {', '.join(missing)}); "
                              f"move it away or pass resume=False")


_HOW_NOT_WHAT = {"allow_soft_contacts": True, "solver": "sequential", "preconditioner": "block_jacobi", "engine": "jax"}


def same_scene(stored: str, scene: Scene) -> bool:
    """The file's scene (JSON) is ``scene``, validation switches (``allow_soft_contacts``) and the solver
    choices (``solver``, ``preconditioner``, ``engine``: how the velocities are found to the same tolerance,
    not what is simulated) aside — a run may be resumed with another solver or engine."""
    a, b = json.loads(stored), json.loads(scene.to_json())
    for d in (a, b):
        for k in _HOW_NOT_WHAT:
            d.pop(k, None)
    return Scene.from_dict({**a, **_HOW_NOT_WHAT}) == Scene.from_dict({**b, **_HOW_NOT_WHAT})


def read_checkpoint(path) -> tuple[SimState, nb.NeighbourSpec, float]:
    """The checkpoint of a run file: ``(state, spec, next_snapshot)`` (a clear error if it cannot be resumed)."""
    path = Path(path)
    check_readable(path)
    with h5py.File(path, "r") as f:
        state, spec = read_state(f["checkpoint"])
        return state, spec, float(f["checkpoint"].attrs.get("next_snapshot", 0.0))


def steady_eta_r(strain, shear_rate, dt, sigma_xy, transient: float | None = None, n_blocks: int = 8):
    """The one steady-η_r rule: η_r = ⟨σ_xy⟩ / (η₀ ⟨γ̇⟩), both time averages (weights dt) over the steps at
    strain ≥ strain[0] + transient (default: half the run); the error from ``n_blocks`` consecutive strain
    blocks, each block's own η_r = ⟨σ⟩_b / (η₀ ⟨γ̇⟩_b), as their standard error (so that stress control, where
    γ̇ fluctuates, and rate control, where σ does, are measured alike). Returns ``(eta_r, eta_r_err,
    transient)``; NaN where the window holds fewer than 2 × n_blocks steps."""
    s = np.asarray(strain, float)
    g, dt, sig = (np.asarray(x, float) for x in (shear_rate, dt, sigma_xy))
    if s.size == 0:
        return float("nan"), float("nan"), float("nan") if transient is None else float(transient)
    tr = 0.5 * (s[-1] - s[0]) if transient is None else float(transient)
    keep = s >= s[0] + tr
    if keep.sum() < 2 * n_blocks:
        return float("nan"), float("nan"), tr
    s, g, dt, sig = s[keep], g[keep], dt[keep], sig[keep]
    eta0 = float(ETA0)
    eta = float(np.sum(sig * dt) / np.sum(dt) / (eta0 * (np.sum(g * dt) / np.sum(dt))))
    edges = np.linspace(s[0], s[-1], n_blocks + 1)
    blk = np.clip(np.searchsorted(edges, s, side="right") - 1, 0, n_blocks - 1)
    eb = np.array([np.sum((sig * dt)[blk == b]) / (eta0 * np.sum((g * dt)[blk == b]))
                   for b in range(n_blocks) if np.any(blk == b)])
    err = float(np.std(eb, ddof=1) / math.sqrt(eb.size)) if eb.size > 1 else float("nan")
    return eta, err, tr


def summarise(path: Path, transient: float | None, t0: float) -> RunResult:
    """Steady η_r = ⟨σ⟩/(η₀⟨γ̇⟩) (time-weighted, blocks in strain) from the file's rheology."""
    with h5py.File(path, "r") as f:
        rh = f["rheology"]
        s = rh["strain"][()]
        gd = rh["shear_rate"][()]
        dt = rh["dt"][()]
        sig = rh["sigma_xy"][()]
        total_steps = s.shape[0]
        # /rheology/strain is each step's starting strain; the run ends where its checkpoint stands
        end = float(f["checkpoint/.box.strain"][()]) if "checkpoint/.box.strain" in f else float(s[-1] + gd[-1] * dt[-1])
    eta, eta_err, _ = steady_eta_r(s, gd, dt, sig, transient)
    span = s[-1] - s[0] if total_steps > 1 else float("nan")
    how, jammed = outcome(path)
    return RunResult(eta, eta_err, end, int(total_steps), str(path), time.perf_counter() - t0,
                     total_steps / span if span == span and span > 0 else float("nan"), how, jammed)


def strain_reached(path) -> float:
    """The strain a run file has reached (its last rheology row; nan where it has none). Read-only and without
    HDF5 file locking, so it may be called beside the process writing the file (files are replaced whole)."""
    with h5py.File(path, "r", locking=False) as f:
        g = f.get("rheology")
        s = g.get("strain") if g is not None else None
        return float(s[-1]) if s is not None and s.shape[0] else float("nan")


def outcome(path: Path) -> tuple[str, float]:
    """("done" | "jammed" | "failed", strain at which it jammed) as recorded in the file's checkpoint."""
    with h5py.File(path, "r") as f:
        a = f["checkpoint"].attrs if "checkpoint" in f else {}
        return str(a.get("outcome", "done")), float(a.get("jammed_strain", float("nan")))




MAX_RETRIES = 4  # a failed chunk is repeated at most this many times, each with the step halved (runner, ensemble)


def halve_step(params, where=None):
    """The retry policy's smaller step: ``disp_max`` and ``dt_max`` halved (where ``where`` is true, for an
    ensemble's stacked parameters; ``None``: all). The caller doubles ``cg_maxiter`` when the CG failed."""
    if where is None:
        scale = 0.5
    else:
        scale = jnp.where(jnp.asarray(where), 0.5, 1.0).astype(jnp.asarray(params.disp_max).dtype)
    return params._replace(disp_max=params.disp_max * scale, dt_max=params.dt_max * scale)
