"""Every table, fit and figure of a rigidity campaign from its committed files alone (no simulation).

    python scripts/rigidity_report.py [results/rigidity]

(without an argument it also rewrites RESULTS.md's marked blocks from the new table.md: ``BLOCKS``)

Reads ``points.csv`` and ``series/*.csv``; writes ``fits.json``, ``table.md`` and the figures
``f_rig.png`` (Fig. 4 style: poly and twin overlaid, LF-DEM-style labels dashed), ``chi.png`` (Fig. 5
style, fitted log-χ parabola and φ_c) and ``master.png`` (Fig. 6 style, against φ − φ_c). Per curve
(``"<sizes>|sigma=<σ>|kn=<k_n>|n=<N>"``): φ_c from the parabola in log χ around the χ maximum
(``analysis.critical.fit_phi_c`` on the points within ±0.0075 of the maximum, or ±0.0105 when the
grid there is still the coarse one; error: two-level bootstrap — the independent seeds at each φ, then
their snapshots (moving blocks) — and the fit window, ``resample="seeds"``; runs of other seeds at one φ are
pooled; where a point has one seed only its error is the snapshot level, a lower bound) with the correct labels and with LF-DEM-style labels; β from f_rig above φ_c with
its window; and, per pair of a polydisperse curve and its bidisperse twin, Δφ_c in combined standard
errors and the point-by-point z-scores of f_rig and χ. A curve whose χ maximum is at the edge of its φ
range is reported as "peak not bracketed" (no φ_c) rather than extrapolated.
"""

from __future__ import annotations

import csv
import json
import math
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from analysis.critical import fit_beta, fit_gamma, fit_phi_c, log_chi_parabola  # noqa: E402
from analysis.points import read_pairs_csv, xi_from_pairs, xi_from_series  # noqa: E402


HALF_WIDTHS = (0.0075, 0.0105)


def _f(x):
    try:
        return float(x)
    except (TypeError, ValueError):
        return float("nan")


FAST = (2e-3, 1e-4)  # the campaigns' first step setting (disp_max, cg_rtol): not named in curve keys


def _setting(row) -> tuple[float, float]:
    d, c = _f(row.get("disp_max", "")), _f(row.get("cg_rtol", ""))
    return (FAST[0] if math.isnan(d) else d, FAST[1] if math.isnan(c) else c)


def curve_key(row) -> str:
    """One curve per scene and step setting: points of another setting are never pooled with these."""
    key = f"{row['sizes']}|sigma={_f(row['sigma']):g}|kn={_f(row['kn']):g}|n={int(row['n'])}|rs={_f(row['radius_scale']):.4f}"
    d, c = _setting(row)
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
        curves[curve_key(r)].append((r, {k: np.array([_f(s[k]) for s in ser]) for k in ser[0]}))
    for k in curves:
        by_phi = defaultdict(list)
        for r, ser in curves[k]:
            by_phi[round(_f(r["phi"]), 6)].append((r, ser))
        curves[k] = sorted((_pool(v) for v in by_phi.values()), key=lambda t: _f(t[0]["phi"]))
    return curves


_CHI_OF = {"chi": "f_rig", "chi_lfdem": "f_rig_lfdem", "chi_nosliding": "f_rig_nosliding"}


def _pool(entries):
    """One (row, series) per φ: runs of other seeds at the same φ are pooled. The series are concatenated
    (χ = N Var(m) over every snapshot of every seed: the ensemble's fluctuation, between-seed spread
    included); each value with an error becomes the snapshot-weighted mean, its error the larger of the
    runs' errors combined as independent and the between-run scatter s/√k (unweighted; with k = 2 it has
    one degree of freedom, so the max() errs on the large side — deliberately, near φ_c), and χ is
    recomputed from the pooled series (its error the same rule)."""
    done = [(r, s) for r, s in entries if s is not None]
    if len(entries) == 1 or len(done) < 2:
        return done[0] if done else entries[0]
    rows = [r for r, _ in done]
    w = np.array([_f(r["n_snapshots"]) for r in rows])
    w = w / w.sum()
    row = dict(rows[0])
    row["seed"] = "+".join(str(r["seed"]) for r in rows)
    row["n_snapshots"] = str(int(sum(_f(r["n_snapshots"]) for r in rows)))
    for col in ("n_independent", "cpu_seconds"):
        row[col] = str(sum(_f(r[col]) for r in rows))
    k = len(rows)
    for col in rows[0]:
        if col.endswith("_err") and col[:-4] in rows[0]:
            v = np.array([_f(r[col[:-4]]) for r in rows])
            e = np.array([_f(r[col]) for r in rows])
            # the larger of the runs' own errors combined and the scatter between the runs: near φ_c a run's
            # τ_int error under-states the scatter of independent runs (≈ 1.5-2 ×, BENCHMARKS.md)
            between = float(np.std(v, ddof=1) / math.sqrt(k))
            row[col[:-4]], row[col] = str(float(np.sum(w * v))), str(max(float(np.sqrt(np.sum((w * e) ** 2))), between))
    common = set.intersection(*(set(s) for _, s in done))  # series written before a column existed lack it
    ser = {k: np.concatenate([s[k] for _, s in done]) for k in done[0][1] if k in common}
    n = int(_f(row["n"]))
    for chi_col, m_col in _CHI_OF.items():
        if m_col in ser and chi_col in row:
            row[chi_col] = str(float(n * np.var(ser[m_col])))
    row["pooled_seeds"] = str(len(rows))
    row["_rows"] = rows
    row["_series_list"] = [s for _, s in done]  # each run's own series (the transient check splits each one)
    return row, ser


