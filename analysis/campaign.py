"""The rigidity campaign's method: from committed files (``points.csv``, ``series/``, ``pairs/``) to fitted curves.

What a campaign report computes, as library functions (``scripts/rigidity_report.py`` writes their tables
and figures, ``scripts/fss_report.py`` builds the finite-size scaling on them): one curve per scene and step
setting (:func:`curve_key`), runs of other seeds at one φ pooled with an error that includes their scatter
(:func:`pool`), φ_c from the parabola in log χ around the χ maximum with a two-level (seeds, then snapshots)
bootstrap and the fit window (:func:`fit_curve_phi_c`, "peak not bracketed" where the maximum is at the
edge of the φ range), β and γ with their windows, ξ from the rigid-pair g(r) and from cluster radii of
gyration, the Maron-Pierce fit of η_r, and the checks over all runs (transient, replicates against their
errors, drift by thirds of the steady window). :func:`fit_curves` does all of it for a folder.
"""

from __future__ import annotations

import csv
import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from .correlated import pool_runs
from .exponents import fit_beta, fit_gamma
from .phi_c import NoPeakInWindow, fit_phi_c
from .points import read_pairs_csv, xi_from_pairs, xi_from_series

__all__ = ["HALF_WIDTHS", "WINDOW_SCAN", "window_scan", "FAST", "to_float", "step_setting", "curve_key", "load", "pool", "fit_curve_phi_c",
           "fit_curve_beta", "GAMMA_WINDOWS", "fit_curve_gamma", "curve_xi", "label", "PAPER_MP",
           "curve_maron_pierce", "transient_check", "each_run", "thirds_flags", "long_runs", "FIRST_WINDOW_END", "REPLICATE_COLUMNS", "replicate_check",
           "n_seeds", "twin_of", "fit_curves", "scene_of", "is_main_curve", "format_pm", "SETTING_COLUMNS",
           "settings_table", "BLOCKS", "update_results_md"]


HALF_WIDTHS = (0.0075, 0.0105)
# the window sensitivity beside φ_c (issue 27 item 1): the parabola's vertex through the points within each
# half-width of the χ maximum (3, 5, 7 and 9 points on a Δφ = 0.0025 grid), point estimates on the pooled χ
WINDOW_SCAN = (0.003, 0.0055, 0.0075, 0.0105)


def to_float(x):
    try:
        return float(x)
    except (TypeError, ValueError):
        return float("nan")


FAST = (2e-3, 1e-4)  # the campaigns' first step setting (disp_max, cg_rtol): not named in curve keys


def step_setting(row) -> tuple[float, float]:
    d, c = to_float(row.get("disp_max", "")), to_float(row.get("cg_rtol", ""))
    return (FAST[0] if math.isnan(d) else d, FAST[1] if math.isnan(c) else c)


def curve_key(row) -> str:
    """One curve per scene and step setting: points of another setting are never pooled with these."""
    key = f"{row['sizes']}|sigma={to_float(row['sigma']):g}|kn={to_float(row['kn']):g}|n={int(row['n'])}|rs={to_float(row['radius_scale']):.4f}"
    d, c = step_setting(row)
    if not (math.isclose(d, FAST[0]) and math.isclose(c, FAST[1])):
        key += f"|disp={d:g}|cg={c:g}"
    return key


def load(results: Path):
    rows = list(csv.DictReader(open(results / "points.csv")))
    curves = defaultdict(list)
    for r in rows:
        if r.get("outcome", "done") != "done" or not r.get("series"):
            curves[curve_key(r)].append((r, None))
            continue
        ser = list(csv.DictReader(open(results / r["series"])))
        cols = {k: np.array([to_float(s[k]) for s in ser]) for k in ser[0]}
        if "largest_cluster" in cols:  # the largest rigid cluster's fraction, percolation's P∞ of a finite box
            cols["p_largest"] = cols["largest_cluster"] / to_float(r["n"])
        curves[curve_key(r)].append((r, cols))
    for k in curves:
        by_phi = defaultdict(list)
        for r, ser in curves[k]:
            by_phi[round(to_float(r["phi"]), 6)].append((r, ser))
        curves[k] = sorted((pool(v) for v in by_phi.values()), key=lambda t: to_float(t[0]["phi"]))
    return curves


_CHI_OF = {"chi": "f_rig", "chi_lfdem": "f_rig_lfdem", "chi_nosliding": "f_rig_nosliding"}


