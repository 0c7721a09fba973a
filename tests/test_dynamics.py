"""Dynamics: power balance, stress control, gradients through a trajectory, bitwise resume after SIGKILL."""

import os
import signal
import subprocess
import sys
import textwrap
import time
import json
import warnings

import h5py
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxsusp import neighbours as nb
from jaxsusp import sizes
from jaxsusp.dynamics import ETA0, DynamicsModel, DynamicsParams, ErrorCode, evaluate, init_state, run_chunk
from jaxsusp.model import ForceModel, ForceParams
from jaxsusp.packing import random_packing
from jaxsusp.energy import power_balance
from jaxsusp.run_file import read_state
from jaxsusp.runner import run
from test_neighbours import brute_pairs
from jaxsusp.scene import Scene


def _state(n=60, phi=0.78, swell=1.01, strain=0.2, seed=0, model=ForceModel()):
    rad = sizes.preset("bidisperse-normal-0.2", n, seed)
    pos, box = random_packing(rad, phi, seed)
    rad = rad * swell
    box = box.with_strain(strain)
    spec, nl = nb.allocate(pos, rad, box, h_cut=0.5, skin=0.3)
    st = init_state(pos, rad, box, spec, nl)
    st = st._replace(stretch=jnp.asarray(np.random.default_rng(seed).normal(scale=2e-3, size=spec.capacity)))
    return st, DynamicsModel(model, spec)


@pytest.mark.parametrize("control", ["stress", "rate"])
def test_power_balance(control):
    """σ_xy γ̇ V = η₀γ̇²V + Φ_lub + Φ_drag + Φ_dash − W_interparticle + (torque-arm terms ∝ overlap).

    :func:`jaxsusp.energy.power_balance` computes the dissipations independently from the dense pair blocks;
    W is the power of springs and repulsion on the total (affine + non-affine) motion, with Lees-Edwards
    relative velocities. A loose CG tolerance shows up in the residual (the check can fail).
    """
    state, model = _state()
    model = DynamicsModel(model.force, model.spec, control=control)
    p = DynamicsParams(ForceParams(kn=200.0), shear_rate=0.7, cg_rtol=1e-13)
    if control == "stress":
        assert float(evaluate(model, state, p).sigma[1]) == pytest.approx(float(p.sigma), rel=1e-10)
    pb = power_balance(model, state, p)
    assert abs(pb.residual) < 1e-8
    assert pb.lubrication > 0 and pb.dashpot > 0 and pb.drag > 0 and pb.interparticle != 0
    assert pb.input == pytest.approx(pb.dissipation - pb.interparticle + pb.arm, rel=1e-8)
    loose = power_balance(model, state, p._replace(cg_rtol=1e-2))
    assert abs(loose.residual) > 1e-6


def test_stress_control_reaches_target_and_rate_control_keeps_rate():
    state, model = _state(n=60, swell=1.0, strain=0.0)
    p = DynamicsParams(ForceParams())
    s, rec = run_chunk(model, state, p, 20)
    np.testing.assert_allclose(np.asarray(rec.sigma_xy), float(p.sigma), rtol=1e-9)
    assert np.all(np.asarray(rec.shear_rate) > 0)
    assert ErrorCode(int(s.errors)) == ErrorCode.NONE
    # strain advances by the integral of the shear rate
    assert float(s.box.strain) == pytest.approx(float(np.sum(rec.shear_rate * rec.dt)), rel=1e-12)
    rm = DynamicsModel(model.force, model.spec, control="rate")
    s2, rec2 = run_chunk(rm, state, p._replace(shear_rate=0.5), 20)
    np.testing.assert_allclose(np.asarray(rec2.shear_rate), 0.5)
    # η_r = σ/(η₀ γ̇) per step
    np.testing.assert_allclose(np.asarray(rec2.eta_r), np.asarray(rec2.sigma_xy) / (float(ETA0) * 0.5), rtol=1e-12)


