"""Finite-size scaling of the rigidity transition: the method of ``scripts/fss_report.py`` as library functions.

One FSS family is every curve of a campaign whose key equals the family once its ``|n=<N>`` is removed
(:func:`family_of`, :func:`sizes_of`: φ_c(N) by :mod:`analysis.campaign`'s method, with the correct and the
LF-DEM-style labels). Then φ_c∞ and ν from φ_c(L) (:func:`extrapolations`, L = √N and the box side), the
collapses of f_rig, χ and ξ/L with free and with each 2D class's exponents (:func:`collapses`, the class
preference as 𝒩 ΔS), and exponents that do not go through χ's fit (:func:`cluster_exponents`: D of the
largest rigid cluster, τ of the cluster sizes, χ at its grid maximum against L). The script writes their
tables and figures.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

from . import campaign as rr
from .points import LFDEM_RELABEL
from .scaling import extrapolate_phi_c, fit_collapse

__all__ = ["FAMILY", "CLASSES", "PAPER", "COLLAPSES", "PHI_AT_PEAK", "family_of", "sizes_of", "lfdem_label_sizes",
           "LABEL_RATES", "rate_for_target", "rate_response", "collapse_data", "collapses", "extrapolations", "cluster_exponents"]

FAMILY = "normal-0.2|sigma=100|kn=2000|rs=0.6608"
CLASSES = {
    "2D percolation": {"nu": 4.0 / 3.0, "order": 5.0 / 48.0, "susceptibility": 43.0 / 24.0},
    "2D Ising": {"nu": 1.0, "order": 1.0 / 8.0, "susceptibility": 7.0 / 4.0},
}
PAPER = {"phi_c_inf": 0.7946, "nu": 1.33, "beta_over_nu": 0.14 / 1.33, "gamma_over_nu": 2.4 / 1.33}
#: the collapses: (name, scaling quantity, points.csv / ξ column, its error)
COLLAPSES = (
    ("f_rig", "order", "f_rig", "f_rig_err"),
    ("chi", "susceptibility", "chi", "chi_err"),
    ("xi_gr", "correlation_length", "xi_gr", "xi_gr_err"),
    ("xi_cluster", "correlation_length", "xi_cluster", "xi_cluster_err"),
)


def family_of(key: str) -> str:
    return "|".join(p for p in key.split("|") if not p.startswith("n="))


def sizes_of(results: Path, family: str = FAMILY) -> dict:
    """{N: (points, φ_c fit, ξ per φ)} of the family's curves (points pooled over seeds per φ)."""
    out = {}
    for key, pts in rr.load(results).items():
        if family_of(key) != family:
            continue
        n = int(pts[0][0]["n"])
        fit = rr.fit_curve_phi_c(pts, "f_rig", n)
        out[n] = (pts, fit, rr.curve_xi(results, pts))
    return dict(sorted(out.items()))


def lfdem_label_sizes(sizes: dict) -> dict:
    """The same sizes with φ_c(N) from the LF-DEM-style labels (f_rig_lfdem: sliding contacts relabelled
    non-sliding at LF-DEM's measured rate), for the written-label transition's own extrapolation."""
    return {n: (pts, rr.fit_curve_phi_c(pts, "f_rig_lfdem", n), xi) for n, (pts, _, xi) in sizes.items()}


#: the relabelling rates with a column in points.csv: the correct labels, LF-DEM's measured rate, and every
#: sliding contact relabelled (the artefact's bound)
LABEL_RATES = ((0.0, "f_rig"), (LFDEM_RELABEL, "f_rig_lfdem"), (1.0, "f_rig_nosliding"))
#: the measured rate's error (0.646 ± 0.006 and 0.654 ± 0.006 on LF-DEM's φ = 0.78 and 0.80 files; RESULTS.md,
#: "The relabelling emulation")
LFDEM_RELABEL_ERR = 0.006


