"""Warnings that point at the user's line, not at ours.

``warnings.warn(..., stacklevel=k)`` names the frame ``k`` calls up, which depends on how deep inside
the package the warning is raised (``run`` → ``_run_locked`` → a watcher): a fixed ``k`` echoes an
internal source line such as ``return _run_locked(...)``. :func:`warn` walks up to the first frame
outside the ``jaxsusp`` package instead (Python 3.12's ``skip_file_prefixes``, written for 3.10+).
"""

from __future__ import annotations

import os
import sys
import warnings

__all__ = ["warn"]

_PACKAGE = os.path.dirname(os.path.abspath(__file__)) + os.sep


def warn(message: str, category: type[Warning] = RuntimeWarning) -> None:
    """``warnings.warn(message, category)`` attributed to the first caller outside the package."""
    frame, level = sys._getframe(1), 2
    while frame is not None and os.path.abspath(frame.f_code.co_filename).startswith(_PACKAGE):
        frame, level = frame.f_back, level + 1
    warnings.warn(message, category, stacklevel=level if frame is not None else 2)
