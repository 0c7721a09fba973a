"""Sweeps: grid expansion and grouping, results equal to single runs, resume after SIGKILL, Dask LocalCluster."""

import json
import os
import signal
import subprocess
import sys
import textwrap

import h5py
import numpy as np
import pytest

from jaxsusp import Scene, phi_sweep, run, sweep
from jaxsusp.sweep import expand, group, load_config, members

BASE = dict(n=40, sigma=100.0, sizes="bidisperse-normal-0.2", seed=3)
RUN_KW = dict(chunk=40, checkpoint_interval=0.0, snapshot_interval=0.01)
KW = dict(RUN_KW, strategy="vmap")


def _rheology(path, names=("strain", "sigma_xy", "shear_rate", "dt")):
    with h5py.File(path) as f:
        return {k: f["rheology"][k][()] for k in names}


def test_expand_is_the_cartesian_product():
    scenes = expand(BASE, {"phi": [0.7, 0.72, 0.74], "seed": [0, 1], "sizes": ["normal-0.2", "lognormal-0.448"]})
    assert len(scenes) == 12
    assert {(s.phi, s.seed, s.sizes) for s in scenes} == {
        (p, k, z) for p in (0.7, 0.72, 0.74) for k in (0, 1) for z in ("normal-0.2", "lognormal-0.448")
    }
    assert all(s.n == 40 and s.sigma == 100.0 for s in scenes)
    with pytest.raises(ValueError, match="unknown scene key 'phy'"):
        expand(BASE, {"phy": [0.7]})
    with pytest.raises(ValueError, match="grid.phi is empty"):
        expand(BASE, {"phi": []})
    with pytest.raises(ValueError, match="must be a list"):
        expand(BASE, {"sizes": "normal-0.2"})
    with pytest.raises(ValueError, match="phi"):
        expand(BASE, {"phi": [0.99]})


def test_grouping_respects_static_fields_and_sorts_by_phi(tmp_path):
    scenes = expand(dict(BASE), {"phi": [0.78, 0.7, 0.74, 0.72], "n": [40, 60]})
    ms = members(scenes, tmp_path)
    groups = group(ms, ensemble_size=3)
    assert sorted(len(g) for g in groups) == [1, 1, 3, 3]
    for g in groups:
        assert len({m.scene.n for m in g}) == 1
        phis = [m.scene.phi for m in g]
        assert phis == sorted(phis)
    assert len({m.path for m in ms}) == len(ms)
    with pytest.raises(ValueError, match="repeats"):
        members([scenes[0], scenes[0]], tmp_path)


def test_sweep_matches_single_runs_and_rerun_does_no_work(tmp_path):
    res = sweep({"phi": [0.74, 0.72]}, base=BASE, strain=0.01, out=tmp_path / "sw", ensemble_size=2, **KW)
    index = json.loads((tmp_path / "sw" / "index.json").read_text())
    assert [m["status"] for m in index["members"]] == ["done", "done"]
    assert {m["ensemble"] for m in index["members"]} == {0}
    for row in res.rows:
        solo = run(Scene(**{**BASE, "phi": row["scene"]["phi"]}), 0.01, tmp_path / f"solo{row['id']}.h5", **RUN_KW)
        a, b = _rheology(tmp_path / "sw" / row["file"]), _rheology(solo.path)
        for k in a:
            np.testing.assert_allclose(a[k], b[k], rtol=1e-10, atol=1e-14)
        assert row["eta_r"] == pytest.approx(solo.eta_r, rel=1e-8)
    mtimes = [os.stat(tmp_path / "sw" / r["file"]).st_mtime_ns for r in res.rows]
    again = sweep({"phi": [0.74, 0.72]}, base=BASE, strain=0.01, out=tmp_path / "sw", ensemble_size=2, **KW)
    assert [r["n_steps"] for r in again.rows] == [r["n_steps"] for r in res.rows]
    assert [os.stat(tmp_path / "sw" / r["file"]).st_mtime_ns for r in res.rows] == mtimes
    assert "eta_r" in again.table()
    # φ-sweep helper: same members, same files, same numbers
    ph = phi_sweep(Scene(**{**BASE, "phi": 0.5}), [0.74, 0.72], 0.01, tmp_path / "sw", ensemble_size=2, **KW)
    assert [r["eta_r"] for r in ph.rows] == [r["eta_r"] for r in res.rows]


