"""LF-DEM reader: `jaxsusp analyse` on an LF-DEM folder, inferred k_n and μ, and clear errors for bad files.

The tests on the shared reference runs need ``../shared/reference/lfdem_n500``; the hand-written fixtures of
both column layouts (older: contact state in int_ column 3; newer: column 11, long header) run everywhere."""

import glob
import shutil
from pathlib import Path

import numpy as np
import pytest

from analysis import lfdem

SHARED = Path(__file__).resolve().parents[2] / "shared" / "reference" / "lfdem_n500"
needs_shared = pytest.mark.skipif(not SHARED.exists(), reason="../shared/reference/lfdem_n500 not present")


@needs_shared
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
                 "--lfdem-states", "raw", "--overwrite"]) == 0  # the same folder again: said explicitly
    raw = json.loads((tmp_path / "table.json").read_text())[0]
    assert raw["f_rig"] == pytest.approx(0.844, abs=0.005) and "as written" in raw["labels"]["labels"]


def _copy(tmp_path, name):
    src = glob.glob(str(SHARED / "phi0.78" / f"{name}_*"))[0]
    dst = tmp_path / Path(src).name
    shutil.copy(src, dst)
    return dst


@needs_shared
def test_truncated_int_file_names_file_and_line(tmp_path):
    f = _copy(tmp_path, "int")
    lines = f.read_text().splitlines(keepends=True)
    k = next(i for i, line in enumerate(lines) if line.strip() and not line.startswith("#")) + 3
    lines[k] = " ".join(lines[k].split()[:7]) + "\n"  # a row cut short
    f.write_text("".join(lines))
    with pytest.raises(lfdem.LFDEMFormatError,
                       match=rf"{f.name}:{k + 1}: expected 17 columns \(from the header\), found 7"):
        lfdem.read_int(f)


@needs_shared
def test_unknown_layout_is_refused(tmp_path):
    f = _copy(tmp_path, "int")
    f.write_text(f.read_text().replace("#3: contact state", "#3: something else", 1))
    with pytest.raises(lfdem.LFDEMFormatError, match="unknown LF-DEM layout: column 3"):
        lfdem.read_int(f)


@needs_shared
def test_find_runs_and_missing_folder(tmp_path):
    runs = lfdem.find_runs(SHARED / "phi0.78")
    assert len(runs) == 1 and runs[0]["par"] and runs[0]["int"] and runs[0]["data"]
    assert lfdem.find_runs(runs[0]["int"])[0]["par"] == runs[0]["par"]
    with pytest.raises(lfdem.LFDEMFormatError, match="no LF-DEM output files"):
        lfdem.find_runs(tmp_path)


@needs_shared
def test_frame_conversion():
    p = lfdem.read_par(glob.glob(str(SHARED / "phi0.78" / "par_*"))[0])[0]
    # LF-DEM's box is centred; a free particle in shear has ω_y = +γ̇/2 there, ω_z = −γ̇/2 here
    assert np.all(np.abs(p.positions) <= 0.5 * p.lx + 1e-3)
    assert np.mean(p.omega) == pytest.approx(-0.5 * p.shear_rate, rel=0.3)


# -- hand-written fixtures of both layouts ---------------------------------------------------------
# Three particles in a 10 x 10 box (LF-DEM's x-z plane, centred), two snapshots. The same values are
# written in the older layout (int_ state in column 3, 17 columns; par_ position in 3-5) and in the newer
# one (a long header of parameter lines; int_ state in column 11, 16 columns; 2D par_ with position x, z
# in columns 3 and 4), so both readers must return identical arrays.

RADII = [1.0, 1.4, 1.0]
# per snapshot: strain, shear disp, shear rate, particles (x, z, u_x, u_z, omega_y, angle), interactions
# (i, j, state, n_x, n_z, gap, lub_n, lub_t_x, lub_t_z, f_n, f_t_x, f_t_z, repulsion)
SNAPSHOTS = [
    (0.5, 5.0, 0.02, [(-1.2, 0.0, -0.01, 0.002, 0.011, 0.3), (1.17, 0.1, 0.02, -0.001, 0.009, -0.2),
                      (-2.5, 2.0, -0.04, 0.0, 0.01, 1.1)],
     [(0, 1, 2, 0.8, 0.6, -0.01, 0.0, 0.0, 0.0, 20.0, 1.2, -1.6, 0.5),
      (1, 2, 3, 0.0, 1.0, -0.02, 0.0, 0.0, 0.0, 40.0, 5.0, 0.0, 0.6),
      (0, 2, 0, -0.6, 0.8, 0.1, -0.3, 0.01, 0.02, 0.0, 0.0, 0.0, 0.2)]),
    (0.52, 5.2, 0.021, [(-1.1, 0.0, -0.01, 0.002, 0.012, 0.31), (1.2, 0.1, 0.02, -0.001, 0.008, -0.19),
                        (-2.6, 2.0, -0.04, 0.0, 0.01, 1.12)],
     [(1, 0, 3, -0.8, -0.6, -0.005, 0.0, 0.0, 0.0, 10.0, -0.3, 0.4, 0.4)]),
]

