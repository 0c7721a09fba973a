"""Tangent dynamics: derivatives of windowed rheology with respect to the model's parameters.

A window is ``n_steps`` steps of the JAX step from a given state. Along it the derivative of the state
with respect to a few parameters θ (μ, k_n, σ, ...) is carried step by step in forward mode: one jitted
function maps (state, T) → (state', T'), with T = ∂state/∂θ (positions, angles, box strain, time and
the contact stretches, one column per parameter), and is driven by a host loop, so the compile time
does not depend on the window length. Several windows run as one ``vmap``-ed ensemble; the neighbour
list is rebuilt where a member's list is stale, the stretch tangents carried over by the same pair
remapping as the stretches (:func:`jaxsusp.contact.remap_history`). On a CPU the windows run one after the
other through the same compiled single-window step instead (vmap on XLA:CPU costs more than the loop:
:func:`default_strategy`).

What is differentiated (the rule): the pathwise derivative of the window, with the number of steps
fixed. The step is a continuous, piecewise smooth function of state and parameters — contact creation
and loss (springs vanish continuously at h = 0), Coulomb switching (the projection onto the cone is
continuous), the time-step rule (a minimum of smooth bounds) and the periodic / Lees-Edwards wrap
(a jump of a whole period, whose tangent is carried exactly) — and its derivative is taken on the
branch each step is on: the parameters' effect on *when* a contact forms or starts sliding enters
only through the continuous motion, which is the exact derivative wherever the branch does not change
between θ and θ + dθ (almost everywhere). Neighbour rebuilds are bookkeeping (no force changes).
The CG solves are differentiated implicitly (``lax.custom_linear_solve``): the derivative of the
converged solution, not of the iterations. Contact counts (Z, sliding fractions) are piecewise
constant: their pathwise derivative is zero, so they are refused as observables.

For a chaotic steady state the tangent grows like e^{λγ} (λ: the largest Lyapunov exponent per unit
strain, measured here from the tangent norms); the derivative of a *steady* mean is then estimated by
averaging the window derivatives over independent windows (ensemble sensitivity): biased by the
window's finite length, with a variance growing like e^{2λγ} — choose the window by measurement
(RESULTS.md, "Derivatives of steady rheology").

:func:`window_derivatives` is the core (states in, per-window derivatives out); :func:`sensitivity`
applies it to the steady snapshots of a run file. Derivatives need ``engine="jax"`` in float64: the
host engine (:mod:`jaxsusp.host_step`) is compiled host code without derivatives.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path

import h5py
import jax
import jax.numpy as jnp
import numpy as np

from .caches import register as register_cache
from . import neighbours as nb
from .contact import SLIDING, remap_history
from .dynamics import make_advance
from .state import ETA0, DynamicsModel, DynamicsParams, ErrorCode, SimState, flag_overflow, init_state, refresh, stack_trees
from .lees_edwards import Box

__all__ = ["PARAMETERS", "OBSERVABLES", "SLIDING_MARGIN", "WindowDerivatives", "Sensitivity", "window_derivatives",
           "window_starts", "window_start", "default_strategy", "sensitivity", "SteadyRun", "read_steady",
           "check_derivable"]

# name → (where in DynamicsParams, internal units per user unit): the user's units are the Scene's
# (sigma in sigma_0 = paper units, internal = sigma / 6π; the others as in Scene / ForceParams)
_SIGMA0_FACTOR = 6.0 * math.pi
PARAMETERS = {
    "mu": (("force", "mu"), 1.0),
    "kn": (("force", "kn"), 1.0),
    "kt_ratio": (("force", "kt_ratio"), 1.0),
    "tau_n": (("force", "tau_n"), 1.0),
    "delta": (("force", "delta"), 1.0),
    "debye_length": (("force", "lam"), 1.0),
    "F0": (("force", "F0"), 1.0),  # the repulsion amplitude (the force unit: 1 in every Scene)
    "sigma": (("sigma",), 1.0 / _SIGMA0_FACTOR),
    "shear_rate": (("shear_rate",), 1.0),
}
_ALIASES = {"repulsion": "F0", "lam": "debye_length"}

# observable → description; all are ratios of time-weighted window sums (the runner's steady rule)
OBSERVABLES = {
    "eta_r": "sigma_xy / (eta0 <shear rate>), time-weighted over the window (the runner's steady eta_r)",
    "n1": "time-weighted mean N1 = sigma_xx - sigma_yy in sigma_0 units (the Scene's sigma units)",
    "n2": "time-weighted mean N2 = sigma_yy - sigma_zz in sigma_0 units",
    "eta_contact": "contact-spring share of eta_r: <sigma_contact_xy> / (eta0 <shear rate>)",
}
# a sliding contact restarts this far (relative) outside the Coulomb cone: see window_start
SLIDING_MARGIN = 1e-3
_PIECEWISE_CONSTANT = ("z", "n_contacts", "n_sliding", "n_nonsliding", "z_frictional")


def _canonical(name: str) -> str:
    name = _ALIASES.get(name, name)
    if name not in PARAMETERS:
        raise ValueError(f"wrt: unknown parameter {name!r}; allowed: {', '.join(list(PARAMETERS) + list(_ALIASES))}")
    return name


def _check_observable(observable: str) -> str:
    if observable in _PIECEWISE_CONSTANT:
        raise ValueError(
            f"observable {observable!r} is a contact count: piecewise constant along a trajectory, so its pathwise "
            f"derivative is zero almost everywhere and says nothing about d<{observable}>/dtheta; difference two runs "
            f"(finite differences) instead. Differentiable observables: {', '.join(OBSERVABLES)}")
    if observable not in OBSERVABLES:
        raise ValueError(f"observable must be one of {', '.join(OBSERVABLES)}, got {observable!r}")
    return observable


def _get(params: DynamicsParams, where):
    return getattr(params.force, where[1]) if where[0] == "force" else getattr(params, where[0])


def with_parameters(params: DynamicsParams, names: tuple, theta):
    """``params`` with the internal values of ``names`` replaced by ``theta`` (internal units)."""
    force = params.force
    top = {}
    for k, name in enumerate(names):
        where = PARAMETERS[name][0]
        if where[0] == "force":
            force = force._replace(**{where[1]: theta[k]})
        else:
            top[where[0]] = theta[k]
    return params._replace(force=force, **top)


# -- the differentiable part of the state -----------------------------------------------------------


def _diff(s: SimState):
    """The state's leaves that carry a tangent (the warm starts of the CG do not: the solves are implicit)."""
    return {"positions": s.positions, "angles": s.angles, "strain": s.box.strain, "time": s.time, "stretch": s.stretch}


