"""Paper-style figures (matplotlib, object-oriented API, no pyplot state).

One function per figure; each returns the :class:`matplotlib.figure.Figure` and writes a
PNG when ``path`` is given. Inputs are arrays and the result objects of
:mod:`analysis.critical`, :mod:`analysis.rheology`, :mod:`analysis.structure` and
:mod:`analysis.scaling`. The rigid/frictional snapshot of paper Fig. 1b is
:func:`analysis.snapshots.plot_snapshot`.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping

import numpy as np
from matplotlib.figure import Figure

from . import critical as _cr
from . import scaling as _fss
from .rheology import MaronPierceFit, maron_pierce
from .structure import CorrelationLength, PairCorrelation, VelocityCorrelation

__all__ = [
    "plot_fss_collapse",
    "plot_maron_pierce",
    "plot_master_curves",
    "plot_order_susceptibility",
    "plot_pair_correlation",
    "plot_velocity_correlation",
]

_RC = {"font.size": 9, "axes.labelsize": 10, "legend.fontsize": 8, "lines.markersize": 4}


def _styled(func):
    """Run a figure function inside the module's rc style (fonts, marker sizes)."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        import matplotlib

        with matplotlib.rc_context(_RC):
            return func(*args, **kwargs)

    return wrapper


def _figure(nrows=1, ncols=1, size=(3.4, 2.8)):
    fig = Figure(figsize=(size[0] * ncols, size[1] * nrows), layout="constrained")
    return fig, fig.subplots(nrows, ncols, squeeze=False)


def _tidy_inset(ins) -> None:
    """Small tick labels, no minor x-tick labels (they collide on log axes of insets)."""
    from matplotlib.ticker import NullFormatter

    ins.xaxis.set_minor_formatter(NullFormatter())
    ins.tick_params(which="both", labelsize=5)


def _finish(fig: Figure, path: str | None, dpi: int = 200) -> Figure:
    if path is not None:
        fig.savefig(path, dpi=dpi)
    return fig


# --------------------------------------------------------------------------------------


@_styled
def plot_maron_pierce(
    phi,
    eta_r,
    fit: MaronPierceFit | None = None,
    *,
    eta_err=None,
    label: str | None = None,
    inset: bool = True,
    path: str | None = None,
    title: str | None = None,
) -> Figure:
    """η_r vs φ with the Maron-Pierce fit (paper Fig. 3); inset: η_r vs 1 − φ/φ_J, log-log.
    ``label`` names the points in the legend (default "simulation"), ``title`` the figure."""
    phi = np.asarray(phi, float)
    eta = np.asarray(eta_r, float)
    fig, ax = _figure(size=(3.6, 3.0))
    ax = ax[0, 0]
    ax.errorbar(phi, eta, yerr=eta_err, fmt="o", mfc="none", label=label or "simulation")
    if fit is not None:
        pj, b, A = float(fit.phi_J), float(fit.b), float(fit.A)
        # draw the curve up to 3x the largest measured eta_r
        phi_top = min(pj * (1.0 - (3.0 * eta.max() / A) ** (-1.0 / b)), pj)
        xx = np.linspace(phi.min(), max(phi_top, phi.max()), 300)
        ax.plot(
            xx,
            maron_pierce(xx, pj, b, A),
            "-",
            label=rf"M-P: $\phi_J$={pj:.4f}$\pm${float(fit.phi_J_err):.4f}, b={b:.2f}$\pm${float(fit.b_err):.2f}",
        )
        ax.axvline(pj, ls=":", c="0.5", lw=0.8)
        if inset:
            ins = ax.inset_axes([0.16, 0.56, 0.36, 0.38])
            x = 1.0 - phi / pj
            ins.loglog(x, eta, "o", mfc="none", ms=3)
            xs = np.geomspace(x.min(), x.max(), 100)
            ins.loglog(xs, A * xs ** (-b), "-")
            ins.set_xlabel(r"$1-\phi/\phi_J$", fontsize=7, labelpad=1)
            ins.set_ylabel(r"$\eta_r$", fontsize=7, labelpad=1)
            _tidy_inset(ins)
    ax.set_yscale("log")
    ax.set_xlabel(r"$\phi$")
    ax.set_ylabel(r"$\eta_r$")
    ax.legend(loc="lower right", fontsize=6)
    if title:
        fig.suptitle(title, fontsize=7)
    return _finish(fig, path)


