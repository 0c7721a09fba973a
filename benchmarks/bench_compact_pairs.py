"""Would a compacted list of interacting pairs pay? 50 R_FU products over the full pair slots against the
same products over the non-zero blocks gathered into 75 % of the slots, and the cost of that gathering
(N = 1000, 3584 slots, 2400 non-zero blocks: the proportions of the campaign's steady state).

    taskset -c 1 env XLA_FLAGS="--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1" \
        python benchmarks/bench_compact_pairs.py
"""
import time, numpy as np, jax, jax.numpy as jnp
from jaxsusp.config import script_parser
script_parser(__doc__, []).parse_args()
jax.config.update("jax_enable_x64", True)
from jaxsusp.resistance import ResistanceOperator
rng = np.random.default_rng(0)
N, P = 1000, 3584
active = 2400
i = np.sort(rng.integers(0, N, P)); j = rng.integers(0, N, P)
blocks = rng.standard_normal((P, 6, 6)); blocks[active:] = 0
perm = rng.permutation(P); blocks = blocks[perm]
op = ResistanceOperator(jnp.asarray(blocks), jnp.asarray(i), jnp.asarray(j), jnp.ones((N, 3)))
u = jnp.asarray(rng.standard_normal((N, 3)))
C = 2688  # 0.75 P
@jax.jit
def compact(op):
    act = jnp.any(op.blocks != 0, axis=(1, 2))
    idx = jnp.nonzero(act, size=C, fill_value=P)[0]
    ok = idx < P
    idx = jnp.minimum(idx, P - 1)
    b = jnp.where(ok[:, None, None], op.blocks[idx], 0.0)
    return ResistanceOperator(b, op.i[idx], op.j[idx], op.drag), jnp.sum(act)
mv = jax.jit(lambda o, u: o.matvec(u))
def loop(o):
    def body(k, x): return o.matvec(x) * 1e-3 + u
    return jax.lax.fori_loop(0, 50, body, u)
L = jax.jit(loop)
opc, na = compact(op)
print("active", int(na), "err", float(jnp.max(jnp.abs(mv(op, u) - mv(opc, u)))))
def t(f, *a, n=30):
    f(*a).block_until_ready() if not isinstance(f(*a), tuple) else None
    ts = []
    for _ in range(n):
        t0 = time.perf_counter(); r = f(*a); jax.block_until_ready(r); ts.append(time.perf_counter() - t0)
    return np.median(ts) * 1e3
for rep in range(2):
    print(f"50 matvecs full {t(L, op):.2f} ms, compacted {t(L, opc):.2f} ms, compaction {t(compact, op):.3f} ms")