def pool(entries):
    """One (row, series) per φ: runs of other seeds at the same φ are pooled. The series are concatenated
    (χ = N Var(m) over every snapshot of every seed: the ensemble's fluctuation, between-seed spread
    included); each value with an error becomes the snapshot-weighted mean, its error the larger of the
    runs' errors combined as independent and the between-run scatter s/√k (unweighted; with k = 2 it has
    one degree of freedom, so the max() errs on the large side — deliberately, near φ_c), and χ is
    recomputed from the pooled series (its error the same rule). The runs of that φ which did not flow (jammed,
    failed) while others did, or beyond the first where none did, stay with the row as ``_others`` (their CPU
    counts; the reports name the φ where seeds disagree)."""
    done = [(r, s) for r, s in entries if s is not None]
    if len(entries) == 1:
        return entries[0]
    if len(done) < 2:
        r, s = done[0] if done else entries[0]
        return dict(r, _others=[e for e, _ in entries if e is not r]), s
    rows = [r for r, _ in done]
    w = np.array([to_float(r["n_snapshots"]) for r in rows])
    w = w / w.sum()
    row = dict(rows[0])
    row["seed"] = "+".join(str(r["seed"]) for r in rows)
    row["n_snapshots"] = str(int(sum(to_float(r["n_snapshots"]) for r in rows)))
    for col in ("n_independent", "cpu_seconds"):
        row[col] = str(sum(to_float(r[col]) for r in rows))
    for col in rows[0]:
        if col.endswith("_err") and col[:-4] in rows[0]:
            v = np.array([to_float(r[col[:-4]]) for r in rows])
            e = np.array([to_float(r[col]) for r in rows])
            mean, err = pool_runs(v, e, w)  # the larger of the combined errors and the between-run scatter
            row[col[:-4]], row[col] = str(float(mean)), str(float(err))
    common = set.intersection(*(set(s) for _, s in done))  # series written before a column existed lack it
    ser = {k: np.concatenate([s[k] for _, s in done]) for k in done[0][1] if k in common}
    n = int(to_float(row["n"]))
    for chi_col, m_col in _CHI_OF.items():
        if m_col in ser and chi_col in row:
            row[chi_col] = str(float(n * np.var(ser[m_col])))
    row["pooled_seeds"] = str(len(rows))
    row["_rows"] = rows
    row["_series_list"] = [s for _, s in done]  # each run's own series (the transient check splits each one)
    row["_others"] = [r for r, s in entries if s is None]
    return row, ser


