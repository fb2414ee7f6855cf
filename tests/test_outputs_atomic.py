"""Outputs (issue 16, items 4-6 and the unwritable outputs of 9): nothing written is lost.

A folder is replaced only if avc wrote it for the same command and it holds nothing else; a
failed run never replaces a good report unless asked; an output naming an input is refused;
the outputs of one command are committed together or not at all; an output that cannot be
written is refused, in one line with status 2, before any work.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from avc.cli import main
from avc.errors import InvalidRequestError
from avc.io.files import MARKER, Outputs, atomic_write, folder_owner, write_marker

ROOT = Path(__file__).resolve().parent.parent
PLATE = str(ROOT / "models" / "aluminium_plate.toml")        # no electrodes: the FRF step fails
FAST = ["--quick", "--quiet", "--set", "modal.modes=3", "--set", "run.mode_pictures=0"]


def _avc(args, cwd, timeout=120):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "avc", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)


def _frf_csv(path):
    f = np.geomspace(45, 2000, 200)
    s = 2j * np.pi * f
    h = 1 / ((s / 600) ** 2 + 0.02 * s / 600 + 1)
    path.write_text("freq_hz,re,im\n" + "".join(f"{a},{b.real},{b.imag}\n" for a, b in zip(f, h)))
    return path


def _snapshot(folder: Path) -> dict:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_an_output_naming_an_input_is_refused(tmp_path):
    """``avc fit f.csv -o X`` where X is the measured data under another name (a hard link):
    refused, the data intact."""
    data = _frf_csv(tmp_path / "f.csv")
    before = data.read_bytes()
    os.link(data, tmp_path / "same.json")
    r = _avc(["fit", "f.csv", "--poles", "2", "-o", "same.json"], tmp_path)
    assert r.returncode == 2 and "names an input" in r.stderr
    assert data.read_bytes() == before


def test_a_failing_plot_leaves_every_output_as_it_was(tmp_path, monkeypatch, capsys):
    """``avc fit -o fit.json --plot p.png`` whose plot fails (a full disk): fit.json keeps its old
    content, no temporary file is left, one error line, status 2."""
    import avc.plots.identify as plots
    _frf_csv(tmp_path / "f.csv")
    (tmp_path / "fit.json").write_text("old")

    def full(*args, **kwargs):
        raise OSError(28, "No space left on device", str(tmp_path / "p.png"))
    monkeypatch.setattr(plots, "plot_fit", full)
    monkeypatch.chdir(tmp_path)
    assert main(["fit", "f.csv", "--poles", "2", "-o", "fit.json", "--plot", "p.png"]) == 2
    assert (tmp_path / "fit.json").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.csv", "fit.json"]
    assert "No space left on device" in capsys.readouterr().err


def test_the_deck_and_its_bill_of_materials_go_together(tmp_path):
    """``-o x.cir`` beside a user's x.bom.csv: refused, both untouched; beside a BOM avc wrote:
    both replaced."""
    (tmp_path / "x.bom.csv").write_text("my own parts list\n")
    r = _avc(["netlist", "pd", "--kp", "2", "-o", "x.cir"], tmp_path)
    assert r.returncode == 2 and "not a bill of materials avc wrote" in r.stderr
    assert (tmp_path / "x.bom.csv").read_text() == "my own parts list\n" and not (tmp_path / "x.cir").exists()
    (tmp_path / "x.bom.csv").unlink()
    assert _avc(["netlist", "pd", "--kp", "2", "-o", "x.cir"], tmp_path).returncode == 0
    r = _avc(["netlist", "pd", "--kp", "3", "-o", "x.cir"], tmp_path)
    assert r.returncode == 0 and "R" in (tmp_path / "x.bom.csv").read_text()


def test_outputs_commit_all_or_none(tmp_path, monkeypatch):
    """Two outputs that existed: when moving the second into place fails, the first is put back;
    no temporary or backup file is left."""
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    a.write_text("old a")
    b.write_text("old b")
    real = os.replace

    def flaky(src, dst):
        if Path(dst) == b and "avc-old" not in str(src):       # the staged b, not b's backup
            raise OSError(5, "Input/output error", str(dst))
        return real(src, dst)
    with pytest.raises(OSError):
        with Outputs() as out:
            out.file(a, "-a")
            out.file(b, "-b")
            atomic_write(a, "new a")
            atomic_write(b, "new b")
            monkeypatch.setattr(os, "replace", flaky)
    monkeypatch.setattr(os, "replace", real)
    assert a.read_text() == "old a" and b.read_text() == "old b"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.txt"]


@pytest.mark.parametrize("args,expected", [
    (["fit", "f.csv", "--poles", "2", "-o", "/proc/none/f.json"], "cannot write in /proc"),
    (["fit", "f.csv", "--poles", "2", "-o", "adir.json"], "is a folder"),
    (["fit", "f.csv", "--poles", "2", "-o", "fifo.json"], "FIFO"),
    (["fit", "f.csv", "--poles", "2", "--plot", "f.csv/p.png"], "is not a folder"),
    (["modal", PLATE, "--export", "adir.vtu"], "is a folder"),
    (["modal", PLATE, "--export", "m.xyz"], ".vtu"),
    (["modal", PLATE, "--plot", "/proc/none.png"], "cannot write in /proc"),
    (["run", PLATE, "--out", "/proc/none"], "cannot write in /proc"),
    (["run", PLATE, "--out", "f.csv"], "not a folder"),
    (["tolerance", PLATE, "--out", "/proc/none"], "cannot write in /proc"),
    (["spice", "d.cir", "--tran", "1e-5,1e-3", "-o", "adir.json"], ".csv"),
])
def test_unwritable_outputs_are_refused_before_the_work(args, expected, tmp_path):
    """Item 9: -o, --export, --plot and --out that cannot be written: status 2, one line naming
    the option, nothing written (before: FileNotFoundError or IsADirectoryError tracebacks)."""
    _frf_csv(tmp_path / "f.csv")
    (tmp_path / "d.cir").write_text("* rc\n* output: out\nV1 in 0 DC 1\nR1 in out 1k\nC1 out 0 1u\n.end\n")
    (tmp_path / "adir.json").mkdir()
    (tmp_path / "adir.vtu").mkdir()
    os.mkfifo(tmp_path / "fifo.json")
    before = sorted(p.name for p in tmp_path.rglob("*"))
    r = _avc(args, tmp_path, timeout=60)
    assert r.returncode == 2, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and expected in r.stderr, r.stderr
    assert sorted(p.name for p in tmp_path.rglob("*")) == before


# --- folders avc owns -----------------------------------------------------------------------------

def _good_report(folder: Path):
    folder.mkdir()
    (folder / "report.md").write_text("# a good report\n")
    (folder / "results.json").write_text('{"exit_status": 0}\n')
    write_marker(folder, "run", "ok")
    return _snapshot(folder)


@pytest.mark.parametrize("case", ["user folder", "notes added", "file changed", "tolerance folder",
                                  "marker forged", "working folder"])
def test_run_replaces_only_a_report_avc_wrote(case, tmp_path, monkeypatch, capsys):
    """Item 4: ``avc run --out X`` refuses a folder of the user's (even with a results.json), an
    avc report with a note added or a file changed, a folder of another command, a hand-made
    marker and the working folder; each keeps every byte; the run never starts."""
    out = tmp_path / "rep"
    if case == "user folder":
        out.mkdir()
        (out / "results.json").write_text("{}")
        (out / "mine.txt").write_text("mine")
    else:
        _good_report(out)
    if case == "notes added":
        (out / "notes.txt").write_text("my notes")
    elif case == "file changed":
        (out / "report.md").write_text("# edited by hand\n")
    elif case == "tolerance folder":
        write_marker(out, "tolerance", "ok")
    elif case == "marker forged":
        doc = json.loads((out / MARKER).read_text())
        doc["status"] = "failed"
        (out / MARKER).write_text(json.dumps(doc))
    before = _snapshot(out)
    monkeypatch.chdir(out if case == "working folder" else tmp_path)
    target = "." if case == "working folder" else str(out)
    assert main(["run", PLATE, *FAST, "--out", target]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "--out" in err
    assert _snapshot(out) == before
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_a_failed_run_keeps_the_good_report(tmp_path, capsys):
    """Item 6: a run that fails next to a good report writes DIR-failed and keeps DIR; asked with
    --replace-failed it replaces DIR; a failed report is replaced by the next run without asking.
    Every folder written carries its marker, which folder_owner accepts."""
    out = tmp_path / "rep"
    good = _good_report(out)
    assert main(["run", PLATE, *FAST, "--out", str(out)]) == 2
    assert _snapshot(out) == good
    failed = tmp_path / "rep-failed"
    assert folder_owner(failed)["status"] == "failed" and (failed / "report.html").is_file()
    assert "the good report" in capsys.readouterr().err
    assert main(["run", PLATE, *FAST, "--out", str(out)]) == 2          # rep-failed replaced
    assert main(["run", PLATE, *FAST, "--replace-failed", "--out", str(out)]) == 2
    assert folder_owner(out)["status"] == "failed" and "steps" in json.loads((out / "results.json").read_text())
    assert main(["run", PLATE, *FAST, "--out", str(out)]) == 2          # failed over failed: replaced
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep", "rep-failed"]


def test_bad_run_options_are_refused_before_any_work(tmp_path, capsys):
    """Item 6: ``--set run.ms_max=0.5`` (Ms is never below 1) and friends are refused at once,
    the good report untouched."""
    out = tmp_path / "rep"
    good = _good_report(out)
    for option in ("run.ms_max=0.5", "run.points=1.5", "run.fmin_hz=3000", "run.zeros=9", "run.dt_s=-1",
                   "run.steps=1e12", "run.kd_max=0"):
        assert main(["run", PLATE, "--quiet", "--set", option, "--out", str(out)]) == 2, option
        assert f"--set run.{option.split('=')[0][4:]}" in capsys.readouterr().err
    assert _snapshot(out) == good


def test_tolerance_refuses_a_folder_it_did_not_write(tmp_path):
    """The same rule for ``avc tolerance --out``, checked before the Monte Carlo starts."""
    (tmp_path / "mc").mkdir()
    (tmp_path / "mc" / "results.json").write_text("{}")
    (tmp_path / "mc" / "notes.md").write_text("mine")
    r = _avc(["tolerance", PLATE, "--samples", "2", "--out", "mc"], tmp_path, timeout=60)
    assert r.returncode == 2 and "not a folder avc wrote" in r.stderr
    assert (tmp_path / "mc" / "notes.md").read_text() == "mine"


def test_an_input_inside_the_output_folder_is_refused(tmp_path):
    """``avc run rep/model.toml --out rep``: replacing rep would delete the model."""
    out = tmp_path / "rep"
    _good_report(out)
    model = out / "model.toml"
    model.write_text(Path(PLATE).read_text())
    write_marker(out, "run", "ok")
    with pytest.raises(InvalidRequestError, match="holds an input"):
        Outputs(inputs=[model]).folder(out, "run")


def test_matrix_folders_follow_the_same_rule(tmp_path):
    """``write_matrices`` into a folder of the user's is refused; its own folder is replaced whole."""
    import scipy.sparse as sp

    from avc.io.matrices import MatrixSet, read_matrices, write_matrices
    mset = MatrixSet(sp.identity(3, format="csr"), sp.identity(3, format="csr"), np.zeros(3),
                     np.arange(3), np.zeros(3, int), np.zeros((3, 3)))
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "K.txt").write_text("my own stiffness\n")
    with pytest.raises(InvalidRequestError, match="not a folder avc wrote"):
        write_matrices(mine, mset, "mul2")
    assert (mine / "K.txt").read_text() == "my own stiffness\n"
    out = write_matrices(tmp_path / "set", mset, "mtx")
    write_matrices(out, mset, "mul2")                       # avc's own folder: replaced whole
    assert not (out / "K.mtx").exists() and read_matrices(out).n == 3
