"""jaxsusp.lyapunov: the homogeneous tangent dynamics and the Lyapunov spectrum.

Oracles: a central difference of two runs from perturbed start states (the propagated tangent is the exact
derivative of the end state); a linear map of known eigenvalues (the re-orthonormalisation recovers
log|λ_i|); one tangent carried without re-orthonormalisation (its norm's growth is the first exponent,
which also checks that the dropped leaves, angles and time, do not act back on the dynamics).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxsusp import Scene, initial_state, lyapunov
from jaxsusp.dynamics import jitted_step

SCENE = Scene(n=40, phi=0.78, sigma=100.0)


@pytest.fixture(scope="module")
def sheared():
    state, model, params = initial_state(SCENE)
    step = jitted_step(model)
    sliding = 0
    for i in range(800):  # into the flow (strain ≈ 0.2): contacts, Coulomb sliding
        state, rec = step(state, params)
        sliding += int(rec.n_sliding) if i >= 700 else 0
    assert int(rec.n_contacts) > 10 and sliding > 0
    return state, model, params


def _random_tangent(state, k, seed):
    rng = np.random.default_rng(seed)
    t = {"positions": rng.standard_normal(state.positions.shape + (k,)),
         "angles": np.zeros(state.angles.shape + (k,)), "strain": np.zeros((k,)), "time": np.zeros((k,)),
         "stretch": np.zeros(state.stretch.shape + (k,))}
    return t


def test_the_propagated_tangent_is_the_derivative_of_the_end_state(sheared):
    state, model, params = sheared
    t0 = _random_tangent(state, 1, 0)
    n = 80
    end, t = lyapunov.propagate(model, params, state, t0, n)
    step = jitted_step(model)
    eps = 1e-7
    ends, sliding = [], 0
    for s in (1, -1):
        x = state._replace(positions=state.positions + s * eps * jnp.asarray(t0["positions"][..., 0]))
        for _ in range(n):
            x, rec = step(x, params)
            assert int(rec.errors) == 0
            sliding += int(rec.n_sliding)
        ends.append(np.asarray(x.positions))
    assert sliding > 0  # through Coulomb sliding
    np.testing.assert_allclose(end.positions, ends[0] * 0.5 + ends[1] * 0.5, rtol=0, atol=1e-9)
    d = (ends[0] - ends[1]) / (2 * eps)
    tan = np.asarray(t["positions"][..., 0])
    assert np.max(np.abs(tan - d)) < 1e-5 * np.max(np.abs(d))
    assert np.max(np.abs(tan)) > 1.0  # it grew or moved: not the identity


def test_the_reorthonormalisation_recovers_the_exponents_of_a_linear_map():
    # a (D, D) map of known eigenvalues acting on the feedback leaves of a small tangent dict
    rng = np.random.default_rng(1)
    shapes = {"positions": (3, 2), "angles": (3,), "strain": (), "time": (), "stretch": (2, 2)}
    d = 3 * 2 + 1 + 2 * 2  # positions, strain, stretch: the feedback leaves
    k = 4
    lam = np.array([3.0, 1.5, 0.9, 0.5, 0.3, 0.25, 0.2, 0.15, 0.1, 0.08, 0.05])
    p = rng.standard_normal((d, d))
    a = p @ np.diag(lam) @ np.linalg.inv(p)
    t = {key: jnp.asarray(rng.standard_normal((1,) + sh + (k,))) for key, sh in shapes.items()}
    t, _ = lyapunov._reorthonormalise(t)
    total = np.zeros(k)
    steps = 200
    for _ in range(steps):
        t = lyapunov._unflat(t, jnp.asarray(a) @ lyapunov._flat(t))
        t, logr = lyapunov._reorthonormalise(t)
        total += np.asarray(logr)
    np.testing.assert_allclose(total / steps, np.log(lam[:k]), atol=0.02)
    assert float(jnp.abs(t["angles"]).max()) == 0.0 and float(jnp.abs(t["time"]).max()) == 0.0


def test_the_first_exponent_is_the_growth_of_one_carried_tangent(sheared):
    state, model, params = sheared
    t0 = _random_tangent(state, 1, 2)
    n, every = 120, 20
    spec = lyapunov.lyapunov_spectrum(model, params, state, 1, n, every=every, skip=0.0, directions=t0)
    end, t = lyapunov.propagate(model, params, state, t0, n)
    norm = lambda tt: np.sqrt(sum(np.sum(np.asarray(tt[key]) ** 2) for key in lyapunov.FEEDBACK))  # noqa: E731
    growth = np.log(norm(t) / norm({key: np.asarray(v) for key, v in t0.items()}))
    strain = float(end.box.strain) - float(state.box.strain)
    assert spec.strain.sum() == pytest.approx(strain, rel=1e-12)
    assert spec.exponents[0] == pytest.approx(growth / strain, rel=1e-8)
    assert spec.local.shape == (n // every, 1) and spec.running().shape == (n // every, 1)

    # k = 3: the spectrum in decreasing order of the accumulated growth, every exponent finite
    spec3 = lyapunov.lyapunov_spectrum(model, params, state, 3, n, every=every, seed=4)
    assert spec3.exponents.shape == (3,) and np.all(np.isfinite(spec3.exponents))
    assert spec3.exponents[0] >= spec3.exponents[-1]


def test_refusals(sheared):
    state, model, params = sheared
    with pytest.raises(ValueError, match="k must be an integer >= 1"):
        lyapunov.lyapunov_spectrum(model, params, state, 0, 40)
    with pytest.raises(ValueError, match="every must be"):
        lyapunov.lyapunov_spectrum(model, params, state, 2, 40, every=0)
    with pytest.raises(ValueError, match="at least one interval"):
        lyapunov.lyapunov_spectrum(model, params, state, 2, 10, every=20)
    with pytest.raises(ValueError, match="skip must be"):
        lyapunov.lyapunov_spectrum(model, params, state, 2, 40, skip=1.0)
    with pytest.raises(ValueError, match="float64"):
        lyapunov.lyapunov_spectrum(model, params, jax.tree.map(
            lambda x: x.astype(jnp.float32) if hasattr(x, "dtype") and x.dtype == jnp.float64 else x, state), 2, 40)


def test_the_study_script_is_the_library_call_on_a_run_file(tmp_path):
    """scripts/lyapunov_study.py reads a run file through tangent.read_steady (scene, spec, steady strain per
    step, snapshot states) and gives the exponents lyapunov_spectrum gives from the same snapshot."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    import h5py

    import jaxsusp
    from jaxsusp import tangent

    path = tmp_path / "run.h5"
    jaxsusp.run(SCENE, 0.04, path, snapshot_interval=0.01, progress=False)
    run = tangent.read_steady(path)  # the default transient: the first half of the run's strain
    with h5py.File(path, "r") as f:
        s, gd, dt = (np.asarray(f[f"rheology/{k}"][()]) for k in ("strain", "shear_rate", "dt"))
        steady = s >= s[0] + 0.5 * (s[-1] - s[0])
        assert run.per_step == pytest.approx(np.mean(gd[steady] * dt[steady]), rel=1e-12)
        assert np.array_equal(run.snap_strain, f["snapshots/strain"][()])
        last = len(run.snap_strain) - 1
        (start,) = run.starts([last])
        assert np.array_equal(np.asarray(start.positions), f[f"snapshots/{last:06d}/positions"][()])
    model, params = run.dynamics()
    assert model.engine == "jax" and model.solver != "numba" and start.positions.dtype == jnp.float64
    with pytest.raises(ValueError, match="fewer than 10 steps after the transient"):
        tangent.read_steady(path, transient=1.0)

    script = Path(__file__).resolve().parents[1] / "scripts" / "lyapunov_study.py"  # run as a user runs it
    done = subprocess.run([sys.executable, str(script), str(path), "--k", "2", "--strain", "0.004", "--every", "10",
                           "--skip", "0", "--out", str(tmp_path)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    out = json.loads((tmp_path / "lyapunov_run_k2.json").read_text())
    n_steps = max(10, int(round(0.004 / run.per_step / 10)) * 10)
    ref = lyapunov.lyapunov_spectrum(model, params, start, 2, n_steps, every=10, skip=0.0, seed=0)
    assert out["n_steps"] == ref.n_steps >= 10 and out["start_strain"] == pytest.approx(run.snap_strain[last])
    assert np.allclose(out["exponents"], ref.exponents, rtol=1e-10, atol=1e-10)
    assert np.all(np.isfinite(out["errors"]))
