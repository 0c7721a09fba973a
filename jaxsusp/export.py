"""Export of a jaxsusp trajectory (HDF5, format "jaxsusp-1") to LF-DEM's text files and to HOOMD's GSD.

``jaxsusp export RUN.h5 --format lfdem|gsd [--out DIR_OR_FILE]`` (docs/conventions.md, "LF-DEM files" and
"GSD export"). Only h5py and numpy are needed (and the optional ``gsd`` package for GSD); like the rest
of the simulation package this module imports nothing from ``analysis``.

**LF-DEM** (:func:`write_lfdem`): ``par_<run>.dat``, ``int_<run>.dat`` and ``data_<run>.dat`` in the
*older* LF-DEM layout (contact state in ``int_`` column 3, as the shared reference runs), one block per
snapshot. Frame conversion back to LF-DEM's x–z monolayer: (x, y) → (x, 0, z) with the box centred on
the origin (x − lx/2, y − ly/2), ω_y = −ω_z, angle → −angle; velocities total, with the affine part
γ̇ (y − ly/2) e_x (LF-DEM's centred flow). Contact states 1 (sliding) → 3, 2 (non-sliding) → 2. The
contact forces are the spring forces (jaxsusp stores no dashpot part): the header says
``# contact_forces spring_only``. Columns jaxsusp does not store (lubrication forces, non-affine
displacement, repulsion, viscosity contribution) are written as 0. Only contacts are listed in ``int_``
(LF-DEM also lists the lubrication-only pairs, state 0).

**GSD** (:func:`write_gsd`): one frame per snapshot; HOOMD's box centred on the origin with the
Lees-Edwards offset as the tilt, [lx, ly, 1, xy, 0, 0], xy = s′/ly where s′ is the offset s = (γ ly) mod lx
taken into [−lx/2, lx/2] (the same lattice as the sliding brick); positions (x, y, 0) wrapped into that box;
diameter 2a; orientation the rotation by the particle angle about z; velocity total (as for LF-DEM);
bonds = contacts, bond type = jaxsusp's contact state (types ``none``, ``sliding``, ``non_sliding``);
``log/jaxsusp/*``: strain, shear rate, offset, time and per bond f_n, f_t.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import NamedTuple

import h5py
import numpy as np

__all__ = [
    "ExportError",
    "Snapshot",
    "read_snapshots",
    "lees_edwards_offset",
    "reduced_tilt",
    "contact_geometry",
    "lfdem_header",
    "lfdem_par_block",
    "lfdem_int_block",
    "write_lfdem",
    "gsd_frame",
    "write_gsd",
    "export",
    "FORMATS",
    "GSD_BOND_TYPES",
]

FORMATS = ("lfdem", "gsd")
GSD_BOND_TYPES = ["none", "sliding", "non_sliding"]  # index = jaxsusp contact state
_LFDEM_STATE = {1: 3, 2: 2}  # jaxsusp sliding / non-sliding -> LF-DEM's codes
_FLOAT = "%.10g"


class ExportError(ValueError):
    """A trajectory that cannot be exported (names the file)."""


class Snapshot(NamedTuple):
    """One snapshot of a trajectory, with the shear rate and time of the step that ended there."""

    strain: float
    step: int
    time: float
    shear_rate: float
    positions: np.ndarray  # (N, 2)
    angles: np.ndarray  # (N,)
    radii: np.ndarray  # (N,)
    box: tuple  # (lx, ly, strain)
    velocities: np.ndarray  # (N, 3) non-affine (u_x, u_y, omega_z)
    pairs: np.ndarray  # (M, 2)
    states: np.ndarray  # (M,) 1 sliding, 2 non-sliding
    f_n: np.ndarray  # (M,) normal spring force
    f_t: np.ndarray  # (M,) tangential spring force on i along t = e_z x n


# -- reading ------------------------------------------------------------------------------------


def _open(path) -> h5py.File:
    p = Path(path)
    if not p.is_file():
        raise ExportError(f"{p}: no such file")
    try:
        f = h5py.File(p, "r")
    except OSError as e:
        raise ExportError(f"{p}: not an HDF5 file ({e})") from None
    is_run = str(f.attrs.get("format", "")).startswith("jaxsusp") and "strain" in f.get("snapshots", {})
    if not is_run:
        f.close()
        raise ExportError(f"{p}: not a jaxsusp trajectory (no format attribute or no /snapshots)")
    return f


def _step_values(rh: dict, step: int) -> tuple[float, float]:
    """(time, shear rate) after ``step`` steps: row k of /rheology is the state at the start of step k + 1."""
    t, gd, dt = rh.get("time"), rh.get("shear_rate"), rh.get("dt")
    if t is None or gd is None or dt is None or step <= 0 or step > t.size:
        return (0.0, 0.0) if step <= 0 else (math.nan, math.nan)
    time = float(t[step]) if step < t.size else float(t[step - 1] + dt[step - 1])
    return time, float(gd[step - 1])


def read_snapshots(path) -> tuple[dict, list[Snapshot], dict]:
    """(scene dict, snapshots, rheology series) of a jaxsusp trajectory; :class:`ExportError` otherwise."""
    with _open(path) as f:
        scene = json.loads(f.attrs.get("scene", "{}"))
        rh = {k: f["rheology"][k][()] for k in f["rheology"]} if "rheology" in f else {}
        sg = f["snapshots"]
        snaps = []
        for k, (s, st) in enumerate(zip(sg["strain"][()], sg["step"][()])):
            name = f"{k:06d}"
            if name not in sg:
                raise ExportError(f"{path}: /snapshots/{name} missing (truncated file?)")
            time, rate = _step_values(rh, int(st))
            try:
                g = sg[name]
                c = g["contacts"]
                snaps.append(Snapshot(
                    float(s), int(st), time, rate, g["positions"][()], g["angles"][()], g["radii"][()],
                    tuple(float(v) for v in g["box"][()]), g["velocities"][()],
                    np.stack([c["i"][()], c["j"][()]], axis=1).astype(np.int64), c["state"][()].astype(np.int64),
                    c["f_n"][()], c["f_t"][()],
                ))  # fmt: skip
            except KeyError as e:
                raise ExportError(f"{path}: /snapshots/{name} lacks a dataset ({e})") from None
    if not snaps:
        raise ExportError(f"{path}: the trajectory has no snapshot")
    return scene, snaps, rh


# -- geometry -----------------------------------------------------------------------------------


def lees_edwards_offset(lx: float, ly: float, strain: float) -> float:
    """Sliding-brick offset s = (γ ly) mod lx, in [0, lx) (as :class:`jaxsusp.lees_edwards.Box`)."""
    return float(np.mod(strain * ly, lx))


def reduced_tilt(lx: float, ly: float, strain: float) -> float:
    """Tilt xy = s′/ly of the equivalent triclinic box, s′ = s − lx round(s/lx) ∈ [−lx/2, lx/2]."""
    s = lees_edwards_offset(lx, ly, strain)
    return (s - lx * round(s / lx)) / ly


def contact_geometry(snap: Snapshot) -> tuple[np.ndarray, np.ndarray]:
    """(unit normals (M, 2) from i to the nearest image of j, LF-DEM's reduced gap 2r/(a_i + a_j) − 2)."""
    lx, ly, strain = snap.box
    i, j = snap.pairs[:, 0], snap.pairs[:, 1]
    d = snap.positions[j] - snap.positions[i]
    k = np.round(d[:, 1] / ly)
    d[:, 1] -= k * ly
    d[:, 0] -= k * lees_edwards_offset(lx, ly, strain)
    d[:, 0] -= lx * np.round(d[:, 0] / lx)
    r = np.linalg.norm(d, axis=1)
    n = d / np.where(r > 0, r, 1.0)[:, None]
    return n, 2.0 * r / (snap.radii[i] + snap.radii[j]) - 2.0


def _centred(snap: Snapshot) -> np.ndarray:
    """Positions wrapped into the box (Lees-Edwards shift on crossing y) and centred on the origin."""
    lx, ly, strain = snap.box
    x, y = snap.positions[:, 0].copy(), snap.positions[:, 1].copy()
    k = np.floor(y / ly)
    y -= k * ly
    x = np.mod(x - k * lees_edwards_offset(lx, ly, strain), lx)
    return np.stack([x - 0.5 * lx, y - 0.5 * ly], axis=1)


def _total_velocities(snap: Snapshot, centred: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(total velocities (N, 2), total ω_z (N,)) with the affine flow γ̇ y e_x, y from the box centre."""
    u = snap.velocities[:, :2].copy()
    u[:, 0] += snap.shear_rate * centred[:, 1]
    return u, snap.velocities[:, 2] - 0.5 * snap.shear_rate


# -- LF-DEM -------------------------------------------------------------------------------------

_PAR_COLUMNS = ["particle index", "radius", "position (x, y, z)", "velocity (x, y, z)",
                "angular velocity (x, y, z)", "non affine displacement (x, y, z)", "angle"]
_INT_COLUMNS = ["particle 1 label", "particle 2 label",
                "contact state (0 = no contact, 1 = frictionless contact, 2 = non-sliding frictional, "
                "3 = sliding frictional)",
                "normal vector, oriented from particle 1 to particle 2", "dimensionless gap = s-2, s = 2r/(a1+a2)",
                "normal part of the lubrication force (positive for compression)",
                "tangential part of the lubrication force", "norm of the normal part of the contact force",
                "tangential part of the contact force", "norm of the normal repulsive force",
                "Viscosity contribution of contact xF"]
_DATA_COLUMNS = ["time", "cumulated shear strain", "shear rate", "viscosity", "contact number",
                 "frictional contact number"]
_WIDTH = {"position (x, y, z)": 3, "velocity (x, y, z)": 3, "angular velocity (x, y, z)": 3,
          "non affine displacement (x, y, z)": 3, "normal vector, oriented from particle 1 to particle 2": 3,
          "tangential part of the lubrication force": 3, "tangential part of the contact force": 3}


def _column_lines(names: list[str]) -> list[str]:
    out, k = [], 1
    for name in names:
        w = _WIDTH.get(name, 1)
        out.append(f"#{k}: {name}" if w == 1 else f"#{k}-{k + w - 1}: {name}")
        k += w
    return out


def lfdem_header(kind: str, scene: dict, snap: Snapshot) -> str:
    """The header of a ``par``/``int``/``data`` file: LF-DEM's ``# key value`` lines (np, VF, Lx, Ly = 0,
    Lz, flow_type, and the run's kn and mu), ``# contact_forces spring_only`` and the column descriptions of
    the older layout."""
    from . import __version__

    lx, ly, _ = snap.box
    phi = scene.get("phi") or math.pi * float(np.sum(snap.radii**2)) / (lx * ly)
    lines = [f"# jaxsusp {__version__} export of a jaxsusp trajectory (LF-DEM older layout)",
             f"# np {snap.radii.size}", f"# VF {phi:.10g}", f"# Lx {lx:.10g}", "# Ly 0", f"# Lz {ly:.10g}",
             "# flow_type shear", "# data in repulsion units.", "# contact_forces spring_only",
             "# columns not stored by jaxsusp are written as 0"]
    # the contact parameters, so that the force classifier needs no inference (a jammed or fully non-sliding
    # run has no sliding contact to infer mu from): k_n in the unit of the written forces, F_n = k_n ā overlap
    for key in ("kn", "mu"):
        if scene.get(key) is not None:
            lines.append(f"# {key} {float(scene[key]):.10g}")
    lines += _column_lines({"par": _PAR_COLUMNS, "int": _INT_COLUMNS, "data": _DATA_COLUMNS}[kind])
    return "\n".join(lines) + "\n\n"


def _block_header(snap: Snapshot, target_stress: float) -> str:
    lx, ly, strain = snap.box
    return (f"# cumulated strain : {strain:.10g}\n# shear disp : {lees_edwards_offset(lx, ly, strain):.10g}\n"
            f"# shear rate : {snap.shear_rate:.10g}\n# target stress : {target_stress:.10g}\n")


def _rows(a: np.ndarray, n_int: int) -> str:
    """Rows of a table whose first ``n_int`` columns are integers (LF-DEM's rows end with a space)."""
    fmt = " ".join(["%d"] * n_int + [_FLOAT] * (a.shape[1] - n_int)) + " "
    return "".join(fmt % tuple(r) + "\n" for r in a + 0.0)  # + 0.0: no "-0"


def lfdem_par_block(snap: Snapshot, target_stress: float = 0.0) -> str:
    """One ``par_`` block (15 columns of the older layout) in LF-DEM's frame."""
    n = snap.radii.size
    x = _centred(snap)
    u, w = _total_velocities(snap, x)
    z0 = np.zeros(n)
    a = np.column_stack([np.arange(n), snap.radii, x[:, 0], z0, x[:, 1], u[:, 0], z0, u[:, 1],
                         z0, -w, z0, z0, z0, z0, -snap.angles])
    return _block_header(snap, target_stress) + _rows(a, 1)


def lfdem_int_block(snap: Snapshot, target_stress: float = 0.0) -> str:
    """One ``int_`` block (17 columns of the older layout): the contacts, their LF-DEM state, normal, gap
    and spring forces (tangential as the vector f_t t, t = e_z × n, on particle 1)."""
    m = snap.pairs.shape[0]
    n, gap = contact_geometry(snap)
    t = np.stack([-n[:, 1], n[:, 0]], axis=1) * snap.f_t[:, None]
    state = np.array([_LFDEM_STATE.get(int(s), 0) for s in snap.states], dtype=np.int64)
    z0 = np.zeros(m)
    a = np.column_stack([snap.pairs[:, 0], snap.pairs[:, 1], state, n[:, 0], z0, n[:, 1], gap, z0, z0, z0, z0,
                         snap.f_n, t[:, 0], z0, t[:, 1], z0, z0])
    return _block_header(snap, target_stress) + _rows(a.reshape(m, 17), 3)


def _data_rows(rh: dict, n: int) -> str:
    """Per step: time, strain, shear rate, η_r, contacts and frictional (non-sliding + sliding) per particle."""
    if not rh or "strain" not in rh:
        return ""
    zero = np.zeros_like(rh["strain"])
    nc = np.asarray(rh.get("n_contacts", zero), float)
    nf = np.asarray(rh.get("n_sliding", zero), float) + np.asarray(rh.get("n_nonsliding", zero), float)
    a = np.column_stack([rh["time"], rh["strain"], rh["shear_rate"], rh["eta_r"], 2.0 * nc / n, 2.0 * nf / n])
    return _rows(a, 0)


def _target_stress(scene: dict) -> float:
    s = scene.get("sigma")
    return float(s) if s is not None else 0.0


def write_lfdem(path, out=None) -> list[Path]:
    """``par_``, ``int_`` and ``data_<name>.dat`` of a trajectory in the folder ``out`` (default: next to
    the run, ``<run>_lfdem/``); returns the paths. Existing files of the same names are replaced."""
    path = Path(path)
    scene, snaps, rh = read_snapshots(path)
    folder = Path(out) if out is not None else path.with_name(path.stem + "_lfdem")
    folder.mkdir(parents=True, exist_ok=True)
    sigma = _target_stress(scene)
    files = {k: folder / f"{k}_{path.stem}.dat" for k in ("par", "int", "data")}
    with open(files["par"], "w") as f:
        f.write(lfdem_header("par", scene, snaps[0]))
        f.writelines(lfdem_par_block(s, sigma) for s in snaps)
    with open(files["int"], "w") as f:
        f.write(lfdem_header("int", scene, snaps[0]))
        f.writelines(lfdem_int_block(s, sigma) for s in snaps)
    with open(files["data"], "w") as f:
        f.write(lfdem_header("data", scene, snaps[0]))
        f.write(_data_rows(rh, snaps[0].radii.size))
    return list(files.values())


# -- GSD ----------------------------------------------------------------------------------------


def _gsd_hoomd():
    try:
        import gsd.hoomd
    except ImportError:
        raise ImportError("writing GSD files needs the gsd package: python3 -m pip install gsd (or the [gsd] extra)") from None
    return gsd.hoomd


def _in_tilted_box(x: np.ndarray, lx: float, xy: float) -> np.ndarray:
    """Centred positions shifted by multiples of lx into the triclinic box of tilt xy."""
    out = x.copy()
    out[:, 0] -= lx * np.floor((x[:, 0] - xy * x[:, 1]) / lx + 0.5)
    return out


def gsd_frame(snap: Snapshot):
    """A ``gsd.hoomd.Frame`` of one snapshot (mapping in the module docstring)."""
    hoomd = _gsd_hoomd()
    lx, ly, strain = snap.box
    xy = reduced_tilt(lx, ly, strain)
    n, m = snap.radii.size, snap.pairs.shape[0]
    x = _centred(snap)
    u, _ = _total_velocities(snap, x)
    fr = hoomd.Frame()
    fr.configuration.step = int(snap.step)
    fr.configuration.dimensions = 2
    fr.configuration.box = [lx, ly, 1.0, xy, 0.0, 0.0]
    fr.particles.N = n
    fr.particles.types = ["particle"]
    fr.particles.typeid = np.zeros(n, dtype=np.uint32)
    fr.particles.position = np.column_stack([_in_tilted_box(x, lx, xy), np.zeros(n)]).astype(np.float32)
    fr.particles.diameter = (2.0 * snap.radii).astype(np.float32)
    half = 0.5 * snap.angles
    zero = np.zeros(n)
    fr.particles.orientation = np.column_stack([np.cos(half), zero, zero, np.sin(half)]).astype(np.float32)
    fr.particles.velocity = np.column_stack([u, np.zeros(n)]).astype(np.float32)
    fr.bonds.N = m
    fr.bonds.types = list(GSD_BOND_TYPES)
    fr.bonds.typeid = snap.states.astype(np.uint32)
    fr.bonds.group = snap.pairs.astype(np.uint32).reshape(m, 2)
    fr.log["jaxsusp/strain"] = np.array([strain])
    fr.log["jaxsusp/shear_rate"] = np.array([snap.shear_rate])
    fr.log["jaxsusp/shear_offset"] = np.array([lees_edwards_offset(lx, ly, strain)])
    fr.log["jaxsusp/time"] = np.array([snap.time])
    fr.log["jaxsusp/n_contacts"] = np.array([m], dtype=np.int64)
    fr.log["jaxsusp/contacts/f_n"] = np.asarray(snap.f_n, dtype=np.float64).reshape(m)
    fr.log["jaxsusp/contacts/f_t"] = np.asarray(snap.f_t, dtype=np.float64).reshape(m)
    return fr


def write_gsd(path, out=None) -> list[Path]:
    """A GSD file (one frame per snapshot) of a trajectory; default ``<run>.gsd`` next to the run."""
    hoomd = _gsd_hoomd()
    path = Path(path)
    _, snaps, _ = read_snapshots(path)
    target = Path(out) if out is not None else path.with_suffix(".gsd")
    if target.is_dir():
        target = target / (path.stem + ".gsd")
    target.parent.mkdir(parents=True, exist_ok=True)
    with hoomd.open(str(target), "w") as f:
        for s in snaps:
            f.append(gsd_frame(s))
    return [target]


def export(path, fmt: str, out=None) -> list[Path]:
    """Export a trajectory as ``fmt`` (``"lfdem"``: a folder of par_/int_/data_ files, ``"gsd"``: a file)."""
    if fmt == "lfdem":
        return write_lfdem(path, out)
    if fmt == "gsd":
        return write_gsd(path, out)
    raise ExportError(f"unknown export format {fmt!r}; choose one of {FORMATS}")
