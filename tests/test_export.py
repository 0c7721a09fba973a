"""`jaxsusp export`: a trajectory as LF-DEM files (older layout) read back by `analysis.lfdem`, and as GSD read
back by the `gsd` package; frame conversions, the Lees-Edwards tilt, and clear errors for bad input.

A hand-made trajectory (four particles, a contact across the sheared boundary) pins the conversions
exactly and runs in milliseconds; one tiny real run (N = 40, strain 0.05) checks the round trips:
identical contact pairs, states and f_rig through the LF-DEM files, identical configuration and bonds
through GSD."""

import ast
import json
import math
import sys
import warnings
from pathlib import Path

import h5py
import numpy as np
import pytest

from analysis import lfdem
from analysis.trajectory import iter_snapshots, rigidity_series
from jaxsusp import export as ex
from jaxsusp.cli import main

LX = LY = 10.0
STRAIN = 0.73  # offset s = 7.3, equivalent tilt (7.3 - 10) / 10 = -0.27
RATE = 0.5
KN, MU = 2000.0, 0.5


def _snapshot_group(g, positions, strain, pairs, states, f_n, f_t, angles, velocities):
    n = len(positions)
    g.create_dataset("positions", data=np.asarray(positions, float))
    g.create_dataset("angles", data=np.asarray(angles, float))
    g.create_dataset("radii", data=np.ones(n))
    g.create_dataset("box", data=np.array([LX, LY, strain]))
    g.create_dataset("velocities", data=np.asarray(velocities, float))
    c = g.create_group("contacts")
    p = np.asarray(pairs, dtype=np.int32).reshape(-1, 2)
    c.create_dataset("i", data=p[:, 0])
    c.create_dataset("j", data=p[:, 1])
    c.create_dataset("state", data=np.asarray(states, dtype=np.int8))
    c.create_dataset("f_n", data=np.asarray(f_n, float))
    c.create_dataset("f_t", data=np.asarray(f_t, float))


# particle 0-1: a contact inside the box; 2-3: across the top boundary, where the image of 3 is shifted
# by the offset s: r_3 - r_2 = (2.43 - 8, 0.45 - 9.5) -> nearest image (2.43 - 8 + 7.3, 0.95) = (1.73, 0.95)
POSITIONS = [(2.0, 5.0), (3.95, 5.0), (8.0, 9.5), (2.43, 0.45)]
SEPARATIONS = {(0, 1): np.array([1.95, 0.0]), (2, 3): np.array([1.73, 0.95])}


def _spring(d):
    return KN * 1.0 * (2.0 - np.linalg.norm(d))  # k_n ā overlap (ā = 1)


@pytest.fixture
def hand_made(tmp_path):
    """A jaxsusp-1 file: snapshot 0 at strain 0 without contacts, snapshot 1 at strain 0.73 with a
    non-sliding contact (0, 1) and a sliding one (2, 3) on the Coulomb cone."""
    path = tmp_path / "hand.h5"
    fn = [_spring(SEPARATIONS[(0, 1)]), _spring(SEPARATIONS[(2, 3)])]
    with h5py.File(path, "w") as f:
        f.attrs["format"] = "jaxsusp-1"
        f.attrs["scene"] = json.dumps({"n": 4, "phi": 4 * math.pi / 100, "sigma": 50.0})
        rh = f.create_group("rheology")
        for k, v in dict(strain=[0.0, 0.3, 0.6], time=[0.0, 0.6, 1.2], dt=[0.6, 0.6, 0.6], shear_rate=[0.5, 0.5, RATE],
                         eta_r=[90.0, 100.0, 110.0], n_contacts=[0, 1, 2], n_sliding=[0, 0, 1],
                         n_nonsliding=[0, 1, 1]).items():
            rh.create_dataset(k, data=np.asarray(v))
        sg = f.create_group("snapshots")
        sg.create_dataset("strain", data=[0.0, STRAIN])
        sg.create_dataset("step", data=[0, 3])
        zero_u = np.zeros((4, 3))
        _snapshot_group(sg.create_group("000000"), POSITIONS, 0.0, [], [], [], [], np.zeros(4), zero_u)
        u = np.array([[0.1, 0.0, 0.2], [0.0, -0.1, 0.0], [0.0, 0.0, -0.3], [0.05, 0.0, 0.0]])
        _snapshot_group(sg.create_group("000001"), POSITIONS, STRAIN, [(0, 1), (2, 3)], [2, 1], fn,
                        [0.3 * MU * fn[0], -MU * fn[1]], [0.0, 0.5, -1.0, 2.0], u)
    return path


