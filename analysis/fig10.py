"""The paper's Fig. 10 (Sec. IV C): φ_c and the shear-jamming fraction φ_J^μ against the polydispersity index
α, one line per condition (σ, k_n), and the paper's four claims tested in numbers.

Input: a rigidity campaign's ``fits.json`` (:func:`analysis.campaign.fit_curves`: per curve φ_c from the χ
maximum, the Maron-Pierce fit of η_r) and ``points.csv``. A curve counts when it is a poly curve (not a
bidisperse twin) at N = 1000 in the campaign's length reading (a = the rms radius; curves at
``radius_scale`` 1 or another step setting are other scenes). α = s.d. / mean of the preset's Table II row
(:func:`jaxsusp.sizes.preset_spec`).

The claims (Sec. IV C, quoted in :data:`CLAIMS`): (a) φ_c and φ_J^μ non-monotonic in α with a minimum; (b) at
k_n = 2000, φ_c(σ = 100) < φ_c(σ = 25) at every α while φ_J^μ is the other way round; (c) at σ = 25, k_n = 500
both are higher than at σ = 100 (k_n = 2000) at every α except the smallest (our reading of "except for very
small α"); (d) φ_J^μ − φ_c varies little with α at large stress; and (e), the section's conclusion, with decreasing stiffness both increase at any
given stress (tested at σ = 25, the one stress with two k_n: k_n = 500 against 2000). Each verdict is ``"supported"`` (at ≥ 3 α), ``"consistent at k α"`` (fewer),
``"contradicted"`` (one significant counterexample suffices), ``"not resolved"`` (the data exist but the
differences are within 2 combined errors) or ``"not testable yet"`` (curves missing), with the numbers it
rests on and ``incomplete``: the curves behind it that do not yet meet the issue's requirements
(:func:`completeness`: for φ_c ≥ 5 points near the maximum and ≥ 2 seeds at the three nearest, for φ_J^μ
≥ MIN_FAR points with φ_J − φ ≥ 0.02) — a verdict resting on any is provisional (a coarse grid can lock φ_c, a single seed understates its error). The errors of φ_c and φ_J^μ are combined in quadrature (their covariance, through
shared runs, is neglected: the two come from different observables of the same points); φ_J^μ's fit error is
scaled by √(χ²/dof) where the Maron-Pierce fit's χ²/dof exceeds 1 (the single-run η_r errors understate the
scatter), once: ``fits.json`` holds it scaled (:func:`analysis.campaign.curve_maron_pierce`), and
``phi_j_err_fit`` gives back the unscaled one. A curve whose χ is largest at its highest flowing φ (shear
jamming cuts the rise) has no φ_c but a lower bound, which (b) and (e) use one-sidedly (:func:`_bounds`).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
from scipy import stats

from jaxsusp.sizes import preset_spec

from .campaign import to_float

__all__ = ["CONDITIONS", "CLAIMS", "SIGNIFICANT", "MIN_ALPHA", "MIN_FAR", "SMALL_ALPHA", "common_shift", "curve_rows", "completeness", "seed_edges", "edge_rows", "claims", "load",
           "WINDOW_LOW", "WINDOW_HIGHS", "window_fits", "window_mark"]

CONDITIONS = ((25.0, 2000.0), (100.0, 2000.0), (25.0, 500.0))  # (σ, k_n) of the paper's Fig. 10
SIGNIFICANT = 2.0  # a difference counts when it exceeds this many combined standard errors
MIN_ALPHA = 3  # an "at every α" claim is supported only when tested at this many α (refuted by one)
MIN_FAR = 3  # Maron-Pierce points with φ_J − φ ≥ 0.02 a curve's φ_J^μ needs (our rule: the fit has three parameters)

CLAIMS = {
    "a": "“for a given value of stress (σ) and spring constant (k_n) the critical packing fraction φ_c varies "
         "non-monotonically with polydispersity index α and goes through a minima. The same trend is observed for "
         "the shear jamming fraction φ_J^μ” (Sec. IV C, Fig. 10)",
    "b": "“while for the same value of k_n (= 2000) φ_c is smaller for the larger stress (σ = 100) at all "
         "polydispersity indices …, φ_J^μ shows a opposite behavior where it is higher for σ = 100 as compared to "
         "σ = 25” (Sec. IV C)",
    "c": "“by proportionally lowering the value of k_n to 500 for σ = 25, both φ_J^μ and φ_c are found to be higher "
         "for σ = 25 as compared to σ = 100 at all values of α (except for very small α)” (Sec. IV C)",
    "e": "“Thus with decreasing spring stiffness, both φ_J^μ and φ_c increases at any given stress suggesting the "
         "suspensions to become more flowable with softer particle contacts” (Sec. IV C; tested at σ = 25, k_n = 500 "
         "against 2000: by the Sec. IV C sentences the one stress with two k_n, our reading)",
    "d": "“the similar variation of φ_J^μ and φ_c with α at large stresses suggests that the critical rigidity "
         "transition … is simply a pre-cursor to the shear jamming transition” (Sec. IV C)",
}


def _parse_key(key: str) -> dict | None:
    parts = key.split("|")
    if len(parts) != 5 or parts[0].startswith("bidisperse-"):
        return None  # a twin, a step-setting variant, or a check entry
    try:
        fields = dict(p.split("=") for p in parts[1:])
        return dict(sizes=parts[0], sigma=float(fields["sigma"]), kn=float(fields["kn"]), n=int(fields["n"]),
                    rs=float(fields["rs"]))
    except (ValueError, KeyError):
        return None


def _rms_scale(sizes: str) -> float:
    spec = preset_spec(sizes)
    return 1.0 / math.sqrt(spec.mean**2 + spec.sd**2)  # 1 / sqrt(<a^2>) of the target moments


def curve_rows(fits: dict, n: int = 1000) -> list[dict]:
    """One row per poly curve at ``n`` in the campaign's length reading: α, φ_c (or its status), φ_J^μ, b, and
    φ_J^μ − φ_c, each with its error (nan where not fitted)."""
    out = []
    for key, f in fits.items():
        k = _parse_key(key)
        if k is None or k["n"] != n or not math.isclose(k["rs"], _rms_scale(k["sizes"]), rel_tol=0.02):
            continue
        pc, mp = f.get("phi_c", {}), f.get("maron_pierce", {})
        ok_c, ok_j = pc.get("status") == "ok", mp.get("status") == "ok"
        row = dict(key=key, sizes=k["sizes"], alpha=preset_spec(k["sizes"]).alpha, sigma=k["sigma"], kn=k["kn"],
                   phi_c=pc["phi_c"] if ok_c else math.nan, phi_c_err=pc["phi_c_err"] if ok_c else math.nan,
                   # φ_c's 68 % interval, for the tables (the tests use phi_c_err, half its width: the vertex is
                   # a ratio, its bootstrap lopsided, and the point can sit near or outside an end of it)
                   phi_c_ci68=tuple(pc["ci68"]) if ok_c and pc.get("ci68") else None,
                   phi_c_status=pc.get("status", "not fitted"), phi_c_error_level=pc.get("error_level", ""),
                   phi_c_narrowed=pc.get("window_narrowed"), phi_c_half_width=pc.get("half_width"),
                   phi_j=mp["phi_J"] if ok_j else math.nan,
                   # fits.json's error is scaled already (analysis.campaign.curve_maron_pierce): not again here
                   phi_j_err=mp["phi_J_err"] if ok_j else math.nan,
                   phi_j_err_fit=mp["phi_J_err"] / math.sqrt(max(1.0, mp.get("chi2_red", 1.0))) if ok_j else math.nan,
                   b=mp["b"] if ok_j else math.nan, b_err=mp["b_err"] if ok_j else math.nan,
                   mp_chi2_red=mp.get("chi2_red", math.nan), mp_range=mp.get("phi_range"),
                   edge_phi=pc.get("edge_phi"), jammed_next=pc.get("jammed_next"),
                   phi_max=pc.get("center", pc.get("edge_phi")),  # the χ maximum's grid point (the fit's centre)
                   n_seeds=f.get("n_seeds", 0), cpu_hours=f.get("cpu_hours", math.nan))
        row["gap"] = row["phi_j"] - row["phi_c"]
        row["gap_err"] = math.hypot(row["phi_j_err"], row["phi_c_err"])
        out.append(row)
    return sorted(out, key=lambda r: (r["sigma"], -r["kn"], r["alpha"]))


def _points(points_csv) -> list[dict]:
    """points.csv's rows: read from a path, or the rows themselves where the caller read them once."""
    if isinstance(points_csv, (str, Path)):
        with open(points_csv, newline="") as f:
            return list(csv.DictReader(f))
    return list(points_csv)  # an iterator would be used up by the first curve


