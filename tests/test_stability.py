"""Stability grid corner cells at tiny size (the grid's own code path, analysis.stability_grid) and its report."""

import math
from pathlib import Path

import pytest

import jaxsusp  # noqa: F401

ROOT = Path(__file__).resolve().parents[1]


def _grid():
    from analysis import stability_grid

    return stability_grid


def test_tiny_design_covers_the_corners():
    g = _grid()
    cells = g.design(tiny=True)
    corners = {(c["phi"], c["sigma"]) for c in cells if c["group"] == "corner"}
    assert corners == {(0.40, 1.0), (0.40, 1000.0), (0.86, 1.0), (0.86, 1000.0)}
    full = g.design()
    assert len({c["cell"] for c in full}) == len(full)
    plane = {(c["phi"], c["sigma"]) for c in full if c["group"] == "plane"}
    assert plane == {(p, s) for p in g.PHIS for s in g.SIGMAS}
    for axis in ("kn", "mu", "sizes", "setting", "float32"):
        pts = {(c["phi"], c["sigma"]) for c in full if c["group"] == axis}
        assert {(0.40, 1.0), (0.40, 1000.0), (0.86, 1.0), (0.86, 1000.0)} <= pts


@pytest.mark.slow  # 100 s; jamming (test_jamming_and_scene_input) and the power balance (test_dynamics) run by default
@pytest.mark.parametrize("phi, sigma, outcome", [(0.86, 1000.0, "jammed")])
def test_corner_cells_finish_finite_with_a_closed_power_balance(tmp_path, phi, sigma, outcome):
    """The stiffest, densest corner (the others run in scripts/stability_grid.py; a flowing cell is any run test)."""
    g = _grid()
    cell = next(c for c in g.design(tiny=True) if (c["phi"], c["sigma"]) == (phi, sigma))
    row = g.run_cell(dict(cell, strain=0.02), tmp_path, budget=600.0)
    assert row["outcome"] == outcome
    assert row["nonfinite"] == 0 and row["recoveries"] == 0
    assert abs(row["power_residual_exact"]) < 1e-9  # the state's forces, velocities and stress are consistent
    assert row["steps"] > 0 and row["dt_min"] > 0 and math.isfinite(row["max_overlap"])
    if outcome == "jammed":
        assert row["strain"] < 0.02 and row["eta_r"] > 1e3
    else:
        assert row["strain"] >= 0.02 and 1 < row["eta_r"] < 10


def test_report_writes_tables_and_figures(tmp_path):
    g = _grid()
    from analysis.stability import summary, write_report

    rows = []
    for k, c in enumerate(g.design()[:12]):
        r = {key: c.get(key, "") for key in g.COLUMNS}
        r.update(kn=c["kn_ratio"] * c["sigma"], outcome=["done", "jammed", "refused"][k % 3], strain=1.0, steps=100,
                 steps_per_strain=1e4, nonfinite=0, recoveries=k % 2, cg_failures=0, max_overlap=0.05, dt_min=1e-4,
                 power_residual=1e-5, power_residual_exact=1e-14, eta_r=100.0, z=3.0, cpu_seconds=10.0)
        rows.append(r)
    res = tmp_path / "results"
    g.write_cells(res / "cells.csv", rows)
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "stability.md").write_text("# page\n<!-- grid-table -->\nold\n<!-- /grid-table -->\ntail\n")
    s = write_report(res, docs)
    assert s["cells"] == 12 and s["refused"] == 4 and s["nonfinite_cells"] == 0 and s["recoveries"] == 4
    page = (docs / "stability.md").read_text()
    assert "old" not in page and "12 cells" in page and page.endswith("<!-- /grid-table -->\ntail\n")
    assert (docs / "figures" / "stability_plane.png").stat().st_size > 10_000
    assert (docs / "figures" / "stability_lines.png").stat().st_size > 10_000
    assert summary([])["cells"] == 0
