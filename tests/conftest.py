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
    import jaxsusp

    jaxsusp.clear_caches()  # JAX's and every jaxsusp cache of compiled programs