def completeness(points_csv, row: dict) -> dict:
    """The issue's per-curve requirements: ≥ 5 flowing points within ±0.01 of the χ maximum and ≥ 2 seeds at
    the three points nearest it (the maximum's grid point and its two nearest, as φ_c's error level and
    ``n_seeds`` count them: ``phi_max``, else the largest χ of the rows), and the maximum bracketed or its
    rise cut by jamming (``jammed_next``: not a χ largest at an edge of the grid with nothing above);
    Maron-Pierce points with φ_J − φ ≥ 0.02; and ``mixed``, the (φ, runs that jammed or failed, runs) where seeds disagree."""
    from .campaign import curve_key

    pts = [r for r in _points(points_csv) if curve_key(r) == row["key"]]
    flowing = [r for r in pts if r.get("outcome", "done") == "done"]
    # φ where seeds disagree: some flowed, some jammed or failed (χ there pools the flowing seeds only)
    by_phi: dict = {}
    for r in pts:
        by_phi.setdefault(round(float(r["phi"]), 5), []).append(r.get("outcome", "done"))
    mixed = [(p, sum(o != "done" for o in v), len(v)) for p, v in sorted(by_phi.items())
             if "done" in v and any(o != "done" for o in v)]
    if not flowing:
        return dict(n_points=len(pts), near=0, seeds_near=0, far_points=0, complete=False, complete_phi_j=False,
                    edge_chi=[], mixed=mixed)
    centre = row.get("phi_max")
    if centre is None or not math.isfinite(centre):
        centre = float(max(flowing, key=lambda r: float(r["chi"]))["phi"])
    phis = sorted({round(float(r["phi"]), 5) for r in flowing})
    near = [p for p in phis if abs(p - centre) <= 0.01 + 1e-9]
    nearest = sorted(phis, key=lambda p: abs(p - centre))[:3]
    seeds = [len({r["seed"] for r in flowing if round(float(r["phi"]), 5) == p}) for p in nearest]
    far = sum(1 for p in phis if math.isfinite(row["phi_j"]) and row["phi_j"] - p >= 0.02)
    edge = row.get("edge_phi")  # an unbracketed curve: χ of each flowing seed at its edge (the record)
    edge_chi = ([float(r["chi"]) for r in flowing if abs(float(r["phi"]) - edge) < 1e-9]
                if edge is not None else [])
    # φ_c's lower bound (:func:`claims`): χ largest at the highest flowing φ, so a unimodal χ peaks above every
    # flowing φ whose χ lies below the edge's by more than SIGNIFICANT combined errors: the highest such φ
    low = None
    if edge is not None and abs(edge - phis[-1]) < 1e-9:
        def chi_at(p):  # the seed mean and its error
            c = [(float(r["chi"]), float(r.get("chi_err") or 0.0)) for r in flowing if round(float(r["phi"]), 5) == p]
            return sum(x for x, _ in c) / len(c), math.sqrt(sum(e * e for _, e in c)) / len(c)
        top, top_err = chi_at(phis[-1])
        for p in reversed(phis[:-1]):
            c, e = chi_at(p)
            if top - c > SIGNIFICANT * math.hypot(top_err, e):
                low = p
                break
    # a χ largest at an edge of the grid with nothing jammed above it is a rise not yet followed, not the
    # issue's "not bracketed" record (which is for a rise that shear jamming cuts: ``jammed_next``)
    open_edge = edge is not None and row.get("jammed_next") is None
    return dict(n_points=len(pts), near=len(near), seeds_near=min(seeds) if seeds else 0, far_points=far,
                complete=len(near) >= 5 and bool(seeds) and min(seeds) >= 2 and not open_edge,
                complete_phi_j=far >= MIN_FAR,
                edge_chi=edge_chi, mixed=mixed, phi_c_low=low, seed_edges=seed_edges(pts))


