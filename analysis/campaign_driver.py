"""The campaign driver: a campaign's points run one after the other, each analysed and its compact results
written (and, if asked, committed) as it finishes.

A campaign is a TOML config (``[campaign]`` settings, ``[scene]`` base fields, ``[[points]]`` tables; the format is
in ``scripts/rigidity_campaign.py``'s help, the data layout in docs/conventions.md, "Campaign data"). Run files
(HDF5 with checkpoints) live outside the work tree (``[campaign] runs``); a rerun resumes each point from its
checkpoint, and where the run files are gone it re-creates only what the committed ``points.csv`` lacks
(:func:`committed`). Each finished point writes ``<results>/series/<member>.csv``, ``pairs/``, ``clusters/``
(and, with ``[campaign] velocity = true``, ``velocity/<member>.csv`` and ``velocity_maps/<member>.csv``:
:mod:`analysis.velocity`) and its row of
``<results>/points.csv``. The method that turns these files into fits and figures is :mod:`analysis.campaign`'s.

``root`` is the directory the results live under (``<root>/results/<name>``), the repository for the shipped
campaigns; ``simulate`` is :func:`jaxsusp.run` unless a test injects another.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import fcntl
import itertools
import json
import math
import os
import subprocess
import time
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from jaxsusp import Scene, run, sizes as jsizes
from jaxsusp.lock import OutputLockedError
from jaxsusp.run_file import strain_reached
from jaxsusp.runner import SimulationError

from .campaign import FAST, to_float  # FAST: the campaigns' step setting (disp_max, cg_rtol), not named in member names
from .points import (SERIES_COLUMNS, cluster_blocks, point_cluster_sizes, point_pairs, point_row, point_series,
                     write_clusters_csv, write_pairs_csv)
from .velocity import VELOCITY_BLOCKS, point_velocity, velocity_map, write_map_csv, write_velocity_csv

__all__ = ["KEY_COLUMNS", "POINT_COLUMNS", "FAST", "rms_scale", "member_name", "expand", "settings", "read_points", "run_deferred",
           "write_csv", "committed", "jammed_below", "record", "commit", "run_points", "analyse_points",
           "backfill_points", "list_points", "point_lines", "total_line"]

KEY_COLUMNS = ["sizes", "sigma", "kn", "n", "phi", "seed", "radius_scale"]
POINT_COLUMNS = KEY_COLUMNS + [
    "strain_from", "strain_to", "n_snapshots", "f_rig", "f_rig_err", "f_rig_incl", "f_rig_incl_err",
    "chi", "chi_err", "chi_eq13", "tau_int", "n_independent", "z", "z_err", "sliding_fraction",
    "sliding_fraction_err", "largest_cluster", "largest_cluster_err", "eta_r", "eta_r_err",
    "steps_per_strain", "f_rig_lfdem", "f_rig_lfdem_err", "chi_lfdem", "chi_lfdem_err", "f_rig_nosliding",
    "f_rig_nosliding_err", "chi_nosliding", "chi_nosliding_err", "outcome", "jammed_strain",
    "cpu_seconds", "disp_max", "cg_rtol", "mu", "series", "xi_cluster", "xi_cluster_err",
]  # fmt: skip


def rms_scale(sizes: str, n: int, seed: int) -> float:
    r = jsizes.preset(sizes, n, seed=seed)
    return float(1.0 / np.sqrt(np.mean(r**2)))


def member_name(sc: Scene) -> str:
    name = (f"{sc.sizes}_sigma{sc.sigma:g}_kn{sc.kn:g}_n{sc.n}_phi{sc.phi:.4f}_seed{sc.seed}"
            f"_rs{sc.radius_scale:.4f}")
    if (sc.disp_max, sc.cg_rtol) != FAST:  # another setting of the same point is another member
        name += f"_disp{sc.disp_max:g}_cg{sc.cg_rtol:g}"
    return name


def _number(v, field: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError(f"{field} must be a number, got {v!r}")
    return float(v)


def expand(cfg: dict, with_strain: bool = False, with_rules: bool = False) -> list:
    """Scenes of the config in run order (with ``with_strain``: (scene, strain) pairs; a ``[[points]]``
    table may set its own ``strain``, e.g. longer runs near the χ maximum; with ``with_rules``: (scene, strain,
    skip_above_jam) triples, a table's ``skip_above_jam = true`` making its points conditional:
    :func:`jammed_below`)."""
    if not cfg.get("points"):  # else a run or a list would do nothing and say nothing
        raise ValueError("the campaign config has no [[points]] tables"
                         + (" (it is a queue file of [[run]] tables: give it to `queue` or `list`)" if "run" in cfg
                            else ""))
    base = dict(cfg.get("scene", {}))
    default_strain = float(cfg.get("campaign", {}).get("strain", 4.0))
    out = []
    for i, table in enumerate(cfg.get("points", [])):
        table = dict(table)
        where = f"[[points]] table {i + 1}"
        strain = _number(table.pop("strain", default_strain), f"{where}: strain")
        conditional = table.pop("skip_above_jam", False)
        if not isinstance(conditional, bool):
            raise ValueError(f"{where}: skip_above_jam must be true or false, got {conditional!r}")
        if "sizes" not in table or "phi" not in table:
            raise ValueError(f"{where}: every [[points]] table needs 'sizes' and 'phi' (a value or a list)")
        # a single value is a list of one (``phi = 0.8``; a string is one name, not its letters)
        lists = {k: (v if isinstance(v, list) else [v]) for k, v in table.items()}
        phis = [_number(p, f"{where}: phi") for p in lists["phi"]]
        extra = {k: v for k, v in lists.items() if k not in ("sizes", "phi")}
        keys = list(extra)
        for phi in phis:
            for sz in lists["sizes"]:
                for combo in itertools.product(*(extra[k] for k in keys)):
                    d = dict(base)
                    d.update(dict(zip(keys, combo)))
                    d.update(sizes=sz, phi=float(phi))
                    if d.get("radius_scale") == "rms":
                        d["radius_scale"] = rms_scale(sz, int(d.get("n", 200)), int(d.get("seed", 0)))
                    out.append((Scene.from_dict(d), strain, conditional))
    # a point listed twice runs to the larger strain, at its first place in the order, and unconditionally if
    # any of its tables lists it so
    best, cond = {}, {}
    for sc, s, c in out:
        best[sc] = max(best.get(sc, 0.0), s)
        cond[sc] = cond.get(sc, True) and c
    uniq = list(dict.fromkeys(sc for sc, _, _ in out))
    if with_rules:
        return [(sc, best[sc], cond[sc]) for sc in uniq]
    return [(sc, best[sc]) for sc in uniq] if with_strain else uniq


def _same_packing_seed(a: Scene, b: Scene) -> bool:
    """The same curve and packing seed (every field but φ): one seed's points along φ."""
    return dataclasses.replace(a, phi=b.phi) == b


