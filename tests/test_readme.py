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