WINDOW_LOW = 0.74  # the common windows' lower end: the campaigns' lowest φ
# their upper ends: at and below where most σ = 25 / k_n = 2000 runs stop flowing (their own fits end at
# 0.8025-0.8125, the other conditions' at 0.81-0.82), so a comparison fits both conditions up to the same φ.
# A curve with no flowing point near an end has a narrower fit than the window (normal-0.2 at σ = 25 /
# k_n = 2000 flows to 0.8025 only; lognormal-0.448 at σ = 100 starts at 0.78): each fit keeps its phi_range
# and the report shows it where it differs from the window.
WINDOW_HIGHS = (0.7975, 0.80, 0.805)


def window_fits(points_csv, row: dict, low: float = WINDOW_LOW, highs=WINDOW_HIGHS) -> dict:
    """The curve's Maron-Pierce fit again over each common window [``low``, high] of ``highs``: the same fit
    (:func:`analysis.campaign.curve_maron_pierce`, seeds pooled per φ as :func:`analysis.campaign.pool`
    pools them, the error scaled by √(χ²/dof)) on the flowing points inside the window. φ_J^μ depends on the
    window it is fitted over; the conditions' own windows differ (shear jamming ends σ = 25 / k_n = 2000's
    early), and this is the check that an ordering of φ_J^μ is not the windows' difference. Keyed by the
    window's upper end (``f"{high:.4f}"``): phi_j, phi_j_err, chi2_red, n_points, or status where the window
    holds too few points."""
    from .campaign import curve_key, curve_maron_pierce, pool

    pts = [r for r in _points(points_csv) if curve_key(r) == row["key"] and r.get("outcome", "done") == "done"
           and to_float(r.get("eta_r")) > 0]
    by_phi: dict = {}
    for r in pts:
        by_phi.setdefault(round(float(r["phi"]), 6), []).append((r, {}))  # rows alone: no series needed
    pooled = [pool(v) for _, v in sorted(by_phi.items())]
    out = {}
    for high in highs:
        mp = curve_maron_pierce([(r, s) for r, s in pooled if low - 1e-9 <= float(r["phi"]) <= high + 1e-9])
        out[f"{high:.4f}"] = (dict(phi_j=mp["phi_J"], phi_j_err=mp["phi_J_err"], chi2_red=mp["chi2_red"],
                                   n_points=mp["n_points"], phi_range=mp["phi_range"])
                              if mp.get("status") == "ok" else dict(status=mp["status"]))
    return out


