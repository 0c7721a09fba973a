"""LF-DEM's text outputs (``par_``, ``int_``, ``data_``) read into the analysis, and a reliable
classification of its sliding contacts.

Frames and units: LF-DEM's 2D runs live in its x–z plane (flow x, gradient z, ``Ly = 0``); jaxsusp's
y is LF-DEM's z. Positions and vectors are returned in the jaxsusp frame, (x, z) → (x, y), and
angular velocities as ω_z(jaxsusp) = −ω_y(LF-DEM) (the x–z plane seen from +y turns the other way:
a free particle in simple shear has ω_y = +γ̇/2 in LF-DEM, ω_z = −γ̇/2 in jaxsusp). LF-DEM's
"repulsion units" are jaxsusp's internal units (force F₀, length a, 6πη₀ = 1), so no rescaling.
Positions stay centred on the box, as LF-DEM writes them.

**Layouts** (:data:`LAYOUTS`, docs/conventions.md "LF-DEM files"), told apart by the ``#k: description``
column lines of the header, never by the file name:

* ``"older"`` — the layout of the shared reference runs (LF-DEM 00fa7cc0): ``int_`` has the contact
  state in column 3 (normal 4-6, gap 7, contact forces 12 and 13-15); ``par_`` has position 3-5,
  velocity 6-8, angular velocity 9-11.
* ``"newer"`` — the layout of LF-DEM's later interaction output: ``int_`` has normal 3-5, gap 6,
  lubrication 7 and 8-10, the contact state in column 11 and contact forces 12 and 13-15; its 2D
  ``par_`` has position x and z as columns 3 and 4, velocity 5-7, angular velocity 8-10. Assumptions
  (public descriptions incomplete): the header may hold any number of ``#`` lines (several dozen:
  parameters, comments) before the column lines; the column meanings, signs and the snapshot lines
  (``# cumulated strain : …``) are those of the older layout; contact forces include the dashpot.

Another layout is a :class:`LFDEMFormatError` naming the file and line, as are a truncated file, a
row with a missing column and a ``par_`` block with fewer rows than ``np``. Files written by
``jaxsusp export --format lfdem`` carry ``# contact_forces spring_only`` (no dashpot in the forces).

**Contact states.** LF-DEM ends every output interval with a step of dt = 0 and writes the states
of that step; its strict Coulomb test re-run on stretches already rescaled onto the cone turns
about two thirds of the sliding contacts into "non-sliding" ones (``../shared/reference/lfdem_n500``).
:func:`classify_contacts` therefore labels a frictional contact from its forces: sliding when the
spring-only tangential force is on the Coulomb cone, ``|1 − |F_t^spring| / (μ F_n^spring)| < tol``
(default ``tol = 1e-3``), with F_n^spring = k_n ā² (−gap) and the tangential dashpot force (which
LF-DEM's ``int_`` columns include; it acts on the total relative velocity, multiplier ln 1/δ) removed
with the ``par_`` velocities. ``states="raw"`` returns LF-DEM's column as written.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

__all__ = [
    "LFDEMFormatError",
    "LAYOUTS",
    "read_header",
    "detect_layout",
    "ParSnapshot",
    "IntSnapshot",
    "read_par",
    "read_int",
    "eight_block_mean",
    "read_data",
    "dashpot_tangential_force",
    "classify_contacts",
    "snapshot_contacts",
    "spring_tangential_force",
    "find_runs",
    "infer_kn",
    "infer_mu",
    "rigidity_series",
    "steady_viscosity",
]

# jaxsusp / analysis state codes
NONE, SLIDING, NON_SLIDING = 0, 1, 2


class LFDEMFormatError(ValueError):
    """An LF-DEM file that cannot be read: names the file and the line."""


def _err(path, line_no, msg):
    return LFDEMFormatError(f"{path}:{line_no}: {msg}")


_COLUMN_LINE = re.compile(r"^(\d+)(?:-(\d+))?:\s*(.*)$")


def read_header(path) -> dict:
    """The header of an LF-DEM output file: every ``#`` line up to its first data block.

    Returns ``{"meta", "columns", "widths", "lines", "end"}``: ``# key value`` lines (np, VF, Lx, Ly, Lz, ...)
    in ``meta`` (other text under ``meta["comment"]``); per ``#k: description`` / ``#k-m: description``
    line, the description, the width (m − k + 1) and the line number, keyed by the first column k;
    ``end``: the number of the header's last line."""
    meta, cols, widths, lines, end = {}, {}, {}, {}, 0
    with open(path) as f:
        for k, line in enumerate(f, start=1):
            if not line.startswith("#"):
                break
            body = line[1:].strip()
            if body.startswith("cumulated strain"):
                break
            end = k
            m = _COLUMN_LINE.match(body)
            if m:
                first = int(m.group(1))
                cols[first], lines[first] = m.group(3), k
                widths[first] = int(m.group(2)) - first + 1 if m.group(2) else 1
                continue
            parts = body.split()
            if len(parts) == 2:
                try:
                    meta[parts[0]] = float(parts[1])
                except ValueError:
                    meta[parts[0]] = parts[1]
            elif parts:
                meta.setdefault("comment", []).append(body)
    return {"meta": meta, "columns": cols, "widths": widths, "lines": lines, "end": end}