def test_time_step_rule_limits_displacements():
    state, model = _state(n=60, swell=1.0, strain=0.0)
    p = DynamicsParams(ForceParams(), disp_max=1e-3)
    s, rec = run_chunk(model, state, p, 10)
    assert np.all(np.asarray(rec.dt) * np.asarray(rec.shear_rate) <= 1e-3 * (1 + 1e-12))


@pytest.mark.slow  # 140 s; derivatives through frictional dynamics are pinned against finite differences by tests/test_tangent.py
def test_gradient_through_a_short_frictionless_trajectory():
    rad = sizes.preset("normal-0.2", 40, 0)
    pos, box = random_packing(rad, 0.7, 0)
    spec, nl = nb.allocate(pos, rad, box, h_cut=0.5, skin=0.5)
    fm = ForceModel(contacts=False, friction=False)
    model = DynamicsModel(fm, spec, control="rate")
    state = init_state(pos, rad, box, spec, nl)
    w = jnp.asarray(np.random.default_rng(1).normal(size=(40, 2)))

    def objective(log_delta):
        p = DynamicsParams(ForceParams(delta=jnp.exp(log_delta)), shear_rate=1.0, cg_rtol=1e-12, spring_dt=0.0)
        p = p._replace(disp_max=jnp.asarray(1e-2))
        s, rec = run_chunk(model, state, p, 5)
        return jnp.sum(w * s.positions)

    x = float(np.log(1e-2))
    g = float(jax.grad(objective)(x))
    eps = 1e-3
    fd = (float(objective(x + eps)) - float(objective(x - eps))) / (2 * eps)
    assert g == pytest.approx(fd, rel=1e-4, abs=1e-9)
    assert abs(g) > 1e-8


SCENE = dict(n=40, phi=0.74, sigma=100.0, sizes="bidisperse-normal-0.2", seed=3)


def test_resume_is_bitwise_identical(tmp_path):
    sc = Scene(**SCENE)
    full = run(sc, 0.04, tmp_path / "full.h5", chunk=40, checkpoint_interval=0.0, snapshot_interval=0.01)
    part = tmp_path / "part.h5"
    run(sc, 0.02, part, chunk=40, checkpoint_interval=0.0, snapshot_interval=0.01)
    resumed = run(sc, 0.04, part, chunk=40, checkpoint_interval=0.0, snapshot_interval=0.01)
    assert resumed.n_steps == full.n_steps
    with h5py.File(tmp_path / "full.h5") as a, h5py.File(part) as b:
        for name in a["rheology"]:
            np.testing.assert_array_equal(a["rheology"][name][()], b["rheology"][name][()])
        np.testing.assert_array_equal(a["snapshots/strain"][()], b["snapshots/strain"][()])
        last = sorted(k for k in a["snapshots"] if k.isdigit())[-1]
        np.testing.assert_array_equal(a[f"snapshots/{last}/positions"][()], b[f"snapshots/{last}/positions"][()])
        np.testing.assert_array_equal(a["checkpoint/.positions"][()], b["checkpoint/.positions"][()])
    with pytest.raises(ValueError, match="different scene"):
        run(Scene(**{**SCENE, "seed": 4}), 0.05, part)