def _window_rows(rows: list[dict], high: str) -> list[dict]:
    """The rows with φ_J^μ and its error replaced by the window ``high``'s fit (nan where it has none)."""
    out = []
    for r in rows:
        w = (r.get("mp_windows") or {}).get(high, {})
        out.append(dict(r, phi_j=w.get("phi_j", math.nan), phi_j_err=w.get("phi_j_err", math.nan)))
    return out


def _end(r: dict) -> tuple[str, float | None]:
    """How a run that did not flow ended: its outcome and the strain (where it jammed, else where it stopped)."""
    o = r.get("outcome")
    x = to_float(r.get("jammed_strain")) if o == "jammed" else to_float(r.get("strain_to"))
    return o, (x if math.isfinite(x) else None)


def seed_edges(pts: list[dict]) -> list[dict]:
    """Seed by seed, where a curve's runs stop flowing (the issue's record where shear jamming cuts the χ
    rise): each seed's highest flowing φ with its χ ± error, the next φ above it that this seed ran and how
    that run ended (``jammed`` at its ``jammed_strain``, ``failed`` at ``strain_to``), or ``None`` where the
    seed has not run above it, and the φ below it where this seed did not flow (a packing-dependent edge).
    Every seed of the curve (the report shows those near its top: :func:`edge_rows`)."""
    by_seed: dict = {}
    for r in pts:
        by_seed.setdefault(int(float(r["seed"])), []).append(r)
    out = []
    for seed, runs in sorted(by_seed.items()):
        runs = sorted(runs, key=lambda r: float(r["phi"]))
        stopped = [r for r in runs if r.get("outcome", "done") != "done"]
        flowing = [r for r in runs if r.get("outcome", "done") == "done"]
        top = flowing[-1] if flowing else None
        top_phi = float(top["phi"]) if top else -math.inf
        above = [r for r in stopped if float(r["phi"]) > top_phi + 1e-9]
        nxt = above[0] if above else None
        out.append(dict(seed=seed, top_phi=float(top["phi"]) if top else None,
                        chi=to_float(top.get("chi")) if top else None,
                        chi_err=to_float(top.get("chi_err")) if top else None,
                        next_phi=float(nxt["phi"]) if nxt else None,
                        next_outcome=_end(nxt)[0] if nxt else None, next_strain=_end(nxt)[1] if nxt else None,
                        stopped_below=[float(r["phi"]) for r in stopped if float(r["phi"]) < top_phi - 1e-9]))
    return out