def _shifted(s: SimState, t, d):
    """``s`` with its differentiable leaves moved by T·d (d = θ − θ₀ = 0 in value: only the tangent counts)."""
    dx = {k: v + jnp.tensordot(t[k], d, axes=1) for k, v in _diff(s).items()}
    return s._replace(positions=dx["positions"], angles=dx["angles"], box=s.box._replace(strain=dx["strain"]),
                      time=dx["time"], stretch=dx["stretch"])


def _record(rec):
    return {"sigma_xy": rec.sigma_xy, "sigma_contact_xy": rec.sigma_contact_xy, "n1": rec.n1, "n2": rec.n2,
            "shear_rate": rec.shear_rate, "dt": rec.dt}


def _select(mask, a, b):
    return jax.tree.map(lambda x, y: jnp.where(mask.reshape(mask.shape + (1,) * (x.ndim - 1)), x, y), a, b)


def _make_tangent_step(model: DynamicsModel, names: tuple):
    """``step(states, T, params, theta0) -> (states', T', rec, rec_tangent)`` over a batch of windows."""
    advance = make_advance(model)
    spec = model.spec

    def one(state, t, params, theta0):
        def g(theta):
            new, rec, stale = advance(_shifted(state, t, theta - theta0), with_parameters(params, names, theta))
            return (_diff(new), _record(rec)), (new, rec, stale)

        def push(v):  # one tangent direction; jacfwd would insist the aux (CG info) is unbatched
            out, t_out, aux = jax.jvp(g, (theta0,), (v,), has_aux=True)
            return out, t_out, aux

        eye = jnp.eye(theta0.shape[0], dtype=theta0.dtype)
        _, (t_new, t_rec), (new, rec, stale) = jax.vmap(push, out_axes=(0, -1, 0))(eye)
        first = partial(jax.tree.map, lambda x: x[0])
        new, rec, stale = first(new), first(rec), first(stale)
        return new, t_new, rec, t_rec, stale

    def step(states, t, params, theta0):
        new, t_new, rec, t_rec, stale = jax.vmap(one, in_axes=(0, 0, None, None))(states, t, params, theta0)
        refresh_all = jax.vmap(partial(refresh, spec))

        def rebuilt(args):
            s, tn = args
            r = refresh_all(s)
            tr = dict(tn, stretch=jax.vmap(remap_history)(s.nlist, r.nlist, tn["stretch"]))
            return _select(stale, r, s), _select(stale, tr, tn)

        new, t_new = jax.lax.cond(jnp.any(stale), rebuilt, lambda a: a, (new, t_new))
        new, rec = jax.vmap(flag_overflow)(new, rec)
        return new, t_new, rec, t_rec

    return jax.jit(step)


