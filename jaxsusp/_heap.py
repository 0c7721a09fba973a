"""The C heap's top pad: keep freed memory for the next step instead of handing it back to the system.

A jitted step frees and re-allocates the same tens of MB of buffers (XLA's temporaries, the host
solver's operands) every step. glibc's ``malloc`` returns the top of the heap to the system once more
than its trim threshold is free (``M_TOP_PAD``, default 128 KiB, is what it keeps), so above a size
the next step takes all of those pages again as page faults. At N = 8000 that is ≈ 40 % of a step
(BENCHMARKS.md, "The heap's top pad"); below N ≈ 4000 the churn stays under glibc's thresholds and
nothing changes. Importing :mod:`jaxsusp` therefore sets ``M_TOP_PAD`` to 256 MiB where the C library
is glibc (a no-op elsewhere); the resident memory may stay up to that much above its minimum.

``JAXSUSP_MALLOC_TOP_PAD`` in the environment sets another value in bytes (``0`` leaves glibc's
default); :func:`keep_heap` sets it at run time.
"""

from __future__ import annotations

import ctypes
import os
import sys

DEFAULT_TOP_PAD = 256 << 20
_M_TOP_PAD = -2  # glibc's mallopt parameter number (malloc.h)
_MAX = 2**31 - 1  # mallopt takes a C int


def _glibc():
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(None)
        libc.gnu_get_libc_version.restype = ctypes.c_char_p
        libc.gnu_get_libc_version()  # glibc only (musl has no such symbol)
        return libc
    except (OSError, AttributeError):
        return None


def keep_heap(top_pad: int = DEFAULT_TOP_PAD) -> int | None:
    """Set glibc's ``M_TOP_PAD`` to ``top_pad`` bytes (0 ≤ top_pad ≤ 2³¹ − 1; 0: glibc's default).

    Returns the value set, or None where the C library is not glibc or ``top_pad`` is 0.
    """
    if isinstance(top_pad, bool) or not isinstance(top_pad, int) or not 0 <= top_pad <= _MAX:
        raise ValueError(f"top_pad must be an integer number of bytes in [0, 2**31 - 1], got {top_pad!r}")
    libc = _glibc()
    if libc is None or top_pad == 0:
        return None
    if libc.mallopt(ctypes.c_int(_M_TOP_PAD), ctypes.c_int(top_pad)) != 1:
        raise OSError(f"mallopt(M_TOP_PAD, {top_pad}) was refused")
    return top_pad


def _from_environment() -> int | None:
    raw = os.environ.get("JAXSUSP_MALLOC_TOP_PAD")
    if raw is None:
        return keep_heap(DEFAULT_TOP_PAD)
    try:
        value = int(raw.strip())
    except ValueError:
        value = -1
    if not 0 <= value <= _MAX:
        raise ValueError(f"JAXSUSP_MALLOC_TOP_PAD must be an integer number of bytes in [0, 2**31 - 1], got {raw!r}")
    return keep_heap(value)
