"""2D site percolation on open L × L square lattices: the exactly solved test system of the finite-size
scaling fitter (``analysis.scaling``) and of its error-rule calibration (``scripts/calibrate_collapse.py``).

Exponents: :data:`analysis.scaling.PERCOLATION_2D` (p_c = 0.5927460, ν = 4/3, β/ν = 5/48, γ/ν = 43/24).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy import ndimage

from ._checks import _as_1d, _check_int, _rng

__all__ = ["site_percolation_order", "site_percolation_dataset"]




def site_percolation_order(L: int, p: float, n_samples: int, seed=0) -> np.ndarray:
    """Largest-cluster fraction P = s_max / L² of site percolation on an L×L square lattice
    (open boundaries, 4-neighbour clusters), one value per sample.

    P is an order parameter with β/ν = 5/48 and ν = 4/3 at p_c = 0.5927460, and
    L² Var(P) scales with γ/ν = 43/24 (:data:`PERCOLATION_2D`).
    """
    L = _check_int("L", L, 2)
    n_samples = _check_int("n_samples", n_samples, 1)
    if not 0.0 <= float(p) <= 1.0:
        raise ValueError(f"p must be in [0, 1], got {p}")
    rng = _rng(seed)
    out = np.empty(n_samples)
    for s in range(n_samples):
        occ = rng.random((L, L)) < p
        lab, n = ndimage.label(occ)
        out[s] = np.bincount(lab.ravel())[1:].max() / (L * L) if n > 0 else 0.0
    return out


def site_percolation_dataset(
    sizes: Sequence[int], p_values, n_samples: int, *, quantity: str = "order", seed=0
) -> dict:
    """{L: (p, value, err)} of site percolation for :func:`fit_collapse`.

    ``quantity="order"``: value = ⟨P⟩, err = std/√n; ``"susceptibility"``: value =
    L² Var(P), err from a bootstrap over samples (200 replicates).
    """
    if quantity not in ("order", "susceptibility"):
        raise ValueError(f"quantity must be 'order' or 'susceptibility' for percolation data, got {quantity!r}")
    rng = _rng(seed)
    p_values = _as_1d("p_values", p_values, min_len=2)
    data = {}
    for L in sizes:
        m = np.array([site_percolation_order(L, p, n_samples, rng) for p in p_values])
        if quantity == "order":
            data[float(L)] = (p_values, m.mean(1), m.std(1, ddof=1) / math.sqrt(n_samples))
        else:
            idx = rng.integers(0, n_samples, size=(200, n_samples))
            chi = L * L * m.var(axis=1)
            err = np.array([(L * L * row[idx].var(axis=1)).std(ddof=1) for row in m])
            data[float(L)] = (p_values, chi, np.maximum(err, 1e-12))
    return data
