"""The k largest Lyapunov exponents (per unit strain) of a steady sheared suspension, from a run file.

    python scripts/lyapunov_study.py RUN.h5 [--k 8] [--strain 0.4] [--every 20] [--skip 0.2]
                                     [--start last] [--out results/derivatives]

From the run's last steady snapshot (or the one nearest ``--start`` strain) the state is rebuilt
(:func:`jaxsusp.tangent.window_start`) and ``k`` tangent directions are carried over ``--strain`` of the
run's steady strain per step, re-orthonormalised every ``--every`` steps (:func:`jaxsusp.lyapunov.
lyapunov_spectrum`, the JAX engine in float64 whatever engine wrote the file). Errors: the blocking error
of the per-interval rates (``analysis.correlated.block_average``; ``converged`` says whether the blocking
found an uncorrelated level — where it did not, the error is a lower bound). Writes
``lyapunov_<run>_k<k>.json`` (the exponents, errors, the running estimates and the count of exponents more
than two errors above zero: the unstable directions a shadowing estimator must carry, a lower bound when all
k are positive).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from jaxsusp.config import script_parser  # noqa: E402

ARGS = [
    ("run", dict(help="a run file (jaxsusp.run) with steady snapshots")),
    ("--k", dict(type=int, default=8, help="tangent directions (exponents)")),
    ("--strain", dict(type=float, default=0.4, help="strain to carry the tangents over")),
    ("--every", dict(type=int, default=20, help="steps between re-orthonormalisations")),
    ("--skip", dict(type=float, default=0.2, help="fraction of the intervals left out (alignment)")),
    ("--start", dict(default="last", help="strain of the start snapshot, or 'last'")),
    ("--seed", dict(type=int, default=0, help="seed of the random start directions")),
    ("--out", dict(default="results/derivatives", help="folder of the result JSON")),
]


def main(argv=None):
    a = script_parser(__doc__, ARGS).parse_args(argv)
    from analysis.correlated import block_average
    from jaxsusp import lyapunov
    from jaxsusp.tangent import read_steady

    run_file = read_steady(a.run)
    path, snaps = run_file.path, run_file.snap_strain
    i = len(snaps) - 1 if a.start == "last" else int(np.argmin(np.abs(snaps - float(a.start))))
    (start,) = run_file.starts([i])
    model, params = run_file.dynamics()
    per_step, scene = run_file.per_step, run_file.scene
    n_steps = max(a.every, int(round(a.strain / per_step / a.every)) * a.every)
    c0 = time.process_time()
    res = lyapunov.lyapunov_spectrum(model, params, start, a.k, n_steps, every=a.every, skip=a.skip, seed=a.seed)
    cpu = time.process_time() - c0
    kept_local, kept_strain = res.local[res.skip:], res.strain[res.skip:]
    rates = kept_local / kept_strain[:, None]
    errs, conv = [], []
    for j in range(a.k):
        b = block_average(rates[:, j])
        errs.append(b.err)
        conv.append(bool(b.converged))
    errs = np.asarray(errs)
    n_pos = int(np.sum(res.exponents - 2 * errs > 0))
    run = res.running()
    pick = np.unique(np.linspace(0, len(run) - 1, min(len(run), 40)).astype(int))
    out = dict(run=path.name, scene=json.loads(scene.to_json()), start_strain=float(snaps[i]), k=a.k,
               n_steps=res.n_steps, every=a.every, skip_intervals=res.skip, strain=float(res.strain.sum()),
               kept_strain=float(kept_strain.sum()), exponents=res.exponents.tolist(), errors=errs.tolist(),
               blocking_converged=conv, n_positive_2err=n_pos,
               running=dict(strain=np.cumsum(kept_strain)[pick].tolist(), exponents=run[pick].tolist()),
               compile_s=res.compile_s, run_s=res.run_s, cpu_s=cpu, seed=a.seed)
    name = f"lyapunov_{path.stem}_k{a.k}.json"
    Path(a.out).mkdir(parents=True, exist_ok=True)
    (Path(a.out) / name).write_text(json.dumps(out, indent=1) + "\n")
    print(f"# {path.name}, from strain {snaps[i]:.3f}: {res.n_steps} steps, strain {res.strain.sum():.3f} "
          f"({kept_strain.sum():.3f} kept), {cpu:.0f} CPU s")
    for j in range(a.k):
        print(f"  lambda_{j + 1} = {res.exponents[j]:8.3f} ± {errs[j]:.3f} per strain"
              f"{'' if conv[j] else '  (blocking not converged: a lower bound on the error)'}")
    print(f"# exponents more than two errors above zero: {n_pos} of {a.k}; wrote {Path(a.out) / name}")


if __name__ == "__main__":
    from jaxsusp.config import script_main

    raise SystemExit(script_main(main))
