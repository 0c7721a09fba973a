"""analysis: rigidity (pebble game) and statistics of jaxsusp simulations.

The functions a user calls, by topic (each lives in the module named beside it; the modules hold more):

* rigidity: :func:`rigid_clusters` (the (2, 3) pebble game, :mod:`analysis.pebble`), :func:`rigid_fraction`,
  :func:`order_parameter`, :func:`susceptibility` (f_rig and χ, :mod:`analysis.order`);
* the transition: :func:`fit_phi_c` (χ maximum), :func:`fit_beta`, :func:`fit_gamma` (:mod:`analysis.phi_c`, :mod:`analysis.exponents`),
  :func:`fit_collapse`, :func:`extrapolate_phi_c` (finite-size scaling, :mod:`analysis.scaling`),
  :func:`fit_tau` (rigid-cluster sizes, :mod:`analysis.cluster_exponents`);
* rheology: :func:`fit_maron_pierce` (:mod:`analysis.rheology`);
* errors of correlated series: :func:`block_average`, :func:`autocorrelation_time`, :func:`bootstrap`
  (:mod:`analysis.correlated`);
* structure: :func:`pair_correlation`, :func:`velocity_correlation` (:mod:`analysis.structure`);
* reading runs: :func:`read_scene`, :func:`read_rheology`, :func:`iter_snapshots`, :func:`rigidity_series`
  (jaxsusp's HDF5, :mod:`analysis.trajectory`) and :mod:`analysis.lfdem` (LF-DEM's files: ``lfdem.find_runs``,
  ``lfdem.read_data``, ``lfdem.rigidity_series``).

Loaded on first use, as ``jaxsusp``'s names: ``import analysis`` imports nothing heavy.
"""

_LAZY = {
    "rigid_clusters": ".pebble",
    "rigid_fraction": ".order",
    "order_parameter": ".order",
    "susceptibility": ".order",
    "fit_phi_c": ".phi_c",
    "fit_beta": ".exponents",
    "fit_gamma": ".exponents",
    "fit_collapse": ".scaling",
    "extrapolate_phi_c": ".scaling",
    "fit_tau": ".cluster_exponents",
    "fit_maron_pierce": ".rheology",
    "block_average": ".correlated",
    "autocorrelation_time": ".correlated",
    "bootstrap": ".correlated",
    "pair_correlation": ".structure",
    "velocity_correlation": ".structure",
    "read_scene": ".trajectory",
    "read_rheology": ".trajectory",
    "iter_snapshots": ".trajectory",
    "rigidity_series": ".trajectory",
    "lfdem": None,
}

__all__ = list(_LAZY)


def __getattr__(name):
    if name not in _LAZY:
        raise AttributeError(f"module 'analysis' has no attribute {name!r}")
    import importlib

    module = _LAZY[name]
    value = importlib.import_module(f".{name}" if module is None else module, __name__)
    if module is not None:
        value = getattr(value, name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
