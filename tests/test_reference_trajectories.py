"""Trajectories unchanged (issue 29's contract for refactors): short runs of four force-model settings on both
engines against the records written by ``scripts/make_reference_trajectories.py`` on 2026-12-22
(tests/data/reference_trajectories.npz): every per-step record and the final positions and angles to 1e-10
relative. The host engine runs every setting (seconds); the JAX engine the default setting (one compilation)
here and the others in the slow set."""

from pathlib import Path

import numpy as np
import pytest

from _reference import SETTINGS, trajectory

REF = Path(__file__).resolve().parent / "data" / "reference_trajectories.npz"
_SETTINGS = list(SETTINGS)
CASES = [pytest.param(s, "host") for s in _SETTINGS] + [
    pytest.param(s, "jax", marks=() if s == "default" else pytest.mark.slow) for s in _SETTINGS]


@pytest.mark.parametrize("setting, engine", CASES)
def test_trajectory_matches_the_reference(setting, engine):
    if engine == "host":
        pytest.importorskip("numba")
    ref = np.load(REF)
    got = trajectory(setting, engine)
    for k, v in got.items():
        r = ref[f"{setting}/{engine}/{k}"]
        assert v.shape == r.shape, (k, v.shape, r.shape)
        scale = max(1.0, float(np.abs(r).max()))
        np.testing.assert_allclose(v, r, rtol=1e-10, atol=1e-10 * scale, err_msg=f"{setting}/{engine}/{k}")
