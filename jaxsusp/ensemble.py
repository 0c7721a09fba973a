"""Ensembles: M runs that share N and the static model, advanced as one compiled program.

Members may differ in every dynamic quantity (φ through the box, radii and
size preset, seed, σ or γ̇, μ, k_n, k_t/k_n, δ, λ, τ_n, disp_max, cg_rtol); they
must agree on what shapes the program (N, precision, force terms switched on,
control mode, Einstein switch, lubrication and spring conventions, h_cut and
skin). Each member keeps its own adaptive time step, stress control,
convergence and overlap flags, HDF5 file and checkpoints (the format of
:func:`jaxsusp.run`, so the analysis reads member files as single runs).

Strategies (:func:`run_ensemble`, ``strategy=``):

* ``"vmap"``: one jitted ``vmap``-ed step, dispatched ``chunk`` times per chunk. The neighbour
  list has one capacity for all members (grown for all on any overflow) and
  is refreshed inside the step whenever any member's Verlet test fails (the
  others keep theirs). CG iterates until the slowest member has converged;
  converged members are frozen inside the loop, so results are per member.
* ``"shard"``: the same program under ``shard_map`` over the member axis of
  all local devices (GPUs, or CPU devices from
  ``--xla_force_host_platform_device_count``): each device runs its own
  members' loops, so a slow member only holds up its own device.
* ``"sequential"``: one member after another with :func:`jaxsusp.run`.

Members that reach their target strain are frozen at a chunk boundary (their
trajectory is exactly that of a single run with the same ``chunk``) and are
dropped from the batch when at most half of it is still running.
"""

from __future__ import annotations

import json

import math
import sys
import time
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path
from typing import Literal, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from . import neighbours as nb
from ._warnings import warn as _warn
from .contact import remap_history
from .dynamics import make_advance
from .state import DynamicsModel, DynamicsParams, ErrorCode, SimState, flag_overflow, refresh, stack_records, stack_trees
from . import run_file
from .run_file import RunResult, write_atomic
from .runner import (recovery_log, check_jam, check_overlap_max, JamWatch, jam_floor, prepare_output, grow_for_overflow,
                     init_member, OverlapWatch, overlap_hint, snapshot_record, run)
from .scene import Scene

__all__ = ["STATIC_FIELDS", "Strategy", "check_compatible", "default_strategy", "ensemble_chunk", "ensemble_step", "run_ensemble"]

Strategy = Literal["auto", "vmap", "shard", "sequential"]


def default_strategy(n_members: int) -> str:
    """The measured choice (BENCHMARKS.md, "Ensembles"): ``sequential`` on CPU (vmap reaches only
    0.64× of it at M = 16, N = 1000; ``shard`` over forced host devices is 1.4-1.8× faster at
    M = 4-8 but XLA:CPU deadlocked at 8 members of N = 1000 per device, so it is opt-in), ``vmap``
    on one accelerator and ``shard`` over several."""
    if jax.default_backend() == "cpu":
        return "sequential"
    return "shard" if len(jax.devices()) > 1 and n_members > 1 else "vmap"


#: Scene fields that shape the compiled program: equal across an ensemble.
STATIC_FIELDS = (
    "n", "precision", "lubrication", "einstein", "spring_scaling", "repulsion_convention",
    "contact_damping", "h_cut", "skin", "solver", "preconditioner", "engine",
)  # fmt: skip


def check_compatible(scenes: Sequence[Scene]) -> None:
    """Raise ValueError unless every scene can share one compiled ensemble program."""
    if len(scenes) == 0:
        raise ValueError("an ensemble needs at least one scene")
    first = scenes[0]
    for k, sc in enumerate(scenes):
        if not isinstance(sc, Scene):
            raise TypeError(f"scenes[{k}] must be a jaxsusp.Scene")
        for name in STATIC_FIELDS:
            if getattr(sc, name) != getattr(first, name):
                raise ValueError(
                    f"scenes[{k}].{name} = {getattr(sc, name)!r} differs from scenes[0].{name} = "
                    f"{getattr(first, name)!r}; ensemble members must share {', '.join(STATIC_FIELDS)}"
                )
        if sc.force_model() != first.force_model():
            raise ValueError(
                f"scenes[{k}] switches different force terms on than scenes[0] (contacts, mu > 0 and "
                "kt_ratio > 0 decide contacts and friction): group such members in separate ensembles"
            )
        if (sc.sigma is None) != (first.sigma is None):
            raise ValueError(f"scenes[{k}] mixes stress and rate control with scenes[0]")


# -- the compiled program ----------------------------------------------------------------------


