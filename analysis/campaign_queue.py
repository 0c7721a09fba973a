"""A campaign queue: campaign configs run one after the other in a written order.

A queue file (TOML) holds ``[[run]]`` tables, each a campaign config (``config``, relative to the queue file)
and optionally ``only`` / ``skip`` as ``scripts/rigidity_campaign.py run`` takes them:

    [[run]]
    config = "fig10_wide_sigma25.toml"
    only = "normal-0.48"

    [[run]]
    config = "fig10_sigma25_edge.toml"

``scripts/rigidity_campaign.py queue QUEUE.toml`` runs it; one process per core on the same queue share its
points (each point's claim, :mod:`analysis.campaign_driver`), so the order is the priority of the whole
campaign, committed where the next working session finds it rather than in a shell script beside the run
files.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

from jaxsusp import run
from jaxsusp.config import load_toml

from . import campaign_driver as driver

QUEUE_KEYS = ("config", "only", "skip")


def queue_entries(queue: dict, base) -> list[tuple[dict, str, list[str], str]]:
    """A queue file's ``[[run]]`` entries as (campaign config, only, skip, the config's path), each config read
    and expanded now, so that a typo anywhere stops the queue before its first point rather than hours in.
    ``config`` is a path relative to ``base`` (the queue file's folder); ``only`` a string, ``skip`` a string
    or a list of them (as ``run``'s options)."""
    runs = queue.get("run")
    extra = sorted(set(queue) - {"run"})
    if extra or not isinstance(runs, list) or not runs or not all(isinstance(r, dict) for r in runs):
        raise ValueError("a queue file holds [[run]] tables only (each: config, and optionally only, skip)"
                         + (f"; got {', '.join(extra)}" if extra else ""))
    out = []
    for i, r in enumerate(runs, 1):
        bad = sorted(set(r) - set(QUEUE_KEYS))
        if bad:
            raise ValueError(f"[[run]] entry {i}: unknown field {bad[0]!r} (allowed: {', '.join(QUEUE_KEYS)})")
        if not isinstance(r.get("config"), str):
            raise ValueError(f"[[run]] entry {i}: config must be the path of a campaign config, got "
                             f"{r.get('config')!r}")
        only, skip = r.get("only", ""), r.get("skip", [])
        skip = [skip] if isinstance(skip, str) else skip
        if not isinstance(only, str) or not isinstance(skip, list) or not all(isinstance(k, str) for k in skip):
            raise ValueError(f"[[run]] entry {i}: only must be a string and skip a string or a list of strings")
        path = Path(base) / r["config"]
        if not path.is_file():
            raise ValueError(f"[[run]] entry {i}: config {r['config']!r}: no such file ({path})")
        cfg = load_toml(path)
        try:
            driver.expand(cfg)
        except ValueError as e:
            raise ValueError(f"[[run]] entry {i} ({r['config']}): {e}") from None
        out.append((cfg, only, skip, str(path)))
    return out


def run_queue(queue: dict, base, root, *, commit_each: bool = False, max_hours: float = 0.0,
              end_by: float | None = None, simulate: Callable = run) -> None:
    """Run a queue file's entries (:func:`queue_entries`) one after the other with
    :func:`analysis.campaign_driver.run_points`, the time limits over the whole queue. Several processes on
    one queue (one per core) share its points, as on one config: the order is the campaign's priority,
    written down where a new session finds it. A ``skip_above_jam`` point whose lower point another process is
    running waits at the end of the whole queue (:func:`analysis.campaign_driver.run_deferred`), so the
    entries after its own run meanwhile."""
    entries = queue_entries(queue, base)
    t_end = time.time() + 3600.0 * max_hours if max_hours else None
    deferred: list = []
    for cfg, only, skip, path in entries:
        if driver.out_of_time(t_end, end_by):
            return
        print(f"# queue: {path}" + (f" --only {only}" if only else "") + "".join(f" --skip {k}" for k in skip),
              flush=True)
        left = max(t_end - time.time(), 1.0) / 3600.0 if t_end is not None else 0.0  # 0: no limit
        driver.run_points(cfg, root, only=only, skip=skip, commit_each=commit_each, max_hours=left, end_by=end_by,
                          simulate=simulate, deferred=deferred)
    if deferred:
        print(f"# queue: the {len(deferred)} deferred point(s)", flush=True)
        driver.run_deferred(deferred, t_end=t_end, end_by=end_by, simulate=simulate, commit_each=commit_each)


def list_queue(queue: dict, base, root) -> list[str]:
    """``list`` for a queue file: each entry's points (:func:`analysis.campaign_driver.point_lines`) under a
    line naming the entry, in the queue's order; a point two entries share is counted at its first; a last
    line totals what remains over the whole queue."""
    lines, todo, hours, unknown, seen = [], 0, 0.0, 0, {}
    for i, (cfg, only, skip, path) in enumerate(queue_entries(queue, base), 1):
        lines.append(f"# entry {i}: {Path(path).name}" + (f" --only {only}" if only else "")
                     + "".join(f" --skip {k}" for k in skip))
        got, n, h, u = driver.point_lines(cfg, root, only=only, skip=skip, seen=seen, where=f"entry {i}")
        lines += got
        todo, hours, unknown = todo + n, hours + h, unknown + u
    return lines + [driver.total_line(todo, hours, unknown)]
