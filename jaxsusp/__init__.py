"""jaxsusp: dense non-Brownian shear-thickening suspensions in 2D, in JAX.

Importing this package enables float64 (``jax_enable_x64``) unless the
environment already chose (see :mod:`jaxsusp._precision` and docs/conventions.md), and sets glibc's
heap top pad to 256 MiB (``JAXSUSP_MALLOC_TOP_PAD``; see :mod:`jaxsusp._heap`).

The public names are loaded on first use (PEP 562), so ``import jaxsusp`` itself does not import JAX:
``jaxsusp --help`` and ``--version`` answer at once. Where JAX is not imported yet the float64 choice is
handed to it through ``JAX_ENABLE_X64`` (read when JAX is imported); where it is, the config is updated.
"""

import os as _os
import sys as _sys
import types as _types

from ._heap import _from_environment as _keep_heap_from_environment

__version__ = "0.1.0"


def _apply_x64_policy() -> None:
    if "JAX_ENABLE_X64" in _os.environ:  # the user chose
        return
    if _os.environ.get("JAXSUSP_X64", "1").strip().lower() in ("0", "false", "no", "off"):
        return
    if "jax" in _sys.modules:
        from ._precision import _apply_default_policy

        _apply_default_policy()
    else:
        _os.environ["JAX_ENABLE_X64"] = "1"  # read by JAX's config when it is imported


_apply_x64_policy()
_keep_heap_from_environment()  # glibc's M_TOP_PAD: no page faults re-taking the step's buffers (jaxsusp._heap)

_LAZY = {
    "sizes": (".sizes", None),
    "lees_edwards": (".lees_edwards", None),
    "neighbours": (".neighbours", None),
    "packing": (".packing", None),
    "x64_enabled": ("._precision", "x64_enabled"),
    "Box": (".lees_edwards", "Box"),
    "RunResult": (".runner", "RunResult"),
    "run": (".runner", "run"),
    "Scene": (".scene", "Scene"),
    "run_ensemble": (".ensemble", "run_ensemble"),
    "SweepResult": (".sweep", "SweepResult"),
    "phi_sweep": (".sweep", "phi_sweep"),
    "sweep": (".sweep", "sweep"),
    "initial_state": (".runner", "initial_state"),
    "clear_caches": (".caches", "clear_caches"),
    "make_step": (".dynamics", "make_step"),
    "evaluate": (".dynamics", "evaluate"),
    "SimState": (".state", "SimState"),
    "StepRecord": (".state", "StepRecord"),
    "DynamicsModel": (".state", "DynamicsModel"),
    "DynamicsParams": (".state", "DynamicsParams"),
    "pair_physics": (".pair_physics", None),
    "sensitivity": (".tangent", "sensitivity"),
    "Sensitivity": (".tangent", "Sensitivity"),
}

__all__ = ["sizes", "lees_edwards", "neighbours", "packing", "Box", "Scene", "run", "RunResult", "run_ensemble", "sweep",
           "phi_sweep", "SweepResult", "sensitivity", "Sensitivity", "initial_state", "clear_caches", "make_step", "evaluate", "SimState",
           "StepRecord", "DynamicsModel", "DynamicsParams", "pair_physics", "x64_enabled", "__version__"]


def __getattr__(name):
    if name not in _LAZY:
        raise AttributeError(f"module 'jaxsusp' has no attribute {name!r}")
    import importlib

    module, attr = _LAZY[name]
    mod = importlib.import_module(module, __name__)
    value = mod if attr is None else getattr(mod, attr)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))


class _Package(_types.ModuleType):
    """``jaxsusp.sweep`` is the function, as it always was, although a submodule has the same name: importing
    the submodule ``jaxsusp.sweep`` (which sets the package attribute to the module) keeps the function there."""

    def __setattr__(self, name, value):
        if name == "sweep" and isinstance(value, _types.ModuleType) and hasattr(value, "sweep"):
            value = value.sweep
        super().__setattr__(name, value)


_sys.modules[__name__].__class__ = _Package
