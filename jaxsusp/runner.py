"""Run driver: chunks of jitted steps, error handling, atomic checkpoints, resume.

The run file (HDF5, format "jaxsusp-1": scene, rheology, snapshots, checkpoint) is read and written through
:mod:`jaxsusp.run_file`, its one home. A killed run leaves the last checkpoint's file intact; it resumes from
``/checkpoint`` and continues bit for bit as an uninterrupted run (same chunking), losing at most one
checkpoint interval.

Beyond ``__all__`` (the user's face) the helpers the sibling drivers share (:mod:`jaxsusp.ensemble`,
:mod:`jaxsusp.sweep`) are public names here: ``check_overlap_max``, ``overlap_hint``, ``OverlapWatch``,
``JamWatch``, ``check_jam``, ``jam_floor``, ``grow_for_overflow``, ``recovery_log``, ``snapshot_record``,
``init_member``, ``prepare_output``.
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import h5py
import jax
import jax.numpy as jnp
import numpy as np

from .caches import register as register_cache
from . import neighbours as nb
from ._warnings import warn as _warn
from .contact import contact_forces, remap_history
from .engines import run_chunk
from .state import DynamicsModel, DynamicsParams, ErrorCode, SimState, init_state
from .geometry import pair_geometry
from .lees_edwards import Box
from .packing import pack
from . import run_file
from .run_file import (FORMAT, MAX_RETRIES, OutputError, RunResult, SimulationError, check_readable, check_run_file,  # noqa: F401
                       read_state, same_scene, steady_mean, summarise, write_atomic, write_state)
from .scene import Scene

__all__ = ["RunResult", "run", "initial_state", "steady_mean", "SimulationError", "OutputError"]

def check_overlap_max(overlap_max: float) -> float:
    v = float(overlap_max)
    if not (math.isfinite(v) and 0.0 < v <= 1.0):
        raise ValueError(f"overlap_max must be in (0, 1] (overlap / smaller radius), got {overlap_max}")
    return v


def overlap_hint(scene) -> str:
    """The parameter behind large overlaps (docs/stability.md: the largest overlap ≈ 0.8 σ/k_n of the smaller
    radius under stress control)."""
    if scene.sigma is None:
        return f" (contact stiffness kn = {scene.kn:g}: a larger kn or a lower shear rate lowers it)"
    return (f" (kn / sigma = {scene.kn / scene.sigma:.3g}; the largest overlaps grow as sigma / kn: a larger kn "
            f"lowers them, see docs/stability.md)")


def above_bound(value: float, bound: float) -> str:
    """``value`` with the fewest significant digits (≥ 3) that still read as above ``bound``: a peak of
    0.1004 over a bound of 0.1 prints as 0.1004, not "0.1"."""
    for digits in range(3, 17):
        text = f"{value:.{digits}g}"
        if float(text) > bound or float(text) == value:
            return text
    return repr(value)


class OverlapWatch:
    """Reports each excursion of the maximum overlap above the bound once when it starts and once when
    it ends (chunk granularity), instead of once per chunk. The per-step values are in the file."""

    def __init__(self, bound: float, label: str = "", hint: str = ""):
        self.bound, self.label, self.hint = bound, label, hint
        self.since: float | None = None
        self.peak = 0.0

    def update(self, over: bool, strain: float, peak: float):
        if over and self.since is None:
            self.since, self.peak = strain, peak
            _warn(f"{self.label}overlap above {self.bound:g} of the smaller radius near strain {strain:.4f} "
                  f"(max {above_bound(peak, self.bound)}){self.hint}; per-step values in /rheology/max_overlap, one more warning "
                  f"when it falls back")
        elif over:
            self.peak = max(self.peak, peak)
        elif self.since is not None:
            _warn(f"{self.label}overlap back below {self.bound:g} near strain {strain:.4f} (excursion from "
                  f"strain {self.since:.4f}, max {self.peak:.3g})")
            self.since = None


_snapshot_eval: dict = register_cache({})


def snapshot_record(model: DynamicsModel, params: DynamicsParams, state: SimState) -> dict:
    key = model
    if key not in _snapshot_eval:

        @jax.jit
        def ev(state, params):
            n = state.positions.shape[0]
            geom = pair_geometry(state.positions, state.radii, state.box, state.nlist)
            cf = contact_forces(model.force, params.force, geom, state.stretch, n)
            return geom, cf

        _snapshot_eval[key] = ev
    geom, cf = _snapshot_eval[key](state, params)
    st = np.asarray(cf.state)
    m = st > 0
    u = np.asarray(state.shear_rate * state.u_rate + state.u_0)
    return {
        "positions": np.asarray(state.positions),
        "angles": np.asarray(state.angles),
        "radii": np.asarray(state.radii),
        "box": np.array([float(state.box.lx), float(state.box.ly), float(state.box.strain)]),
        "velocities": u,
        "contacts/i": np.asarray(geom.i)[m].astype(np.int32),
        "contacts/j": np.asarray(geom.j)[m].astype(np.int32),
        "contacts/state": st[m].astype(np.int8),
        "contacts/f_n": np.asarray(cf.f_n)[m],
        "contacts/f_t": np.asarray(cf.f_t)[m],
        "strain_value": float(state.box.strain),
        "step_value": int(state.step),
    }


def grow_for_overflow(spec, state: SimState, batched: bool = False):
    """Re-allocate the neighbour list of ``state`` with a larger capacity (history remapped).

    ``batched``: ``state`` is a stacked ensemble; one larger capacity serves every member."""
    def build(sp):
        return nb.rebuild(sp, state.positions, state.radii, state.box, batched=batched)

    new_spec, nl = build(spec)
    if new_spec.capacity <= spec.capacity:
        # the overflow happened later in the chunk: grow both capacities ahead of it
        new_spec = replace(
            new_spec,
            capacity=nb.capacity_bucket(1.25 * max(spec.capacity, int(np.max(np.asarray(nl.count)))) + 1),
            cell_capacity=new_spec.cell_capacity + 2 if new_spec.method == "cell" else 0,
        )
        new_spec, nl = build(new_spec)
    remap = jax.vmap(remap_history) if batched else remap_history
    return new_spec, state._replace(nlist=nl, stretch=remap(state.nlist, nl, state.stretch))


def prepare_output(out) -> Path:
    """The output path of a run, checked before anything is computed: not a folder, its folder created
    (or a clear error naming the path the user gave)."""
    path = Path(out)
    if path.is_dir():
        raise ValueError(f"out = {str(out)!r} is a folder; give the path of the run's HDF5 file, e.g. "
                         f"{str(path / 'run.h5')!r}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"cannot create the folder {str(path.parent)!r} for the output {str(out)!r}: "
                          f"{e.strerror or e}") from None
    return path


def _check_initial(scene: Scene, initial):
    """``initial = (positions (N, 2), lx, ly)`` → float64 arrays, checked against the scene (N, φ)."""
    pos, lx, ly = initial
    pos = np.asarray(pos, dtype=np.float64)
    if pos.shape != (scene.n, 2) or not np.all(np.isfinite(pos)):
        raise ValueError(f"initial positions must be a finite ({scene.n}, 2) array, got shape {pos.shape}")
    lx, ly = float(lx), float(ly)
    if not (lx > 0 and ly > 0):
        raise ValueError(f"initial box must have lx, ly > 0, got {lx}, {ly}")
    phi = float(np.pi * np.sum(scene.particle_radii() ** 2) / (lx * ly))
    if abs(phi - scene.phi) > 1e-6:
        raise ValueError(f"initial box gives phi = {phi:.8f}, the scene says {scene.phi}: they must agree to 1e-6")
    return np.mod(pos, [lx, ly]), lx, ly


def init_member(scene: Scene, path: Path, resume: bool, dtype, initial=None):
    """Initial state of one run: its checkpoint (resume), the given ``initial`` configuration or a fresh
    packing. Returns (state, spec, next_snapshot)."""
    if resume and path.exists():
        check_readable(path)
        with h5py.File(path, "r") as f:
            if not same_scene(f.attrs["scene"], scene):
                raise ValueError(f"{path} holds a different scene; pass resume=False or another out")
            state, spec = read_state(f["checkpoint"])
            return state, spec, float(f["checkpoint"].attrs["next_snapshot"])
    if path.exists():
        path.unlink()
    state, spec = _fresh_state(scene, dtype, initial)
    return state, spec, 0.0


def _fresh_state(scene: Scene, dtype, initial=None):
    radii = scene.particle_radii()
    if initial is not None:
        positions, lx, ly = _check_initial(scene, initial)
        box = Box(lx, ly, 0.0)
    else:
        res = pack(radii, scene.phi, seed=scene.seed)  # prepared in float64, then cast
        if not res.converged:
            _warn(f"initial packing max overlap {res.max_overlap_ratio:.3g}")
        positions, box = res.positions, Box(res.box.lx, res.box.ly, 0.0)
    spec, nl = nb.allocate(positions, radii, box, h_cut=scene.h_cut, skin=scene.skin)
    return init_state(jnp.asarray(positions, dtype), jnp.asarray(radii, dtype), box, spec, nl), spec


def initial_state(scene: Scene, initial=None):
    """What a run of ``scene`` starts from, as the differentiable core takes it: ``(state, model, params)``.

    ``state``: a :class:`~jaxsusp.state.SimState` at strain 0 (the scene's packing, or ``initial`` as for
    :func:`run`); ``model``, ``params``: the scene's :class:`~jaxsusp.state.DynamicsModel` (static) and
    :class:`~jaxsusp.state.DynamicsParams` (dynamic arrays: differentiate with respect to them) in the
    scene's precision. Step it with ``jax.jit(jaxsusp.make_step(model))`` or evaluate forces and stresses
    with :func:`jaxsusp.evaluate` — both differentiable (JAX engine); :func:`run` does the same and writes."""
    if scene.engine != "jax":
        raise ValueError(f"initial_state gives the JAX engine's inputs (make_step, evaluate): Scene(engine="
                         f"{scene.engine!r}) has none; use engine='jax', or run() for the host engine")
    dtype = jnp.float64 if scene.precision == "float64" else jnp.float32
    state, spec = _fresh_state(scene, dtype, initial)
    model, params = scene.dynamics(spec)
    return state, model, jax.tree.map(lambda v: jnp.asarray(v, dtype), params)


class JamWatch:
    """Shear jamming under stress control (chunk granularity; ``ratio = 0`` disables it).

    Jammed: over the trailing stretch of at least ``min_chunks`` chunks lasting at least the time in
    which ``ref`` (the largest chunk-mean γ̇ of the run, kept across resumes) would shear the system by
    ``strain_window``, the net strain advanced less than ``ratio`` × what ``ref`` would give. With
    ratio 1e-4 that is an apparent viscosity 10⁴ × the lowest of the run, held. The net (signed) strain
    is what counts: a stiff jammed packing can keep γ̇ oscillating about zero (σ = 1000, φ = 0.86:
    |γ̇| ≈ 0.02 of either sign for 5·10⁵ steps with the strain fixed to 1e-6), which a bound on |γ̇|
    would never call jammed. After a resume the window refills (the trajectory itself is unaffected).

    ``floor`` is the least reference rate, whatever the run's history: a scene jammed from its first
    step never reaches a flowing γ̇, so its running maximum stays at round-off (≈ 1e-15 at σ = 100,
    φ = 0.9) and the window it sets would never end. :func:`jam_floor` gives σ/η_r at
    η_r = :data:`JAM_FLOOR_ETA_R`: such a run is called jammed once its apparent viscosity exceeds
    JAM_FLOOR_ETA_R / ratio (10⁷ at the defaults) over the window. A run whose accumulated strain is
    negative (under positive stress) when a full window has passed is jammed too: it was pushed back
    by the release of its initial overlaps and never sheared forward."""

    def __init__(self, ratio: float, strain_window: float, ref: float | None = None, min_chunks: int = 5,
                 floor: float = 0.0):
        self.ratio, self.window, self.min_chunks = float(ratio), float(strain_window), int(min_chunks)
        self.ref = float(ref) if ref else 0.0
        self.floor = float(floor)
        self.elapsed, self.chunks = 0.0, 0
        self.reason = ""
        self.hist: list[tuple[float, float]] = []  # (duration, net strain) per chunk, newest last

    def update(self, shear_rate: np.ndarray, dt: np.ndarray, strain: float | None = None) -> bool:
        """Feed one chunk's per-step γ̇ and dt (and the accumulated strain after it); True once the run
        counts as jammed."""
        if self.ratio <= 0:
            return False
        g = np.asarray(shear_rate, dtype=np.float64)
        dt = np.asarray(dt, dtype=np.float64)
        t, net = float(np.sum(dt)), float(np.sum(g * dt))
        self.hist.append((t, net))
        del self.hist[:-20000]
        self.elapsed, self.chunks = self.elapsed + t, self.chunks + 1
        ref = max(self.ref, self.floor)
        if ref > 0:
            span, moved, k, need = 0.0, 0.0, 0, self.window / ref
            for tc, sc in reversed(self.hist):
                span, moved, k = span + tc, moved + sc, k + 1
                if span >= need and k >= self.min_chunks:
                    break
            if span >= need and k >= self.min_chunks and abs(moved) < self.ratio * ref * span:
                self.reason = (f"net strain {moved:.3g} over the last {span:.3g} time units, below {self.ratio:g} x "
                               f"what the reference rate {ref:.3g} would give")
                return True
            if strain is not None and strain < 0 and self.elapsed >= need and self.chunks >= self.min_chunks:
                self.reason = (f"accumulated strain {strain:.3g} < 0 under positive stress after {self.elapsed:.3g} "
                               f"time units (the reference rate {ref:.3g} shears {self.window:g} in {need:.3g})")
                return True
        if t > 0:
            self.ref = max(self.ref, net / t)
        return False


JAM_FLOOR_ETA_R = 1e3  # the jamming rule's least reference rate is that of a flowing η_r = 1000 (see JamWatch)


def jam_floor(scene) -> float:
    """Least reference shear rate of the jamming rule, σ/(η₀ η_r) at η_r = JAM_FLOOR_ETA_R, in the
    internal rate unit (where η₀ = 1/(6π) and the internal stress is σ/(6π): the solvent's rate is σ)."""
    return float(scene.sigma) / JAM_FLOOR_ETA_R if scene.sigma is not None else 0.0


def check_jam(jam_ratio: float, jam_strain: float) -> tuple[float, float]:
    r, w = float(jam_ratio), float(jam_strain)
    if not (math.isfinite(r) and 0.0 <= r < 1.0):
        raise ValueError(f"jam_ratio must be in [0, 1) (0 disables jamming detection), got {jam_ratio}")
    if not (math.isfinite(w) and w > 0):
        raise ValueError(f"jam_strain must be > 0 (strain window at the running shear rate), got {jam_strain}")
    return r, w


class _Progress:
    """Progress of one run on ``stream`` (None: silent). On a terminal one bar redrawn with ``\r``;
    otherwise (a log file, a pipe, a notebook's captured stderr) a plain line every ``every`` seconds
    and at the end. Rates and the time left are measured from the end of the first chunk on, so the
    compilation inside it does not inflate the estimate."""

    def __init__(self, stream, target: float, every: float = 30.0):
        self.stream, self.target, self.every = stream, float(target), float(every)
        self.tty = bool(stream is not None and getattr(stream, "isatty", lambda: False)())
        self.first: tuple[float, float, int] | None = None  # (time, strain, steps) after the first chunk
        self.last_line = -math.inf

    def update(self, done: float, eta_r: float, steps: int, final: bool = False):
        if self.stream is None:
            return
        now = time.perf_counter()
        if self.first is None:
            self.first = (now, done, steps)
        t1, s1, n1 = self.first
        dt = now - t1
        sps = (steps - n1) / dt if dt > 0 else float("nan")
        rate = (done - s1) / dt if dt > 0 else float("nan")
        left = max(self.target - done, 0.0) / rate if rate == rate and rate > 0 else float("nan")
        frac = min(done / self.target, 1.0) if self.target > 0 else 1.0
        eta_text = f"{left:.0f} s left" if left == left else "time left: after the first chunks"
        sps_text = f"{sps:.1f} steps/s" if sps == sps else "first chunk (compiling)"
        if self.tty:
            bar = "#" * int(30 * frac)
            self.stream.write(f"\r[{bar:<30}] strain {done:.3f}/{self.target:.3f}  eta_r {eta_r:9.2f}  "
                              f"{sps_text:>16}  {eta_text:<20}")
        elif final or now - self.last_line >= self.every:
            self.stream.write(f"strain {done:.3f}/{self.target:.3f} ({100 * frac:.0f} %)  eta_r {eta_r:.4g}  "
                              f"{sps_text}  {eta_text}\n")
            self.last_line = now
        self.stream.flush()

    def close(self):
        if self.stream is not None and self.tty:
            self.stream.write("\n")


class _StepFailure(Exception):
    def __init__(self, msg: str, log: list):
        super().__init__(msg)
        self.log = log




def _failure_reason(err: ErrorCode, rec, overlap_abort: float) -> str:
    """Why a chunk is not acceptable ('' if it is): CG non-convergence, a non-finite state, or an overlap
    blow-up (some step's overlap / smaller radius above ``overlap_abort``)."""
    why = []
    if err & ErrorCode.CG_NOT_CONVERGED:
        why.append("CG did not converge")
    if err & ErrorCode.NONFINITE:
        why.append("non-finite state")
    ov = np.asarray(rec.max_overlap)
    peak = float(np.nanmax(ov)) if ov.size and np.any(np.isfinite(ov)) else float("nan")
    if peak == peak and peak > overlap_abort:
        why.append(f"overlap blow-up ({peak:.3g} of the smaller radius > overlap_abort {overlap_abort:g})")
    return ", ".join(why)


def _advance(model, spec, start, params, chunk, overlap_abort):
    """One chunk from ``start``; neighbour overflow grows the list and repeats the chunk, a failed chunk
    (:func:`_failure_reason`) is repeated from ``start`` with half the step (and twice the CG iterations)
    up to ``MAX_RETRIES`` times. The retried chunk alone uses the smaller step: the next chunk starts again
    with the scene's settings (deterministic, so a resumed run repeats the same retries).
    Returns ``(state, records, model, spec, retries)`` or raises :class:`_StepFailure`."""
    p, m = params, model
    log = []
    while True:
        state1, rec = run_chunk(m, start, p, chunk)
        err = ErrorCode(int(state1.errors))
        if err & ErrorCode.PAIR_OVERFLOW:
            spec, start = grow_for_overflow(spec, start)
            model, m = replace(model, spec=spec), replace(m, spec=spec)
            continue
        why = _failure_reason(err, rec, overlap_abort)
        if not why:
            return state1, rec, model, spec, log
        entry = {"step": int(start.step), "strain": float(start.box.strain), "reason": why,
                 "disp_max": float(p.disp_max) * 0.5}
        if len(log) >= MAX_RETRIES:
            raise _StepFailure(f"step {int(start.step)} (strain {float(start.box.strain):.4f}): {why} after "
                               f"{MAX_RETRIES} retries with the step halved each time (disp_max down to "
                               f"{float(p.disp_max):.2e})", log)
        log.append(entry)
        p = run_file.halve_step(p)
        if err & ErrorCode.CG_NOT_CONVERGED:
            m = replace(m, cg_maxiter=m.cg_maxiter * 2)


WIDE_SIZE_RATIO = 3.0  # above this largest / smallest radius an overlap failure is read as compression (issue 28)


def _blame(scene: Scene, e: _StepFailure) -> str:
    """The parameter to change, when the failure says which."""
    msg = str(e)
    if "overlap blow-up" in msg and scene.sigma is not None:
        r = np.asarray(scene.particle_radii(), float)
        ratio = float(r.max() / r.min())
        if ratio > WIDE_SIZE_RATIO:
            return (f"(size ratio {ratio:.3g}: the springs compress by about force / (k_n ā) whatever the size "
                    f"(kn / sigma = {scene.kn / scene.sigma:.3g}), so the smallest particles (radius {r.min():.3g}) "
                    f"reach half their radius by compression, not by a step-size error: halving the step cannot "
                    f"help. Raise overlap_abort (up to 2, the run's argument) or kn; docs/conventions.md, "
                    f"'Overlaps at wide size ratios')")
        return (f"(kn / sigma = {scene.kn / scene.sigma:.3g}: the contact springs are too soft for this stress; "
                f"raise kn, see docs/stability.md)")
    if "CG did not converge" in msg:
        return f"(cg_rtol = {scene.cg_rtol:g}, delta = {scene.delta:g}: loosen cg_rtol or raise delta)"
    return "(see docs/stability.md)"


def recovery_log(path: Path, key: str = "recoveries") -> list:
    if not path.exists():
        return []
    with h5py.File(path, "r") as f:
        a = f["checkpoint"].attrs if "checkpoint" in f else {}
        return json.loads(a.get(key, "[]"))


def run(
    scene: Scene,
    strain: float,
    out,
    *,
    snapshot_interval: float = 0.1,
    checkpoint_interval: float = 60.0,
    chunk: int = 100,
    transient: float | None = None,
    resume: bool = True,
    progress: bool | None = None,
    overlap_max: float = 0.1,
    overlap_abort: float | None = None,
    jam_ratio: float = 1e-4,
    jam_strain: float = 0.05,
    initial=None,
) -> RunResult:
    """Simulate ``scene`` up to accumulated ``strain`` and write the HDF5 file ``out``.

    ``snapshot_interval``: strain between snapshots (taken at the first chunk end
    past each mark); ``checkpoint_interval``: wall-clock seconds between atomic
    checkpoints; ``chunk``: steps between host checks (errors, snapshots, checkpoints); ``transient``: strain
    discarded before averaging η_r (default: the first half). With ``resume``
    an existing file of the same scene continues from its checkpoint. ``overlap_max``: the
    overlap / smaller radius above which an excursion is reported (a warning when it starts and
    when it ends; it does not change the dynamics).

    Failed steps: a chunk with a non-finite state, CG non-convergence or an overlap above ``overlap_abort``
    (default max(0.5, ``overlap_max``)) × the smaller radius is repeated from the last good state with half the step (a ``RuntimeWarning`` says
    so; every recovery is logged in the file's ``/checkpoint`` attribute ``recoveries``). After
    ``MAX_RETRIES`` = 4 halvings the run writes the last good state (outcome ``"failed"``, the reason in
    attribute ``failure``) and raises :class:`SimulationError` naming the parameter to change.
    A chunk that overflows the neighbour list's capacity is repeated with a larger list (no pair is
    dropped); each growth is logged in the ``/checkpoint`` attribute ``capacity_growth``.

    Shear jamming (stress control): when γ̇ stays below ``jam_ratio`` × its running value for the time
    in which the flowing system would shear by ``jam_strain``, the run stops with
    ``outcome="jammed"`` (recorded in the file; a resumed jammed file returns at once) and a
    ``RuntimeWarning`` naming the strain and φ. ``jam_ratio=0`` disables the check.

    ``initial = (positions (N, 2), lx, ly)``: start a new file from this configuration instead of a random
    packing (e.g. another code's initial state; its φ must equal ``scene.phi`` to 1e-6). Ignored on resume.

    One writer per file: a second process started on the same ``out`` is refused
    (:class:`jaxsusp.lock.OutputLockedError`); a lock left by a dead process is taken over.
    """
    if not isinstance(scene, Scene):
        raise ValueError("scene must be a jaxsusp.Scene")
    from .lock import output_lock

    path = prepare_output(out)
    with output_lock(path):
        return _run_locked(scene, strain, path, snapshot_interval=snapshot_interval,
                           checkpoint_interval=checkpoint_interval, chunk=chunk, transient=transient, resume=resume,
                           progress=progress, overlap_max=overlap_max, overlap_abort=overlap_abort, jam_ratio=jam_ratio, jam_strain=jam_strain,
                           initial=initial)


def _run_locked(scene, strain, out, *, snapshot_interval, checkpoint_interval, chunk, transient, resume, progress,
                overlap_max, overlap_abort, jam_ratio, jam_strain, initial) -> RunResult:
    strain = float(strain)
    if not (math.isfinite(strain) and strain > 0):
        raise ValueError(f"strain must be > 0, got {strain}")
    if chunk < 1:
        raise ValueError(f"chunk must be >= 1, got {chunk}")
    overlap_max = check_overlap_max(overlap_max)
    overlap_abort = max(0.5, overlap_max) if overlap_abort is None else float(overlap_abort)
    if not (math.isfinite(overlap_abort) and overlap_max <= overlap_abort <= 2.0):
        raise ValueError(f"overlap_abort must be in [overlap_max, 2] (overlap / smaller radius), got {overlap_abort}")
    jam_ratio, jam_strain = check_jam(jam_ratio, jam_strain)
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    stream = sys.stderr if (progress if progress is not None else sys.stderr.isatty()) else None
    dtype = jnp.float64 if scene.precision == "float64" else jnp.float32
    t0 = time.perf_counter()

    state, spec, next_snap = init_member(scene, path, resume, dtype, initial)
    model, params = scene.dynamics(spec)
    params = jax.tree.map(lambda v: jnp.asarray(v, dtype), params._replace(overlap_max=overlap_max))
    watch = OverlapWatch(overlap_max, hint=overlap_hint(scene))
    jam_ref = None
    if resume and path.exists():
        outcome, jammed_at = run_file.outcome(path)
        if outcome == "jammed":
            _warn(f"{path}: this run jammed at strain {jammed_at:.4f} (phi = {scene.phi}); not advanced")
            return summarise(path, transient, t0)
        with h5py.File(path, "r") as f:
            jam_ref = f["checkpoint"].attrs.get("jam_ref_rate")
    jam = JamWatch(jam_ratio if scene.sigma is not None else 0.0, jam_strain, jam_ref, floor=jam_floor(scene))

    rows: list = []
    snaps: list = []
    if not path.exists():
        snaps.append(snapshot_record(model, params, state))
        next_snap = snapshot_interval
        write_atomic(path, scene, rows, snaps, state, spec, {"next_snapshot": next_snap})
        snaps = []
    last_ckpt = time.perf_counter()
    steps_done = 0
    eta_show = float("nan")
    bar = _Progress(stream, strain)
    recoveries = recovery_log(path) if resume else []
    growth = recovery_log(path, "capacity_growth") if resume else []
    while float(state.box.strain) < strain:
        start = state
        capacity = spec.capacity
        try:
            state1, rec, model, spec, retried = _advance(model, spec, start, params, chunk, overlap_abort)
        except _StepFailure as e:
            meta = {"next_snapshot": next_snap, "jam_ref_rate": jam.ref, "outcome": "failed",
                    "failure": str(e), "recoveries": json.dumps(recoveries + e.log),
                    "capacity_growth": json.dumps(growth)}
            write_atomic(path, scene, rows, snaps, start, spec, meta)
            raise SimulationError(f"{path}: {e} {_blame(scene, e)}; the file holds every step up to strain "
                                  f"{float(start.box.strain):.4f} (outcome 'failed')") from None
        if spec.capacity != capacity:  # the chunk overflowed the pair list: grown and repeated, none dropped
            growth.append({"step": int(start.step), "strain": float(start.box.strain), "capacity_from": capacity,
                           "capacity_to": spec.capacity})
        if retried:
            recoveries.extend(retried)
            for r in retried:
                _warn(f"step {r['step']} (strain {r['strain']:.4f}): {r['reason']}; recovered by retrying "
                      f"the chunk from the last good state with disp_max {r['disp_max']:.2e}")
        err = ErrorCode(int(state1.errors))
        over = bool(err & ErrorCode.OVERLAP_TOO_LARGE)
        watch.update(over, float(state1.box.strain), float(np.max(rec.max_overlap)))
        if over:
            state1 = state1._replace(errors=state1.errors & ~jnp.uint32(ErrorCode.OVERLAP_TOO_LARGE))
        state = state1
        rows.append(jax.tree.map(np.asarray, rec))
        steps_done += chunk
        if float(state.box.strain) >= next_snap:
            snaps.append(snapshot_record(model, params, state))
            while next_snap <= float(state.box.strain):
                next_snap += snapshot_interval
        eta_show = float(np.mean(rec.eta_r))
        bar.update(float(state.box.strain), eta_show, steps_done)
        jammed = jam.update(np.asarray(rec.shear_rate), np.asarray(rec.dt), float(state.box.strain))
        done = jammed or float(state.box.strain) >= strain
        if done or time.perf_counter() - last_ckpt >= checkpoint_interval:
            meta = {"next_snapshot": next_snap, "jam_ref_rate": jam.ref, "recoveries": json.dumps(recoveries),
                    "capacity_growth": json.dumps(growth)}
            if jammed:
                meta.update(outcome="jammed", jammed_strain=float(state.box.strain))
            write_atomic(path, scene, rows, snaps, state, spec, meta)
            rows, snaps = [], []
            last_ckpt = time.perf_counter()
        if jammed:
            _warn(f"{path}: shear jammed at strain {float(state.box.strain):.4f} (phi = {scene.phi}, "
                  f"sigma = {scene.sigma}): {jam.reason}; run stopped, outcome 'jammed' recorded")
            break
    bar.update(float(state.box.strain), eta_show, steps_done, final=True)
    bar.close()
    return summarise(path, transient, t0)