def _select(mask, new, old):
    """Per member: ``new`` where ``mask`` else ``old`` (mask has the leading member axis)."""
    return jax.tree.map(lambda a, b: jnp.where(mask.reshape(mask.shape + (1,) * (a.ndim - 1)), a, b), new, old)


def _step_body(model: DynamicsModel, states: SimState, params: DynamicsParams, active):
    """One step of every member; members with ``active`` False keep their state."""
    new, rec, stale = jax.vmap(make_advance(model))(states, params)
    stale = stale & active
    refresh_all = jax.vmap(partial(refresh, model.spec))
    new = jax.lax.cond(jnp.any(stale), lambda s: _select(stale, refresh_all(s), s), lambda s: s, new)
    new, rec = jax.vmap(flag_overflow)(new, rec)
    return _select(active, new, states), rec


_ensemble_steps: dict = {}


def ensemble_step(model: DynamicsModel):
    """``step(states, params, active) -> (states, records)`` for a member axis, jitted and cached."""
    f = _ensemble_steps.get(model)
    if f is None:
        f = _ensemble_steps[model] = jax.jit(partial(_step_body, model))
    return f


def ensemble_chunk(model: DynamicsModel, states: SimState, params: DynamicsParams, active, n_steps: int):
    """``n_steps`` steps of every member (leading axis M); members with ``active`` False are frozen.

    Returns the final states and the records stacked as (n_steps, M). Steps are dispatched from a
    host loop (see :func:`jaxsusp.dynamics.run_chunk` for why not ``lax.scan``)."""
    step = ensemble_step(model)
    active = jnp.asarray(active)
    recs = []
    for _ in range(int(n_steps)):
        states, rec = step(states, params, active)
        recs.append(rec)
    return states, stack_records(recs)


_sharded_cache: dict = {}


def _sharded_step(model: DynamicsModel, n_dev: int):
    key = (model, n_dev)
    if key not in _sharded_cache:
        from jax.sharding import Mesh, PartitionSpec

        shard_map = getattr(jax, "shard_map", None)
        kw = {"check_vma": False}
        if shard_map is None:  # older JAX
            from jax.experimental.shard_map import shard_map

            kw = {"check_rep": False}
        mesh = Mesh(np.array(jax.devices()[:n_dev]), ("m",))
        m = PartitionSpec("m")
        f = shard_map(partial(_step_body, model), mesh=mesh, in_specs=(m, m, m), out_specs=(m, m), **kw)
        _sharded_cache[key] = (jax.jit(f), jax.sharding.NamedSharding(mesh, m))
    return _sharded_cache[key]


# -- host driver -------------------------------------------------------------------------------


@dataclass
class _Member:
    index: int
    scene: Scene
    path: Path
    target: float
    next_snap: float
    rows: list
    snaps: list
    t0: float
    failed: str | None = None
    written: bool = False
    jammed: float | None = None  # strain at which the member shear-jammed
    growth: list | None = None  # pair-list capacity growths (shared capacity: the same events for all members)


def _take(tree, k):
    return jax.tree.map(lambda x: x[k], tree)


def _common_spec(specs: list[nb.NeighbourSpec], states: list[SimState]) -> nb.NeighbourSpec:
    """One spec valid for every member: the finest grid that fits all boxes, the largest capacities.

    Members whose spec already is the result keep their lists (a resumed ensemble continues bit for bit)."""
    def grow(spec):
        return replace(
            spec,
            capacity=max([spec.capacity] + [s.capacity for s in specs]),
            cell_capacity=max([spec.cell_capacity] + [s.cell_capacity for s in specs]) if spec.method == "cell" else 0,
        )

    def shape(s):
        return replace(s, capacity=0, cell_capacity=0)

    if all(shape(s) == shape(specs[0]) for s in specs):
        return grow(specs[0])
    n = specs[0].n
    rmax = max(float(jnp.max(s.radii)) for s in states)
    boxes = [s.box for s in states]
    return grow(nb.make_spec(n, rmax, boxes, specs[0].h_cut, specs[0].skin))


def _relist_all(spec: nb.NeighbourSpec, states: list[SimState], specs: list[nb.NeighbourSpec]):
    """Every member on ``spec`` (lists rebuilt, contact history carried over, where its own spec
    differs); if a rebuild needs more capacity, the grown spec is used for all. Returns (spec, states)."""
    while True:
        out = []
        for st, sp in zip(states, specs):
            if sp == spec:
                out.append(st)
                continue
            grown, nl = nb.rebuild(spec, st.positions, st.radii, st.box)
            if grown != spec:
                spec = grown
                break
            out.append(st._replace(nlist=nl, stretch=remap_history(st.nlist, nl, st.stretch)))
        else:
            return spec, out


