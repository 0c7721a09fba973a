"""Shear jamming ends a run with a recorded outcome (not a hang), and Scene input normalisation."""

import json
import warnings

import h5py
import numpy as np
import pytest

import jaxsusp  # noqa: F401
from jaxsusp import Scene, run
from jaxsusp.runner import JamWatch


def test_jam_watch_rule():
    w = JamWatch(1e-4, 0.05, min_chunks=3)
    dt = np.full(10, 0.01)
    assert not w.update(np.full(10, 0.1), dt)  # flowing: reference 0.1
    assert w.ref == pytest.approx(0.1)
    for _ in range(2):
        assert not w.update(np.full(10, 1e-9), np.full(10, 1.0))  # slow, but not yet 3 chunks
    assert w.update(np.full(10, 1e-9), np.full(10, 1.0))  # 3 slow chunks lasting > 0.05/0.1
    w2 = JamWatch(1e-4, 0.05, min_chunks=3)
    w2.update(np.full(10, 0.1), dt)
    w2.update(np.full(10, 1e-9), np.full(10, 1.0))
    assert not w2.update(np.full(10, 0.05), dt)  # recovered: the slow streak resets
    assert not JamWatch(0.0, 0.05).update(np.full(3, 0.0), np.ones(3))  # disabled
    # a jammed packing whose shear rate oscillates about zero (|γ̇| far above ratio x ref): the net strain decides
    w3 = JamWatch(1e-4, 0.05, min_chunks=3)
    w3.update(np.full(10, 0.9), dt)
    osc = 0.02 * (-1.0) ** np.arange(10)
    hits = [w3.update(osc, np.full(10, 0.01)) for _ in range(6)]
    assert hits == [False, False, True, True, True, True]  # three chunks of the window without the flowing one
    w4 = JamWatch(1e-4, 0.05, min_chunks=3)  # the same oscillation on a slow positive drift is flowing
    w4.update(np.full(10, 0.9), dt)
    assert not any(w4.update(osc + 0.01, np.full(10, 0.01)) for _ in range(12))


def test_a_jamming_point_stops_with_outcome_jammed(tmp_path):
    """The issue's new-user scene: N = 150, φ = 0.86 jams within 0.01 strain under stress control."""
    sc = Scene(n=150, phi=0.86, sizes="bidisperse-normal-0.2", sigma=100, kn=2000, seed=2)
    out = tmp_path / "jam.h5"
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        res = run(sc, 0.15, out)
    assert res.outcome == "jammed" and res.strain < 0.05 and res.jammed_strain == pytest.approx(res.strain, abs=1e-6)
    assert any("shear jammed" in str(w.message) for w in rec)
    with h5py.File(out, "r") as f:
        assert f["checkpoint"].attrs["outcome"] == "jammed"
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        again = run(sc, 0.15, out)  # a resumed jammed file returns at once
    assert again.outcome == "jammed" and again.n_steps == res.n_steps
    assert any("jammed at strain" in str(w.message) for w in rec)


def test_bad_jam_settings_are_refused(tmp_path):
    sc = Scene(n=20, phi=0.5)
    with pytest.raises(ValueError, match="jam_ratio"):
        run(sc, 0.01, tmp_path / "x.h5", jam_ratio=2.0)
    with pytest.raises(ValueError, match="jam_strain"):
        run(sc, 0.01, tmp_path / "x.h5", jam_strain=0.0)


def test_explicit_radii_win_and_any_array_like_is_accepted():
    r = np.linspace(1.0, 1.4, 40)
    a = Scene(n=40, phi=0.7, radii=r)  # sizes keeps its default preset: radii win
    assert a.sizes is None and isinstance(a.radii, tuple) and a.radii == tuple(r.tolist())
    assert Scene.from_json(a.to_json()) == a
    json.loads(a.to_json())  # serialisable (it used to fail only when the run wrote its file)
    assert Scene(n=40, phi=0.7, radii=list(r)) == a
    assert "40 radii" in repr(a) and "1.2" in repr(a) and len(repr(a)) < 600
    with pytest.raises(ValueError, match="radii must have n = 40"):
        Scene(n=40, phi=0.7, radii=r[:10])
    with pytest.raises(ValueError, match="radii"):
        Scene(n=40, phi=0.7, radii="abc")


