"""LF-DEM reader: `jaxsusp analyse` on an LF-DEM folder, inferred k_n and μ, and clear errors for bad files."""

import glob
import shutil
from pathlib import Path

import numpy as np
import pytest

from analysis import lfdem

SHARED = Path(__file__).resolve().parents[2] / "shared" / "reference" / "lfdem_n500"
pytestmark = pytest.mark.skipif(not SHARED.exists(), reason="../shared/reference/lfdem_n500 not present")


def test_analyse_reads_an_lfdem_folder_with_classified_labels(tmp_path, capsys):
    from jaxsusp.cli import main

    assert main(["analyse", str(SHARED / "phi0.80"), "--out", str(tmp_path), "--transient", "1"]) == 0
    out = capsys.readouterr().out
    assert "force-based classifier" in out and "kn 1999.8" in out and "mu 0.5" in out
    import json

    row = json.loads((tmp_path / "table.json").read_text())[0]
    assert row["phi"] == pytest.approx(0.8) and row["n_snapshots"] == 39
    assert row["eta_r"] == pytest.approx(1101.25, abs=0.01)  # summary.json of the reference run
    assert 0.2 < row["f_rig"] < 0.4  # the raw column gives 0.84
    assert main(["analyse", str(SHARED / "phi0.80"), "--out", str(tmp_path), "--transient", "1",
                 "--lfdem-states", "raw"]) == 0
    raw = json.loads((tmp_path / "table.json").read_text())[0]
    assert raw["f_rig"] == pytest.approx(0.844, abs=0.005) and "as written" in raw["labels"]["labels"]


def _copy(tmp_path, name):
    src = glob.glob(str(SHARED / "phi0.78" / f"{name}_*"))[0]
    dst = tmp_path / Path(src).name
    shutil.copy(src, dst)
    return dst


def test_truncated_int_file_names_file_and_line(tmp_path):
    f = _copy(tmp_path, "int")
    lines = f.read_text().splitlines(keepends=True)
    k = next(i for i, line in enumerate(lines) if line.strip() and not line.startswith("#")) + 3
    lines[k] = " ".join(lines[k].split()[:7]) + "\n"  # a row cut short
    f.write_text("".join(lines))
    with pytest.raises(lfdem.LFDEMFormatError, match=rf"{f.name}:{k + 1}: expected 15 columns, found 7"):
        lfdem.read_int(f)


def test_unknown_layout_is_refused(tmp_path):
    f = _copy(tmp_path, "int")
    f.write_text(f.read_text().replace("#3: contact state", "#3: something else", 1))
    with pytest.raises(lfdem.LFDEMFormatError, match="unknown LF-DEM layout: column 3"):
        lfdem.read_int(f)


def test_find_runs_and_missing_folder(tmp_path):
    runs = lfdem.find_runs(SHARED / "phi0.78")
    assert len(runs) == 1 and runs[0]["par"] and runs[0]["int"] and runs[0]["data"]
    assert lfdem.find_runs(runs[0]["int"])[0]["par"] == runs[0]["par"]
    with pytest.raises(lfdem.LFDEMFormatError, match="no LF-DEM output files"):
        lfdem.find_runs(tmp_path)


def test_frame_conversion():
    p = lfdem.read_par(glob.glob(str(SHARED / "phi0.78" / "par_*"))[0])[0]
    # LF-DEM's box is centred; a free particle in shear has ω_y = +γ̇/2 there, ω_z = −γ̇/2 here
    assert np.all(np.abs(p.positions) <= 0.5 * p.lx + 1e-3)
    assert np.mean(p.omega) == pytest.approx(-0.5 * p.shear_rate, rel=0.3)