# Known layouts: file kind -> layout name -> {first column (1-based): (word in its description, width)}.
LAYOUTS = {
    "int": {
        "older": {3: ("contact state", 1), 4: ("normal vector", 3), 7: ("gap", 1),
                  12: ("normal part of the contact force", 1), 13: ("tangential part of the contact force", 3)},
        "newer": {3: ("normal vector", 3), 6: ("gap", 1), 11: ("contact state", 1),
                  12: ("normal part of the contact force", 1), 13: ("tangential part of the contact force", 3)},
    },
    "par": {
        "older": {2: ("radius", 1), 3: ("position", 3), 6: ("velocity", 3), 9: ("angular velocity", 3)},
        "newer": {2: ("radius", 1), 3: ("position x", 1), 4: ("position z", 1), 5: ("velocity", 3),
                  8: ("angular velocity", 3)},
    },
}

# 0-based data columns per layout: int (state, normal x, normal z, gap, F_n, F_t x, F_t z);
# par (radius, x, z, u_x, u_z, ω_y)
_INT_COLUMNS = {"older": (2, 3, 5, 6, 11, 12, 14), "newer": (10, 2, 4, 5, 11, 12, 14)}
_PAR_COLUMNS = {"older": (1, 2, 4, 5, 7, 9), "newer": (1, 2, 3, 4, 6, 8)}
_SUPPORTED = {"int": "older (contact state in column 3) or newer (contact state in column 11)",
              "par": "older (position in columns 3-5) or newer (position x, z in columns 3, 4)"}


def _mismatches(header: dict, spec: dict) -> list[int]:
    cols, widths = header["columns"], header["widths"]
    return [k for k, (word, w) in spec.items()
            if k not in cols or word not in cols[k].lower() or widths.get(k) != w]


def detect_layout(path, kind: str, header: dict | None = None) -> str:
    """The layout (``"older"`` or ``"newer"``, :data:`LAYOUTS`) of a ``par_`` or ``int_`` file (``kind``
    ``"par"`` / ``"int"``), from the column descriptions of its header; :class:`LFDEMFormatError` naming
    the file and the header line of the first mismatching column otherwise."""
    if kind not in LAYOUTS:
        raise ValueError(f"kind must be one of {sorted(LAYOUTS)}, got {kind!r}")
    h = read_header(path) if header is None else header
    if not h["columns"]:
        raise _err(path, h["end"] + 1, f"unknown LF-DEM layout: no '#k: description' column lines in the header "
                                       f"(supported {kind}_ layouts: {_SUPPORTED[kind]})")
    miss = {name: _mismatches(h, spec) for name, spec in LAYOUTS[kind].items()}
    for name, bad in miss.items():
        if not bad:
            return name
    name = min(miss, key=lambda n: len(miss[n]))  # the nearest layout names the first difference
    k = miss[name][0]
    word, w = LAYOUTS[kind][name][k]
    span = f"{k}" if w == 1 else f"{k}-{k + w - 1}"
    line = h["lines"].get(k, h["end"] + 1)
    raise _err(path, line, f"unknown LF-DEM layout: column {span} should describe '{word}' (as in the {name} "
                           f"layout), header says {h['columns'].get(k)!r} (supported {kind}_ layouts: "
                           f"{_SUPPORTED[kind]})")


