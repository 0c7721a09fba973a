"""Derivatives of windowed rheology (jaxsusp.tangent, jaxsusp.sensitivity).

Oracles: central finite differences of the same window run by the plain step (every parameter, through
frictional, stress-controlled dynamics with Coulomb sliding inside the window); a scaling identity (forces
×c and times ÷c leave the trajectory in strain, hence eta_r, unchanged); a snapshot restarting the run it
was taken from. One run file and one compiled tangent step serve the heavy test (CI's budget: one test,
so the fixture is not rebuilt on each xdist worker); the refusals need no simulation.
"""

from dataclasses import replace

import h5py
import jax.numpy as jnp
import numpy as np
import pytest

import jaxsusp
from jaxsusp import Scene, tangent
from jaxsusp.contact import contact_forces
from jaxsusp.dynamics import jitted_step
from jaxsusp.geometry import pair_geometry
from jaxsusp.run_file import read_state
from jaxsusp.runner import snapshot_record
from jaxsusp.state import stack_trees

SCENE = Scene(n=40, phi=0.78, sigma=100.0)
WRT = ("mu", "kn", "sigma", "F0", "tau_n")
WINDOW = 0.014  # ≈ 200 steps


def _window_value(model, params, state, n_steps, first=0, observable="eta_r"):
    """eta_r (or the time-weighted mean N1 in sigma_0 units) of one window (its steps ``first:``) run by the
    plain (primal) jitted step: the finite-difference oracle."""
    step = jitted_step(model)
    num = den = 0.0
    for i in range(n_steps):
        state, rec = step(state, params)
        assert int(rec.errors) == 0
        if i >= first:
            if observable == "n1":
                num += float(rec.n1) * float(rec.dt) * 6.0 * np.pi  # internal stress -> sigma_0 units
                den += float(rec.dt)
            else:
                num += float(rec.sigma_xy) * float(rec.dt)
                den += float(rec.shear_rate) * float(rec.dt) * float(tangent.ETA0)
    return num / den


