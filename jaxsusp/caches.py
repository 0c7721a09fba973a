"""jaxsusp's caches of compiled programs, and one call that drops them all.

Each module that keeps jitted functions per model (the step, the neighbour refresh, the snapshot evaluation,
the tangent step) registers its cache here. :func:`clear_caches` empties them and JAX's own caches: for long
sessions or test suites that compile many scenes (each shape, solver and preconditioner is a program).
"""

from __future__ import annotations

__all__ = ["register", "clear_caches"]

_REGISTRY: list[dict] = []


def register(cache: dict) -> dict:
    """Register a module's cache (a dict of compiled functions); returns it."""
    _REGISTRY.append(cache)
    return cache


def clear_caches() -> None:
    """Drop every compiled program jaxsusp and JAX hold (the next step compiles again)."""
    import jax

    jax.clear_caches()
    for cache in _REGISTRY:
        cache.clear()