def _declared_columns(header: dict) -> int:
    return max(k + header["widths"][k] - 1 for k in header["columns"])


def _blocks(path, ncols: int, nrows: int | None = None) -> Iterator[tuple[dict, np.ndarray, int]]:
    """Snapshot blocks of a par_/int_ file: (``# key : value`` metadata, rows (M, ncols), first line).

    Every row must have ``ncols`` columns; with ``nrows``, every block must have that many rows."""
    meta, rows, start, last = None, [], 0, 0

    def block():
        if nrows is not None and len(rows) != nrows:
            raise _err(path, last, f"snapshot at strain {meta['cumulated_strain']:g} has {len(rows)} rows, "
                                   f"expected {nrows} (np in the header): truncated file?")
        return meta, np.asarray(rows, dtype=np.float64).reshape(-1, ncols), start

    with open(path) as f:
        for k, line in enumerate(f, start=1):
            last = k
            if line.startswith("#"):
                m = re.match(r"^#\s*([a-z ]+?)\s*:\s*(\S+)\s*$", line)
                if not m:
                    continue
                key = m.group(1).replace(" ", "_")
                if key == "cumulated_strain":
                    if meta is not None:
                        yield block()
                    meta, rows, start = {}, [], k
                if meta is None:
                    continue
                try:
                    meta[key] = float(m.group(2))
                except ValueError:
                    raise _err(path, k, f"cannot read the value of '{key}'") from None
                continue
            if not line.strip():
                continue
            if meta is None:
                raise _err(path, k, "data before the first '# cumulated strain' line")
            vals = line.split()
            if len(vals) < ncols:
                raise _err(path, k, f"expected {ncols} columns (from the header), found {len(vals)} "
                                    f"(truncated file or missing column?)")
            try:
                rows.append([float(v) for v in vals[:ncols]])
            except ValueError:
                raise _err(path, k, "non-numeric value") from None
    if meta is None:
        raise _err(path, last, "no snapshot ('# cumulated strain' line): truncated or empty file?")
    yield block()


@dataclass(frozen=True)
class ParSnapshot:
    """One ``par_`` block in the jaxsusp frame: radii (N,), positions (N, 2), velocities (N, 2) and
    ω_z (N,) (total, as LF-DEM writes them), the box and the block's strain, shear displacement and
    shear rate."""

    strain: float
    shear_disp: float
    shear_rate: float
    target_stress: float
    lx: float
    ly: float
    radii: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    omega: np.ndarray


@dataclass(frozen=True)
class IntSnapshot:
    """One ``int_`` block: pairs (M, 2), LF-DEM state codes (0-3), normals (M, 2) from i to j (jaxsusp
    frame), reduced gap, normal and tangential (M, 2) contact forces as written. ``forces_with_dashpot``:
    whether those include the contact dashpot (LF-DEM's files; not the spring-only ``jaxsusp export``)."""

    strain: float
    shear_disp: float
    shear_rate: float
    pairs: np.ndarray
    state: np.ndarray
    normal: np.ndarray
    gap: np.ndarray
    f_contact_n: np.ndarray
    f_contact_t: np.ndarray
    forces_with_dashpot: bool = True


def _box(path, meta) -> tuple[float, float]:
    try:
        return float(meta["Lx"]), float(meta["Lz"])
    except KeyError:
        raise LFDEMFormatError(f"{path}: header lacks Lx or Lz") from None


