"""End-to-end fault drill (issue 15): SIGKILL a run and a sweep at random moments, resume, compare bitwise.

    python scripts/fault_drill.py run [--kills 5] [--seed 0] [--work DIR] [--out results/stability/faults.json]

Run drill: a child process runs ``jaxsusp.run`` (N = 40, φ = 0.74, σ = 100, checkpoint every chunk); it is
SIGKILLed ``--kills`` times, each time at a random moment 0-2 s after its file has grown again (so past
start-up and compilation, anywhere in the chunk/checkpoint cycle, often inside a checkpoint write),
restarted after each kill, and finally run to the end. Sweep drill: the same with the ``jaxsusp sweep`` CLI
on three members (two ensembles). Each drill then compares every per-step rheology dataset and the final
checkpoint with an uninterrupted reference: they must be bitwise equal; every file must have stayed
readable after every kill (checked each time). Writes a JSON summary (one entry per kill: delay, rows in
the file after the kill, readable) and prints a table for docs/stability.md.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import h5py
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENE = dict(n=40, phi=0.74, sigma=100.0, sizes="bidisperse-normal-0.2", seed=3)
STRAIN = 0.15


def _env():
    env = {k: v for k, v in os.environ.items() if k != "JAX_ENABLE_X64"}
    env.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")
    return env


def _rows(path: Path):
    """Rows of a run file, or None when it cannot be read (must never happen after a kill)."""
    if not path.exists():
        return 0
    try:
        with h5py.File(path, "r") as f:
            return int(f["rheology/strain"].shape[0]) if "rheology/strain" in f else 0
    except OSError:
        return None


def _same(a: Path, b: Path) -> bool:
    with h5py.File(a, "r") as fa, h5py.File(b, "r") as fb:
        for name in fa["rheology"]:
            if not np.array_equal(fa["rheology"][name][()], fb["rheology"][name][()]):
                return False
        return all(np.array_equal(fa["checkpoint"][k][()], fb["checkpoint"][k][()]) for k in fa["checkpoint"])


def _drill(cmd, files, kills, rng):
    """Start ``cmd`` up to ``kills`` times; each time wait until the file(s) have grown (start-up and
    compilation are over and checkpoints are being written, one per chunk), then SIGKILL it after a further
    random 0-2 s: the moment falls anywhere in the chunk/checkpoint cycle, often inside a write. Then let it
    finish."""
    log = []
    for _ in range(kills):
        before = sum(r or 0 for r in (_rows(f) for f in files()))
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        while proc.poll() is None and sum(r or 0 for r in (_rows(f) for f in files())) <= before:
            time.sleep(0.05)
        extra = rng.uniform(0.0, 2.0)
        try:
            proc.wait(timeout=extra)
            finished = True
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGKILL)
            proc.wait()
            finished = False
        rows = {f.name: _rows(f) for f in files()}
        log.append({"delay_s": round(time.perf_counter() - t0, 2), "after_growth_s": round(extra, 2),
                    "killed": not finished, "rows_before": before, "rows": rows,
                    "readable": all(r is not None for r in rows.values())})
        if finished:
            break
    subprocess.run(cmd, env=_env(), check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return log


def run_drill(work: Path, kills: int, rng) -> dict:
    work.mkdir(parents=True, exist_ok=True)
    job = work / "job.py"
    job.write_text(textwrap.dedent("""
        import sys
        import warnings
        import jaxsusp
        from jaxsusp import Scene, run
        warnings.simplefilter("ignore")
        run(Scene(**{scene!r}), {strain}, sys.argv[1], chunk=20, checkpoint_interval=0.0, snapshot_interval=0.01)
    """).format(scene=SCENE, strain=STRAIN))
    killed, ref = work / "killed.h5", work / "ref.h5"
    for p in (killed, ref):
        p.unlink(missing_ok=True)
    log = _drill([sys.executable, str(job), str(killed)], lambda: [killed], kills, rng)
    subprocess.run([sys.executable, str(job), str(ref)], env=_env(), check=True)
    return {"kills": log, "bitwise_equal": _same(killed, ref)}


def sweep_drill(work: Path, kills: int, rng) -> dict:
    work.mkdir(parents=True, exist_ok=True)
    text = textwrap.dedent("""
        [sweep]
        strain = {strain}
        ensemble_size = 2
        strategy = "vmap"
        chunk = 20
        checkpoint_interval = 0.0
        snapshot_interval = 0.01
        out = "{{out}}"
        [scene]
        n = 40
        sigma = 100.0
        sizes = "bidisperse-normal-0.2"
        seed = 3
        [grid]
        phi = [0.72, 0.74, 0.76]
    """).format(strain=STRAIN)
    dirs = {}
    for name in ("killed", "ref"):
        d = work / name
        if d.exists():
            for f in d.iterdir():
                f.unlink()
        dirs[name] = d
        (work / f"{name}.toml").write_text(text.replace("{out}", str(d)))
    cmd = [sys.executable, "-m", "jaxsusp", "sweep", str(work / "killed.toml"), "--quiet"]
    log = _drill(cmd, lambda: sorted(dirs["killed"].glob("*.h5")), kills, rng)
    subprocess.run([sys.executable, "-m", "jaxsusp", "sweep", str(work / "ref.toml"), "--quiet"], env=_env(), check=True)
    names = sorted(p.name for p in dirs["ref"].glob("*.h5"))
    same = names == sorted(p.name for p in dirs["killed"].glob("*.h5")) and all(
        _same(dirs["killed"] / n, dirs["ref"] / n) for n in names)
    idx = json.loads((dirs["killed"] / "index.json").read_text())
    return {"kills": log, "bitwise_equal": bool(same), "members": len(idx["members"]),
            "statuses": sorted({m["status"] for m in idx["members"]})}


def main(argv=None):
    from jaxsusp.config import command_parser

    ap = command_parser(__doc__, {"run": [("--kills", {"type": int, "default": 5}),
                                          ("--seed", {"type": int, "default": 0}),
                                          ("--work", {"default": "~/jaxsusp-runs/fault_drill"}),
                                          ("--out", {"default": str(ROOT / "results" / "stability" / "faults.json")})]})
    args = ap.parse_args(argv)
    rng = random.Random(args.seed)
    work = Path(args.work).expanduser()
    t0 = time.perf_counter()
    res = {"run": run_drill(work / "run", args.kills, rng), "sweep": sweep_drill(work / "sweep", args.kills, rng),
           "kills_requested": args.kills, "seed": args.seed}
    res["seconds"] = round(time.perf_counter() - t0, 1)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(res, indent=1))
    print("| drill | kill | s after start (after the file grew) | killed | rows before → after (per file) | readable |")
    print("|---|---|---|---|---|---|")
    for drill in ("run", "sweep"):
        for k, e in enumerate(res[drill]["kills"], 1):
            rows = ", ".join(str(v) for v in e["rows"].values()) or "–"
            print(f"| {drill} | {k} | {e['delay_s']} ({e['after_growth_s']}) | {e['killed']} | {e['rows_before']} → "
                  f"{rows} | {e['readable']} |")
    print(f"\nbitwise equal to the uninterrupted reference: run {res['run']['bitwise_equal']}, "
          f"sweep {res['sweep']['bitwise_equal']} ({res['sweep']['members']} members, {res['sweep']['statuses']}); "
          f"{res['seconds']} s")


if __name__ == "__main__":
    from jaxsusp.config import script_main

    raise SystemExit(script_main(main))
