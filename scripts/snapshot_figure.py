"""A Fig. 1b-style snapshot of a run file: rigid clusters red, other frictional particles blue, rest grey.

    python scripts/snapshot_figure.py RUN.h5 OUT.png [--strain S] [--title TEXT]

Takes the snapshot closest to ``--strain`` (default: the last one) and runs the pebble game on it.
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from analysis.snapshots import analyze_snapshot, plot_snapshot  # noqa: E402
from analysis.trajectory import iter_snapshots  # noqa: E402
from jaxsusp.lees_edwards import Box  # noqa: E402


def main(argv=None):
    from jaxsusp.config import script_parser
    ap = script_parser(__doc__, [])
    ap.add_argument("run")
    ap.add_argument("out")
    ap.add_argument("--strain", type=float, default=None)
    ap.add_argument("--title", default=None)
    a = ap.parse_args(argv)
    snaps = list(iter_snapshots(a.run))
    s = snaps[-1] if a.strain is None else min(snaps, key=lambda x: abs(x.strain - a.strain))
    r = analyze_snapshot(s.positions, s.radii, s.box, s.pairs, s.states)
    title = a.title or f"strain {s.strain:.2f}: f_rig = {r.f_rig:.3f}"
    plot_snapshot(s.positions, s.radii, Box(*s.box), r, path=a.out, title=title)
    print(f"wrote {a.out} (strain {s.strain:.3f}, f_rig {r.f_rig:.3f}, largest cluster {r.largest_fraction:.3f})")


if __name__ == "__main__":
    from jaxsusp.config import script_main

    raise SystemExit(script_main(main))
