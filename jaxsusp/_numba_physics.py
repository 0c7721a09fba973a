"""numba's view of :mod:`jaxsusp.pair_physics`: the same functions compiled per pair (the host engine).

:mod:`jaxsusp.pair_physics` is written with plain arithmetic and nine :mod:`jax.numpy` functions
(:data:`~jaxsusp.pair_physics.JNP_FUNCTIONS`). Here numba is taught those nine on scalars (``overload``:
the jax functions themselves are never called inside compiled code) and every function of
:mod:`jaxsusp.pair_physics` is registered as jitable, so host kernels call ``pair_physics.f(...)`` — the one
source — and numba inlines it. Private: imported by :mod:`jaxsusp.host_step` only (numba is the
``fast-cpu`` extra).

numba's on-disk cache follows the source of the kernel it compiles, not of its callees: :func:`stamp` gives
the hash of this module's and :mod:`jaxsusp.pair_physics`' sources, which :mod:`jaxsusp.host_step` checks
against the cache before it loads compiled kernels.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import jax.numpy as jnp
import numpy as np
from numba.extending import overload, register_jitable

from . import pair_physics

__all__ = ["stamp"]


@overload(jnp.where)
def _where(c, a, b):
    return lambda c, a, b: a if c else b


@overload(jnp.log)
def _log(x):
    return lambda x: math.log(x)


@overload(jnp.exp)
def _exp(x):
    return lambda x: math.exp(x)


@overload(jnp.sqrt)
def _sqrt(x):
    return lambda x: math.sqrt(x)


@overload(jnp.abs)
def _abs(x):
    return lambda x: abs(x)


@overload(jnp.sign)
def _sign(x):
    return lambda x: 1.0 if x > 0 else (-1.0 if x < 0 else 0.0 * x)


@overload(jnp.maximum)
def _maximum(a, b):  # jnp.maximum propagates NaN: so does this
    return lambda a, b: a if (a >= b or a != a) else b


@overload(jnp.minimum)
def _minimum(a, b):
    return lambda a, b: a if (a <= b or a != a) else b


@overload(jnp.round)
def _round(x):  # half to even, as jnp.round
    return lambda x: np.rint(x)


OVERLOADED = ("where", "log", "exp", "sqrt", "abs", "sign", "maximum", "minimum", "round")
assert OVERLOADED == pair_physics.JNP_FUNCTIONS

for _f in list(vars(pair_physics).values()):  # public and private formulas alike (they call each other)
    if callable(_f) and getattr(_f, "__module__", None) == pair_physics.__name__:
        register_jitable(_f)


def stamp(*modules) -> str:
    """Hash of the sources numba compiles into a kernel beyond the kernel's own file: this module,
    :mod:`jaxsusp.pair_physics` and ``modules``."""
    h = hashlib.sha256()
    for p in (Path(__file__), Path(pair_physics.__file__), *(Path(m.__file__) for m in modules)):
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def flush_if_stale(dispatchers, name: str, *modules) -> bool:
    """Empty the on-disk caches of ``dispatchers`` (numba functions with ``cache=True``) when the callee
    sources have changed since they were compiled (numba itself would load the stale code); the stamp is
    kept beside the cache as ``<name>.deps``. Returns whether it flushed."""
    caches = [d._cache for d in dispatchers if getattr(d, "_cache", None) is not None]
    if not caches:
        return False
    now = stamp(*modules)
    marker = Path(caches[0].cache_path) / f"{name}.deps"
    try:
        if marker.read_text() == now:
            return False
    except OSError:
        pass
    for c in caches:
        c.flush()
    try:
        marker.write_text(now)
    except OSError:  # a read-only install: the caches were flushed, nothing to remember
        pass
    return True