def test_lfdem_export_of_a_hand_made_run(hand_made, tmp_path):
    out = tmp_path / "lf"
    paths = ex.write_lfdem(hand_made, out)
    assert sorted(p.name for p in paths) == ["data_hand.dat", "int_hand.dat", "par_hand.dat"]
    run = lfdem.find_runs(out)[0]
    assert lfdem.detect_layout(run["int"], "int") == "older" and lfdem.detect_layout(run["par"], "par") == "older"
    meta = lfdem.read_header(run["par"])["meta"]
    assert (meta["np"], meta["Lx"], meta["Ly"], meta["Lz"]) == (4, LX, 0, LY)
    assert meta["VF"] == pytest.approx(4 * math.pi / 100) and meta["contact_forces"] == "spring_only"
    pars, ints = lfdem.read_par(run["par"]), lfdem.read_int(run["int"])
    assert [p.strain for p in pars] == [0.0, STRAIN] and ints[0].pairs.shape == (0, 2)  # an empty int_ block
    p, c = pars[1], ints[1]
    assert p.shear_disp == pytest.approx(7.3) and p.shear_rate == RATE and p.target_stress == 50.0
    np.testing.assert_allclose(p.positions, np.array(POSITIONS) - 5.0, atol=1e-9)  # LF-DEM's box is centred
    # velocities total, affine part γ̇ z with z from the centre; ω_z total = non-affine − γ̇/2
    np.testing.assert_allclose(p.velocities[:, 0], [0.1, 0.0, 0.0, 0.05] + RATE * (np.array(POSITIONS)[:, 1] - 5.0))
    np.testing.assert_allclose(p.omega, np.array([0.2, 0.0, -0.3, 0.0]) - 0.5 * RATE)
    np.testing.assert_array_equal(c.pairs, [[0, 1], [2, 3]])
    np.testing.assert_array_equal(c.state, [2, 3])  # LF-DEM's codes
    for k, pair in enumerate(((0, 1), (2, 3))):
        d = SEPARATIONS[pair]
        np.testing.assert_allclose(c.normal[k], d / np.linalg.norm(d), atol=1e-9)
        assert c.gap[k] == pytest.approx(np.linalg.norm(d) - 2.0, abs=1e-9)
    assert not c.forces_with_dashpot
    np.testing.assert_array_equal(lfdem.classify_contacts(c, p, kn=KN, states="raw"), [2, 1])
    # the spring-only forces let the force classifier (no dashpot subtraction) find the same states
    np.testing.assert_array_equal(lfdem.classify_contacts(c, p, kn=KN, mu=MU), [2, 1])
    assert lfdem.infer_kn(ints, pars) == pytest.approx(KN, rel=1e-8)
    assert lfdem.infer_mu(ints, pars, kn=KN) == pytest.approx(MU, rel=1e-8)
    d = lfdem.read_data(run["data"])
    np.testing.assert_array_equal(d["viscosity"], [90.0, 100.0, 110.0])
    np.testing.assert_array_equal(d["frictional contact number"], [0.0, 0.5, 1.0])


def _triclinic_separation(pos, box, i, j):
    """HOOMD's minimum image in a triclinic box [lx, ly, lz, xy, xz, yz] (2D)."""
    lx, ly, _, xy = box[:4]
    d = pos[j, :2] - pos[i, :2]
    k = np.round(d[:, 1] / ly)
    d[:, 0] -= k * xy * ly
    d[:, 1] -= k * ly
    d[:, 0] -= lx * np.round(d[:, 0] / lx)
    return d


def _inside(pos, box):
    lx, ly, _, xy = box[:4]
    fx = (pos[:, 0] - xy * pos[:, 1]) / lx
    fy = pos[:, 1] / ly
    return np.all((fx >= -0.5) & (fx < 0.5) & (fy >= -0.5) & (fy < 0.5))


def test_gsd_export_of_a_hand_made_run(hand_made, tmp_path):
    gsd_hoomd = pytest.importorskip("gsd.hoomd")
    (path,) = ex.write_gsd(hand_made, tmp_path)  # a folder: <run>.gsd inside
    assert path == tmp_path / "hand.gsd"
    with gsd_hoomd.open(str(path), "r") as f:
        frames = list(f)
    assert len(frames) == 2 and frames[0].bonds.N == 0
    fr = frames[1]
    assert fr.configuration.step == 3 and fr.configuration.dimensions == 2
    np.testing.assert_allclose(fr.configuration.box, [LX, LY, 1.0, -0.27, 0.0, 0.0], atol=1e-6)
    assert fr.particles.N == 4 and np.all(fr.particles.position[:, 2] == 0) and _inside(fr.particles.position,
                                                                                          fr.configuration.box)
    np.testing.assert_array_equal(fr.particles.diameter, 2.0)
    np.testing.assert_array_equal(fr.bonds.group, [[0, 1], [2, 3]])
    assert fr.bonds.types == ["none", "sliding", "non_sliding"] and list(fr.bonds.typeid) == [2, 1]
    # the tilted box is the sliding-brick lattice: HOOMD's minimum image gives the contact separations
    d = _triclinic_separation(fr.particles.position.astype(float), fr.configuration.box, fr.bonds.group[:, 0],
                              fr.bonds.group[:, 1])
    np.testing.assert_allclose(d, [SEPARATIONS[(0, 1)], SEPARATIONS[(2, 3)]], atol=1e-5)
    # orientation: rotation by the angle about z
    q = fr.particles.orientation[3]
    assert 2.0 * math.atan2(q[3], q[0]) == pytest.approx(2.0, abs=1e-6)
    assert fr.log["jaxsusp/strain"][0] == STRAIN and fr.log["jaxsusp/shear_offset"][0] == pytest.approx(7.3)
    assert fr.log["jaxsusp/shear_rate"][0] == RATE and fr.log["jaxsusp/time"][0] == pytest.approx(1.8)
    assert fr.log["jaxsusp/contacts/f_n"].shape == (2,)