def jammed_below(st, sc: Scene) -> dict | None:
    """The committed points.csv row, if any, of the same curve and packing seed (every scene field and the step
    setting but φ) recorded ``jammed`` at a lower φ (the highest such φ): a ``[[points]]`` table's
    ``skip_above_jam = true`` skips such a point (our rule, docs/conventions.md "Points above a jammed one":
    in the committed data no packing seed that jammed at one φ flowed at a higher one)."""
    key = _scene_key(sc)
    hits = [r for r in read_points(st["results"] / "points.csv")
            if r.get("outcome") == "jammed" and float(r["phi"]) < sc.phi - 1e-9
            and _key(dict(r, phi=sc.phi)) == key]
    return max(hits, key=lambda r: float(r["phi"])) if hits else None


def settings(cfg: dict, root) -> dict:
    """The ``[campaign]`` table with its defaults; ``results`` is ``<root>/results/<name>``."""
    c = dict(cfg.get("campaign", {}))
    root = Path(root)
    name = c.get("name", "rigidity")
    return {
        "name": name,
        "runs": Path(os.path.expanduser(c.get("runs", f"~/jaxsusp-runs/{name}"))),
        "root": root,
        "results": root / "results" / name,
        "strain": float(c.get("strain", 4.0)),
        "transient": float(c.get("transient", 1.0)),
        "snapshot_interval": float(c.get("snapshot_interval", 0.02)),
        "checkpoint_interval": float(c.get("checkpoint_interval", 120.0)),
        "chunk": int(c.get("chunk", 100)),
        "velocity": bool(c.get("velocity", False)),
        # overlap / smaller radius at which a step fails (jaxsusp.run's overlap_abort; None: its default 0.5);
        # the widest Table II rows set 1.0 (docs/conventions.md, "Overlaps at wide size ratios")
        "overlap_abort": None if c.get("overlap_abort") is None else float(c["overlap_abort"]),
    }


