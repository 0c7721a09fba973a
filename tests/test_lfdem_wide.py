"""scripts/lfdem_wide.py: the initial configuration it writes for LF-DEM is the jaxsusp packing (radii, φ, no
overlap), and its analysis of LF-DEM's output reproduces the numbers of the shared N = 500 reference
(../shared/reference/lfdem_n500/phi0.78/summary.json, computed there independently)."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "lfdem_wide.py"
REF = ROOT.parent / "shared" / "reference" / "lfdem_n500" / "phi0.78"


def test_init_writes_the_jaxsusp_packing(tmp_path):
    out = tmp_path / "D2N500.dat"
    r = subprocess.run([sys.executable, str(SCRIPT), "init", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    head = out.read_text().splitlines()[1].lstrip("# ").split()
    n, phi, lx, lz = int(head[0]), float(head[2]), float(head[3]), float(head[5])
    rows = np.loadtxt(out, comments="#")
    assert n == 500 and rows.shape == (500, 4) and np.all(rows[:, 1] == 0)  # LF-DEM's x-z plane
    assert np.pi * np.sum(rows[:, 3] ** 2) / (lx * lz) == pytest.approx(0.78, abs=1e-9) and phi == pytest.approx(0.78)
    radii = np.sort(rows[:, 3])
    assert radii[-1] / radii[0] > 9  # the widest row
    assert np.all((rows[:, 0] >= 0) & (rows[:, 0] < lx) & (rows[:, 2] >= 0) & (rows[:, 2] < lz))


@pytest.mark.skipif(not REF.exists(), reason="needs ../shared/reference/lfdem_n500")
def test_analyse_reproduces_the_shared_reference(tmp_path):
    out = tmp_path / "s.json"
    r = subprocess.run([sys.executable, str(SCRIPT), "analyse", str(REF), "--out", str(out)], capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stderr
    got, ref = json.loads(out.read_text()), json.loads((REF / "summary.json").read_text())
    assert got["eta_r"][0] == pytest.approx(ref["eta_r"], rel=1e-6)  # the same data_ column and window
    assert got["Z"][0] == pytest.approx(ref["Z"], rel=1e-3)
    # the force-based classifier: sliding fraction 0.2245 and f_rig 0.005 ± 0.001 in the reference's README
    assert got["rigidity_forces"]["sliding_fraction"][0] == pytest.approx(ref["sliding_frac_corrected"], abs=0.01)
    assert abs(got["rigidity_forces"]["f_rig"][0] - ref["f_excl_corrected"]) < 3 * ref["f_excl_corrected_se"]
    assert got["rigidity_raw"]["sliding_fraction"][0] == pytest.approx(ref["sliding_frac"], abs=0.01)
    assert got["classifier_check_state3_on_cone_fraction"] > 0.99
    # overlaps from the gap column and from the positions agree (two routes to one number)
    assert got["max_abs_h_gap_minus_pos"] < 1e-3
