"""scripts/derivative_report.py: the issue-30 table and figure from check files alone (run as a process)."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_report_tabulates_every_window_against_its_finite_difference(tmp_path):
    scene = {"sizes": "bidisperse-normal-0.2", "n": 200, "phi": 0.76, "seed": 0}
    fd = {"slope": 400.0, "err": 100.0, "points": [{"theta": 0.4, "eta_r": 200.0, "cpu_s": 100.0},
                                                   {"theta": 0.5, "eta_r": 240.0, "cpu_s": 100.0},
                                                   {"theta": 0.6, "eta_r": 280.0, "cpu_s": 100.0}]}
    sens = [{"window": w, "n_steps": int(w * 1e4), "derivative": d, "err": 50.0, "value": 240.0, "value_err": 10.0,
             "lyapunov": 10.0, "lyapunov_err": 1.0, "cpu_s": 20.0} for w, d in ((0.01, 600.0), (0.1, 400.0))]
    sens[1]["late"] = {"0.25": [410.0, 60.0], "0.5": [420.0, 80.0], "0.75": [450.0, 120.0]}
    (tmp_path / "check_a.json").write_text(json.dumps({"scene": scene, "param": "mu", "theta": 0.5,
                                                        "finite_difference": fd, "sensitivity": sens}))
    (tmp_path / "calibration_x.json").write_text("{}")  # not a check: ignored
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "derivative_report.py"), str(tmp_path)],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    rows = [ln for ln in (tmp_path / "table.md").read_text().splitlines() if ln.startswith("| bidisperse")]
    assert len(rows) == 3  # two windows, then the check's row of the least-error table
    # whole windows, z, the last half (where kept), z, the finite difference
    assert "| 600.0 ± 50.0 | +1.8 | — | — | 400.0 ± 100.0 |" in rows[0]
    assert "| 400.0 ± 50.0 | +0.0 | 420.0 ± 80.0 | +0.2 | 400.0 ± 100.0 |" in rows[1]
    assert "| 20 / 300 |" in rows[0]
    # least error: the 0.1 window read whole (rmse 50 against 80 late, 182 at 0.01); the FD's cost at that
    # error over the windows': 300 · (100 / 50)² / 20 = 60
    assert "| 400.0 ± 50.0 (0.1, whole) | +0.0 | 50.0 |" in rows[2] and rows[2].endswith("| 60 |")
    assert (tmp_path / "bias_variance.png").stat().st_size > 1000


def test_the_fixed_rule_is_read_per_packing_and_pooled_with_the_scatter_between_packings(tmp_path):
    """The third table: the 0.32-strain windows read over their last half, per packing and pooled (mean; error
    the larger of the propagated one and sd / √n), against the finite differences likewise."""
    for seed, late, fd_slope in ((0, [420.0, 80.0], 300.0), (1, [380.0, 60.0], 700.0)):
        scene = {"sizes": "bidisperse-normal-0.2", "n": 200, "phi": 0.76, "seed": seed}
        fd = {"slope": fd_slope, "err": 100.0, "points": [{"theta": t, "eta_r": 240.0, "cpu_s": 100.0}
                                                          for t in (0.4, 0.5, 0.6)]}
        sens = [{"window": w, "n_steps": 100, "derivative": 400.0, "err": 50.0, "value": 240.0, "value_err": 10.0,
                 "lyapunov": 2.0, "lyapunov_err": 1.0, "cpu_s": 20.0} for w in (0.16, 0.32)]
        sens[1]["late"] = {"0.5": late}
        (tmp_path / f"check_s{seed}.json").write_text(json.dumps({"scene": scene, "param": "mu", "theta": 0.5,
                                                                   "finite_difference": fd, "sensitivity": sens}))
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "derivative_report.py"), str(tmp_path)],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    text = (tmp_path / "table.md").read_text()
    row = [ln for ln in text.splitlines() if ln.startswith("| bidisperse-normal-0.2, N = 200, φ = 0.76 | μ | 0, 1 |")]
    assert len(row) == 1
    # z per packing: 120 / √(80² + 100²) = +0.9, −320 / √(60² + 100²) = −2.7; pooled rule 400 ± max(50, 20):
    # the propagated error; pooled FD 500 ± max(70.7, 282.8 / √2 = 200): the scatter between packings;
    # z pooled −100 / √(50² + 200²) = −0.5
    assert "| 420.0 ± 80.0; 380.0 ± 60.0 | 300.0 ± 100.0; 700.0 ± 100.0 | +0.9, -2.7 | 400.0 ± 50.0 | " \
           "500.0 ± 200.0 | -0.5 |" in row[0]
    assert "within two combined errors of the finite difference in 1 of 2 packings)" in text
