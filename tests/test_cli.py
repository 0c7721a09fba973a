import json

import h5py
import numpy as np
import pytest

from jaxsusp.cli import config_to_scene, main


def test_demo_packing_only_writes_results_and_figure(tmp_path):
    rc = main(["demo", "--packing-only", "--out", str(tmp_path), "--n", "120", "--phi", "0.7"])
    assert rc == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["converged"] and summary["max_overlap_ratio"] < 1e-3
    with h5py.File(tmp_path / "packing.h5") as f:
        pos = f["particles/suspension/position"][()]
        rad = f["particles/suspension/radius"][()]
        edges = f["particles/suspension/box/edges"][()]
    assert pos.shape == (120, 2) and rad.shape == (120,)
    assert abs(np.pi * np.sum(rad**2) / (edges[0, 0] * edges[1, 1]) - 0.7) < 1e-12
    assert (tmp_path / "packing.png").stat().st_size > 1000


# the demo's simulation (files, η_r, figures) is tested in tests/test_first_hour.py
# (test_demo_figures_have_legends_titles_and_the_window), one run for both


@pytest.mark.slow  # heavy (30-60 s); the path it drives is covered in the default run: CI's 20-minute budget
def test_run_from_toml(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    np.savetxt(tmp_path / "radii.txt", np.r_[np.ones(20), 1.4 * np.ones(20)])
    cfg.write_text(
        f"""
[scene]
phi = 0.72
radii_file = "{tmp_path / 'radii.txt'}"
sigma = 100
seed = 2
[run]
strain = 0.005
out = "{tmp_path / 'r.h5'}"
chunk = 20
"""
    )
    assert main(["run", str(cfg), "--quiet"]) == 0
    assert "eta_r =" in capsys.readouterr().out
    with h5py.File(tmp_path / "r.h5") as f:
        assert f["rheology/eta_r"].shape[0] > 0
        assert f["snapshots/000000/radii"].shape == (40,)


@pytest.mark.parametrize(
    "cfg,match",
    [
        ({"scene": {"n": 10}, "run": {}}, "strain"),
        ({"scene": {"n": 10, "colour": 1}, "run": {"strain": 1}}, "unknown scene keys"),
        ({"scene": {"n": 10}, "run": {"strain": 1, "speed": 2}}, "unknown \\[run\\] keys"),
        ({"scenery": {}}, "unknown config tables"),
        ({"scene": {"n": 10, "phi": 2.0}, "run": {"strain": 1}}, "phi"),
    ],
)
def test_bad_config(cfg, match):
    with pytest.raises(ValueError, match=match):
        config_to_scene(cfg)


def test_demo_bad_input_is_a_clear_error(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path), "--phi", "1.5"]) == 2
    assert "phi must be in (0, 0.9]" in capsys.readouterr().err


def test_scene_flags_are_built_from_the_scene_fields():
    """The scripts' one flag builder: types, Literal choices, bools and sweeps from Scene's own fields."""
    import pytest

    from jaxsusp import Scene
    from jaxsusp.config import scene_flags, scene_kwargs, script_parser

    ap = script_parser("doc", scene_flags(n=100, phi=0.78, sizes="normal-0.2", solver="sequential", einstein=False,
                                          many=("phi",)) + [("--strain", {"type": float, "default": 1.0})])
    a = ap.parse_args(["--n", "64", "--phi", "0.7", "0.72", "--solver", "numba", "--einstein"])
    assert a.n == 64 and a.phi == [0.7, 0.72] and a.solver == "numba" and a.einstein is True and a.strain == 1.0
    kw = scene_kwargs(a, "n", "sizes", "solver", "einstein")
    assert Scene(phi=0.7, **kw).n == 64
    with pytest.raises(SystemExit):
        ap.parse_args(["--solver", "nope"])  # the Literal's choices
    with pytest.raises(SystemExit):
        ap.parse_args(["--n", "1.5"])  # an int field
    with pytest.raises(ValueError, match="not a Scene field"):
        scene_flags(bogus=1)
