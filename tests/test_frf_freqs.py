"""``avc frf --freqs FILE|LIST`` and ``api.frf(freqs_hz=...)``: the model at given frequencies."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings

import numpy as np
import pytest

from avc import api
from avc.cli import main as cli_main
from avc.errors import DataFileError, InvalidRequestError
from avc.io.frf import read_frf, read_frequencies, write_frf
from avc.systems.frequency import ResponseData

COARSE = ["--set", "beam.breaks_mm=[0, 8, 28, 48, 68, 88, 108]", "--set", "section.nx=3"]
COARSE_API = [("beam.breaks_mm", [0, 8, 28, 48, 68, 88, 108]), ("section.nx", 3)]
GRID = np.geomspace(100.0, 1000.0, 3)         # what --fmin 100 --fmax 1000 -n 3 evaluates


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        yield


def frf_json(models_dir, capsys, *extra):
    assert cli_main(["frf", str(models_dir / "thesis_plate.toml"), *COARSE, "--rayleigh", "4.5,2.25e-6",
                     "--json", *extra]) == 0
    doc = json.loads(capsys.readouterr().out)
    return np.array(doc["freq_hz"]), np.array(doc["re"]) + 1j * np.array(doc["im"])


def test_freqs_list_and_files_give_the_grid_response(models_dir, tmp_path, capsys):
    # The same three frequencies as a grid (--fmin/--fmax/-n), a comma list, a one-per-line file with
    # a comment and blank lines, and a measured FRF file (CSV freq_hz,re,im, and UFF 58): the same
    # response, to 1e-12 (one computation; the fast method keeps the same modes for the same band)
    f, h = frf_json(models_dir, capsys, "--fmin", "100", "--fmax", "1000", "-n", "3")
    np.testing.assert_allclose(f, GRID, rtol=1e-15)
    listed = ",".join(repr(float(x)) for x in GRID)
    plain = tmp_path / "freqs.txt"
    plain.write_text("# measured at\n\n" + "\n".join(repr(float(x)) for x in GRID) + "\n")
    measured = ResponseData(np.ones((1, 1, 3), complex), 2 * np.pi * GRID, ["u"], ["y"])
    csv, uff = write_frf(tmp_path / "measured.csv", measured), write_frf(tmp_path / "measured.uff", measured)
    for source in (listed, str(plain), str(csv), str(uff)):
        f2, h2 = frf_json(models_dir, capsys, "--freqs", source)
        np.testing.assert_allclose(f2, GRID, rtol=1e-12)
        np.testing.assert_allclose(h2, h, rtol=1e-12)


def test_freqs_file_readers_name_the_file_and_line(tmp_path):
    path = tmp_path / "f.csv"
    path.write_text("freq_hz,re,im\n10,1,0\n20,1,0\n")
    assert read_frequencies(path).tolist() == [10.0, 20.0]            # header, other columns ignored
    for text, line, message in [("10\n20\nabc\n", 3, "expected a frequency in Hz"),
                                ("10\n20\n15\n", 3, "is below the previous"),
                                ("# c\n10\n10\n", 3, "duplicate frequency"),
                                ("10\n-5\n", 2, "not a finite non-negative number"),
                                ("10\nnan\n", 2, "not a finite non-negative number"),
                                ("1e13\n", 1, "not a finite non-negative number")]:
        path.write_text(text)
        with pytest.raises(DataFileError, match=message) as err:
            read_frequencies(path)
        assert err.value.line == line and err.value.file == str(path)
    path.write_text("# nothing\nfreq_hz\n")
    with pytest.raises(DataFileError, match="no frequencies"):
        read_frequencies(path)


@pytest.mark.parametrize("extra, message", [
    (["--freqs", "100,50"], "--freqs (point 2)"),
    (["--freqs", "100,inf"], "--freqs (point 2)"),
    (["--freqs", "100,2OO"], "'2OO' is not a frequency"),
    (["--freqs", "missing.csv"], "missing.csv"),
    (["--freqs", "100,200", "--fmin", "10"], "--freqs"),
    (["--freqs", "100,200", "-n", "10"], "not both; -n given"),
])
def test_freqs_errors_exit_2_in_one_line_before_any_work(models_dir, tmp_path, extra, message):
    out = tmp_path / "frf.csv"
    proc = subprocess.run([sys.executable, "-m", "avc", "frf", str(models_dir / "thesis_plate.toml"), *COARSE,
                           "-o", str(out), *extra], capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_freqs_file_is_never_replaced_by_the_output(models_dir, tmp_path):
    # -o naming the --freqs file (a measured FRF) is refused and the measurement is kept byte for byte
    measured = write_frf(tmp_path / "measured.csv",
                         ResponseData(np.ones((1, 1, 2), complex), 2 * np.pi * GRID[:2], ["u"], ["y"]))
    before = measured.read_bytes()
    proc = subprocess.run([sys.executable, "-m", "avc", "frf", str(models_dir / "thesis_plate.toml"), *COARSE,
                           "--freqs", str(measured), "-o", str(measured)], capture_output=True, text=True)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
    assert measured.read_bytes() == before


def test_api_frf_takes_freqs_hz_numbers_and_files(models_dir, tmp_path):
    # api.frf(freqs_hz=) as numbers and as a file give the CLI's frequencies; f_hz= (the old name)
    # still works, with a DeprecationWarning; bad values are refused naming freqs_hz and the position
    model = api.build(models_dir / "thesis_plate.toml", COARSE_API, progress=False)
    a = api.frf(model, freqs_hz=list(GRID), progress=False)
    path = tmp_path / "f.txt"
    path.write_text("\n".join(repr(float(x)) for x in GRID))
    b = api.frf(model, freqs_hz=path, progress=False)
    with pytest.warns(DeprecationWarning, match="freqs_hz"):
        c = api.frf(model, f_hz=GRID, progress=False)
    for r in (b, c):
        np.testing.assert_array_equal(r.f_hz, a.f_hz)
        np.testing.assert_allclose(r.response, a.response, rtol=1e-12)
    assert read_frf(write_frf(tmp_path / "out.csv", a.frd)).omega.size == 3
    with pytest.raises(InvalidRequestError, match=r"freqs_hz \(point 2\)"):
        api.frf(model, freqs_hz=[100.0, 100.0], progress=False)
    with pytest.raises(InvalidRequestError, match="freqs_hz only"):
        api.frf(model, freqs_hz=GRID, f_hz=GRID, progress=False)