_steps: dict = register_cache({})


def _compiled(model: DynamicsModel, names: tuple, states, t, params, theta0):
    """The tangent step compiled for these shapes (cached: a second window of the same model and batch
    reuses it; ``compile_s`` is then ~0)."""
    key = (model, names, states.positions.shape, theta0.shape)  # theta0: k directions (names may be empty)
    if key not in _steps:
        _steps[key] = _make_tangent_step(model, names).lower(states, t, params, theta0).compile()
    return _steps[key]


@dataclass(frozen=True)
class WindowDerivatives:
    """Per-window results of :func:`window_derivatives` (user units: the Scene's).

    ``value`` (W,): the observable over each window; ``derivative`` (W, K): its derivative with respect to
    ``names``; ``strain`` (W,): each window's strain; ``log_growth`` (W, K, n_steps): log of the position
    tangent's norm after each step (its slope in strain is the tangent's growth rate, the Lyapunov exponent
    where the window is long); ``strain_series`` (W, n_steps) the strain travelled after each step;
    ``compile_s`` / ``run_s``: wall seconds to compile the tangent step and to run the window;
    ``discard``: the fraction of each window left out of ``value`` / ``derivative`` (:meth:`late` gives
    any other from the kept per-step records).
    """

    names: tuple
    observable: str
    value: np.ndarray
    derivative: np.ndarray
    strain: np.ndarray
    log_growth: np.ndarray
    strain_series: np.ndarray
    n_steps: int
    n_sliding: np.ndarray
    compile_s: float
    run_s: float
    discard: float = 0.0
    max_overlap: np.ndarray | None = None  # (W,) the largest overlap / smaller radius in each window
    records: dict | None = None
    tangent_records: dict | None = None

    def late(self, discard: float):
        """``(value, derivative)`` per window (W,), (W, K) of the observable over the last ``1 − discard``
        of each window's steps, the tangent integrated from the window's start: the linear response to a
        change of θ made at the start, read after ``discard`` of the window. Its mean converges to the
        steady derivative as the relaxation decays (exponentially in the window), where the whole-window
        mean (``discard = 0``) carries a bias falling only as 1 / window."""
        if self.records is None:
            raise ValueError("these WindowDerivatives kept no per-step records")
        first = _first_step(discard, self.n_steps)
        value, deriv = _observable(self.observable, self.records, self.tangent_records, first)
        scale = np.array([PARAMETERS[n][1] for n in self.names])
        return value, deriv * scale[None, :]

    def lyapunov(self, skip: float = 0.5):
        """Growth rate per unit strain of the position tangent: the slope of log|T| against strain over the
        last ``1 − skip`` of each window, per window and parameter (W, K)."""
        w, k, n = self.log_growth.shape
        lo = int(skip * n)
        out = np.full((w, k), np.nan)
        for a in range(w):
            x = self.strain_series[a, lo:]
            for b in range(k):
                y = self.log_growth[a, b, lo:]
                ok = np.isfinite(y)
                if ok.sum() >= 3 and np.ptp(x[ok]) > 0:
                    out[a, b] = np.polyfit(x[ok], y[ok], 1)[0]
        return out


def _observable(observable, rec, t_rec, first: int = 0):
    """Window observable and its tangent from stacked per-step records (W, S) and tangents (W, S, K), over
    the steps ``first:`` (the tangents themselves integrated from the window's start)."""
    rec = {key: v[:, first:] for key, v in rec.items()}
    t_rec = {key: v[:, first:] for key, v in t_rec.items()}
    dt, gd = rec["dt"], rec["shear_rate"]
    tdt, tgd = t_rec["dt"], t_rec["shear_rate"]
    if observable in ("eta_r", "eta_contact"):
        key = "sigma_xy" if observable == "eta_r" else "sigma_contact_xy"
        num = np.sum(rec[key] * dt, axis=1)
        tnum = np.sum(t_rec[key] * dt[..., None] + rec[key][..., None] * tdt, axis=1)
        den = np.sum(gd * dt, axis=1) * ETA0
        tden = np.sum(tgd * dt[..., None] + gd[..., None] * tdt, axis=1) * ETA0
    else:  # n1, n2: time means, paper stress units
        num = np.sum(rec[observable] * dt, axis=1) * _SIGMA0_FACTOR
        tnum = np.sum(t_rec[observable] * dt[..., None] + rec[observable][..., None] * tdt, axis=1) * _SIGMA0_FACTOR
        den = np.sum(dt, axis=1)
        tden = np.sum(tdt, axis=1)
    value = num / den
    deriv = (tnum - value[:, None] * tden) / den[:, None]
    return value, deriv