def read_points(path: Path) -> list[dict]:
    """The rows of a points.csv (none if it does not exist yet)."""
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def write_csv(path: Path, columns, rows):
    """Rows under ``columns`` (floats to 8 digits), replaced atomically."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(columns), extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: _fmt(r.get(k, "")) for k in columns})
    os.replace(tmp, path)


def _fmt(v):
    if isinstance(v, float):
        return "nan" if not math.isfinite(v) else f"{v:.8g}"
    return v


def _key(row: dict) -> tuple:
    """A point: its scene and its step setting (two settings of one scene are two rows)."""
    def g(k):
        v = row.get(k, "")
        return f"{float(v):g}" if v not in ("", None) else ""

    return (row["sizes"], g("sigma"), g("kn"), int(row["n"]), f"{float(row['phi']):.4f}", int(row["seed"]),
            f"{float(row['radius_scale']):.4f}", g("disp_max"), g("cg_rtol"))


def _cpu_file(st, name) -> Path:
    return st["runs"] / f"{name}.cpu.json"


def _cpu_seconds(st, name) -> float:
    p = _cpu_file(st, name)
    return float(json.loads(p.read_text())["cpu_seconds"]) if p.exists() else 0.0


def _scene_key(sc: Scene) -> tuple:
    return _key({"sizes": sc.sizes, "sigma": sc.sigma, "kn": sc.kn, "n": sc.n, "phi": sc.phi, "seed": sc.seed,
                 "radius_scale": sc.radius_scale, "disp_max": sc.disp_max, "cg_rtol": sc.cg_rtol})


def committed(st, sc: Scene, strain: float) -> dict | None:
    """The committed points.csv row that already covers this point to ``strain`` (or recorded it jammed or failed),
    else None: a campaign whose run files are gone re-creates only what the committed results lack."""
    key = _scene_key(sc)
    for r in read_points(st["results"] / "points.csv"):
        if _key(r) != key:
            continue
        if r.get("outcome") in ("jammed", "failed"):  # a failed point is retried only once its row is removed
            return r
        try:
            if float(r.get("strain_to") or "nan") >= strain - 0.01:
                return r
        except ValueError:
            pass
    return None


def record(st, sc: Scene, h5: Path, outcome: str, jammed_strain: float) -> dict:
    """Analyse a finished run file and write its series CSV and its points.csv row."""
    name = member_name(sc)
    res_dir = st["results"]
    (res_dir / "series").mkdir(parents=True, exist_ok=True)
    row = {"sizes": sc.sizes, "sigma": sc.sigma, "kn": sc.kn, "n": sc.n, "phi": sc.phi, "seed": sc.seed,
           "radius_scale": sc.radius_scale, "outcome": outcome, "jammed_strain": jammed_strain,
           "cpu_seconds": _cpu_seconds(st, name), "disp_max": sc.disp_max, "cg_rtol": sc.cg_rtol, "mu": sc.mu,
           "series": f"series/{name}.csv"}
    try:
        ser = point_series(h5, st["transient"]) if h5.exists() else None
    except ValueError:
        ser = None  # jammed (or failed) before the transient ended: no steady snapshots
    if ser is not None:
        cols = ser.columns
        write_csv(res_dir / "series" / f"{name}.csv", SERIES_COLUMNS,
                   [{k: (int(cols[k][i]) if k.startswith("n_") or k == "largest_cluster" else float(cols[k][i]))
                     for k in SERIES_COLUMNS} for i in range(cols["strain"].shape[0])])
        (res_dir / "pairs").mkdir(parents=True, exist_ok=True)
        write_pairs_csv(res_dir / "pairs" / f"{name}.csv", cols["strain"], ser.pairs, ser.a_rms)
        (res_dir / "clusters").mkdir(parents=True, exist_ok=True)
        write_clusters_csv(res_dir / "clusters" / f"{name}.csv",
                           cluster_blocks(cols["strain"], ser.cluster_sizes, ser.n_particles))
        if st["velocity"] and cols["strain"].shape[0] >= VELOCITY_BLOCKS:
            (res_dir / "velocity").mkdir(parents=True, exist_ok=True)
            write_velocity_csv(res_dir / "velocity" / f"{name}.csv", point_velocity(h5, st["transient"]))
            (res_dir / "velocity_maps").mkdir(parents=True, exist_ok=True)
            write_map_csv(res_dir / "velocity_maps" / f"{name}.csv", velocity_map(h5, st["transient"]))
        if ser.columns["strain"].shape[0] >= 2:
            row.update(point_row(ser, h5, st["transient"]))
    else:
        row["series"] = ""
    with _locked(res_dir / ".points.lock"):  # two campaigns (one per core) may finish a point at once
        pts = [r for r in read_points(res_dir / "points.csv") if _key(r) != _key(row)]
        pts.append({k: ("" if v is None else v) for k, v in row.items()})
        pts.sort(key=lambda r: (r["sizes"], float(r["sigma"]), float(r["kn"]), int(r["n"]),
                                float(r["radius_scale"]), float(r["phi"]), int(r["seed"])))
        write_csv(res_dir / "points.csv", POINT_COLUMNS, pts)
    return row


@contextlib.contextmanager
def _locked(path: Path):
    with open(path, "w") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


class PointClaimed(Exception):
    """Another process holds this point's claim."""