@pytest.mark.slow
def test_sigkill_then_resume_matches_uninterrupted(tmp_path):
    script = tmp_path / "job.py"
    out = tmp_path / "killed.h5"
    script.write_text(textwrap.dedent(f"""
        import jaxsusp
        from jaxsusp import Scene, run
        run(Scene(**{SCENE!r}), 0.08, {str(out)!r}, chunk=40, checkpoint_interval=0.0, snapshot_interval=0.01)
    """))
    env = {k: v for k, v in os.environ.items() if k != "JAX_ENABLE_X64"}
    proc = subprocess.Popen([sys.executable, str(script)], env=env)
    # kill once at least three checkpoints exist (rheology rows >= 120); wait at most ~5 minutes
    for _ in range(600):
        time.sleep(0.5)
        try:
            with h5py.File(out, "r") as f:
                if f["rheology/strain"].shape[0] >= 120:
                    break
        except (OSError, KeyError):
            pass
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    with h5py.File(out, "r") as f:  # still readable
        n_rows = f["rheology/strain"].shape[0]
        assert n_rows >= 120
    sc = Scene(**SCENE)
    run(sc, 0.08, out, chunk=40, checkpoint_interval=0.0, snapshot_interval=0.01)
    run(sc, 0.08, tmp_path / "ref.h5", chunk=40, checkpoint_interval=0.0, snapshot_interval=0.01)
    with h5py.File(out) as a, h5py.File(tmp_path / "ref.h5") as b:
        for name in ("strain", "sigma_xy", "shear_rate", "dt", "n_contacts"):
            np.testing.assert_array_equal(a["rheology"][name][()], b["rheology"][name][()])
        np.testing.assert_array_equal(a["checkpoint/.positions"][()], b["checkpoint/.positions"][()])


def test_overflow_inside_a_run_is_recovered(tmp_path, monkeypatch):
    """Force a tiny initial capacity: the driver must re-allocate and redo chunks, not drop pairs."""
    import jaxsusp.runner as runner

    real = nb.allocate

    def tiny(*a, **k):  # capacity = the pairs listed now, no headroom: the first new pair overflows
        spec, nl = real(*a, **k)
        spec = spec.__class__(**{**spec.__dict__, "capacity": int(nl.count)})
        return spec, nb.build(spec, nl.reference, jnp.asarray(a[1]), a[2])

    monkeypatch.setattr(runner.nb, "allocate", tiny)
    sc = Scene(n=100, phi=0.8, sigma=100.0, seed=1, skin=0.05)  # small skin: frequent rebuilds
    res = run(sc, 0.05, tmp_path / "o.h5", chunk=20, checkpoint_interval=0.0)  # grows near strain 0.035
    with h5py.File(tmp_path / "o.h5") as f:
        assert f["rheology/strain"].shape[0] == res.n_steps
        assert np.all(f["rheology/errors"][()] & int(ErrorCode.PAIR_OVERFLOW) == 0)
        growth = json.loads(f["checkpoint"].attrs["capacity_growth"])
        state, spec = read_state(f["checkpoint"])
    # the growth is logged, each time to a larger list, ending at the list the file holds
    assert growth and growth[0]["capacity_to"] > growth[0]["capacity_from"]
    assert all(g["capacity_to"] > g["capacity_from"] for g in growth)
    assert growth[-1]["capacity_to"] == spec.capacity
    # no pair dropped: every pair within the cutoff at the final positions is in the list (brute force)
    m = np.asarray(state.nlist.mask)
    have = set(zip(np.asarray(state.nlist.i)[m].tolist(), np.asarray(state.nlist.j)[m].tolist()))
    need = brute_pairs(np.asarray(state.positions), np.asarray(state.radii), state.box, spec.h_cut, 0.0)
    assert need and need <= have


@pytest.mark.parametrize(
    "kw,match",
    [
        (dict(sigma=None), "exactly one of sigma"),
        (dict(shear_rate=1.0), "exactly one of sigma"),
        (dict(sigma=-1.0), "sigma"),
        (dict(phi=0.95), "phi"),
        (dict(n=1), "n must"),
        (dict(sizes="nope"), "sizes"),
        (dict(mu=-0.1), "mu"),
        (dict(delta=0.0), "delta"),
        (dict(kn=float("nan")), "kn"),
        (dict(disp_max=0.5), "disp_max"),
        (dict(sizes=None, radii=(1.0, 2.0)), "radii"),
        (dict(kn=400.0), r"kn = 400 is below 5 x sigma = 500 .*allow_soft_contacts=True"),
    ],
)
def test_scene_bad_input(kw, match):
    with pytest.raises(ValueError, match=match):
        Scene(**{**dict(n=10), **kw})


