"""Issue 31, a user's first hour: every CLI error is one line and exit 2, every script answers --help, the figures
say what they draw, and a run's reported strain is where it ended."""

import contextlib
import errno
import io
import json
import os
import runpy
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

import jaxsusp
from jaxsusp import Scene, run
from jaxsusp.cli import main

ROOT = Path(__file__).resolve().parents[1]


def _cli(argv, capsys):
    rc = main(argv)
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def _one_error_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("jaxsusp: error: "), err
    assert "Traceback" not in err
    return lines[0]


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.strip() == f"jaxsusp {jaxsusp.__version__}"


def test_help_shows_defaults_and_the_presets_with_alpha(capsys):
    with pytest.raises(SystemExit):
        main(["demo", "--help"])
    out = capsys.readouterr().out
    assert "(default: 200)" in out and "(default: bidisperse-normal-0.2)" in out
    assert "normal-0.2" in out and "α = 0.133" in out and "lognormal-0.448" in out and "α = 0.374" in out


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "r.h5"
    res = run(Scene(n=20, phi=0.5), 0.004, out, chunk=5, snapshot_interval=0.001)
    return out, res


def test_cli_errors_are_one_line_and_exit_2(tmp_path, capsys, small_run):
    not_h5 = tmp_path / "notes.h5"
    not_h5.write_text("not an HDF5 file")
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f.create_group("data")
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    run_file, _ = small_run
    cases = [
        (["analyse", str(tmp_path / "missing.h5")], "missing.h5: no such file"),
        (["analyse", str(not_h5)], "not an HDF5 file"),
        (["analyse", str(foreign)], "not a jaxsusp trajectory (an HDF5 file without attribute 'scene'"),
        (["analyse", str(tmp_path / "no_such_folder")], "no such file or folder"),
        (["analyse", str(run_file), "--transient", "5", "--out", str(tmp_path / "an")], "leaves no steady window"),
        (["export", str(foreign), "--format", "lfdem"], "not a jaxsusp trajectory"),
        (["demo", "--out", str(a_file)], "is an existing file; give a folder"),
        (["demo", "--out", str(tmp_path / "d"), "--phi", "1.5"], "phi must be in (0, 0.9]"),
    ]
    for argv, needle in cases:
        rc, out, err = _cli(argv, capsys)
        line = _one_error_line(err)
        assert rc == 2 and needle in line, (argv, err)
    assert not (tmp_path / "an" / "table.json").exists()


def test_analyse_refuses_to_overwrite_silently(tmp_path, capsys, small_run):
    run_file, _ = small_run
    out = tmp_path / "an"
    rc, stdout, err = _cli(["analyse", str(run_file), "--out", str(out), "--transient", "0.001"], capsys)
    assert rc == 0, err
    wrote = [ln for ln in stdout.splitlines() if ln.startswith("wrote ")]
    assert wrote and "and figures" not in wrote[0]
    for name in wrote[0][len("wrote "):].split(", "):
        assert Path(name).exists(), name  # it says what it wrote, and only that
    rc, _, err = _cli(["analyse", str(run_file), "--out", str(out)], capsys)
    assert rc == 2 and "already holds an analysis" in _one_error_line(err)
    rc, _, err = _cli(["analyse", str(run_file), "--out", str(out), "--overwrite", "--transient", "0.001"], capsys)
    assert rc == 0, err


def test_an_unwritable_output_names_the_users_path(tmp_path, monkeypatch, capsys):
    from jaxsusp import lock

    real_open = os.open

    def read_only(path, flags, *a):
        if str(path).endswith(".lock"):
            raise OSError(errno.EROFS, "Read-only file system", str(path))
        return real_open(path, flags, *a)

    monkeypatch.setattr(lock.os, "open", read_only)
    out = tmp_path / "o6.h5"
    with pytest.raises(lock.OutputLockedError, match=r"cannot write the output '.*o6\.h5': Read-only file system"):
        run(Scene(n=20, phi=0.5), 0.001, out)
    rc, _, err = _cli(["demo", "--out", str(tmp_path / "ro"), "--n", "20", "--strain", "0.001"], capsys)
    assert rc == 2 and "cannot write the output" in _one_error_line(err) and "run.h5" in err


