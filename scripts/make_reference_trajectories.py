"""Reference trajectories for refactors (issue 29): short runs of four force-model settings on both engines,
written with today's code to ``tests/data/reference_trajectories.npz``; ``tests/test_reference_trajectories.py``
compares the current code against them (≤ 1e-10 relative). Regenerate only when the physics is meant to change,
and say so in the commit.

    python scripts/make_reference_trajectories.py [--out tests/data/reference_trajectories.npz]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from _reference import ENGINES, SETTINGS, trajectory  # noqa: E402  (the runs the test recomputes)

from jaxsusp.config import script_parser  # noqa: E402


def main(argv=None):
    a = script_parser(__doc__, [("--out", dict(default=str(ROOT / "tests" / "data" / "reference_trajectories.npz")))]
                      ).parse_args(argv)
    arrays = {}
    for setting in SETTINGS:
        for engine in ENGINES:
            for k, v in trajectory(setting, engine).items():
                arrays[f"{setting}/{engine}/{k}"] = v
            print(f"# {setting} / {engine}: {arrays[f'{setting}/{engine}/strain'].size} steps", flush=True)
    np.savez_compressed(a.out, **arrays)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    from jaxsusp.config import script_main

    raise SystemExit(script_main(main))
