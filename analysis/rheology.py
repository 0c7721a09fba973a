"""Maron-Pierce fits of the relative viscosity, by gradient descent with optax, vmappable.

Model (dimensionless):

    η_r(φ) = A (1 − φ/φ_J)^(−b),      fitted as  log η_r = log A − b log(1 − φ/φ_J)

with A = 1 by default (the prefactor is not stated in the paper, ambiguity A11; the Morris
group's notebooks fix it to 1) and optionally free. The loss is the (weighted) least-squares
loss in log η_r,

    L = ½ Σ_i w_i (log η_i − log η_model(φ_i))² / Σ_i w_i,   w_i = (η_i / δη_i)² or 1,

and φ_J = max(φ) + softplus(θ) so that the optimiser can never cross the pole φ = φ_J
(jax_design_notes §2.9). The start is the best point of a profile grid over φ_J (for a
fixed φ_J the model is linear in b and log A), then ``steps`` iterations of optax L-BFGS
(default) or Adam.

Uncertainties: the Gauss-Newton covariance (JᵀWJ)⁻¹ in the physical parameters
(φ_J, b, A), scaled by χ²/(n − k) unless ``absolute_sigma`` (default: True exactly when
errors are given, i.e. they are trusted as standard deviations), and optionally a
bootstrap (residual, parametric or pairs), all evaluated with one ``vmap`` over replicates.

:func:`fit_maron_pierce_batch` fits many data sets at once (same length, or padded with a
mask). JAX runs in float64 (``import jaxsusp`` enables ``jax_enable_x64``).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

import jaxsusp  # noqa: F401  (enables float64)

from ._checks import _as_1d, _check_int, _rng

__all__ = [
    "MaronPierceFit",
    "fit_maron_pierce",
    "fit_maron_pierce_batch",
    "maron_pierce",
]

DEFAULT_STEPS = 60
_GTOL = 1e-12  # gradient norm of the normalised loss below which iterations stop


class MaronPierceFit(NamedTuple):
    """Result of a Maron-Pierce fit (floats for one data set, arrays (D,) for a batch).

    ``*_err``: Gauss-Newton errors; ``*_err_boot``: bootstrap (half-width of the 16-84 %
    interval; NaN when no bootstrap was run). ``cov``: covariance of (φ_J, b, A) (A row and
    column zero when A is fixed). ``chi2``: Σ w_i r_i² in log η_r; ``chi2_red`` = chi2/(n − k).
    ``grad_norm``: |∇L| at the end, a convergence diagnostic (≲ 1e-6 is converged).
    """

    phi_J: float | np.ndarray
    phi_J_err: float | np.ndarray
    b: float | np.ndarray
    b_err: float | np.ndarray
    A: float | np.ndarray
    A_err: float | np.ndarray
    phi_J_err_boot: float | np.ndarray
    b_err_boot: float | np.ndarray
    A_err_boot: float | np.ndarray
    cov: np.ndarray
    chi2: float | np.ndarray
    chi2_red: float | np.ndarray
    n_points: int | np.ndarray
    grad_norm: float | np.ndarray
    fit_prefactor: bool


def maron_pierce(phi, phi_J, b, A=1.0):
    """η_r = A (1 − φ/φ_J)^(−b) (numpy; NaN for φ >= φ_J)."""
    phi = np.asarray(phi, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        x = 1.0 - phi / phi_J
        return np.where(x > 0, A * np.abs(x) ** (-b), np.nan)


# --------------------------------------------------------------------------------------
# jitted core (one data set; vmapped)

_DELTAS = np.geomspace(1e-5, 1.0, 64)  # profile grid of φ_J − max φ


def _inv_softplus(x):
    return x + jnp.log(-jnp.expm1(-x))


def _profile(phi, y, w, phi_max, delta, free_a):
    """Best b (and log A if ``free_a``) for φ_J = phi_max + delta, and the loss (linear LSQ)."""
    x = -jnp.log1p(-phi / (phi_max + delta))
    sw = jnp.sum(w)
    xm = jnp.sum(w * x) / sw
    ym = jnp.sum(w * y) / sw
    b_free = jnp.sum(w * (x - xm) * (y - ym)) / jnp.sum(w * (x - xm) ** 2)
    b_fixed = jnp.sum(w * x * y) / jnp.sum(w * x * x)
    b = jnp.where(free_a, b_free, b_fixed)
    la = jnp.where(free_a, ym - b_free * xm, 0.0)
    loss = jnp.sum(w * (y - la - b * x) ** 2)
    return loss, b, la


def _fit_one(
    phi, y, w, mask, free_a, absolute, *, steps: int, optimizer: str, learning_rate: float
):
    """One data set. ``free_a``, ``absolute``: traced booleans (one compilation serves all
    four combinations)."""
    w = jnp.where(mask, w, 0.0)
    phi_max = jnp.max(jnp.where(mask, phi, -jnp.inf))
    phi = jnp.where(mask, phi, jnp.min(jnp.where(mask, phi, jnp.inf)))  # padded: harmless value
    y = jnp.where(mask, y, 0.0)
    sw = jnp.sum(w)

    deltas = jnp.asarray(_DELTAS)
    losses, bs, las = jax.vmap(lambda d: _profile(phi, y, w, phi_max, d, free_a))(deltas)
    k0 = jnp.argmin(jnp.where(jnp.isfinite(losses), losses, jnp.inf))
    p0 = jnp.stack([_inv_softplus(deltas[k0]), bs[k0], las[k0]])

    def unpack(p):
        return phi_max + jax.nn.softplus(p[0]), p[1], jnp.where(free_a, p[2], 0.0)

    def loss_fn(p):
        phi_J, b, la = unpack(p)
        r = y - la + b * jnp.log1p(-phi / phi_J)
        return 0.5 * jnp.sum(w * r * r) / sw

    grad_fn = jax.grad(loss_fn)
    if optimizer == "lbfgs":
        opt = optax.lbfgs()
        value_and_grad = optax.value_and_grad_from_state(loss_fn)

        def propose(p, state):
            value, grad = value_and_grad(p, state=state)
            updates, state = opt.update(grad, state, p, value=value, grad=grad, value_fn=loss_fn)
            return optax.apply_updates(p, updates), state, grad
    else:
        opt = optax.adam(optax.cosine_decay_schedule(learning_rate, steps, alpha=1e-3))

        def propose(p, state):
            grad = grad_fn(p)
            updates, state = opt.update(grad, state, p)
            return optax.apply_updates(p, updates), state, grad

    def step(carry, _):
        # Freeze once the gradient vanishes: L-BFGS curvature pairs (s, y) ~ 0 after
        # convergence can otherwise throw the iterate away from the minimum.
        p, state, best_p, best_v = carry
        p_new, state_new, grad = propose(p, state)
        done = jnp.linalg.norm(grad) < _GTOL
        p_next = jnp.where(done, p, p_new)
        state_next = jax.tree_util.tree_map(lambda a, b_: jnp.where(done, a, b_), state, state_new)
        v = loss_fn(p_next)
        better = v < best_v
        return (
            p_next,
            state_next,
            jnp.where(better, p_next, best_p),
            jnp.where(better, v, best_v),
        ), None

    carry0 = (p0, opt.init(p0), p0, loss_fn(p0))
    (_, _, p, _), _ = jax.lax.scan(step, carry0, None, length=steps)
    grad_norm = jnp.linalg.norm(grad_fn(p))

    phi_J, b, la = unpack(p)
    q = jnp.stack([phi_J, b, jnp.exp(la)])

    def residuals(q):
        return jnp.sqrt(w) * (y - jnp.log(q[2]) + q[1] * jnp.log1p(-phi / q[0]))

    J = jax.jacfwd(residuals)(q)
    free = jnp.stack([jnp.ones_like(phi_max), jnp.ones_like(phi_max), jnp.where(free_a, 1.0, 0.0)])
    J = J * free[None, :]
    JTJ = J.T @ J + jnp.diag(1.0 - free)
    r = residuals(q)
    chi2 = jnp.sum(r * r)
    n = jnp.sum(mask.astype(phi.dtype))
    dof = n - jnp.sum(free)
    scale = jnp.where(absolute, 1.0, chi2 / dof)
    cov = jnp.linalg.inv(JTJ) * scale * (free[:, None] * free[None, :])
    return q, cov, chi2, chi2 / dof, n, grad_norm


@functools.partial(jax.jit, static_argnames=("steps", "optimizer", "learning_rate"))
def _fit_batch(phi, y, w, mask, free_a, absolute, *, steps, optimizer, learning_rate):
    f = functools.partial(_fit_one, steps=steps, optimizer=optimizer, learning_rate=learning_rate)
    return jax.vmap(f, in_axes=(0, 0, 0, 0, None, None))(phi, y, w, mask, free_a, absolute)


# --------------------------------------------------------------------------------------
# public API


def _prepare(phi, eta_r, eta_err, mask, k):
    phi = np.asarray(phi, dtype=np.float64)
    eta = np.asarray(eta_r, dtype=np.float64)
    if phi.ndim != 2 or phi.shape != eta.shape:
        raise ValueError(
            f"phi and eta_r must be equal-shape (D, n) arrays, got {phi.shape} and {eta.shape}"
        )
    if phi.shape[0] < 1 or phi.shape[1] < 1:
        raise ValueError(f"phi must be non-empty, got shape {phi.shape}")
    m = np.ones(phi.shape, bool) if mask is None else np.asarray(mask, dtype=bool)
    if m.shape != phi.shape:
        raise ValueError(f"mask must have shape {phi.shape}, got {m.shape}")
    for name, a in (("phi", phi), ("eta_r", eta)):
        if not np.all(np.isfinite(a[m])):
            raise ValueError(f"{name} must be finite (found NaN or inf)")
    if np.any((phi[m] <= 0) | (phi[m] >= 1)):
        raise ValueError("phi must lie in (0, 1)")
    if np.any(eta[m] <= 0):
        raise ValueError("eta_r must be > 0 (the fit is in log eta_r)")
    counts = m.sum(axis=1)
    if np.any(counts < k + 1):
        raise ValueError(
            f"each data set needs at least {k + 1} points for {k} parameters, "
            f"got min {counts.min()}"
        )
    if eta_err is None:
        w = np.ones(phi.shape)
    else:
        e = np.asarray(eta_err, dtype=np.float64)
        if e.shape != phi.shape:
            raise ValueError(f"eta_err must have shape {phi.shape}, got {e.shape}")
        if not np.all(np.isfinite(e[m])) or np.any(e[m] <= 0):
            raise ValueError("eta_err must be finite and > 0")
        w = np.where(m, (eta / np.where(m, e, 1.0)) ** 2, 0.0)
    phi = np.where(m, phi, 0.5)
    y = np.where(m, np.log(np.where(m, eta, 1.0)), 0.0)
    return phi, y, w, m


def _check_options(steps, optimizer, learning_rate):
    steps = _check_int("steps", steps, 1)
    if optimizer not in ("lbfgs", "adam"):
        raise ValueError(f"optimizer must be 'lbfgs' or 'adam', got {optimizer!r}")
    lr = float(learning_rate)
    if not lr > 0:
        raise ValueError(f"learning_rate must be > 0, got {learning_rate}")
    return steps, lr


def _run(phi, y, w, m, fit_prefactor, absolute, steps, optimizer, lr):
    # optax internals mix int32/int64 and broadcast implicitly: trace under the standard
    # promotion rules even when a test suite sets 'strict' / 'raise' globally
    with jax.numpy_dtype_promotion("standard"), jax.numpy_rank_promotion("allow"):
        out = _fit_batch(
            jnp.asarray(phi),
            jnp.asarray(y),
            jnp.asarray(w),
            jnp.asarray(m),
            jnp.asarray(bool(fit_prefactor)),
            jnp.asarray(bool(absolute)),
            steps=steps,
            optimizer=optimizer,
            learning_rate=lr,
        )
    return [np.asarray(o) for o in out]


def fit_maron_pierce_batch(
    phi,
    eta_r,
    eta_err=None,
    mask=None,
    fit_prefactor: bool = False,
    *,
    absolute_sigma: bool | None = None,
    steps: int = DEFAULT_STEPS,
    optimizer: str = "lbfgs",
    learning_rate: float = 0.05,
) -> MaronPierceFit:
    """Fit D data sets at once: ``phi``, ``eta_r`` (and ``eta_err``, ``mask``) of shape (D, n).

    Padded entries have ``mask`` False. Returns a :class:`MaronPierceFit` of (D,) arrays
    (bootstrap fields NaN). One compilation per (D, n, options).
    """
    k = 3 if fit_prefactor else 2
    phi, y, w, m = _prepare(phi, eta_r, eta_err, mask, k)
    steps, lr = _check_options(steps, optimizer, learning_rate)
    absolute = (eta_err is not None) if absolute_sigma is None else bool(absolute_sigma)
    q, cov, chi2, chi2r, n, gn = _run(phi, y, w, m, fit_prefactor, absolute, steps, optimizer, lr)
    err = np.sqrt(np.maximum(np.diagonal(cov, axis1=1, axis2=2), 0.0))
    nan = np.full(q.shape[0], np.nan)
    return MaronPierceFit(
        q[:, 0],
        err[:, 0],
        q[:, 1],
        err[:, 1],
        q[:, 2],
        err[:, 2],
        nan,
        nan,
        nan,
        cov,
        chi2,
        chi2r,
        n.astype(int),
        gn,
        bool(fit_prefactor),
    )


def fit_maron_pierce(
    phi,
    eta_r,
    eta_err=None,
    fit_prefactor: bool = False,
    *,
    absolute_sigma: bool | None = None,
    n_boot: int = 0,
    bootstrap: str = "residuals",
    steps: int = DEFAULT_STEPS,
    optimizer: str = "lbfgs",
    learning_rate: float = 0.05,
    seed=0,
) -> MaronPierceFit:
    """Fit η_r = A (1 − φ/φ_J)^(−b) to one data set (1-D ``phi``, ``eta_r``, ``eta_err``).

    ``n_boot`` > 0 adds bootstrap errors, computed with one vmapped fit over replicates:
    ``bootstrap="residuals"`` (standardised residuals resampled, inflated by √(n/(n−k))),
    ``"parametric"`` (log η* = fit + σ ε, σ from ``eta_err`` or the residual scatter) or
    ``"pairs"`` (points resampled with replacement, as multinomial weights).
    """
    phi1 = _as_1d("phi", phi)
    eta1 = _as_1d("eta_r", eta_r)
    if phi1.shape != eta1.shape:
        raise ValueError(
            f"phi and eta_r must have equal lengths, got {phi1.shape[0]} and {eta1.shape[0]}"
        )
    err1 = None if eta_err is None else _as_1d("eta_err", eta_err)[None, :]
    res = fit_maron_pierce_batch(
        phi1[None, :],
        eta1[None, :],
        err1,
        None,
        fit_prefactor,
        absolute_sigma=absolute_sigma,
        steps=steps,
        optimizer=optimizer,
        learning_rate=learning_rate,
    )
    scal = {
        f: (float(v[0]) if isinstance(v, np.ndarray) and v.ndim == 1 else v)
        for f, v in res._asdict().items()
    }
    scal["cov"] = res.cov[0]
    scal["n_points"] = int(res.n_points[0])
    n_boot = _check_int("n_boot", n_boot, 0)
    if n_boot == 1:
        raise ValueError("n_boot must be 0 (no bootstrap) or >= 2, got 1")
    if n_boot:
        reps = _bootstrap(
            phi1,
            eta1,
            None if err1 is None else err1[0],
            res,
            n_boot,
            bootstrap,
            fit_prefactor,
            absolute_sigma,
            steps,
            optimizer,
            learning_rate,
            _rng(seed),
        )
        lo, hi = np.percentile(reps, [16, 84], axis=0)
        half = 0.5 * (hi - lo)
        scal["phi_J_err_boot"], scal["b_err_boot"] = float(half[0]), float(half[1])
        scal["A_err_boot"] = float(half[2]) if fit_prefactor else 0.0
    return MaronPierceFit(**scal)


def _bootstrap(
    phi, eta, err, res, n_boot, kind, fit_prefactor, absolute_sigma, steps, optimizer, lr, rng
) -> np.ndarray:
    n = phi.shape[0]
    k = 3 if fit_prefactor else 2
    y = np.log(eta)
    sw = np.ones(n) if err is None else eta / err
    yfit = np.log(maron_pierce(phi, float(res.phi_J[0]), float(res.b[0]), float(res.A[0])))
    z = (y - yfit) * sw  # standardised residuals
    P = np.broadcast_to(phi, (n_boot, n))
    E = None if err is None else np.broadcast_to(err, (n_boot, n))
    mask = None
    if kind == "residuals":
        zs = z * np.sqrt(n / (n - k))
        Y = yfit[None, :] + zs[rng.integers(0, n, size=(n_boot, n))] / sw[None, :]
    elif kind == "parametric":
        sigma = 1.0 / sw if err is not None else np.full(n, np.sqrt(np.sum(z * z) / (n - k)))
        Y = yfit[None, :] + sigma[None, :] * rng.standard_normal((n_boot, n))
    elif kind == "pairs":
        counts = rng.multinomial(n, np.full(n, 1.0 / n), size=n_boot)
        good = (counts > 0).sum(axis=1) >= k + 1
        counts = counts[good]
        P = P[good]
        Y = np.broadcast_to(y, counts.shape)
        base = np.ones(n) if err is None else (eta / err) ** 2
        E = None
        mask = counts > 0
        # multinomial counts enter as weights w_i · c_i (errors rescaled accordingly)
        W = base[None, :] * counts
        out = _run(P, Y, W, mask, fit_prefactor, bool(absolute_sigma), steps, optimizer, lr)
        return out[0]
    else:
        raise ValueError(f"bootstrap must be 'residuals', 'parametric' or 'pairs', got {kind!r}")
    eta_b = np.exp(Y)
    fit = fit_maron_pierce_batch(
        P,
        eta_b,
        E,
        mask,
        fit_prefactor,
        absolute_sigma=absolute_sigma,
        steps=steps,
        optimizer=optimizer,
        learning_rate=lr,
    )
    return np.stack([fit.phi_J, fit.b, fit.A], axis=1)