def _first_step(discard, n_steps: int) -> int:
    discard = float(discard)
    if not (0.0 <= discard < 1.0):
        raise ValueError(f"discard must be a fraction of the window in [0, 1), got {discard}")
    return min(int(math.floor(discard * n_steps)), n_steps - 1)


OVERLAP_ABORT = 0.5  # the runner's default overlap_abort: overlap / smaller radius at which a step fails


def _check_errors(errors, max_overlaps, overlap_abort):
    """A window fails on CG non-convergence, a non-finite state or an overlap above ``overlap_abort`` of the
    smaller radius (where a run's chunk would be retried and, persisting, fail: :func:`jaxsusp.runner.run`),
    and on a pair-list overflow (which a run grows and repeats; a window's list is fixed). The step's own
    OVERLAP_TOO_LARGE flag (set at the DynamicsParams' overlap_max, the runner's *warning* level 0.1) is not
    a failure, as in the runner."""
    bad = int(np.bitwise_or.reduce(np.asarray(errors).ravel())) & ~int(ErrorCode.OVERLAP_TOO_LARGE)
    ov = np.asarray(max_overlaps, float)
    peak = float(np.nanmax(ov)) if ov.size and np.any(np.isfinite(ov)) else float("nan")
    if bad or peak > overlap_abort:
        what = [repr(ErrorCode(bad))] if bad else []
        if peak > overlap_abort:
            what.append(f"an overlap of {peak:.3g} of the smaller radius > overlap_abort {overlap_abort:g}")
        raise RuntimeError(f"a derivative window failed: {', '.join(what)} (CG not converged, non-finite state, "
                           f"pair-list overflow or an overlap blow-up); the derivative of a failed window is not "
                           f"returned")


def _run_windows(step, states, k, params, theta0, n_steps, chunk, overlap_abort=OVERLAP_ABORT):
    """Drive the compiled tangent step over ``n_steps`` for one batch of windows; per-step host records."""
    t = jax.tree.map(lambda v: jnp.zeros(v.shape + (k,), v.dtype), _diff(states))
    recs, t_recs, growth, strain, n_sl, ovl = [], [], [], [], [], []
    done = 0
    while done < n_steps:
        m = min(chunk, n_steps - done)
        chunk_recs = []
        for _ in range(m):
            states, t, rec, t_rec = step(states, t, params, theta0)
            norm = jnp.sqrt(jnp.sum(t["positions"] ** 2, axis=(1, 2)))  # (W, K)
            chunk_recs.append((_record(rec), t_rec, jnp.log(norm), states.box.strain, rec.n_sliding, rec.errors,
                               rec.max_overlap))
        host = jax.device_get(chunk_recs)
        _check_errors([c[5] for c in host], [c[6] for c in host], overlap_abort)
        for r, tr, g, s, ns, _, ov in host:
            recs.append(r)
            t_recs.append(tr)
            growth.append(g)
            strain.append(s)
            n_sl.append(ns)
            ovl.append(ov)
        done += m
    return recs, t_recs, growth, strain, n_sl, ovl


def default_strategy() -> str:
    """``"sequential"`` on a CPU (one window at a time: at N = 200 two vmapped windows cost 4.2 × one,
    BENCHMARKS.md "Derivatives"), ``"vmap"`` on an accelerator (the windows as one batched program)."""
    return "sequential" if jax.default_backend() == "cpu" else "vmap"


def check_derivable(model: DynamicsModel, dtype=None) -> None:
    """Raise a ValueError unless ``model`` (and states of ``dtype``, when given) can carry tangents: the JAX
    engine with a JAX CG, in float64 (the checks every tangent computation here and in
    :mod:`jaxsusp.lyapunov` makes)."""
    if model.engine != "jax":
        raise ValueError("derivatives need engine='jax': the host engine (engine='host') is compiled host code "
                         "without derivatives; build the model with engine='jax' (the same physics, "
                         "tests/test_host_step.py)")
    if model.solver == "numba":
        raise ValueError("derivatives need a JAX CG: solver='sequential' or 'fused', not 'numba'")
    if dtype is not None and dtype != jnp.float64:
        raise ValueError("derivatives are computed in float64 (the reference precision): give float64 states "
                         "(jax_enable_x64)")


