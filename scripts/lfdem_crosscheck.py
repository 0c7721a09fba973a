"""Cross-validation of jaxsusp's contact network against LF-DEM's reference runs (N = 500, σ = 100).

    python scripts/lfdem_crosscheck.py run [--strain-078 4] [--strain-080 8] [--setting fast]
    python scripts/lfdem_crosscheck.py report            # table + figure from the run files and ../shared
    python scripts/lfdem_crosscheck.py labels            # how LF-DEM's written labels go wrong (../shared only)

The scenes are ``../shared/reference/lfdem_n500/phi0.78`` and ``phi0.80`` (331 × 1.0 + 169 × 1.4,
μ = 0.5, k_n = 2000, k_t = 0.9 k_n, δ = 1e-3, λ = 0.05). jaxsusp runs each scene twice: from its own
random packing and from LF-DEM's initial configuration (``D2N500VF*.dat``, same radii in the same order).
Run files go to ``~/jaxsusp-runs/lfdem_xval`` (resumable). ``report`` writes
``results/lfdem_xval/summary.json``, ``table.md`` and ``cone_histogram.png``: sliding fraction, frictional
Z, the histogram of |F_t| / (μ F_n) below the cone, f_rig (boundary rule and all rigid particles), the
f_rig that LF-DEM-style labels give, and η_r, each with its τ_int error; LF-DEM both as written and with
the force-based classifier (:func:`analysis.lfdem.classify_contacts`).
"""

from __future__ import annotations

import glob
import json
import math
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
SHARED = ROOT.parent / "shared" / "reference" / "lfdem_n500"
RUNS = Path(os.path.expanduser("~/jaxsusp-runs/lfdem_xval"))
OUT = ROOT / "results" / "lfdem_xval"
SETTINGS = {"default": dict(disp_max=1e-3, cg_rtol=1e-8), "fast": dict(disp_max=2e-3, cg_rtol=1e-4)}
TRANSIENT = 1.0


def lfdem_initial(phi: str):
    """Radii (file order), positions (N, 2) in [0, L) and the box of LF-DEM's initial configuration."""
    path = glob.glob(str(SHARED / f"phi{phi}" / "D2N500VF*.dat"))[0]
    with open(path) as f:
        f.readline()
        head = f.readline().lstrip("#").split()
    lx, lz = float(head[3]), float(head[5])
    a = np.loadtxt(path, comments="#")
    return a[:, 3], np.mod(a[:, [0, 2]], [lx, lz]), lx, lz


def scene_for(phi: str, setting: str):
    from jaxsusp import Scene

    radii, _, lx, lz = lfdem_initial(phi)
    phi_exact = float(np.pi * np.sum(radii**2) / (lx * lz))
    return Scene(n=radii.size, phi=phi_exact, sizes=None, radii=tuple(radii.tolist()), sigma=100.0, kn=2000.0,
                 mu=0.5, kt_ratio=0.9, seed=1, **SETTINGS[setting])


def run_name(phi, start, setting):
    return f"phi{phi}_{start}_{setting}"


def cmd_run(args):
    import jaxsusp  # noqa: F401
    from jaxsusp import run

    RUNS.mkdir(parents=True, exist_ok=True)
    for phi, strain in (("0.78", args.strain_078), ("0.80", args.strain_080)):
        for start in ("lfdem", "own"):
            sc = scene_for(phi, args.setting)
            _, pos, lx, lz = lfdem_initial(phi)
            initial = (pos, lx, lz) if start == "lfdem" else None
            path = RUNS / f"{run_name(phi, start, args.setting)}.h5"
            res = run(sc, strain, path, snapshot_interval=0.02, chunk=50, transient=TRANSIENT, initial=initial,
                      progress=False)
            print(f"{path.name}: strain {res.strain:.2f}, eta_r {res.eta_r:.0f} ± {res.eta_r_err:.0f}, "
                  f"{res.steps_per_strain:.0f} steps/strain, {res.seconds:.0f} s", flush=True)


def _err(x):
    from analysis.correlated import autocorrelation_time

    x = np.asarray(x, float)
    return float(np.mean(x)), float(autocorrelation_time(x).err_mean) if x.size > 2 else float("nan")


def _network_stats(n, pairs_states, ratios):
    """Per-snapshot sliding fraction, Z, f_rig (boundary, all), f_rig with LF-DEM-style labels."""
    from analysis.points import LFDEM_RELABEL, relabel_states
    from analysis.snapshots import analyze_contacts, contacts_from_states

    rows = []
    for k, (pairs, st) in enumerate(pairs_states):
        r = analyze_contacts(n, contacts_from_states(pairs, st))
        rl = analyze_contacts(n, contacts_from_states(pairs, relabel_states(st, LFDEM_RELABEL, np.random.default_rng(k))))
        rows.append(((st == 1).sum() / max(len(st), 1), 2.0 * len(st) / n, r.f_rig, r.f_rig_all, rl.f_rig))
    a = np.asarray(rows)
    names = ("sliding_fraction", "z", "f_rig", "f_rig_incl", "f_rig_lfdem_labels")
    out = {k: _err(a[:, c]) for c, k in enumerate(names)}
    out["n_snapshots"] = len(rows)
    # ratios above 1 are the files' rounding of on-cone contacts (≤ 2e-4): they belong to the last bin
    h, edges = np.histogram(np.minimum(np.concatenate(ratios), 1.0 - 1e-12), bins=50, range=(0.0, 1.0))
    out["cone_histogram"] = (h / max(h.sum(), 1)).tolist()
    out["cone_edges"] = edges.tolist()
    return out