def rate_for_target(points, target: float) -> dict:
    """The relabelling rate at which φ_c would equal ``target``: piecewise-linear interpolation of φ_c(rate) between
    the two measured rates that bracket it, the error propagated from theirs (``points``: (rate, φ_c, error))."""
    pts = sorted(points)
    for (r1, p1, e1), (r2, p2, e2) in zip(pts, pts[1:]):
        if min(p1, p2) <= target <= max(p1, p2) and p1 != p2:
            s = (r2 - r1) / (p2 - p1)
            rate = r1 + (target - p1) * s
            err = math.hypot(s * (target - p2) / (p2 - p1) * e1, s * (target - p1) / (p2 - p1) * e2)
            return {"status": "ok", "rate": rate, "rate_err": err, "between": [r1, r2]}
    span = f"{min(p for _, p, _ in pts):.4f}-{max(p for _, p, _ in pts):.4f}" if pts else "none"
    return {"status": f"target {target:.4f} outside the measured phi_c range ({span})"}


def rate_response(sizes: dict, target: float = PAPER["phi_c_inf"], fits: dict | None = None) -> dict:
    """φ_c against the rate at which sliding contacts are relabelled non-sliding (``LABEL_RATES``), per size and
    pooled over sizes (the weighted mean where φ_c does not move with N), and the rate that would put φ_c at
    ``target`` (default: the paper's φ_c∞), compared with LF-DEM's measured 0.65 ± 0.006. Whether the label
    artefact, at some rate, accounts for all of the paper's value. ``fits`` ({column: {N: fit}}, e.g. from
    :func:`sizes_of` and :func:`lfdem_label_sizes`) supplies fits already made, which are then not redone."""
    out, by_rate, fits = {"sizes": {}}, {}, fits or {}
    for n, (pts, _, _) in sizes.items():
        row = {}
        for rate, col in LABEL_RATES:
            try:
                f = fits[col][n] if n in fits.get(col, {}) else rr.fit_curve_phi_c(pts, col, n)
            except KeyError:  # series written before the column existed
                f = {"status": f"no {col} column in the series"}
            row[f"{rate:.3f}"] = ({"phi_c": f["phi_c"], "phi_c_err": f["phi_c_err"],
                                   "error_level": f.get("error_level")}
                                  if f.get("status") == "ok" else {"status": f.get("status")})
            if f.get("status") == "ok":
                by_rate.setdefault(rate, []).append((f["phi_c"], f["phi_c_err"]))
        out["sizes"][str(n)] = row
    pooled = {}
    for rate, v in sorted(by_rate.items()):
        pc, pe = np.array([a for a, _ in v]), np.array([b for _, b in v])
        pooled[rate] = _no_shift(pc, pe) if len(v) > 1 else {"status": "ok", "phi_c": pc[0], "phi_c_err": pe[0]}
        pooled[rate]["n_sizes"] = len(v)
    out["pooled"] = {f"{r:.3f}": p for r, p in pooled.items()}
    hit = rate_for_target([(r, p["phi_c"], p["phi_c_err"]) for r, p in pooled.items()], target)
    if hit["status"] == "ok":
        hit["z_against_lfdem_rate"] = (hit["rate"] - LFDEM_RELABEL) / math.hypot(hit["rate_err"], LFDEM_RELABEL_ERR)
        if len(pooled) == 3:  # the curvature check: the parabola through the three rates, its root in [0, 1]
            r = np.array(sorted(pooled))
            c = np.polyfit(r, [pooled[k]["phi_c"] for k in r], 2) - np.array([0.0, 0.0, target])
            roots = [float(x.real) for x in np.roots(c) if abs(x.imag) < 1e-12 and 0.0 <= x.real <= 1.0]
            hit["rate_quadratic"] = roots[0] if len(roots) == 1 else None
    out.update({"target": target, "rate_for_target": hit, "lfdem_rate": LFDEM_RELABEL,
                "lfdem_rate_err": LFDEM_RELABEL_ERR})
    return out


def collapse_data(sizes: dict, column: str, err_column: str) -> dict:
    """{L = √N: (φ, value, error)} over the finished points with a finite, positive error."""
    data = {}
    for n, (pts, _, xi) in sizes.items():
        phi, v, e = [], [], []
        for r, s in pts:
            if s is None:
                continue
            src = xi.get(f"{rr.to_float(r['phi']):.4f}", {}) if column.startswith("xi") else r
            val, err = rr.to_float(src.get(column)), rr.to_float(src.get(err_column))
            if math.isfinite(val) and math.isfinite(err) and err > 0:
                phi.append(rr.to_float(r["phi"]))
                v.append(val)
                e.append(err)
        if len(phi) >= 3:
            data[math.sqrt(n)] = (np.array(phi), np.array(v), np.array(e))
    return data