def read_par(path) -> list[ParSnapshot]:
    """Every snapshot of a ``par_`` file, older or newer layout (:func:`detect_layout`)."""
    h = read_header(path)
    r, x, z, ux, uz, wy = _PAR_COLUMNS[detect_layout(path, "par", h)]
    lx, ly = _box(path, h["meta"])
    n = h["meta"].get("np")
    nrows = int(n) if isinstance(n, float) and n.is_integer() else None
    out = []
    for meta, a, _ in _blocks(path, _declared_columns(h), nrows):
        out.append(ParSnapshot(
            meta["cumulated_strain"], meta.get("shear_disp", math.nan), meta.get("shear_rate", math.nan),
            meta.get("target_stress", math.nan), lx, ly, a[:, r].copy(), a[:, [x, z]].copy(),
            a[:, [ux, uz]].copy(), -a[:, wy].copy(),
        ))  # fmt: skip
    return out


def read_int(path) -> list[IntSnapshot]:
    """Every snapshot of an ``int_`` file, older or newer layout (:func:`detect_layout`); a block may be
    empty (no interacting pair)."""
    h = read_header(path)
    st, nx, nz, gap, fn, tx, tz = _INT_COLUMNS[detect_layout(path, "int", h)]
    dashpot = h["meta"].get("contact_forces") != "spring_only"
    out = []
    for meta, a, _ in _blocks(path, _declared_columns(h)):
        out.append(IntSnapshot(
            meta["cumulated_strain"], meta.get("shear_disp", math.nan), meta.get("shear_rate", math.nan),
            a[:, :2].astype(np.int64), a[:, st].astype(np.int64), a[:, [nx, nz]].copy(), a[:, gap].copy(),
            a[:, fn].copy(), a[:, [tx, tz]].copy(), dashpot,
        ))  # fmt: skip
    return out


def read_data(path) -> dict[str, np.ndarray]:
    """A ``data_`` file: ``{column description: values}`` (plus ``"strain"``, ``"shear_rate"``,
    ``"viscosity"`` when the header names them)."""
    h = read_header(path)
    cols = h["columns"]
    if not cols:
        raise LFDEMFormatError(f"{path}: no column descriptions in the header")
    rows = []
    with open(path) as f:
        for k, line in enumerate(f, start=1):
            if line.startswith("#") or not line.strip():
                continue
            try:
                rows.append([float(v) for v in line.split()])
            except ValueError:
                raise _err(path, k, "non-numeric value") from None
            if len(rows[-1]) < max(cols):
                raise _err(path, k, f"expected at least {max(cols)} columns, found {len(rows[-1])}")
    a = np.asarray(rows)
    out = {desc: a[:, k - 1] for k, desc in cols.items() if k - 1 < a.shape[1]}
    for name, word in (("strain", "cumulated shear strain"), ("shear_rate", "shear rate"), ("viscosity", "viscosity")):
        for k in sorted(cols):
            if cols[k].lower().startswith(word):
                out[name] = a[:, k - 1]
                break
    return out


def _g_ya(b):
    return (4.0 / 15.0) * b * (2.0 + b + 2.0 * b * b) / (1.0 + b) ** 3


def _g_yb(b):
    return -0.2 * b * (4.0 + b) / (1.0 + b) ** 2