@contextlib.contextmanager
def _claim(path: Path):
    """An exclusive, non-blocking ``flock`` on ``path`` for the block; :class:`PointClaimed` if another process
    holds it. The kernel releases the lock when its holder exits, killed or not: no stale claims, no process
    ids to check (the file itself stays, empty)."""
    with open(path, "a") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise PointClaimed(str(path)) from None
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def commit(st, message: str):
    """``git commit`` just the campaign's results directory (retried while another git command holds the index)."""
    root = st["root"]
    rel = os.path.relpath(st["results"], root)
    for attempt in range(10):
        a = subprocess.run(["git", "-C", str(root), "add", "--", rel], capture_output=True, text=True)
        c = subprocess.run(["git", "-C", str(root), "commit", "-q", "-m", message, "--", rel],
                           capture_output=True, text=True)
        if a.returncode == 0 and (c.returncode == 0 or "nothing" in c.stdout + c.stderr):
            return
        time.sleep(5 + 5 * attempt)  # the index may be locked by a concurrent git command
    print(f"# commit failed: {c.stderr.strip()}", flush=True)


def run_points(cfg: dict, root, *, only: str = "", skip: Sequence[str] = (), commit_each: bool = False,
               max_hours: float = 0.0, end_by: float | None = None, simulate: Callable = run,
               deferred: list | None = None) -> None:
    """Run the config's points in order (``only``: members whose name contains it; ``skip``: not those), each
    from its checkpoint in legs of 0.5 strain, record it when it ends (done, jammed, or failed: a
    :class:`jaxsusp.runner.SimulationError` is recorded and the campaign goes on) and, with ``commit_each``,
    commit its files; points that points.csv already holds are skipped (a failed one too: remove its row
    to retry it with other settings). ``max_hours`` stops
    before a new point once that much wall time has passed. Each point is claimed for its whole run (an
    ``flock`` on ``<runs>/<member>.point``, released by the kernel when its holder exits), so several processes
    started on one config (one per core) share its queue: a point another process holds is skipped, and so is
    one whose run file another writer holds (a process that takes no claims).

    A point of a ``skip_above_jam`` table is skipped where its packing seed is recorded jammed at a lower φ
    (:func:`jammed_below`); while such a lower point of the queue is running in another process, the point
    waits at the end of the queue (after every other point) for that run to end; given a ``deferred`` list
    (a queue of configs: :func:`analysis.campaign_queue.run_queue`), such points are appended to it instead,
    to wait at the end of the whole queue (:func:`run_deferred`), not block the entries after this one.

    ``end_by`` (a time, seconds since the epoch): a point starts only if its estimated cost
    (:func:`remaining_cpu_hours`, from its run file's strain where it has one; one core, so CPU-h as wall hours)
    fits in the time left before then; one that does not fit, or whose cost cannot be estimated, is skipped
    for this run (said so, left for a later one) and the queue goes on to the next points, each started if
    it fits — so a campaign that must stop at a known time (the end of a working session, after which its
    run files may be gone) spends its last hour on points it can finish; once the time has passed the run
    stops. A deferred point that no longer fits is skipped without waiting for its lower point."""
    st = settings(cfg, root)
    st["runs"].mkdir(parents=True, exist_ok=True)
    st["end_by"], st["others"] = end_by, (_other_rows(st, root) if end_by is not None else [])
    t_end = time.time() + 3600.0 * max_hours if max_hours else None
    queue = [(sc, strain, cond) for sc, strain, cond in expand(cfg, with_rules=True)
             if (not only or only in member_name(sc)) and not any(k in member_name(sc) for k in skip)]
    mine = [] if deferred is None else deferred
    for sc, strain, cond in queue:
        if out_of_time(t_end, end_by):
            return
        lower = _lower_running(st, sc, queue) if cond else []
        if lower and committed(st, sc, strain) is None:
            where = "the end" if deferred is None else "the end of the queue"
            print(f"# {member_name(sc)}: waits for {', '.join(lower)} (skip_above_jam): deferred to {where}",
                  flush=True)
            mine.append((st, sc, strain, lower))
            continue
        _next_point(st, sc, strain, cond, simulate, commit_each)
    if deferred is None:
        run_deferred(mine, t_end=t_end, end_by=end_by, simulate=simulate, commit_each=commit_each)


def run_deferred(items: list, *, t_end: float | None = None, end_by: float | None = None,
                 simulate: Callable = run, commit_each: bool = False) -> None:
    """The points :func:`run_points` deferred (``(settings, scene, strain, lower points)``), each once: it
    waits (no CPU) for the runs of its lower points to end, then runs unless one of them jammed; one that no
    longer fits before ``end_by`` is skipped without waiting."""
    seen = set()
    for st, sc, strain, lower in items:
        name = member_name(sc)
        if (str(st["runs"]), name) in seen:  # a point two queue entries share
            continue
        seen.add((str(st["runs"]), name))
        if out_of_time(t_end, end_by):
            return
        if end_by is not None and not _fits(st, sc, strain, st["runs"] / f"{name}.h5", name):
            continue  # not worth waiting for its lower point
        for low in lower:  # blocks (no CPU) until that run's holder releases its claim
            with open(st["runs"] / f"{low}.point", "a") as f:
                fcntl.flock(f, fcntl.LOCK_EX)
                fcntl.flock(f, fcntl.LOCK_UN)
        _next_point(st, sc, strain, True, simulate, commit_each)