def fit_curve_phi_c(pts, column, n, recenter="median"):
    ok = [(r, s) for r, s in pts if s is not None]
    phi = np.array([to_float(r["phi"]) for r, _ in ok])
    samples = [s[column] for _, s in ok]
    # the independent runs behind each point (a pooled point keeps each seed's own series): the error's
    # first level resamples them (resample="seeds"), the second their snapshots
    runs = [[q[column] for q in r["_series_list"] if column in q] if "_series_list" in r else [s[column]]
            for r, s in ok]
    runs = [g if g else [samples[i]] for i, g in enumerate(runs)]
    chi = np.array([n * np.var(m) for m in samples])
    if len(phi) < 3:
        return {"status": f"{len(phi)} points: too few"}
    k = int(np.argmax(chi))
    if k == 0 or k == len(phi) - 1:
        status = f"peak not bracketed (chi maximum at phi = {phi[k]:.4f}, the edge of the range)"
        jammed = sorted(to_float(r["phi"]) for r, s in pts if s is None and r.get("outcome") == "jammed")
        out = {"status": status, "edge_phi": float(phi[k])}
        if k == len(phi) - 1 and jammed and jammed[0] > phi[k]:  # nothing flows beyond the maximum
            out["status"] += f"; the next phi, {jammed[0]:.4f}, shear-jammed: the rise is cut by jamming"
            out["jammed_next"] = jammed[0]
        return out
    # the paper's parabola "close to the peak": points within ±0.0075 of the χ maximum (Δφ = 0.0025 dense
    # grid: up to 7 points), else within ±0.0105 (the Δφ = 0.01 coarse grid: the maximum and its neighbours)
    for half in HALF_WIDTHS:
        near = np.abs(phi - phi[k]) <= half + 1e-9
        if near.sum() >= 3 and phi[near].min() < phi[k] < phi[near].max():
            break
    else:
        return {"status": f"peak at phi = {phi[k]:.4f} not resolved: fewer than 3 points within ±{HALF_WIDTHS[-1]}"}
    # a parabola is a local model of log χ: where the window's log χ has no maximum or its vertex falls outside
    # the window (NoPeakInWindow; any other failure is not narrowed), the next narrower WINDOW_SCAN half-width
    # that brackets the maximum with >= 4 points (one degree of freedom: not a 3-point interpolation) is
    # fitted instead, and the entry says so; only from the dense grid's ±0.0075 (a coarse grid's narrower
    # windows hold no other point)
    tries = [half] + (sorted((h for h in WINDOW_SCAN if h < half), reverse=True) if half == HALF_WIDTHS[0] else [])
    failures, cp = {}, None
    for h in tries:
        near = np.abs(phi - phi[k]) <= h + 1e-9
        need = 3 if h == half else 4
        if near.sum() < need or not phi[near].min() < phi[k] < phi[near].max():
            failures[f"{h:g}"] = f"fewer than {need} points bracketing the maximum"
            continue
        try:
            cp = fit_phi_c(phi, m_samples=samples, seed_samples=runs, n_particles=n,
                           window=(phi[near].min(), phi[near].max()), resample="seeds", recenter=recenter)
        except NoPeakInWindow as e:
            failures[f"{h:g}"] = str(e).split("; ")[0]  # the reason, without fit_phi_c's advice
            continue
        except ValueError as e:
            failures[f"{h:g}"] = str(e)
            break
        half_used = h
        break
    if cp is None:
        return {"status": f"fit failed: {failures[f'{half:g}']}", "windows_tried": failures}
    # the estimand's check: χ as the mean of the runs' own N Var(m) (no between-seed spread, as one run per φ
    # gives) in the same window — a pooled χ holds that spread only where several seeds ran, so a design with
    # seeds on one side of the peak can move the vertex (docs/conventions.md); a failed fit says why
    chi_runs = np.array([np.mean([n * np.var(m) for m in g]) for g in runs])
    try:
        per_run = float(fit_phi_c(phi, chi_runs, window=tuple(cp.window), n_boot=0).phi_c)
    except ValueError as e:
        per_run = f"no fit: {str(e).split('; ')[0]}"
    common = {"censored": [cp.censored_below, cp.censored_above], "window": list(cp.window),
              "phi_c_per_run_chi": per_run, "half_width": half_used, "windows_tried": failures}  # both entries'
    if not math.isfinite(cp.phi_c_err):  # the seed bootstrap does not bound φ_c on one side at 68 %
        side, frac = (("above", cp.censored_above) if math.isinf(cp.ci68[1]) else ("below", cp.censored_below))
        edge = float(phi.max() if side == "above" else phi.min())
        return {"status": f"interval open {side}: {100 * frac:.0f} % of the seed-bootstrap replicates peak "
                          f"{side} the flowing φ range (beyond {edge:.4f}), past a 16 % tail; φ_c = {cp.phi_c:.4f} "
                          f"is not bounded on that side",
                "open": side, "phi_c_point": cp.phi_c, "ci68": [c if math.isfinite(c) else None for c in cp.ci68],
                **common}
    in_window = [len(g) for g, keep in zip(runs, near) if keep]
    nearest = np.argsort(np.abs(phi - phi[k]), kind="stable")[:3]  # the maximum and its two nearest points
    if min(in_window) > 1:
        level = "seeds"
    elif min(len(runs[i]) for i in nearest) > 1:
        level = ("seeds at the three points nearest the maximum (the issue's rule); single seeds further out "
                 "in the window")
    else:
        level = "snapshots at single-seed points: a lower bound"
    scan = window_scan(phi, chi)
    finite = [v for v in scan.values() if v is not None]
    return {"status": "ok", "phi_c": cp.phi_c, "phi_c_err": cp.phi_c_err, "phi_c_err_fit": cp.phi_c_err_fit,
            "seeds_in_window": in_window, "seeds_nearest": int(min(len(runs[i]) for i in nearest)), "error_level": level,
            "ci68": list(cp.ci68), "n_points": cp.n_points,
            "coeffs": cp.coeffs.tolist(), "center": cp.center, "resample": cp.resample,
            "window_scan": scan, "window_spread": (max(finite) - min(finite)) if len(finite) > 1 else None,
            "per_run_shift_sigma": ((per_run - cp.phi_c) / cp.phi_c_err
                                    if isinstance(per_run, float) and cp.phi_c_err > 0 else None),
            "window_narrowed": None if half_used == half else f"from ±{half:g}: {failures[f'{half:g}']}",
            **common}


def window_scan(phi, chi, half_widths=WINDOW_SCAN) -> dict:
    """φ_c from the log-χ parabola through the points within each half-width of the χ maximum (a point
    estimate, no bootstrap): ``{"<half-width>": φ_c}``, None where the window holds fewer than 3 points,
    does not bracket the maximum or the fit fails (a vertex outside its window, no maximum)."""
    phi, chi = np.asarray(phi, float), np.asarray(chi, float)
    k = int(np.argmax(chi))
    out = {}
    for half in half_widths:
        near = np.abs(phi - phi[k]) <= half + 1e-9
        value = None
        if near.sum() >= 3 and phi[near].min() < phi[k] < phi[near].max():
            try:
                value = float(fit_phi_c(phi, chi, window=(phi[near].min(), phi[near].max()), n_boot=0).phi_c)
            except ValueError:
                pass
        out[f"{half:g}"] = value
    return out