@_styled
def plot_order_susceptibility(
    phi,
    f,
    chi,
    *,
    f_err=None,
    chi_err=None,
    critical: _cr.CriticalPoint | None = None,
    beta_fit: _cr.PowerLawFit | None = None,
    path: str | None = None,
    title: str | None = None,
) -> Figure:
    """f_rig and χ vs φ (paper Figs. 4-5) with φ_c (and its error band) marked; ``title`` names the figure.

    ``critical`` draws the fitted log-χ parabola over its window; ``beta_fit`` draws the
    power law (φ − φ_c)^β on its window.
    """
    phi = np.asarray(phi, float)
    fig, axes = _figure(1, 2)
    a1, a2 = axes[0]
    a1.errorbar(phi, f, yerr=f_err, fmt="o", mfc="none")
    a1.set_xlabel(r"$\phi$")
    a1.set_ylabel(r"$f_\mathrm{rig}$")
    a2.errorbar(phi, chi, yerr=chi_err, fmt="s", mfc="none")
    if np.any(np.asarray(chi, float) > 0):  # all-zero χ (no rigidity yet) stays on a linear axis
        a2.set_yscale("log")
    a2.set_xlabel(r"$\phi$")
    a2.set_ylabel(r"$\chi_\mathrm{rig}$")
    if critical is not None:
        pc, e = critical.phi_c, critical.phi_c_err
        for a in (a1, a2):
            a.axvline(pc, c="C3", lw=0.8)
            if np.isfinite(e):
                a.axvspan(pc - e, pc + e, color="C3", alpha=0.15, lw=0)
        xx = np.linspace(*critical.window, 100)
        a2.plot(
            xx,
            np.exp(_cr.log_chi_parabola(critical, xx)),
            "-",
            c="C3",
            label=rf"$\phi_c$={pc:.4f}$\pm${e:.4f}",
        )
        a2.legend(loc="lower center")
    if beta_fit is not None and np.ndim(beta_fit.phi_c) == 0:
        t = np.geomspace(*beta_fit.window, 50)
        a1.plot(
            beta_fit.phi_c + t,
            beta_fit.prefactor * t**beta_fit.exponent,
            "-",
            c="C2",
            label=rf"$\beta$={beta_fit.exponent:.3f}$\pm${beta_fit.exponent_err_total:.3f}",
        )
        a1.legend(loc="upper left")
    if title:
        fig.suptitle(title, fontsize=8)
    return _finish(fig, path)


@_styled
def plot_master_curves(
    curves: Mapping[str, tuple],
    *,
    kind: str = "order",
    power_law: _cr.PowerLawFit | None = None,
    path: str | None = None,
) -> Figure:
    """Master curves vs φ − φ_c (paper Fig. 7): ``curves`` maps a label to
    (phi, value, value_err, phi_c). ``kind="order"``: f_rig with a log-log inset above φ_c;
    ``"susceptibility"``: χ vs |φ − φ_c| on log-log axes, both sides."""
    if kind not in ("order", "susceptibility"):
        raise ValueError(f"kind must be 'order' or 'susceptibility', got {kind!r}")
    fig, ax = _figure()
    ax = ax[0, 0]
    ins = ax.inset_axes([0.55, 0.12, 0.4, 0.4]) if kind == "order" else None
    for i, (lab, (phi, v, e, pc)) in enumerate(curves.items()):
        t = np.asarray(phi, float) - pc
        v = np.asarray(v, float)
        if kind == "order":
            ax.errorbar(t, v, yerr=e, fmt="o", mfc="none", c=f"C{i}", label=lab)
            up = t > 0
            ins.loglog(t[up], v[up], "o", mfc="none", ms=3, c=f"C{i}")
        else:
            for side, mk in ((t < 0, "o"), (t > 0, "s")):
                ax.errorbar(
                    np.abs(t[side]),
                    v[side],
                    yerr=None if e is None else np.asarray(e)[side],
                    fmt=mk,
                    mfc="none",
                    c=f"C{i}",
                    label=lab if mk == "o" else None,
                )
    if power_law is not None:
        tt = np.geomspace(*power_law.window, 50)
        sgn = 1.0 if kind == "order" else -1.0
        target = ins if kind == "order" else ax
        target.loglog(tt, power_law.prefactor * tt ** (sgn * power_law.exponent), "k--", lw=0.8)
    if kind == "order":
        ax.set_xlabel(r"$\phi-\phi_c$")
        ax.set_ylabel(r"$f_\mathrm{rig}$")
        ins.set_xlabel(r"$\phi-\phi_c$", fontsize=6, labelpad=1)
        _tidy_inset(ins)
    else:
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(r"$|\phi-\phi_c|$")
        ax.set_ylabel(r"$\chi_\mathrm{rig}$")
    ax.legend(loc="upper left")
    return _finish(fig, path)


