"""Calibrating one scene parameter (μ, k_n, …) against measured steady viscosities η_r(φ).

Two routes to the same least-squares answer, so that their cost can be compared at equal error:

- :func:`gradient_fit`: gradient descent with optax on χ²(θ) = Σ_φ (η_r(φ; θ) − η*(φ))² / s²(φ), whose
  gradient and Gauss-Newton curvature come from :func:`jaxsusp.sensitivity` (ensemble sensitivity over
  windows started from each run's steady snapshots). Each iteration runs every φ at the current θ, then the
  windows. The step is optax SGD (rate ``lr``) on the Gauss-Newton-preconditioned gradient g/H, clipped to
  ``max_step`` per iteration (``optax.clip``): a damped Newton step, scale-free in θ.
- :func:`derivative_free_fit`: Brent's bounded minimisation (scipy) of the same χ² on plain runs only.

``s²(φ) = err*² + err(θ)²``: the target's error and the model's, each a block-averaging error of the steady η_r,
or, with several packing ``seeds`` (target and model alike), the larger of those combined and the scatter
between seeds: packing-to-packing differences of η_r at small N are not in one run's block error, and a fit
to one packing of the target with one packing of the model misses by them (measured: the notebook).
Both routes report θ with the error 1/√F, F = Σ_φ J_φ² / s²(φ) the Fisher information of the fit at the
answer, J = ∂η_r/∂θ: for the derivative-free route from a fit of ln η_r through its own evaluations near the
answer (the only derivative it has); for the gradient route the larger of that (through its iterates) and
the one with J from the sensitivities at its last iterate — a biased sensitivity (measured: high for k_n at
short windows) leaves the gradient route's fixed point where it is (a common factor on J) but would shrink
its error. Costs are CPU seconds (``time.process_time``) of every run and window the route made; a run file reused
from an earlier invocation counts the CPU it cost when it was made (kept in the file).
Run files go to ``runs`` (one per θ and φ, reused when present): a rerun of a finished fit simulates nothing.
A θ at which some φ shear-jams has χ² = ∞ (the model cannot give a finite measured viscosity there): the
gradient route halves its last step, the derivative-free route sees a penalty above every flowing χ².
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from pathlib import Path
from typing import NamedTuple

import numpy as np

import jaxsusp
from jaxsusp import Scene

from .correlated import pool_runs


class Target(NamedTuple):
    """Measured steady viscosities: ``phi`` (M,), ``eta_r`` (M,), ``eta_r_err`` (M,)."""

    phi: np.ndarray
    eta_r: np.ndarray
    eta_r_err: np.ndarray


class Evaluation(NamedTuple):
    """One θ: per-φ steady ``eta_r`` and ``eta_r_err`` (plain runs), ``derivative`` and ``derivative_err``
    (∂η_r/∂θ from the sensitivities; NaN where not computed), ``chi2``, ``cpu_s`` (runs + windows)."""

    theta: float
    eta_r: np.ndarray
    eta_r_err: np.ndarray
    derivative: np.ndarray
    derivative_err: np.ndarray
    chi2: float
    cpu_s: float


class Calibration(NamedTuple):
    """A fit's answer ``theta`` ± ``theta_err``, its ``history`` (every Evaluation in order), ``cpu_s`` in all,
    ``method`` ("gradient" or "derivative-free") and ``converged`` (the stopping rule was met).
    ``err_sensitivity`` and ``err_secant``: the Fisher error with J from the sensitivities at the answer and
    with J from the slope through the evaluations (gradient route; ``theta_err`` is the larger — a short-window
    sensitivity can be biased, e.g. high for k_n, and would make the error too small); the derivative-free
    route has the second only."""

    theta: float
    theta_err: float
    history: list
    cpu_s: float
    method: str
    converged: bool
    err_sensitivity: float = float("nan")
    err_secant: float = float("nan")


def _check(param: str, scene: Scene):
    if not hasattr(scene, param) or isinstance(getattr(scene, param), (str, bool)) or getattr(scene, param) is None:
        raise ValueError(f"param must name a numeric Scene field (mu, kn, sigma, ...), got {param!r}")


def _run_file(runs: Path, scene: Scene, param: str, theta: float, phi: float) -> Path:
    return runs / f"n{scene.n}_phi{phi:.4f}_seed{scene.seed}_{param}{theta:.8g}.h5"


_COST_ATTR = "calibration_cpu_s"  # the CPU seconds that made a run file, kept in it so that a reuse costs the same


def _costed_run(sc: Scene, strain: float, path: Path, snapshot_interval: float, transient: float):
    """:func:`jaxsusp.run` and the CPU seconds of making the file — measured when the run simulates, read back
    from the file's attribute when it is reused (a rerun of a finished fit is free, but reports the cost the
    fit had)."""
    import h5py

    def steps(f):
        return f["rheology/strain"].shape[0] if "rheology/strain" in f else 0

    done_before, steps_before = 0.0, -1
    if path.exists():
        with h5py.File(path, "r") as f:
            done_before, steps_before = float(f.attrs.get(_COST_ATTR, 0.0)), steps(f)
    c0 = time.process_time()
    res = jaxsusp.run(sc, strain, path, snapshot_interval=snapshot_interval, transient=transient, progress=False)
    spent = time.process_time() - c0
    with h5py.File(path, "a") as f:
        advanced = steps(f) != steps_before  # a finished file reused: nothing simulated, its cost as recorded
        total = done_before + spent if advanced or done_before == 0.0 else done_before
        f.attrs[_COST_ATTR] = total
    return res, total


def steady_runs(scene: Scene, param: str, theta: float, phis, *, strain: float, transient: float, runs,
                snapshot_interval: float = 0.01, seeds=None):
    """Plain steady runs of ``scene`` with ``param = theta`` at each φ and packing seed (default the scene's):
    (eta_r, eta_r_err per φ pooled over seeds, files [φ][seed], cpu_s)."""
    _check(param, scene)
    seeds = (scene.seed,) if seeds is None else tuple(int(q) for q in seeds)
    if not seeds:
        raise ValueError("seeds must name at least one packing seed")
    runs = Path(runs).expanduser()
    runs.mkdir(parents=True, exist_ok=True)
    eta, err, files, cpu = np.zeros((len(seeds), len(phis))), np.zeros((len(seeds), len(phis))), [], 0.0
    for j, phi in enumerate(phis):
        files.append([])
        for i, seed in enumerate(seeds):
            sc = replace(scene, phi=float(phi), seed=seed, **{param: float(theta)})
            path = _run_file(runs, sc, param, theta, phi)
            res, spent = _costed_run(sc, strain, path, snapshot_interval, transient)
            cpu += spent
            if res.outcome == "jammed":  # shear-jammed: η_r is infinite there; the fits step back from it
                eta[i, j] = err[i, j] = math.inf
            elif res.outcome != "done":
                raise RuntimeError(f"{path}: the run at {param} = {theta:g}, phi = {phi:g} ended {res.outcome!r}")
            else:
                eta[i, j], err[i, j] = res.eta_r, res.eta_r_err
            files[-1].append(path)
    m, e = pool_runs(eta, err)
    return np.asarray(m), np.asarray(e), files, cpu


def reference(scene: Scene, phis, *, strain: float, transient: float, runs, seeds=None) -> Target:
    """The 'measured' target: steady η_r of ``scene`` as it is (its hidden parameters) at each φ, pooled over
    ``seeds`` (independent packings; default the scene's seed)."""
    runs = Path(runs).expanduser() / "reference"
    eta, err, _, _ = steady_runs(scene, "mu", scene.mu, phis, strain=strain, transient=transient, runs=runs,
                                 seeds=seeds)
    return Target(np.asarray(phis, dtype=float), eta, err)


def _chi2(eta, err, target: Target) -> float:
    if not np.all(np.isfinite(eta)):
        return math.inf  # a jammed φ: the model cannot give the measured (finite) viscosity
    return float(np.sum((eta - target.eta_r) ** 2 / (target.eta_r_err**2 + err**2)))


def evaluate(scene: Scene, param: str, theta: float, target: Target, *, strain: float, transient: float, runs,
             window: float | None = None, windows: int = 8, seeds=None) -> Evaluation:
    """χ² at ``theta`` (runs at every φ and seed); with ``window`` also ∂η_r/∂θ at every φ from
    :func:`jaxsusp.sensitivity` on each seed's run, pooled over the seeds as η_r is."""
    snap = 0.01 if window is None else min(0.01, window)
    eta, err, files, cpu = steady_runs(scene, param, theta, target.phi, strain=strain, transient=transient,
                                       runs=runs, snapshot_interval=snap, seeds=seeds)
    d = np.full(len(files), np.nan)
    de = np.full(len(files), np.nan)
    if window is not None and np.all(np.isfinite(eta)):
        c0 = time.process_time()
        for j, per_seed in enumerate(files):
            sens = [jaxsusp.sensitivity(f, [param], window=window, windows=windows, transient=transient)[param]
                    for f in per_seed]
            d[j], de[j] = pool_runs([v for v, _ in sens], [e for _, e in sens])
        cpu += time.process_time() - c0
    return Evaluation(float(theta), eta, err, d, de, _chi2(eta, err, target), cpu)


def _fisher_error(jac, eta_err, target: Target) -> float:
    f = float(np.sum(jac**2 / (target.eta_r_err**2 + eta_err**2)))
    return 1.0 / math.sqrt(f) if f > 0 else float("inf")


def gradient_fit(scene: Scene, param: str, target: Target, theta0: float, *, strain: float, transient: float,
                 runs, window: float, windows: int = 8, steps: int = 6, lr: float = 1.0,
                 max_step: float | None = None, tol: float = 0.5, bounds=None, seeds=None) -> Calibration:
    """Gradient descent (optax) on χ²(θ) from ``theta0`` with sensitivities as the gradient; at most ``steps``
    iterations, stopping once the step is below ``tol`` × the answer's error. ``max_step`` (default θ0/4)
    clips each step; ``bounds`` (lo, hi) keeps θ physical (default (θ0/10, 10 θ0)); ``seeds``: the model's
    packing seeds (default the scene's), runs and sensitivities pooled over them."""
    import optax

    _check(param, scene)
    if not (theta0 > 0 and math.isfinite(theta0)):
        raise ValueError(f"theta0 must be a positive finite number, got {theta0!r}")
    lo, hi = bounds if bounds is not None else (theta0 / 10, theta0 * 10)
    opt = optax.chain(optax.clip(abs(theta0) / 4 if max_step is None else max_step), optax.sgd(lr))
    theta = np.array(float(theta0))
    state = opt.init(theta)
    history, converged = [], False
    for _ in range(steps):
        ev = evaluate(scene, param, float(theta), target, strain=strain, transient=transient, runs=runs,
                      window=window, windows=windows, seeds=seeds)
        history.append(ev)
        if not math.isfinite(ev.chi2):  # jammed at some φ: halve the last step (back from the jam)
            good = [h for h in history if math.isfinite(h.chi2)]
            if not good:
                raise RuntimeError(f"{param} = {float(theta):g} jams at some phi of the target from the start: "
                                   f"start lower or drop the densest phi")
            theta = np.array(0.5 * (float(theta) + good[-1].theta))
            continue
        s2 = target.eta_r_err**2 + ev.eta_r_err**2
        grad = float(np.sum(2 * (ev.eta_r - target.eta_r) * ev.derivative / s2))
        gn = float(np.sum(2 * ev.derivative**2 / s2))
        updates, state = opt.update(np.array(grad / gn), state)
        new = float(np.clip(optax.apply_updates(theta, updates), lo, hi))
        step, theta = new - float(theta), np.array(new)
        if abs(step) < tol * _fisher_error(ev.derivative, ev.eta_r_err, target):
            converged = True
            break
    flowing = [h for h in history if math.isfinite(h.chi2)]
    last = flowing[-1]
    e_sens = _fisher_error(last.derivative, last.eta_r_err, target)
    th = [h.theta for h in flowing]
    e_sec = (_fisher_error(_slope(flowing, last.theta, 2 * (max(th) - min(th))), last.eta_r_err, target)
             if len(set(th)) >= 2 else float("nan"))
    err = max(e_sens, e_sec) if math.isfinite(e_sec) else e_sens
    return Calibration(last.theta, err, history, sum(h.cpu_s for h in history), "gradient", converged, e_sens, e_sec)


def derivative_free_fit(scene: Scene, param: str, target: Target, bounds, *, strain: float, transient: float,
                        runs, maxiter: int = 12, xatol: float | None = None, seeds=None) -> Calibration:
    """Brent's bounded minimisation of χ²(θ) over ``bounds`` on plain runs (at most ``maxiter`` θ values;
    ``xatol`` default 2 % of the bracket; ``seeds`` as in :func:`evaluate`). The error uses the slope of η_r
    from the evaluations themselves (:func:`_slope`): the only derivative this route has."""
    from scipy.optimize import minimize_scalar

    _check(param, scene)
    lo, hi = (float(b) for b in bounds)
    if not (0 < lo < hi):
        raise ValueError(f"bounds must be (lo, hi) with 0 < lo < hi, got {bounds!r}")
    history = []

    def f(theta):
        ev = evaluate(scene, param, float(theta), target, strain=strain, transient=transient, runs=runs,
                      seeds=seeds)
        history.append(ev)
        # a jam: a penalty above every flowing χ² that rises with θ (Brent needs finite values)
        return ev.chi2 if math.isfinite(ev.chi2) else 1e12 * (1 + abs(theta))

    res = minimize_scalar(f, bounds=(lo, hi), method="bounded",
                          options=dict(maxiter=maxiter, xatol=0.02 * (hi - lo) if xatol is None else xatol))
    flowing = [h for h in history if math.isfinite(h.chi2)]
    if not flowing:
        raise RuntimeError(f"every {param} tried jams at some phi of the target: narrow the bounds")
    history_all, history = history, flowing
    best = min(history, key=lambda h: h.chi2)
    err = _fisher_error(_slope(history, best.theta, hi - lo), best.eta_r_err, target)
    return Calibration(best.theta, err, history_all, sum(h.cpu_s for h in history_all), "derivative-free",
                       bool(res.success), float("nan"), err)


def _slope(history, theta, width):
    """∂η_r/∂θ at ``theta`` from the evaluations alone: per φ a weighted quadratic (a line with three θ) in
    ln η_r through the evaluations within ``width``/2 of ``theta`` (all of them where fewer than three)."""
    th = np.array([h.theta for h in history])
    near = np.abs(th - theta) <= width / 2
    if np.unique(th[near]).size < 3:
        near = np.ones_like(near)
    if np.unique(th[near]).size < 2:
        return np.zeros(len(history[0].eta_r))
    deg = 2 if np.unique(th[near]).size >= 4 else 1
    y = np.log(np.array([h.eta_r for h in history])[near])  # (E, M)
    w = (np.array([h.eta_r for h in history]) / np.array([h.eta_r_err for h in history]))[near]
    jac = []
    for m in range(y.shape[1]):
        c = np.polyfit(th[near] - theta, y[:, m], deg, w=w[:, m])
        jac.append(np.exp(c[-1]) * c[-2])
    return np.array(jac)