def test_window_derivatives_are_exact(tmp_path):
    path = tmp_path / "steady.h5"
    jaxsusp.run(SCENE, 0.14, path, snapshot_interval=0.01, progress=False)
    res = jaxsusp.sensitivity(path, WRT, window=WINDOW, windows=2, transient=0.1)
    wd = res.windows
    assert wd.n_steps >= 150 and np.all(wd.n_sliding.sum(axis=1) > 200)  # Coulomb sliding inside the windows

    # 1. a snapshot is an exact window start: rebuilt list, stretches from the stored forces
    with h5py.File(path, "r") as f:
        state, spec = read_state(f["checkpoint"])
        strains = f["snapshots/strain"][()]
        starts = [tangent.window_start(SCENE, spec, f[f"snapshots/{int(np.argmin(abs(strains - s))):06d}"])
                  for s in res.starts]
    model, params = SCENE.dynamics(spec)
    snap = snapshot_record(model, params, state)
    with h5py.File(tmp_path / "snap.h5", "w") as f:
        g = f.create_group("s")
        for key, val in snap.items():
            if key not in ("strain_value", "step_value"):
                g.create_dataset(key, data=val)
        start = tangent.window_start(SCENE, spec, g)
    ga = pair_geometry(state.positions, state.radii, state.box, state.nlist)
    gb = pair_geometry(start.positions, start.radii, start.box, start.nlist)
    fa = contact_forces(model.force, params.force, ga, state.stretch, SCENE.n)
    fb = contact_forces(model.force, params.force, gb, start.stretch, SCENE.n)
    assert np.sum(np.asarray(fa.state) == 1) > 0  # sliding contacts at the start
    assert np.allclose(fa.force, fb.force, rtol=0, atol=1e-12 * float(jnp.max(jnp.abs(fa.force))))
    step = jitted_step(model)
    a, b = state, start
    for _ in range(20):
        a, _ = step(a, params)
        b, _ = step(b, params)
    assert np.allclose(a.positions, b.positions, rtol=0, atol=1e-9)

    # 2. each parameter's derivative equals a central difference of the same window (the first one)
    assert _window_value(model, params, starts[0], wd.n_steps) == pytest.approx(wd.value[0], rel=1e-10)
    base = {"mu": SCENE.mu, "kn": SCENE.kn, "sigma": SCENE.sigma, "F0": 1.0, "tau_n": SCENE.tau_n}
    for k, name in enumerate(WRT):
        h = 1e-6 * base[name]
        scale = tangent.PARAMETERS[name][1]
        vals = [_window_value(model, tangent.with_parameters(params, (name,), [(base[name] + s * h) * scale]), starts[0],
                              wd.n_steps) for s in (1, -1)]
        fd = (vals[0] - vals[1]) / (2 * h)
        # central-difference error ~ h² f''' + eps f / h: 1e-5 relative is far above both
        assert wd.derivative[0, k] == pytest.approx(fd, rel=1e-5, abs=1e-6 * abs(wd.value[0]) / base[name]), name

    # 2b. the late reading (the response after half the window, the tangent integrated from the start)
    # equals a central difference of the same steps' eta_r; discard = 0 is the whole window
    v0, d0 = wd.late(0.0)
    np.testing.assert_array_equal(d0, wd.derivative)
    first = wd.n_steps // 2
    v5, d5 = wd.late(0.5)
    assert _window_value(model, params, starts[0], wd.n_steps, first) == pytest.approx(v5[0], rel=1e-10)
    for k, name in ((0, "mu"), (2, "sigma")):
        h = 1e-6 * base[name]
        scale = tangent.PARAMETERS[name][1]
        vals = [_window_value(model, tangent.with_parameters(params, (name,), [(base[name] + s * h) * scale]), starts[0],
                              wd.n_steps, first) for s in (1, -1)]
        assert d5[0, k] == pytest.approx((vals[0] - vals[1]) / (2 * h), rel=1e-5), name
        assert abs(d5[0, k] - d0[0, k]) > 1e-3 * abs(d0[0, k])  # a different quantity, not the whole window
    late = res.late(0.5)
    assert late["mu"][0] == pytest.approx(np.mean(d5[:, 0])) and late["mu"][1] > 0

    # 2c. another observable through the same tangents: the mean first normal-stress difference
    wn = tangent.window_derivatives(model, params, stack_trees(starts), WRT, wd.n_steps, observable="n1")
    assert wn.value[0] == pytest.approx(_window_value(model, params, starts[0], wd.n_steps, observable="n1"),
                                        rel=1e-10)
    for k, name in ((0, "mu"), (2, "sigma")):
        h = 1e-6 * base[name]
        scale = tangent.PARAMETERS[name][1]
        vals = [_window_value(model, tangent.with_parameters(params, (name,), [(base[name] + s * h) * scale]),
                              starts[0], wd.n_steps, observable="n1") for s in (1, -1)]
        assert wn.derivative[0, k] == pytest.approx((vals[0] - vals[1]) / (2 * h), rel=1e-5), name
        assert abs(wn.derivative[0, k]) > 1e-6 * abs(wn.value[0]) / base[name]  # not a trivial zero

    # 3. the scaling identity F0 ∂η/∂F0 + σ ∂η/∂σ + k_n ∂η/∂k_n − τ_n ∂η/∂τ_n = 0 (dt_max does not bind here)
    d = wd.derivative
    terms = np.stack([d[:, 3], SCENE.sigma * d[:, 2], SCENE.kn * d[:, 1], -SCENE.tau_n * d[:, 4]])
    assert np.all(np.abs(terms).max(axis=0) > 1.0)  # the terms are not trivially zero
    assert np.allclose(terms.sum(axis=0), 0.0, atol=1e-7 * np.abs(terms).max())

    # 4. the result: a mapping name -> (mean over windows, standard error), the tangent's growth
    assert set(res) == set(WRT) and res["repulsion"] == res["F0"]
    mean, err = res["mu"]
    assert mean == pytest.approx(np.mean(d[:, 0])) and err > 0
    assert res.value == pytest.approx(np.mean(wd.value))
    assert np.all(np.isfinite(wd.log_growth)) and np.isfinite(res.lyapunov[0])
    assert "windows of strain" in repr(res)

    # 4b. a window fails where a run's chunk would: not at the warning level (overlap_max 0.1), at overlap_abort
    assert wd.max_overlap.shape == (2,) and np.all((wd.max_overlap > 0) & (wd.max_overlap < 0.5))
    # the step's OVERLAP_TOO_LARGE flag (raised here at every step by a tiny overlap_max) is not a failure
    flagged = tangent.window_derivatives(model, params._replace(overlap_max=1e-6), stack_trees(starts[:1]),
                                         "mu", 20)
    assert flagged.derivative.shape == (1, 1) and np.all(flagged.max_overlap > 1e-6)
    with pytest.raises(RuntimeError, match="overlap_abort 1e-06"):
        jaxsusp.sensitivity(path, "mu", window=0.002, windows=2, transient=0.1, overlap_abort=1e-6)

    # 5. refusals that need the file: too few steady snapshots, a rate-control parameter under stress control
    with pytest.raises(ValueError, match="steady snapshots"):
        jaxsusp.sensitivity(path, "mu", window=0.05, windows=5, transient=0.1)
    with pytest.raises(ValueError, match="needs rate control"):
        jaxsusp.sensitivity(path, "shear_rate", window=WINDOW, windows=2, transient=0.1)