def _phi_c(pts, column, n):
    ok = [(r, s) for r, s in pts if s is not None]
    phi = np.array([_f(r["phi"]) for r, _ in ok])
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
        jammed = sorted(_f(r["phi"]) for r, s in pts if s is None and r.get("outcome") == "jammed")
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
    try:
        cp = fit_phi_c(phi, m_samples=samples, seed_samples=runs, n_particles=n,
                       window=(phi[near].min(), phi[near].max()), resample="seeds")
    except ValueError as e:
        return {"status": f"fit failed: {e}"}
    in_window = [len(g) for g, keep in zip(runs, near) if keep]
    return {"status": "ok", "phi_c": cp.phi_c, "phi_c_err": cp.phi_c_err, "phi_c_err_fit": cp.phi_c_err_fit,
            "seeds_in_window": in_window, "error_level": "seeds" if min(in_window) > 1 else
            "snapshots at single-seed points: a lower bound",
            "ci68": list(cp.ci68), "window": list(cp.window), "n_points": cp.n_points,
            "coeffs": cp.coeffs.tolist(), "center": cp.center, "resample": cp.resample}


def _beta(pts, fit, column="f_rig", err_column="f_rig_err"):
    if fit.get("status") != "ok":
        return {"status": "no phi_c"}
    phi = np.array([_f(r["phi"]) for r, s in pts if s is not None])
    f = np.array([_f(r[column]) for r, s in pts if s is not None])
    fe = np.array([_f(r[err_column]) for r, s in pts if s is not None])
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


def _gamma(pts, fit):
    """Apparent χ exponents below φ_c, far from and near it (``GAMMA_WINDOWS``), with φ_c resampled."""
    if fit.get("status") != "ok":
        return {"status": "no phi_c"}
    phi = np.array([_f(r["phi"]) for r, s in pts if s is not None])
    chi = np.array([_f(r["chi"]) for r, s in pts if s is not None])
    ce = np.array([_f(r["chi_err"]) for r, s in pts if s is not None])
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


def _xi(results: Path, pts):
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
            out[f"{_f(r['phi']):.4f}"] = e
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


def _maron_pierce(pts):
    """η_r = (1 − φ/φ_J)^(−b) (A = 1, weighted by the η_r errors; Gauss-Newton errors scaled by χ²/dof when
    it exceeds 1) over the curve's finished points."""
    ok = [(r, s) for r, s in pts if s is not None and _f(r.get("eta_r")) > 0 and _f(r.get("eta_r_err")) > 0]
    if len(ok) < 4:
        return {"status": f"{len(ok)} points with eta_r: too few"}
    from analysis.rheology import fit_maron_pierce

    phi = np.array([_f(r["phi"]) for r, _ in ok])
    eta = np.array([_f(r["eta_r"]) for r, _ in ok])
    err = np.array([_f(r["eta_r_err"]) for r, _ in ok])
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
        n = int(_f(r["n"]))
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