@pytest.mark.slow
def test_cli_sweep_resumes_after_sigkill(tmp_path):
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(textwrap.dedent("""
        [sweep]
        out = "OUT"
        strain = 0.03
        ensemble_size = 2
        strategy = "vmap"
        chunk = 40
        checkpoint_interval = 0.0
        snapshot_interval = 0.01

        [scene]
        n = 40
        sigma = 100.0
        sizes = "bidisperse-normal-0.2"
        seed = 3

        [grid]
        phi = [0.70, 0.72, 0.74]
    """))
    killed, ref = tmp_path / "killed", tmp_path / "ref"
    for name, folder in (("killed.toml", killed), ("ref.toml", ref)):
        (tmp_path / name).write_text(cfg.read_text().replace("OUT", str(folder)))
    env = {k: v for k, v in os.environ.items() if k != "JAX_ENABLE_X64"}
    cmd = [sys.executable, "-m", "jaxsusp", "sweep", "--quiet"]
    # the CLI, made to SIGKILL itself right after the 3rd checkpoint of the φ = 0.74 member
    # (part-way through the second ensemble): a kill at a known, reproducible point
    killer = tmp_path / "killer.py"
    killer.write_text(textwrap.dedent("""
        import os, signal, sys
        import jaxsusp.ensemble as ens
        from jaxsusp.cli import main
        real, count = ens.write_atomic, [0]
        def write(path, scene, *a, **k):
            real(path, scene, *a, **k)
            if scene.phi == 0.74:
                count[0] += 1
                if count[0] == 3:
                    os.kill(os.getpid(), signal.SIGKILL)
        ens.write_atomic = write
        sys.exit(main(["sweep", "--quiet", sys.argv[1]]))
    """))
    proc = subprocess.run([sys.executable, str(killer), str(tmp_path / "killed.toml")], env=env, capture_output=True)
    assert proc.returncode == -signal.SIGKILL, proc.stderr[-2000:]
    idx = json.loads((killed / "index.json").read_text())
    status = {m["scene"]["phi"]: m["status"] for m in idx["members"]}
    assert status[0.70] == status[0.72] == "done" and status[0.74] != "done", status
    finished = {m["file"]: os.stat(killed / m["file"]).st_mtime_ns for m in idx["members"] if m["status"] == "done"}
    assert subprocess.run(cmd + [str(tmp_path / "killed.toml")], env=env, capture_output=True).returncode == 0
    assert subprocess.run(cmd + [str(tmp_path / "ref.toml")], env=env, capture_output=True).returncode == 0
    for f, t in finished.items():  # finished members were not redone
        assert os.stat(killed / f).st_mtime_ns == t
    for m in json.loads((ref / "index.json").read_text())["members"]:
        a, b = _rheology(killed / m["file"]), _rheology(ref / m["file"])
        for k in a:  # bitwise: the killed member continued from its checkpoint
            np.testing.assert_array_equal(a[k], b[k], err_msg=f"{m['file']} {k}")


@pytest.mark.slow
def test_dask_local_cluster_gives_the_local_results(tmp_path):
    distributed = pytest.importorskip("distributed")
    grid = {"phi": [0.72, 0.74], "sigma": [50.0, 100.0]}
    local = sweep(grid, base=BASE, strain=0.01, out=tmp_path / "local", ensemble_size=2, **KW)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as lc, \
            distributed.Client(lc) as client:
        remote = sweep(grid, base=BASE, strain=0.01, out=tmp_path / "dask", ensemble_size=2, client=client, **KW)
    assert [r["file"] for r in remote.rows] == [r["file"] for r in local.rows]
    for r in local.rows:
        a, b = _rheology(tmp_path / "local" / r["file"]), _rheology(tmp_path / "dask" / r["file"])
        for k in a:
            np.testing.assert_allclose(a[k], b[k], rtol=1e-12, atol=0)
    assert all(r["status"] == "done" for r in remote.rows)