EDGE_NEAR = 0.005  # a seed's record is shown when it stopped, or flowed within this of the curve's top flowing φ


def edge_rows(row: dict) -> list[dict]:
    """The seeds of :func:`seed_edges` a report shows for ``row``: none where its χ maximum is bracketed and
    every seed there flowed; else each seed that did not flow somewhere or whose highest flowing φ lies within
    EDGE_NEAR of the curve's highest (a seed run only on the flank has no edge yet)."""
    edges = row.get("seed_edges") or []
    if math.isfinite(row.get("phi_c", math.nan)) and not row.get("mixed"):
        return []
    tops = [e["top_phi"] for e in edges if e["top_phi"] is not None]
    top = max(tops) if tops else -math.inf
    return [e for e in edges if e["next_phi"] is not None or e["stopped_below"]
            or (e["top_phi"] is not None and e["top_phi"] >= top - EDGE_NEAR - 1e-9)]


def _incomplete(rows, q: str = "phi_c") -> list[str]:
    """The curves among ``rows`` whose ``q`` does not meet the issue's per-curve requirements yet
    (:func:`completeness`: φ_c ≥ 5 points near the maximum and ≥ 2 seeds at the three nearest; φ_J^μ ≥ MIN_FAR
    Maron-Pierce points with φ_J − φ ≥ 0.02; the gap both; a row without the flags counts as complete): a verdict
    resting on them is provisional."""
    flags = {"phi_c": ("complete",), "phi_j": ("complete_phi_j",), "gap": ("complete", "complete_phi_j")}[q]
    return sorted({f"{r['sizes']} σ = {r['sigma']:g} k_n = {r['kn']:g}" for r in rows
                   if not all(r.get(k, True) for k in flags)})


def _by_condition(rows, sigma, kn):
    return {r["sizes"]: r for r in rows if r["sigma"] == sigma and r["kn"] == kn}


def _trend(rows: list[dict], q: str) -> dict:
    """Non-monotonic with a minimum? Supported: the lowest value's α is interior and it lies below the
    lowest-α and the highest-α values by more than SIGNIFICANT combined errors each. Contradicted, the
    SIGNIFICANT-error complement of that (not its mirror image: a W shape whose dip stays above the low end
    reads contradicted): the lowest value is at an end and lies below every interior value and the other end
    by more than SIGNIFICANT combined errors each (a flat bottom, the end tied with an interior α, does not exclude an
    interior minimum: not resolved)."""
    pts = sorted((r for r in rows if math.isfinite(r[q])), key=lambda r: r["alpha"])
    if len(pts) < 3:
        cut = [r for r in rows if not math.isfinite(r[q]) and r.get("jammed_next") is not None]
        why = f"{len(pts)} α with {q} (3 needed for a minimum)"
        open_ = [r for r in rows if not math.isfinite(r[q]) and r.get("jammed_next") is None]
        if q == "phi_c" and cut and not open_ and len(rows) >= 3:  # no more points can bracket the rest
            return dict(verdict="not testable: shear jamming cuts the χ rise", n_alpha=len(pts),
                        why=why + f"; the rise is cut by jamming at {len(cut)} of {len(rows)} α")
        return dict(verdict="not testable yet", n_alpha=len(pts), why=why)
    k = int(np.argmin([r[q] for r in pts]))
    z_lo = (pts[0][q] - pts[k][q]) / math.hypot(pts[0][q + "_err"], pts[k][q + "_err"]) if k > 0 else 0.0
    z_hi = (pts[-1][q] - pts[k][q]) / math.hypot(pts[-1][q + "_err"], pts[k][q + "_err"]) if k < len(pts) - 1 else 0.0
    interior = 0 < k < len(pts) - 1
    # the interior α with the smallest z above the lowest end (the test of an end minimum)
    z_in = min(((r[q] - pts[k][q]) / math.hypot(r[q + "_err"], pts[k][q + "_err"]), r["alpha"])
               for r in pts[1:-1]) if not interior else None
    if interior and z_lo > SIGNIFICANT and z_hi > SIGNIFICANT:
        verdict = "supported"
    elif not interior and max(z_lo, z_hi) > SIGNIFICANT and z_in[0] > SIGNIFICANT:
        verdict = "contradicted"  # the lowest at an end, below every other α significantly
    else:
        verdict = "not resolved"
    why = (f"lowest {q} at α = {pts[k]['alpha']:.3f} ({'interior' if interior else 'an end'}); "
           f"ends above it by {z_lo:.1f} σ (left) and {z_hi:.1f} σ (right)")
    if z_in is not None:
        why += f"; the closest interior α ({z_in[1]:.3f}) {z_in[0]:.1f} σ above it"
    return dict(verdict=verdict, n_alpha=len(pts), alpha_min=pts[k]["alpha"], value_min=pts[k][q],
                z_left=z_lo, z_right=z_hi, z_interior=z_in[0] if z_in else None, incomplete=_incomplete(pts, q),
                why=why)