def thirds_flags(curves, p_flag: float = 0.01) -> dict:
    """Issue 27 item 5: per run, f_rig in the first, middle and last third of its steady window
    (``analysis.correlated.thirds_check``: errors from τ_int, p calibrated on AR(1) series of the same τ_int);
    the runs with p < ``p_flag`` are the candidates for a longer run (strain 8)."""
    from analysis.correlated import thirds_check

    flagged, n_runs = [], 0
    for key, pts in curves.items():
        for r, s in pts:
            if s is None:
                continue
            for k, s1 in enumerate(r.get("_series_list", [s])):
                row = r.get("_rows", [r])[k]
                if s1["strain"].size < 30:
                    continue
                n_runs += 1
                t = thirds_check(s1["f_rig"], seed=n_runs)
                if t.p < p_flag:
                    flagged.append({"curve": key, "phi": _f(row["phi"]), "seed": str(row["seed"]), "p": t.p,
                                    "thirds": t.means.tolist(), "errs": t.errs.tolist(), "tau_int": t.tau_int})
    return {"n_runs": n_runs, "p_flag": p_flag, "flagged": sorted(flagged, key=lambda d: d["p"])}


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
                x = np.array([_f(q.get(c)) for q in runs])
                e = np.array([_f(q.get(c + "_err")) for q in runs])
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


def _n_seeds(pts, fit) -> int:
    """Independent seeds behind the curve's φ_c: the fewest seeds among the three flowing φ nearest φ_c (nearest
    the χ maximum where φ_c is not fitted)."""
    done = [(r, ser) for r, ser in pts if ser is not None]
    if not done:
        return 0
    centre = fit["phi_c"] if fit.get("status") == "ok" else _f(max(done, key=lambda t: _f(t[0]["chi"]))[0]["phi"])
    near = sorted(done, key=lambda t: abs(_f(t[0]["phi"]) - centre))[:3]
    return min(len(str(r["seed"]).split("+")) for r, _ in near)


def _twin_of(key):
    sizes = key.split("|", 1)[0]
    return None if sizes.startswith("bidisperse-") else key.replace(sizes, "bidisperse-" + sizes, 1)


def report(results: Path):
    curves = load(results)
    fits = {}
    for key, pts in curves.items():
        n = int(pts[0][0]["n"])
        fit = _phi_c(pts, "f_rig", n)
        fit_lf = _phi_c(pts, "f_rig_lfdem", n)
        entry = {
            "phi": [_f(r["phi"]) for r, _ in pts],
            "outcomes": [r.get("outcome", "done") for r, _ in pts],
            "phi_c": fit, "phi_c_lfdem_labels": fit_lf, "beta": _beta(pts, fit),
            "gamma_below": _gamma(pts, fit),
            "cpu_hours": sum(_f(r["cpu_seconds"]) for r, _ in pts) / 3600.0,
            "xi": _xi(results, pts),
            "maron_pierce": _maron_pierce(pts),
            "chi_max_rel_err": max((_f(r["chi_err"]) / _f(r["chi"]) for r, s in pts if s is not None and _f(r["chi"]) > 0),
                                   default=float("nan")),
        }
        if fit.get("status") == "ok" and fit_lf.get("status") == "ok":
            entry["phi_c_shift_lfdem_labels"] = fit_lf["phi_c"] - fit["phi_c"]
        ok_lf = fit_lf.get("status") == "ok"
        entry["phi_c_lfdem"] = fit_lf["phi_c"] if ok_lf else None  # issue 27's flat keys (None: not bracketed)
        entry["phi_c_lfdem_err"] = fit_lf["phi_c_err"] if ok_lf else None
        entry["n_seeds"] = _n_seeds(pts, fit)
        fits[key] = entry
    for key in list(fits):
        twin = _twin_of(key)
        if twin not in fits:
            continue
        a, b = dict((_f(r["phi"]), r) for r, _ in curves[key]), dict((_f(r["phi"]), r) for r, _ in curves[twin])
        z, jammed = {}, {}
        for phi in sorted(set(a) & set(b)):
            ra, rb = a[phi], b[phi]
            which = [n for n, r in (("poly", ra), ("twin", rb)) if r.get("outcome") == "jammed"]
            if which:  # no steady window to compare: say which jammed instead of a z of nan
                jammed[f"{phi:.4f}"] = which
                continue
            row = {}
            for col in ("f_rig", "chi"):
                d = _f(ra[col]) - _f(rb[col])
                s = math.hypot(_f(ra[col + "_err"]), _f(rb[col + "_err"]))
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
    tc = public["transient_check"] = transient_check(curves)
    rc = public["replicate_check"] = replicate_check(curves)
    public["thirds_check"] = thirds_flags(curves)
    (results / "fits.json").write_text(json.dumps(public, indent=1, default=float))
    write_table(results, curves, fits, tc, rc, public["thirds_check"])
    figures(results, curves, fits)
    return fits