def out_of_time(t_end: float | None, end_by: float | None) -> bool:
    """Whether ``--max-hours`` or ``--end-by`` has passed (said so)."""
    now = time.time()
    for t, flag in ((t_end, "--max-hours"), (end_by, "--end-by")):
        if t is not None and now >= t:
            print(f"# {flag} reached", flush=True)
            return True
    return False


def _held(path: Path) -> bool:
    """Whether another process holds this point's claim now (tried without blocking and let go at once)."""
    try:
        with _claim(path):
            return False
    except PointClaimed:
        return True


def _lower_running(st, sc: Scene, queue) -> list[str]:
    """Members of ``queue`` with ``sc``'s packing seed at a lower φ that another process is running now."""
    return [member_name(o) for o, _, _ in queue if o.phi < sc.phi and _same_packing_seed(o, sc)
            and _held(st["runs"] / f"{member_name(o)}.point")]


def _next_point(st, sc: Scene, strain: float, conditional: bool, simulate, commit_each: bool) -> None:
    """One point of the queue: skipped if committed, held elsewhere or (``conditional``) above a jam; else run."""
    name = member_name(sc)
    h5 = st["runs"] / f"{name}.h5"
    if committed(st, sc, strain) is not None:  # done: re-analyse a kept run file with `analyse`
        where = "" if h5.exists() else ", no run file here"
        print(f"# {name}: committed to strain {strain:g}{where}: skipped", flush=True)
        return
    jam = jammed_below(st, sc) if conditional else None
    if jam is not None:
        print(f"# {name}: its packing seed jammed at φ = {float(jam['phi']):g} (strain "
              f"{jam.get('jammed_strain') or '-'}): skipped (skip_above_jam)", flush=True)
        return
    with contextlib.ExitStack() as claim:
        # the point is claimed for all its legs (the run file's own lock is released between them), so that
        # several processes on one config share its queue: each takes the next point nobody holds
        try:
            claim.enter_context(_claim(st["runs"] / f"{name}.point"))
        except PointClaimed:
            print(f"# {name}: in progress in another campaign process: skipped", flush=True)
            return
        if committed(st, sc, strain) is not None:  # finished by another process since the check above
            print(f"# {name}: committed by another process: skipped", flush=True)
            return
        if conditional and jammed_below(st, sc) is not None:  # a lower point jammed meanwhile
            print(f"# {name}: its packing seed jammed below meanwhile: skipped (skip_above_jam)", flush=True)
            return
        if st.get("end_by") is not None and not _fits(st, sc, strain, h5, name):  # read under the claim
            return
        try:
            _run_point(st, sc, strain, name, h5, simulate, commit_each)
        except OutputLockedError as e:  # its run file written by a process that takes no claims
            print(f"# {name}: skipped: {e}", flush=True)


def _fits(st, sc: Scene, strain: float, h5: Path, name: str) -> bool:
    """Whether the point's estimated cost fits before ``st["end_by"]`` (printed where it does not)."""
    left_h = (st["end_by"] - time.time()) / 3600.0
    reached = math.nan
    if h5.exists():
        try:
            reached = strain_reached(h5)
        except OSError:
            pass
    est, basis = remaining_cpu_hours(read_points(st["results"] / "points.csv"), st["others"], sc, strain, reached)
    if math.isfinite(est) and est <= left_h:
        return True
    cost = f"≈ {est:.2f} CPU-h ({basis})" if math.isfinite(est) else f"cost not estimated ({basis})"
    print(f"# {name}: {cost}, {max(left_h, 0.0):.2f} h left before --end-by: skipped for this run", flush=True)
    return False