SMALL_ALPHA = 0.1  # claim (c)'s "except for very small α", our reading: the normal-0.108 row (α = 0.072) alone
#: claims (b), (c) and (e) as differences a − b of two conditions (σ, k_n): (a, b, the sign the paper wants
#: for φ_c, for φ_J^μ, whether α below SMALL_ALPHA is left out, whether φ_c's lower bounds join in)
COMPARISONS = {
    "b": (CONDITIONS[1], CONDITIONS[0], -1, +1, False, True),  # σ = 100 against 25 at k_n = 2000
    "c": (CONDITIONS[2], CONDITIONS[1], +1, +1, True, False),  # σ = 25 / k_n = 500 against σ = 100
    "e": (CONDITIONS[2], CONDITIONS[0], +1, +1, False, True),  # k_n = 500 against 2000 at σ = 25
}


def common_shift(values, errors) -> dict | None:
    """One value over the α (our reading, beside the per-α rule): the inverse-variance weighted mean of
    ``values`` with its error, and χ² / dof / p of the values about it — a small p says one number does not
    describe them (the error is then not scaled: the p says so). ``None`` for fewer than two values."""
    v, e = np.asarray(values, float), np.asarray(errors, float)
    if v.size < 2:
        return None
    w = 1 / e**2
    mean = float(np.sum(w * v) / np.sum(w))
    chi2 = float(np.sum(w * (v - mean) ** 2))
    return dict(mean=mean, err=float(1 / math.sqrt(np.sum(w))), chi2=chi2, dof=int(v.size - 1),
                p_value=float(stats.chi2.sf(chi2, v.size - 1)))


def _signs(pairs: list[tuple], want: int, skip_small: bool = False) -> dict:
    """Each (α, difference, error): the claim wants sign ``want`` at every α (those below SMALL_ALPHA excepted
    if asked: a fixed set, not whichever α happens to be the smallest measured)."""
    pairs = sorted(p for p in pairs if not (skip_small and p[0] < SMALL_ALPHA))
    if not pairs:
        return dict(verdict="not testable yet", differences=[], why="no α with both conditions")
    z = [(a, d, e, d / e if e > 0 else math.nan) for a, d, e in pairs]
    against = [t for t in z if want * t[3] < -SIGNIFICANT]
    for_ = [t for t in z if want * t[3] > SIGNIFICANT]
    if against:
        verdict = "contradicted"  # one counterexample suffices against "at every α"
    elif len(for_) < len(z):
        verdict = "not resolved"
    else:
        verdict = "supported" if len(z) >= MIN_ALPHA else f"consistent at {len(z)} α ({MIN_ALPHA} needed)"
    why = "; ".join(f"α = {a:.3f}: {d:+.4f} ± {e:.4f} ({s:+.1f} σ)" for a, d, e, s in z)
    common = common_shift([t[1] for t in z], [t[2] for t in z])
    if common is not None:
        why += (f"; our reading, one shift over the {len(z)} α: {common['mean']:+.4f} ± {common['err']:.4f} "
                f"({common['mean'] / common['err']:+.1f} σ; χ² = {common['chi2']:.1f} on {common['dof']} dof, "
                f"p = {common['p_value']:.2f})")
    return dict(verdict=verdict, differences=[dict(alpha=a, diff=d, err=e, z=s) for a, d, e, s in z],
                common_shift=common, why=why)


def _diffs(rows_a: dict, rows_b: dict, q: str) -> tuple[list[tuple], list[dict]]:
    """(α, a − b, error) where both conditions have ``q``, and the curves they come from."""
    out, used = [], []
    for sizes in sorted(set(rows_a) & set(rows_b)):
        a, b = rows_a[sizes], rows_b[sizes]
        if math.isfinite(a[q]) and math.isfinite(b[q]):
            out.append((a["alpha"], a[q] - b[q], math.hypot(a[q + "_err"], b[q + "_err"])))
            used += [a, b]
    return out, used