def window_derivatives(model: DynamicsModel, params: DynamicsParams, states: SimState, wrt, n_steps: int, *,
                       observable: str = "eta_r", chunk: int = 50, strategy: str = "auto",
                       discard: float = 0.0, overlap_abort: float = OVERLAP_ABORT) -> WindowDerivatives:
    """Derivatives of ``observable`` over ``n_steps``-step windows started from ``states`` (a batch: leading
    axis W) with respect to the parameters ``wrt`` (names of :data:`PARAMETERS`), in the Scene's units.

    The start states are held fixed (their tangent is zero); the result is the exact derivative of each
    deterministic window (the rule in the module docstring) — compare it with a central finite difference
    of the same window (tests/test_tangent.py). ``strategy``: ``"vmap"`` (the windows as one batched
    program), ``"sequential"`` (one compiled single-window program, the windows one after the other) or
    ``"auto"`` (:func:`default_strategy`). ``discard``: the fraction of each window's steps left out of the
    mean (the tangent still integrated from the start; :meth:`WindowDerivatives.late`). ``overlap_abort``:
    the overlap / smaller radius at which a window fails, as a run's chunk does (default the runner's 0.5);
    ``max_overlap`` of the result says how close each window came.
    """
    check_derivable(model)
    names = tuple(_canonical(n) for n in ([wrt] if isinstance(wrt, str) else list(wrt)))
    if len(set(names)) != len(names):
        raise ValueError(f"wrt names a parameter twice: {names}")
    if "sigma" in names and model.control != "stress":
        raise ValueError("wrt='sigma' needs stress control (the Scene's sigma); under rate control use 'shear_rate'")
    if "shear_rate" in names and model.control != "rate":
        raise ValueError("wrt='shear_rate' needs rate control (the Scene's shear_rate); under stress control use 'sigma'")
    observable = _check_observable(observable)
    check_derivable(model, states.positions.dtype)
    n_steps = int(n_steps)
    if n_steps < 1:
        raise ValueError(f"n_steps must be >= 1, got {n_steps}")
    first = _first_step(discard, n_steps)
    w = states.positions.shape[0]
    k = len(names)
    if strategy == "auto":
        strategy = default_strategy()
    if strategy not in ("vmap", "sequential"):
        raise ValueError(f"strategy must be 'auto', 'vmap' or 'sequential', got {strategy!r}")
    params = jax.tree.map(lambda v: jnp.asarray(v, jnp.float64), params)
    theta0 = jnp.stack([jnp.asarray(_get(params, PARAMETERS[n][0]), jnp.float64) for n in names])
    batches = [states] if strategy == "vmap" else [jax.tree.map(lambda x: x[i:i + 1], states) for i in range(w)]
    t0 = time.perf_counter()
    t = jax.tree.map(lambda v: jnp.zeros(v.shape + (k,), v.dtype), _diff(batches[0]))  # the start: T = 0
    step = _compiled(model, names, batches[0], t, params, theta0)
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    parts = [_run_windows(step, b, k, params, theta0, n_steps, chunk, float(overlap_abort)) for b in batches]
    run_s = time.perf_counter() - t0
    # per batch: lists over steps; concatenate the batches along the window axis
    recs = [{key: np.concatenate([p[0][i][key] for p in parts], axis=0) for key in parts[0][0][i]}
            for i in range(n_steps)]
    t_recs = [{key: np.concatenate([p[1][i][key] for p in parts], axis=0) for key in parts[0][1][i]}
              for i in range(n_steps)]
    growth = [np.concatenate([p[2][i] for p in parts], axis=0) for i in range(n_steps)]
    strain = [np.concatenate([p[3][i] for p in parts], axis=0) for i in range(n_steps)]
    n_sl = [np.concatenate([p[4][i] for p in parts], axis=0) for i in range(n_steps)]
    ovl = [np.concatenate([np.atleast_1d(p[5][i]) for p in parts], axis=0) for i in range(n_steps)]
    strain0 = np.asarray(states.box.strain)
    rec = {key: np.stack([r[key] for r in recs], axis=1) for key in recs[0]}  # (W, S)
    t_rec = {key: np.stack([r[key] for r in t_recs], axis=1) for key in t_recs[0]}  # (W, S, K)
    value, deriv = _observable(observable, rec, t_rec, first)
    scale = np.array([PARAMETERS[n][1] for n in names])  # d/d(user) = d/d(internal) · d(internal)/d(user)
    strain_series = np.stack(strain, axis=1) - strain0[:, None]
    return WindowDerivatives(
        names=names, observable=observable, value=value, derivative=deriv * scale[None, :],
        strain=strain_series[:, -1], log_growth=np.stack(growth, axis=-1),
        strain_series=strain_series, n_steps=n_steps, n_sliding=np.stack(n_sl, axis=1), compile_s=compile_s,
        run_s=run_s, discard=float(discard), records=rec, tangent_records=t_rec,
        max_overlap=np.max(np.stack(ovl, axis=1), axis=1),
    )