def test_simulator_imports_without_analysis():
    import subprocess
    import sys

    code = ("import sys; sys.modules['analysis'] = None; import jaxsusp, jaxsusp.cli, jaxsusp.sweep, jaxsusp.config; "
            "print('ok')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0 and "ok" in out.stdout, out.stderr


def test_a_second_writer_on_the_same_output_is_refused(tmp_path):
    import os

    from jaxsusp.lock import OutputLockedError, output_lock

    out = tmp_path / "run.h5"
    lock = tmp_path / "run.h5.lock"
    lock.write_text(json.dumps({"host": __import__("socket").gethostname(), "pid": os.getppid()}))  # a live process
    with pytest.raises(OutputLockedError, match="is being written by process"):
        run(Scene(n=20, phi=0.5), 0.01, out)
    assert not out.exists()
    lock.write_text(json.dumps({"host": __import__("socket").gethostname(), "pid": 2**22 + 12345}))  # dead pid
    with pytest.warns(RuntimeWarning, match="taking over the lock"):
        with output_lock(out):
            assert lock.exists()
    assert not lock.exists()  # released


def test_truncated_run_file_is_a_clear_error(tmp_path):
    from jaxsusp.runner import SimulationError

    sc = Scene(n=20, phi=0.5)
    out = tmp_path / "run.h5"
    run(sc, 0.002, out, chunk=5)
    data = out.read_bytes()
    out.write_bytes(data[: len(data) // 3])
    with pytest.raises(SimulationError, match=r"run\.h5: cannot read this run file.*truncated or corrupted"):
        run(sc, 0.004, out)
    out.write_bytes(b"not hdf5 at all")
    with pytest.raises(SimulationError, match="run.h5"):
        run(sc, 0.004, out)


def test_disk_full_keeps_the_previous_checkpoint(tmp_path, monkeypatch):
    import errno
    import shutil

    from jaxsusp import runner
    from jaxsusp.runner import SimulationError

    sc = Scene(n=20, phi=0.5)
    out = tmp_path / "run.h5"
    first = run(sc, 0.002, out, chunk=5)
    before = out.read_bytes()

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(shutil, "copyfile", full)
    with pytest.raises(SimulationError, match=r"run\.h5: could not write the checkpoint .*No space left"):
        run(sc, 0.004, out, chunk=5)
    monkeypatch.undo()
    assert out.read_bytes() == before and not (tmp_path / "run.h5.tmp").exists()
    res = run(sc, 0.004, out, chunk=5)  # and the run resumes from the intact file
    assert res.n_steps > first.n_steps and res.strain > first.strain
    assert runner is not None


@pytest.mark.slow  # heavy (30-60 s); the path it drives is covered in the default run: CI's 20-minute budget
def test_a_sweep_marks_the_jammed_member_and_goes_on(tmp_path):
    """The issue's jamming scene inside a sweep with a flowing one: the jammed member is stopped with outcome
    'jammed' (status 'jammed' in index.json), the other reaches its strain; a rerun does no work. The members
    run as one vmapped ensemble (run() itself is tested above)."""
    strategy = "vmap"
    from jaxsusp.sweep import sweep

    base = dict(n=150, sizes="bidisperse-normal-0.2", sigma=100, kn=2000, seed=2)
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        res = sweep({"phi": [0.76, 0.86]}, base=base, strain=0.015, out=tmp_path, strategy=strategy, chunk=50,
                    snapshot_interval=0.01)
    assert any("shear jammed" in str(w.message) for w in rec)
    idx = json.loads((tmp_path / "index.json").read_text())
    status = {m["scene"]["phi"]: m for m in idx["members"]}
    assert status[0.86]["status"] == "jammed" and status[0.86]["jammed_strain"] < 0.02
    assert status[0.76]["status"] == "done" and status[0.76]["strain"] >= 0.015
    with h5py.File(tmp_path / status[0.86]["file"], "r") as f:
        assert f["checkpoint"].attrs["outcome"] == "jammed"
    assert len(res.rows) == 2
    mtimes = {p.name: p.stat().st_mtime_ns for p in tmp_path.glob("*.h5")}
    sweep({"phi": [0.76, 0.86]}, base=base, strain=0.015, out=tmp_path, strategy=strategy, chunk=50,
          snapshot_interval=0.01)
    assert {p.name: p.stat().st_mtime_ns for p in tmp_path.glob("*.h5")} == mtimes
    idx2 = json.loads((tmp_path / "index.json").read_text())
    assert {m["scene"]["phi"]: m["status"] for m in idx2["members"]} == {0.76: "done", 0.86: "jammed"}


def test_jam_watch_floor_ends_a_run_jammed_from_its_first_step():
    """A scene jammed at once never reaches a flowing γ̇: its running maximum stays at round-off, and without
    the floor the window it sets (0.05 / 1e-15) never ends (issue 31: φ = 0.9 ran forever)."""
    dt = np.full(50, 0.0014)
    tiny = 1e-13 * (-1.0) ** np.arange(50)
    w = JamWatch(1e-4, 0.05, min_chunks=5)
    assert not any(w.update(tiny, dt) for _ in range(200))  # the old rule: never
    w = JamWatch(1e-4, 0.05, min_chunks=5, floor=0.1)  # sigma = 100: floor 100 / 1e3
    hits = [w.update(tiny, dt) for _ in range(12)]
    # the window at the floor rate lasts 0.05 / 0.1 = 0.5 time units = 7.1 chunks of 0.07
    assert hits.index(True) == 7 and "net strain" in w.reason
    # a slow but flowing run (eta_r = 1e4, ten times the floor's) is not jammed
    w = JamWatch(1e-4, 0.05, min_chunks=5, floor=0.1)
    assert not any(w.update(np.full(50, 100 / 1e4), dt, strain=0.01 * (k + 1)) for k in range(100))
    # pushed backwards by the release of initial overlaps, then creeping forward: still jammed once a window has
    # passed with the accumulated strain below zero
    w = JamWatch(1e-4, 0.05, min_chunks=5, floor=0.1)
    out = [w.update(np.full(50, -0.5 if k == 0 else 1e-3), dt, strain=-0.035 + 7e-5 * k) for k in range(10)]
    assert out.index(True) == 7 and "accumulated strain" in w.reason


def test_jam_floor_is_the_rate_of_a_flowing_eta_r_1000():
    """η_r = σ_int / (η₀ γ̇) with the internal stress σ/(6π) and η₀ = 1/(6π): the floor rate is σ / 1000."""
    from jaxsusp.dynamics import ETA0
    from jaxsusp.runner import JAM_FLOOR_ETA_R, jam_floor

    sc = Scene(n=20, phi=0.5, sigma=25.0)
    internal_sigma = float(sc.dynamics(None)[1].sigma)
    assert jam_floor(sc) == pytest.approx(internal_sigma / (float(ETA0) * JAM_FLOOR_ETA_R), rel=1e-12)
    assert jam_floor(Scene(n=20, phi=0.5, sigma=None, shear_rate=1.0)) == 0.0


@pytest.mark.parametrize("phi", [0.90])
def test_a_scene_jammed_at_once_ends_jammed(tmp_path, phi):
    """Issue 31's scene: N = 50 at φ = 0.9 (the largest accepted) under stress control was still running after
    120 s with the strain at -0.0049 and falling. It must end, as jammed, within a few windows."""
    sc = Scene(n=50, phi=phi)
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        res = run(sc, 1.0, tmp_path / "jam.h5")
    assert res.outcome == "jammed" and res.strain < 0.01 and res.n_steps <= 1000
    msgs = [w for w in rec if "shear jammed" in str(w.message)]
    assert msgs and msgs[0].filename == __file__  # attributed to this call, not to a line inside jaxsusp
    assert not (tmp_path / "jam.h5.lock").exists()


def test_kn_zero_is_refused_and_no_contacts_is_explicit():
    with pytest.raises(ValueError, match=r"kn must be > 0.*contacts=False"):
        Scene(n=20, phi=0.5, kn=0)
    sc = Scene(n=20, phi=0.5, contacts=False)
    fm = sc.force_model()
    assert not fm.contacts and not fm.friction and fm.repulsion
    assert Scene.from_json(sc.to_json()) == sc
    assert "contacts" not in json.loads(Scene(n=20, phi=0.5).to_json())  # old files and sweep hashes unchanged
    legacy = json.loads(Scene(n=20, phi=0.5).to_json())
    legacy["kn"] = 0.0  # a file written when kn = 0 meant no contacts reads back as contacts=False
    assert Scene.from_dict(legacy).contacts is False


@pytest.mark.parametrize("field,value", [("phi", "0.78"), ("sigma", "100"), ("mu", "0.5"), ("kn", "2000"),
                                         ("disp_max", "1e-3"), ("phi", True), ("n", "200"), ("n", 200.0),
                                         ("seed", "1"), ("seed", 1.5), ("einstein", "yes"), ("contacts", 1)])
def test_numbers_in_a_scene_are_numbers(field, value):
    with pytest.raises(ValueError, match=rf"^{field} must be"):
        Scene(**{"n": 20, "phi": 0.5, field: value})


def test_toml_strings_are_refused_by_field(tmp_path):
    from jaxsusp.config import config_to_scene, load_toml

    p = tmp_path / "run.toml"
    p.write_text('[scene]\nn = 20\nphi = "0.78"\n[run]\nstrain = 0.1\nout = "x.h5"\n')
    with pytest.raises(ValueError, match=r"phi must be a real number, got '0\.78'"):
        config_to_scene(load_toml(p))


def test_the_lfdem_step_rule_drops_both_caps_and_keeps_a_jammed_run_moving_in_strain():
    """step_rule = "lfdem": dt = disp_max / (largest velocity) with neither dt_max nor the spring bound. On a
    scene that jams at once (N = 150, φ = 0.86) the bounded rule's steps sit at the softest contact's relaxation
    time once the overlaps have relaxed; LF-DEM's exceed it (measured: up to 3 ×; the forward-Euler springs
    then ring, and the displacement bound holds dt near the stability edge — the run does not unjam)."""
    from jaxsusp.dynamics import run_chunk
    from jaxsusp.runner import initial_state

    base = Scene(n=150, phi=0.86, sizes="bidisperse-normal-0.2", sigma=100, kn=2000, seed=2)
    lf = Scene.from_dict({**json.loads(base.to_json()), "step_rule": "lfdem"})
    assert "step_rule" not in base.to_json() and json.loads(lf.to_json())["step_rule"] == "lfdem"
    with pytest.raises(ValueError, match="step_rule must be 'bounded'"):
        Scene(step_rule="free")
    st, _, _ = initial_state(base)
    out = {}
    for sc in (base, lf):
        model, params = initial_state(sc)[1:]
        if sc is lf:
            assert params.spring_dt == 0.0 and params.dt_max == float("inf")
        else:
            assert params.spring_dt > 0 and params.dt_max == 1e-2
        _, rec = run_chunk(model, st, params, 200)
        out[sc.step_rule] = np.asarray(rec.dt)
    assert np.all(out["lfdem"][:5] >= out["bounded"][:5] * (1 - 1e-12))  # the same until a cap binds
    assert out["lfdem"].max() > 1.5 * out["bounded"].max()