def test_reduced_tilt_and_offset():
    assert ex.lees_edwards_offset(10.0, 10.0, 0.73) == pytest.approx(7.3)
    assert ex.reduced_tilt(10.0, 10.0, 0.73) == pytest.approx(-0.27)
    assert ex.reduced_tilt(10.0, 10.0, 0.23) == pytest.approx(0.23)
    assert abs(ex.reduced_tilt(10.0, 10.0, 0.5)) == pytest.approx(0.5)


# -- bad input ------------------------------------------------------------------------------------


def test_missing_or_foreign_files_are_clear_errors(tmp_path, capsys):
    assert main(["export", str(tmp_path / "nope.h5"), "--format", "lfdem"]) == 2
    assert "nope.h5: no such file" in capsys.readouterr().err
    (tmp_path / "text.h5").write_text("not hdf5")
    assert main(["export", str(tmp_path / "text.h5"), "--format", "gsd"]) == 2
    assert "text.h5: not an HDF5 file" in capsys.readouterr().err
    with h5py.File(tmp_path / "other.h5", "w") as f:
        f.create_dataset("x", data=[1])
    assert main(["export", str(tmp_path / "other.h5"), "--format", "lfdem"]) == 2
    assert "other.h5: not a jaxsusp trajectory" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["export", str(tmp_path / "other.h5"), "--format", "xyz"])
    with pytest.raises(ex.ExportError, match="unknown export format 'xyz'"):
        ex.export(tmp_path / "other.h5", "xyz")


def test_truncated_trajectory_names_the_missing_snapshot(hand_made, capsys):
    with h5py.File(hand_made, "r+") as f:
        del f["snapshots/000001"]
    assert main(["export", str(hand_made), "--format", "lfdem"]) == 2
    assert "/snapshots/000001 missing (truncated file?)" in capsys.readouterr().err


def test_gsd_missing_says_how_to_install(hand_made, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "gsd", None)  # "import gsd.hoomd" now raises ImportError
    monkeypatch.setitem(sys.modules, "gsd.hoomd", None)
    assert main(["export", str(hand_made), "--format", "gsd"]) == 2
    assert "needs the gsd package: python3 -m pip install gsd" in capsys.readouterr().err
    with pytest.raises(ImportError, match=r"python3 -m pip install gsd"):
        ex.write_gsd(hand_made)
    # the LF-DEM export needs no gsd
    assert main(["export", str(hand_made), "--format", "lfdem"]) == 0