# -- window starts from a run file ------------------------------------------------------------------


_build = jax.jit(nb.build, static_argnums=0)  # one compile per spec (a fresh partial per call recompiled: 3 s each)


def window_start(scene, spec: nb.NeighbourSpec, snapshot: h5py.Group) -> SimState:
    """The full state at a stored snapshot: positions, angles and box as stored, the neighbour list rebuilt,
    and the contact stretches recovered from the stored tangential forces: s = F_t / K_t for sticking
    contacts (exact); for sliding ones s = (1 + :data:`SLIDING_MARGIN`) F_t / K_t, just outside the Coulomb
    cone, where the raw stretch of a sliding contact lies — the projection gives the stored force back, so
    the forces and the trajectory are the same, and the state is off the cone's kink for parameter
    perturbations below the margin (a start exactly on the cone would make a central difference straddle
    the sliding / sticking switch at the first step). The CG warm starts are zero (the solves converge to
    the same tolerance)."""
    positions = np.asarray(snapshot["positions"][()], np.float64)
    radii = np.asarray(snapshot["radii"][()], np.float64)
    lx, ly, strain = (float(v) for v in snapshot["box"][()])
    box = Box(jnp.asarray(lx), jnp.asarray(ly), jnp.asarray(strain))
    nlist = _build(spec, jnp.asarray(positions), jnp.asarray(radii), box)
    if bool(nlist.overflow):
        raise RuntimeError("the pair list overflowed rebuilding a snapshot's neighbours: the run's capacity is too "
                           "small for this configuration")
    state = init_state(jnp.asarray(positions), jnp.asarray(radii), box, spec, nlist)
    state = state._replace(angles=jnp.asarray(snapshot["angles"][()], jnp.float64))
    ci = np.asarray(snapshot["contacts/i"][()], np.int64)
    cj = np.asarray(snapshot["contacts/j"][()], np.int64)
    f_t = np.asarray(snapshot["contacts/f_t"][()], np.float64)
    if ci.size and scene.force_model().friction:
        n = positions.shape[0]
        li, lj = np.asarray(nlist.i, np.int64), np.asarray(nlist.j, np.int64)
        key = li * (n + 1) + lj
        order = np.argsort(key)
        pos = np.searchsorted(key[order], ci * (n + 1) + cj)
        pos = np.clip(pos, 0, key.size - 1)
        slot = order[pos]
        if not np.all(key[slot] == ci * (n + 1) + cj):
            raise RuntimeError("a stored contact is not in the rebuilt pair list (snapshot and scene disagree)")
        a_mean = 0.5 * (radii[ci] + radii[cj])
        k_n = scene.kn * (a_mean if scene.spring_scaling == "lfdem" else 1.0 / a_mean)
        stretch = np.zeros(spec.capacity)
        s = f_t / (scene.kt_ratio * k_n)
        sliding = np.asarray(snapshot["contacts/state"][()]) == SLIDING
        stretch[slot] = np.where(sliding, s * (1.0 + SLIDING_MARGIN), s)
        state = state._replace(stretch=jnp.asarray(stretch))
    return state


def window_starts(snap_strain, steady_from: float, window: float, windows: int) -> list[int]:
    """Indices of the snapshots that start :func:`sensitivity`'s windows: of the snapshots at strain ≥
    ``steady_from``, a greedy chain each at least ``window`` after the previous (the windows do not overlap
    in the run's own history), of which ``windows`` evenly spread; a ValueError when the chain is shorter."""
    snap_strain = np.asarray(snap_strain, dtype=float)
    picked: list[int] = []
    for c in np.flatnonzero(snap_strain >= steady_from):
        if not picked or snap_strain[c] >= snap_strain[picked[-1]] + window:
            picked.append(int(c))
    if len(picked) < windows:
        raise ValueError(f"{len(picked)} steady snapshots at least {window:g} strain apart after strain "
                         f"{steady_from:g}, {windows} windows asked: ask fewer or shorter windows, pass a shorter "
                         f"transient, or run longer")
    return [picked[i] for i in np.round(np.linspace(0, len(picked) - 1, windows)).astype(int)]