def dashpot_tangential_force(a_i, a_j, normal, u_i, u_j, w_i, w_j, *, delta: float = 1e-3) -> np.ndarray:
    """Tangential force on i (along t = e_z × n, scalar per pair) of LF-DEM's contact dashpot for total
    velocities u (M, 2) and ω_z (M,) of both particles (j's image velocity, Lees-Edwards jump included).

    The dashpot has the lubrication blocks' shapes with the multiplier ln(1/δ):
    F_i·t = −ln(1/δ) [YA₁₁ (U_i − U_j)·t − YB₁₁ ω_i − YB₂₁ ω_j], YA₁₁ = a_i g_A(β), YB₁₁ = (2/3) a_i² g_B(β),
    YB₂₁ = (2/3) a_j² g_B(1/β), β = a_j/a_i (two-sphere leading coefficients, ``../shared/reference``).
    """
    a_i, a_j = np.asarray(a_i, float), np.asarray(a_j, float)
    n = np.asarray(normal, float)
    t = np.stack([-n[:, 1], n[:, 0]], axis=1)
    b = a_j / a_i
    ya11 = a_i * _g_ya(b)
    yb11 = (2.0 / 3.0) * a_i**2 * _g_yb(b)
    yb21 = (2.0 / 3.0) * a_j**2 * _g_yb(1.0 / b)
    du = np.sum((np.asarray(u_i) - np.asarray(u_j)) * t, axis=1)
    return -math.log(1.0 / delta) * (ya11 * du - yb11 * np.asarray(w_i) - yb21 * np.asarray(w_j))


def _pair_velocities(par: ParSnapshot, pairs: np.ndarray, normal: np.ndarray):
    """Total velocities of i and of the image of j nearest along the normal (Lees-Edwards jump)."""
    i, j = pairs[:, 0], pairs[:, 1]
    x = par.positions
    d = x[j] - x[i]
    k = np.round(d[:, 1] / par.ly)  # image index across the gradient boundary
    u_j = par.velocities[j].copy()
    u_j[:, 0] -= k * par.shear_rate * par.ly
    return par.velocities[i], u_j, par.omega[i], par.omega[j]


def _dashpot_part(ints: IntSnapshot, par: ParSnapshot, pairs: np.ndarray, normal: np.ndarray, delta: float):
    """Tangential dashpot force of the written contact force along t (0 for spring-only files)."""
    if not ints.forces_with_dashpot:
        return np.zeros(pairs.shape[0])
    u_i, u_j, w_i, w_j = _pair_velocities(par, pairs, normal)
    return dashpot_tangential_force(par.radii[pairs[:, 0]], par.radii[pairs[:, 1]], normal, u_i, u_j, w_i, w_j,
                                    delta=delta)


def classify_contacts(ints: IntSnapshot, par: ParSnapshot, *, kn: float, kt_ratio: float = 0.9, mu: float = 0.5,
                      delta: float = 1e-3, tol: float = 1e-3, states: str = "forces") -> np.ndarray:
    """jaxsusp state codes (0 none, 1 sliding, 2 non-sliding) of every pair of an ``int_`` block.

    ``states="forces"`` (default): frictional contacts (LF-DEM state 2 or 3) are sliding iff the
    spring-only tangential force lies on the Coulomb cone within ``tol`` (relative); ``"raw"``: LF-DEM's
    column as written (3 → sliding, 2 → non-sliding). LF-DEM states 0 and 1 (no contact, frictionless)
    are 0 (no frictional bond) either way.
    """
    if states not in ("forces", "raw"):
        raise ValueError(f"states must be 'forces' or 'raw', got {states!r}")
    st = ints.state
    out = np.zeros(st.shape[0], dtype=np.int8)
    fric = (st == 2) | (st == 3)
    if states == "raw":
        out[st == 3] = SLIDING
        out[st == 2] = NON_SLIDING
        return out
    if not np.any(fric):
        return out
    p = ints.pairs[fric]
    a_i, a_j = par.radii[p[:, 0]], par.radii[p[:, 1]]
    abar = 0.5 * (a_i + a_j)
    f_n = kn * abar**2 * (-ints.gap[fric])
    n = ints.normal[fric]
    t = np.stack([-n[:, 1], n[:, 0]], axis=1)
    f_t = np.sum(ints.f_contact_t[fric] * t, axis=1) - _dashpot_part(ints, par, p, n, delta)
    ratio = np.abs(f_t) / np.where(f_n > 0, mu * f_n, np.inf)
    on_cone = np.abs(1.0 - ratio) < tol
    out[fric] = np.where(on_cone, SLIDING, NON_SLIDING)
    return out