def _fit_entry(fit) -> dict:
    return {"phi_c": fit.phi_c, "phi_c_err": fit.phi_c_err, "nu": fit.nu, "nu_err": fit.nu_err,
            "ratio": fit.ratio, "ratio_err": fit.ratio_err, "S": fit.quality, "n_terms": fit.n_terms,
            "fixed": list(fit.fixed), "error_rule": fit.error_rule, "success": bool(fit.success)}


def collapses(sizes: dict, n_boot: int = 50) -> dict:
    out = {}
    for name, quantity, col, ecol in COLLAPSES:
        data = collapse_data(sizes, col, ecol)
        if len(data) < 2:
            out[name] = {"status": f"{len(data)} sizes with >= 3 points: a collapse needs 2"}
            continue
        entry = {"status": "ok", "sizes_L": sorted(data)}
        for which, fix in [("free", None)] + [
                (cls, {"nu": ex["nu"]} if quantity == "correlation_length" else {"nu": ex["nu"], "ratio": ex[quantity]})
                for cls, ex in CLASSES.items()]:
            with warnings.catch_warnings(record=True) as caught:  # the fitter's edge warnings go into the entry
                warnings.simplefilter("always")
                entry[which] = _fit_entry(fit_collapse(data, quantity, fix=fix, n_boot=n_boot))
            entry[which]["warnings"] = [str(w.message) for w in caught]
        sp, si = entry["2D percolation"], entry["2D Ising"]
        entry["delta_S_ising_minus_percolation"] = si["S"] - sp["S"]
        # 𝒩 S is a χ² over the collapse terms: 𝒩 ΔS < 1 is no preference at all
        lr = entry["delta_S_ising_minus_percolation"] * min(sp["n_terms"], si["n_terms"])
        entry["likelihood_ratio_stat"] = lr
        entry["prefers"] = "neither (𝒩 ΔS < 1)" if abs(lr) < 1 else ("2D percolation" if lr > 0 else "2D Ising")
        out[name] = entry
    return out


def _a_rms(xi: dict) -> float:
    """The rms radius of a size's particles, from its pair files (1.0, the a = rms-radius unit, without them)."""
    return next((float(e["a_rms"]) for e in xi.values() if "a_rms" in e), 1.0)


def _no_shift(pc: np.ndarray, pe: np.ndarray) -> dict:
    """φ_c(N) = const: the weighted mean, its error (× √(χ²/dof) when that exceeds 1), χ²/dof and the
    probability of a χ² at least as large if φ_c did not move with N — the model that the shift's fits
    (φ_c∞ + A L^(−1/ν)) must beat."""
    from scipy.stats import chi2 as chi2_dist

    w = 1.0 / pe**2
    mean = float(np.sum(w * pc) / np.sum(w))
    dof = pc.shape[0] - 1
    c2 = float(np.sum(w * (pc - mean) ** 2))
    err = math.sqrt(1.0 / np.sum(w)) * max(1.0, math.sqrt(c2 / dof))
    return {"status": "ok", "phi_c": mean, "phi_c_err": err, "chi2": c2, "dof": dof, "chi2_red": c2 / dof,
            "p": float(chi2_dist.sf(c2, dof))}