@dataclass(frozen=True)
class SteadyRun:
    """What a derivative computation reads from a run file (:func:`read_steady`): its ``scene`` and neighbour
    ``spec``, the snapshots' strains ``snap_strain``, the strain ``steady_from`` where the steady part begins
    (after ``transient``), and ``per_step``, the mean strain per step over the steady part (to turn a window
    strain into a step count)."""

    path: Path
    scene: object
    spec: nb.NeighbourSpec
    snap_strain: np.ndarray
    transient: float
    steady_from: float
    per_step: float

    def starts(self, indices) -> list[SimState]:
        """The full states at the snapshots ``indices`` (:func:`window_start`)."""
        with h5py.File(self.path, "r") as f:
            return [window_start(self.scene, self.spec, f[f"snapshots/{int(i):06d}"]) for i in indices]

    def dynamics(self):
        """``(model, params)`` of the run's physics on the JAX engine in float64 (a numba CG becomes the
        sequential JAX CG): the model the tangents need whatever engine wrote the file."""
        sc = self.scene
        jscene = replace(sc, engine="jax", solver="sequential" if sc.solver == "numba" else sc.solver,
                         precision="float64")
        return jscene.dynamics(self.spec)


def read_steady(run_file, transient: float | None = None) -> SteadyRun:
    """Read a run file's scene, neighbour spec and steady strain per step (:class:`SteadyRun`). ``transient``:
    the strain left out at the start (default: the first half of the run's strain, the runner's rule); a
    ValueError naming the file when fewer than 10 steps follow it."""
    from .run_file import check_run_file, read_state
    from .scene import Scene

    path = Path(run_file).expanduser()
    check_run_file(path)
    with h5py.File(path, "r") as f:
        scene = Scene.from_json(f.attrs["scene"])
        _, spec = read_state(f["checkpoint"])
        s = np.asarray(f["rheology/strain"][()])
        gd = np.asarray(f["rheology/shear_rate"][()])
        dt = np.asarray(f["rheology/dt"][()])
        snap_strain = np.asarray(f["snapshots/strain"][()]) if "snapshots/strain" in f else np.zeros(0)
    tr = 0.5 * (s[-1] - s[0]) if transient is None else float(transient)
    steady = s >= s[0] + tr
    if steady.sum() < 10:
        raise ValueError(f"{path}: fewer than 10 steps after the transient ({tr:g} strain): run longer")
    return SteadyRun(path, scene, spec, snap_strain, tr, float(s[0] + tr), float(np.mean(gd[steady] * dt[steady])))


class Sensitivity(Mapping):
    """Result of :func:`sensitivity`: a mapping ``name → (derivative, standard error)`` of the steady mean of
    ``observable``, in the Scene's units. Also: ``value`` / ``value_err`` (the observable's mean over the
    windows and its error), ``windows`` (the per-window :class:`WindowDerivatives`), ``lyapunov`` (the
    tangent's growth rate per unit strain, mean and error over windows and parameters), ``window_strain``,
    ``n_steps``, ``starts`` (the snapshots' strains), ``wall_s`` (wall seconds of the computation)."""

    def __init__(self, windows: WindowDerivatives, starts, wall_s: float):
        self.windows = windows
        self.observable = windows.observable
        self.starts = np.asarray(starts)
        self.n_steps = windows.n_steps
        self.window_strain = float(np.mean(windows.strain))
        w = windows.value.size
        self.value = float(np.mean(windows.value))
        self.value_err = float(np.std(windows.value, ddof=1) / math.sqrt(w)) if w > 1 else float("nan")
        d = windows.derivative
        self._d = {
            n: (float(np.mean(d[:, k])), float(np.std(d[:, k], ddof=1) / math.sqrt(w)) if w > 1 else float("nan"))
            for k, n in enumerate(windows.names)
        }
        lam = windows.lyapunov()
        lam = lam[np.isfinite(lam)]
        self.lyapunov = (float(np.mean(lam)), float(np.std(lam, ddof=1) / math.sqrt(lam.size))) if lam.size > 1 \
            else (float("nan"), float("nan"))
        self.wall_s = wall_s
        self.discard = windows.discard

    def late(self, discard: float) -> dict:
        """``name → (derivative, standard error)`` from the same windows read over their last
        ``1 − discard`` (:meth:`WindowDerivatives.late`): compare two discards to see whether the
        response has settled."""
        _, d = self.windows.late(discard)
        w = d.shape[0]
        return {n: (float(np.mean(d[:, k])), float(np.std(d[:, k], ddof=1) / math.sqrt(w)))
                for k, n in enumerate(self.windows.names)}

    def __getitem__(self, name):
        return self._d[_ALIASES.get(name, name)]

    def __iter__(self):
        return iter(self._d)

    def __len__(self):
        return len(self._d)

    def __repr__(self):
        body = ", ".join(f"{n}: {v:.4g} ± {e:.2g}" for n, (v, e) in self._d.items())
        return (f"Sensitivity(d<{self.observable}>/d{{{body}}}; {self.observable} = {self.value:.4g} ± "
                f"{self.value_err:.2g}; {len(self.starts)} windows of strain {self.window_strain:.3g} "
                f"({self.n_steps} steps))")


