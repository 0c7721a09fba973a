"""A rigidity campaign: run its points one after the other, analyse each, commit the compact results.

    python scripts/rigidity_campaign.py run CAMPAIGN.toml [--only SUBSTR] [--skip SUBSTR ...] [--commit] [--max-hours H] [--end-by TIME]
    python scripts/rigidity_campaign.py queue QUEUE.toml [--commit] [--max-hours H] [--end-by TIME]  # configs in a written order
    python scripts/rigidity_campaign.py analyse CAMPAIGN.toml      # re-analyse every finished run file
    python scripts/rigidity_campaign.py list CAMPAIGN.toml         # the points, their files, committed status, and the estimated CPU-h of what remains
    python scripts/rigidity_campaign.py list QUEUE.toml            # the same for a queue file, entry by entry
    python scripts/rigidity_campaign.py backfill CAMPAIGN.toml [--commit]  # pairs/ and xi2 sums of older points

Run files (HDF5 with checkpoints) live outside the work tree, in ``[campaign] runs`` (default
``~/jaxsusp-runs/<name>``); a rerun resumes every point from its checkpoint, and extending
``strain`` in the config extends the finished points. Where the run files are gone (a new machine), a
rerun skips the points that points.csv already holds to the configured strain (or as jammed) and
re-creates the rest from the config. Each finished point writes
``results/<name>/series/<member>.csv``, its rigid-pair histogram ``results/<name>/pairs/<member>.csv``
(for g(r) and the paper's ξ) and its row of ``results/<name>/points.csv`` (columns:
docs/conventions.md, "Campaign data") and, with ``--commit``, commits just those files. A point that
shear-jams is recorded with ``outcome = jammed`` and the campaign goes on. For a one-core run:
``taskset -c 0 env XLA_FLAGS="--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1" python ...``.
``--end-by TIME`` (``HH:MM``, the next such time, or ``YYYY-MM-DDTHH:MM``; local time) starts a point only if
its estimated cost (as ``list`` estimates it) fits before then, else goes on down the queue, and stops once
the time has passed: for a campaign that must stop at a known time. ``queue QUEUE.toml`` runs several
configs in the order a queue file gives (``[[run]]`` tables of ``config``, ``only``, ``skip``:
``analysis.campaign_queue``; e.g. ``examples/queue_fig10_sigma25.toml``), the time limits over the whole
queue; one process per core on one queue share it.

Config: ``[campaign]`` (name, runs, strain, transient, snapshot_interval, checkpoint_interval,
chunk, and ``velocity = true`` for C_vy and rigid / non-rigid speeds per point), ``[scene]`` (base Scene fields; ``radius_scale = "rms"`` takes a = √⟨a²⟩ of the preset),
and ``[[points]]`` tables, each with lists ``sizes`` and ``phi`` (and optionally any other Scene
field as a list; ``strain`` its own strain; ``skip_above_jam = true`` to skip a point whose packing seed
jammed at a lower φ: docs/conventions.md, "Points above a jammed one"): points are run table by table,
φ-major, in the order given. The driver is
``analysis.campaign_driver`` (this script is its command line); the report is ``scripts/rigidity_report.py``.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import jaxsusp  # noqa: E402,F401  (float64)
from analysis import campaign_driver as driver, campaign_queue  # noqa: E402
from jaxsusp.config import command_parser, end_time, load_toml  # noqa: E402


def main(argv=None):
    ap = command_parser(__doc__, {
        "run": [("config", {}), ("--only", {"default": ""}),
                ("--skip", {"action": "append", "default": [], "help": "skip members whose name contains it"}),
                ("--commit", {"action": "store_true"}),
                ("--max-hours", {"type": float, "default": 0.0}),
                ("--end-by", {"type": end_time, "default": None, "metavar": "TIME",
                              "help": "start only points whose estimated cost fits before TIME (HH:MM or "
                                      "YYYY-MM-DDTHH:MM, local)"})],
        "queue": [("queue", {}), ("--commit", {"action": "store_true"}),
                  ("--max-hours", {"type": float, "default": 0.0}),
                  ("--end-by", {"type": end_time, "default": None, "metavar": "TIME",
                                "help": "start only points whose estimated cost fits before TIME"})],
        "analyse": [("config", {})],
        "backfill": [("config", {}), ("--commit", {"action": "store_true"})],
        "list": [("config", {"help": "a campaign config, or a queue file ([[run]] tables)"})],
    })  # fmt: skip
    args = ap.parse_args(argv)
    if args.command == "queue":
        campaign_queue.run_queue(load_toml(args.queue), Path(args.queue).resolve().parent, ROOT,
                                 commit_each=args.commit, max_hours=args.max_hours, end_by=args.end_by)
        return
    cfg = load_toml(args.config)
    if args.command == "list" and "run" in cfg:  # a queue file
        print("\n".join(campaign_queue.list_queue(cfg, Path(args.config).resolve().parent, ROOT)))
        return
    if args.command == "run":
        driver.run_points(cfg, ROOT, only=args.only, skip=args.skip, commit_each=args.commit,
                          max_hours=args.max_hours, end_by=args.end_by)
    elif args.command == "analyse":
        driver.analyse_points(cfg, ROOT)
    elif args.command == "backfill":
        driver.backfill_points(cfg, ROOT, commit_each=args.commit)
    else:
        print("\n".join(driver.list_points(cfg, ROOT)))


if __name__ == "__main__":
    from jaxsusp.config import script_main

    raise SystemExit(script_main(main))