def fit_curve_beta(pts, fit, column="f_rig", err_column="f_rig_err"):
    if fit.get("status") != "ok":
        return {"status": "no phi_c"}
    phi = np.array([to_float(r["phi"]) for r, s in pts if s is not None])
    f = np.array([to_float(r[column]) for r, s in pts if s is not None])
    fe = np.array([to_float(r[err_column]) for r, s in pts if s is not None])
    above = phi > fit["phi_c"]
    if above.sum() < 3:
        return {"status": f"{int(above.sum())} points above phi_c: too few for beta"}
    try:
        b = fit_beta(phi, f, fit["phi_c"], f_err=np.where(fe > 0, fe, np.nan) if np.all(fe > 0) else None,
                     phi_c_err=fit["phi_c_err"])
    except ValueError as e:
        return {"status": f"fit failed: {e}"}
    return {"status": "ok", "beta": b.exponent, "beta_err": b.exponent_err_total, "beta_err_fit": b.exponent_err,
            "window": list(b.window), "n_points": b.n_points}


GAMMA_WINDOWS = {"far": (0.01, 0.08), "near": (0.0005, 0.01)}  # on φ_c − φ (the paper: 3.75 far, 0.3 for < 1e-2)


def fit_curve_gamma(pts, fit):
    """Apparent χ exponents below φ_c, far from and near it (``GAMMA_WINDOWS``), with φ_c resampled."""
    if fit.get("status") != "ok":
        return {"status": "no phi_c"}
    phi = np.array([to_float(r["phi"]) for r, s in pts if s is not None])
    chi = np.array([to_float(r["chi"]) for r, s in pts if s is not None])
    ce = np.array([to_float(r["chi_err"]) for r, s in pts if s is not None])
    out = {}
    for name, win in GAMMA_WINDOWS.items():
        t = fit["phi_c"] - phi
        sel = (t >= win[0]) & (t <= win[1]) & (chi > 0)
        if sel.sum() < 3:
            out[name] = {"status": f"{int(sel.sum())} points in {win}: too few"}
            continue
        try:
            g = fit_gamma(phi, chi, fit["phi_c"], chi_err=np.where(ce > 0, ce, np.nan) if np.all(ce[sel] > 0) else None,
                          phi_c_err=fit["phi_c_err"], side="below", window=win)
        except ValueError as e:
            out[name] = {"status": f"fit failed: {e}"}
            continue
        out[name] = {"status": "ok", "gamma": g.exponent, "gamma_err": g.exponent_err_total, "window": list(g.window),
                     "n_points": g.n_points}
    return out


def _pairs_of(results: Path, row):
    """The rigid-pair histograms of a (possibly pooled) point: one per seed whose pairs file exists."""
    out = []
    for r in row.get("_rows", [row]):
        f = results / "pairs" / Path(r.get("series", "")).name
        if r.get("series") and f.exists():
            out.append(read_pairs_csv(f))
    return out


def curve_xi(results: Path, pts):
    """Per point of a curve: the second-moment ξ of finite rigid clusters (committed series sums, block
    jackknife) and the paper's g(r) ξ (committed pair histograms, seeds concatenated; influence-series
    error with τ_int, and the paper's propagated error). Lengths in the positions' unit (rms radius
    for a = rms)."""
    out = {}
    for r, s in pts:
        if s is None:
            continue
        e = {}
        if "xi2_num" in s:
            x = xi_from_series(s)
            e["xi_cluster"], e["xi_cluster_err"] = x.xi, x.xi_err
        hs = _pairs_of(results, r)
        if hs and not all(math.isclose(q[2], hs[0][2], rel_tol=1e-9) for q in hs):
            e["xi_gr_status"] = "seeds' pair histograms differ in radius unit: not pooled"
            hs = []
        if hs:
            from analysis.structure import concat_histograms

            h = concat_histograms([q[1] for q in hs])  # raises if the seeds' bins differ
            try:
                x = xi_from_pairs(h, hs[0][2])
                e.update(xi_gr=x.xi, xi_gr_err=x.xi_err, xi_gr_err_fit=x.xi_err_fit, xi_gr_window=list(x.fit.window),
                         xi_gr_decay=x.fit.decay_length, xi_gr_failed_replicas=x.n_failed, _fit=x.fit)
            except ValueError as err:
                e["xi_gr_status"] = str(err)
            e["_g"] = h
            e["a_rms"] = hs[0][2]
        if e:
            out[f"{to_float(r['phi']):.4f}"] = e
    return out