def sensitivity(run_file, wrt, *, window: float, windows: int, observable: str = "eta_r",
                transient: float | None = None, engine: str = "jax", chunk: int = 50,
                strategy: str = "auto", discard: float = 0.0, overlap_abort: float = OVERLAP_ABORT) -> Sensitivity:
    """Derivative of the steady mean of ``observable`` with respect to each parameter in ``wrt``, from the
    steady snapshots of the run in ``run_file`` (ensemble sensitivity).

    ``windows`` snapshots after the ``transient`` (default: the first half of the run's strain, the
    runner's rule) start one window each, evenly spread, at least ``window`` strain apart; each window
    runs ``n_steps`` steps, the number whose mean strain in the run's steady rheology is ``window``. The
    windows run as one ``vmap``-ed ensemble on the JAX engine whatever engine wrote the file (the same
    physics), as one ``vmap``-ed batch on an accelerator and one after the other on a CPU (``strategy``,
    :func:`default_strategy`). ``wrt``: names of :data:`PARAMETERS` in the Scene's units (``sigma`` in σ₀, ``F0`` the
    repulsion amplitude at fixed σ and k_n; alias ``repulsion``). ``engine="host"`` is refused: the host
    engine has no derivatives. Returns a :class:`Sensitivity` (``result["mu"] → (derivative, error)``;
    the error is the standard error over the windows, which are treated as independent).

    ``discard`` (a fraction in [0, 1)): leave the first part of each window out of the mean while the
    tangent is still integrated from the window's start. The window then measures the linear response
    to a change of θ made ``discard · window`` earlier, whose ensemble mean approaches the steady
    derivative as the structure's response relaxes; the whole-window mean (``discard = 0``, the
    default) averages the early, unrelaxed response in and is biased by ≈ τ / window where the
    structure responds over a strain τ (k_n and σ: RESULTS.md, "Derivatives of steady rheology").
    ``result.late(d)`` reads the same windows at any other discard without running them again.
    ``overlap_abort``: as :func:`window_derivatives` (a window fails where a run's chunk would).
    """
    _first_step(discard, 2)  # the range check, before any work
    if engine != "jax":
        raise ValueError(f"engine must be 'jax' for derivatives, got {engine!r}: the host engine is compiled host "
                         f"code without derivatives (docs/conventions.md, 'Derivatives')")
    observable = _check_observable(observable)
    window = float(window)
    if not (math.isfinite(window) and window > 0):
        raise ValueError(f"window must be a strain > 0, got {window}")
    if not isinstance(windows, (int, np.integer)) or isinstance(windows, bool) or windows < 2:
        raise ValueError(f"windows must be an integer >= 2 (the error is their scatter), got {windows!r}")
    if not jax.config.jax_enable_x64:
        raise ValueError("derivatives are computed in float64: enable jax_enable_x64 (the jaxsusp default)")
    t_wall = time.perf_counter()
    run = read_steady(run_file, transient)
    n_steps = max(1, int(round(window / run.per_step)))
    try:
        sel = window_starts(run.snap_strain, run.steady_from, window, windows)
    except ValueError as e:
        raise ValueError(f"{run.path}: {e} (transient {run.transient:g})") from None
    model, params = run.dynamics()
    wd = window_derivatives(model, params, stack_trees(run.starts(sel)), wrt, n_steps, observable=observable,
                            chunk=chunk, strategy=strategy, discard=discard, overlap_abort=overlap_abort)
    return Sensitivity(wd, run.snap_strain[sel], time.perf_counter() - t_wall)