def _pm(v, e, d=3):
    return f"{_f(v):.{d}f} ± {_f(e):.{d}f}"


PAPER_BETA = "0.164 ± 0.025"  # pooled over all curves (Sec. IV A, Fig. 7); φ_c only in the paper's figures


def summary_table(fits) -> list[str]:
    """One row per scene at N = 1000 and the campaign's reading: poly and twin φ_c, their difference,
    β of each, φ_c with LF-DEM-style labels, next to the paper's β (issue 13's "done means" table)."""
    def pc(f):
        p = (f or {}).get("phi_c", {})
        if p.get("status") == "ok":
            return f"{p['phi_c']:.4f} ± {p['phi_c_err']:.4f}"
        if "jammed_next" in p:
            return f"not bracketed: χ largest at {p['edge_phi']:.4f}, the last flowing φ ({p['jammed_next']:.4f} jams)"
        if "edge_phi" in p:
            return f"not bracketed: χ largest at {p['edge_phi']:.4f}, an edge of the grid"
        return "not yet fitted"

    def lf(f):
        p = (f or {}).get("phi_c_lfdem_labels", {})
        return f"{p['phi_c']:.4f}" if p.get("status") == "ok" else "–"

    def bt(f):
        b = (f or {}).get("beta", {})
        return f"{b['beta']:.3f} ± {b['beta_err']:.3f}" if b.get("status") == "ok" else "–"

    out = ["| scene (N = 1000) | φ_c poly | φ_c twin | Δφ_c (poly − twin) | β poly | β twin | φ_c, LF-DEM labels "
           "(poly / twin) | paper β | CPU h |", "|---|---|---|---|---|---|---|---|---|"]
    for key, f in fits.items():
        parts = key.split("|")
        if (parts[0].startswith("bidisperse-") or "n=1000" not in parts or "rs=1.0000" in parts
                or any(q.startswith(("disp=", "cg=")) for q in parts)):
            continue
        t = fits.get(_twin_of(key))
        c = f.get("poly_vs_twin", {})
        d = (f"{c['delta_phi_c']:+.4f} ({c['delta_phi_c_sigma']:+.1f} σ)" if "delta_phi_c" in c else "–")
        cpu = f["cpu_hours"] + (t["cpu_hours"] if t else 0.0)
        out.append(f"| {parts[0]}, {parts[1].replace('sigma=', 'σ = ')}, {parts[2].replace('kn=', 'k_n = ')} | {pc(f)} | "
                   f"{pc(t)} | {d} | {bt(f)} | {bt(t)} | {lf(f)} / {lf(t)} | {PAPER_BETA} | {cpu:.2f} |")
    return out