def label(key: str) -> str:
    """A curve's short name for legends: its sizes, and what differs from the campaign's reference scene
    (σ = 100, k_n = 2000, N = 1000, a = rms radius, step 2e-3 / 1e-4)."""
    parts = key.split("|")
    extra = [p for p in parts[1:] if p.startswith(("sigma=", "kn=", "n=")) and p not in ("sigma=100", "kn=2000", "n=1000")]
    extra += ["a = 1" if p == "rs=1.0000" else p.replace("disp=", "disp ").replace("cg=", "rtol ") for p in parts[1:]
              if p == "rs=1.0000" or p.startswith(("disp=", "cg="))]
    return parts[0] + (f" ({', '.join(extra)})" if extra else "")


PAPER_MP = {"lognormal-0.448|sigma=100": (0.8231, 0.0012, 2.03, 0.04)}  # Fig. 3b: φ_J, its error, b, its error


def curve_maron_pierce(pts):
    """η_r = (1 − φ/φ_J)^(−b) (A = 1, weighted by the η_r errors; Gauss-Newton errors scaled by χ²/dof when
    it exceeds 1) over the curve's finished points."""
    ok = [(r, s) for r, s in pts if s is not None and to_float(r.get("eta_r")) > 0 and to_float(r.get("eta_r_err")) > 0]
    if len(ok) < 4:
        return {"status": f"{len(ok)} points with eta_r: too few"}
    from analysis.rheology import fit_maron_pierce

    phi = np.array([to_float(r["phi"]) for r, _ in ok])
    eta = np.array([to_float(r["eta_r"]) for r, _ in ok])
    err = np.array([to_float(r["eta_r_err"]) for r, _ in ok])
    f = fit_maron_pierce(phi, eta, err)
    inflate = math.sqrt(max(float(f.chi2_red), 1.0))
    return {"status": "ok", "phi_J": float(f.phi_J), "phi_J_err": float(f.phi_J_err) * inflate, "b": float(f.b),
            "b_err": float(f.b_err) * inflate, "chi2_red": float(f.chi2_red), "n_points": len(ok),
            "phi_range": [float(phi.min()), float(phi.max())]}


def transient_check(curves) -> dict:
    """Is discarding strain < 1 enough? For every finished point, the first and second halves of its steady
    window compared in f_rig and Z (τ_int errors of each half): z = (first − second)/combined error. A
    transient left in the window shows as z of one sign (e.g. Z still rising: z < 0 everywhere)."""
    from analysis.correlated import autocorrelation_time

    zs = {"f_rig": [], "z": []}
    runs = [(r, s1) for pts in curves.values() for r, s in pts if s is not None for s1 in r.get("_series_list", [s])]
    for r, s in runs:  # every run on its own (a pooled point's series is seed after seed)
        if "n_contacts" not in s or s["strain"].size < 20:
            continue
        n = int(to_float(r["n"]))
        mid = s["strain"].size // 2
        for name, x in (("f_rig", s["f_rig"]), ("z", 2.0 * s["n_contacts"] / n)):
            a, b = x[:mid], x[mid:]
            ea, eb = autocorrelation_time(a).err_mean, autocorrelation_time(b).err_mean
            if ea > 0 and eb > 0:
                zs[name].append((a.mean() - b.mean()) / math.hypot(ea, eb))
    out = {}
    for name, z in zs.items():
        z = np.array(z)
        if z.size:
            out[name] = {"n_runs": int(z.size), "mean_z": float(z.mean()), "mean_z_err": float(1 / math.sqrt(z.size)),
                         "rms_z": float(np.sqrt(np.mean(z**2))), "frac_abs_z_gt_2": float(np.mean(np.abs(z) > 2)),
                         "max_abs_z": float(np.abs(z).max())}
    return out


def each_run(curves):
    """Every single run of the curves (a pooled point's seeds one by one): ``(curve key, row, series)``."""
    for key, pts in curves.items():
        for r, s in pts:
            if s is None:
                continue
            for k, s1 in enumerate(r.get("_series_list", [s])):
                yield key, r.get("_rows", [r])[k], s1


def thirds_flags(curves, p_flag: float = 0.01) -> dict:
    """Issue 27 item 5: per run, f_rig in the first, middle and last third of its steady window
    (``analysis.correlated.thirds_check``: errors from τ_int, p calibrated on AR(1) series of the same τ_int);
    the runs with p < ``p_flag`` are the candidates for a longer run (strain 8)."""
    from analysis.correlated import thirds_check

    flagged, n_runs = [], 0
    for key, row, s1 in each_run(curves):
        if s1["strain"].size < 30:
            continue
        n_runs += 1
        t = thirds_check(s1["f_rig"], seed=n_runs)
        if t.p < p_flag:
            flagged.append({"curve": key, "phi": to_float(row["phi"]), "seed": str(row["seed"]), "p": t.p,
                            "thirds": t.means.tolist(), "errs": t.errs.tolist(), "tau_int": t.tau_int})
    return {"n_runs": n_runs, "p_flag": p_flag, "flagged": sorted(flagged, key=lambda d: d["p"])}


