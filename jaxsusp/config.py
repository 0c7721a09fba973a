"""Configuration files and the small command-line helper shared by the CLIs and scripts.

TOML schemas: docs/conventions.md ("Run configuration", "Sweep configuration"). This module is part
of the simulation layer and imports nothing from ``analysis``.
"""

from __future__ import annotations

import argparse
import datetime

__all__ = ["load_toml", "RUN_KEYS", "config_to_scene", "settings_table", "command_parser", "script_parser",
           "end_time", "scene_flags", "scene_kwargs", "one_line", "script_main"]


def load_toml(path) -> dict:
    """A TOML file as a dict (tomllib, or tomli on Python 3.10)."""
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib
    with open(path, "rb") as f:
        try:
            return tomllib.load(f)
        except tomllib.TOMLDecodeError as e:  # the file named: the parser's message has the line only
            raise ValueError(f"{path}: not valid TOML: {e}") from None


RUN_KEYS = {"strain", "out", "snapshot_interval", "checkpoint_interval", "transient", "chunk", "overlap_max"}


def config_to_scene(cfg: dict):
    """(Scene, run kwargs) from a parsed TOML config with tables [scene] and [run]."""
    import numpy as np

    from .scene import Scene

    unknown = set(cfg) - {"scene", "run"}
    if unknown:
        raise ValueError(f"unknown config tables {sorted(unknown)}; allowed: [scene], [run]")
    sc = dict(cfg.get("scene", {}))
    if "radii_file" in sc:
        radii = np.loadtxt(sc.pop("radii_file"), dtype=float).ravel()
        sc["radii"] = tuple(radii.tolist())
        sc.setdefault("n", radii.size)
        sc["sizes"] = None
    run_cfg = settings_table(cfg, "run", RUN_KEYS, "out/run.h5")
    return Scene.from_dict(sc), run_cfg


def settings_table(cfg: dict, name: str, allowed: set, default_out: str) -> dict:
    """The ``[name]`` table of a config: only ``allowed`` keys, ``strain`` required, ``out`` defaulted."""
    table = dict(cfg.get(name, {}))
    bad = set(table) - allowed
    if bad:
        raise ValueError(f"unknown [{name}] keys {sorted(bad)}; allowed: {sorted(allowed)}")
    if "strain" not in table:
        raise ValueError(f"[{name}] needs strain = <total strain>")
    table.setdefault("out", default_out)
    return table



def one_line(e: BaseException) -> str:
    """An error as the one line a user reads (a missing file by its name, an OS error with its file)."""
    if isinstance(e, FileNotFoundError) and e.filename:
        return f"{e.filename}: no such file or folder"
    if isinstance(e, OSError) and e.strerror and e.filename:
        return f"{e.filename}: {e.strerror}"
    return " ".join(str(e).split()) or type(e).__name__


def script_main(main, prog: str | None = None) -> int:
    """Run a script's ``main()`` as the ``jaxsusp`` command runs its own: every error a user can cause (bad
    input, a missing or foreign file, a failed or locked run) ends as one line ``<prog>: error: ...`` and exit
    status 2, an interrupt as one line and status 130; ``JAXSUSP_TRACEBACK=1`` shows the traceback instead.
    Use: ``raise SystemExit(script_main(main))``."""
    import os
    import sys
    from pathlib import Path

    from .lock import OutputLockedError
    from .runner import SimulationError

    prog = prog or Path(sys.argv[0]).name
    try:
        rc = main()
        return rc if isinstance(rc, int) else 0
    except (ValueError, OSError, SimulationError, OutputLockedError) as e:
        if os.environ.get("JAXSUSP_TRACEBACK"):
            raise
        print(f"{prog}: error: {one_line(e)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted (a run resumes from its last checkpoint when the command is rerun)", file=sys.stderr)
        return 130


