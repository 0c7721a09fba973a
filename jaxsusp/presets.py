"""The size presets: Table II's rows and their bidisperse twins, as names and target moments.

Kept free of NumPy and SciPy so that the command line can list them (``jaxsusp demo --help``) without
loading the numerical stack; :mod:`jaxsusp.sizes` samples them and re-exports these names.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

__all__ = ["TABLE_II", "PRESETS", "PresetSpec", "preset_spec", "describe", "preset_table"]

TABLE_II: dict[str, tuple[str, float, float, float]] = {
    "normal-0.108": ("normal", 1.5, 0.108, 0.0),
    "normal-0.2": ("normal", 1.5, 0.2, 0.0),
    "normal-0.28": ("normal", 1.5, 0.28, 0.0),
    "normal-0.4": ("normal", 1.5, 0.4, 0.0),
    "normal-0.48": ("normal", 1.5, 0.48, 0.0),
    "lognormal-0.448": ("lognormal", 1.197, 0.448, 0.694),
}
"""Table II rows: name → (family, mean, s.d., skewness); names carry the s.d."""

PRESETS: tuple[str, ...] = tuple(TABLE_II) + tuple(f"bidisperse-{k}" for k in TABLE_II)


@dataclass(frozen=True)
class PresetSpec:
    name: str
    family: Literal["normal", "lognormal", "bidisperse"]
    mean: float
    sd: float
    skewness: float

    @property
    def alpha(self) -> float:
        return self.sd / self.mean


def preset_spec(name: str) -> PresetSpec:
    """The target moments of a preset (see :data:`PRESETS`)."""
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; choose one of {', '.join(PRESETS)}")
    base = name.removeprefix("bidisperse-")
    family, mean, sd, s = TABLE_II[base]
    return PresetSpec(name, "bidisperse" if name.startswith("bidisperse-") else family, mean, sd, s)



def describe(name: str) -> str:
    """A preset with its polydispersity index, e.g. ``"normal-0.2 (α = 0.133)"`` (names carry the s.d.
    of Table II, the paper's text and figures use α = s.d./mean)."""
    spec = preset_spec(name)
    return f"{name} (α = {spec.alpha:.3f})"


def preset_table() -> str:
    """Every preset with its family, mean, s.d., skewness and α, one per line (for help texts)."""
    lines = []
    for name in PRESETS:
        p = preset_spec(name)
        lines.append(f"  {name:<26} α = {p.alpha:.3f}  ({p.family}, mean {p.mean:g}, s.d. {p.sd:g}, skewness {p.skewness:g})")
    return "\n".join(lines)
