"""Parameter sweeps: a grid of scenes, grouped into ensembles, run locally or on a Dask cluster, resumable.

A sweep is a base scene (any :class:`~jaxsusp.Scene` keywords) and a grid of
lists whose Cartesian product gives the members (e.g. φ × sizes × σ × N ×
seed). Members that can share a compiled program (same N, precision, force
terms, ...; :data:`jaxsusp.ensemble.STATIC_FIELDS`) are sorted by φ and cut
into ensembles of at most ``ensemble_size``; each ensemble is one task.

Output folder layout::

    <out>/index.json            every member: id, file, scene, ensemble, status (pending | started | done | jammed |
                                failed), strain, eta_r, eta_r_err
    <out>/<label>-<hash>.h5     one file per member, the format of jaxsusp.run

The file name hashes the member's scene, so rerunning a sweep (after a
crash, a kill, with a larger strain or a larger grid) finds every member's
file again: finished members are not advanced, running ones continue from
their last checkpoint. ``index.json`` is rewritten atomically after every task.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import time
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any, Mapping, NamedTuple, Sequence

from .ensemble import STATIC_FIELDS, Strategy, run_ensemble
from .run_file import outcome as run_outcome
from .runner import check_overlap_max
from .scene import Scene

__all__ = ["SweepMember", "SweepResult", "expand", "group", "load_config", "phi_sweep", "sweep", "sweep_from_config"]

_SCENE_FIELDS = {f.name for f in fields(Scene)}
SWEEP_KEYS = {"out", "strain", "transient", "ensemble_size", "strategy", "snapshot_interval",
              "checkpoint_interval", "chunk", "overlap_max", "dask_scheduler", "dask_local_workers"}


class SweepMember(NamedTuple):
    """One grid point: its scene and its file."""

    id: int
    scene: Scene
    path: Path


class SweepResult(NamedTuple):
    """``rows``: one dict per member (grid values, eta_r, eta_r_err, strain, steps_per_strain, file)."""

    rows: list
    index: Path

    def table(self, *keys: str) -> str:
        """Plain-text table of the grid keys ``keys`` (default: those that vary) and η_r."""
        if not keys:
            keys = tuple(k for k in self.rows[0]["grid"]) if self.rows else ()
        head = "".join(f"{k:>24}" for k in keys) + f"{'eta_r':>12}{'err':>10}{'strain':>9}{'steps/strain':>14}"
        lines = [head]
        for r in self.rows:
            lines.append("".join(f"{str(r['scene'][k]):>24}" for k in keys)
                         + f"{r['eta_r']:>12.4g}{r['eta_r_err']:>10.3g}{r['strain']:>9.3f}{r['steps_per_strain']:>14.0f}")
        return "\n".join(lines)


def expand(base: Mapping[str, Any] | None = None, grid: Mapping[str, Sequence] | None = None) -> list[Scene]:
    """The Cartesian product of ``grid`` (Scene field → list of values) over ``base`` (Scene keywords)."""
    base = dict(base or {})
    grid = dict(grid or {})
    for name in list(base) + list(grid):
        if name not in _SCENE_FIELDS:
            raise ValueError(f"unknown scene key {name!r} in a sweep; allowed: {sorted(_SCENE_FIELDS)}")
    for name, values in grid.items():
        if isinstance(values, (str, bytes)) or not hasattr(values, "__iter__"):
            raise ValueError(f"grid.{name} must be a list of values, got {values!r}")
        if len(values) == 0:
            raise ValueError(f"grid.{name} is empty")
    names = list(grid)
    scenes = []
    for combo in itertools.product(*(grid[k] for k in names)):
        scenes.append(Scene.from_dict({**base, **dict(zip(names, combo))}))
    return scenes


def _label(scene: Scene, keys: Sequence[str]) -> str:
    parts = []
    for k in keys:
        v = getattr(scene, k)
        parts.append(f"{k}{v:.4g}" if isinstance(v, float) else f"{k}{v}")
    text = "_".join(parts) or "member"
    return "".join(c if c.isalnum() or c in "-_." else "-" for c in text)


def _scene_hash(scene: Scene) -> str:
    return hashlib.sha1(scene.to_json().encode()).hexdigest()[:10]


def members(scenes: Sequence[Scene], out, label_keys: Sequence[str] = ()) -> list[SweepMember]:
    out = Path(out)
    seen = set()
    result = []
    for k, sc in enumerate(scenes):
        h = _scene_hash(sc)
        if h in seen:
            raise ValueError(f"sweep member {k} repeats an earlier scene: {sc}")
        seen.add(h)
        result.append(SweepMember(k, sc, out / f"{_label(sc, label_keys)}-{h}.h5"))
    return result


def group(ms: Sequence[SweepMember], ensemble_size: int) -> list[list[SweepMember]]:
    """Ensembles of compatible members, sorted by φ inside a group (similar CG cost), at most ``ensemble_size``."""
    if ensemble_size < 1:
        raise ValueError(f"ensemble_size must be >= 1, got {ensemble_size}")
    groups: dict = {}
    for m in ms:
        sc = m.scene
        key = tuple(getattr(sc, f) for f in STATIC_FIELDS) + (sc.force_model(), sc.sigma is None)
        groups.setdefault(key, []).append(m)
    out = []
    for g in groups.values():
        g = sorted(g, key=lambda m: (m.scene.phi, m.id))
        out.extend(g[i:i + ensemble_size] for i in range(0, len(g), ensemble_size))
    return out


def _run_task(scenes, strain, paths, kw):
    """One ensemble (a Dask task or a local call): returns per-member result dicts."""
    t0 = time.perf_counter()
    res = run_ensemble(scenes, strain, paths, **kw)
    return [dict(r._asdict(), wall=time.perf_counter() - t0) for r in res]


def _write_index(path: Path, payload: dict):
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(payload, indent=1, default=float))
    os.replace(tmp, path)


def _file_strain(path: Path) -> float:
    import h5py

    try:
        with h5py.File(path, "r") as f:
            return float(f["checkpoint"][".box.strain"][()])
    except (OSError, KeyError):
        return float("nan")


def sweep(
    grid: Mapping[str, Sequence] | None = None,
    *,
    base: Mapping[str, Any] | None = None,
    scenes: Sequence[Scene] | None = None,
    strain: float,
    out,
    transient: float | None = None,
    ensemble_size: int = 8,
    strategy: Strategy = "auto",
    snapshot_interval: float = 0.1,
    checkpoint_interval: float = 60.0,
    chunk: int = 100,
    overlap_max: float = 0.1,
    client=None,
    progress: bool | None = None,
) -> SweepResult:
    """Run every member of ``grid`` × ``base`` (or the explicit ``scenes``) to ``strain``.

    Writes one HDF5 file per member and ``<out>/index.json``; rerunning resumes.
    ``client``: a ``dask.distributed.Client`` (any cluster: LocalCluster,
    dask-jobqueue's SLURMCluster, Kubernetes): each ensemble becomes one task
    on it; without it, ensembles run here one after another. Returns a
    :class:`SweepResult` whose ``rows`` follow the member order of the grid.
    """
    if scenes is None:
        scenes = expand(base, grid)
    elif grid is not None or base is not None:
        raise ValueError("give either grid/base or scenes, not both")
    scenes = list(scenes)
    if not scenes:
        raise ValueError("the sweep has no members")
    strain = float(strain)
    if not (math.isfinite(strain) and strain > 0):
        raise ValueError(f"strain must be > 0, got {strain}")
    check_overlap_max(overlap_max)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    varying = [k for k in (grid or {}) if len(grid[k]) > 1] if grid is not None else []
    ms = members(scenes, out, varying or (["phi"] if len({s.phi for s in scenes}) > 1 else []))
    tasks = group(ms, ensemble_size)
    index_path = out / "index.json"
    entries = {m.id: dict(id=m.id, file=m.path.name, scene=json.loads(m.scene.to_json()),
                          grid={k: getattr(m.scene, k) for k in varying}, ensemble=e,
                          status="pending", strain=_file_strain(m.path), eta_r=float("nan"),
                          eta_r_err=float("nan"), steps_per_strain=float("nan"))
               for e, t in enumerate(tasks) for m in t}
    for e in entries.values():
        if e["strain"] == e["strain"]:
            e["status"] = "done" if e["strain"] >= strain else "started"
            if run_outcome(out / e["file"])[0] == "jammed":
                e["status"] = "jammed"
    meta = dict(format="jaxsusp-sweep-1", strain=strain, transient=transient, ensemble_size=ensemble_size,
                strategy=strategy, grid={k: list(v) for k, v in (grid or {}).items()}, base=dict(base or {}))

    def save():
        _write_index(index_path, dict(meta, members=[entries[k] for k in sorted(entries)]))

    def record(task, results):
        for m, r in zip(task, results):
            e = entries[m.id]
            reached = _file_strain(m.path)
            status = "done" if reached >= strain and r["eta_r"] == r["eta_r"] else "failed"
            if r.get("outcome") == "jammed":
                status = "jammed"
            e.update(status=status, jammed_strain=r.get("jammed_strain", float("nan")),
                     strain=reached, eta_r=r["eta_r"], eta_r_err=r["eta_r_err"],
                     steps_per_strain=r["steps_per_strain"], n_steps=r["n_steps"], wall=r["wall"])
        save()

    save()
    kw = dict(strategy=strategy, snapshot_interval=snapshot_interval, checkpoint_interval=checkpoint_interval,
              chunk=chunk, transient=transient, resume=True, overlap_max=overlap_max)
    if client is None:
        for t in tasks:
            kw_local = dict(kw, progress=progress)
            record(t, _run_task([m.scene for m in t], strain, [str(m.path) for m in t], kw_local))
    else:
        from distributed import as_completed

        futures = {}
        for t in tasks:
            fut = client.submit(_run_task, [m.scene for m in t], strain, [str(m.path.resolve()) for m in t],
                                dict(kw, progress=False), pure=False)
            futures[fut] = t
        for fut in as_completed(futures):
            record(futures[fut], fut.result())
    rows = [entries[m.id] for m in ms]
    return SweepResult(rows, index_path)


def phi_sweep(scene: Scene, phis: Sequence[float], strain: float, out, **kw) -> SweepResult:
    """Steady η_r at each φ of ``phis`` for ``scene`` (all other fields kept): one ensemble per
    ``ensemble_size`` values. Returns rows with ``scene['phi']``, ``eta_r``, ``eta_r_err``."""
    base = {k: v for k, v in asdict(scene).items() if k != "phi"}
    return sweep({"phi": [float(p) for p in phis]}, base=base, strain=strain, out=out, **kw)


def load_config(path) -> dict:
    """Parse a sweep TOML file: tables [sweep] (run settings), [scene] (base) and [grid] (lists)."""
    from .config import load_toml as _load_toml, settings_table

    cfg = _load_toml(path)
    unknown = set(cfg) - {"sweep", "scene", "grid"}
    if unknown:
        raise ValueError(f"unknown sweep config tables {sorted(unknown)}; allowed: [sweep], [scene], [grid]")
    sw = settings_table(cfg, "sweep", SWEEP_KEYS, "out/sweep")
    return dict(sweep=sw, scene=dict(cfg.get("scene", {})), grid=dict(cfg.get("grid", {})))


def sweep_from_config(cfg: dict, client=None, progress: bool | None = None) -> SweepResult:
    sw = dict(cfg["sweep"])
    scheduler = sw.pop("dask_scheduler", None)
    local = sw.pop("dask_local_workers", None)
    own = None
    if client is None and (scheduler or local):
        from distributed import Client, LocalCluster

        if scheduler:
            client = Client(scheduler)
        else:
            own = LocalCluster(n_workers=int(local), threads_per_worker=1)
            client = Client(own)
    try:
        return sweep(cfg["grid"], base=cfg["scene"], client=client, progress=progress, **sw)
    finally:
        if own is not None:
            client.close()
            own.close()
