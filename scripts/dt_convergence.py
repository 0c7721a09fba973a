"""Steady η_r for the default and the halved displacement rule (time-step convergence).

    python scripts/dt_convergence.py [--n 200] [--phi 0.76] [--sigma 100] [--strain 2] [--out out/dt]
                                     [--disp-max 1e-3 5e-4] [--cg-rtol 1e-8]
"""

from pathlib import Path

import jaxsusp  # noqa: F401
from jaxsusp import Scene, run


def main():
    from jaxsusp.config import scene_flags, script_parser
    ap = script_parser(__doc__, scene_flags(n=200, phi=0.76, sigma=100.0, disp_max=[0.001, 0.0005], cg_rtol=1e-08, many=('disp_max',)))
    ap.add_argument("--strain", type=float, default=2.0)
    ap.add_argument("--out", default="out/dt")
    args = ap.parse_args()
    Path(args.out).mkdir(parents=True, exist_ok=True)
    for dm in args.disp_max:
        sc = Scene(n=args.n, phi=args.phi, sigma=args.sigma, disp_max=dm, cg_rtol=args.cg_rtol, seed=0)
        r = run(sc, args.strain, Path(args.out) / f"dt_{dm:g}_cg{args.cg_rtol:g}.h5", transient=args.strain / 2,
                progress=False)
        print(f"disp_max {dm:g}, cg_rtol {args.cg_rtol:g}: eta_r = {r.eta_r:.2f} ± {r.eta_r_err:.2f}, steps/strain {r.steps_per_strain:.0f}, "
              f"{r.seconds:.0f} s", flush=True)


if __name__ == "__main__":
    from jaxsusp.config import script_main

    raise SystemExit(script_main(main))
