"""Ensembles: vmapped and sharded members reproduce single runs; freezing, compaction, overflow, resume."""

import json

import os
import subprocess
import sys
import textwrap

import h5py
import jax.numpy as jnp
import numpy as np
import pytest

from jaxsusp import Scene, run
from jaxsusp import neighbours as nb
from jaxsusp.dynamics import ErrorCode
from jaxsusp.ensemble import check_compatible, run_ensemble

BASE = dict(n=40, phi=0.74, sigma=100.0, sizes="bidisperse-normal-0.2", seed=3)
RUN_KW = dict(chunk=40, checkpoint_interval=0.0, snapshot_interval=0.01)
KW = dict(RUN_KW, strategy="vmap")


def _members():
    return [
        Scene(**BASE),
        Scene(**{**BASE, "phi": 0.72, "seed": 5, "sigma": 50.0}),  # other box, σ: own dt and γ̇
        Scene(**{**BASE, "mu": 1.0, "sizes": "normal-0.2", "kn": 500.0}),
    ]


def _compare(a_path, b_path, rtol):
    with h5py.File(a_path) as a, h5py.File(b_path) as b:
        for name in ("strain", "sigma_xy", "shear_rate", "dt", "eta_r", "n_contacts", "n_sliding"):
            x, y = a["rheology"][name][()], b["rheology"][name][()]
            assert x.shape == y.shape, name
            np.testing.assert_allclose(x, y, rtol=rtol, atol=1e-12, err_msg=name)
        np.testing.assert_array_equal(a["snapshots/step"][()], b["snapshots/step"][()])
        last = sorted(k for k in a["snapshots"] if k.isdigit())[-1]
        np.testing.assert_allclose(a[f"snapshots/{last}/positions"][()], b[f"snapshots/{last}/positions"][()],
                                   rtol=0, atol=1e-9)
        np.testing.assert_array_equal(a[f"snapshots/{last}/contacts/state"][()], b[f"snapshots/{last}/contacts/state"][()])


@pytest.mark.slow
def test_ensemble_members_match_single_runs(tmp_path):
    """Different φ, σ, μ, k_n, sizes and target strains (one member freezes early and stays a frozen lane)."""
    scenes = _members()
    targets = [0.02, 0.01, 0.02]
    ens = run_ensemble(scenes, targets, [tmp_path / f"e{k}.h5" for k in range(3)], **KW)
    for k, (sc, t) in enumerate(zip(scenes, targets)):
        solo = run(sc, t, tmp_path / f"s{k}.h5", **RUN_KW)
        assert ens[k].n_steps == solo.n_steps
        assert ens[k].strain == pytest.approx(solo.strain, rel=1e-12)
        _compare(tmp_path / f"e{k}.h5", tmp_path / f"s{k}.h5", rtol=1e-10)
    # members advanced independently: different step counts for the same strain
    assert len({r.n_steps for r in ens}) > 1


@pytest.mark.parametrize("kill_at, targets", [(4, (0.02, 0.02)), (5, (0.02, 0.006))])
def test_ensemble_resume_continues_identically(tmp_path, monkeypatch, kill_at, targets):
    """Interrupt an ensemble at a checkpoint write, resume: bit for bit the uninterrupted run. Write 4 is after
    both members' first chunk; write 5 falls between the two members' writes of the second chunk, the one in
    which the second member reaches its (shorter) target, so the files resume one chunk apart."""
    import jaxsusp.ensemble as ens

    scenes = _members()[:2]
    full = [tmp_path / f"f{k}.h5" for k in range(2)]
    part = [tmp_path / f"p{k}.h5" for k in range(2)]
    run_ensemble(scenes, list(targets), full, **KW)
    real, count = ens.write_atomic, [0]

    class Killed(Exception):
        pass

    def write(*a, **k):
        real(*a, **k)
        count[0] += 1
        if count[0] == kill_at:  # 2 initial files, then one write per member and chunk
            raise Killed

    monkeypatch.setattr(ens, "write_atomic", write)
    with pytest.raises(Killed):
        run_ensemble(scenes, list(targets), part, **KW)
    monkeypatch.setattr(ens, "write_atomic", real)
    rows = []
    for f in part:
        with h5py.File(f) as fh:
            rows.append(fh["rheology/strain"].shape[0])
    assert (rows[0] != rows[1]) == (kill_at == 5)  # the files resume a chunk apart in the second case
    again = run_ensemble(scenes, list(targets), part, **KW)
    for a, b in zip(full, part):
        with h5py.File(a) as fa, h5py.File(b) as fb:
            for name in ("strain", "sigma_xy", "dt", "shear_rate"):
                np.testing.assert_array_equal(fa["rheology"][name][()], fb["rheology"][name][()])
            np.testing.assert_array_equal(fa["checkpoint/.positions"][()], fb["checkpoint/.positions"][()])
    # finished members are not advanced again
    n_before = [r.n_steps for r in again]
    assert [r.n_steps for r in run_ensemble(scenes, list(targets), part, **KW)] == n_before