FIRST_WINDOW_END = 4.0  # the campaigns' strain: a run longer than this was extended (issue 27 item 5)


def long_runs(curves, first_end: float = FIRST_WINDOW_END, p_flag: float = 0.01) -> list[dict]:
    """Issue 27 item 5: every run extended past ``first_end`` (strain 8 in examples/rigidity_long_sigma100.toml)
    with :func:`analysis.correlated.extension_verdict` on its f_rig series — transient (discard to ``start``),
    slow fluctuation (longer windows), persisting drift, or stationary — and f_rig and χ = N Var(f_rig) over the
    first window, the whole window and the window from ``start`` on."""
    from analysis.correlated import autocorrelation_time, extension_verdict

    def window(x, n):
        err = math.sqrt(2 * autocorrelation_time(x).tau_int * np.var(x) / x.size) if np.ptp(x) > 0 else 0.0
        return {"f_rig": float(x.mean()), "f_rig_err": err, "chi": float(n * np.var(x)), "n_snapshots": int(x.size)}

    out = []
    for key, row, s1 in each_run(curves):
        g, x = np.asarray(s1["strain"], float), np.asarray(s1["f_rig"], float)
        if g.size < 30 or g[-1] < first_end + 1.0:
            continue
        n = int(row["n"])
        v = extension_verdict(x, g, first_end=first_end, p_flag=p_flag, seed=len(out))
        out.append({"curve": key, "phi": to_float(row["phi"]), "seed": str(row["seed"]), "n": n,
                    "strain": [float(g[0]), float(g[-1])], "verdict": v.verdict, "start": v.start,
                    "shift_z": v.shift_z, "p_first": v.first.p, "thirds_first": v.first.means.tolist(),
                    "p_whole": v.whole.p, "thirds_whole": v.whole.means.tolist(), "p_rest": v.rest.p,
                    "first": window(x[g <= first_end], n), "whole": window(x, n),
                    "rest": window(x[g >= v.start - 1e-9], n)})
    return sorted(out, key=lambda d: (d["n"], d["phi"], d["curve"], d["seed"]))


REPLICATE_COLUMNS = ("f_rig", "chi", "z", "eta_r")


def replicate_check(curves) -> dict:
    """Do the per-run errors cover the scatter of independent runs? At every pooled point (several seeds of one
    curve at one φ) each quantity's runs are compared with their weighted mean: χ² = Σ (x_i − x̄_w)²/e_i²
    with k − 1 degrees of freedom under the hypothesis that the quoted errors are the true ones. Summed over
    the points, χ²/dof estimates the square of the factor (the Birge ratio) by which the errors under-state
    the scatter; its p-value says whether 1 is tenable."""
    from scipy import stats

    acc = {c: [0.0, 0, 0] for c in REPLICATE_COLUMNS}  # χ², dof, points
    for pts in curves.values():
        for r, _ in pts:
            runs = r.get("_rows") or []
            if len(runs) < 2:
                continue
            for c in REPLICATE_COLUMNS:
                x = np.array([to_float(q.get(c)) for q in runs])
                e = np.array([to_float(q.get(c + "_err")) for q in runs])
                if not (np.all(np.isfinite(x)) and np.all(np.isfinite(e)) and np.all(e > 0)):
                    continue
                w = 1.0 / e**2
                mean = np.sum(w * x) / np.sum(w)
                acc[c][0] += float(np.sum(w * (x - mean) ** 2))
                acc[c][1] += len(runs) - 1
                acc[c][2] += 1
    out = {}
    for c, (chi2, dof, npts) in acc.items():
        if dof:
            out[c] = {"points": npts, "dof": dof, "chi2_per_dof": chi2 / dof, "birge_ratio": math.sqrt(chi2 / dof),
                      "p_value": float(stats.chi2.sf(chi2, dof))}
    return out


def n_seeds(pts, fit) -> int:
    """Independent seeds behind the curve's φ_c: the fewest seeds among the χ maximum's point and its two nearest
    (the issues' rule, and the same three points as the fit's error level); from the χ column where φ_c is not
    fitted."""
    if "seeds_nearest" in fit:
        return fit["seeds_nearest"]
    done = sorted(((r, ser) for r, ser in pts if ser is not None), key=lambda t: to_float(t[0]["phi"]))
    if not done:
        return 0
    centre = to_float(max(done, key=lambda t: to_float(t[0]["chi"]))[0]["phi"])
    near = sorted(done, key=lambda t: abs(to_float(t[0]["phi"]) - centre))[:3]
    return min(len(str(r["seed"]).split("+")) for r, _ in near)