def write_table(results, curves, fits, tc=None, rc=None, th=None):
    out = summary_table(fits) + [""] + ["| curve | φ | outcome | strain | snapshots (indep.) | f_rig | f_rig (all) | χ | χ (Eq. 13) | Z | sliding | "
           "largest cluster | η_r | f_rig, LF-DEM labels | CPU h |", "|" + "---|" * 15]
    for key, pts in curves.items():
        for r, s in pts:
            if s is None:
                out.append(f"| {key} | {_f(r['phi']):.4f} | {r.get('outcome')} (strain {r.get('jammed_strain')}) |" + " |" * 12)
                continue
            out.append(
                f"| {key} | {_f(r['phi']):.4f} | {r['outcome']} | {_f(r['strain_from']):.1f}-{_f(r['strain_to']):.1f} | "
                f"{int(_f(r['n_snapshots']))} ({_f(r['n_independent']):.0f}) | {_pm(r['f_rig'], r['f_rig_err'], 4)} | "
                f"{_pm(r['f_rig_incl'], r['f_rig_incl_err'], 4)} | {_pm(r['chi'], r['chi_err'], 2)} | {_f(r['chi_eq13']):.1f} | "
                f"{_pm(r['z'], r['z_err'], 3)} | {_pm(r['sliding_fraction'], r['sliding_fraction_err'], 3)} | "
                f"{_pm(r['largest_cluster'], r['largest_cluster_err'], 3)} | {_f(r['eta_r']):.0f} ± {_f(r['eta_r_err']):.0f} | "
                f"{_pm(r['f_rig_lfdem'], r['f_rig_lfdem_err'], 3)} | {_f(r['cpu_seconds']) / 3600:.2f} |")
    out += ["", "| curve | φ_c | φ_c, LF-DEM-style labels | β (window in φ − φ_c) | γ far / near (window in φ_c − φ) "
            "| CPU h |", "|---|---|---|---|---|---|"]
    for key, f in fits.items():
        def show(p):
            return (f"{p['phi_c']:.4f} ± {p['phi_c_err']:.4f} (window {p['window'][0]:.3f}-{p['window'][1]:.3f})"
                    if p.get("status") == "ok" else p.get("status"))
        b = f["beta"]
        bt = f"{b['beta']:.3f} ± {b['beta_err']:.3f} ({b['window'][0]:.3f}-{b['window'][1]:.3f})" if b.get("status") == "ok" else b.get("status")
        gt = " / ".join(f"{g['gamma']:.2f} ± {g['gamma_err']:.2f} ({g['window'][0]:.4f}-{g['window'][1]:.3f}, "
                        f"{g['n_points']} pts)" if g.get("status") == "ok" else g.get("status", "–")
                        for g in (f.get("gamma_below", {}).get(k, {}) for k in GAMMA_WINDOWS))
        out.append(f"| {key} | {show(f['phi_c'])} | {show(f['phi_c_lfdem_labels'])} | {bt} | {gt} | {f['cpu_hours']:.2f} |")
    comps = [(k, f["poly_vs_twin"]) for k, f in fits.items() if "poly_vs_twin" in f]
    if comps:
        out += ["", "| poly vs twin | φ | z(f_rig) | z(χ) |", "|---|---|---|---|"]
        for k, c in comps:
            for phi, z in c["z_scores"].items():
                out.append(f"| {label(k)} | {phi} | {z['f_rig']:+.2f} | {z['chi']:+.2f} |")
            for phi, which in c.get("jammed", {}).items():
                out.append(f"| {label(k)} | {phi} | jammed ({' and '.join(which)}) | |")
            if "delta_phi_c" in c:
                out.append(f"| {label(k)} | Δφ_c = {c['delta_phi_c']:+.4f} | {c['delta_phi_c_sigma']:+.2f} σ | |")
    out += ["", "| curve | Maron-Pierce φ_J (A = 1) | b | χ²/dof | points (φ range) | paper (Fig. 3) |", "|---|---|---|---|---|---|"]
    for k, f in fits.items():
        mp = f.get("maron_pierce", {})
        pap = PAPER_MP.get("|".join(k.split("|")[:2]))
        ptxt = f"{pap[0]} ± {pap[1]}, b = {pap[2]} ± {pap[3]}" if pap else ""
        if mp.get("status") == "ok":
            out.append(f"| {k} | {mp['phi_J']:.4f} ± {mp['phi_J_err']:.4f} | {mp['b']:.2f} ± {mp['b_err']:.2f} | "
                       f"{mp['chi2_red']:.1f} | {mp['n_points']} ({mp['phi_range'][0]:.3f}-{mp['phi_range'][1]:.4f}) | {ptxt} |")
        else:
            out.append(f"| {k} | {mp.get('status')} | | | | {ptxt} |")
    if tc:
        out += ["", "| transient check (first vs second half of each run's steady window) | runs | mean z | rms z | "
                "|z| > 2 | max |z| |", "|---|---|---|---|---|---|"]
        for name, t in tc.items():
            out.append(f"| {'f_rig' if name == 'f_rig' else 'Z'} | {t['n_runs']} | {t['mean_z']:+.2f} ± {t['mean_z_err']:.2f} | "
                       f"{t['rms_z']:.2f} | {100 * t['frac_abs_z_gt_2']:.0f} % | {t['max_abs_z']:.1f} |")
    if rc:
        out += ["", "| replicate check (seeds of one curve at one φ against their weighted mean) | points | dof | "
                "χ²/dof | error factor √(χ²/dof) | p (errors as quoted) |", "|---|---|---|---|---|---|"]
        names = {"f_rig": "f_rig", "chi": "χ", "z": "Z", "eta_r": "η_r"}
        for c, t in rc.items():
            out.append(f"| {names[c]} | {t['points']} | {t['dof']} | {t['chi2_per_dof']:.2f} | {t['birge_ratio']:.2f} | "
                       f"{t['p_value']:.3f} |")
    if th:
        out += ["", f"Thirds check (f_rig in the first / middle / last third of each run's steady window; p calibrated "
                f"on AR(1) series of the run's τ_int): {len(th['flagged'])} of {th['n_runs']} runs with p < "
                f"{th['p_flag']:g} (expected by chance ≈ {th['p_flag'] * th['n_runs']:.1f})", ""]
        if th["flagged"]:
            out += ["| curve | φ | seed | thirds | their errors | τ_int (snapshots) | p |", "|---|---|---|---|---|---|---|"]
            for d in th["flagged"]:
                out.append(f"| {label(d['curve'])} | {d['phi']:.4f} | {d['seed']} | "
                           f"{' / '.join(f'{v:.3f}' for v in d['thirds'])} | {' / '.join(f'{v:.3f}' for v in d['errs'])} | "
                           f"{d['tau_int']:.1f} | {d['p']:.3f} |")
    xs = [(k, f["xi"]) for k, f in fits.items() if f.get("xi")]
    if xs:
        out += ["", "| curve | φ | ξ, finite rigid clusters (2nd moment) | ξ, g(r) tail at g − 1 = 0.01 (± τ_int / "
                "± propagated) | tail window | decay length |", "|---|---|---|---|---|---|"]
        for k, xi in xs:
            for phi, e in sorted(xi.items()):
                xc = _pm(e["xi_cluster"], e["xi_cluster_err"], 2) if "xi_cluster" in e else "–"
                if "xi_gr" in e:
                    xg = f"{e['xi_gr']:.2f} ± {e['xi_gr_err']:.2f} / ± {e['xi_gr_err_fit']:.2f}"
                    win, dec = f"{e['xi_gr_window'][0]:.2f}-{e['xi_gr_window'][1]:.2f}", f"{e['xi_gr_decay']:.2f}"
                else:
                    xg, win, dec = e.get("xi_gr_status", "no pairs file"), "", ""
                out.append(f"| {k} | {phi} | {xc} | {xg} | {win} | {dec} |")
    (results / "table.md").write_text("\n".join(out) + "\n")
    print("\n".join(out))


