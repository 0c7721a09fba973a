"""The README's differentiable-core example runs as printed, and its gradient is the finite difference."""

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[1] / "README.md"


def _example() -> str:
    text = README.read_text()
    m = re.search(r"<!-- README-grad-example -->\s*```python\n(.*?)```", text, re.S)
    assert m, "README.md lost its gradient example (marker <!-- README-grad-example -->)"
    return m.group(1)


def test_the_readme_gradient_example_equals_a_finite_difference(capsys):
    code = _example()
    ns: dict = {}
    exec(compile(code, "README.md", "exec"), ns)
    printed = float(capsys.readouterr().out.split()[-1])
    f = ns["mean_rate"]
    h = 1e-4 * 100.0
    fd = (float(f(100.0 + h)) - float(f(100.0 - h))) / (2 * h)
    assert np.isfinite(printed) and printed != 0.0
    np.testing.assert_allclose(printed, fd, rtol=1e-6)


def test_the_readme_sensitivity_call_finds_its_windows_in_the_run_above_it():
    """The Use section's ``sensitivity`` call asks for windows that the run printed above it (its strain, the
    runner's default snapshot interval) can start: the selection rule itself, without running the windows."""
    import inspect

    from jaxsusp import run
    from jaxsusp.tangent import window_starts

    text = README.read_text()
    strain = float(re.search(r"res = run\(scene, strain=([\d.]+), out=\"out/lognormal_078.h5\"\)", text).group(1))
    m = re.search(r"<!-- README-sensitivity-example -->\s*```python\n(.*?)```", text, re.S)
    assert m, "README.md lost its sensitivity example (marker <!-- README-sensitivity-example -->)"
    call = re.search(r"sensitivity\(\"out/lognormal_078.h5\", .*?, window=([\d.]+), windows=(\d+)"
                     r"(?:, transient=([\d.]+))?\)", m.group(1))
    assert call, m.group(1)
    window, windows = float(call.group(1)), int(call.group(2))
    transient = float(call.group(3)) if call.group(3) else 0.5 * strain  # sensitivity's default: half the run
    every = inspect.signature(run).parameters["snapshot_interval"].default
    snaps = np.arange(1, int(round(strain / every)) + 1) * every  # the runner snapshots every interval
    sel = window_starts(snaps, transient, window, windows)
    assert len(sel) == windows and np.all(np.diff(snaps[sel]) >= window)
