"""Warm starts of the two CG solves: the previous step's solution (what the step does) against a linear
extrapolation from the two previous solutions, x0 = u_k + (dt_k/dt_(k-1)) (u_k - u_(k-1)).

    python benchmarks/bench_warm_start.py RUN.h5 CG_RTOL

Continues RUN.h5's checkpoint 80 steps with the scene's step and, every second step, repeats the two
solves from both starting points; prints iterations (U'_1, U'_0 for each start) and the totals.
"""
import sys, jax, jax.numpy as jnp, numpy as np
from pathlib import Path
from jaxsusp.config import script_parser
_args = script_parser(__doc__, [("run", {"help": "run file (HDF5) whose checkpoint is continued"}),
                                ("cg_rtol", {"type": float, "help": "CG relative tolerance"})]).parse_args()
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import load
from jaxsusp.dynamics import jitted_step
from jaxsusp.geometry import pair_geometry
from jaxsusp.contact import contact_forces
from jaxsusp.repulsion import repulsive_forces
from jaxsusp.resistance import resistance_operator, strain_forcing
from jaxsusp.linalg import cg
from jaxsusp.mobility import build_preconditioner
path, rtol = _args.run, _args.cg_rtol
scene, state, spec = load(path)
model, params = scene.dynamics(spec)
params = params._replace(cg_rtol=rtol)
fm, fp = model.force, params.force
n = state.positions.shape[0]
@jax.jit
def iters(s, x1a, x0a, x1b, x0b):
    geom = pair_geometry(s.positions, s.radii, s.box, s.nlist)
    b0 = contact_forces(fm, fp, geom, s.stretch, n).force + repulsive_forces(fm, fp, geom, n).force
    op = resistance_operator(fm, fp, geom, s.radii); b1 = strain_forcing(fm, fp, geom, n)
    pc = build_preconditioner(op, "block_jacobi")
    out = []
    for x1, x0 in ((x1a, x0a), (x1b, x0b)):
        _, i1 = cg(op.matvec, b1, x1, preconditioner=pc, rtol=rtol, maxiter=3000)
        _, i0 = cg(op.matvec, b0, x0, preconditioner=pc, rtol=rtol, maxiter=3000)
        out += [i1.iterations, i0.iterations]
    return jnp.stack(out)
step = jitted_step(model)
s = state
hist = []
tot = np.zeros(4)
for k in range(80):
    s_new, rec = step(s, params)
    hist.append((s.u_rate, s.u_0, float(rec.dt)))
    s = s_new
    if len(hist) >= 2 and k % 2 == 0:
        (u1a, u0a, dta), (u1b, u0b, dtb) = hist[-2], hist[-1]  # solutions at steps k-1, k; dt of step k
        # warm start for the state after step k: previous solution (s.u_rate) vs extrapolated
        r = dtb / dta
        x1 = s.u_rate + r * (s.u_rate - hist[-1][0]); x0 = s.u_0 + r * (s.u_0 - hist[-1][1])
        it = np.asarray(iters(s, s.u_rate, s.u_0, x1, x0)); tot += it
        if k % 10 == 0: print(k, it, flush=True)
print("total U1, U0 (previous) | (extrapolated):", tot)
