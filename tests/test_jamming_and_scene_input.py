"""Shear jamming ends a run with a recorded outcome (not a hang), and Scene input normalisation."""

import json
import warnings

import h5py
import numpy as np
import pytest

import jaxsusp  # noqa: F401
from jaxsusp import Scene, run
from jaxsusp.runner import _JamWatch


def test_jam_watch_rule():
    w = _JamWatch(1e-4, 0.05, min_chunks=3)
    dt = np.full(10, 0.01)
    assert not w.update(np.full(10, 0.1), dt)  # flowing: reference 0.1
    assert w.ref == pytest.approx(0.1)
    for _ in range(2):
        assert not w.update(np.full(10, 1e-9), np.full(10, 1.0))  # slow, but not yet 3 chunks
    assert w.update(np.full(10, 1e-9), np.full(10, 1.0))  # 3 slow chunks lasting > 0.05/0.1
    w2 = _JamWatch(1e-4, 0.05, min_chunks=3)
    w2.update(np.full(10, 0.1), dt)
    w2.update(np.full(10, 1e-9), np.full(10, 1.0))
    assert not w2.update(np.full(10, 0.05), dt)  # recovered: the slow streak resets
    assert not _JamWatch(0.0, 0.05).update(np.full(3, 0.0), np.ones(3))  # disabled
    # a jammed packing whose shear rate oscillates about zero (|γ̇| far above ratio x ref): the net strain decides
    w3 = _JamWatch(1e-4, 0.05, min_chunks=3)
    w3.update(np.full(10, 0.9), dt)
    osc = 0.02 * (-1.0) ** np.arange(10)
    hits = [w3.update(osc, np.full(10, 0.01)) for _ in range(6)]
    assert hits == [False, False, True, True, True, True]  # three chunks of the window without the flowing one
    w4 = _JamWatch(1e-4, 0.05, min_chunks=3)  # the same oscillation on a slow positive drift is flowing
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
