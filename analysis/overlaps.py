"""Contact overlaps of a run's snapshots in three normalisations, for deciding the overlap rule at wide size
ratios (issue 28: the α ≥ 0.267 rows reach a size ratio of 10).

For a contact (i, j) with centre distance r the overlap is h = a_i + a_j − r (> 0 in contact). The run's
own rule (``jaxsusp.run``: the warning at ``overlap_max``, the abort at ``overlap_abort``) reads
h / min(a_i, a_j); the alternatives are h / a_red with the reduced radius a_red = a_i a_j / (a_i + a_j)
(the Hertz/Derjaguin length of the pair: a small particle pressed into a large one sees its own radius,
two equal ones half of it) and h itself (in the scene's length a). :func:`snapshot_overlaps` gives the
per-contact values, :func:`overlap_profile` the per-snapshot maxima over a run file.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from jaxsusp import Box

from .structure import min_image_np
from .trajectory import iter_snapshots

__all__ = ["Overlaps", "snapshot_overlaps", "overlap_profile", "PROFILE_COLUMNS"]


class Overlaps(NamedTuple):
    h: np.ndarray  # (M,) overlap a_i + a_j − r of each listed pair (negative: a gap)
    a_min: np.ndarray  # (M,) the smaller radius
    a_red: np.ndarray  # (M,) the reduced radius a_i a_j / (a_i + a_j)
    a_max: np.ndarray  # (M,) the larger radius


def snapshot_overlaps(positions, radii, box, pairs) -> Overlaps:
    """Overlaps of the listed pairs (``pairs`` (M, 2)) under the Lees-Edwards minimum image of ``box``
    ((lx, ly, strain) or a :class:`jaxsusp.Box`)."""
    box = box if isinstance(box, Box) else Box(*box)
    pos = np.asarray(positions, float)[:, :2]
    rad = np.asarray(radii, float)
    pairs = np.asarray(pairs, int).reshape(-1, 2)
    i, j = pairs[:, 0], pairs[:, 1]
    d = min_image_np(box, pos[j] - pos[i])
    r = np.hypot(d[:, 0], d[:, 1])
    ai, aj = rad[i], rad[j]
    return Overlaps(ai + aj - r, np.minimum(ai, aj), ai * aj / (ai + aj), np.maximum(ai, aj))


PROFILE_COLUMNS = ["strain", "n_contacts", "max_rel_min", "max_rel_red", "max_abs", "p99_rel_min",
                   "frac_rel_min_above_0.1", "worst_a_min", "worst_a_max"]


def overlap_profile(path, transient: float = 0.0) -> list[dict]:
    """Per snapshot with strain ≥ ``transient``: the number of contacts, the largest overlap over the smaller
    radius, over the reduced radius and absolute, the 99th percentile of the first, the fraction of contacts
    above 0.1 of the smaller radius, and the radii of the pair with the largest overlap / smaller radius."""
    out = []
    for snap in iter_snapshots(path, transient):
        ov = snapshot_overlaps(snap.positions, snap.radii, snap.box, snap.pairs)
        if ov.h.size == 0:
            out.append(dict(strain=snap.strain, n_contacts=0, **{c: float("nan") for c in PROFILE_COLUMNS[2:]}))
            continue
        rel = ov.h / ov.a_min
        k = int(np.argmax(rel))
        out.append(dict(strain=snap.strain, n_contacts=int(ov.h.size), max_rel_min=float(rel[k]),
                        max_rel_red=float(np.max(ov.h / ov.a_red)), max_abs=float(np.max(ov.h)),
                        p99_rel_min=float(np.quantile(rel, 0.99)), **{"frac_rel_min_above_0.1": float(np.mean(rel > 0.1))},
                        worst_a_min=float(ov.a_min[k]), worst_a_max=float(ov.a_max[k])))
    return out
