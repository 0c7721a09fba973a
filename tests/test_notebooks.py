"""The stored notebooks: their code is what scripts/make_notebooks.py writes, they carry their figures, and the
current code runs them top to bottom at the tiny size (SIZE = "tiny"). The stored outputs themselves are made at
SIZE = "small" by ``python scripts/make_notebooks.py`` (minutes), the documented command that regenerates them."""

import base64
import subprocess
import sys
import re
import shutil
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"
SWEEP_NOTEBOOKS = ["quickstart.ipynb", "phi_sweep_maron_pierce.ipynb", "rigidity_sweep.ipynb", "calibrate_friction.ipynb"]


def _check(name):
    """scripts/make_notebooks.py --check (run as a process: no test imports a script)."""
    return subprocess.run([sys.executable, str(ROOT / "scripts" / "make_notebooks.py"), "--check", "--only", name],
                          capture_output=True, text=True)


def _images(nb):
    return [o["data"]["image/png"] for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
            if "data" in o and "image/png" in o["data"]]


@pytest.mark.parametrize("name", SWEEP_NOTEBOOKS)
def test_stored_notebook_is_the_generators_and_has_its_figures(name):
    stored = nbformat.read(NOTEBOOKS / name, as_version=4)
    out = _check(name)
    assert out.returncode == 0, out.stdout + out.stderr
    assert 'SIZE = "small"' in stored.cells[1].source
    errors = [o for c in stored.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.output_type == "error"]
    assert not errors
    assert all(c.get("execution_count") for c in stored.cells if c.cell_type == "code"), "stored unexecuted"
    images = _images(stored)
    assert images and all(base64.b64decode(i)[:8] == b"\x89PNG\r\n\x1a\n" and len(i) > 20000 for i in images)


def test_stored_fss_notebook_has_its_figure():
    stored = nbformat.read(NOTEBOOKS / "fss_percolation.ipynb", as_version=4)
    assert _images(stored)


@pytest.mark.parametrize("name", SWEEP_NOTEBOOKS)
def test_notebook_executes_at_the_tiny_size(name, tmp_path):
    nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    first = nb.cells[1]
    assert 'SIZE = "small"' in first.source
    first.source = re.sub(r'SIZE = "small"', 'SIZE = "tiny"', first.source, count=1)
    for c in nb.cells:
        if c.cell_type == "code":
            c.outputs = []
    shutil.copy(NOTEBOOKS / name, tmp_path / name)
    nbclient.NotebookClient(nb, timeout=900, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.output_type == "error"]
    assert not errors, errors
    assert list((tmp_path / "out").glob("*.png")), "the notebook wrote no figure"
    assert _images(nb), "the notebook displayed no figure"