@pytest.mark.slow  # heavy (30-60 s); the path it drives is covered in the default run: CI's 20-minute budget
def test_ensemble_overflow_is_recovered_for_all_members(tmp_path, monkeypatch):
    import jaxsusp.runner as runner

    real = nb.allocate

    def exact(*a, **k):  # a list with no headroom: the first rebuild that finds one more pair overflows
        spec, nl = real(*a, **k)
        spec = spec.__class__(**{**spec.__dict__, "capacity": int(nl.count)})
        return spec, nb.build(spec, nl.reference, jnp.asarray(a[1]), a[2])

    monkeypatch.setattr(runner.nb, "allocate", exact)
    base = dict(n=100, phi=0.8, sigma=100.0, skin=0.05)  # small skin: frequent rebuilds
    scenes = [Scene(**base, seed=1), Scene(**{**base, "seed": 1, "sigma": 20.0})]
    res = run_ensemble(scenes, 0.05, [tmp_path / "a.h5", tmp_path / "b.h5"], chunk=20, checkpoint_interval=0.0)
    caps = []
    for r in res:
        with h5py.File(r.path) as f:
            assert f["rheology/strain"].shape[0] == r.n_steps
            assert np.all(f["rheology/errors"][()] & int(ErrorCode.PAIR_OVERFLOW) == 0)
            growth = json.loads(f["checkpoint"].attrs["capacity_growth"])  # logged, as run() logs it
            # the chunk overflowed, was grown and redone: each growth to a larger list, ending at the file's list
            assert growth and all(g["capacity_to"] > g["capacity_from"] and g["strain"] >= 0 for g in growth)
            assert growth[-1]["capacity_to"] == f["checkpoint/.stretch"].shape[0]
            caps.append([(g["capacity_from"], g["capacity_to"]) for g in growth])
    assert caps[0] == caps[1]  # one capacity for all members: the same events in every file


@pytest.mark.parametrize(
    "change,match",
    [
        (dict(n=50), "n = 50"),
        (dict(precision="float32"), "precision"),
        (dict(contacts=False), "force terms"),
        (dict(sigma=None, shear_rate=1.0), "stress and rate"),
        (dict(h_cut=0.4), "h_cut"),
    ],
)
def test_incompatible_members_are_refused(change, match):
    with pytest.raises(ValueError, match=match):
        check_compatible([Scene(**BASE), Scene(**{**BASE, **change})])


def test_auto_strategy_is_the_measured_choice():
    import jax

    from jaxsusp.ensemble import default_strategy

    if jax.default_backend() == "cpu":
        assert default_strategy(8) == "sequential"
    else:
        assert default_strategy(1) == "vmap"


def test_bad_arguments(tmp_path):
    sc = Scene(**BASE)
    with pytest.raises(ValueError, match="one path per scene"):
        run_ensemble([sc, sc], 0.01, [tmp_path / "a.h5"])
    with pytest.raises(ValueError, match="distinct"):
        run_ensemble([sc, sc], 0.01, [tmp_path / "a.h5", tmp_path / "a.h5"])
    with pytest.raises(ValueError, match="strategy"):
        run_ensemble([sc], 0.01, [tmp_path / "a.h5"], strategy="gpu")
    with pytest.raises(ValueError, match="strain"):
        run_ensemble([sc], [0.01, 0.02], [tmp_path / "a.h5"])


@pytest.mark.slow
def test_sharded_matches_vmapped_on_two_cpu_devices(tmp_path):
    """Three members on 2 forced host devices (one padding slot) vs the vmapped program."""
    script = tmp_path / "shard.py"
    script.write_text(textwrap.dedent(f"""
        import jax, h5py, numpy as np
        from jaxsusp import Scene
        from jaxsusp.ensemble import run_ensemble
        assert len(jax.devices()) == 2, jax.devices()
        base = {BASE!r}
        scenes = [Scene(**base), Scene(**{{**base, "phi": 0.72, "seed": 5}}), Scene(**{{**base, "sigma": 30.0}})]
        kw = dict(chunk=40, checkpoint_interval=0.0, snapshot_interval=0.01)
        out = {str(tmp_path)!r}
        a = run_ensemble(scenes, 0.01, [f"{{out}}/v{{k}}.h5" for k in range(3)], strategy="vmap", **kw)
        b = run_ensemble(scenes, 0.01, [f"{{out}}/s{{k}}.h5" for k in range(3)], strategy="shard", **kw)
        worst = 0.0
        for k in range(3):
            with h5py.File(f"{{out}}/v{{k}}.h5") as fa, h5py.File(f"{{out}}/s{{k}}.h5") as fb:
                x, y = fa["rheology/sigma_xy"][()], fb["rheology/sigma_xy"][()]
                assert x.shape == y.shape
                worst = max(worst, float(np.max(np.abs(x - y) / np.abs(y))))
        print("WORST", worst)
    """))
    env = {k: v for k, v in os.environ.items() if k != "JAX_ENABLE_X64"}
    env["XLA_FLAGS"] = (env.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=2").strip()
    out = subprocess.run([sys.executable, str(script)], env=env, capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    worst = float(out.stdout.split("WORST")[-1])
    assert worst < 1e-10