def test_an_output_under_a_file_names_the_folder_it_cannot_create(tmp_path):
    from jaxsusp.runner import OutputError

    (tmp_path / "plain").write_text("a file, not a folder")
    out = tmp_path / "plain" / "sub" / "run.h5"
    with pytest.raises(OutputError, match=r"cannot create the folder '.*plain/sub' for the output '.*run\.h5'"):
        run(Scene(n=20, phi=0.5), 0.001, out)


def test_an_output_that_is_a_folder_is_refused_by_name(tmp_path):
    with pytest.raises(ValueError, match=r"is a folder; give the path of the run's HDF5 file"):
        run(Scene(n=20, phi=0.5), 0.001, tmp_path)


def test_run_result_strain_is_where_the_run_ended(small_run):
    path, res = small_run
    with h5py.File(path) as f:
        end = float(f["checkpoint/.box.strain"][()])
        s, g, dt = (f["rheology"][k][()] for k in ("strain", "shear_rate", "dt"))
    assert res.strain == end >= 0.004
    assert end == pytest.approx(s[-1] + g[-1] * dt[-1], rel=1e-9)  # the last step's start plus its increment


def test_overlap_message_is_not_a_rounding_artefact():
    from jaxsusp.runner import above_bound

    assert above_bound(0.1004, 0.1) == "0.1004" and above_bound(0.139, 0.1) == "0.139" and above_bound(0.10000004, 0.1) == "0.10000004"


def test_progress_without_a_terminal_is_plain_lines_and_excludes_compilation():
    from jaxsusp.runner import _Progress

    buf = io.StringIO()  # not a terminal
    p = _Progress(buf, 1.0, every=0.0)
    p.update(0.01, 10.0, 50)  # the first chunk (compilation inside): no estimate from it
    p.update(0.5, 10.0, 100)
    p.update(1.0, 10.0, 150, final=True)
    text = buf.getvalue()
    assert "\r" not in text and len(text.splitlines()) == 3
    assert "time left: after the first chunks" in text.splitlines()[0] and " s left" in text.splitlines()[1]


def _run_script_help(path: Path) -> tuple[int, str]:
    rc, out, err = _run_script(path, ["--help"])
    return rc, out + err


@pytest.mark.parametrize("script", sorted(p.name for p in (ROOT / "scripts").glob("*.py")))
def test_every_script_answers_help(script):
    rc, out = _run_script_help(ROOT / "scripts" / script)
    assert rc == 0 and "usage:" in out, out[-500:]


def _run_script(path, argv):
    """Run a script in-process (as ``python script argv``): (exit status, stdout, stderr); -1 if it never exits."""
    saved, cwd, sys_path = sys.argv, os.getcwd(), list(sys.path)
    out, err = io.StringIO(), io.StringIO()
    try:
        sys.argv = [str(path), *argv]
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            runpy.run_path(str(path), run_name="__main__")
        return -1, out.getvalue(), err.getvalue()
    except SystemExit as e:
        return int(e.code or 0), out.getvalue(), err.getvalue()
    finally:
        sys.argv, sys.path[:] = saved, sys_path
        os.chdir(cwd)


@pytest.mark.parametrize("script", sorted(p.name for p in (ROOT / "scripts").glob("*.py")))
def test_every_script_ends_through_the_shared_error_handler(script):
    """A script's entry point is ``script_main`` (one line ``<script>: error: ...`` for bad input), not a bare
    ``main()`` whose errors reach the user as tracebacks."""
    text = (ROOT / "scripts" / script).read_text()
    entry = text.split('if __name__ == "__main__":')[-1]
    assert "raise SystemExit(script_main(main))" in entry, script


