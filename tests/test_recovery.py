"""Failed steps are retried from the last good state with a smaller step; persistent failure stops cleanly."""

import json
import warnings

import h5py
import jax.numpy as jnp
import numpy as np
import pytest

import jaxsusp  # noqa: F401
from jaxsusp import Scene, run
from jaxsusp import runner as rn
from jaxsusp.dynamics import ErrorCode

SC = Scene(n=40, phi=0.74, sizes="bidisperse-normal-0.2", sigma=100, kn=2000, seed=1, disp_max=2e-3, cg_rtol=1e-6)


def _inject(monkeypatch, fail_calls, bit=ErrorCode.NONFINITE):
    """Make the run_chunk calls whose index is in ``fail_calls`` return a state flagged with ``bit``."""
    real = rn.run_chunk
    calls = {"n": 0, "disp": []}

    def fake(model, state, p, n):
        k = calls["n"]
        calls["n"] += 1
        calls["disp"].append(float(p.disp_max))
        s, rec = real(model, state, p, n)
        if (fail_calls == "all" and k >= 2) or (fail_calls != "all" and k in fail_calls):
            s = s._replace(errors=s.errors | jnp.uint32(bit))
        return s, rec

    monkeypatch.setattr(rn, "run_chunk", fake)
    return calls


@pytest.mark.parametrize("bit", [ErrorCode.NONFINITE, ErrorCode.CG_NOT_CONVERGED])
def test_a_failed_chunk_is_retried_with_half_the_step_then_the_step_is_restored(tmp_path, monkeypatch, bit):
    calls = _inject(monkeypatch, {2}, bit)
    out = tmp_path / "r.h5"
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        res = run(SC, 0.03, out, chunk=10, snapshot_interval=0.01)
    msgs = [str(x.message) for x in w if "recovered" in str(x.message)]
    assert len(msgs) == 1 and "disp_max 1.00e-03" in msgs[0]
    # call 2 failed, call 3 is its retry with half the step, call 4 is back to the scene's step
    assert calls["disp"][2] == pytest.approx(2e-3) and calls["disp"][3] == pytest.approx(1e-3)
    assert calls["disp"][4] == pytest.approx(2e-3)
    assert res.outcome == "done"
    with h5py.File(out, "r") as f:
        log = json.loads(f["checkpoint"].attrs["recoveries"])
        gd, dt = f["rheology/shear_rate"][()], f["rheology/dt"][()]
        assert np.all(np.isfinite(f["rheology/sigma_xy"][()]))
    assert len(log) == 1 and log[0]["disp_max"] == pytest.approx(1e-3)
    # the retried chunk is the third chunk of steps (rows 20-29): its affine displacement obeys the halved step
    assert np.all(gd[20:30] * dt[20:30] <= 1e-3 * (1 + 1e-12))
    assert gd.size == res.n_steps


def test_persistent_failure_stops_with_a_clear_error_and_a_readable_file(tmp_path, monkeypatch):
    calls = _inject(monkeypatch, "all")
    out = tmp_path / "f.h5"
    with pytest.raises(rn.SimulationError, match=r"non-finite state after 4 retries.*outcome 'failed'"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            run(SC, 0.5, out, chunk=10)
    assert calls["disp"][2:7] == pytest.approx([2e-3, 1e-3, 5e-4, 2.5e-4, 1.25e-4])
    with h5py.File(out, "r") as f:
        a = f["checkpoint"].attrs
        assert a["outcome"] == "failed" and "non-finite" in a["failure"]
        assert len(json.loads(a["recoveries"])) == 4
        assert f["rheology/strain"].shape[0] == 20  # the two good chunks are kept
        assert int(rn.read_state(f["checkpoint"])[0].step) == 20


def test_failure_reason_reads_overlap_blow_up(tmp_path):
    class Rec:
        max_overlap = np.array([0.05, 0.7, np.nan])

    why = rn._failure_reason(ErrorCode.NONE, Rec, 0.5)
    assert "overlap blow-up" in why and "0.7" in why
    assert rn._failure_reason(ErrorCode.NONE, Rec, 0.8) == ""
    with pytest.raises(ValueError, match="overlap_abort"):
        run(SC, 0.01, tmp_path / "unused.h5", overlap_abort=0.05)


def test_an_overlap_failure_names_compression_at_a_wide_size_ratio():
    """The message's advice follows the scene: soft springs for a narrow distribution, compression of the
    smallest particles (raise overlap_abort) at a size ratio of 10 (issue 28)."""
    e = rn._StepFailure("step 9 (strain 1.84): overlap blow-up (0.51 of the smaller radius > overlap_abort 0.5) "
                        "after 4 retries", [])
    narrow = rn._blame(SC, e)
    assert "raise kn" in narrow and "size ratio" not in narrow
    wide = Scene(n=500, phi=0.78, sizes="normal-0.48", sigma=100, kn=2000, seed=3, radius_scale=0.635)
    r = wide.particle_radii()
    msg = rn._blame(wide, e)
    assert f"size ratio {r.max() / r.min():.3g}" in msg and "overlap_abort" in msg and "cannot help" in msg
    assert r.max() / r.min() > rn.WIDE_SIZE_RATIO > 1.4  # the bidisperse scenes stay "narrow"