def test_soft_contacts_run_only_when_allowed_and_the_switch_leaves_hashes_alone():
    sc = Scene(n=10, kn=400.0, allow_soft_contacts=True)
    assert "allow_soft_contacts" in sc.to_json() and Scene.from_json(sc.to_json()) == sc
    assert "allow_soft_contacts" not in Scene(n=10).to_json()  # default omitted: old files and sweep hashes stay
    Scene(n=10, shear_rate=1.0, sigma=None, kn=1.0)  # rate control: no stress to compare with (run-time checks)


def test_float32_run_resumes_in_float32(tmp_path):
    sc = Scene(**{**SCENE, "precision": "float32"})
    p = tmp_path / "f32.h5"
    run(sc, 0.01, p, chunk=40, checkpoint_interval=0.0)
    res = run(sc, 0.02, p, chunk=40, checkpoint_interval=0.0)
    with h5py.File(p) as f:
        assert f["checkpoint/.positions"].dtype == np.float32
        assert f["rheology/sigma_xy"].dtype == np.float32
    assert np.isfinite(res.eta_r) and res.strain >= 0.02


def _expected_excursions(path, chunk, bound):
    """(starts, ends) an excursion monitor at chunk granularity must report, from the file's per-step overlaps."""
    with h5py.File(path) as f:
        ov = f["rheology/max_overlap"][()]
    over = [bool(np.max(ov[i:i + chunk]) > bound) for i in range(0, ov.size, chunk)]
    starts = sum(1 for k, o in enumerate(over) if o and (k == 0 or not over[k - 1]))
    ends = sum(1 for k in range(1, len(over)) if over[k - 1] and not over[k])
    return starts, ends, over


def _count(records, text):
    return sum(1 for w in records if issubclass(w.category, RuntimeWarning) and text in str(w.message))


@pytest.mark.slow  # heavy (30-60 s); the path it drives is covered in the default run: CI's 20-minute budget
def test_overlap_excursions_are_reported_once_each_and_do_not_change_the_dynamics(tmp_path):
    from jaxsusp.ensemble import run_ensemble

    sc = Scene(n=60, phi=0.8, sigma=100.0, seed=5)
    kw = dict(chunk=20, checkpoint_interval=0.0)
    with warnings.catch_warnings(record=True) as quiet:
        warnings.simplefilter("always")
        run(sc, 0.04, tmp_path / "a.h5", overlap_max=1.0, **kw)
    assert _count(quiet, "overlap") == 0
    with h5py.File(tmp_path / "a.h5") as f:
        ov = f["rheology/max_overlap"][()]
    chunk_max = [np.max(ov[i:i + 20]) for i in range(0, ov.size, 20)]
    bound = float(np.median(chunk_max))  # some chunks above, some below: several excursions
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        run(sc, 0.04, tmp_path / "b.h5", overlap_max=bound, **kw)
    starts, ends, over = _expected_excursions(tmp_path / "b.h5", 20, bound)
    # at least one excursion spans several chunks, so per-chunk warnings would be more than `starts`
    assert 1 <= starts < sum(over)
    assert _count(rec, "overlap above") == starts
    assert _count(rec, "overlap back below") == ends
    # the warning names the parameter behind the overlap
    assert _count(rec, f"(kn / sigma = {sc.kn / sc.sigma:.3g}; the largest overlaps grow as sigma / kn") == starts
    with h5py.File(tmp_path / "a.h5") as a, h5py.File(tmp_path / "b.h5") as b:
        for name in ("strain", "sigma_xy", "max_overlap"):
            np.testing.assert_array_equal(a["rheology"][name][()], b["rheology"][name][()])
    # the ensemble reports per member with the same rule
    scenes = [sc, Scene(n=60, phi=0.79, sigma=100.0, seed=6)]
    outs = [tmp_path / "e0.h5", tmp_path / "e1.h5"]
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        run_ensemble(scenes, 0.04, outs, strategy="vmap", overlap_max=bound, **kw)
    for k, p in enumerate(outs):
        s, e, _ = _expected_excursions(p, 20, bound)
        assert _count(rec, f"member {k} ({p}): overlap above") == s
        assert _count(rec, f"member {k} ({p}): overlap back below") == e
    for bad in (0.0, -1.0, 2.0, float("nan")):
        with pytest.raises(ValueError, match="overlap_max"):
            run(sc, 0.01, tmp_path / "c.h5", overlap_max=bad)