def test_a_campaign_script_given_bad_input_says_so_in_one_line(tmp_path, monkeypatch):
    """The Fig. 10 path for a new material (README): a missing config, a TOML typo and a wrong field each end
    as one line naming the file or the field, exit status 2; JAXSUSP_TRACEBACK=1 gives the traceback."""
    script = ROOT / "scripts" / "rigidity_campaign.py"
    monkeypatch.delenv("JAXSUSP_TRACEBACK", raising=False)
    rc, _, err = _run_script(script, ["list", str(tmp_path / "nope.toml")])
    assert rc == 2 and err.strip() == f"rigidity_campaign.py: error: {tmp_path / 'nope.toml'}: no such file or folder"
    bad = tmp_path / "bad.toml"
    bad.write_text('[campaign]\nname = "t"\n[[points]]\nsizes = ["normal-0.2"\n')
    rc, _, err = _run_script(script, ["list", str(bad)])
    assert rc == 2 and len(err.strip().splitlines()) == 1 and f"{bad}: not valid TOML" in err, err
    bad.write_text(f'[campaign]\nname = "t"\nruns = "{tmp_path}"\n[scene]\nn = 100\n'
                   '[[points]]\nsizes = ["normal-0.2"]\nphi = ["0.8"]\n')
    rc, _, err = _run_script(script, ["list", str(bad)])
    assert rc == 2 and err.strip() == "rigidity_campaign.py: error: [[points]] table 1: phi must be a number, got '0.8'"
    monkeypatch.setenv("JAXSUSP_TRACEBACK", "1")
    with pytest.raises(ValueError, match="phi must be a number"):
        _run_script(script, ["list", str(bad)])


def test_script_main_maps_interrupts_and_passes_exit_codes(capsys):
    from jaxsusp.config import script_main

    def interrupted():
        raise KeyboardInterrupt

    assert script_main(interrupted, prog="p") == 130 and capsys.readouterr().err.startswith("p: interrupted")
    assert script_main(lambda: 3, prog="p") == 3 and script_main(lambda: None, prog="p") == 0

    def crashes():
        raise RuntimeError("a bug, not bad input")

    with pytest.raises(RuntimeError):  # a bug keeps its traceback
        script_main(crashes, prog="p")


def test_snapshot_figure_legend_and_title_say_what_is_drawn(small_run):
    import matplotlib

    matplotlib.use("Agg")
    from analysis.snapshots import FIG1B_COLORS, analyze_snapshot, plot_snapshot
    from analysis.trajectory import iter_snapshots
    from jaxsusp.lees_edwards import Box

    path, _ = small_run
    snap = list(iter_snapshots(path))[-1]
    rig = analyze_snapshot(snap.positions, snap.radii, snap.box, snap.pairs, snap.states)
    ax = plot_snapshot(snap.positions, snap.radii, Box(*snap.box), rig, title="t")
    leg = ax.get_legend()
    labels = [t.get_text() for t in leg.get_texts()]
    assert labels == ["rigid (pebble game)", "frictional contact, not rigid", "no frictional contact"]
    colours = [tuple(h.get_facecolor()) for h in leg.legend_handles]
    assert colours == [matplotlib.colors.to_rgba(FIG1B_COLORS[k]) for k in ("rigid", "frictional", "other")]


def test_demo_figures_have_legends_titles_and_the_window(tmp_path, monkeypatch):
    """The demo's two figures, read back from the artists matplotlib drew (savefig is intercepted)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    saved = {}
    real = Figure.savefig

    def keep(self, fname, *a, **k):
        saved[Path(str(fname)).name] = self
        return real(self, fname, *a, **k)

    monkeypatch.setattr(Figure, "savefig", keep)
    assert main(["demo", "--out", str(tmp_path), "--n", "40", "--phi", "0.72", "--strain", "0.01"]) == 0
    snap = saved["snapshot.png"].axes[0]
    assert [t.get_text() for t in snap.get_legend().get_texts()][0] == "rigid (pebble game)"
    title = snap.get_title()
    for needle in ("N = 40", "φ = 0.72", "σ = 100", "strain", "f_rig", "α = 0.133"):
        assert needle in title, title
    rh = saved["rheology.png"].axes[0]
    labels = [t.get_text() for t in rh.get_legend().get_texts()]
    assert "averaging window" in labels and any(lbl.startswith("steady") and "±" in lbl for lbl in labels)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert np.isfinite(summary["eta_r"]) and summary["eta_r"] > 1
    for name in ("run.h5", "snapshot.png", "rheology.png"):
        assert (tmp_path / name).stat().st_size > 1000
    steady = [ln for ln in rh.get_lines() if ln.get_label().startswith("steady")][0]
    assert np.allclose(steady.get_ydata(), summary["eta_r"])
    fig = saved["rheology.png"]
    fig.canvas.draw()
    box = rh.title.get_window_extent()
    assert box.x0 >= 0 and box.x1 <= fig.bbox.width  # the title fits the figure