def twin_of(key):
    sizes = key.split("|", 1)[0]
    return None if sizes.startswith("bidisperse-") else key.replace(sizes, "bidisperse-" + sizes, 1)


def fit_curves(results: Path) -> tuple[dict, dict, dict]:
    """Every curve of a campaign folder fitted (:func:`load`, then per curve φ_c with the correct and the
    LF-DEM-style labels, β, γ, ξ, Maron-Pierce, CPU-hours, seeds; per poly-twin pair the z-scores and Δφ_c),
    and the checks over all runs (transient, replicate, thirds). Returns ``(curves, fits, public)``:
    ``public`` is what ``fits.json`` holds (fits without private columns, plus ``transient_check``,
    ``replicate_check`` and ``thirds_check``)."""
    curves = load(results)
    fits = {}
    for key, pts in curves.items():
        n = int(pts[0][0]["n"])
        fit = fit_curve_phi_c(pts, "f_rig", n)
        fit_lf = fit_curve_phi_c(pts, "f_rig_lfdem", n)
        entry = {
            "phi": [to_float(r["phi"]) for r, _ in pts],
            "outcomes": [r.get("outcome", "done") for r, _ in pts],
            "phi_c": fit, "phi_c_lfdem_labels": fit_lf, "beta": fit_curve_beta(pts, fit),
            "gamma_below": fit_curve_gamma(pts, fit),
            "cpu_hours": sum(to_float(q["cpu_seconds"]) for r, _ in pts for q in [r, *r.get("_others", [])]) / 3600.0,
            "xi": curve_xi(results, pts),
            "maron_pierce": curve_maron_pierce(pts),
            "chi_max_rel_err": max((to_float(r["chi_err"]) / to_float(r["chi"]) for r, s in pts if s is not None and to_float(r["chi"]) > 0),
                                   default=float("nan")),
        }
        if fit.get("status") == "ok" and fit_lf.get("status") == "ok":
            entry["phi_c_shift_lfdem_labels"] = fit_lf["phi_c"] - fit["phi_c"]
        ok_lf = fit_lf.get("status") == "ok"
        entry["phi_c_lfdem"] = fit_lf["phi_c"] if ok_lf else None  # issue 27's flat keys (None: not bracketed)
        entry["phi_c_lfdem_err"] = fit_lf["phi_c_err"] if ok_lf else None
        entry["n_seeds"] = n_seeds(pts, fit)
        fits[key] = entry
    for key in list(fits):
        twin = twin_of(key)
        if twin not in fits:
            continue
        a, b = dict((to_float(r["phi"]), r) for r, _ in curves[key]), dict((to_float(r["phi"]), r) for r, _ in curves[twin])
        z, jammed = {}, {}
        for phi in sorted(set(a) & set(b)):
            ra, rb = a[phi], b[phi]
            which = [n for n, r in (("poly", ra), ("twin", rb)) if r.get("outcome", "done") != "done"]  # jammed, failed
            if which:  # no steady window to compare: say which jammed instead of a z of nan
                jammed[f"{phi:.4f}"] = which
                continue
            row = {}
            for col in ("f_rig", "chi"):
                d = to_float(ra[col]) - to_float(rb[col])
                s = math.hypot(to_float(ra[col + "_err"]), to_float(rb[col + "_err"]))
                row[col] = d / s if s > 0 else float("nan")
            z[f"{phi:.4f}"] = row
        comp = {"twin": twin, "z_scores": z, "jammed": jammed}
        pa, pb = fits[key]["phi_c"], fits[twin]["phi_c"]
        if pa.get("status") == "ok" and pb.get("status") == "ok":
            s = math.hypot(pa["phi_c_err"], pb["phi_c_err"])
            comp["delta_phi_c"] = pa["phi_c"] - pb["phi_c"]
            comp["delta_phi_c_sigma"] = comp["delta_phi_c"] / s if s > 0 else float("nan")
        fits[key]["poly_vs_twin"] = comp
    public = {k: dict(v, xi={p: {c: x for c, x in e.items() if not c.startswith("_")} for p, e in v["xi"].items()})
              for k, v in fits.items()}
    public["transient_check"] = transient_check(curves)
    public["replicate_check"] = replicate_check(curves)
    public["thirds_check"] = thirds_flags(curves)
    public["long_runs"] = long_runs(curves)
    return curves, fits, public

def scene_of(key: str) -> str:
    """The poly-twin pair a curve belongs to (its key with the twin's ``bidisperse-`` prefix removed)."""
    return key.replace("bidisperse-", "", 1)


