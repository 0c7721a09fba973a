"""Every figure function returns a Figure with the expected panels and writes a PNG.

The fits feeding the figures are built from synthetic data (no JAX compilation here: the
Maron-Pierce result is a hand-made MaronPierceFit)."""

import numpy as np
import pytest
from matplotlib.figure import Figure

from analysis import critical as cr
from analysis import figures as fg
from analysis import scaling as fss
from analysis import structure as stc
from analysis.rheology import MaronPierceFit, maron_pierce
from jaxsusp.lees_edwards import Box


def _n_axes(fig):
    """Main axes plus their insets."""
    return len(fig.axes) + sum(len(a.child_axes) for a in fig.axes)


def _png_ok(path):
    data = path.read_bytes()
    return data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 2000


def test_maron_pierce_figure(tmp_path):
    phi = np.linspace(0.6, 0.8, 10)
    fit = MaronPierceFit(
        0.822,
        0.002,
        2.0,
        0.05,
        1.0,
        0.0,
        np.nan,
        np.nan,
        np.nan,
        np.zeros((3, 3)),
        8.0,
        1.0,
        10,
        0.0,
        False,
    )
    eta = maron_pierce(phi, 0.822, 2.0)
    fig = fg.plot_maron_pierce(phi, eta, fit, eta_err=0.05 * eta, path=tmp_path / "mp.png")
    assert isinstance(fig, Figure) and _n_axes(fig) == 2  # main + inset
    assert _png_ok(tmp_path / "mp.png")


def test_order_susceptibility_and_master_figures(tmp_path):
    phi = np.linspace(0.78, 0.80, 11)
    chi = np.exp(3.0 - (phi - 0.7905) ** 2 / (2 * 0.004**2))
    cp = cr.fit_phi_c(phi, chi, chi_err=0.05 * chi, n_boot=50)
    f = 0.5 * (1 + np.tanh((phi - 0.7905) / 0.004))
    bf = cr.fit_beta(phi, f, cp.phi_c, window=(1e-4, 0.01), n_boot=20)
    fig = fg.plot_order_susceptibility(
        phi,
        f,
        chi,
        f_err=0.01 + 0 * f,
        chi_err=0.05 * chi,
        critical=cp,
        beta_fit=bf,
        path=tmp_path / "fchi.png",
    )
    assert _n_axes(fig) == 2 and _png_ok(tmp_path / "fchi.png")
    curves = {"a": (phi, f, 0.01 + 0 * f, cp.phi_c), "b": (phi + 0.002, f, None, cp.phi_c + 0.002)}
    fig = fg.plot_master_curves(curves, kind="order", power_law=bf, path=tmp_path / "master_f.png")
    assert _n_axes(fig) == 2 and _png_ok(tmp_path / "master_f.png")
    chis = {"a": (phi, chi, 0.05 * chi, 0.7905)}
    fig = fg.plot_master_curves(chis, kind="susceptibility", path=tmp_path / "master_chi.png")
    assert _n_axes(fig) == 1 and _png_ok(tmp_path / "master_chi.png")
    with pytest.raises(ValueError, match="kind"):
        fg.plot_master_curves(chis, kind="xi")


@pytest.mark.slow  # heavy (30-60 s); the path it drives is covered in the default run: CI's 20-minute budget
def test_fss_collapse_figure(tmp_path):
    rng = np.random.default_rng(0)
    data = {}
    for L in (16.0, 32.0, 64.0):
        x = np.linspace(-2, 2, 10) + rng.uniform(-0.1, 0.1, 10)
        y = L ** (-0.1) * (0.5 * (1 + np.tanh(x)) + 0.3)
        data[L] = (0.795 + x / L**0.75, y, 0.01 * y)
    fit = fss.fit_collapse(data, "order")
    fig = fg.plot_fss_collapse(data, "order", fit, path=tmp_path / "fss.png")
    assert _n_axes(fig) == 2 and _png_ok(tmp_path / "fss.png")


def test_structure_figures(tmp_path):
    rng = np.random.default_rng(1)
    L = 20.0
    pos = rng.uniform(0, L, (2, 300, 2))
    gr = stc.pair_correlation(pos, Box(L, L, 0.2), n_bins=40)
    r = gr.r
    g_syn = 1 + 0.8 * np.exp(-0.4 * r)
    xi = stc.correlation_length(r, g_syn, window=(1.0, 10.0))
    syn = gr._replace(g=g_syn)
    fig = fg.plot_pair_correlation(
        {"N=300": syn, "ideal": gr}, {"N=300": xi}, path=tmp_path / "gr.png"
    )
    assert _n_axes(fig) == 2 and _png_ok(tmp_path / "gr.png")
    vel = rng.standard_normal(pos.shape)
    vc = stc.velocity_correlation(pos, vel, Box(L, L, 0.2), n_bins=20)
    fig = fg.plot_velocity_correlation({"poly": vc, "bidi": vc}, path=tmp_path / "cvy.png")
    assert _n_axes(fig) == 1 and _png_ok(tmp_path / "cvy.png")
    fig = fg.plot_velocity_correlation(vc, normalised=True)
    assert isinstance(fig, Figure)