OLDER_INT_COLUMNS = """#1: particle 1 label
#2: particle 2 label
#3: contact state (0 = no contact, 1 = frictionless contact, 2 = non-sliding frictional, 3 = sliding frictional)
#4-6: normal vector, oriented from particle 1 to particle 2
#7: dimensionless gap = s-2, s = 2r/(a1+a2)
#8: normal part of the lubrication force (positive for compression)
#9-11: tangential part of the lubrication force
#12: norm of the normal part of the contact force
#13-15: tangential part of the contact force
#16: norm of the normal repulsive force
#17: Viscosity contribution of contact xF
"""
NEWER_INT_COLUMNS = """#1: particle 1 label
#2: particle 2 label
#3-5: normal vector, oriented from particle 1 to particle 2
#6: dimensionless gap = s-2, s = 2r/(a1+a2)
#7: normal part of the lubrication force (positive for compression)
#8-10: tangential part of the lubrication force
#11: contact state (0 = no contact, 1 = frictionless contact, 2 = non-sliding frictional, 3 = sliding frictional)
#12: norm of the normal part of the contact force
#13-15: tangential part of the contact force
#16: norm of the normal repulsive force
"""
OLDER_PAR_COLUMNS = """#1: particle index
#2: radius
#3-5: position (x, y, z)
#6-8: velocity (x, y, z)
#9-11: angular velocity (x, y, z)
#12-14: non affine displacement (x, y, z)
#15: angle
"""
NEWER_PAR_COLUMNS = """#1: particle index
#2: radius
#3: position x
#4: position z
#5-7: velocity (x, y, z)
#8-10: angular velocity (x, y, z)
#11: angle
"""
BOX = "# np 3\n# VF 0.2074\n# Lx 10\n# Ly 0\n# Lz 10\n# flow_type shear\n"
# the newer layout's long header: parameters as "# key value" lines, some free text
NEWER_PREAMBLE = "# LF_DEM version fixture-newer\n" + BOX + "".join(
    f"# {k} {v}\n" for k, v in [
        ("kn", 2000), ("kt", 1800), ("kr", 0), ("mu_static", 0.5), ("mu_dynamic", 0.5), ("mu_rolling", 0),
        ("lub_max_gap", 0.5), ("lub_reduce_parameter", 0.001), ("contact_relaxation_time", 0.001),
        ("contact_relaxation_time_tan", 0), ("repulsive_length", 0.05), ("repulsive_max_length", -1),
        ("time_end", 4), ("disp_max", 0.001), ("integration_method", 0), ("friction_model", 1),
        ("sd_coeff", 1), ("lubrication_model", "tangential"), ("output_unit", "repulsion"),
        ("strain_interval_output_data", 0.01), ("strain_interval_output_config", 0.02),
        ("np_fixed", 0), ("seed", 1), ("theta_shear", 0), ("fixed_dt", 0), ("dt", 0.0001)]
) + "# simulation parameters above, as given on the command line and in the parameter file\n" \
    "# data in repulsion units.\n"


def _block(strain, disp, rate):
    return f"# cumulated strain : {strain}\n# shear disp : {disp}\n# shear rate : {rate}\n# target stress : 100\n"


def _older_int():
    out = "# LF_DEM version fixture-older\n" + BOX + "# data in repulsion units.\n" + OLDER_INT_COLUMNS + "\n"
    for strain, disp, rate, _, ints in SNAPSHOTS:
        out += _block(strain, disp, rate)
        for i, j, st, nx, nz, g, ln, ltx, ltz, fn, ftx, ftz, rep in ints:
            out += f"{i} {j} {st} {nx} 0 {nz} {g} {ln} {ltx} 0 {ltz} {fn} {ftx} 0 {ftz} {rep} 0 \n"
    return out


def _newer_int():
    out = NEWER_PREAMBLE + NEWER_INT_COLUMNS + "\n"
    for strain, disp, rate, _, ints in SNAPSHOTS:
        out += _block(strain, disp, rate)
        for i, j, st, nx, nz, g, ln, ltx, ltz, fn, ftx, ftz, rep in ints:
            out += f"{i} {j} {nx} 0 {nz} {g} {ln} {ltx} 0 {ltz} {st} {fn} {ftx} 0 {ftz} {rep} \n"
    return out