def extrapolations(sizes: dict) -> dict:
    """φ_c∞ from the sizes' φ_c(N): φ_c(L) = φ_c∞ + A L^(−1/ν) with ν free (≥ 4 sizes) and held at 4/3 and 1,
    for L = √N and the box side, and the no-shift model φ_c(N) = const (``constant``) beside them."""
    ok = [(n, f) for n, (_, f, _) in sizes.items() if f.get("status") == "ok"]
    out = {"phi_c_N": {str(n): {"phi_c": f["phi_c"], "phi_c_err": f["phi_c_err"], "window": f["window"],
                                "n_seeds": f.get("seeds_in_window"), "window_scan": f.get("window_scan")}
                       for n, f in ok}}
    if len(ok) < 2:
        out["status"] = f"{len(ok)} sizes with a phi_c: the extrapolation needs 2 (nu fixed) or 4 (nu free)"
        return out
    n = np.array([k for k, _ in ok], float)
    pc = np.array([f["phi_c"] for _, f in ok])
    pe = np.array([f["phi_c_err"] for _, f in ok])
    out["constant"] = _no_shift(pc, pe)
    a2 = np.array([_a_rms(sizes[int(k)][2]) ** 2 for k in n])  # ⟨a²⟩ in the positions' unit (1 for a = rms radius)
    lengths = {"sqrt_N": np.sqrt(n), "box_side": np.sqrt(np.pi * n * a2 / pc)}
    for name, L in lengths.items():
        fits = {}
        runs = [("free", None)] if len(ok) >= 4 else []
        if len(ok) < 4:  # three parameters through three points: no error, no test, often no solution
            fits["free"] = {"status": f"nu free needs 4 sizes (3 parameters, 1 degree of freedom); {len(ok)} here"}
        runs += [("nu=4/3", 4.0 / 3.0), ("nu=1", 1.0)]
        for label, nu in runs:
            try:
                e = extrapolate_phi_c(L, pc, pe, nu=nu, nu0=1.2)
            except ValueError as err:
                fits[label] = {"status": str(err)}
                continue
            fits[label] = {"status": "ok", "phi_c_inf": e.phi_c_inf, "phi_c_inf_err": e.phi_c_inf_err,
                           "amplitude": e.c, "amplitude_err": e.c_err, "nu": e.nu,
                           "nu_err": e.nu_err, "chi2_red": e.chi2_red}
            if nu is None and not (abs(e.c) > e.c_err and e.nu_err < e.nu):
                # φ_c(L) flat within errors: ν (and with it φ_c∞) is not determined; say so, keep the numbers
                fits[label] = {"status": f"not determined: no shift of phi_c with L is resolved (amplitude "
                                         f"{e.c:.3g} ± {e.c_err:.3g}, nu {e.nu:.3g} ± {e.nu_err:.3g})",
                               "raw": fits[label]}
        out[name] = fits
    out["status"] = "ok"
    return out


PHI_AT_PEAK = 0.805  # the grid point nearest every size's φ_c(N) (0.8041-0.8047): D is also read off here
WIDTH_LEVELS = (0.25, 0.75)  # f_rig levels whose φ distance is the width of the rise


def _pooled_at(pts, phi):
    for r, ser in pts:
        if ser is not None and abs(rr.to_float(r["phi"]) - phi) < 1e-6:
            return r, ser
    return None, None


def _largest_at_phi_c(pts, fit, n):
    """⟨largest rigid cluster⟩ (particles) at φ_c(N): ln M linear in φ between the grid points either side,
    its error from theirs and from φ_c(N)'s (the slope times φ_c_err): the last dominates near φ_c."""
    rows = sorted(((rr.to_float(r["phi"]), rr.to_float(r.get("largest_cluster")) * n, rr.to_float(r.get("largest_cluster_err")) * n)
                   for r, ser in pts if ser is not None), key=lambda t: t[0])
    rows = [t for t in rows if math.isfinite(t[1]) and math.isfinite(t[2])]
    pc, pe = fit["phi_c"], fit["phi_c_err"]
    for (p0, m0, e0), (p1, m1, e1) in zip(rows, rows[1:]):
        if p0 <= pc <= p1 and m0 > 0 and m1 > 0:
            t = (pc - p0) / (p1 - p0)
            slope = (math.log(m1) - math.log(m0)) / (p1 - p0)
            m = math.exp((1 - t) * math.log(m0) + t * math.log(m1))
            rel = math.sqrt(((1 - t) * e0 / m0) ** 2 + (t * e1 / m1) ** 2 + (slope * pe) ** 2)
            return m, m * rel
    return float("nan"), float("nan")


