"""Overdamped stress- or rate-controlled shear dynamics (paper Eqs. 1, 7-9).

One step (:func:`make_step`):

1. pair geometry; contact springs (Coulomb projection, states) and repulsion;
2. R_FU (lubrication + dashpots + drag) once; two solves with warm starts:
   U'_1 = R⁻¹ R_FE:Ê (unit rate, rate-proportional) and U'_0 = R⁻¹ (F_c + F_r);
3. stresses per unit rate S_1 and rate-independent S_0 (Eqs. 8-9, per area);
4. γ̇ = (σ − S_0,xy)/S_1,xy (stress control, Eq. 7) or the imposed γ̇;
5. U' = γ̇ U'_1 + U'_0; adaptive dt (max non-affine or sliding displacement
   ``disp_max``, affine displacement ``disp_max``, contact-spring relaxation
   bound); forward Euler for positions, angles, strain and stretches;
6. neighbour list rebuilt inside the step when the Verlet criterion asks (the
   contact history is remapped); overflow, CG failure, non-finite values and
   excessive overlap set sticky bits in ``errors``.

Stress units: internal F₀/a² (per unit area of the monolayer); the paper's σ is
6π times that (σ₀ = F₀/(6πa²)); η₀ = 1/(6π) internally, so η_r = σ/(η₀ γ̇).
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp

from .caches import register as register_cache
from . import neighbours as nb
from . import pair_physics as _pp
from .contact import advance_stretch, contact_forces, pair_virial
from .geometry import pair_geometry
from .lees_edwards import wrap
from .lubrication import pair_coefficients
from .linalg import cg
from .mobility import build_preconditioner, solve_many, solve_velocities
from .model import ForceModel, ForceParams
from .repulsion import repulsive_forces
from .resistance import pair_blocks, pair_modes, resistance_operator, strain_forcing, strain_stresslets, velocity_stresslets
from .state import (ETA0, DynamicsModel, DynamicsParams, ErrorCode, SimState, StepRecord, flag_overflow,  # noqa: F401
                    init_state, refresh, refresh_jitted, stack_records)

__all__ = ["ErrorCode", "DynamicsModel", "DynamicsParams", "SimState", "StepRecord", "Evaluation", "evaluate", "make_advance", "make_step", "init_state", "run_chunk", "jitted_step", "stack_records", "ETA0"]

def _tensor(s):
    """(xx, xy, yy, zz) sums → (xy, N1, N2)."""
    return s[1], s[0] - s[2], s[2] - s[3]


def _dashpot_forces(model: ForceModel, fp: ForceParams, geom, u, u_affine_scale):
    """Force on j of each dashpot pair for non-affine velocities u (N, 3) plus
    ``u_affine_scale`` × the unit-rate affine motion; (P, 2)."""
    modes = pair_modes(model, fp, geom)
    coef = pair_coefficients(geom.a_i, geom.a_j)
    k = pair_blocks(
        coef, jnp.where(modes.dash, modes.m_x, 0.0), jnp.where(modes.dash, modes.m_y, 0.0), geom.n, geom.t,
        model.lubrication == "tangential",
    )
    zero = jnp.zeros_like(geom.dy)
    u_inf = jnp.stack([zero, zero, zero - 0.5, geom.dy, zero, zero - 0.5], axis=-1)
    up = jnp.concatenate([u[geom.i], u[geom.j]], axis=-1) + u_affine_scale * u_inf
    return -jnp.einsum("pab,pb->pa", k, up)[:, 3:5]


def stresses(model: DynamicsModel, p: DynamicsParams, geom, state, u1, u0, cf, rf, n):
    """Stress tensors (xx, xy, yy, zz) per unit area: rate part per unit rate S1, rate-independent S0 (bulk
    sums over the pair slots: no per-particle scatter)."""
    fm, fp = model.force, p.force
    area = state.box.lx * state.box.ly
    s1 = jnp.sum(strain_stresslets(fm, fp, geom, None) + velocity_stresslets(fm, fp, geom, u1, None), axis=0)
    gu0 = jnp.sum(velocity_stresslets(fm, fp, geom, u0, None), axis=0)
    s_contact = jnp.zeros(4, u1.dtype)
    s_rep = jnp.zeros(4, u1.dtype)
    s0_dash = jnp.zeros(4, u1.dtype)
    if fm.contacts:
        s1 = s1 + jnp.sum(pair_virial(geom, _dashpot_forces(fm, fp, geom, u1, 1.0), None), axis=0)
        s0_dash = jnp.sum(pair_virial(geom, _dashpot_forces(fm, fp, geom, u0, 0.0), None), axis=0)
        s_contact = jnp.sum(pair_virial(geom, cf.f_pair, None), axis=0)
    if fm.repulsion:
        s_rep = jnp.sum(pair_virial(geom, rf.f_pair, None), axis=0)
    eta0 = ETA0 * (1.0 + 2.5 * _phi(state) if model.einstein else 1.0)
    solvent = jnp.array([0.0, eta0, 0.0, 0.0], u1.dtype)
    s1 = s1 / area + solvent
    s0 = (gu0 + s0_dash + s_contact + s_rep) / area
    return s1, s0, (gu0 + s0_dash) / area, s_contact / area, s_rep / area


def _phi(state):
    return jnp.pi * jnp.sum(state.radii**2) / (state.box.lx * state.box.ly)


class Evaluation(NamedTuple):
    """Everything one force/velocity/stress evaluation produces (no state change)."""

    geom: object
    contact: object
    repulsion: object
    u_rate: jax.Array  # U'_1 (N, 3), unit rate
    u_0: jax.Array  # U'_0 (N, 3)
    info_rate: object
    info_0: object
    s_rate: jax.Array  # (4,) stress per unit rate (xx, xy, yy, zz), solvent included
    s_0: jax.Array  # (4,) rate-independent stress
    s_gu: jax.Array
    s_contact: jax.Array
    s_repulsion: jax.Array
    shear_rate: jax.Array
    u: jax.Array  # U' = γ̇ U'_1 + U'_0
    sigma: jax.Array  # (4,) total stress


def evaluate(model: DynamicsModel, state: SimState, p: DynamicsParams, geom=None) -> Evaluation:
    """Forces, the two mobility solves, stresses and the shear rate at ``state`` (Eqs. 1, 7-9).

    ``geom``: a :class:`~jaxsusp.geometry.PairGeometry` to use instead of the one computed from
    ``state`` (e.g. another code's gaps, written with more digits than its positions)."""
    fm = model.force
    n = state.positions.shape[0]
    fp = p.force
    if geom is None:
        geom = pair_geometry(state.positions, state.radii, state.box, state.nlist)
    b0 = jnp.zeros((n, 3), state.positions.dtype)
    cf = rf = None
    if fm.contacts:
        cf = contact_forces(fm, fp, geom, state.stretch, n)
        b0 = b0 + cf.force
    if fm.repulsion:
        rf = repulsive_forces(fm, fp, geom, n)
        b0 = b0 + rf.force
    op = resistance_operator(fm, fp, geom, state.radii)
    b1 = strain_forcing(fm, fp, geom, n)
    if model.solver == "numba":
        from .host_solver import solve_pair

        u1, u0, info1, info0 = solve_pair(op, b1, b0, state.u_rate, state.u_0, rtol=p.cg_rtol, maxiter=model.cg_maxiter,
                                          preconditioner=model.preconditioner)
    elif model.solver == "fused":
        uu, ii = solve_many(op, jnp.stack([b1, b0]), jnp.stack([state.u_rate, state.u_0]), rtol=p.cg_rtol,
                            maxiter=model.cg_maxiter, strategy="fused", preconditioner=model.preconditioner)
        u1, u0 = uu[0], uu[1]
        info1, info0 = jax.tree.map(lambda v: v[0], ii), jax.tree.map(lambda v: v[1], ii)
    else:
        if model.preconditioner == "block_jacobi":
            u1, info1 = solve_velocities(op, b1, state.u_rate, rtol=p.cg_rtol, maxiter=model.cg_maxiter)
            u0, info0 = solve_velocities(op, b0, state.u_0, rtol=p.cg_rtol, maxiter=model.cg_maxiter)
        else:  # one preconditioner set-up (the grouping) shared by both solves
            prec = build_preconditioner(op, model.preconditioner)
            u1, info1 = cg(op.matvec, b1, state.u_rate, preconditioner=prec, rtol=p.cg_rtol, maxiter=model.cg_maxiter)
            u0, info0 = cg(op.matvec, b0, state.u_0, preconditioner=prec, rtol=p.cg_rtol, maxiter=model.cg_maxiter)
    s1, s0, gu, s_c, s_r = stresses(model, p, geom, state, u1, u0, cf, rf, n)
    if model.control == "stress":
        gdot = (p.sigma - s0[1]) / s1[1]
    else:
        gdot = jnp.asarray(p.shear_rate, s1.dtype)
    u = gdot * u1 + u0
    return Evaluation(geom, cf, rf, u1, u0, info1, info0, s1, s0, gu, s_c, s_r, gdot, u, gdot * s1 + s0)


def make_advance(model: DynamicsModel):
    """``advance(state, params) -> (state, StepRecord, stale)``: one step without the
    neighbour-list refresh; ``stale`` says whether the list must be rebuilt (Verlet)."""
    fm = model.force
    spec = model.spec

    def advance(state: SimState, p: DynamicsParams):
        fp = p.force
        ev = evaluate(model, state, p)
        geom, cf, gdot, u, sigma = ev.geom, ev.contact, ev.shear_rate, ev.u, ev.sigma
        u1, u0, info1, info0 = ev.u_rate, ev.u_0, ev.info_rate, ev.info_0
        s1, s_c, s_r, gu = ev.s_rate, ev.s_contact, ev.s_repulsion, ev.s_gu
        # --- time step
        touching = geom.valid & (geom.h < 0)
        omega_tot = u[:, 2] - 0.5 * gdot
        u_rot = u.at[:, 2].set(omega_tot)
        slip_rate = jnp.abs(
            advance_stretch(jnp.zeros_like(geom.h), geom, u_rot, gdot * geom.dy, 1.0)
        )  # |sliding velocity| of touching pairs
        u2 = jnp.max(jnp.sum(u[:, :2] ** 2, axis=-1))
        umax = jnp.sqrt(jnp.where(u2 > 0, u2, 1.0)) * (u2 > 0)
        vmax = jnp.maximum(umax, jnp.max(jnp.where(touching, slip_rate, 0.0)))
        dt = _pp.step_length(vmax, gdot, p.disp_max, p.dt_max)
        if fm.contacts:
            modes = pair_modes(fm, fp, geom)
            coef = pair_coefficients(geom.a_i, geom.a_j)
            stiff = _pp.spring_stiffness(fp.kn, geom.a_mean, fm.spring_scaling == "lfdem")
            tau = _pp.relaxation_time(coef.XA[:, 0], modes.m_x, geom.a_i, geom.a_j, stiff)
            relax = jnp.min(jnp.where(touching, tau, jnp.inf))
            dt = jnp.where(p.spring_dt > 0, jnp.minimum(dt, p.spring_dt * relax), dt)
        # --- advance
        x = state.positions
        vel = u[:, :2] + jnp.stack([gdot * x[:, 1], jnp.zeros_like(x[:, 1])], axis=-1)
        new_box = state.box._replace(strain=state.box.strain + gdot * dt)
        x_new, _ = wrap(new_box, x + dt * vel)
        angles = state.angles + dt * omega_tot
        stretch = state.stretch
        if fm.friction:
            stretch = advance_stretch(cf.stretch, geom, u_rot, gdot * geom.dy, dt)
        stale = nb.needs_rebuild(spec, state.nlist, x_new, new_box)
        # --- diagnostics
        overlap = jnp.where(touching, _pp.relative_overlap(geom.a_i, geom.a_j, geom.r), 0.0)
        max_ov = jnp.max(overlap)
        err = state.errors
        err = err | jnp.where(info1.converged & info0.converged, jnp.uint32(0), jnp.uint32(ErrorCode.CG_NOT_CONVERGED))
        finite = jnp.all(jnp.isfinite(x_new)) & jnp.isfinite(gdot) & jnp.isfinite(dt)
        err = err | jnp.where(finite, jnp.uint32(0), jnp.uint32(ErrorCode.NONFINITE))
        err = err | jnp.where(max_ov > p.overlap_max, jnp.uint32(ErrorCode.OVERLAP_TOO_LARGE), jnp.uint32(0))
        if fm.contacts:
            state_arr = cf.state
            n_sl = jnp.sum(state_arr == 1)
            n_ns = jnp.sum(state_arr == 2)
        else:
            n_sl = n_ns = jnp.asarray(0)
        sxy, n1, n2 = _tensor(sigma)
        rec = StepRecord(
            strain=state.box.strain,
            time=state.time,
            dt=dt,
            shear_rate=gdot,
            sigma_xy=sxy,
            sigma_hydro_xy=gdot * s1[1],
            sigma_contact_xy=s_c[1],
            sigma_repulsion_xy=s_r[1],
            sigma_gu_xy=gu[1],
            n1=n1,
            n2=n2,
            eta_r=sxy / (ETA0 * gdot),
            n_contacts=jnp.sum(touching),
            n_sliding=n_sl,
            n_nonsliding=n_ns,
            max_overlap=max_ov,
            cg_iterations=info1.iterations + info0.iterations,
            errors=err,
        )
        new_state = SimState(
            positions=x_new,
            angles=angles,
            radii=state.radii,
            box=new_box,
            time=state.time + dt,
            step=state.step + 1,
            stretch=stretch,
            nlist=state.nlist,
            u_rate=u1,
            u_0=u0,
            shear_rate=gdot,
            errors=err,
        )
        return new_state, rec, stale

    return advance


def make_step(model: DynamicsModel):
    """Return ``step(state, params) -> (state, StepRecord)`` (pure; jit it, or scan it for small N)."""
    advance = make_advance(model)

    def step(state: SimState, p: DynamicsParams):
        new, rec, stale = advance(state, p)
        # unbatched predicate: the cond stays a real branch
        new = jax.lax.cond(stale, partial(refresh, model.spec), lambda s: s, new)
        return flag_overflow(new, rec)

    return step


_jitted_steps: dict = register_cache({})


def jitted_step(model: DynamicsModel):
    """``jax.jit(make_step(model))``, cached per model."""
    f = _jitted_steps.get(model)
    if f is None:
        f = _jitted_steps[model] = jax.jit(make_step(model))
    return f


def run_chunk(model: DynamicsModel, state: SimState, params: DynamicsParams, n_steps: int):
    """``n_steps`` jitted steps; returns the final state and the stacked records.

    The steps are dispatched from a host loop (asynchronously: no device sync per step), not as one
    ``lax.scan``: XLA:CPU (jaxlib 0.10) deadlocks on a scan whose body holds the CG while loops once
    the system is large (N = 8000, or an 8 × 1000 ensemble). The loop costs nothing measurable
    (BENCHMARKS.md) and gives the same numbers. This is the JAX engine's chunk; a model of either engine
    goes through :func:`jaxsusp.engines.run_chunk`, which chooses.
    """
    if model.engine != "jax":
        raise ValueError(f"dynamics.run_chunk is the JAX engine's; a model with engine={model.engine!r} goes "
                         f"through jaxsusp.engines.run_chunk")
    step = jitted_step(model)
    recs = []
    for _ in range(int(n_steps)):
        state, rec = step(state, params)
        recs.append(rec)
    return state, stack_records(recs)