def test_export_module_does_not_import_analysis():
    tree = ast.parse(Path(ex.__file__).read_text())
    names = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
    names += [n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
    assert not [m for m in names if m.split(".")[0] == "analysis"]


# -- round trips of a real run ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def real_run(tmp_path_factory):
    """A tiny real run with sliding and non-sliding contacts (N = 40, φ = 0.84, σ = 300, strain 0.05)."""
    from jaxsusp import Scene, run

    path = tmp_path_factory.mktemp("export") / "tiny.h5"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the packing's small initial overlap
        run(Scene(n=40, phi=0.84, sigma=300.0, seed=5), 0.05, path, chunk=10, snapshot_interval=0.01, progress=False)
    snaps = list(iter_snapshots(path))
    assert len(snaps) >= 4 and all(np.any(s.states == 1) and np.any(s.states == 2) for s in snaps[1:])
    return path, snaps


def test_lfdem_round_trip_of_a_real_run(real_run, tmp_path, capsys):
    path, snaps = real_run
    out = tmp_path / "lfdem"
    assert main(["export", str(path), "--format", "lfdem", "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    run = lfdem.find_runs(out)[0]
    pars, ints = lfdem.read_par(run["par"]), lfdem.read_int(run["int"])
    assert len(pars) == len(ints) == len(snaps)
    for s, p, c in zip(snaps, pars, ints):
        assert p.strain == pytest.approx(s.strain, rel=1e-9) and (p.lx, p.ly) == pytest.approx(s.box[:2], rel=1e-9)
        np.testing.assert_allclose(p.radii, s.radii, rtol=1e-9)
        # positions: centred, the same points of the periodic system
        lx, ly = s.box[:2]
        np.testing.assert_allclose(np.mod(p.positions + [0.5 * lx, 0.5 * ly], [lx, ly]),
                                   np.mod(s.positions, [lx, ly]), atol=1e-8)
        np.testing.assert_array_equal(c.pairs, s.pairs)
        np.testing.assert_array_equal(lfdem.classify_contacts(c, p, kn=KN, states="raw"), s.states)
        # the spring-only forces: the force classifier finds jaxsusp's own labels
        np.testing.assert_array_equal(lfdem.classify_contacts(c, p, kn=KN, mu=MU), s.states)
        assert np.all(c.gap < 0) and np.allclose(np.linalg.norm(c.normal, axis=1), 1.0)
        np.testing.assert_allclose(c.f_contact_n, s.f_n, rtol=1e-8)
    # identical rigidity (pebble game) from both readers
    strains_h5, rig_h5 = rigidity_series(path)
    strains_lf, rig_lf, info = lfdem.rigidity_series(run, states="raw")
    # the force classifier takes k_n and μ from the export's header (no inference, no sliding contact needed)
    _, rig_fc, info_fc = lfdem.rigidity_series(run)
    assert "from the file header" in info_fc["kn"] and "from the file header" in info_fc["mu"]
    assert [r.f_rig for r in rig_fc] == [r.f_rig for r in rig_lf]
    assert info["layout"] == "older" and "as written" in info["labels"]
    np.testing.assert_allclose(strains_lf, strains_h5, rtol=1e-9)
    assert [r.f_rig for r in rig_lf] == [r.f_rig for r in rig_h5]
    assert [r.rigidity.clusters for r in rig_lf] == [r.rigidity.clusters for r in rig_h5]
    assert any(r.f_rig > 0 for r in rig_h5)  # something to compare
    # and the same table row through `jaxsusp analyse`
    main(["analyse", str(path), "--out", str(tmp_path / "a1"), "--transient", "0.02"])
    main(["analyse", str(out), "--out", str(tmp_path / "a2"), "--transient", "0.02", "--lfdem-states", "raw"])
    row_h5 = json.loads((tmp_path / "a1" / "table.json").read_text())[0]
    row_lf = json.loads((tmp_path / "a2" / "table.json").read_text())[0]
    assert row_lf["n_snapshots"] == row_h5["n_snapshots"] >= 2 and row_lf["phi"] == pytest.approx(0.84)
    assert row_lf["f_rig"] == row_h5["f_rig"] and row_lf["chi"] == row_h5["chi"]


def test_gsd_round_trip_of_a_real_run(real_run, tmp_path):
    gsd_hoomd = pytest.importorskip("gsd.hoomd")
    path, snaps = real_run
    target = tmp_path / "tiny.gsd"
    assert main(["export", str(path), "--format", "gsd", "--out", str(target)]) == 0
    exported = ex.read_snapshots(path)[1]
    with gsd_hoomd.open(str(target), "r") as f:
        assert len(f) == len(snaps) == len(exported)
        for s, e, fr in zip(snaps, exported, f):
            lx, ly, strain = s.box
            assert fr.configuration.step == s.step and fr.log["jaxsusp/strain"][0] == s.strain
            np.testing.assert_allclose(fr.configuration.box, [lx, ly, 1.0, ex.reduced_tilt(lx, ly, strain), 0, 0],
                                       rtol=1e-6)
            assert fr.particles.N == s.radii.size and _inside(fr.particles.position, fr.configuration.box)
            np.testing.assert_allclose(fr.particles.diameter, 2.0 * s.radii, rtol=1e-6)
            np.testing.assert_array_equal(fr.bonds.group, s.pairs)
            np.testing.assert_array_equal(fr.bonds.typeid, s.states)
            # positions: the same points (GSD's are float32), shown by HOOMD's minimum image of each bond
            # against jaxsusp's Lees-Edwards one
            pos = fr.particles.position.astype(float)
            d = _triclinic_separation(pos, fr.configuration.box, s.pairs[:, 0], s.pairs[:, 1])
            n, gap = ex.contact_geometry(e)
            r = 0.5 * (gap + 2.0)[:, None] * (s.radii[s.pairs[:, 0]] + s.radii[s.pairs[:, 1]])[:, None]
            np.testing.assert_allclose(d, n * r, atol=2e-5)
            np.testing.assert_allclose(fr.log["jaxsusp/contacts/f_t"], s.f_t)