def lfdem_stats(phi: str, states: str):
    from analysis import lfdem

    d = SHARED / f"phi{phi}"
    pars = lfdem.read_par(glob.glob(str(d / "par_*"))[0])
    ints = lfdem.read_int(glob.glob(str(d / "int_*"))[0])
    ps, ratios = [], []
    for p, c in zip(pars, ints):
        if p.strain < TRANSIENT - 1e-9:
            continue
        ps.append(lfdem.snapshot_contacts(c, p, kn=2000.0, states=states))
        ft = lfdem.spring_tangential_force(c, p)
        fric = np.isfinite(ft)
        a = 0.5 * (p.radii[c.pairs[fric, 0]] + p.radii[c.pairs[fric, 1]])
        ratios.append(np.abs(ft[fric]) / (0.5 * 2000.0 * a**2 * (-c.gap[fric])))
    out = _network_stats(len(pars[0].radii), ps, ratios)
    summ = json.loads((d / "summary.json").read_text())
    out["eta_r"] = (summ["eta_r"], summ["eta_r_se"])
    out["strain"] = [TRANSIENT, float(pars[-1].strain)]
    return out


def jaxsusp_stats(path: Path):
    from analysis.points import steady_eta
    from analysis.trajectory import iter_snapshots

    ps, ratios, n, last = [], [], None, None
    for s in iter_snapshots(path, min_strain=TRANSIENT):
        n = s.radii.shape[0]
        ps.append((s.pairs, s.states))
        ratios.append(np.abs(s.f_t) / np.where(s.f_n > 0, 0.5 * s.f_n, np.inf))
        last = s.strain
    if n is None:
        return None
    out = _network_stats(n, ps, ratios)
    eta, err, sps = steady_eta(path, TRANSIENT)
    out["eta_r"] = (eta, err)
    out["steps_per_strain"] = sps
    out["strain"] = [TRANSIENT, last]
    return out


