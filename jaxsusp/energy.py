"""Power balance of one configuration: the work done by the imposed shear equals what the fluid dissipates
minus what the interparticle forces store.

For a state with shear rate γ̇ and non-affine velocities U' (from :func:`jaxsusp.dynamics.evaluate`):

    σ_xy γ̇ V = η₀ γ̇² V + Φ_lub + Φ_drag + Φ_dash − W_inter + C_arm

with Φ the quadratic forms of the dense pair blocks (lubrication on the relative non-affine motion with
its strain coupling, Stokes drag, contact dashpots on the total relative motion), W_inter the power of
springs and repulsion on the total (affine + non-affine) motion with Lees-Edwards relative velocities,
and C_arm the two small terms ∝ overlap from the torque arms (a_i, a_j rather than r/2). Every term is
assembled here from the pair blocks independently of the stress path of the solver, so the relative
residual measures how consistent a state's stresses, forces and velocities are (CG tolerance included:
evaluate with a tight ``cg_rtol`` to test the physics, with the run's to see the solver's share).
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from .dynamics import evaluate
from .state import ETA0, DynamicsModel, DynamicsParams, SimState
from .lubrication import pair_coefficients
from .model import ForceModel
from .resistance import pair_blocks, pair_modes, resistance_operator, strain_forcing, strain_stresslets

__all__ = ["PowerBalance", "power_balance"]


class PowerBalance(NamedTuple):
    input: float  # σ_xy γ̇ V
    solvent: float  # η₀ γ̇² V
    lubrication: float
    drag: float
    dashpot: float
    interparticle: float  # W_inter (subtracted)
    arm: float  # torque-arm correction
    residual: float  # (input − rhs) / input

    @property
    def dissipation(self) -> float:
        return self.solvent + self.lubrication + self.drag + self.dashpot


def power_balance(model: DynamicsModel, state: SimState, p: DynamicsParams) -> PowerBalance:
    """The terms of the power balance at ``state`` and its relative residual (see the module docstring)."""
    ev = evaluate(model, state, p)
    fm, fp = model.force, p.force
    g, gd, u = ev.geom, float(ev.shear_rate), np.asarray(ev.u, float)
    n = u.shape[0]
    area = float(state.box.lx * state.box.ly)
    valid = np.asarray(g.valid)
    modes = pair_modes(fm, fp, g)
    coef = pair_coefficients(g.a_i, g.a_j)
    tang = fm.lubrication == "tangential"
    k_lub = np.asarray(pair_blocks(coef, modes.cx, modes.cy, g.n, g.t, tang))
    k_dash = np.asarray(pair_blocks(coef, jnp.where(modes.dash, modes.m_x, 0.0), jnp.where(modes.dash, modes.m_y, 0.0),
                                g.n, g.t, tang))
    i, j, dy = np.asarray(g.i), np.asarray(g.j), np.asarray(g.dy, float)
    up = np.concatenate([u[i], u[j]], axis=1)
    zero = 0.0 * dy
    uinf = np.stack([zero, zero, -0.5 + zero, dy, zero, -0.5 + zero], axis=1)  # affine motion at unit rate
    fm_lub = ForceModel(contacts=False, friction=False, repulsion=False, lubrication=fm.lubrication)
    geom_lub = g._replace(valid=g.valid & modes.lub)
    b_e = np.asarray(strain_forcing(fm_lub, fp, geom_lub, n))
    s_e = float(np.asarray(strain_stresslets(fm_lub, fp, geom_lub, n))[:, 1].sum())
    phi_lub = float(np.einsum("pa,pab,pb->", up, k_lub, up) - 2 * gd * np.sum(u * b_e) + gd**2 * s_e)
    drag = np.asarray(resistance_operator(fm, fp, g, state.radii).drag)
    phi_drag = float(np.sum(u * drag * u))
    ud = up + gd * uinf
    phi_dash = float(np.einsum("pa,pab,pb->", ud, k_dash, ud))
    f_dash = -np.einsum("pab,pb->pa", k_dash, ud)[:, 3:5]
    fj = np.zeros((i.shape[0], 2))
    f_t = np.zeros(i.shape[0])
    if ev.contact is not None:
        fj = fj + np.asarray(ev.contact.f_pair)
        f_t = np.asarray(ev.contact.f_t) if ev.contact.f_t is not None else f_t
    if ev.repulsion is not None:
        fj = fj + np.asarray(ev.repulsion.f_pair)
    omega = u[:, 2] - 0.5 * gd
    du = u[j, :2] - u[i, :2]
    du[:, 0] += gd * dy
    a_i, a_j, r = np.asarray(g.a_i), np.asarray(g.a_j), np.asarray(g.r)
    t = np.asarray(g.t)
    w_p = float(np.sum(np.where(valid, np.sum(fj * du, axis=1) + f_t * (a_i * omega[i] + a_j * omega[j]), 0.0)))
    arm = np.where(valid, a_i + a_j - r, 0.0)
    corr = float(gd * np.sum(arm * np.sum(t * f_dash, axis=1) / 2) - gd * np.sum(f_t * arm / 2))
    lhs = float(ev.sigma[1]) * gd * area
    solvent = float(ETA0) * gd**2 * area
    rhs = solvent + phi_lub + phi_drag + phi_dash - w_p + corr
    return PowerBalance(lhs, solvent, phi_lub, phi_drag, phi_dash, w_p, corr, (lhs - rhs) / lhs)