def _older_par():
    out = "# LF_DEM version fixture-older\n" + BOX + "# data in repulsion units.\n" + OLDER_PAR_COLUMNS + "\n"
    for strain, disp, rate, parts, _ in SNAPSHOTS:
        out += _block(strain, disp, rate)
        for k, ((x, z, ux, uz, wy, ang), a) in enumerate(zip(parts, RADII)):
            out += f"{k} {a} {x} 0 {z} {ux} 0 {uz} 0 {wy} 0 0 0 0 {ang} \n"
    return out


def _newer_par():
    out = NEWER_PREAMBLE + NEWER_PAR_COLUMNS + "\n"
    for strain, disp, rate, parts, _ in SNAPSHOTS:
        out += _block(strain, disp, rate)
        for k, ((x, z, ux, uz, wy, ang), a) in enumerate(zip(parts, RADII)):
            out += f"{k} {a} {x} {z} {ux} 0 {uz} 0 {wy} 0 {ang} \n"
    return out


DATA = BOX + "#1: time\n#2: cumulated shear strain\n#3: shear rate\n#4: viscosity\n\n" + "".join(
    f"{0.1 * k} {0.05 * k} 0.02 {100 + k} \n" for k in range(12))


def _write(folder, name, text):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / name).write_text(text)
    return folder / name


@pytest.fixture
def both_layouts(tmp_path):
    """Folders ``older/`` and ``newer/`` of par_/int_/data_ files; the names deliberately mislead
    (the older layout is called "newer" and vice versa): the layout comes from the header only."""
    old, new = tmp_path / "older", tmp_path / "newer"
    files = {
        "older": (_write(old, "par_newer_layout.dat", _older_par()), _write(old, "int_newer_layout.dat", _older_int())),
        "newer": (_write(new, "par_old.dat", _newer_par()), _write(new, "int_old.dat", _newer_int())),
    }
    _write(old, "data_newer_layout.dat", DATA)
    _write(new, "data_old.dat", DATA)
    return files