def spring_tangential_force(ints: IntSnapshot, par: ParSnapshot, *, delta: float = 1e-3) -> np.ndarray:
    """Signed spring-only tangential force on i along t of every pair (NaN where no frictional contact)."""
    fric = (ints.state == 2) | (ints.state == 3)
    out = np.full(ints.state.shape[0], np.nan)
    p = ints.pairs[fric]
    n = ints.normal[fric]
    t = np.stack([-n[:, 1], n[:, 0]], axis=1)
    out[fric] = np.sum(ints.f_contact_t[fric] * t, axis=1) - _dashpot_part(ints, par, p, n, delta)
    return out


def snapshot_contacts(ints: IntSnapshot, par: ParSnapshot, **kw) -> tuple[np.ndarray, np.ndarray]:
    """(pairs (M, 2), jaxsusp states (M,)) of the frictional contacts, for :mod:`analysis.snapshots`."""
    st = classify_contacts(ints, par, **kw)
    keep = st > 0
    return ints.pairs[keep], st[keep]


# -- runs: folders of par_/int_/data_ files -------------------------------------------------------

_PREFIXES = ("par_", "int_", "data_")


def find_runs(path) -> list[dict]:
    """LF-DEM runs under ``path`` (a folder, or one of a run's ``par_``/``int_``/``data_`` files):
    ``[{"name", "par", "int", "data"}]``, files matched by the name after the prefix (missing ones None)."""
    p = Path(path)
    if p.is_file():
        stem = next((p.name[len(k):] for k in _PREFIXES if p.name.startswith(k)), None)
        if stem is None:
            raise LFDEMFormatError(f"{p}: not an LF-DEM output file (par_*, int_*, data_*)")
        folder, stems = p.parent, [stem]
    elif p.is_dir():
        folder = p
        stems = sorted({f.name[len(k):] for f in p.iterdir() for k in _PREFIXES if f.name.startswith(k)})
        if not stems:
            raise LFDEMFormatError(f"{p}: no LF-DEM output files (par_*, int_*, data_*) in this folder")
    else:
        raise LFDEMFormatError(f"{p}: no such file or folder")
    runs = []
    for s in stems:
        files = {k.rstrip("_"): (folder / (k + s) if (folder / (k + s)).exists() else None) for k in _PREFIXES}
        runs.append({"name": s, **files})
    return runs


def infer_kn(ints: list[IntSnapshot], pars: list[ParSnapshot]) -> float:
    """k_n from the written normal contact forces: median of F_n / (ā² (−gap)) over the frictional contacts
    (the written force includes the normal dashpot, whose part has either sign and a median near zero)."""
    r = []
    for c, p in zip(ints, pars):
        fr = ((c.state == 2) | (c.state == 3)) & (c.gap < 0)
        a = 0.5 * (p.radii[c.pairs[fr, 0]] + p.radii[c.pairs[fr, 1]])
        r.append(c.f_contact_n[fr] / (a**2 * (-c.gap[fr])))
    if not r or not np.concatenate(r).size:
        raise LFDEMFormatError("no frictional contact: cannot infer kn; give kn")
    return float(np.median(np.concatenate(r)))


def infer_mu(ints: list[IntSnapshot], pars: list[ParSnapshot], *, kn: float, delta: float = 1e-3) -> float:
    """μ from the contacts LF-DEM wrote as sliding (state 3): they are on the cone, |F_t^spring| = μ k_n ā²(−gap).

    Raises when there are none or when they disagree by more than 1e-3 (give ``mu`` then)."""
    ratios = []
    for c, p in zip(ints, pars):
        sl = c.state == 3
        if not np.any(sl):
            continue
        ft = spring_tangential_force(c, p, delta=delta)[sl]
        a = 0.5 * (p.radii[c.pairs[sl, 0]] + p.radii[c.pairs[sl, 1]])
        ratios.append(np.abs(ft) / (kn * a**2 * (-c.gap[sl])))
    if not ratios:
        raise LFDEMFormatError("no contact written as sliding (state 3): cannot infer mu; give mu")
    r = np.concatenate(ratios)
    mu = float(np.median(r))
    if np.percentile(np.abs(r / mu - 1.0), 90) > 1e-3:
        raise LFDEMFormatError(f"the sliding contacts disagree on mu (median {mu:.4g}); give mu explicitly")
    return mu


