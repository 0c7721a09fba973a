import os

os.environ.setdefault("MPLBACKEND", "Agg")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import pytest  # noqa: E402


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_programs():
    """Drop JAX's compiled-program caches after each test module: the suite compiles hundreds of
    programs (every scene shape, solver and preconditioner variant), and one process holding all of
    them grows large enough that XLA:CPU crashed compiling a late one (segfault seen once in CI)."""
    yield
    jax.clear_caches()
    from jaxsusp import dynamics, state

    dynamics._jitted_steps.clear()
    state._jitted_refresh.clear()
    from jaxsusp import runner

    runner._snapshot_eval.clear()
    from jaxsusp import tangent

    tangent._steps.clear()
