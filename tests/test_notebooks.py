"""The sweep notebooks execute top to bottom at their tiny default size (PAPER_SIZE = False)."""

import shutil
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"


@pytest.mark.slow
@pytest.mark.parametrize("name", ["quickstart.ipynb", "phi_sweep_maron_pierce.ipynb", "rigidity_sweep.ipynb"])
def test_notebook_executes(name, tmp_path):
    shutil.copy(NOTEBOOKS / name, tmp_path / name)
    nb = nbformat.read(tmp_path / name, as_version=4)
    assert "PAPER_SIZE = False" in "".join(c.source for c in nb.cells if c.cell_type == "code")
    nbclient.NotebookClient(nb, timeout=900, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.output_type == "error"]
    assert not errors
    assert list((tmp_path / "out").glob("*.png")), "the notebook wrote no figure"
