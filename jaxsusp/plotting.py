"""Drawing configurations: disks to scale in the Lees-Edwards box, periodic images clipped."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .lees_edwards import Box


def _image_shifts(box: Box) -> list[tuple[float, float]]:
    s = float(np.mod(float(box.strain) * float(box.ly), float(box.lx)))
    lx, ly = float(box.lx), float(box.ly)
    shifts = []
    for ky in (-1, 0, 1):
        for kx in (-2, -1, 0, 1, 2):
            shifts.append((kx * lx + ky * s, ky * ly))
    return shifts


def draw_configuration(
    positions,
    radii,
    box: Box,
    colors: Sequence | np.ndarray | None = None,
    ax=None,
    path: str | None = None,
    cmap: str = "viridis",
    title: str | None = None,
    edgecolor: str = "k",
    linewidth: float = 0.2,
    dpi: int = 150,
    legend: dict | None = None,
):
    """Draw disks of ``radii`` at ``positions`` (N, 2) inside ``box``.

    Disks that straddle a boundary are drawn with their Lees-Edwards periodic
    images (x shifted by the offset across y) and clipped to the box.
    ``colors``: None (one colour), an (N,) numeric array (mapped by ``cmap``),
    or a sequence of N matplotlib colours. ``legend``: {label: colour} drawn as a legend of filled
    squares below the box (say what each colour means). Returns the axes; writes a PNG when ``path``
    is given.
    """
    import matplotlib

    if ax is None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle, Rectangle

    pos = np.asarray(positions, dtype=float)
    rad = np.asarray(radii, dtype=float)
    n = pos.shape[0]
    lx, ly = float(box.lx), float(box.ly)
    created = ax is None
    if created:
        fig, ax = plt.subplots(figsize=(6, 6 * ly / lx))
    else:
        fig = ax.figure

    if colors is None:
        facecolors = np.array([matplotlib.colors.to_rgba("tab:gray")] * n)
    else:
        c = np.asarray(colors)
        if c.shape[0] != n:
            raise ValueError(f"colors must have length {n}, got {c.shape[0]}")
        if np.issubdtype(c.dtype, np.number) and c.ndim == 1:
            norm = matplotlib.colors.Normalize(vmin=np.nanmin(c), vmax=np.nanmax(c))
            facecolors = matplotlib.colormaps[cmap](norm(c))
        else:
            facecolors = np.array([matplotlib.colors.to_rgba(x) for x in colors])

    patches, fcs = [], []
    for dx, dy in _image_shifts(box):
        p = pos + np.array([dx, dy])
        vis = (
            (p[:, 0] + rad > 0) & (p[:, 0] - rad < lx) & (p[:, 1] + rad > 0) & (p[:, 1] - rad < ly)
        )
        for idx in np.nonzero(vis)[0]:
            patches.append(Circle((p[idx, 0], p[idx, 1]), rad[idx]))
            fcs.append(facecolors[idx])
    coll = PatchCollection(patches, facecolors=fcs, edgecolors=edgecolor, linewidths=linewidth)
    frame = Rectangle((0, 0), lx, ly, fill=False, edgecolor="k", linewidth=1.0)
    ax.add_patch(frame)
    ax.add_collection(coll)
    coll.set_clip_path(frame)
    ax.set_xlim(0, lx)
    ax.set_ylim(0, ly)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title, fontsize=9)
    if legend:
        from matplotlib.patches import Patch

        handles = [Patch(facecolor=c, edgecolor=edgecolor, linewidth=0.5, label=k) for k, c in legend.items()]
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.01), ncol=len(handles), fontsize=8,
                  frameon=False, handlelength=1.0)
    if path is not None:
        fig.savefig(path, dpi=dpi, bbox_inches="tight")
        if created:
            plt.close(fig)
    return ax