def end_time(text: str, now: datetime.datetime | None = None) -> float:
    """A command line's end time (``--end-by``) as seconds since the epoch: ``HH:MM`` (the next such local
    time) or an ISO date and time (``YYYY-MM-DDTHH:MM``)."""
    now = now or datetime.datetime.now()
    try:
        if "T" in text:
            when = datetime.datetime.fromisoformat(text)
            if when.timestamp() <= now.timestamp():
                raise argparse.ArgumentTypeError(f"{text!r} has passed (it is {now:%Y-%m-%dT%H:%M} now)")
            return when.timestamp()
        t = datetime.datetime.strptime(text, "%H:%M").time()
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected HH:MM or YYYY-MM-DDTHH:MM, got {text!r}") from None
    when = datetime.datetime.combine(now.date(), t)
    return (when if when > now else when + datetime.timedelta(days=1)).timestamp()


def script_parser(doc: str | None, arguments: list) -> argparse.ArgumentParser:
    """An argparse parser without sub-commands: ``arguments`` as in :func:`command_parser`."""
    ap = argparse.ArgumentParser(description=(doc or "").strip().splitlines()[0] if doc else None,
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=doc)
    for flag, kw in arguments:
        ap.add_argument(flag, **kw)
    return ap


def command_parser(doc: str | None, commands: dict) -> argparse.ArgumentParser:
    """An argparse parser with one sub-command per key of ``commands``.

    ``commands``: name -> list of ``(flag_or_name, argparse kwargs)``; the chosen name is ``args.command``.
    The scripts use this instead of copies of argparse boilerplate."""
    ap = argparse.ArgumentParser(description=(doc or "").strip().splitlines()[0] if doc else None,
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=doc)
    sub = ap.add_subparsers(dest="command", required=True)
    for name, arguments in commands.items():
        p = sub.add_parser(name)
        for flag, kw in arguments:
            p.add_argument(flag, **kw)
    return ap


def scene_flags(*, many: tuple = (), **defaults) -> list:
    """Command-line flags for :class:`~jaxsusp.scene.Scene` fields, built from the fields themselves: for each
    ``name=default`` a ``--name`` (underscores as dashes) with the field's type (int, float, str; a bool as
    ``--name`` / ``--no-name``), the ``choices`` of a ``Literal`` field and a help naming the field. Names in
    ``many`` take several values (``nargs="+"``: a sweep over that field; the default then a list). Pass the
    result (plus any flags of the script's own) to :func:`script_parser` or a :func:`command_parser` entry;
    :func:`scene_kwargs` reads the values back. An unknown name is an error naming the Scene's fields."""
    import dataclasses
    import typing

    from .scene import Scene

    fields = {f.name: f for f in dataclasses.fields(Scene)}
    hints = typing.get_type_hints(Scene)
    out = []
    for name, default in defaults.items():
        if name not in fields:
            raise ValueError(f"scene_flags: {name!r} is not a Scene field; fields: {sorted(fields)}")
        hint = hints[name]
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        kw: dict = {"default": default, "help": f"Scene.{name} (default {default!r})"}
        if typing.get_origin(hint) is typing.Literal:
            kw["choices"] = list(typing.get_args(hint))
        elif hint is bool:
            kw["action"] = argparse.BooleanOptionalAction
        else:
            base = hint if isinstance(hint, type) else next((a for a in args if isinstance(a, type)), str)
            kw["type"] = base if base in (int, float, str) else str
        if name in many:
            kw["nargs"] = "+"
        out.append((f"--{name.replace('_', '-')}", kw))
    return out


def scene_kwargs(args, *names) -> dict:
    """``{name: args.<name>}`` for the Scene fields a parser built with :func:`scene_flags` holds (``names``:
    which; default every Scene field present on ``args``), ready for ``Scene(**...)``."""
    import dataclasses

    from .scene import Scene

    wanted = names or [f.name for f in dataclasses.fields(Scene)]
    return {n: getattr(args, n) for n in wanted if hasattr(args, n)}