def _run_point(st, sc: Scene, strain: float, name: str, h5: Path, simulate, commit_each: bool) -> None:
    """One point of :func:`run_points`, claimed: its legs, then its record and commit."""
    print(f"# {name}: to strain {strain:g}", flush=True)
    w0 = time.perf_counter()
    # legs of 0.5 strain: the CPU seconds are booked after each leg, so a killed campaign loses at
    # most one leg of accounting (and one checkpoint interval of simulation)
    target = 0.0
    while True:
        target = min(target + 0.5, strain)
        c0 = time.process_time()
        extra = {} if st["overlap_abort"] is None else {"overlap_abort": st["overlap_abort"]}
        failure = ""
        try:
            res = simulate(sc, target, h5, snapshot_interval=st["snapshot_interval"],
                           checkpoint_interval=st["checkpoint_interval"], chunk=st["chunk"],
                           transient=st["transient"], progress=False, **extra)
        except SimulationError as e:  # recorded as failed (its reason in the log and the run file), not lost
            failure = str(e).splitlines()[0]
        cpu = _cpu_seconds(st, name) + (time.process_time() - c0)
        _cpu_file(st, name).write_text(json.dumps({"cpu_seconds": cpu}))
        if failure or res.outcome != "done" or target >= strain:
            break
    if failure:
        print(f"#   failed: {failure}", flush=True)
        row = record(st, sc, h5, "failed", float("nan"))
        if commit_each:
            commit(st, f"{st['name']}: {name} (failed)")
        return
    row = record(st, sc, h5, res.outcome, res.jammed_strain)
    print(f"#   {res.outcome}: strain {res.strain:.3f}, eta_r {row.get('eta_r', float('nan')):.1f}, "
          f"f_rig {row.get('f_rig', float('nan')):.4f}, chi {row.get('chi', float('nan')):.3f} "
          f"± {row.get('chi_err', float('nan')):.3f}, wall {time.perf_counter() - w0:.0f} s, "
          f"cpu total {cpu:.0f} s", flush=True)
    if commit_each:
        commit(st, f"{st['name']}: {name} ({res.outcome}, strain {res.strain:.2f})")


def analyse_points(cfg: dict, root) -> None:
    """Re-analyse every finished run file of the config (its series, pairs, clusters and points.csv row)."""
    st = settings(cfg, root)
    import h5py

    for sc in expand(cfg):
        h5 = st["runs"] / f"{member_name(sc)}.h5"
        if not h5.exists():
            continue
        with h5py.File(h5, "r") as f:
            a = f["checkpoint"].attrs
            outcome, js = str(a.get("outcome", "done")), float(a.get("jammed_strain", float("nan")))
        record(st, sc, h5, outcome, js)
        print(f"# analysed {h5.name}", flush=True)


def backfill_points(cfg: dict, root, *, commit_each: bool = False) -> None:
    """For every finished point recorded before they existed: write its rigid-pair histogram
    (``pairs/<member>.csv``), its cluster sizes (``clusters/<member>.csv``), its velocity map
    (``velocity_maps/<member>.csv``, velocity campaigns) and add the ``xi2_*`` columns to its series (the
    other columns and points.csv are left as they are; the report recomputes both correlation lengths and
    the cluster exponents from these files)."""
    st = settings(cfg, root)
    import h5py

    for sc in expand(cfg):
        name = member_name(sc)
        h5, out = st["runs"] / f"{name}.h5", st["results"] / "pairs" / f"{name}.csv"
        series = st["results"] / "series" / f"{name}.csv"
        if not h5.exists() or not series.exists():
            continue  # not finished (or not recorded) yet
        with open(series, newline="") as f:
            rows = list(csv.DictReader(f))
        missing_xi2 = bool(rows) and "xi2_num" not in rows[0]
        clusters = st["results"] / "clusters" / f"{name}.csv"
        with h5py.File(h5, "r") as f:
            if str(f["checkpoint"].attrs.get("outcome", "done")) != "done":
                continue
        if not clusters.exists():
            try:
                strain, sizes, n = point_cluster_sizes(h5, st["transient"])
            except ValueError:
                strain = None
            if strain is not None and strain.size == len(rows) and np.allclose(
                    strain, [float(r["strain"]) for r in rows], atol=1e-6):
                clusters.parent.mkdir(parents=True, exist_ok=True)
                write_clusters_csv(clusters, cluster_blocks(strain, sizes, n))
                print(f"# backfilled cluster sizes of {name}: {strain.size} snapshots", flush=True)
                if commit_each:
                    commit(st, f"{st['name']}: cluster sizes of {name}")
        vmap = st["results"] / "velocity_maps" / f"{name}.csv"
        if st["velocity"] and not vmap.exists() and (st["results"] / "velocity" / f"{name}.csv").exists():
            vmap.parent.mkdir(parents=True, exist_ok=True)
            write_map_csv(vmap, velocity_map(h5, st["transient"]))
            print(f"# backfilled the velocity map of {name}", flush=True)
            if commit_each:
                commit(st, f"{st['name']}: velocity map of {name}")
        if out.exists() and not missing_xi2:
            continue
        try:
            strain, hist, a_rms, xi2 = point_pairs(h5, st["transient"])
        except ValueError:
            continue
        if strain.size != len(rows) or not np.allclose(strain, [float(r["strain"]) for r in rows], atol=1e-6):
            print(f"# {name}: the run file's snapshots differ from its series (extended?): left alone", flush=True)
            continue
        out.parent.mkdir(parents=True, exist_ok=True)
        if not out.exists():
            write_pairs_csv(out, strain, hist, a_rms)
        if missing_xi2:
            head = list(rows[0]) + list(xi2)
            for k, r in enumerate(rows):
                r.update({c: float(xi2[c][k]) for c in xi2})
            write_csv(series, head, rows)
        print(f"# backfilled {name}: {strain.size} snapshots", flush=True)
        if commit_each:
            commit(st, f"{st['name']}: rigid-pair histogram and xi2 sums of {name}")


