"""Lyapunov spectrum of the sheared suspension: the growth rates of k independent tangent directions.

The tangent step of :mod:`jaxsusp.tangent` with no parameter (``names = ()``) carries k perturbations of
the state, T' = (∂step/∂state) T, exactly (the same branch rule: contact creation and loss, Coulomb
switching and the wrap are differentiated on the branch each step is on). Every ``every`` steps the k
columns are re-orthonormalised (Gram-Schmidt through a QR factorisation, the Benettin / Shimada-Nagashima
method); the logarithms of R's diagonal, summed over the run and divided by the strain travelled, are the
k largest Lyapunov exponents per unit strain, in decreasing order.

The directions are those of the state that feed back into the dynamics: the positions, the contact
stretches and the box strain (the Lees-Edwards offset). Angles and time do not enter the forces (an
autonomous, isotropic-disk model), so their tangents are dropped at each re-orthonormalisation: the
spectrum is the one of the coupled (positions, stretches, strain) system, without their neutral directions.

Why it matters here: an ensemble-sensitivity window of strain γ lets a tangent grow by e^{λ₁γ} (the
variance of the steady-derivative estimate with it), and a shadowing estimator (least-squares shadowing,
NILSS) needs one tangent solution per unstable direction, so its cost scales with the number of positive
exponents (RESULTS.md, "Derivatives of steady rheology").
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from . import tangent as tg
from .state import DynamicsModel, DynamicsParams, SimState, stack_trees

__all__ = ["LyapunovSpectrum", "propagate", "lyapunov_spectrum", "FEEDBACK"]

FEEDBACK = ("positions", "stretch", "strain")  # the tangent leaves that act back on the dynamics


def _flat(t) -> jnp.ndarray:
    """(D, k): the feedback leaves of a batch-of-one tangent dict stacked into one matrix."""
    return jnp.concatenate([t[key][0].reshape(-1, t[key].shape[-1]) for key in FEEDBACK], axis=0)


def _unflat(t, q):
    """The tangent dict with its feedback leaves replaced by the columns of ``q`` (D, k), the others zeroed."""
    out, at = {}, 0
    for key in FEEDBACK:
        shape = t[key].shape
        size = int(np.prod(shape[1:-1], dtype=int))
        out[key] = q[at:at + size].reshape(shape)
        at += size
    for key in t:
        if key not in out:
            out[key] = jnp.zeros_like(t[key])
    return out


@jax.jit
def _reorthonormalise(t):
    """(T with orthonormal feedback columns, log of R's diagonal): QR with R's diagonal made positive."""
    q, r = jnp.linalg.qr(_flat(t))
    d = jnp.diagonal(r)
    s = jnp.where(d < 0, -1.0, 1.0)
    return _unflat(t, q * s[None, :]), jnp.log(jnp.abs(d))


def _setup(model: DynamicsModel, params: DynamicsParams, state: SimState, k: int):
    tg.check_derivable(model, state.positions.dtype)
    if not isinstance(k, (int, np.integer)) or isinstance(k, bool) or k < 1:
        raise ValueError(f"k must be an integer >= 1 (the number of tangent directions), got {k!r}")
    states = stack_trees([state])
    params = jax.tree.map(lambda v: jnp.asarray(v, jnp.float64), params)
    theta0 = jnp.zeros(int(k), jnp.float64)  # k directions, no parameter: the homogeneous tangent dynamics
    t = jax.tree.map(lambda v: jnp.zeros(v.shape + (int(k),), v.dtype), tg._diff(states))
    step = tg._compiled(model, (), states, t, params, theta0)
    return states, params, theta0, t, step


def propagate(model: DynamicsModel, params: DynamicsParams, state: SimState, t0: dict, n_steps: int, *,
              overlap_abort: float = tg.OVERLAP_ABORT):
    """Run ``n_steps`` steps from ``state`` carrying the tangents ``t0`` (a dict of the state's differentiable
    leaves, each with a trailing axis of k directions: ``positions`` (N, 2, k), ``angles`` (N, k), ``strain``
    (k,), ``time`` (k,), ``stretch`` (slots, 2, k)); returns ``(state, t)`` after them. The exact derivative
    of the end state with respect to the start state along ``t0`` (tests/test_lyapunov.py: a central
    difference of two perturbed runs)."""
    k = int(np.shape(t0["positions"])[-1])
    states, params, theta0, _, step = _setup(model, params, state, k)
    t = jax.tree.map(lambda v: jnp.asarray(v, jnp.float64)[None], t0)
    errors, overlaps = [], []
    for _ in range(int(n_steps)):
        states, t, rec, _ = step(states, t, params, theta0)
        errors.append(rec.errors)
        overlaps.append(rec.max_overlap)
    tg._check_errors(jax.device_get(errors), jax.device_get(overlaps), overlap_abort)
    return jax.tree.map(lambda x: x[0], states), jax.tree.map(lambda x: x[0], t)


@dataclass(frozen=True)
class LyapunovSpectrum:
    """Result of :func:`lyapunov_spectrum`. ``exponents`` (k,): the growth rates per unit strain over the
    intervals after ``skip`` (decreasing); ``local`` (M, k): log R_ii of each re-orthonormalisation interval;
    ``strain`` (M,): the strain travelled in each; ``n_steps``, ``every``, ``skip`` (intervals left out as
    the directions' alignment), ``compile_s``, ``run_s``."""

    exponents: np.ndarray
    local: np.ndarray
    strain: np.ndarray
    n_steps: int
    every: int
    skip: int
    compile_s: float
    run_s: float

    def running(self) -> np.ndarray:
        """(M, k): the exponents accumulated from the first kept interval to each one (their convergence)."""
        loc, st = self.local[self.skip:], self.strain[self.skip:]
        return np.cumsum(loc, axis=0) / np.cumsum(st)[:, None]


def lyapunov_spectrum(model: DynamicsModel, params: DynamicsParams, state: SimState, k: int, n_steps: int, *,
                      every: int = 20, skip: float = 0.2, seed: int = 0, directions: dict | None = None,
                      overlap_abort: float = tg.OVERLAP_ABORT) -> LyapunovSpectrum:
    """The ``k`` largest Lyapunov exponents per unit strain over ``n_steps`` steps from ``state`` (one state,
    e.g. :func:`jaxsusp.tangent.window_start` of a steady snapshot), re-orthonormalising every ``every``
    steps from random orthonormal directions (``seed``; or from ``directions``, a tangent dict as
    :func:`propagate` takes, orthonormalised first); the first ``skip`` of the intervals (their directions
    aligning with the leading subspace) are left out of ``exponents`` and kept in ``local``."""
    if not isinstance(every, (int, np.integer)) or every < 1:
        raise ValueError(f"every must be an integer >= 1 (steps between re-orthonormalisations), got {every!r}")
    if not (0.0 <= float(skip) < 1.0):
        raise ValueError(f"skip must be a fraction of the intervals in [0, 1), got {skip}")
    if int(n_steps) < every:
        raise ValueError(f"n_steps ({n_steps}) must be at least one interval of every = {every} steps")
    t0 = time.perf_counter()
    states, params, theta0, t, step = _setup(model, params, state, k)
    compile_s = time.perf_counter() - t0
    if directions is None:
        rng = np.random.default_rng(seed)
        t = jax.tree.map(lambda v: jnp.asarray(rng.standard_normal(v.shape)), t)
    else:
        t = {key: jnp.asarray(directions[key], jnp.float64)[None] for key in t}
    t, _ = _reorthonormalise(t)
    local, strain, errors, overlaps = [], [], [], []
    t0 = time.perf_counter()
    s_prev = float(states.box.strain[0])
    for _ in range(int(n_steps) // every):
        for _ in range(every):
            states, t, rec, _ = step(states, t, params, theta0)
            errors.append(rec.errors)
            overlaps.append(rec.max_overlap)
        t, logr = _reorthonormalise(t)
        local.append(logr)
        s_now = float(states.box.strain[0])
        strain.append(s_now - s_prev)
        s_prev = s_now
        if len(errors) >= 500:
            tg._check_errors(jax.device_get(errors), jax.device_get(overlaps), overlap_abort)
            errors, overlaps = [], []
    if errors:
        tg._check_errors(jax.device_get(errors), jax.device_get(overlaps), overlap_abort)
    local = np.asarray(jax.device_get(local))
    strain = np.asarray(strain)
    first = int(skip * len(strain))
    exponents = local[first:].sum(axis=0) / strain[first:].sum()
    return LyapunovSpectrum(exponents=exponents, local=local, strain=strain, n_steps=int(n_steps) // every * every,
                            every=int(every), skip=first, compile_s=compile_s, run_s=time.perf_counter() - t0)
