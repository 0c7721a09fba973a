"""Low-φ sanity check: steady η_r at φ = 0.5 with and without contacts (lubrication + repulsion only).

    python scripts/low_phi_sanity.py [--out out/lowphi]
"""

from pathlib import Path

import jaxsusp  # noqa: F401
from jaxsusp import Scene, run


def main():
    from jaxsusp.config import scene_flags, script_parser
    ap = script_parser(__doc__, scene_flags(n=200, phi=0.5))
    ap.add_argument("--out", default="out/lowphi")
    args = ap.parse_args()
    Path(args.out).mkdir(parents=True, exist_ok=True)
    for label, kw in (("frictional (default)", {}), ("lubrication + repulsion only (contacts=False)", dict(contacts=False))):
        sc = Scene(n=args.n, phi=args.phi, sigma=100.0, seed=0, **kw)
        r = run(sc, 1.0, Path(args.out) / f"{'kn0' if kw else 'full'}.h5", transient=0.5, progress=False)
        print(f"{label}: eta_r = {r.eta_r:.3f} ± {r.eta_r_err:.3f}, steps/strain {r.steps_per_strain:.0f}, "
              f"{r.seconds:.0f} s", flush=True)


if __name__ == "__main__":
    from jaxsusp.config import script_main

    raise SystemExit(script_main(main))
