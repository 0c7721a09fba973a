"""The GPU benchmark suite's CPU path runs at a tiny size (so the prepared script is known to work), as a process:
no test imports a script."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_gpu_suite_tiny():
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "gpu_suite.py"), "--tiny"], capture_output=True,
                         text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "| N = 64 | sequential |" in out.stdout and "| N = 64 | fused |" in out.stdout
    assert "2 × 64 (vmap)" in out.stdout