def test_both_layouts_are_detected_from_the_header_and_read_alike(both_layouts):
    (par_o, int_o), (par_n, int_n) = both_layouts["older"], both_layouts["newer"]
    assert lfdem.detect_layout(int_o, "int") == "older" and lfdem.detect_layout(par_o, "par") == "older"
    assert lfdem.detect_layout(int_n, "int") == "newer" and lfdem.detect_layout(par_n, "par") == "newer"
    h = lfdem.read_header(int_n)
    assert h["end"] > 36 and h["meta"]["kn"] == 2000 and h["meta"]["np"] == 3  # a header of several dozen lines
    for a, b in zip(lfdem.read_int(int_o), lfdem.read_int(int_n), strict=True):
        for field in ("strain", "shear_disp", "shear_rate", "pairs", "state", "normal", "gap", "f_contact_n",
                      "f_contact_t", "forces_with_dashpot"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
    for a, b in zip(lfdem.read_par(par_o), lfdem.read_par(par_n), strict=True):
        for field in ("strain", "lx", "ly", "radii", "positions", "velocities", "omega"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)


def test_fixture_values_and_frame_conversion(both_layouts):
    c = lfdem.read_int(both_layouts["newer"][1])
    assert [x.strain for x in c] == [0.5, 0.52] and c[0].shear_disp == 5.0 and c[1].shear_rate == 0.021
    np.testing.assert_array_equal(c[0].pairs, [[0, 1], [1, 2], [0, 2]])
    np.testing.assert_array_equal(c[0].state, [2, 3, 0])
    np.testing.assert_array_equal(c[0].normal[0], [0.8, 0.6])  # LF-DEM (x, z) -> jaxsusp (x, y)
    np.testing.assert_array_equal(c[0].f_contact_t[0], [1.2, -1.6])
    assert c[0].gap[1] == -0.02 and c[0].f_contact_n[1] == 40.0
    np.testing.assert_array_equal(lfdem.classify_contacts(c[0], None, kn=1.0, states="raw"), [2, 1, 0])
    p = lfdem.read_par(both_layouts["newer"][0])[0]
    assert (p.lx, p.ly) == (10.0, 10.0) and p.target_stress == 100.0
    np.testing.assert_array_equal(p.radii, RADII)
    np.testing.assert_array_equal(p.positions[1], [1.17, 0.1])
    np.testing.assert_array_equal(p.omega, [-0.011, -0.009, -0.01])  # ω_z = −ω_y


def test_analyse_reads_a_newer_layout_folder(both_layouts, tmp_path, capsys):
    from jaxsusp.cli import main

    folder = both_layouts["newer"][0].parent
    assert main(["analyse", str(folder), "--out", str(tmp_path / "a"), "--lfdem-states", "raw",
                 "--transient", "0"]) == 0
    out = capsys.readouterr().out
    assert "layout newer" in out and "as written" in out
    import json

    row = json.loads((tmp_path / "a" / "table.json").read_text())[0]
    assert row["n"] == 3 and row["n_snapshots"] == 2 and row["phi"] == pytest.approx(0.2074)
    assert row["eta_r"] == pytest.approx(105.5)


# -- bad input: the error names the file and the line -----------------------------------------------


def _lines(text):
    return text.splitlines(keepends=True)


def _first_data_line(lines):
    return next(k for k, line in enumerate(lines) if line.strip() and not line.startswith("#"))


@pytest.mark.parametrize("layout", ["older", "newer"])
def test_truncated_fixture_names_file_and_line(tmp_path, layout):
    text = _older_int() if layout == "older" else _newer_int()
    lines = _lines(text)
    lines[-1] = " ".join(lines[-1].split()[:7])  # the file ends in the middle of its last row
    f = _write(tmp_path, "int_run.dat", "".join(lines))
    ncols = 17 if layout == "older" else 16
    with pytest.raises(lfdem.LFDEMFormatError, match=rf"int_run.dat:{len(lines)}: expected {ncols} columns "
                                                     r"\(from the header\), found 7 \(truncated file"):
        lfdem.read_int(f)


def test_par_block_with_missing_rows_names_file_and_line(tmp_path):
    lines = _lines(_newer_par())
    del lines[-1]  # the last particle of the last snapshot
    f = _write(tmp_path, "par_run.dat", "".join(lines))
    with pytest.raises(lfdem.LFDEMFormatError, match=rf"par_run.dat:{len(lines)}: snapshot at strain 0.52 has 2 "
                                                     r"rows, expected 3 \(np in the header\): truncated file"):
        lfdem.read_par(f)


def test_row_with_a_missing_column_names_file_and_line(tmp_path):
    lines = _lines(_newer_int())
    k = _first_data_line(lines) + 1
    lines[k] = " ".join(lines[k].split()[:-1]) + "\n"  # its repulsion column dropped
    f = _write(tmp_path, "int_run.dat", "".join(lines))
    with pytest.raises(lfdem.LFDEMFormatError, match=rf"int_run.dat:{k + 1}: expected 16 columns \(from the "
                                                     r"header\), found 15 \(truncated file or missing column\?\)"):
        lfdem.read_int(f)


def test_header_without_a_needed_column_is_an_unknown_layout(tmp_path):
    lines = _lines(_newer_int())
    k = next(i for i, line in enumerate(lines) if line.startswith("#13-15:"))
    del lines[k]
    f = _write(tmp_path, "int_run.dat", "".join(lines))
    with pytest.raises(lfdem.LFDEMFormatError, match=r"int_run.dat:\d+: unknown LF-DEM layout: column 13-15 should "
                                                     r"describe 'tangential part of the contact force' \(as in the "
                                                     r"newer layout\), header says None"):
        lfdem.read_int(f)


def test_unknown_layout_names_the_column_line(tmp_path):
    text = _newer_int().replace("#11: contact state", "#11: bond age", 1)
    f = _write(tmp_path, "int_run.dat", text)
    k = next(i for i, line in enumerate(_lines(text)) if line.startswith("#11:")) + 1
    with pytest.raises(lfdem.LFDEMFormatError, match=rf"int_run.dat:{k}: unknown LF-DEM layout: column 11 should "
                                                     r"describe 'contact state'.*supported int_ layouts: older"):
        lfdem.read_int(f)
    g = _write(tmp_path, "par_run.dat", "# np 3\n# Lx 10\n# Lz 10\n\n# cumulated strain : 0\n0 1 0 0\n")
    with pytest.raises(lfdem.LFDEMFormatError, match=r"par_run.dat:4: unknown LF-DEM layout: no '#k: description'"):
        lfdem.read_par(g)


def test_file_without_snapshots_or_with_data_first(tmp_path):
    lines = _lines(_older_int())
    header_only = "".join(lines[: next(k for k, line in enumerate(lines) if "cumulated strain" in line)])
    f = _write(tmp_path, "int_a.dat", header_only)
    with pytest.raises(lfdem.LFDEMFormatError, match=r"int_a.dat:\d+: no snapshot"):
        lfdem.read_int(f)
    g = _write(tmp_path, "int_b.dat", header_only + "0 1 2 1 0 0 -0.01 0 0 0 0 1 0 0 0 0 0\n")
    with pytest.raises(lfdem.LFDEMFormatError, match=r"int_b.dat:\d+: data before the first '# cumulated strain'"):
        lfdem.read_int(g)