def _bounds(rows_a: dict, rows_b: dict, want: int) -> list[dict]:
    """φ_c of a curve that is not bracketed but has a lower bound (``phi_c_low`` from :func:`completeness`:
    its largest χ at its highest flowing φ, as in the σ = 25 / k_n = 2000 rows that shear jamming cuts)
    against the other condition's φ_c at the same α: a − b > 0 is shown when bound_a − φ_c,b > SIGNIFICANT × err_b, a − b < 0 when φ_c,a + SIGNIFICANT
    × err_a < bound_b; otherwise the bound decides nothing (``z`` = (bound − the other φ_c) / the other's
    error). A one-sided statement: it can only support a claim that wants the bounded side higher
    and only contradict one that wants it lower. The assumption: χ is unimodal in φ on the flowing branch."""
    out = []
    for sizes in sorted(set(rows_a) & set(rows_b)):
        a, b = rows_a[sizes], rows_b[sizes]
        la, lb = a.get("phi_c_low"), b.get("phi_c_low")
        if not math.isfinite(a["phi_c"]) and la is not None and math.isfinite(b["phi_c"]):
            z, side = (la - b["phi_c"]) / b["phi_c_err"], +1  # a > la: shows a − b > 0 when z > SIGNIFICANT
        elif not math.isfinite(b["phi_c"]) and lb is not None and math.isfinite(a["phi_c"]):
            z, side = (lb - a["phi_c"]) / a["phi_c_err"], -1  # b > lb: shows a − b < 0 when z > SIGNIFICANT
        else:
            continue
        shown = side if z > SIGNIFICANT else 0
        r = a if side > 0 else b
        out.append(dict(alpha=a["alpha"], bounded=f"σ = {r['sigma']:g}, k_n = {r['kn']:g}", bound=r["phi_c_low"],
                        other=b["phi_c"] if side > 0 else a["phi_c"],
                        other_err=b["phi_c_err"] if side > 0 else a["phi_c_err"], z=z,
                        decides="for" if shown == want else ("against" if shown else None)))
    return sorted(out, key=lambda d: d["alpha"])


def _with_bounds(v: dict, a: dict, b: dict, want: int) -> dict:
    """A φ_c verdict of :func:`_signs` with the bounds of :func:`_bounds` joined in (one against the claim
    contradicts it, one for it counts as a supported α; undecided bounds alone leave it not testable)."""
    bd = _bounds(a, b, want)
    if not bd:
        return v
    diffs = v.get("differences", [])
    n_alpha = len(diffs) + len(bd)
    n_for = sum(want * d["z"] > SIGNIFICANT for d in diffs) + sum(d["decides"] == "for" for d in bd)
    if v["verdict"] == "contradicted" or any(d["decides"] == "against" for d in bd):
        verdict = "contradicted"
    elif n_for == n_alpha:
        verdict = "supported" if n_alpha >= MIN_ALPHA else f"consistent at {n_alpha} α ({MIN_ALPHA} needed)"
    elif diffs or n_for:
        verdict = "not resolved"
    else:  # only bounds, none decisive: say why more points there will not help where jamming cuts the rise
        cut = all(r.get("jammed_next") is not None for r in (*a.values(), *b.values())
                  if not math.isfinite(r["phi_c"]) and r.get("phi_c_low") is not None)
        verdict = ("not testable: " + ("shear jamming cuts the χ rise" if cut else "the χ rise is not bracketed")
                   + ", and no bound decides")
    why = ("bounds where the χ rise is not bracketed (φ_c above the highest flowing φ whose χ lies 2 errors "
           "below the largest, if χ is unimodal): " + "; ".join(f"α = {d['alpha']:.3f}: φ_c({d['bounded']}) > {d['bound']:.4f} against {d['other']:.4f} "
                                     f"± {d['other_err']:.4f} ({d['z']:+.1f} σ, {d['decides'] or 'undecided'})"
                                     for d in bd))
    return {**v, "verdict": verdict, "bounds": bd, "why": (v["why"] + "; " if diffs else "") + why}