@_styled
def plot_fss_collapse(
    data: Mapping[float, tuple], quantity: str, fit: _fss.CollapseFit, *, path: str | None = None
) -> Figure:
    """FSS collapse (paper Fig. 9): scaled y vs x = (φ − φ_c∞) L^{1/ν}; inset: raw data."""
    sc = _fss.scaled_variables(data, quantity, fit.phi_c, fit.nu, fit.ratio)
    fig, ax = _figure()
    ax = ax[0, 0]
    for i, L in enumerate(sorted(sc)):
        x, y, dy = sc[L]
        ax.errorbar(x, y, yerr=dy, fmt="o", mfc="none", c=f"C{i}", label=rf"$L$={L:.1f}")
    ylab = {
        "order": r"$f\,L^{\beta/\nu}$",
        "susceptibility": r"$\chi\,L^{-\gamma/\nu}$",
        "correlation_length": r"$\xi/L$",
    }[quantity]
    ax.set_xlabel(r"$(\phi-\phi_{c\infty})\,L^{1/\nu}$")
    ax.set_ylabel(ylab)
    rat = {"order": r"\beta/\nu", "susceptibility": r"\gamma/\nu", "correlation_length": "1"}[
        quantity
    ]
    ax.set_title(
        rf"$\phi_c$={fit.phi_c:.4f}$\pm${fit.phi_c_err:.4f}, $\nu$={fit.nu:.2f}$\pm${fit.nu_err:.2f}, "
        rf"${rat}$={fit.ratio:.3f}$\pm${fit.ratio_err:.3f}, S={fit.quality:.2f}",
        fontsize=7,
    )
    ins = ax.inset_axes([0.08, 0.55, 0.35, 0.38])
    for i, L in enumerate(sorted(data, key=float)):
        phi, v, _ = data[L]
        ins.plot(phi, v, "o-", ms=2, lw=0.6, c=f"C{i}")
    ins.tick_params(labelsize=6)
    ax.legend(loc="lower right")
    return _finish(fig, path)


@_styled
def plot_pair_correlation(
    gr: PairCorrelation | Mapping[str, PairCorrelation],
    xi: CorrelationLength | Mapping[str, CorrelationLength] | None = None,
    *,
    path: str | None = None,
) -> Figure:
    """g(r) (paper Fig. 8); inset: g − 1 on a semi-log scale with the fit A e^{B r} and ξ."""
    grs = gr if isinstance(gr, Mapping) else {None: gr}
    xis = xi if isinstance(xi, Mapping) else {k: xi for k in grs}
    fig, ax = _figure()
    ax = ax[0, 0]
    ins = ax.inset_axes([0.5, 0.5, 0.45, 0.42])
    for i, (lab, g) in enumerate(grs.items()):
        ax.plot(g.r, g.g, "-", c=f"C{i}", lw=0.9, label=lab)
        pos = g.g - 1 > 0
        ins.semilogy(g.r[pos], g.g[pos] - 1, ".", ms=2, c=f"C{i}")
        x = xis.get(lab)
        if x is not None:
            rr = np.linspace(x.window[0], max(x.window[1], x.xi), 100)
            ins.semilogy(rr, x.A * np.exp(x.B * rr), "-", c=f"C{i}", lw=0.8)
            ins.axvline(x.xi, ls=":", c=f"C{i}", lw=0.8)
    ins.axhline(0.01, c="0.5", lw=0.5)
    ins.set_xlabel(r"$r$", fontsize=7)
    ins.set_ylabel(r"$g-1$", fontsize=7)
    _tidy_inset(ins)
    ax.axhline(1.0, c="0.5", lw=0.5)
    ax.set_xlabel(r"$r$")
    ax.set_ylabel(r"$g(r)$")
    if any(k is not None for k in grs):
        ax.legend(loc="lower right")
    return _finish(fig, path)


@_styled
def plot_velocity_correlation(
    vc: VelocityCorrelation | Mapping[str, VelocityCorrelation],
    *,
    normalised: bool = False,
    path: str | None = None,
) -> Figure:
    """C_vy(r) (paper appendix, Fig. 11): paper normalisation, or ``c_norm`` if ``normalised``."""
    vcs = vc if isinstance(vc, Mapping) else {None: vc}
    fig, ax = _figure()
    ax = ax[0, 0]
    for i, (lab, v) in enumerate(vcs.items()):
        y = v.c_norm if normalised else v.c
        ax.plot(v.r, y, "-", c=f"C{i}", lw=0.9, label=lab)
        if not normalised and np.all(np.isfinite(v.c_err)):
            ax.fill_between(v.r, v.c - v.c_err, v.c + v.c_err, color=f"C{i}", alpha=0.2, lw=0)
    ax.axhline(0.0, c="0.5", lw=0.5)
    ax.set_xlabel(r"$r$")
    ax.set_ylabel(r"$C_{v_y}(r)/\langle v_y^2\rangle$" if normalised else r"$C_{v_y}(r)$")
    if any(k is not None for k in vcs):
        ax.legend()
    return _finish(fig, path)
