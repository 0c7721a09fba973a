"""Issue 28's jamming question: does a run our jam rule stops ever flow again, and how does the rule compare with
LF-DEM's? A point of a campaign config is run with the rule off (``jam_ratio = 0``) for a CPU budget, far past
where the rule would have stopped it; the rule is then replayed offline on the records, and what follows the
would-be jam (strain advanced, time, rate excursions, the apparent viscosity) is measured
(``analysis.jamming``).

    python scripts/jam_continuation.py run CONFIG --only MEMBER_SUBSTR [--cpu-minutes 30] [--step-rule lfdem] [--commit]
    python scripts/jam_continuation.py report [results/jamming]

``run`` simulates in a child process that is stopped when the budget is spent (the run file is only ever
replaced atomically, so stopping loses at most one checkpoint interval); a second ``run`` continues the same
file (``~/jaxsusp-runs/jamming/<member>.h5``). It then writes ``results/jamming/<member>.json`` (the rule's
replay and the after-jam statistics) and ``results/jamming/<member>.csv`` (per chunk of 50 steps: time,
strain, mean shear rate, η_r, contacts, largest overlap). ``report`` writes ``table.md`` and ``rate.png``.

Rates are in the internal unit, in which the solvent alone shears at γ̇ = σ (η₀ = 1/6π, stress σ/6π): the
apparent relative viscosity of a chunk is σ / γ̇.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

RUNS = Path(os.path.expanduser("~/jaxsusp-runs/jamming"))
CHUNK = 50  # steps between the runner's host checks (the chunks the rule is replayed on: analysis.jamming)
TARGET = 40.0  # a strain the jammed runs never reach: the budget ends them


def _scene(config: str, only: str, step_rule: str = "bounded"):
    from analysis import campaign_driver as driver
    from jaxsusp.config import load_toml

    cfg = load_toml(config)
    hits = [sc for sc in driver.expand(cfg) if only in driver.member_name(sc)]
    if len(hits) > 1:  # "normal-0.2_..." is also inside "bidisperse-normal-0.2_...": a prefix decides
        hits = [sc for sc in hits if driver.member_name(sc).startswith(only)]
    if len(hits) != 1:
        raise SystemExit(f"--only {only!r} matches {len(hits)} points of {config}; give a unique part of a name "
                         f"(scripts/rigidity_campaign.py list {config})")
    sc = hits[0]
    if sc.engine != "host":  # the fast CPU engine; the trajectory question does not depend on it
        sc = replace(sc, engine="host", solver="numba")
    name = driver.member_name(sc)
    if step_rule != "bounded":  # LF-DEM's step rule (Scene.step_rule): another trajectory, another file
        sc = replace(sc, step_rule=step_rule)
        name += f"_step{step_rule}"
    return sc, name


def _child(scene_json: str, h5: str):
    import warnings

    import jaxsusp  # noqa: F401
    from jaxsusp import Scene, run

    warnings.simplefilter("ignore")  # overlap excursions are recorded per step in the file
    run(Scene.from_json(scene_json), TARGET, h5, snapshot_interval=0.05, checkpoint_interval=60.0, chunk=CHUNK,
        jam_ratio=0.0, progress=False)


def analyse(h5: Path, sc, name: str, cpu_seconds: float) -> tuple[dict, dict]:
    from analysis.jamming import after_jam, chunk_series
    from analysis.trajectory import read_rheology

    rh = read_rheology(h5)
    out = {"member": name, "scene": json.loads(sc.to_json()), "steps": int(rh["strain"].size),
           "cpu_seconds": cpu_seconds, **after_jam(rh, float(sc.sigma), chunk=CHUNK)}
    return out, chunk_series(rh, float(sc.sigma), CHUNK)


def _write(name: str, out: dict, ch: dict, folder: Path):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{name}.json").write_text(json.dumps(out, indent=1) + "\n")
    keys = ["time", "strain", "rate", "eta_app", "n_contacts", "max_overlap", "dt"]
    stride = max(1, ch["time"].size // 4000)  # at most ~4000 rows a file
    with open(folder / f"{name}.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(keys)
        for k in range(0, ch["time"].size, stride):
            w.writerow([f"{ch[c][k]:.8g}" for c in keys])


def cmd_run(args):
    sc, name = _scene(args.config, args.only, args.step_rule)
    RUNS.mkdir(parents=True, exist_ok=True)
    h5 = RUNS / f"{name}.h5"
    cpu_file = RUNS / f"{name}.cpu.json"
    cpu = json.loads(cpu_file.read_text())["cpu_seconds"] if cpu_file.exists() else 0.0
    budget = 60.0 * args.cpu_minutes
    print(f"# {name}: rule off, {budget - cpu:.0f} CPU s left of {budget:.0f}", flush=True)
    if cpu < budget:
        child = subprocess.Popen([sys.executable, __file__, "_child", sc.to_json(), str(h5)])
        t_prev = 0.0
        while child.poll() is None:
            time.sleep(5.0)
            try:
                with open(f"/proc/{child.pid}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
                t_now = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
            except (FileNotFoundError, ProcessLookupError):
                break
            cpu += t_now - t_prev
            t_prev = t_now
            cpu_file.write_text(json.dumps({"cpu_seconds": cpu}))
            if cpu >= budget:
                child.send_signal(signal.SIGTERM)
                try:
                    child.wait(timeout=60)
                except subprocess.TimeoutExpired:
                    child.kill()
                break
    out, ch = analyse(h5, sc, name, cpu)
    folder = ROOT / "results" / "jamming"
    _write(name, out, ch, folder)
    print(json.dumps({k: out[k] for k in ("strain_end", "time_end", "rule", "after_jam") if k in out}, indent=1))
    if args.commit:  # the campaigns' commit: just this folder, retried while another git command holds the index
        from analysis.campaign_driver import commit

        commit({"root": ROOT, "results": folder}, f"#28: jam continuation {name}")


def cmd_report(args):
    folder = Path(args.folder) if args.folder else ROOT / "results" / "jamming"
    runs = [json.loads(p.read_text()) for p in sorted(folder.glob("*.json"))]
    lines = ["| point | rule would stop at strain (time) | reference rate | after: time × ref | after: strain | "
             "mean rate / ref | flowing chunks (> 1e-2 ref) | restarts | max rate / ref | CPU s |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in runs:
        rp, a = r["rule"], r.get("after_jam")
        if a is None:
            lines.append(f"| {r['member']} | never (to strain {r['strain_end']:.3f}) | {rp['ref_rate']:.3g} | – | – | "
                         f"– | – | – | – | {r['cpu_seconds']:.0f} |")
            continue
        lines.append(f"| {r['member']} | {rp['jam_strain']:.4f} ({rp['jam_time']:.3g}) | {rp['ref_rate']:.3g} | "
                     f"{a['time_in_ref_units']:.3g} | {a['strain']:.3g} | {a['mean_rate_over_ref']:.2g} | "
                     f"{a['flowing_chunks']} of {a['chunks']} | {a['flow_restarts']} | {a['max_rate_over_ref']:.2g} | "
                     f"{r['cpu_seconds']:.0f} |")
    table = "\n".join(lines) + "\n"
    (folder / "table.md").write_text(table)
    print(table)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for r in runs:
        with open(folder / f"{r['member']}.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        t = np.array([float(x["time"]) for x in rows])
        g = np.array([float(x["rate"]) for x in rows])
        ref = r["rule"]["ref_rate"]
        rule = r["scene"].get("step_rule", "bounded")
        ax.semilogy(t * ref, np.abs(g) / ref, lw=0.6,
                    label=f"{r['member'].split('_n')[0]}, φ = {r['scene']['phi']}, step rule {rule}")
        if r["rule"]["jam_step"] is not None:
            ax.axvline(r["rule"]["jam_time"] * ref, ls=":", color=ax.lines[-1].get_color())
    ax.axhline(1e-4, color="k", lw=0.5, ls="--")
    ax.set(xlabel="time × reference rate", ylabel="|γ̇| / reference rate (chunk means)",
           title="jam rule off (dotted: where it would stop; dashed: its ratio 1e-4)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(folder / "rate.png", dpi=120)
    return 0


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "_child":
        return _child(argv[1], argv[2])
    from jaxsusp.config import command_parser

    ap = command_parser(__doc__, {
        "run": [("config", {}), ("--only", {"required": True}), ("--cpu-minutes", {"type": float, "default": 30.0}),
                ("--step-rule", {"default": "bounded", "choices": ["bounded", "lfdem"],
                                 "help": "Scene.step_rule: 'lfdem' is LF-DEM's displacement rule without caps"}),
                ("--commit", {"action": "store_true"})],
        "report": [("folder", {"nargs": "?", "default": None})],
    })  # fmt: skip
    args = ap.parse_args(argv)
    return {"run": cmd_run, "report": cmd_report}[args.command](args)


if __name__ == "__main__":
    from jaxsusp.config import script_main

    raise SystemExit(script_main(main))