MIN_FIGURE_POINTS = 4  # curves with fewer finished points (setting checks, partial passes) stay out of figures


def _scene_of(key: str) -> str:
    """The poly-twin pair a curve belongs to (its key with the twin's ``bidisperse-`` prefix removed)."""
    return key.replace("bidisperse-", "", 1)


def _is_main_curve(key: str) -> bool:
    """The issue's curves: N = 1000 at the campaign's length reading (a = rms radius). Other sizes (the FSS
    campaign) and the A5 reading (rs = 1) are drawn in ``f_rig_chi_other.png``."""
    parts = dict(p.split("=", 1) for p in key.split("|")[1:] if "=" in p)
    return parts.get("n") == "1000" and _f(parts.get("rs", "nan")) != 1.0


def figures(results, curves, fits):
    """``f_rig_chi.png`` (Figs. 4-5 style): one column per scene of the issue's curves (N = 1000, a = rms
    radius), poly and twin overlaid, f_rig above (LF-DEM-style labels dashed; inset: log-log f_rig against
    φ − φ_c above φ_c) and χ with its fitted parabola and φ_c below; ``f_rig_chi_other.png``: the same for the
    other sizes and the A5 reading; ``master.png`` (Fig. 6 style): the issue's curves against φ − φ_c."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shown = [k for k, pts in curves.items() if sum(s is not None for _, s in pts) >= MIN_FIGURE_POINTS]
    main = [k for k in shown if _is_main_curve(k)]
    fig3, a3 = plt.subplots(1, 2, figsize=(11, 4.2))
    _scene_panels(results / "f_rig_chi.png", curves, fits, main, plt, master=a3)
    _scene_panels(results / "f_rig_chi_other.png", curves, fits, [k for k in shown if k not in main], plt)
    for ax, name in zip(a3, ("f_rig", "χ")):
        ax.set_xlabel("φ − φ_c"), ax.set_ylabel(name)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6)
    a3[1].set_yscale("log")
    fig3.tight_layout()
    fig3.savefig(results / "master.png", dpi=120)
    _xi_figures(results, curves, fits, plt)
    plt.close("all")


def _scene_panels(path, curves, fits, shown, plt, master=None):
    """One column per scene of the curves ``shown`` (f_rig above, χ below), written to ``path``; with
    ``master`` (two axes) each curve is also drawn against φ − φ_c there."""
    if not shown:
        if path.exists():
            path.unlink()  # nothing to show: no stale figure either
        return
    scenes = list(dict.fromkeys(_scene_of(k) for k in shown))
    ncol = len(scenes)
    fig, axes = plt.subplots(2, ncol, figsize=(4.6 * ncol, 7.6), squeeze=False)
    a3 = master
    for k, key in enumerate(shown):
        ok = [(r, s) for r, s in curves[key] if s is not None]
        col = scenes.index(_scene_of(key))
        a1, a2 = axes[0, col], axes[1, col]
        c = "C1" if key.startswith("bidisperse-") else "C0"
        lab = "twin (bidisperse)" if key.startswith("bidisperse-") else "polydisperse"
        phi = np.array([_f(r["phi"]) for r, _ in ok])
        for colname, ls, suffix in (("f_rig", "-", ""), ("f_rig_lfdem", "--", ", LF-DEM-style labels")):
            f = np.array([_f(r[colname]) for r, _ in ok])
            fe = np.array([_f(r[colname + "_err"]) for r, _ in ok])
            a1.errorbar(phi, f, fe, fmt="o" + ls, color=c, mfc="white" if ls == "--" else c, label=lab + suffix, ms=3.5)
        chi = np.array([_f(r["chi"]) for r, _ in ok])
        ce = np.array([_f(r["chi_err"]) for r, _ in ok])
        a2.errorbar(phi, chi, ce, fmt="o", color=c, label=lab, ms=3.5)
        jam = sorted(_f(r["phi"]) for r, s in curves[key] if s is None and r.get("outcome") == "jammed")
        for ax in (a1, a2):  # shear-jammed points: no steady window, marked where they are
            for j, pj in enumerate(jam):
                ax.axvline(pj, color=c, ls=":", lw=1, alpha=0.7, label=f"{lab}: shear-jammed" if j == 0 and ax is a2 else None)
        p = fits[key]["phi_c"]
        if p.get("status") == "ok":
            class _CP:  # the parabola from the stored coefficients
                coeffs, center = np.array(p["coeffs"]), p["center"]
            x = np.linspace(p["window"][0], p["window"][1], 50)
            a2.plot(x, np.exp(log_chi_parabola(_CP, x)), "-", color=c)
            a2.axvline(p["phi_c"], color=c, ls=":")
            a2.text(0.02, 0.95 - 0.07 * key.startswith("bidisperse-"), f"φ_c = {p['phi_c']:.4f} ± {p['phi_c_err']:.4f}",
                    color=c, transform=a2.transAxes, fontsize=7, va="top")
            above = phi > p["phi_c"]
            if above.sum() >= 2:
                from matplotlib.ticker import LogLocator, NullFormatter

                ins = a1.inset_axes([0.2, 0.5, 0.34, 0.34]) if not hasattr(a1, "_ins") else a1._ins
                a1._ins = ins
                f = np.array([_f(r["f_rig"]) for r, _ in ok])
                ins.loglog(phi[above] - p["phi_c"], f[above], "o", color=c, ms=3)
                ins.set_xlabel("φ − φ_c", fontsize=6, labelpad=1), ins.set_ylabel("f_rig", fontsize=6, labelpad=1)
                for axis in (ins.xaxis, ins.yaxis):
                    axis.set_major_locator(LogLocator(base=10, numticks=3))
                    axis.set_minor_formatter(NullFormatter())
                ins.tick_params(labelsize=5)
            if a3 is not None:
                a3[0].errorbar(phi - p["phi_c"], [_f(r["f_rig"]) for r, _ in ok], [_f(r["f_rig_err"]) for r, _ in ok],
                               fmt="o", color=f"C{k}", label=label(key), ms=4)
                a3[1].errorbar(phi - p["phi_c"], chi, ce, fmt="o", color=f"C{k}", label=label(key), ms=4)
    for col, scene in enumerate(scenes):
        a1, a2 = axes[0, col], axes[1, col]
        a1.set_title(label(scene), fontsize=8)
        a1.set_xlabel("φ"), a1.set_ylabel("f_rig (boundary rule)"), a1.legend(fontsize=6, loc="lower right")
        a2.set_xlabel("φ"), a2.set_ylabel("χ = N Var(m)"), a2.set_yscale("log"), a2.legend(fontsize=6, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def _xi_figures(results, curves, fits, plt):
    """``xi.png``: both correlation lengths against φ per curve (Fig. 8 style); ``g_r.png``: g − 1 of rigid
    particles with the fitted exponential tails, for the curves that have pair histograms (Fig. 7 style)."""
    from analysis.structure import pair_correlation_from_histogram

    have = [(k, f["xi"]) for k, f in fits.items() if any("xi_gr" in e or "xi_cluster" in e for e in f["xi"].values())]
    if not have:
        return
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    for n, (k, xi) in enumerate(have):
        phis = sorted(xi)
        for a, col, lab in ((ax[0], "xi_cluster", "clusters, 2nd moment"), (ax[1], "xi_gr", "g(r) tail, g − 1 = 0.01")):
            sel = [p for p in phis if col in xi[p] and math.isfinite(_f(xi[p][col]))]
            if sel:
                a.errorbar([float(p) for p in sel], [xi[p][col] for p in sel], [xi[p][col + "_err"] for p in sel],
                           fmt="o-", color=f"C{n}", ms=4, label=label(k))
            a.set_title(f"ξ ({lab})", fontsize=9)
    for a in ax:
        a.set_xlabel("φ"), a.set_ylabel("ξ (rms radii)")
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(results / "xi.png", dpi=120)
    key = next((k for k, xi in have if k.startswith("normal-0.2|") and any("_g" in e for e in xi.values())), None)
    if key is None:
        return
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    xi = fits[key]["xi"]
    for n, phi in enumerate(sorted(p for p in xi if "_g" in xi[p] and "xi_gr" in xi[p])):
        e = xi[phi]
        g = pair_correlation_from_histogram(e["_g"])
        ok = g.g > 1
        ax.semilogy(g.r[ok], g.g[ok] - 1, ".", color=f"C{n % 10}", ms=3, label=f"φ = {float(phi):.4f}")
        if "xi_gr" in e:
            fit = e["_fit"]
            x = np.linspace(fit.window[0], max(fit.window[1], fit.xi), 50)
            ax.semilogy(x, fit.A * np.exp(fit.B * x), "-", color=f"C{n % 10}", lw=1)
    ax.axhline(0.01, color="k", ls=":", lw=0.8)
    ax.set_xlabel("r (rms radii)"), ax.set_ylabel("g(r) − 1, rigid particles"), ax.set_ylim(1e-3, 1e2)
    ax.set_title(key, fontsize=7), ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(results / "g_r.png", dpi=120)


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
            rows[scene(r)][_setting(r)] = r
    head = ["φ", "seed", "disp_max", "cg_rtol", "n_indep."] + [lab for _, lab in SETTING_COLUMNS] + [
        "steps / strain", "CPU s / strain"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for key in sorted(rows, key=lambda k: (_f(k[4]), int(k[5]))):
        settings = sorted(rows[key], key=lambda s: (-s[0], -s[1]))
        if len(settings) < 2:
            continue
        finest = rows[key][settings[-1]]
        for st in settings:
            q = rows[key][st]
            strain = _f(q["strain_to"])
            cells = [f"{_f(q['phi']):g}", q["seed"], f"{st[0]:g}", f"{st[1]:g}", f"{_f(q['n_independent']):.0f}"]
            cells += [_pm(_f(q[c]), _f(q[c + "_err"]), 4 if c != "eta_r" else 0) for c, _ in SETTING_COLUMNS]
            cells += [f"{_f(q['steps_per_strain']):.0f}", f"{_f(q['cpu_seconds']) / strain:.0f}"]
            out.append("| " + " | ".join(cells) + " |")
            if q is not finest:
                z = [(_f(q[c]) - _f(finest[c])) / math.hypot(_f(q[c + "_err"]), _f(finest[c + "_err"]))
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


def update_results_md(path: Path, table: Path) -> list[str]:
    """Replace each ``<!-- NAME:begin -->`` … ``<!-- NAME:end -->`` block of ``path`` with its part of
    ``table`` (BLOCKS: from the line starting with the first string to the one before the second).
    Returns the names replaced; a file without the markers is left as it is."""
    text, lines = path.read_text(), table.read_text().splitlines()
    done = []
    for name, (start, stop) in BLOCKS.items():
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


def main(argv=None):
    from jaxsusp.config import script_parser

    args = script_parser(__doc__, [("results", {"nargs": "?", "default": None,
                                                "help": "campaign folder (default: results/rigidity, which also "
                                                        "updates RESULTS.md's marked blocks)"})]).parse_args(argv)
    argv = [args.results] if args.results else []
    results = Path(argv[0]) if argv else ROOT / "results" / "rigidity"
    report(results)
    print(f"wrote {results}/fits.json, table.md, f_rig_chi.png, master.png")
    if not argv:
        names = update_results_md(ROOT / "RESULTS.md", results / "table.md")
        print(f"RESULTS.md: replaced the blocks {', '.join(names) or '(none marked)'}")
    check = results.parent / "settings_check"
    if not argv and (check / "points.csv").exists():
        print(settings_table(results, check))
        print(f"wrote {check}/table.md")


if __name__ == "__main__":
    main()