def test_config_errors(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[sweep]\nout='x'\n")
    with pytest.raises(ValueError, match="strain"):
        load_config(p)
    p.write_text("[sweep]\nstrain=1\nworkers=3\n")
    with pytest.raises(ValueError, match="workers"):
        load_config(p)
    p.write_text("[sweep]\nstrain=1\n[grids]\nphi=[0.7]\n")
    with pytest.raises(ValueError, match="grids"):
        load_config(p)


@pytest.mark.parametrize("name", ["paper_rheology_n500.toml", "paper_rheology_n1000.toml"])
def test_shipped_paper_configs_describe_the_issue_scenes(name):
    from pathlib import Path

    cfg = load_config(Path(__file__).parents[1] / "examples" / name)
    scenes = expand(cfg["scene"], cfg["grid"])
    assert len(scenes) == 10
    assert {s.sizes for s in scenes} == {"normal-0.2", "bidisperse-normal-0.2"}
    assert sorted({s.phi for s in scenes}) == [0.70, 0.73, 0.75, 0.77, 0.78]
    assert all((s.sigma, s.kn, s.mu, s.n) == (25.0, 2000.0, 0.5, int(name.split("_n")[1].split(".")[0]))
               for s in scenes)
    assert cfg["sweep"]["strain"] > cfg["sweep"]["transient"] > 0


@pytest.mark.slow
def test_a_dask_worker_killed_mid_task_loses_nothing_and_duplicates_nothing(tmp_path):
    """SIGKILL the worker process that holds a member's lock once that member has checkpointed: Dask reruns the
    lost task on a (restarted) worker, which takes the dead writer's lock over and resumes from the checkpoint;
    every member finishes once (no rows lost or repeated), with the rheology of an uninterrupted local sweep (to
    1e-12, as for the uninterrupted Dask sweep above: another process's compiled program)."""
    distributed = pytest.importorskip("distributed")
    import threading
    import time

    grid = {"phi": [0.72, 0.74]}
    kw = dict(KW, checkpoint_interval=0.0)
    local = sweep(grid, base=BASE, strain=0.04, out=tmp_path / "local", ensemble_size=2, **kw)
    out = tmp_path / "dask"
    killed = {}

    def killer():
        for _ in range(2400):
            for lock in out.glob("*.h5.lock"):
                h5 = lock.with_suffix("")
                try:
                    with h5py.File(h5, "r") as f:
                        rows = f["rheology/strain"].shape[0]
                    pid = json.loads(lock.read_text())["pid"]
                except (OSError, KeyError, ValueError):
                    continue
                if rows >= 2 * RUN_KW.get("chunk", 20):
                    os.kill(pid, signal.SIGKILL)
                    killed.update(pid=pid, rows=rows)
                    return
            time.sleep(0.05)

    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as lc, \
            distributed.Client(lc) as client:
        t = threading.Thread(target=killer, daemon=True)
        t.start()
        remote = sweep(grid, base=BASE, strain=0.04, out=out, ensemble_size=2, client=client, **kw)
        t.join(timeout=1)
    assert killed, "the worker was never killed (the task finished first)"
    idx = json.loads((out / "index.json").read_text())
    assert sorted(m["file"] for m in idx["members"]) == sorted(r["file"] for r in local.rows)  # each once
    assert all(m["status"] == "done" for m in idx["members"])
    assert sorted(p.name for p in out.glob("*.h5")) == sorted(r["file"] for r in local.rows)
    for r in local.rows:
        a, b = _rheology(tmp_path / "local" / r["file"]), _rheology(out / r["file"])
        for k in a:
            assert a[k].shape == b[k].shape
            np.testing.assert_allclose(a[k], b[k], rtol=1e-12, atol=0)
    assert [r["file"] for r in remote.rows] == [r["file"] for r in local.rows]
