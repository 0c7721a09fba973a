"""Configuration files and the small command-line helper shared by the CLIs and scripts.

TOML schemas: docs/conventions.md ("Run configuration", "Sweep configuration"). This module is part
of the simulation layer and imports nothing from ``analysis``.
"""

from __future__ import annotations

import argparse

__all__ = ["load_toml", "RUN_KEYS", "config_to_scene", "settings_table", "command_parser"]


def load_toml(path) -> dict:
    """A TOML file as a dict (tomllib, or tomli on Python 3.10)."""
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib
    with open(path, "rb") as f:
        return tomllib.load(f)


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