#: the cost model's growth with N where no committed point has the same N (host engine, BENCHMARKS.md "Cost
#: versus N": ms / step ∝ N^1.11 at a fixed number of steps per strain)
COST_N_EXPONENT = 1.1


def _alpha(name: str) -> float:
    """α = s.d. / mean of a size name's target moments; nan for a name that is not one (a row of another code)."""
    try:
        return jsizes.check_sizes(name).alpha
    except ValueError:
        return math.nan


def estimate_cpu_hours(rows: Sequence[dict], sc: Scene, strain: float, nearest: int = 2) -> tuple[float, str]:
    """CPU-hours a point will cost, from the measured cost of committed points (our rule): the median CPU
    seconds per unit strain of the ``nearest`` rows closest in φ that ran to the end with the same N, σ, k_n
    and step setting — the same size preset and radius_scale where there are any, else the other preset nearest in α
    (:func:`_alpha`; poly with poly, twin with twin) —, times ``strain``; with no row of that N, the
    nearest N's, scaled by (N / N')^COST_N_EXPONENT. A point that will jam costs less: this is its cost if it
    flows. Returns (hours, the basis in words); (nan, "no measured point") when nothing matches σ, k_n.

    ``nearest = 2``, equally near points the higher φ first: of the rules the leave-one-out check over the
    committed points reads (``benchmarks/bench_cost_estimate.py``; BENCHMARKS.md, "The campaign's cost
    estimate"), the one closest at σ = 25 / k_n = 2000, where the campaign's points remain, and as close as
    the earlier rule (3, ties in file order) over all points."""

    def f(r, k):
        return to_float(r.get(k))

    def near(a, b):
        return math.isclose(a, b, rel_tol=1e-6)  # points.csv keeps 8 digits

    ran = [r for r in rows if (r.get("outcome") or "done") == "done" and f(r, "cpu_seconds") > 0
           and f(r, "strain_to") > 0 and f(r, "n") > 0 and near(f(r, "sigma"), sc.sigma) and near(f(r, "kn"), sc.kn)
           and near(f(r, "disp_max"), sc.disp_max) and near(f(r, "cg_rtol"), sc.cg_rtol)]
    if not ran:
        return float("nan"), "no measured point"
    ns = sorted({int(f(r, "n")) for r in ran}, key=lambda m: (abs(math.log(m / sc.n)), m))
    n_ref = ns[0]
    pool = [r for r in ran if int(f(r, "n")) == n_ref]
    same = [r for r in pool if r.get("sizes") == sc.sizes]
    other = ""
    if not same:  # the other preset nearest in α (poly with poly, twin with twin): cost grows with the size ratio
        by = {}
        for r in pool:
            by.setdefault(r.get("sizes") or "", []).append(r)
        a0, twin = _alpha(sc.sizes), sc.sizes.startswith("bidisperse-")
        gap = {s: abs(_alpha(s) - a0) for s in by}  # nan where either is not a size name
        best = min(by, key=lambda s: (s.startswith("bidisperse-") != twin,
                                      gap[s] if math.isfinite(gap[s]) else math.inf, s))
        pool = by[best]
        other = f" (other size presets: the nearest in α, {best}" + (
            f", α {_alpha(best):.3f} against {a0:.3f})" if math.isfinite(gap[best]) else ")")
    pool = same or pool
    pool = [r for r in pool if near(f(r, "radius_scale"), sc.radius_scale)] or pool  # the same length reading
    # equally near: the higher φ first (the dearer side: cost grows towards jamming)
    pool = sorted(pool, key=lambda r: (round(abs(f(r, "phi") - sc.phi), 9), -f(r, "phi")))[:nearest]
    per_strain = float(np.median([f(r, "cpu_seconds") / f(r, "strain_to") for r in pool]))
    scale = (sc.n / n_ref) ** COST_N_EXPONENT
    phis = ", ".join(f"{f(r, 'phi'):g}" for r in pool)
    basis = (f"{len(pool)} point{'s' if len(pool) > 1 else ''} at N = {n_ref}"
             f"{other}, φ {phis}" + (f", × (N/{n_ref})^{COST_N_EXPONENT:g}"
                                                                     if n_ref != sc.n else ""))
    return per_strain * strain * scale / 3600.0, basis


