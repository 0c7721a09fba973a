"""Issue 28's LF-DEM reference for the widest Table II row (normal-0.48, α = 0.32, size ratio 11): the initial
configuration LF-DEM starts from, and the analysis of its output (η_r, Z, overlaps in three normalisations, f_rig).

    python scripts/lfdem_wide.py init OUT.dat          # LF-DEM's text initial configuration of the jaxsusp scene
    python scripts/lfdem_wide.py analyse [RUNDIR]      # -> results/lfdem_wide/summary.json

The recipe (build, parameters, command) is ``examples/lfdem_wide/README.md``. The scene is
``scripts/wide_overlap.py``'s seed 3 (N = 500, φ = 0.78, σ = 100, radii 0.158-1.743 in a = rms radius), so the
two codes start from the same packing. LF-DEM reads ``lx ly lz vf`` from the header and one ``x y z a`` row per
particle (any radii; it recomputes φ): jaxsusp's (x, y) is LF-DEM's (x, z), Ly = 0. The analysis reads LF-DEM's
``data_`` (η_r = viscosity, the contact numbers, "min gap" = min over pairs of 2r/(a_i + a_j) − 2 = −h/ā), and per
``int_`` snapshot every written contact's overlap h (from the gap column, cross-checked against the ``par_``
positions) over the smaller radius, the reduced radius and absolute, and f_rig with the force-based classifier
(:func:`analysis.lfdem.classify_contacts`; LF-DEM's written labels mislabel sliding contacts) and with the
written labels. Errors: 8 blocks over the steady window (strain ≥ 1).
"""

from __future__ import annotations

import glob
import json
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from analysis import lfdem  # noqa: E402
from analysis.lfdem import eight_block_mean  # noqa: E402
from analysis.overlaps import snapshot_overlaps  # noqa: E402
from analysis.snapshots import analyze_contacts, contacts_from_states  # noqa: E402
from jaxsusp import Box, Scene  # noqa: E402
from jaxsusp.config import script_parser  # noqa: E402
from jaxsusp.runner import initial_state  # noqa: E402
from jaxsusp.sizes import preset  # noqa: E402

def wide_scene():
    r = np.asarray(preset("normal-0.48", 500, seed=3), float)
    rs = float(1 / np.sqrt(np.mean(r ** 2)))
    return Scene(n=500, phi=0.78, sigma=100, kn=2000, mu=0.5, kt_ratio=0.9, sizes="normal-0.48",
                 radius_scale=rs, seed=3, disp_max=2e-3, cg_rtol=1e-4)


def write_init(path, pos, rad, lx, lz) -> float:
    """LF-DEM's 2D text configuration (header ``np1 np2 vf lx ly lz vf1 vf2 disp``; np1 = N, np2 = 0)."""
    n = len(rad)
    phi = float(np.pi * np.sum(rad**2) / (lx * lz))
    pos = np.array(pos, float)
    pos[:, 0] %= lx
    pos[:, 1] %= lz
    with open(path, "w") as f:
        f.write("# np1 np2 vf lx ly lz vf1 vf2 disp\n")
        f.write(f"# {n} 0 {phi:.15g} {lx:.15g} 0 {lz:.15g} {phi:.15g} 0 0\n")
        for (x, z), a in zip(pos, rad):
            f.write(f"{x:.15g} 0 {z:.15g} {a:.15g}\n")
    return phi


KN, MU, DELTA = 2000.0, 0.5, 1e-3


def exact_radii(rundir):
    f = sorted(glob.glob(os.path.join(rundir, "D2N*.dat")))[0]
    return np.loadtxt(f, comments="#")[:, 3]


def h_from_positions(par, pairs, radii):
    """Overlap a_i + a_j − r from the par_ positions (jaxsusp frame, Lees-Edwards nearest image)."""
    box = Box(par.lx, par.ly, par.shear_disp / par.ly)
    return snapshot_overlaps(par.positions, radii, box, pairs).h


def overlap_metrics(h, ai, aj):
    amin = np.minimum(ai, aj)
    ared = ai * aj / (ai + aj)
    out = {}
    for name, v in (("h_over_amin", h / amin), ("h_over_ared", h / ared), ("h", h)):
        k = int(np.argmax(v))
        out[name] = dict(max=float(v[k]), radii=[float(ai[k]), float(aj[k])], h=float(h[k]))
    return out


