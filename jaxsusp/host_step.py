"""The whole step as compiled host code (``Scene(engine="host")``; CPU only, float64, no derivatives).

With the host CG (:mod:`jaxsusp.host_solver`) a fast-setting step at N = 1000 still cost ≈ 4 ms, of which
the solve was ≈ 1.25: the rest was XLA:CPU's per-kernel cost on the pair algebra (geometry, springs,
R_FU blocks, forcing, stresses) and the callback into the host (BENCHMARKS.md, "Where the rest of a
fast-setting step goes"). This module is a second implementation of :func:`jaxsusp.dynamics.make_step`'s
advance — the same equations, term by term, in the same order of decisions — as loops compiled by numba,
driven by a host loop that calls JAX only to rebuild the neighbour list when the Verlet criterion asks
(:func:`jaxsusp.state.refresh`, the same function the JAX step calls; both engines take their types from
:mod:`jaxsusp.state` and neither imports the other). The JAX step stays the
reference: every output of :func:`advance` is tested against it (``tests/test_host_step.py``), for each
force-model switch.

Covered: every :class:`~jaxsusp.model.ForceModel` switch, stress and rate control, the Einstein term, the
three preconditioners of the host CG. Not covered: derivatives (use the JAX engine), float32, ensembles
(``vmap``: the JAX engine), accelerators.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import _numba_physics, host_solver, pair_physics
from .contact import CONE_RTOL_ULPS
from .host_solver import CLUSTER_SIZE
from .state import ETA0, ErrorCode, StepRecord, refresh_jitted

__all__ = ["available", "advance", "run_chunk"]

available = host_solver.available

# module globals from their one definition (numba compiles them in as constants)
_CLUSTER_SIZE = CLUSTER_SIZE
_ETA0 = ETA0
_EPS = float(np.finfo(np.float64).eps)
_CONE_RTOL_ULPS = CONE_RTOL_ULPS
_CG_BIT = int(ErrorCode.CG_NOT_CONVERGED)
_NONFINITE_BIT = int(ErrorCode.NONFINITE)
_OVERLAP_BIT = int(ErrorCode.OVERLAP_TOO_LARGE)


class HostFlags(NamedTuple):
    """The static switches of a model as the host kernel reads them (numba specialises nothing on them:
    branches are cheap). Built by :func:`_flags` from the model."""

    lubrication: int  # 2 tangential, 1 normal, 0 none
    contacts: bool
    friction: bool
    repulsion: bool
    relaxation: bool  # contact_damping == "relaxation"
    lfdem_spring: bool  # spring_scaling == "lfdem"
    lfdem_repulsion: bool  # repulsion_convention == "lfdem"
    yh_stresslet: bool  # rotational_stresslet == "YH"
    stress_control: bool
    einstein: bool
    cluster_size: int  # the preconditioner's block size (host_solver.CLUSTER_SIZE)
    cg_maxiter: int


class HostParams(NamedTuple):
    """The dynamic parameters of a step, by name (:class:`~jaxsusp.state.DynamicsParams` and its
    :class:`~jaxsusp.model.ForceParams`, plus the neighbour spec's cut-off and skin)."""

    sigma: float
    shear_rate: float
    disp_max: float
    spring_dt: float
    overlap_max: float
    cg_rtol: float
    dt_max: float
    delta: float
    h_cut: float
    kn: float
    kt_ratio: float
    mu: float
    tau_n: float
    F0: float
    lam: float
    a_ref: float
    r_cut_max: float
    skin: float


def _flags(model) -> HostFlags:
    fm = model.force
    return HostFlags(
        {"tangential": 2, "normal": 1, "none": 0}[fm.lubrication], bool(fm.contacts), bool(fm.friction),
        bool(fm.repulsion), fm.contact_damping == "relaxation", fm.spring_scaling == "lfdem",
        fm.repulsion_convention == "lfdem", fm.rotational_stresslet == "YH", model.control == "stress",
        bool(model.einstein), int(_CLUSTER_SIZE[model.preconditioner]), int(model.cg_maxiter))


def _params(model, p) -> HostParams:
    fp = p.force
    return HostParams(*(float(v) for v in (
        p.sigma, p.shear_rate, p.disp_max, p.spring_dt, p.overlap_max, p.cg_rtol, p.dt_max, fp.delta, fp.h_cut,
        fp.kn, fp.kt_ratio, fp.mu, fp.tau_n, fp.F0, fp.lam, fp.a_ref, model.spec.r_cut_max, model.spec.skin)))


try:
    import numba
except ImportError as e:  # pragma: no cover - the fast-cpu extra
    raise ImportError("engine='host' needs numba: pip install 'jaxsusp[fast-cpu]'") from e

_hs = host_solver._kernels()
prepare, pcg = _hs.prepare, _hs.pcg
# module level, not a closure: numba's cache key would include the pickled closure (process-specific ids) and
# miss every time. numba's cache does not follow callees: after editing host_solver's kernels, delete
# jaxsusp/__pycache__/host_step.* (a fresh install compiles everything once, ≈ 40 s). error_model="numpy": a division by zero gives inf / nan as in the JAX step, not an exception.
njit = numba.njit(cache=True, nogil=True, error_model="numpy")


@njit
def slot_coefficients(radii, pi_, pj_, coef):
    """The pair scalars (:func:`jaxsusp.pair_physics.pair_scalars`, rows XA, YA, YB, YC, XG, YG, YH, XM, YM;
    columns 11, 12, 21, 22) of every listed slot into coef (P, 9, 4): they depend on the two radii only, so
    they are computed when the list is built, not every step; padded slots (index ≥ N) are left at zero."""
    n = radii.shape[0]
    for p in range(pi_.shape[0]):
        if pi_[p] < n:
            rows = pair_physics.pair_scalars(radii[pi_[p]], radii[pj_[p]])
            for r in range(9):
                row = rows[r]
                for q in range(4):
                    coef[p, r, q] = row[q]
        else:
            for r in range(9):
                for q in range(4):
                    coef[p, r, q] = 0.0


@njit
def block(c, mx, my, nx, ny, tangential, k):
    """The 6 × 6 pair block K_p (:func:`jaxsusp.pair_physics.pair_block`) into k."""
    rows = pair_physics.pair_block(c[0], c[1], c[2], c[3], mx, my, nx, ny, tangential)
    for r in range(6):
        row = rows[r]
        for q in range(6):
            k[r, q] = row[q]


@njit
def stresslet(c, cx, cy, yr_row, nx, ny, ui, uj, s):
    """s += −R_SU·U' of one lubricating pair, both particles (:func:`jaxsusp.pair_physics.velocity_stresslet`)."""
    si, sj = pair_physics.velocity_stresslet(c[4], c[5], c[yr_row], cx, cy, nx, ny, ui, uj)
    for q in range(4):
        s[q] += si[q] + sj[q]


@njit
def virial(rx, ry, fx, fy, s):
    """s += −r ⊗ f of one pair (:func:`jaxsusp.contact.pair_virial`'s total)."""
    s[0] -= rx * fx
    s[1] -= 0.5 * (rx * fy + ry * fx)
    s[2] -= ry * fy

@njit
def minimum_image(dx, dy, lx, ly, offset):
    """(:func:`jaxsusp.pair_physics.minimum_image` without the image index)"""
    dx, dy, _ = pair_physics.minimum_image(dx, dy, lx, ly, offset)
    return dx, dy


@njit
def advance_kernel(flags, prm, x, ang, radii, box, stretch, pi_, pj_, coef, ref, ref_strain, u1, u0, errors,
                   blocks, new_x, new_ang, new_stretch, out, state_out):
    """One step without the neighbour refresh. ``flags``: :class:`HostFlags`; ``prm``: :class:`HostParams`;
    ``box``: lx,
    ly, strain, time. Writes the new positions, angles, stretches, warm starts (u1, u0 in place), the
    contact states and ``out``: dt, γ̇, σ_xy, σ_hydro_xy, σ_contact_xy, σ_repulsion_xy, σ_GU_xy, N1, N2,
    η_r, contacts, sliding, non-sliding, max overlap, CG iterations, errors, stale."""
    lub_kind, contacts, friction, repulsion = flags.lubrication, flags.contacts, flags.friction, flags.repulsion
    relaxation, lfdem_spring, lfdem_rep, yh = flags.relaxation, flags.lfdem_spring, flags.lfdem_repulsion, \
        flags.yh_stresslet
    stress_control, einstein, kmax, maxiter = flags.stress_control, flags.einstein, flags.cluster_size, \
        flags.cg_maxiter
    tangential = lub_kind == 2
    sigma, rate, disp_max, spring_dt, overlap_max = prm.sigma, prm.shear_rate, prm.disp_max, prm.spring_dt, \
        prm.overlap_max
    rtol, dt_max, delta, h_cut, kn, kt_ratio, mu = prm.cg_rtol, prm.dt_max, prm.delta, prm.h_cut, prm.kn, \
        prm.kt_ratio, prm.mu
    tau_n, f0, lam, a_ref, r_cut_max, skin = prm.tau_n, prm.F0, prm.lam, prm.a_ref, prm.r_cut_max, prm.skin
    lx, ly, strain = box[0], box[1], box[2]
    n = x.shape[0]
    npair = pi_.shape[0]
    offset = (strain * ly) % lx
    yr_row = 6 if yh else 8
    # --- per pair: geometry, springs, repulsion, blocks, forcing, rate-independent stresses
    pi = np.empty(npair, np.int64)
    pj = np.empty(npair, np.int64)
    valid = np.empty(npair, np.bool_)
    gnx = np.zeros(npair)
    gny = np.zeros(npair)
    gr = np.zeros(npair)
    gh = np.empty(npair)
    gdy = np.zeros(npair)
    dash = np.zeros(npair, np.bool_)
    lubp = np.zeros(npair, np.bool_)
    cxs = np.zeros(npair)
    cys = np.zeros(npair)
    s_proj = np.zeros(npair)
    b1 = np.zeros((n, 3))
    b0 = np.zeros((n, 3))
    drag = np.empty((n, 3))
    for a in range(n):
        drag[a, 0] = radii[a]
        drag[a, 1] = radii[a]
        drag[a, 2] = (4.0 / 3.0) * radii[a] ** 3
    s_strain = np.zeros(4)
    s_contact = np.zeros(4)
    s_rep = np.zeros(4)
    n_contacts = 0
    n_sl = 0
    n_ns = 0
    max_ov = 0.0
    for p in range(npair):
        ok = pi_[p] < n
        valid[p] = ok
        i = pi_[p] if ok else 0
        j = pj_[p] if ok else 0
        pi[p] = i
        pj[p] = j
        state_out[p] = 0
        for r in range(6):
            for c in range(6):
                blocks[p, r, c] = 0.0
        if not ok:
            gh[p] = np.inf
            continue
        dx, dy = minimum_image(x[j, 0] - x[i, 0], x[j, 1] - x[i, 1], lx, ly, offset)
        r2 = dx * dx + dy * dy
        rr = math.sqrt(r2) if r2 > 0 else 0.0
        inv = rr if r2 > 0 else 1.0
        nx, ny = dx / inv, dy / inv
        tx, ty = -ny, nx
        ai, aj = radii[i], radii[j]
        h = 2.0 * (rr - ai - aj) / (ai + aj)
        am = 0.5 * (ai + aj)
        gnx[p], gny[p], gr[p], gh[p], gdy[p] = nx, ny, rr, h, dy
        c = coef[p]
        # modes (jaxsusp.resistance.pair_modes)
        if lub_kind == 0:
            lub = False
        elif contacts:
            lub = h > 0 and h < h_cut
        else:
            lub = h < h_cut
        c_x, c_y = pair_physics.gap_multipliers(h, delta)
        cx = c_x if lub else 0.0
        cy = c_y if (lub and tangential) else 0.0
        mx, my = cx, cy
        in_contact = contacts and h <= 0
        if in_contact:
            stiff = pair_physics.spring_stiffness(kn, am, lfdem_spring)
            mx, my = pair_physics.dashpot_multipliers(stiff, am, tau_n, delta, relaxation, tangential)
        dash[p] = in_contact
        lubp[p] = lub
        cxs[p], cys[p] = cx, cy
        kd = blocks[p]
        block(c, mx, my, nx, ny, tangential, kd)
        # strain forcing and strain stresslets of lubricating pairs (cx = cy = 0 elsewhere)
        if lub:
            f = pair_physics.strain_forcing(c[4], c[5], c[6], cx, cy, nx, ny)
            b1[i, 0] += f[0]
            b1[i, 1] += f[1]
            b1[i, 2] += f[2]
            b1[j, 0] += f[3]
            b1[j, 1] += f[4]
            b1[j, 2] += f[5]
            si, sj = pair_physics.strain_stresslet(c[7], c[8], cx, cy, nx, ny)
            for q in range(4):
                s_strain[q] += si[q] + sj[q]
        if in_contact:  # −K_dash · u∞ (affine relative motion dy e_x, Ω∞ = −1/2)
            for r in range(3):
                b1[i, r] -= kd[r, 2] * (-0.5) + kd[r, 3] * dy + kd[r, 5] * (-0.5)
                b1[j, r] -= kd[r + 3, 2] * (-0.5) + kd[r + 3, 3] * dy + kd[r + 3, 5] * (-0.5)
        if h < 0:  # overlapping: counted and measured whatever the model (as the JAX step)
            n_contacts += 1
            max_ov = max(max_ov, pair_physics.relative_overlap(ai, aj, rr))
        if contacts and h < 0:
            ov = ai + aj - rr
            kn_p = pair_physics.spring_stiffness(kn, am, lfdem_spring)
            f_n = kn_p * ov
            f_t = 0.0
            s = 0.0
            st = 1
            if friction:
                f_t, s, slides = pair_physics.coulomb(stretch[p], kt_ratio * kn_p, mu * f_n,
                                                      _CONE_RTOL_ULPS * _EPS)
                st = 1 if slides else 2
            state_out[p] = st
            if st == 1:
                n_sl += 1
            else:
                n_ns += 1
            s_proj[p] = s
            fx, fy = f_n * nx - f_t * tx, f_n * ny - f_t * ty
            b0[i, 0] -= fx
            b0[i, 1] -= fy
            b0[i, 2] += ai * f_t
            b0[j, 0] += fx
            b0[j, 1] += fy
            b0[j, 2] += aj * f_t
            virial(rr * nx, rr * ny, fx, fy, s_contact)
        if repulsion and h < h_cut:
            mag = pair_physics.repulsion_magnitude(f0, lam, a_ref, ai, aj, rr, h, lfdem_rep)
            fx, fy = mag * nx, mag * ny
            b0[i, 0] -= fx
            b0[i, 1] -= fy
            b0[j, 0] += fx
            b0[j, 1] += fy
            virial(rr * nx, rr * ny, fx, fy, s_rep)
    # --- the two solves (host_solver's preconditioner and PCG, one set-up for both)
    minv, cid, slot, members, counts, nc, cinv, packed, qi, qj = prepare(blocks, pi, pj, drag, kmax)
    bb = np.empty((2, n, 3))
    bb[0] = b1
    bb[1] = b0
    xs = np.empty((2, n, 3))
    warm = np.empty((2, n, 3))
    warm[0] = u1
    warm[1] = u0
    its = np.zeros(2, np.int64)
    res = np.zeros(2)
    conv = np.zeros(2, np.bool_)
    for w in range(2):  # one call site: the compiled kernel holds the PCG once (compile time)
        its[w], res[w], conv[w] = pcg(packed, qi, qj, drag, minv, cid, members, counts, nc, cinv, bb[w], warm[w],
                                      rtol, maxiter, 10, xs[w])
    x1 = xs[0]
    x0 = xs[1]
    k1, k0, ok1, ok0, res1, res0 = its[0], its[1], conv[0], conv[1], res[0], res[1]
    u1[:, :] = x1
    u0[:, :] = x0
    # --- velocity stresslets and dashpot virials
    s1 = np.zeros(4)
    gu0 = np.zeros(4)
    s0_dash = np.zeros(4)
    for p in range(npair):
        if not valid[p]:
            continue
        i, j = pi[p], pj[p]
        nx, ny = gnx[p], gny[p]
        if lubp[p] and (cxs[p] != 0.0 or cys[p] != 0.0):
            stresslet(coef[p], cxs[p], cys[p], yr_row, nx, ny, x1[i], x1[j], s1)
            stresslet(coef[p], cxs[p], cys[p], yr_row, nx, ny, x0[i], x0[j], gu0)
        if dash[p]:
            rx, ry = gr[p] * nx, gr[p] * ny
            dy = gdy[p]
            for which in range(2):
                v = x1 if which == 0 else x0
                sc = 1.0 if which == 0 else 0.0
                up0, up1, up2 = v[i, 0], v[i, 1], v[i, 2] - 0.5 * sc
                up3, up4, up5 = v[j, 0] + sc * dy, v[j, 1], v[j, 2] - 0.5 * sc
                fx = -(blocks[p, 3, 0] * up0 + blocks[p, 3, 1] * up1 + blocks[p, 3, 2] * up2
                       + blocks[p, 3, 3] * up3 + blocks[p, 3, 4] * up4 + blocks[p, 3, 5] * up5)
                fy = -(blocks[p, 4, 0] * up0 + blocks[p, 4, 1] * up1 + blocks[p, 4, 2] * up2
                       + blocks[p, 4, 3] * up3 + blocks[p, 4, 4] * up4 + blocks[p, 4, 5] * up5)
                virial(rx, ry, fx, fy, s1 if which == 0 else s0_dash)
    area = lx * ly
    eta0 = _ETA0
    if einstein:
        sr = 0.0
        for a in range(n):
            sr += radii[a] * radii[a]
        eta0 = _ETA0 * (1.0 + 2.5 * math.pi * sr / area)
    st1 = np.empty(4)
    st0 = np.empty(4)
    for c in range(4):
        st1[c] = (s_strain[c] + s1[c]) / area
        st0[c] = (gu0[c] + s0_dash[c] + s_contact[c] + s_rep[c]) / area
    st1[1] += eta0
    gdot = (sigma - st0[1]) / st1[1] if stress_control else rate
    # --- time step (disp_max rule, affine bound, spring relaxation bound)
    u2 = 0.0
    for a in range(n):
        u2 = max(u2, (gdot * x1[a, 0] + x0[a, 0]) ** 2 + (gdot * x1[a, 1] + x0[a, 1]) ** 2)
    vmax = math.sqrt(u2) if u2 > 0 else 0.0
    relax = np.inf
    slip = np.zeros(npair)
    for p in range(npair):
        if not (valid[p] and gh[p] < 0):
            continue
        i, j = pi[p], pj[p]
        tx, ty = -gny[p], gnx[p]
        dux = (gdot * x1[j, 0] + x0[j, 0]) - (gdot * x1[i, 0] + x0[i, 0]) + gdot * gdy[p]
        duy = (gdot * x1[j, 1] + x0[j, 1]) - (gdot * x1[i, 1] + x0[i, 1])
        wi = gdot * x1[i, 2] + x0[i, 2] - 0.5 * gdot
        wj = gdot * x1[j, 2] + x0[j, 2] - 0.5 * gdot
        ai, aj = radii[i], radii[j]
        sl = dux * tx + duy * ty - (ai * wi + aj * wj)
        slip[p] = sl
        vmax = max(vmax, abs(sl))
        if not contacts:
            continue
        am = 0.5 * (ai + aj)
        stiff = pair_physics.spring_stiffness(kn, am, lfdem_spring)
        mx, _ = pair_physics.dashpot_multipliers(stiff, am, tau_n, delta, relaxation, tangential)
        relax = min(relax, pair_physics.relaxation_time(coef[p, 0, 0], mx, ai, aj, stiff))
    dt = pair_physics.step_length(vmax, gdot, disp_max, dt_max)
    if contacts and spring_dt > 0:
        dt = min(dt, spring_dt * relax)
    # --- advance (forward Euler), wrap into the new box
    new_strain = strain + gdot * dt
    new_offset = (new_strain * ly) % lx
    finite = math.isfinite(gdot) and math.isfinite(dt)
    for a in range(n):
        px = x[a, 0] + dt * (gdot * x1[a, 0] + x0[a, 0] + gdot * x[a, 1])
        py = x[a, 1] + dt * (gdot * x1[a, 1] + x0[a, 1])
        k = np.floor(py / ly)
        py = py - k * ly
        px = px - k * new_offset
        px = px % lx
        if px >= lx:
            px -= lx
        if py >= ly:
            py -= ly
        new_x[a, 0], new_x[a, 1] = px, py
        finite = finite and math.isfinite(px) and math.isfinite(py)
        new_ang[a] = ang[a] + dt * (gdot * x1[a, 2] + x0[a, 2] - 0.5 * gdot)
    for p in range(npair):
        if friction:
            new_stretch[p] = s_proj[p] + dt * slip[p] if (valid[p] and gh[p] < 0) else 0.0
        else:
            new_stretch[p] = stretch[p]
    # --- Verlet criterion at the new positions (jaxsusp.neighbours.needs_rebuild)
    dgam = new_strain - ref_strain
    d2 = 0.0
    for a in range(n):
        ddx, ddy = minimum_image(new_x[a, 0] - ref[a, 0] - dgam * ref[a, 1], new_x[a, 1] - ref[a, 1], lx, ly,
                                 new_offset)
        d2 = max(d2, ddx * ddx + ddy * ddy)
    dmax = math.sqrt(d2) if d2 > 0 else 0.0
    stale = pair_physics.verlet_stale(dmax, dgam, r_cut_max, skin)
    # --- diagnostics and the record
    err = errors
    if not (ok1 and ok0):
        err |= _CG_BIT
    if not finite:
        err |= _NONFINITE_BIT
    if max_ov > overlap_max:
        err |= _OVERLAP_BIT
    sig = np.empty(4)
    for c in range(4):
        sig[c] = gdot * st1[c] + st0[c]
    sxy = sig[1]
    out[0], out[1], out[2], out[3] = dt, gdot, sxy, gdot * st1[1]
    out[4], out[5], out[6] = s_contact[1] / area, s_rep[1] / area, (gu0[1] + s0_dash[1]) / area
    out[7], out[8], out[9] = sig[0] - sig[2], sig[2] - sig[3], sxy / (_ETA0 * gdot)
    out[10], out[11], out[12], out[13] = n_contacts, n_sl, n_ns, max_ov
    out[14], out[15], out[16] = k1 + k0, err, 1.0 if stale else 0.0
    return res1, res0



# numba's cache follows this file only: recompile when pair_physics, _numba_physics or host_solver changed
_numba_physics.flush_if_stale([slot_coefficients, block, stresslet, virial, minimum_image, advance_kernel],
                              "host_step", host_solver)

_FIELDS = ("dt", "shear_rate", "sigma_xy", "sigma_hydro_xy", "sigma_contact_xy", "sigma_repulsion_xy",
           "sigma_gu_xy", "n1", "n2", "eta_r", "n_contacts", "n_sliding", "n_nonsliding", "max_overlap",
           "cg_iterations", "errors")


def _check(model, state):
    if model.engine != "host":
        raise ValueError(f"host_step needs a model with engine='host', got {model.engine!r}")
    if np.asarray(state.positions).dtype != np.float64:
        raise ValueError("engine='host' runs in float64 only (precision='float64')")


class _HostState:
    """The state as numpy arrays the kernel updates in place (one chunk)."""

    def __init__(self, state):
        self.x = np.array(state.positions, np.float64)
        self.ang = np.array(state.angles, np.float64)
        self.radii = np.array(state.radii, np.float64)
        self.lx, self.ly = float(state.box.lx), float(state.box.ly)
        self.strain, self.time = float(state.box.strain), float(state.time)
        self.step = int(state.step)
        self.stretch = np.array(state.stretch, np.float64)
        self.nlist = state.nlist
        self._lists(state.nlist)
        self.u1 = np.array(state.u_rate, np.float64)
        self.u0 = np.array(state.u_0, np.float64)
        self.shear_rate = float(state.shear_rate)
        self.errors = int(state.errors)

    def _lists(self, nlist):
        self.nlist = nlist
        self.pi = np.asarray(nlist.i).astype(np.int64)
        self.pj = np.asarray(nlist.j).astype(np.int64)
        self.ref = np.array(nlist.reference, np.float64)  # a writable copy: numba types read-only arrays apart
        self.ref_strain = float(nlist.reference_strain)
        self.blocks = np.empty((self.pi.shape[0], 6, 6))
        self.coef = np.empty((self.pi.shape[0], 9, 4))
        slot_coefficients(self.radii, self.pi, self.pj, self.coef)
        self.state_out = np.zeros(self.pi.shape[0], np.int8)

    def to_state(self, template):
        from .lees_edwards import Box

        return template._replace(
            positions=jnp.asarray(self.x), angles=jnp.asarray(self.ang),
            box=Box(jnp.asarray(self.lx), jnp.asarray(self.ly), jnp.asarray(self.strain)),
            time=jnp.asarray(self.time), step=jnp.asarray(self.step, jnp.int32), stretch=jnp.asarray(self.stretch),
            nlist=self.nlist, u_rate=jnp.asarray(self.u1), u_0=jnp.asarray(self.u0),
            shear_rate=jnp.asarray(self.shear_rate), errors=jnp.asarray(self.errors, jnp.uint32))


def _one(flags, prm, hs, out):
    """Advance ``hs`` by one step in place (no refresh); returns (record values, stale, contact states)."""
    new_x = np.empty_like(hs.x)
    new_ang = np.empty_like(hs.ang)
    new_stretch = np.empty_like(hs.stretch)
    box = np.array([hs.lx, hs.ly, hs.strain, hs.time])
    advance_kernel(flags, prm, hs.x, hs.ang, hs.radii, box, hs.stretch, hs.pi, hs.pj, hs.coef, hs.ref, hs.ref_strain,
                 hs.u1, hs.u0, hs.errors, hs.blocks, new_x, new_ang, new_stretch, out, hs.state_out)
    strain0, time0 = hs.strain, hs.time
    dt, gdot = float(out[0]), float(out[1])
    hs.x, hs.ang, hs.stretch = new_x, new_ang, new_stretch
    hs.strain = strain0 + gdot * dt
    hs.time = time0 + dt
    hs.step += 1
    hs.shear_rate = gdot
    hs.errors = int(out[15])
    return strain0, time0, bool(out[16])


def _record_types(model, state, params):
    """The JAX step's record dtypes (tests/test_host_step.py compares them field by field): floats in the
    state's precision, counts in JAX's default integer, CG iterations int32, error bits uint32."""
    f = np.asarray(state.positions).dtype
    count = jax.dtypes.canonicalize_dtype(jnp.int64)
    kinds = {"n_contacts": count, "n_sliding": count, "n_nonsliding": count, "cg_iterations": np.int32,
             "errors": np.uint32}
    return StepRecord(**{name: jax.ShapeDtypeStruct((), kinds.get(name, f)) for name in StepRecord._fields})


def advance(model, state, params):
    """One host step without the neighbour refresh: ``(state, record, stale, contact_states)`` with the
    fields of :func:`jaxsusp.dynamics.make_advance`'s advance (tests compare them term by term)."""
    _check(model, state)
    hs = _HostState(state)
    out = np.zeros(17)
    strain0, time0, stale = _one(_flags(model), _params(model, params), hs, out)
    types_ = _record_types(model, state, params)
    vals = dict(zip(_FIELDS, out[:16]))
    rec = StepRecord(strain=strain0, time=time0, **vals)
    rec = jax.tree.map(lambda v, t: jnp.asarray(v, t.dtype), rec, types_)
    return hs.to_state(state), rec, stale, hs.state_out.copy()


def run_chunk(model, state, params, n_steps: int):
    """``n_steps`` host steps with the neighbour list rebuilt (by :func:`jaxsusp.state.refresh`) when the
    Verlet criterion asks and an overflow flagged as the JAX step flags it; returns the final state and
    the stacked records, as :func:`jaxsusp.dynamics.run_chunk`."""

    _check(model, state)
    flags = _flags(model)
    prm = _params(model, params)
    hs = _HostState(state)
    n_steps = int(n_steps)
    rows = np.zeros((n_steps, 18))
    out = np.zeros(17)
    refresh = refresh_jitted(model.spec)
    overflow = bool(state.nlist.overflow)
    for s in range(n_steps):
        strain0, time0, stale = _one(flags, prm, hs, out)
        if stale:
            st = refresh(hs.to_state(state))
            hs.stretch = np.array(st.stretch, np.float64)
            hs._lists(st.nlist)
            overflow = bool(st.nlist.overflow)
        err = int(out[15])
        if overflow:
            err |= int(ErrorCode.PAIR_OVERFLOW)
            hs.errors |= int(ErrorCode.PAIR_OVERFLOW)
        rows[s, 0], rows[s, 1] = strain0, time0
        rows[s, 2:18] = out[:16]
        rows[s, 17] = err
    types_ = _record_types(model, state, params)
    cols = {"strain": rows[:, 0], "time": rows[:, 1]}
    cols.update({name: rows[:, 2 + k] for k, name in enumerate(_FIELDS)})
    rec = StepRecord(**cols)
    rec = jax.tree.map(lambda v, t: jnp.asarray(v, t.dtype), rec, types_)
    return hs.to_state(state), rec
