"""The GPU benchmark suite's CPU path runs at a tiny size (so the prepared script is known to work)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))


import pytest


@pytest.mark.slow
def test_gpu_suite_tiny(capsys):
    import gpu_suite

    assert gpu_suite.main(["--tiny"]) == 0
    out = capsys.readouterr().out
    assert "| N = 64 | sequential |" in out and "| N = 64 | fused |" in out and "2 × 64 (vmap)" in out