def is_main_curve(key: str) -> bool:
    """The issue's curves: N = 1000 at the campaign's length reading (a = rms radius). Other sizes (the FSS
    campaign) and the A5 reading (rs = 1) are drawn in ``f_rig_chi_other.png``."""
    parts = dict(p.split("=", 1) for p in key.split("|")[1:] if "=" in p)
    return parts.get("n") == "1000" and to_float(parts.get("rs", "nan")) != 1.0


def format_pm(v, e, d=3):
    return f"{to_float(v):.{d}f} ± {to_float(e):.{d}f}"



SETTING_COLUMNS = (("f_rig", "f_rig"), ("chi", "χ"), ("z", "Z"), ("sliding_fraction", "sliding"),
                   ("largest_cluster", "largest cl."), ("eta_r", "η_r"))


def settings_table(reference: Path, check: Path) -> str:
    """The step-setting check (``examples/rigidity_settings_check.toml``): every setting of a scene found in
    ``check`` or ``reference`` (the campaign), coarsest step first, with z-scores in combined standard errors
    against the finest setting of that scene (smallest disp_max, then smallest cg_rtol: the best available
    truth; the runs share the initial packing, and after the discarded strain unit they are independent
    trajectories). Written to ``check/table.md``."""
    def scene(r):
        return (r["sizes"], r["sigma"], r["kn"], r["n"], r["phi"], r["seed"], r["radius_scale"])

    checked = list(csv.DictReader(open(check / "points.csv")))
    wanted = {scene(r) for r in checked}
    rows = defaultdict(dict)
    for r in list(csv.DictReader(open(reference / "points.csv"))) + checked:
        if scene(r) in wanted and r.get("outcome", "done") == "done":
            rows[scene(r)][step_setting(r)] = r
    head = ["φ", "seed", "disp_max", "cg_rtol", "n_indep."] + [lab for _, lab in SETTING_COLUMNS] + [
        "steps / strain", "CPU s / strain"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for key in sorted(rows, key=lambda k: (to_float(k[4]), int(k[5]))):
        settings = sorted(rows[key], key=lambda s: (-s[0], -s[1]))
        if len(settings) < 2:
            continue
        finest = rows[key][settings[-1]]
        for st in settings:
            q = rows[key][st]
            strain = to_float(q["strain_to"])
            cells = [f"{to_float(q['phi']):g}", q["seed"], f"{st[0]:g}", f"{st[1]:g}", f"{to_float(q['n_independent']):.0f}"]
            cells += [format_pm(to_float(q[c]), to_float(q[c + "_err"]), 4 if c != "eta_r" else 0) for c, _ in SETTING_COLUMNS]
            cells += [f"{to_float(q['steps_per_strain']):.0f}", f"{to_float(q['cpu_seconds']) / strain:.0f}"]
            out.append("| " + " | ".join(cells) + " |")
            if q is not finest:
                z = [(to_float(q[c]) - to_float(finest[c])) / math.hypot(to_float(q[c + "_err"]), to_float(finest[c + "_err"]))
                     for c, _ in SETTING_COLUMNS]
                out.append(f"| z (this − {settings[-1][0]:g}/{settings[-1][1]:g}) | | | | | "
                           + " | ".join(f"{v:+.1f}" for v in z) + " | | |")
    text = "\n".join(out) + "\n"
    (check / "table.md").write_text(text)
    return text


BLOCKS = {  # marked blocks of RESULTS.md and the part of table.md each one shows
    "rigidity-summary": ("| scene (N = 1000)", "| curve | φ | outcome"),
    "rigidity-tables": ("| curve | φ | outcome", "| curve | Maron-Pierce"),
}


def update_results_md(path: Path, table: Path, blocks: dict | None = None) -> list[str]:
    """Replace each ``<!-- NAME:begin -->`` … ``<!-- NAME:end -->`` block of ``path`` with its part of
    ``table`` (``blocks``, default :data:`BLOCKS`: from the line starting with the first string to the one before the second).
    Returns the names replaced; a file without the markers is left as it is."""
    text, lines = path.read_text(), table.read_text().splitlines()
    done = []
    for name, (start, stop) in (BLOCKS if blocks is None else blocks).items():
        a, b = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
        if a not in text or b not in text:
            continue
        i = next(k for k, ln in enumerate(lines) if ln.startswith(start))
        j = next(k for k, ln in enumerate(lines) if k > i and ln.startswith(stop))
        body = "\n".join(lines[i:j]).strip("\n")
        head, rest = text.split(a, 1)
        text = head + a + "\n" + body + "\n" + b + rest.split(b, 1)[1]
        done.append(name)
    path.write_text(text)
    return done


