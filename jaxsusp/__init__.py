"""jaxsusp: dense non-Brownian shear-thickening suspensions in 2D, in JAX.

Importing this package enables float64 (``jax_enable_x64``) unless the
environment already chose (see :mod:`jaxsusp._precision` and docs/conventions.md), and sets glibc's
heap top pad to 256 MiB (``JAXSUSP_MALLOC_TOP_PAD``; see :mod:`jaxsusp._heap`).
"""

from ._precision import _apply_default_policy
from ._heap import _from_environment as _keep_heap_from_environment

_apply_default_policy()
_keep_heap_from_environment()  # glibc's M_TOP_PAD: no page faults re-taking the step's buffers (jaxsusp._heap)

from . import sizes as sizes  # noqa: E402
from . import lees_edwards as lees_edwards  # noqa: E402
from . import neighbours as neighbours  # noqa: E402
from . import packing as packing  # noqa: E402
from ._precision import x64_enabled as x64_enabled  # noqa: E402
from .lees_edwards import Box as Box  # noqa: E402
from .runner import RunResult as RunResult  # noqa: E402
from .runner import run as run  # noqa: E402
from .scene import Scene as Scene  # noqa: E402
from .ensemble import run_ensemble as run_ensemble  # noqa: E402
from .sweep import SweepResult as SweepResult  # noqa: E402
from .sweep import phi_sweep as phi_sweep  # noqa: E402
from .sweep import sweep as sweep  # noqa: E402

__version__ = "0.1.0"

__all__ = ["sizes", "lees_edwards", "neighbours", "packing", "Box", "Scene", "run", "RunResult", "run_ensemble", "sweep", "phi_sweep", "SweepResult", "x64_enabled", "__version__"]