def _peak(ph, ch, ce) -> dict:
    """χ's peak (:func:`analysis.phi_c.chi_peak`) from the narrowest of WINDOW_SCAN's windows about the grid
    maximum that fits (≥ 3 points): χ's tails are heavier than the log-parabola's, so its FWHM grows with the
    window (0.0033 → 0.0066 at N = 8000 from ±0.003 to ±0.0105); every window's FWHM is kept (``scan``) as the
    sensitivity. {} when no window fits."""
    from .phi_c import chi_peak

    top = ph[int(np.argmax(ch))]
    out, scan = {}, {}
    for h in rr.WINDOW_SCAN:
        pk = chi_peak(ph, ch, ce, window=(top - h, top + h), n_boot=400)
        scan[f"{h:g}"] = pk.fwhm if math.isfinite(pk.fwhm) else None
        if "fwhm" not in out and math.isfinite(pk.fwhm) and pk.fwhm_err > 0:  # the narrowest that fits
            out.update(fwhm=pk.fwhm, fwhm_err=pk.fwhm_err, window=h, height=pk.height, height_err=pk.height_err,
                       vertex=pk.vertex)
    if out:
        out["scan"] = scan
    return out


def _largest_susceptibility(row, ser, n) -> tuple[float, float]:
    """χ_P = N Var(P) of one (pooled) point, P = s_max/N per snapshot: over every snapshot of every seed (as
    χ, :func:`analysis.campaign.pool`), its error the larger of the runs' moving-block bootstrap errors
    combined and the between-seed scatter (:func:`analysis.correlated.pool_runs`)."""
    from .correlated import pool_runs
    from .order import order_parameter

    runs = [s["p_largest"] for s in row.get("_series_list", [ser]) if "p_largest" in s]
    runs = [p[np.isfinite(p)] for p in runs]
    runs = [p for p in runs if p.shape[0] >= 2]
    if not runs:
        return float("nan"), float("nan")
    ops = [order_parameter(np.clip(p, 0.0, 1.0), n, n_boot=400) for p in runs]
    if len(ops) == 1:
        return ops[0].chi, ops[0].chi_err
    _, err = pool_runs([o.chi for o in ops], [o.chi_err for o in ops], [p.shape[0] for p in runs])
    return float(n * np.var(np.concatenate(runs))), float(err)


def _largest_rest_correlation(row, ser, n_blocks: int = 10) -> tuple[float, float]:
    """corr(P, f_incl − P) over the snapshots of a (pooled) point: how the largest rigid cluster's fraction P
    co-varies with the rest of the rigid particles (f_rig_incl counts every particle of a rigid cluster). A
    negative value means a breaking largest cluster leaves its pieces rigid, which damps Var(f_rig) against
    Var(P). Error: block jackknife over ``n_blocks`` contiguous blocks of the seeds' concatenated series."""
    runs = [s for s in row.get("_series_list", [ser]) if "p_largest" in s and "f_rig_incl" in s]
    if not runs:
        return float("nan"), float("nan")
    p = np.concatenate([s["p_largest"] for s in runs])
    rest = np.concatenate([s["f_rig_incl"] for s in runs]) - p
    ok = np.isfinite(p) & np.isfinite(rest)
    p, rest = p[ok], rest[ok]
    if p.shape[0] < 2 * n_blocks or np.std(p) == 0 or np.std(rest) == 0:
        return float("nan"), float("nan")
    r = float(np.corrcoef(p, rest)[0, 1])
    blocks = np.array_split(np.arange(p.shape[0]), n_blocks)
    jk = np.array([np.corrcoef(np.delete(p, ix), np.delete(rest, ix))[0, 1] for ix in blocks])
    return r, float(math.sqrt((n_blocks - 1) * np.mean((jk - jk.mean()) ** 2)))


#: the power laws in L that :func:`cluster_exponents` fits (value ∝ L^slope; fits.json's keys)
_POWER_LAWS = ("D_at_phi", "D_at_phi_c", "gamma_over_nu_chi_max", "minus_inv_nu_width", "minus_inv_nu_chi_fwhm",
               "gamma_over_nu_chi_peak", "gamma_over_nu_largest_max", "gamma_over_nu_largest_peak",
               "largest_rel_fluct")


