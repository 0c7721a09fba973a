"""The heap top pad set on import (jaxsusp._heap): values, the environment switch, bad input."""

import os
import subprocess
import sys

import pytest

from jaxsusp import _heap


def _glibc():
    return _heap._glibc() is not None


def test_keep_heap_sets_the_pad_on_glibc_and_validates():
    got = _heap.keep_heap(64 << 20)
    assert got == ((64 << 20) if _glibc() else None)
    assert _heap.keep_heap(0) is None  # glibc's default left alone
    for bad in (-1, 2**31, 1.5, "256", True):
        with pytest.raises(ValueError, match="top_pad must be an integer number of bytes in \\[0, 2\\*\\*31 - 1\\]"):
            _heap.keep_heap(bad)
    _heap.keep_heap(_heap.DEFAULT_TOP_PAD)


def _import_with(value):
    env = dict(os.environ, JAXSUSP_MALLOC_TOP_PAD=value, JAX_PLATFORMS="cpu")
    code = "import jaxsusp, jaxsusp._heap as h; print(h._from_environment())"
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)


def test_environment_switch_and_its_error():
    ok = _import_with("0")
    assert ok.returncode == 0 and ok.stdout.strip() == "None"
    if _glibc():
        assert _import_with(str(128 << 20)).stdout.strip() == str(128 << 20)
    bad = _import_with("lots")
    assert bad.returncode != 0 and "JAXSUSP_MALLOC_TOP_PAD must be an integer number of bytes" in bad.stderr


_PROBE = """
import ctypes, sys
import jaxsusp
class M(ctypes.Structure):
    _fields_ = [(k, ctypes.c_size_t) for k in ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks",
                                               "fsmblks", "uordblks", "fordblks", "keepcost")]
libc = ctypes.CDLL(None)
libc.mallinfo2.restype = M
libc.malloc.restype = ctypes.c_void_p
libc.free.argtypes = [ctypes.c_void_p]
blocks = [libc.malloc(64 * 1024) for _ in range(800)]  # 50 MiB in heap-sized pieces
for b in reversed(blocks):
    libc.free(b)
print(libc.mallinfo2().keepcost)  # the free top of the heap that was kept
"""


@pytest.mark.skipif(not _glibc(), reason="glibc only")
def test_the_pad_keeps_freed_memory_in_the_heap():
    def kept(value):
        env = dict(os.environ, JAXSUSP_MALLOC_TOP_PAD=value, JAX_PLATFORMS="cpu")
        out = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True)
        if out.returncode != 0 and "mallinfo2" in out.stderr:
            pytest.skip("glibc without mallinfo2")
        assert out.returncode == 0, out.stderr
        return int(out.stdout.strip())

    assert kept(str(256 << 20)) >= 50 << 20  # the 50 MiB stay for the next step
    assert kept("0") < 8 << 20  # glibc's default hands them back