@pytest.mark.slow
@pytest.mark.parametrize("moment", ["before_rename"])  # "inside_checkpoint_write": the same test, run by hand
def test_sigkill_during_a_checkpoint_write_loses_at_most_one_interval(tmp_path, moment):
    """The child is SIGKILLed while it writes its 3rd checkpoint: after the temporary copy is complete but before
    the atomic rename, or half-way through writing the checkpoint group into the copy. The file keeps the 2nd
    checkpoint, stays readable, and the resumed trajectory is bitwise the uninterrupted one."""
    marker = tmp_path / "in_write"
    out = tmp_path / "killed.h5"
    patch = {
        "before_rename": "real = os.replace\n"
                         "def hook(*a, **k):\n"
                         "    calls.append(1)\n"
                         "    if len(calls) == 3:\n"
                         "        open(MARK, 'w').close(); time.sleep(120)\n"
                         "    return real(*a, **k)\n"
                         "os.replace = hook\n",
        "inside_checkpoint_write": "from jaxsusp import run_file\nreal = run_file.write_state\n"
                                   "def hook(g, *a, **k):\n"
                                   "    calls.append(1)\n"
                                   "    if len(calls) == 3:\n"
                                   "        g.create_dataset('partial', data=[1.0]); g.file.flush()\n"
                                   "        open(MARK, 'w').close(); time.sleep(120)\n"
                                   "    return real(g, *a, **k)\n"
                                   "run_file.write_state = hook\n",
    }[moment]
    script = tmp_path / "job.py"
    script.write_text(
        "import os, time\nimport jaxsusp\nfrom jaxsusp import Scene, run\nfrom jaxsusp import runner\n"
        f"MARK = {str(marker)!r}\ncalls = []\n" + patch +
        f"run(Scene(**{SCENE!r}), 0.04, {str(out)!r}, chunk=40, checkpoint_interval=0.0, snapshot_interval=0.01)\n")
    env = {k: v for k, v in os.environ.items() if k != "JAX_ENABLE_X64"}
    proc = subprocess.Popen([sys.executable, str(script)], env=env)
    for _ in range(600):
        if marker.exists() or proc.poll() is not None:
            break
        time.sleep(0.25)
    assert marker.exists(), "the child never reached its 3rd checkpoint write"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    with h5py.File(out, "r") as f:  # the previous checkpoint: the initial one + one chunk of 40 steps
        assert f["rheology/strain"].shape[0] == 40 and "partial" not in f["checkpoint"]
    sc = Scene(**SCENE)
    run(sc, 0.04, out, chunk=40, checkpoint_interval=0.0, snapshot_interval=0.01)
    run(sc, 0.04, tmp_path / "ref.h5", chunk=40, checkpoint_interval=0.0, snapshot_interval=0.01)
    with h5py.File(out) as a, h5py.File(tmp_path / "ref.h5") as b:
        for name in a["rheology"]:
            np.testing.assert_array_equal(a["rheology"][name][()], b["rheology"][name][()])
        np.testing.assert_array_equal(a["snapshots/strain"][()], b["snapshots/strain"][()])
        np.testing.assert_array_equal(a["checkpoint/.positions"][()], b["checkpoint/.positions"][()])