def cluster_exponents(results: Path, sizes: dict) -> dict:
    """Exponents that do not go through χ's fit: D from the largest rigid cluster at φ = PHI_AT_PEAK and at
    φ_c(N); τ of n_s ∝ s^(−τ) from the committed cluster sizes (clusters/<member>.csv, block jackknife) at
    PHI_AT_PEAK, for s_min = 10, 20, 50 up to N/10; χ at its grid maximum against L (γ/ν's effective value
    between neighbouring sizes); the width of f_rig's rise (φ between f_rig = WIDTH_LEVELS, seeds pooled,
    :func:`analysis.phi_c.transition_width`) against L, whose slope is −1/ν (``nu_width``) — an estimate of ν
    that goes through neither χ nor a collapse — and the FWHM of χ's peak from the log-χ parabola through the
    maximum and its neighbours (:func:`analysis.phi_c.chi_peak` over the narrowest of WINDOW_SCAN's half-widths
    that holds 3 points, pooled χ errors; every window's value beside it) against L (``nu_chi_fwhm``), and that
    parabola's height against L (``gamma_over_nu_chi_peak``: the peak itself, not its nearest grid point).
    The same for the largest rigid cluster's fraction P = s_max/N (percolation's order parameter in a finite
    box, where f_rig counts every rigid cluster): χ_P = N Var(P) per φ (:func:`_largest_susceptibility`),
    its grid maximum and peak height against L (``gamma_over_nu_largest_max``, ``gamma_over_nu_largest_peak``)
    and φ_c from its maximum (``phi_c_largest``, the paper's parabola with the seed bootstrap), and the
    relative fluctuation √Var(P)/⟨P⟩ at χ_P's maximum against L (``largest_rel_fluct``: slope 0 at a
    critical point obeying hyperscaling, −d/2 = −1 for a self-averaging fluctuation), and at PHI_AT_PEAK the
    correlation of P with the rest of the rigid particles (``largest_rest_corr``)."""
    from .cluster_exponents import D_PERCOLATION, TAU_PERCOLATION, fit_power_law, fit_tau
    from .phi_c import transition_width
    from .points import read_clusters_csv

    out = {"phi": PHI_AT_PEAK, "percolation": {"D": D_PERCOLATION, "tau": TAU_PERCOLATION}, "per_size": {}}
    # each power law's points, (L, value, error) per size, in the order the fits below are written
    laws = {name: [] for name in _POWER_LAWS}
    for n, (pts, fit, _) in sizes.items():
        entry = {}
        r, ser = _pooled_at(pts, PHI_AT_PEAK)
        if r is not None and math.isfinite(rr.to_float(r.get("largest_cluster"))):
            m, e = rr.to_float(r["largest_cluster"]) * n, rr.to_float(r.get("largest_cluster_err")) * n
            entry.update(largest=m, largest_err=e, seeds=str(r["seed"]))
            c, ce_ = _largest_rest_correlation(r, ser)
            if math.isfinite(c):
                entry.update(largest_rest_corr=c, largest_rest_corr_err=ce_)
            laws["D_at_phi"].append((math.sqrt(n), m, e))
            files = [results / "clusters" / Path(q.get("series", "")).name for q in r.get("_rows", [r])
                     if q.get("series")]
            files = [f for f in files if f.exists()]
            entry["cluster_files"] = len(files)
            if files:
                blocks = [read_clusters_csv(f) for f in files]
                counts = np.concatenate([b.counts for b in blocks], axis=0)
                entry["tau"] = {}
                for s_min in (10, 20, 50):
                    if s_min < n // 10:
                        t = fit_tau(counts, s_min, n // 10)
                        entry["tau"][str(s_min)] = t._asdict()
        if fit.get("status") == "ok":
            m, e = _largest_at_phi_c(pts, fit, n)
            if math.isfinite(m):
                entry.update(largest_at_phi_c=m, largest_at_phi_c_err=e)
                laws["D_at_phi_c"].append((math.sqrt(n), m, e))
        rise = sorted((rr.to_float(r["phi"]), rr.to_float(r.get("f_rig")), rr.to_float(r.get("f_rig_err")))
                      for r, s in pts if s is not None)
        rise = [t for t in rise if all(math.isfinite(v) for v in t)]
        if len(rise) >= 3:
            w = transition_width([t[0] for t in rise], [t[1] for t in rise], [t[2] for t in rise],
                                 lo=WIDTH_LEVELS[0], hi=WIDTH_LEVELS[1], n_boot=400)
            if math.isfinite(w.value) and w.err > 0:
                entry.update(width=w.value, width_err=w.err)
                laws["minus_inv_nu_width"].append((math.sqrt(n), w.value, w.err))
        done = [(r, s) for r, s in pts if s is not None and math.isfinite(rr.to_float(r.get("chi_err")))]
        if done:
            ph, ch, ce = ([rr.to_float(r[c]) for r, _ in done] for c in ("phi", "chi", "chi_err"))
            # the peak's shape needs a located maximum, not φ_c's error: an interval open on one side will do
            located = fit.get("status") == "ok" or fit.get("open") in ("above", "below")
            pk = _peak(ph, ch, ce) if located and len(done) >= 3 else {}
            if "fwhm" in pk:
                entry.update(chi_fwhm=pk["fwhm"], chi_fwhm_err=pk["fwhm_err"], chi_fwhm_window=pk["window"],
                             chi_peak=pk["height"], chi_peak_err=pk["height_err"])
                laws["minus_inv_nu_chi_fwhm"].append((math.sqrt(n), pk["fwhm"], pk["fwhm_err"]))
                laws["gamma_over_nu_chi_peak"].append((math.sqrt(n), pk["height"], pk["height_err"]))
            if pk:
                entry["chi_fwhm_scan"] = pk["scan"]
            k = int(np.argmax(ch))
            entry.update(chi_max=ch[k], chi_max_err=ce[k], chi_max_phi=ph[k])
            laws["gamma_over_nu_chi_max"].append((math.sqrt(n), ch[k], ce[k]))
        # the same for the largest cluster's fraction P = s_max/N, percolation's order parameter in a finite box
        # (the paper's f_rig is "analogous to the percolation probability", Sec. IV B): χ_P = N Var(P)
        big = [(rr.to_float(r["phi"]),) + _largest_susceptibility(r, s, n)
               + (rr.to_float(r.get("largest_cluster")), rr.to_float(r.get("largest_cluster_err")))
               for r, s in pts if s is not None and "p_largest" in s]
        big = [t for t in big if math.isfinite(t[2]) and t[2] > 0]
        if len(big) >= 3:
            ph, ch, ce, pm, pe = (list(c) for c in zip(*big))
            k = int(np.argmax(ch))
            entry.update(chi_largest_max=ch[k], chi_largest_max_err=ce[k], chi_largest_max_phi=ph[k])
            laws["gamma_over_nu_largest_max"].append((math.sqrt(n), ch[k], ce[k]))
            if pm[k] > 0 and math.isfinite(pe[k]):
                # hyperscaling's test without an exponent: at a critical point the largest cluster's relative
                # fluctuation √Var(P)/⟨P⟩ at χ_P's maximum is the same at every L; a self-averaging one falls
                # as L^(−d/2) = L^(−1)
                rel = math.sqrt(ch[k] / n) / pm[k]
                rel_err = rel * math.hypot(0.5 * ce[k] / ch[k], pe[k] / pm[k])
                entry.update(largest_rel_fluct=rel, largest_rel_fluct_err=rel_err)
                laws["largest_rel_fluct"].append((math.sqrt(n), rel, rel_err))
            pk = _peak(ph, ch, ce)
            if "height" in pk:
                entry.update(chi_largest_peak=pk["height"], chi_largest_peak_err=pk["height_err"],
                             chi_largest_vertex=pk["vertex"], chi_largest_window=pk["window"])
                laws["gamma_over_nu_largest_peak"].append((math.sqrt(n), pk["height"], pk["height_err"]))
            lf = rr.fit_curve_phi_c(pts, "p_largest", n)
            if lf.get("status") == "ok":
                entry.update(phi_c_largest=lf["phi_c"], phi_c_largest_err=lf["phi_c_err"])
        out["per_size"][str(n)] = entry
    for name, pts_ in laws.items():
        ok = [t for t in pts_ if t[1] > 0 and t[2] > 0 and math.isfinite(t[2])]
        if len(ok) >= 2:
            out[name] = fit_power_law(*(list(c) for c in zip(*ok)))._asdict()
        else:
            out[name] = {"status": f"{len(ok)} sizes: too few"}
    for src, dst in (("minus_inv_nu_width", "nu_width"), ("minus_inv_nu_chi_fwhm", "nu_chi_fwhm")):
        fw = out[src]
        if "D" in fw and fw["D"] < 0:  # width ∝ L^(−1/ν): ν = −1/slope, its error propagated
            out[dst] = {"nu": -1.0 / fw["D"], "err": fw["err"] / fw["D"] ** 2}
    return out