def _progress(n_done, n_total, min_strain, steps, t0, stream):
    if stream is None:
        return
    elapsed = time.perf_counter() - t0
    stream.write(f"\r{n_done}/{n_total} members done  slowest at strain {min_strain:.3f}  "
                 f"{steps / max(elapsed, 1e-9):8.1f} member-steps/s  {elapsed:7.0f} s ")
    stream.flush()


def run_ensemble(
    scenes: Sequence[Scene],
    strain: float | Sequence[float],
    outs: Sequence,
    *,
    strategy: Strategy = "auto",
    snapshot_interval: float = 0.1,
    checkpoint_interval: float = 60.0,
    chunk: int = 100,
    transient: float | None = None,
    resume: bool = True,
    progress: bool | None = None,
    devices: int | None = None,
    overlap_max: float = 0.1,
    jam_ratio: float = 1e-4,
    jam_strain: float = 0.05,
) -> list[RunResult]:
    """Simulate every scene of ``scenes`` to its ``strain`` together; member k writes ``outs[k]``.

    Same file format, snapshot, checkpoint and resume rules as :func:`jaxsusp.run`
    (a member whose file already reached its strain is not advanced again).
    ``strategy``: ``"auto"`` (:func:`default_strategy`), ``"vmap"``, ``"shard"``
    (over ``devices`` local devices, default all) or ``"sequential"``. ``overlap_max``: as in
    :func:`jaxsusp.run` (excursions reported per member). ``jam_ratio``, ``jam_strain``: shear jamming
    as in :func:`jaxsusp.run`, per member: a jammed member is stopped with ``outcome="jammed"`` recorded
    in its file (and not advanced on resume), the others go on. Returns one :class:`RunResult`
    per member, in order; a member that failed (non-finite state) has NaN η_r, ``outcome="failed"``
    in its file, and its error is warned about; the others go on.
    """
    scenes = list(scenes)
    check_compatible(scenes)
    m_total = len(scenes)
    targets = [float(strain)] * m_total if np.ndim(strain) == 0 else [float(s) for s in strain]
    if len(targets) != m_total:
        raise ValueError(f"strain must be a number or one value per scene ({m_total}), got {len(targets)}")
    for t in targets:
        if not (math.isfinite(t) and t > 0):
            raise ValueError(f"strain must be > 0, got {t}")
    paths = [prepare_output(o) for o in outs]
    if len(paths) != m_total:
        raise ValueError(f"outs must have one path per scene ({m_total}), got {len(paths)}")
    if len(set(map(str, paths))) != m_total:
        raise ValueError("outs must be distinct paths")
    if strategy not in ("auto", "vmap", "shard", "sequential"):
        raise ValueError(f"strategy must be 'auto', 'vmap', 'shard' or 'sequential', got {strategy!r}")
    if strategy == "auto":
        strategy = default_strategy(m_total)
    if chunk < 1:
        raise ValueError(f"chunk must be >= 1, got {chunk}")
    overlap_max = check_overlap_max(overlap_max)
    jam_ratio, jam_strain = check_jam(jam_ratio, jam_strain)
    kw = dict(snapshot_interval=snapshot_interval, checkpoint_interval=checkpoint_interval, chunk=chunk,
              transient=transient, resume=resume, overlap_max=overlap_max, jam_ratio=jam_ratio,
              jam_strain=jam_strain)
    if strategy == "sequential":
        return [run(sc, t, p, progress=progress, **kw) for sc, t, p in zip(scenes, targets, paths)]
    if scenes[0].engine == "host":
        raise ValueError(f"engine='host' steps single systems on the host: strategy={strategy!r} needs "
                         "engine='jax' (or strategy='sequential', which runs the members one by one)")
    n_dev = 1
    if strategy == "shard":
        n_dev = len(jax.devices()) if devices is None else int(devices)
        if not 1 <= n_dev <= len(jax.devices()):
            raise ValueError(f"devices must be in [1, {len(jax.devices())}], got {devices}")

    from .lock import output_locks

    with output_locks(paths):  # one writer per member file (a second process is refused)
        stream = sys.stderr if (progress if progress is not None else sys.stderr.isatty()) else None
        dtype = jnp.float64 if scenes[0].precision == "float64" else jnp.float32
        t_start = time.perf_counter()
        members, states, specs = [], [], []
        for k, (sc, p, t) in enumerate(zip(scenes, paths, targets)):
            st, sp, nxt = init_member(sc, p, resume, dtype)
            members.append(_Member(k, sc, p, t, nxt, [], [], time.perf_counter()))
            if resume and p.exists():
                outcome, js = run_file.outcome(p)
                if outcome == "jammed":  # recorded: not advanced again
                    members[-1].jammed = js
                    _warn(f"ensemble member {k} ({p}): jammed at strain {js:.4f} (phi = {sc.phi}); "
                          "not advanced")
            states.append(st)
            specs.append(sp)
        spec = _common_spec(specs, states)
        spec, states = _relist_all(spec, states, specs)
        model, _ = scenes[0].dynamics(spec)
        params = [jax.tree.map(lambda v: jnp.asarray(v, dtype), sc.dynamics(spec)[1]._replace(overlap_max=overlap_max))
                  for sc in scenes]
        watches = [OverlapWatch(overlap_max, f"ensemble member {k} ({p}): ", overlap_hint(sc))
                   for k, (p, sc) in enumerate(zip(paths, scenes))]
        jams = []
        for sc, p in zip(scenes, paths):
            ref = None
            if resume and p.exists():
                import h5py

                with h5py.File(p, "r") as f:
                    ref = f["checkpoint"].attrs.get("jam_ref_rate")
            jams.append(JamWatch(jam_ratio if sc.sigma is not None else 0.0, jam_strain, ref, floor=jam_floor(sc)))

        for mem in members:  # capacity growths logged so far (a resumed file keeps its history)
            mem.growth = recovery_log(mem.path, "capacity_growth") if resume else []
        # fresh files: initial snapshot + checkpoint (as run() does)
        for mem, st, pr in zip(members, states, params):
            if not mem.path.exists():
                mem.snaps.append(snapshot_record(model, pr, st))
                mem.next_snap = snapshot_interval
                write_atomic(mem.path, mem.scene, [], mem.snaps, st, spec, {"next_snapshot": mem.next_snap})
                mem.snaps = []

        # the batch keeps every member for the whole call (finished, jammed or failed ones are frozen lanes): the
        # compiled program, and so each member's arithmetic, does not depend on which members have finished.
        # A resume after a kill that fell between two members' checkpoint writes then repeats the uninterrupted
        # run bit for bit (a shrinking batch changed the program: differences of 1e-17 after a member finished).
        batch = list(range(m_total)) if any(float(states[k].box.strain) < targets[k] and members[k].jammed is None
                                            for k in range(m_total)) else []
        batch_states = stack_trees([states[k] for k in batch]) if batch else None
        batch_params = stack_trees([params[k] for k in batch]) if batch else None
        last_ckpt = time.perf_counter()
        steps = 0
        while batch:
            strains = np.asarray(batch_states.box.strain)
            active = np.array([strains[b] < members[k].target and members[k].failed is None and members[k].jammed is None
                               for b, k in enumerate(batch)])
            if not active.any():
                break
            start = batch_states
            states1, rec = members_chunk(model, start, batch_params, active, chunk, n_dev)
            errs = np.asarray(states1.errors)
            tries = 0
            while np.any(((errs & int(ErrorCode.PAIR_OVERFLOW | ErrorCode.CG_NOT_CONVERGED)) > 0) & active):
                tries += 1
                if tries > run_file.MAX_RETRIES:
                    raise RuntimeError(f"ensemble: unrecoverable errors {[repr(ErrorCode(int(e))) for e in errs]}")
                if np.any(errs & int(ErrorCode.PAIR_OVERFLOW)):
                    cap = spec.capacity
                    spec, start = grow_for_overflow(spec, start, batched=True)
                    model = replace(model, spec=spec)
                    for b, k in enumerate(batch):  # the chunk is redone from its start: no pair dropped
                        if not active[b]:
                            continue
                        members[k].growth.append({"step": int(np.asarray(start.step)[b]),
                                                  "strain": float(np.asarray(start.box.strain)[b]),
                                                  "capacity_from": cap, "capacity_to": spec.capacity})
                cg_bad = (errs & int(ErrorCode.CG_NOT_CONVERGED)) > 0
                if np.any(cg_bad):
                    batch_params = run_file.halve_step(batch_params, cg_bad)  # the runner's policy
                    model = replace(model, cg_maxiter=model.cg_maxiter * 2)
                    _warn(f"ensemble: CG did not converge for members {[batch[b] for b in np.flatnonzero(cg_bad)]}:"
                          f" retrying with halved disp_max and dt_max, maxiter {model.cg_maxiter}")
                states1, rec = members_chunk(model, start, batch_params, active, chunk, n_dev)
                errs = np.asarray(states1.errors)
            over = (errs & int(ErrorCode.OVERLAP_TOO_LARGE)) > 0
            if np.any(over):
                clear = np.uint32(~np.uint32(ErrorCode.OVERLAP_TOO_LARGE))
                states1 = states1._replace(errors=states1.errors & jnp.asarray(clear))
            batch_states = states1
            rec_np = jax.tree.map(np.asarray, rec)
            strain_now = np.asarray(batch_states.box.strain)
            now = time.perf_counter()
            write_all = now - last_ckpt >= checkpoint_interval
            for b, k in enumerate(batch):
                if not active[b]:
                    continue
                mem = members[k]
                steps += chunk
                if errs[b] & int(ErrorCode.NONFINITE):
                    mem.failed = f"non-finite state near strain {float(start.box.strain[b]):.4f}"
                    # the last good state and the rows before it stay readable, marked failed
                    write_atomic(mem.path, mem.scene, mem.rows, mem.snaps, _take(start, b), spec,
                                  {"next_snapshot": mem.next_snap, "outcome": "failed", "failure": mem.failed,
                                   "jam_ref_rate": jams[k].ref, "capacity_growth": json.dumps(mem.growth)})
                    mem.rows, mem.snaps = [], []
                    _warn(f"ensemble member {k} ({mem.path}): {mem.failed}; it is stopped (outcome 'failed' "
                          "in its file), the others go on")
                    continue
                mem.rows.append(jax.tree.map(lambda x: x[:, b], rec_np))
                s_now = float(strain_now[b])
                watches[k].update(bool(over[b]), s_now, float(np.max(rec_np.max_overlap[:, b])))
                if jams[k].update(rec_np.shear_rate[:, b], rec_np.dt[:, b], s_now):
                    mem.jammed = s_now
                    _warn(f"ensemble member {k} ({mem.path}): shear jammed at strain {s_now:.4f} ({jams[k].reason}) "
                          f"(phi = {mem.scene.phi}, sigma = {mem.scene.sigma}); it is stopped with outcome "
                          "'jammed', the others go on")
                ended = s_now >= mem.target or mem.jammed is not None
                if s_now < mem.next_snap and not (write_all or ended):
                    continue  # nothing to write: the state stays on the device
                st = _take(batch_states, b)
                if s_now >= mem.next_snap:
                    mem.snaps.append(snapshot_record(model, _take(batch_params, b), st))
                    while mem.next_snap <= s_now:
                        mem.next_snap += snapshot_interval
                if write_all or ended:
                    meta = {"next_snapshot": mem.next_snap, "jam_ref_rate": jams[k].ref,
                            "capacity_growth": json.dumps(mem.growth)}
                    if mem.jammed is not None:
                        meta.update(outcome="jammed", jammed_strain=mem.jammed)
                    write_atomic(mem.path, mem.scene, mem.rows, mem.snaps, st, spec, meta)
                    mem.rows, mem.snaps = [], []
            if write_all:
                last_ckpt = now
            running = [b for b, k in enumerate(batch)
                       if active[b] and members[k].failed is None and members[k].jammed is None]
            s_all = np.asarray(batch_states.box.strain)
            n_done = m_total - sum(1 for b in running if s_all[b] < members[batch[b]].target)
            _progress(n_done, m_total, float(min(s_all[running])) if running else float("nan"), steps, t_start, stream)
        if stream is not None:
            stream.write("\n")
        out = []
        for mem in members:
            r = run_file.summarise(mem.path, transient, mem.t0)
            if mem.failed is not None:
                r = r._replace(eta_r=float("nan"), eta_r_err=float("nan"))
            out.append(r)
        return out


def members_chunk(model, states, params, active, n_steps, n_dev):
    m = len(active)
    if n_dev <= 1:
        return ensemble_chunk(model, states, params, jnp.asarray(active), n_steps)
    pad = (-m) % n_dev
    if pad:  # pad with frozen copies of member 0
        states = jax.tree.map(lambda x: jnp.concatenate([x, jnp.repeat(x[:1], pad, axis=0)]), states)
        params = jax.tree.map(lambda x: jnp.concatenate([x, jnp.repeat(x[:1], pad, axis=0)]), params)
        active = np.concatenate([active, np.zeros(pad, bool)])
    f, sharding = _sharded_step(model, n_dev)
    # commit the inputs to the member sharding: fed-back outputs then hit the same compiled program
    states, params, active = jax.device_put((states, params, jnp.asarray(active)), sharding)
    recs = []
    new = states
    for _ in range(int(n_steps)):
        new, r = f(new, params, active)
        recs.append(r)
    rec = stack_records(recs)
    if pad:
        new = jax.tree.map(lambda x: x[:m], new)
        rec = jax.tree.map(lambda x: x[:, :m], rec)
    return new, rec
