"""Build notebooks/fss_percolation.ipynb: run each code cell, store its printed output and its figure.

    python scripts/make_fss_notebook.py
"""
import contextlib, io, json, sys
sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parents[1]))
cells = [
("markdown", """# Finite-size scaling on a system with exactly known exponents: 2D site percolation

`analysis.scaling.fit_collapse` fits φ_c∞, ν and β/ν (or γ/ν) by minimising the Houdayer-Hartmann
collapse quality S. Here it is checked on site percolation on the square lattice, where
p_c = 0.592746, ν = 4/3, β/ν = 5/48 ≈ 0.104 and γ/ν = 43/24 ≈ 1.79 are exact. The CI test
(`tests/test_scaling.py`) runs a small version; this notebook uses larger lattices.
`BIG = False` gives a quick small run."""),
("code", """import numpy as np
from analysis.scaling import PERCOLATION_2D, fit_collapse, site_percolation_dataset
BIG = True
sizes = [32, 48, 64, 96, 128] if BIG else [16, 24, 32, 48, 64]
n_samples = 400 if BIG else 200
p = np.linspace(0.55, 0.64, 19)
print(PERCOLATION_2D)"""),
("code", """import time
t = time.perf_counter()
order = site_percolation_dataset(sizes, p, n_samples, quantity="order", seed=1)
fit = fit_collapse(order, "order", n_boot=20)  # default error: bootstrap of global refits (calibrated)
print(f"order parameter: p_c = {fit.phi_c:.4f} ± {fit.phi_c_err:.4f}  (exact 0.5927)")
print(f"                 nu  = {fit.nu:.3f} ± {fit.nu_err:.3f}      (exact 1.333)")
print(f"                 beta/nu = {fit.ratio:.3f} ± {fit.ratio_err:.3f} (exact 0.104)")
print(f"                 S = {fit.quality:.2f}; {time.perf_counter() - t:.0f} s")"""),
("code", """t = time.perf_counter()
chi = site_percolation_dataset(sizes, p, n_samples, quantity="susceptibility", seed=2)
fit_chi = fit_collapse(chi, "susceptibility", n_boot=20)
print(f"susceptibility: p_c = {fit_chi.phi_c:.4f} ± {fit_chi.phi_c_err:.4f}, nu = {fit_chi.nu:.3f} ± {fit_chi.nu_err:.3f}, "
      f"gamma/nu = {fit_chi.ratio:.3f} ± {fit_chi.ratio_err:.3f} (exact 1.792); S = {fit_chi.quality:.2f}; "
      f"{time.perf_counter() - t:.0f} s")"""),
("code", """import matplotlib
matplotlib.use("Agg")
from analysis.figures import plot_fss_collapse
fig = plot_fss_collapse(order, "order", fit, path="fss_percolation_order.png")
print("figure written: fss_percolation_order.png")"""),
("markdown", """Reading: the finite sizes bias β/ν upwards at these L (corrections to scaling); ν and p_c are
recovered within about one error bar. In the paper's range of sizes (L = √1000 … √8000) φ_c and β/ν are
strongly correlated. The errors are the default rule's (a bootstrap of global refits, scaled by
max(S_min, 1)): on site percolation its 68 % interval for p_c covered the exact value in 81 ± 10 % of data
sets, the curvature rule's in 31 % (RESULTS.md, "Coverage of the collapse-fit errors")."""),
]


def build(out_dir):
    """Execute every code cell (in one namespace, in ``out_dir``), store printed output and the figures the
    cells write (``FIGURES``) as image outputs, and write the notebook."""
    import base64
    import os
    from pathlib import Path

    nb = {"cells": [], "metadata": {"kernelspec": {"display_name": "Python 3", "language": "python", "name": "python3"},
          "language_info": {"name": "python", "version": "3.11"}}, "nbformat": 4, "nbformat_minor": 5}
    glb = {}
    os.chdir(str(out_dir))
    for k, (kind, src) in enumerate(cells):
        cell = {"cell_type": kind, "metadata": {}, "source": src.splitlines(keepends=True), "id": f"c{k}"}
        if kind == "code":
            buf = io.StringIO()
            with contextlib.redirect_stdout(buf):
                exec(src, glb)
            cell["outputs"] = [{"output_type": "stream", "name": "stdout", "text": buf.getvalue().splitlines(keepends=True)}]
            for png in FIGURES:
                if png in src and Path(png).exists():
                    cell["outputs"].append({"output_type": "display_data", "metadata": {},
                                            "data": {"image/png": base64.b64encode(Path(png).read_bytes()).decode()}})
            cell["execution_count"] = k
            print(buf.getvalue(), file=sys.stderr)
        nb["cells"].append(cell)
    json.dump(nb, open("fss_percolation.ipynb", "w"), indent=1)


FIGURES = ["fss_percolation_order.png"]


def main(argv=None):
    from pathlib import Path

    from jaxsusp.config import script_parser

    script_parser(__doc__, []).parse_args(argv)
    build(Path(__file__).resolve().parents[1] / "notebooks")


if __name__ == "__main__":
    from jaxsusp.config import script_main

    raise SystemExit(script_main(main))