def cmd_report(args):
    OUT.mkdir(parents=True, exist_ok=True)
    summary = {}
    for phi in ("0.78", "0.80"):
        summary[f"phi{phi}"] = {
            "lfdem_as_written": lfdem_stats(phi, "raw"),
            "lfdem_classified": lfdem_stats(phi, "forces"),
        }
        for f in sorted(RUNS.glob(f"phi{phi}_*.h5")):
            st = jaxsusp_stats(f)
            if st is not None:
                summary[f"phi{phi}"][f"jaxsusp_{f.stem.split('_', 1)[1]}"] = st
    (OUT / "summary.json").write_text(json.dumps(summary, indent=1))
    lines = ["| φ | source | strain | snapshots | sliding fraction | Z (frictional) | f_rig (boundary) | f_rig (all) | "
             "f_rig, LF-DEM-style labels | η_r |", "|---|---|---|---|---|---|---|---|---|---|"]
    for key, block in summary.items():
        for src, s in block.items():
            def pm(v, d=3):
                return f"{v[0]:.{d}f} ± {v[1]:.{d}f}"
            lines.append(f"| {key[3:]} | {src} | {s['strain'][0]:.0f}-{s['strain'][1]:.1f} | {s['n_snapshots']} | "
                         f"{pm(s['sliding_fraction'])} | {pm(s['z'], 2)} | {pm(s['f_rig'])} | {pm(s['f_rig_incl'])} | "
                         f"{pm(s['f_rig_lfdem_labels'])} | {s['eta_r'][0]:.0f} ± {s['eta_r'][1]:.0f} |")
    (OUT / "table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
    for ax, (key, block) in zip(axes, summary.items()):
        for src, s in block.items():
            if src == "lfdem_as_written":
                continue
            e = np.asarray(s["cone_edges"])
            ax.step(0.5 * (e[1:] + e[:-1]), s["cone_histogram"], where="mid", label=src)
        ax.set_yscale("log")
        ax.set_xlabel(r"$|F_t^{spring}| / (\mu F_n^{spring})$")
        ax.set_title(f"φ = {key[3:]}, N = 500, σ = 100")
    axes[0].set_ylabel("fraction of frictional contacts")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(OUT / "cone_histogram.png", dpi=120)
    print(f"wrote {OUT}/summary.json, table.md, cone_histogram.png")


def mislabel_stats(phi: str, n_boot: int = 2000, seed: int = 0) -> dict:
    """How LF-DEM's written state column mislabels the contacts that slide by the forces (classifier): the
    fraction of cone-sliding contacts written as non-sliding, overall, per pair type (small-small, small-large,
    large-large) and per quartile of F_n, each with a bootstrap error over snapshots; and whether being
    mislabelled persists: the phi coefficient between consecutive snapshots for pairs cone-sliding in both."""
    from analysis import lfdem

    d = SHARED / f"phi{phi}"
    pars = lfdem.read_par(glob.glob(str(d / "par_*"))[0])
    ints = lfdem.read_int(glob.glob(str(d / "int_*"))[0])
    per_snap, prev = [], None
    persist = []  # (mislabelled before, mislabelled now) for pairs cone-sliding in both snapshots
    for p, c in zip(pars, ints):
        if p.strain < TRANSIENT - 1e-9:
            continue
        forces = lfdem.classify_contacts(c, p, kn=2000.0, states="forces")
        slide = forces == 1
        wrong = slide & (c.state == 2)  # cone-sliding, written non-sliding
        a = p.radii[c.pairs]
        kind = (a > 1.2).sum(axis=1)  # 0 small-small, 1 small-large, 2 large-large (radii 1.0 and 1.4)
        abar = a.mean(axis=1)
        f_n = 2000.0 * abar**2 * np.maximum(-c.gap, 0.0)
        per_snap.append(dict(slide=slide, wrong=wrong, kind=kind, f_n=f_n))
        key = {tuple(sorted(map(int, ij))): w for ij, s_, w in zip(c.pairs, slide, wrong) if s_}
        if prev is not None:
            persist.extend((prev[k], key[k]) for k in key.keys() & prev.keys())
        prev = key
    # F_n quartiles over all cone-sliding contacts of the window
    fn_all = np.concatenate([s["f_n"][s["slide"]] for s in per_snap])
    edges = np.quantile(fn_all, [0.25, 0.5, 0.75])

    def groups(s):
        q = np.searchsorted(edges, s["f_n"])
        out = {"all": s["slide"]}
        for k, name in enumerate(("small-small", "small-large", "large-large")):
            out[name] = s["slide"] & (s["kind"] == k)
        for k in range(4):
            out[f"F_n quartile {k + 1}"] = s["slide"] & (q == k)
        return out

    counts = {}
    for s in per_snap:
        for name, m in groups(s).items():
            counts.setdefault(name, []).append((int(np.sum(s["wrong"] & m)), int(np.sum(m))))
    rng = np.random.default_rng(seed)
    out = {"phi": float(phi), "snapshots": len(per_snap), "strain": [TRANSIENT, float(pars[-1].strain)]}
    for name, c in counts.items():
        c = np.asarray(c, dtype=float)
        frac = c[:, 0].sum() / c[:, 1].sum()
        idx = rng.integers(0, len(c), size=(n_boot, len(c)))
        boot = c[idx, 0].sum(axis=1) / np.maximum(c[idx, 1].sum(axis=1), 1)
        out[name] = {"fraction": float(frac), "err": float(boot.std(ddof=1)), "contacts": int(c[:, 1].sum())}
    x = np.asarray(persist, dtype=float)
    r = float(np.corrcoef(x[:, 0], x[:, 1])[0, 1]) if len(x) > 2 else float("nan")
    out["persistence"] = {"pairs": int(len(x)), "phi_coefficient": r, "err": float(1.0 / math.sqrt(max(len(x), 1)))}
    return out


def cmd_labels(args):
    OUT.mkdir(parents=True, exist_ok=True)
    res = {f"phi{phi}": mislabel_stats(phi) for phi in ("0.78", "0.80")}
    (OUT / "labels.json").write_text(json.dumps(res, indent=1))
    names = [k for k in res["phi0.78"] if isinstance(res["phi0.78"][k], dict) and "fraction" in res["phi0.78"][k]]
    lines = ["| group | " + " | ".join(f"φ = {v['phi']:.2f}: mislabelled fraction (contacts)" for v in res.values()) + " |",
             "|---|" + "---|" * len(res)]
    for name in names:
        lines.append(f"| {name} | " + " | ".join(f"{v[name]['fraction']:.3f} ± {v[name]['err']:.3f} ({v[name]['contacts']})"
                                                for v in res.values()) + " |")
    lines.append("| persistence: phi coefficient between consecutive snapshots (pairs) | " + " | ".join(
        f"{v['persistence']['phi_coefficient']:+.3f} ± {v['persistence']['err']:.3f} ({v['persistence']['pairs']})"
        for v in res.values()) + " |")
    (OUT / "labels.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"wrote {OUT}/labels.json, labels.md")


def main(argv=None):
    from jaxsusp.config import command_parser

    ap = command_parser(__doc__, {
        "run": [("--strain-078", {"type": float, "default": 4.0}), ("--strain-080", {"type": float, "default": 8.0}),
                ("--setting", {"default": "fast", "choices": sorted(SETTINGS)})],
        "report": [],
        "labels": [],
    })  # fmt: skip
    args = ap.parse_args(argv)
    {"run": cmd_run, "report": cmd_report, "labels": cmd_labels}[args.command](args)


if __name__ == "__main__":
    from jaxsusp.config import script_main

    raise SystemExit(script_main(main))
