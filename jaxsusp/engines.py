"""The engine choice, made once: a chunk of steps of either engine with the same state and records.

``DynamicsModel.engine`` names it: ``"jax"`` (:mod:`jaxsusp.dynamics`: differentiable, any device, ensembles)
or ``"host"`` (:mod:`jaxsusp.host_step`: compiled host code, CPU, float64, single systems). Both engines share
their types from :mod:`jaxsusp.state` and never import each other; everything above them (the runner, the
benchmarks, the tests) calls :func:`run_chunk` here.
"""

from __future__ import annotations

from .state import DynamicsModel, DynamicsParams, SimState

__all__ = ["run_chunk"]


def run_chunk(model: DynamicsModel, state: SimState, params: DynamicsParams, n_steps: int):
    """``n_steps`` steps of ``model``'s engine from ``state``: (final state, stacked StepRecord)."""
    if model.engine == "host":
        from . import host_step  # numba is an optional extra: imported when a host model asks for it

        return host_step.run_chunk(model, state, params, n_steps)
    from . import dynamics

    return dynamics.run_chunk(model, state, params, n_steps)