def claims(rows: list[dict]) -> dict:
    """The verdicts on the paper's claims (a)-(e), each with the numbers behind it. Where a curve's φ_c is
    not bracketed but bounded below (:func:`_bounds`), (b) and (e) for φ_c use the bound at its α: one
    against the claim contradicts it, one for it counts as a supported α."""
    c25, c100, c500 = (_by_condition(rows, s, k) for s, k in CONDITIONS)
    out = {"a": {}}
    for (s, k), cond in zip(CONDITIONS, (c25, c100, c500)):
        for q in ("phi_c", "phi_j"):
            out["a"][f"{q}|sigma={s:g}|kn={k:g}"] = _trend(list(cond.values()), q)
    def signs(a, b, q, want, skip_small=False):
        pairs, used = _diffs(a, b, q)
        if skip_small:
            used = [r for r in used if r["alpha"] >= SMALL_ALPHA]
        return {**_signs(pairs, want, skip_small), "incomplete": _incomplete(used, q)}

    by_condition = dict(zip(CONDITIONS, (c25, c100, c500)))
    highs = sorted({h for r in rows for h in (r.get("mp_windows") or {})})
    for name, (a, b, want_c, want_j, small, bounds) in COMPARISONS.items():
        ra, rb = by_condition[a], by_condition[b]
        v_c = signs(ra, rb, "phi_c", want_c, small)
        out[name] = {"phi_c": _with_bounds(v_c, ra, rb, want_c) if bounds else v_c,
                     "phi_j": signs(ra, rb, "phi_j", want_j, small)}
        if not highs:
            continue
        win = {}
        for h in highs:  # φ_J^μ again with both conditions fitted over the common window [WINDOW_LOW, h]
            wr = _window_rows(rows, h)
            pairs, _ = _diffs(_by_condition(wr, *a), _by_condition(wr, *b), "phi_j")
            v = _signs(pairs, want_j, small)
            win[h] = dict(verdict=v["verdict"], differences=v["differences"], why=v["why"])
        out[name]["phi_j"]["windows"] = win
        # a window too narrow for any α to have a fit in both conditions says nothing either way
        out[name]["phi_j"]["window_robust"] = all(w["verdict"] == out[name]["phi_j"]["verdict"] for w in win.values()
                                                  if not w["verdict"].startswith("not testable"))
    gaps = sorted((r["alpha"], r["gap"], r["gap_err"]) for r in c100.values() if math.isfinite(r["gap"]))
    if len(gaps) < 2:
        out["d"] = dict(verdict="not testable yet", why=f"{len(gaps)} α with both φ_c and φ_J^μ at σ = 100")
    else:
        a, g, e = (np.array(v) for v in zip(*gaps))
        cs = common_shift(g, e)
        mean, chi2, p = cs["mean"], cs["chi2"], cs["p_value"]
        phic = np.array([r["phi_c"] for r in c100.values() if math.isfinite(r["gap"])])
        spread_c = float(np.ptp(phic))
        verdict = "contradicted" if p < 0.05 else ("supported" if len(g) >= MIN_ALPHA else
                                                    f"consistent at {len(g)} α ({MIN_ALPHA} needed)")
        out["d"] = dict(verdict=verdict, mean_gap=mean,
                        incomplete=_incomplete([r for r in c100.values() if math.isfinite(r["gap"])], "gap"),
                        mean_gap_err=cs["err"], chi2=chi2, dof=len(g) - 1, p_value=p,
                        gap_range=float(np.ptp(g)), phi_c_range=spread_c,
                        why=f"φ_J^μ − φ_c = {', '.join(f'{x:.4f} ± {y:.4f} (α {z:.3f})' for z, x, y in gaps)}; "
                            f"constant: χ² = {chi2:.2f} on {len(g) - 1} dof, p = {p:.2f}"
                            + ("" if len(g) >= 3 else " (two α: a test of equality, not of a trend)"))
    return out


def window_mark(v: dict) -> str:
    """The mark of a φ_J^μ verdict that changes when both conditions are fitted over a common φ window
    (:func:`claims`' ``windows``; a window where nothing is testable is left out)."""
    if "windows" not in v or v.get("window_robust"):
        return ""
    other = sorted({w["verdict"] for w in v["windows"].values() if not w["verdict"].startswith("not testable")}
                   - {v["verdict"]})
    return f" (window-sensitive: {' / '.join(other)} in a common window, below)"


def load(results: Path) -> tuple[list[dict], dict]:
    import json

    fits = json.loads((Path(results) / "fits.json").read_text())
    rows = curve_rows(fits)
    points = _points(Path(results) / "points.csv")  # read once for every curve
    for r in rows:
        r.update(completeness(points, r))
        r["mp_windows"] = window_fits(points, r)
    return rows, claims(rows)
