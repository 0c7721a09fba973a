import json

import numpy as np
import pytest

from jaxsusp import Scene, run
from jaxsusp.cli import main


@pytest.mark.slow  # heavy (30-60 s); the path it drives is covered in the default run: CI's 20-minute budget
def test_analyse_prints_table_and_writes_figures(tmp_path, capsys):
    paths = []
    for phi in (0.74, 0.77, 0.80):
        p = tmp_path / f"r{phi}.h5"
        run(Scene(n=40, phi=phi, sigma=100.0, seed=1), 0.012, p, chunk=40, snapshot_interval=0.002)
        paths.append(str(p))
    out = tmp_path / "an"
    assert main(["analyse", *paths, "--out", str(out), "--transient", "0.0"]) == 0
    text = capsys.readouterr().out
    assert "f_rig" in text and "eta_r" in text
    rows = json.loads((out / "table.json").read_text())
    assert [r["phi"] for r in rows] == [0.74, 0.77, 0.80]
    for r in rows:
        assert 0 <= r["f_rig"] <= 1 and r["n_snapshots"] >= 2 and r["eta_r"] > 1
        # Eq. 13 as written is N f (1 - f) identically
        assert np.isclose(r["chi_eq13"], 40 * r["f_rig"] * (1 - r["f_rig"]))
    for name in ("rigidity.png", "viscosity.png"):
        assert (out / name).stat().st_size > 1000
    assert len(list(out.glob("snapshot_*.png"))) == 3


def test_the_analysis_face_resolves_every_name():
    """analysis/__init__ exports the functions a user calls; each is the module's own object."""
    import importlib

    import analysis

    assert len(analysis.__all__) >= 15
    for name in analysis.__all__:
        value = getattr(analysis, name)
        module = analysis._LAZY[name]
        if module is None:
            assert value is importlib.import_module(f"analysis.{name}")
        else:
            assert value is getattr(importlib.import_module(f"analysis{module}"), name)
            assert callable(value)
    try:
        analysis.no_such_name
    except AttributeError as e:
        assert "no_such_name" in str(e)
    else:
        raise AssertionError("unknown names must raise AttributeError")
