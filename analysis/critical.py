"""Order parameter, susceptibility, critical point and exponents of the rigidity transition.

Inputs are plain arrays. The basic datum is the per-snapshot rigid fraction

    m_s = (1/N) Σ_i n_i,        n_i ∈ {0, 1}  (1: particle i is in a rigid cluster)

one 1-D array of m_s per packing fraction φ (snapshots in time order, so that the
autocorrelation of m along the trajectory can be accounted for).

Definitions (dimensionless):

* order parameter (paper Eq. 12):   f_rig = ⟨m⟩
* standard susceptibility (default): χ = N (⟨m²⟩ − ⟨m⟩²) = N Var_s(m)
* paper Eq. 13 *as written*:        χ_13 = N ⟨(1/N) Σ_i (n_i − f_rig)²⟩
  Because n_i² = n_i for n_i ∈ {0, 1}, the snapshot average of (1/N) Σ_i (n_i − f)² is
  ⟨m⟩ − 2 f ⟨m⟩ + f² = f (1 − f), so χ_13 = N f (1 − f) *identically*: it carries no
  fluctuation information, peaks where f = 1/2 and grows like N (see
  /work/shared/reference/paper_ambiguities.md, A1). Both are provided; χ is the physical one.

Uncertainties are "honest": correlated snapshots are handled by the estimators of
:mod:`analysis.correlated` (blocking with the Jonsson 2018 plateau test, Sokal's windowed integrated
autocorrelation time — the default error of f_rig, least biased — and a moving-block bootstrap; re-exported
here).
φ_c is found as the vertex of a parabola fitted to log χ(φ) near its peak (paper, Sec. IV A);
its error comes from a bootstrap over snapshots (or over φ points), not from the parabola's
covariance alone (which is also reported, as ``phi_c_err_fit``; ambiguity A10).

The definitions live in three modules, re-exported here (this module was their first home):
:mod:`analysis.order` (f_rig, χ over snapshots), :mod:`analysis.phi_c` (φ_c estimators) and
:mod:`analysis.exponents` (β, γ); the correlated-data estimators are :mod:`analysis.correlated`'s.
"""

from __future__ import annotations

from .correlated import AutocorrelationTime, BlockingResult, BootstrapResult, autocorrelation_time, block_average, bootstrap
from .exponents import PowerLawFit, fit_beta, fit_gamma
from .order import (OrderParameter, OrderParameterScan, binomial_susceptibility, order_parameter, order_parameter_scan,
                    susceptibility, susceptibility_eq13)
from .phi_c import (CriticalPoint, Crossing, Estimate, binder_cumulant, crossing_points, fit_phi_c, log_chi_parabola,
                    phi_at_level, phi_c_inflection, phi_c_window_scan, transition_width)

__all__ = [
    "AutocorrelationTime", "BlockingResult", "BootstrapResult", "CriticalPoint", "Crossing", "Estimate",
    "OrderParameter", "OrderParameterScan", "PowerLawFit", "autocorrelation_time", "binder_cumulant",
    "binomial_susceptibility", "block_average", "bootstrap", "crossing_points", "fit_beta", "fit_gamma",
    "fit_phi_c", "log_chi_parabola", "order_parameter", "order_parameter_scan", "phi_at_level",
    "phi_c_inflection", "phi_c_window_scan", "susceptibility", "susceptibility_eq13", "transition_width",
]
