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
    assert np.all((rows[:, 0] >= 0) & (rows[:, 0] < lx) & (rows[:, 2] >= 0) & (rows[:, 2] < lz))
    # the jaxsusp packing itself: the same radii in the same order, the same positions (wrapped), no overlap
    from jaxsusp.runner import initial_state
    from jaxsusp.sizes import preset
    from jaxsusp import Scene
    from analysis.structure import min_image_np

    r = np.asarray(preset("normal-0.48", 500, seed=3), float)
    sc = Scene(n=500, phi=0.78, sigma=100, kn=2000, mu=0.5, kt_ratio=0.9, sizes="normal-0.48",
               radius_scale=float(1 / np.sqrt(np.mean(r**2))), seed=3, disp_max=2e-3, cg_rtol=1e-4)
    state = initial_state(sc)[0]
    np.testing.assert_allclose(rows[:, 3], np.asarray(state.radii), rtol=1e-14)
    pos = np.asarray(state.positions, float)
    np.testing.assert_allclose(rows[:, [0, 2]], np.mod(pos, [lx, lz]), rtol=0, atol=1e-12)
    assert rows[:, 3].max() / rows[:, 3].min() > 9  # the widest row
    d = min_image_np(state.box, pos[None, :, :] - pos[:, None, :])
    gap = np.hypot(d[..., 0], d[..., 1]) - (rows[:, 3][:, None] + rows[:, 3][None, :])
    assert np.min(gap[np.triu_indices(500, 1)]) > -1e-9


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
