"""The size presets: Table II's rows and their bidisperse twins, as names and target moments.

Kept free of NumPy and SciPy so that the command line can list them (``jaxsusp demo --help``) without
loading the numerical stack; :mod:`jaxsusp.sizes` samples them and re-exports these names.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

__all__ = ["TABLE_II", "PRESETS", "MOMENT_NAME_FORMS", "PresetSpec", "preset_spec", "describe", "preset_table"]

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


MOMENT_NAME_FORMS = ("normal-m<mean>-sd<sd>[-s<skewness>]", "lognormal-m<mean>-sd<sd>[-s<skewness>]")
"""Size names by target moments, for a material that is not a Table II row (e.g. ``normal-m1.5-sd0.35``,
``lognormal-m1.2-sd0.5-s0.9``; ``bidisperse-`` before either gives its twin). The skewness defaults to 0
(normal: symmetric truncation) and to the untruncated log-normal's (cv² + 3) cv (log-normal: no upper cut).
Whether the moments can be reached is checked by :func:`jaxsusp.sizes.check_sizes` (a normal truncated at
±2.5 s.d. needs s.d. / mean < 0.4; a log-normal's skewness must lie below the untruncated one)."""

_NUM = r"(\d+(?:\.\d*)?|\.\d+)"
_MOMENT_NAME = re.compile(rf"^(normal|lognormal)-m{_NUM}-sd{_NUM}(?:-s(-?{_NUM}))?$")


def _moment_spec(name: str) -> PresetSpec:
    base = name.removeprefix("bidisperse-")
    m = _MOMENT_NAME.match(base)
    if m is None:
        raise ValueError(
            f"unknown sizes {name!r}: give a Table II row or its twin ({', '.join(PRESETS)}) or target moments as "
            f"{' or '.join(MOMENT_NAME_FORMS)} (bidisperse- before it for the twin), e.g. 'normal-m1.5-sd0.35'")
    family, mean, sd, skew = m.group(1), float(m.group(2)), float(m.group(3)), m.group(4)
    if not mean > 0:
        raise ValueError(f"sizes {name!r}: the mean (after -m) must be > 0, got {mean:g}")
    if not sd > 0:
        raise ValueError(f"sizes {name!r}: the s.d. (after -sd) must be > 0, got {sd:g} (s.d. 0 is monodisperse: "
                         f"give radii instead)")
    if skew is not None:
        s = float(skew)
    elif family == "normal":
        s = 0.0
    else:  # the untruncated log-normal's skewness, (cv² + 3) cv
        cv = sd / mean
        s = (cv * cv + 3.0) * cv
    return PresetSpec(name, "bidisperse" if name.startswith("bidisperse-") else family, mean, sd, s)


def preset_spec(name: str) -> PresetSpec:
    """The target moments of a preset (see :data:`PRESETS`) or of a size name by moments
    (:data:`MOMENT_NAME_FORMS`). Only the name's form and signs are checked here; whether the moments are
    reachable, by :func:`jaxsusp.sizes.check_sizes`."""
    if not isinstance(name, str):
        raise ValueError(f"sizes must be a string (a preset name), got {type(name).__name__}")
    if name not in PRESETS:
        return _moment_spec(name)
    base = name.removeprefix("bidisperse-")
    family, mean, sd, s = TABLE_II[base]
    return PresetSpec(name, "bidisperse" if name.startswith("bidisperse-") else family, mean, sd, s)



def describe(name: str) -> str:
    """A preset with its polydispersity index, e.g. ``"normal-0.2 (α = 0.133)"`` (names carry the s.d.
    of Table II, the paper's text and figures use α = s.d./mean)."""
    spec = preset_spec(name)
    return f"{name} (α = {spec.alpha:.3f})"


def preset_table() -> str:
    """Every preset with its family, mean, s.d., skewness and α, one per line, then the names by moments
    (for help texts)."""
    lines = []
    for name in PRESETS:
        p = preset_spec(name)
        lines.append(f"  {name:<26} α = {p.alpha:.3f}  ({p.family}, mean {p.mean:g}, s.d. {p.sd:g}, skewness {p.skewness:g})")
    lines.append(f"  or by target moments: {' / '.join(MOMENT_NAME_FORMS)} (bidisperse- for the twin)")
    return "\n".join(lines)