def rigidity_series(run: dict, transient: float = 0.0, *, states: str = "forces", kn: float | None = None,
                    mu: float | None = None, delta: float = 1e-3):
    """(strains, per-snapshot :class:`analysis.snapshots.SnapshotRigidity`, info) of an LF-DEM run.

    ``states="forces"`` classifies sliding from the forces (F_n^spring = k_n ā²(−gap); ``kn`` and ``mu``
    are taken from ``# kn`` / ``# mu`` header lines when present (jaxsusp's export writes them), otherwise
    inferred from the files unless given: k_n from the written normal forces, μ from the contacts
    written as sliding, which lie on the cone);
    ``"raw"`` uses LF-DEM's column. ``info`` says which was used."""
    from .snapshots import analyze_contacts, contacts_from_states

    if run.get("par") is None or run.get("int") is None:
        raise LFDEMFormatError(f"{run.get('name')}: a par_ and an int_ file are needed for the rigidity analysis")
    pars, ints = read_par(run["par"]), read_int(run["int"])
    if len(pars) != len(ints):
        raise LFDEMFormatError(f"{run['int']}: {len(ints)} snapshots against {len(pars)} in {run['par']}")
    info = {"labels": "LF-DEM state column as written" if states == "raw" else "force-based classifier (tol 1e-3)",
            "layout": detect_layout(run["int"], "int")}
    meta = read_header(run["int"])["meta"]
    for key in ("kn", "mu"):  # written by jaxsusp's export (and by LF-DEM versions that list their parameters)
        if states == "forces" and {"kn": kn, "mu": mu}[key] is None and isinstance(meta.get(key), float):
            info[key] = f"{meta[key]:.5g} (from the file header)"
            kn, mu = (meta[key], mu) if key == "kn" else (kn, meta[key])
    if states == "forces" and kn is None:
        kn = infer_kn(ints, pars)
        info["kn"] = f"{kn:.5g} (inferred from the written normal contact forces)"
    if states == "forces" and mu is None:
        mu = infer_mu(ints, pars, kn=kn, delta=delta)
        info["mu"] = f"{mu:.4g} (inferred from the contacts written as sliding)"
    strains, out = [], []
    for p, c in zip(pars, ints):
        if abs(p.strain - c.strain) > 1e-9:
            raise LFDEMFormatError(f"{run['int']}: snapshot at strain {c.strain} has no par_ block at the same strain")
        if p.strain < transient - 1e-12:
            continue
        st = classify_contacts(c, p, kn=kn or 1.0, mu=mu or 0.5, delta=delta, states=states)
        keep = st > 0
        out.append(analyze_contacts(p.radii.size, contacts_from_states(c.pairs[keep], st[keep])))
        strains.append(p.strain)
    return np.asarray(strains), out, info


def eight_block_mean(x) -> tuple[float, float]:
    """Mean of ``x`` and its standard error from 8 consecutive blocks (``(mean, nan)`` under 8 values)."""
    x = np.asarray(x, float)
    if x.size < 8:
        return (float(np.mean(x)) if x.size else float("nan")), float("nan")
    blocks = np.array([b.mean() for b in np.array_split(x, 8)])
    return float(x.mean()), float(blocks.std(ddof=1) / np.sqrt(8))


def steady_viscosity(data_path, transient: float = 0.0) -> tuple[float, float]:
    """Mean of LF-DEM's ``viscosity`` column over strain ≥ transient, with an 8-block error."""
    d = read_data(data_path)
    if "viscosity" not in d or "strain" not in d:
        raise LFDEMFormatError(f"{data_path}: no 'viscosity' or 'cumulated shear strain' column")
    v = d["viscosity"][d["strain"] >= transient]
    if v.size < 8:
        return float("nan"), float("nan")
    return eight_block_mean(v)
