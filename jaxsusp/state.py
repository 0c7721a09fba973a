"""The state, the records and the static and dynamic settings of the dynamics, shared by both engines.

The JAX step (:mod:`jaxsusp.dynamics`) and the host step (:mod:`jaxsusp.host_step`) each import what they
share from here and never from each other; :mod:`jaxsusp.engines` chooses between them once. Here: the error
bits (:class:`ErrorCode`), the static model (:class:`DynamicsModel`, with the one validation of the
engine / solver pair), the dynamic parameters (:class:`DynamicsParams`), the state (:class:`SimState`), the
per-step record (:class:`StepRecord`), the solvent viscosity in internal units (:data:`ETA0`) and the state
operations both engines call: :func:`init_state`, the neighbour refresh (:func:`refresh`,
:func:`refresh_jitted`), the overflow flag (:func:`flag_overflow`) and :func:`stack_records`.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from functools import partial
from typing import Literal, NamedTuple

import jax
import jax.numpy as jnp

from .caches import register as register_cache
from . import neighbours as nb
from .contact import remap_history
from .lees_edwards import Box
from .model import ForceModel, ForceParams

__all__ = ["stack_trees", "ETA0", "ErrorCode", "DynamicsModel", "DynamicsParams", "SimState", "StepRecord", "init_state",
           "refresh", "refresh_jitted", "flag_overflow", "stack_records", "check_engine", "ENGINES", "SOLVERS"]

ENGINES = ("jax", "host")
SOLVERS = ("sequential", "fused", "numba")

ETA0 = 1.0 / (6.0 * math.pi)  # solvent viscosity in internal units (6πη₀ = 1)


class ErrorCode(enum.IntFlag):
    NONE = 0
    PAIR_OVERFLOW = 1
    CG_NOT_CONVERGED = 2
    NONFINITE = 4
    OVERLAP_TOO_LARGE = 8


def check_engine(engine: str, solver: str, precision: str | None = None) -> None:
    """The one validation of the engine / solver (/ precision) combination (``Scene`` and ``DynamicsModel``
    both call it): a ``ValueError`` naming the field and the allowed values."""
    if engine not in ENGINES:
        raise ValueError(f"engine must be 'jax' or 'host', got {engine!r}")
    if solver not in SOLVERS:
        raise ValueError(f"solver must be 'sequential', 'fused' or 'numba', got {solver!r}")
    if engine == "host":
        if solver != "numba":
            raise ValueError(f"engine='host' runs the host CG: it needs solver='numba', got solver={solver!r}")
        if precision is not None and precision != "float64":
            raise ValueError(f"engine='host' runs in float64 only, got precision={precision!r}")


@dataclass(frozen=True)
class DynamicsModel:
    """Static description of the dynamics.

    control: "stress" (paper) or "rate". einstein: add the paper's η₀·2.5φ to
    the solvent term of Eq. 7 (False = LF-DEM: η₀ only). engine: "jax" (this
    module, differentiable, any device) or "host" (the same step as compiled
    host code, :mod:`jaxsusp.host_step`: CPU, float64, single systems; needs
    solver="numba"; :func:`jaxsusp.engines.run_chunk` dispatches on it). solver: the two
    velocity solves as two CG runs ("sequential") or as one fused two-RHS CG
    ("fused": one loop for both vectors). preconditioner: block-Jacobi on
    particles, or on clusters of ≤ 2 ("pairs") / ≤ 4 ("clusters") particles
    joined by their stiffest pair blocks (:mod:`jaxsusp.preconditioners`).
    """

    force: ForceModel
    spec: nb.NeighbourSpec
    control: Literal["stress", "rate"] = "stress"
    einstein: bool = False
    cg_maxiter: int = 2000
    solver: Literal["sequential", "fused", "numba"] = "sequential"
    preconditioner: Literal["block_jacobi", "pairs", "clusters"] = "block_jacobi"
    engine: Literal["jax", "host"] = "jax"

    def __post_init__(self):
        check_engine(self.engine, self.solver)


class DynamicsParams(NamedTuple):
    """Dynamic parameters of the dynamics (stackable for ensembles).

    sigma: target shear stress in internal units F₀/a² (paper σ / 6π);
    shear_rate: imposed γ̇ (rate control); disp_max: largest non-affine or
    sliding displacement per step (LF-DEM 1e-3, in radius units); spring_dt:
    factor on the contact relaxation bound (0 disables it); overlap_max: the
    largest overlap/min radius tolerated before ``OVERLAP_TOO_LARGE``;
    cg_rtol: CG relative tolerance; dt_max: upper bound on dt.
    """

    force: ForceParams
    sigma: float = 100.0 / (6.0 * 3.141592653589793)
    shear_rate: float = 1.0
    disp_max: float = 1e-3
    spring_dt: float = 1.0
    overlap_max: float = 0.1
    cg_rtol: float = 1e-8
    dt_max: float = 1e-2


class SimState(NamedTuple):
    positions: jax.Array  # (N, 2)
    angles: jax.Array  # (N,)
    radii: jax.Array  # (N,)
    box: Box
    time: jax.Array
    step: jax.Array
    stretch: jax.Array  # (P,)
    nlist: nb.NeighbourList
    u_rate: jax.Array  # (N, 3) warm start: rate-proportional solution at unit rate
    u_0: jax.Array  # (N, 3) warm start: rate-independent solution
    shear_rate: jax.Array
    errors: jax.Array  # uint32 bitmask (sticky)


class StepRecord(NamedTuple):
    """Per-step observables (one value per step; stresses internal units, components xy)."""

    strain: jax.Array
    time: jax.Array
    dt: jax.Array
    shear_rate: jax.Array
    sigma_xy: jax.Array  # total shear stress
    sigma_hydro_xy: jax.Array  # rate-proportional part (solvent + lubrication + dashpots)
    sigma_contact_xy: jax.Array  # contact-spring virial
    sigma_repulsion_xy: jax.Array  # repulsion virial
    sigma_gu_xy: jax.Array  # −R_SU R_FU⁻¹ (F_c + F_r) term of Eq. 8
    n1: jax.Array  # σ_xx − σ_yy
    n2: jax.Array  # σ_yy − σ_zz
    eta_r: jax.Array
    n_contacts: jax.Array
    n_sliding: jax.Array
    n_nonsliding: jax.Array
    max_overlap: jax.Array  # max overlap / min(a_i, a_j)
    cg_iterations: jax.Array
    errors: jax.Array


def init_state(positions, radii, box: Box, spec: nb.NeighbourSpec, nlist: nb.NeighbourList) -> SimState:
    positions = jnp.asarray(positions)
    dt = positions.dtype
    n = positions.shape[0]
    nlist = nlist._replace(reference=jnp.asarray(nlist.reference, dt), reference_strain=jnp.asarray(nlist.reference_strain, dt))
    return SimState(
        positions=positions,
        angles=jnp.zeros(n, dt),
        radii=jnp.asarray(radii, dt),
        box=Box(jnp.asarray(box.lx, dt), jnp.asarray(box.ly, dt), jnp.asarray(box.strain, dt)),
        time=jnp.asarray(0.0, dt),
        step=jnp.asarray(0, jnp.int32),
        stretch=jnp.zeros(spec.capacity, dt),
        nlist=nlist,
        u_rate=jnp.zeros((n, 3), dt),
        u_0=jnp.zeros((n, 3), dt),
        shear_rate=jnp.asarray(0.0, dt),
        errors=jnp.asarray(0, jnp.uint32),
    )


def refresh(spec: nb.NeighbourSpec, state: SimState) -> SimState:
    """Rebuild the neighbour list at ``state`` and carry the contact history over."""
    new = nb.build(spec, state.positions, state.radii, state.box)
    return state._replace(nlist=new, stretch=remap_history(state.nlist, new, state.stretch))


_jitted_refresh: dict = register_cache({})


def refresh_jitted(spec: nb.NeighbourSpec):
    """``jax.jit(partial(refresh, spec))``, cached per spec (the host engine's list rebuild)."""
    f = _jitted_refresh.get(spec)
    if f is None:
        f = _jitted_refresh[spec] = jax.jit(partial(refresh, spec))
    return f


def flag_overflow(state: SimState, rec: StepRecord):
    bit = jnp.where(state.nlist.overflow, jnp.uint32(ErrorCode.PAIR_OVERFLOW), jnp.uint32(0))
    return state._replace(errors=state.errors | bit), rec._replace(errors=rec.errors | bit)


@jax.jit
def stack_trees(trees):
    """Pytrees of one structure → one pytree of stacked leaves (leading axis: the list's): per-step records
    into a chunk's record, states or parameters into an ensemble's."""
    return jax.tree.map(lambda *x: jnp.stack(x), *trees)


def stack_records(recs):
    """A list of per-step records → one record of stacked arrays (leading axis: steps)."""
    return stack_trees(recs)