def test_refusals(tmp_path):
    missing = tmp_path / "none.h5"
    with pytest.raises(ValueError, match="engine must be 'jax'"):
        jaxsusp.sensitivity(missing, "mu", window=WINDOW, windows=2, engine="host")
    with pytest.raises(ValueError, match="contact count"):
        jaxsusp.sensitivity(missing, "mu", window=WINDOW, windows=2, observable="z")
    with pytest.raises(ValueError, match="windows must be an integer >= 2"):
        jaxsusp.sensitivity(missing, "mu", window=WINDOW, windows=1)
    with pytest.raises(ValueError, match="window must be a strain > 0"):
        jaxsusp.sensitivity(missing, "mu", window=-1.0, windows=2)
    with pytest.raises(ValueError, match=r"discard must be a fraction of the window in \[0, 1\)"):
        jaxsusp.sensitivity(missing, "mu", window=WINDOW, windows=2, discard=1.0)
    spec = jaxsusp.neighbours.NeighbourSpec(n=40, capacity=64, h_cut=0.5, skin=0.3, r_cut_max=3.0)
    model, params = SCENE.dynamics(spec)
    with pytest.raises(ValueError, match="unknown parameter 'nu'"):
        tangent.window_derivatives(model, params, None, "nu", 10)
    with pytest.raises(ValueError, match="derivatives need engine='jax'"):
        tangent.window_derivatives(replace(model, engine="host", solver="numba"), params, None, "mu", 10)


@pytest.mark.slow  # two compiles (≈ 100 s); the default test runs the CPU's strategy
def test_vmap_and_sequential_windows_agree(tmp_path):
    path = tmp_path / "steady.h5"
    jaxsusp.run(SCENE, 0.14, path, snapshot_interval=0.01, progress=False)
    a = jaxsusp.sensitivity(path, ("mu", "sigma"), window=0.004, windows=2, transient=0.1, strategy="vmap")
    b = jaxsusp.sensitivity(path, ("mu", "sigma"), window=0.004, windows=2, transient=0.1, strategy="sequential")
    np.testing.assert_allclose(a.windows.derivative, b.windows.derivative, rtol=1e-9)
    np.testing.assert_allclose(a.windows.value, b.windows.value, rtol=1e-12)