def analyse(rundir, transient: float = 1.0) -> dict:
    g = lambda p: sorted(glob.glob(os.path.join(rundir, p)))[0]  # noqa: E731
    data_f, par_f, int_f = g("data_*.dat"), g("par_*.dat"), g("int_*.dat")
    radii = exact_radii(rundir)

    d = lfdem.read_data(data_f)
    keys = list(d)
    col = lambda s: d[[k for k in keys if k.startswith(s)][0]]  # noqa: E731  (first column named s...)
    strain = d["strain"]
    s_max = float(strain.max())
    tr = transient if s_max >= 2 * transient else s_max / 2  # else: second half of what was reached
    m = strain >= tr - 1e-9
    res = dict(strain_reached=s_max, steady_window=[float(tr), s_max], n_data_outputs=int(m.sum()))
    res["eta_r"] = eight_block_mean(d["viscosity"][m])
    res["Z"] = eight_block_mean(col("contact number")[m])
    res["Z_frictional"] = eight_block_mean(col("frictional contact number")[m])
    mg = col("min gap")
    res["min_gap_data"] = dict(min_steady=float(mg[m].min()), strain_at_min=float(strain[m][np.argmin(mg[m])]),
                               mean_steady=float(mg[m].mean()), min_all=float(mg.min()),
                               note="reduced gap 2r/(a_i+a_j)-2 = -h/abar (abar=(a_i+a_j)/2); pair not written")
    dtk = [k for k in keys if k.startswith("dt")]
    if dtk:
        dt = d[dtk[0]][m]
        res["mean_dt_steady"] = float(dt.mean())

    pars, ints = lfdem.read_par(par_f), lfdem.read_int(int_f)
    assert len(pars) == len(ints)
    snaps = []
    all_ratio_state3 = []
    bins = [1.0, 2.0, 4.0, 7.0, 12.0]  # pair size ratio a_max/a_min
    by_ratio = {i: dict(xi=[], h_amin=[]) for i in range(len(bins) - 1)}
    for p, c in zip(pars, ints):
        assert abs(p.strain - c.strain) < 1e-9
        cont = c.state >= 1
        pr = c.pairs[cont]
        ai, aj = radii[pr[:, 0]], radii[pr[:, 1]]
        abar = 0.5 * (ai + aj)
        h_gap = -c.gap[cont] * abar
        h_pos = h_from_positions(p, pr, radii)
        row = dict(strain=float(p.strain), n_contacts=int(cont.sum()))
        if p.strain >= tr - 1e-9 and cont.any():
            ratio = np.maximum(ai, aj) / np.minimum(ai, aj)
            b = np.clip(np.searchsorted(bins, ratio) - 1, 0, len(bins) - 2)
            for i in by_ratio:
                by_ratio[i]["xi"].append(h_gap[b == i] / abar[b == i])
                by_ratio[i]["h_amin"].append(h_gap[b == i] / np.minimum(ai, aj)[b == i])
        if cont.any():
            row["overlap_gapcol"] = overlap_metrics(h_gap, ai, aj)
            row["overlap_positions"] = overlap_metrics(h_pos, ai, aj)
            row["max_abs_h_gap_minus_pos"] = float(np.max(np.abs(h_gap - h_pos)))
            row["mean_h_over_amin"] = float(np.mean(h_gap / np.minimum(ai, aj)))
        for lab in ("forces", "raw"):
            st = lfdem.classify_contacts(c, p, kn=KN, mu=MU, delta=DELTA, states=lab)
            keep = st > 0
            r = analyze_contacts(p.radii.size, contacts_from_states(c.pairs[keep], st[keep]))
            nf = int(keep.sum())
            row[lab] = dict(f_rig=float(r.f_rig), f_rig_all=float(r.f_rig_all), z_frictional=float(r.z_frictional),
                            sliding_fraction=float((st[keep] == lfdem.SLIDING).sum() / max(nf, 1)), n_frictional=nf)
        # classifier check: LF-DEM's state-3 contacts should all be on the cone
        s3 = c.state == 3
        if s3.any():
            ft = lfdem.spring_tangential_force(c, p, delta=DELTA)[s3]
            pr3 = c.pairs[s3]
            ab3 = 0.5 * (p.radii[pr3[:, 0]] + p.radii[pr3[:, 1]])
            all_ratio_state3.append(np.abs(ft) / (MU * KN * ab3 ** 2 * (-c.gap[s3])))
        snaps.append(row)

    steady = [s for s in snaps if s["strain"] >= tr - 1e-9 and "overlap_gapcol" in s]
    res["n_int_snapshots_steady"] = len(steady)
    ov = {}
    for src in ("overlap_gapcol", "overlap_positions"):
        ov[src] = {}
        for name in ("h_over_amin", "h_over_ared", "h"):
            vals = np.array([s[src][name]["max"] for s in steady])
            k = int(np.argmax(vals))
            ov[src][name] = dict(max_over_steady=float(vals[k]), strain=steady[k]["strain"],
                                 worst_pair_radii=steady[k][src][name]["radii"], worst_pair_h=steady[k][src][name]["h"],
                                 mean_of_snapshot_max=float(vals.mean()))
    res["overlaps"] = ov
    res["by_pair_size_ratio"] = {}
    for i, v in by_ratio.items():
        xi, ha = np.concatenate(v["xi"]), np.concatenate(v["h_amin"])
        res["by_pair_size_ratio"][f"{bins[i]:g}-{bins[i + 1]:g}"] = dict(
            contacts_per_snapshot=float(xi.size / len(steady)),
            xi_mean=float(xi.mean()) if xi.size else None, xi_max=float(xi.max()) if xi.size else None,
            h_over_amin_mean=float(ha.mean()) if ha.size else None, h_over_amin_max=float(ha.max()) if ha.size else None,
            frac_h_over_amin_gt_0p3=float(np.mean(ha > 0.3)) if ha.size else None)
    res["max_abs_h_gap_minus_pos"] = float(max(s["max_abs_h_gap_minus_pos"] for s in steady))
    res["mean_h_over_amin_steady"] = float(np.mean([s["mean_h_over_amin"] for s in steady]))
    for lab in ("forces", "raw"):
        res[f"rigidity_{lab}"] = {k: eight_block_mean([s[lab][k] for s in steady])
                                  for k in ("f_rig", "f_rig_all", "z_frictional", "sliding_fraction")}
    if all_ratio_state3:
        r3 = np.concatenate(all_ratio_state3)
        res["classifier_check_state3_on_cone_fraction"] = float(np.mean(np.abs(1 - r3) < 1e-3))
        res["classifier_check_state3_ratio_quantiles"] = np.quantile(r3, [0.01, 0.5, 0.99]).tolist()
    res["per_snapshot"] = [{k: v for k, v in s.items() if k in ("strain", "n_contacts", "mean_h_over_amin")}
                           | {"h_over_amin": s.get("overlap_gapcol", {}).get("h_over_amin", {}).get("max"),
                              "f_rig": s["forces"]["f_rig"], "f_rig_written": s["raw"]["f_rig"]} for s in snaps]
    return res




def main(argv=None):
    ap = script_parser(__doc__, [])
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("init")
    p.add_argument("out")
    p = sub.add_parser("analyse")
    p.add_argument("rundir", nargs="?", default=os.path.expanduser("~/jaxsusp-runs/lfdem_wide"))
    p.add_argument("--transient", type=float, default=1.0)
    p.add_argument("--out", default=str(ROOT / "results" / "lfdem_wide" / "summary.json"))
    a = ap.parse_args(argv)
    if a.command == "init":
        state = initial_state(wide_scene())[0]
        rad = np.asarray(state.radii, float)
        phi = write_init(a.out, np.asarray(state.positions, float), rad, float(state.box.lx), float(state.box.ly))
        print(f"wrote {a.out}: N = {rad.size}, phi = {phi:.6f}, radii {rad.min():.4g}-{rad.max():.4g}")
        return
    res = analyse(a.rundir, a.transient)
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(res, indent=1) + "\n")
    print(json.dumps({k: v for k, v in res.items() if k not in ("per_snapshot", "by_pair_size_ratio")}, indent=1))


if __name__ == "__main__":
    from jaxsusp.config import script_main

    raise SystemExit(script_main(main))
