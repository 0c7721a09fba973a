"""The reference runs of tests/test_reference_trajectories.py (issue 29: trajectories unchanged by refactors):
four force-model settings on both engines, short runs from one packing. ``scripts/make_reference_trajectories.py``
writes their records to tests/data/reference_trajectories.npz; the test recomputes and compares."""

from __future__ import annotations

import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from jaxsusp import Scene

#: the scene (tight CG tolerance: iteration counts, and so the trajectory, do not hinge on rounding)
BASE = Scene(n=40, phi=0.76, sigma=100.0, cg_rtol=1e-10, disp_max=1e-3, seed=3)
SETTINGS = {
    "default": {},
    "paper_conventions_rate": dict(lubrication="normal", contact_damping="lubrication", spring_scaling="paper",
                                   repulsion_convention="paper", einstein=True, sigma=None, shear_rate=0.7),
    "no_lubrication_frictionless": dict(lubrication="none", mu=0.0),
    "no_contacts": dict(contacts=False),
}
ENGINES = {"jax": dict(engine="jax", solver="sequential"), "host": dict(engine="host", solver="numba")}
STRAIN = 0.006  # ≈ 60 steps
COLUMNS = ("strain", "dt", "shear_rate", "sigma_xy", "n_contacts", "n_sliding")


def trajectory(setting: str, engine: str) -> dict:
    """The rheology records and the final state of one reference run."""
    import h5py

    import jaxsusp
    from analysis.trajectory import read_rheology

    sc = replace(BASE, **SETTINGS[setting], **ENGINES[engine])
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "ref.h5"
        jaxsusp.run(sc, STRAIN, path, snapshot_interval=1.0, chunk=20, progress=False, resume=False)
        rh = read_rheology(path)
        out = {c: np.asarray(rh[c], dtype=float) for c in COLUMNS}
        with h5py.File(path, "r") as f:
            out["positions"] = np.asarray(f["checkpoint/.positions"][()])
            out["angles"] = np.asarray(f["checkpoint/.angles"][()])
    return out