def remaining_cpu_hours(rows: Sequence[dict], others: Sequence[dict], sc: Scene, strain: float,
                        reached: float = math.nan) -> tuple[float, str]:
    """CPU-hours left to take a point to ``strain`` from the strain its run file ``reached`` (nan: from the
    start): :func:`estimate_cpu_hours` from the campaign's own ``rows``, else from ``others`` (the project's
    other campaigns); returns (hours, the basis in words), hours nan where neither has a measured point."""
    left = min(max(strain - reached, 0.0), strain) if math.isfinite(reached) else strain
    est, basis = estimate_cpu_hours(rows, sc, left)
    if not math.isfinite(est) and others:
        est, basis = estimate_cpu_hours(others, sc, left)
        basis += ", from the other campaigns' points" if math.isfinite(est) else ""
    if left < strain:
        basis += f"; for the {left:.2f} strain left"
    return est, basis


def _other_rows(st, root) -> list[dict]:
    """The points.csv rows of the project's other campaigns (a new material's costs come from them)."""
    return [r for p in sorted((Path(root) / "results").glob("*/points.csv")) if p.parent != st["results"]
            for r in read_points(p)]


def list_points(cfg: dict, root, *, only: str = "", skip: Sequence[str] = ()) -> list[str]:
    """One line per point (``only`` / ``skip`` as :func:`run_points` takes them): its member name, whether its
    run file exists here (and whether a campaign process holds it now), its committed status (or, for a
    ``skip_above_jam`` point whose seed jammed lower, that it will be skipped), and for a point still to run
    its estimated cost (:func:`estimate_cpu_hours`: from the campaign's own points, else from the other
    ``results/*/points.csv`` under ``root``; a run file in progress: the strain it reached, and the cost of
    the strain it has left); a last line totals what remains."""
    lines, todo, hours, unknown = point_lines(cfg, root, only=only, skip=skip)
    return lines + [total_line(todo, hours, unknown)]


def point_lines(cfg: dict, root, *, only: str = "", skip: Sequence[str] = (),
                seen: dict | None = None, where: str = "") -> tuple[list[str], int, float, int]:
    """:func:`list_points`' lines without the total, and (points to run, their estimated CPU-h, how many have
    no estimate). ``seen`` ((campaign, member) -> ``where`` it was listed first; updated): a point already
    listed is named as such and not counted again (a queue whose entries overlap)."""
    st = settings(cfg, root)
    rows = read_points(st["results"] / "points.csv")
    # a new campaign (a new material) has no measured point of its own: the project's other campaigns' costs
    others = _other_rows(st, root)
    lines, todo, hours, unknown = [], 0, 0.0, 0
    for sc, strain, cond in expand(cfg, with_rules=True):
        name = member_name(sc)
        if (only and only not in name) or any(k in name for k in skip):
            continue
        if seen is not None:
            if (st["name"], name) in seen:
                lines.append(f"{name}  (listed above, {seen[st['name'], name]})")
                continue
            seen[st["name"], name] = where or st["name"]
        h5 = st["runs"] / f"{name}.h5"
        done = committed(st, sc, strain)
        status = "exists" if h5.exists() else "-"
        if h5.exists() and _held(st["runs"] / f"{name}.point"):  # a run file: its claim file is beside it
            status += ", running now in another process"
        jam = jammed_below(st, sc) if cond and done is None else None
        if jam is not None:  # run_points will skip it: not counted in what remains
            lines.append(f"{name}  {status} (skipped: its packing seed jammed at φ = "
                         f"{float(jam['phi']):g}; skip_above_jam)")
            continue
        reached = math.nan
        if done is None and h5.exists():  # a run in progress or stopped: how far it got (safe beside its writer)
            try:
                reached = strain_reached(h5)
                status += f" (at strain {reached:.2f} of {strain:g})" if math.isfinite(reached) else " (no rows yet)"
            except OSError as e:
                status += f" (unreadable: {e})"
        if done is not None:
            status += f" (committed: {done.get('outcome') or 'done'}, strain {done.get('strain_to') or '-'})"
        else:
            if cond:
                status += " (skip_above_jam: runs unless its seed jams at a lower φ first)"
            est, basis = remaining_cpu_hours(rows, others, sc, strain, reached)
            todo += 1
            if math.isfinite(est):
                hours += est
            else:
                unknown += 1
            status += f"  ≈ {est:.2f} CPU-h ({basis})" if math.isfinite(est) else f"  cost not estimated ({basis})"
        lines.append(f"{name}  {status}")
    return lines, todo, hours, unknown


def total_line(todo: int, hours: float, unknown: int) -> str:
    """The last line of a listing: how many points remain and their estimated CPU-h."""
    known = todo - unknown
    if todo and not known:
        cost = "none estimated (no measured point of their σ, k_n and setting)"
    else:
        cost = (f"≈ {hours:.1f} CPU-h" + (f" for the {known} estimated" if unknown else "")
                + " if every one flows to its strain (estimated from the measured costs in points.csv; a run in "
                "progress for the strain it has left)"
                + (f"; {unknown} without a measured point of their σ, k_n and setting: not estimated" if unknown
                   else ""))
    return f"# to run: {todo} point{'s' if todo != 1 else ''}, {cost}"


