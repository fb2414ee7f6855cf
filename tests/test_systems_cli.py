"""``avc frf``: CSV and JSON output, Bode plot, one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings

import numpy as np
import pytest

from avc.cli import main as cli_main
from avc.io.frf import read_frf

COARSE = ["--set", "beam.breaks_mm=[0, 8, 28, 48, 68, 88, 108]", "--set", "section.nx=3"]


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        yield


def test_frf_writes_csv_json_and_plot(models_dir, tmp_path, capsys):
    """CSV (header freq_hz,re,im) read back equals the JSON response to 1e-15; the highest peak on the 200-point
    grid lies within 1 % of a bending frequency of the coarse plate (95.87, 512.35, 1365.41 Hz, Structure.modal)."""
    out, png = tmp_path / "frf.csv", tmp_path / "bode.png"
    args = ["frf", str(models_dir / "thesis_plate.toml"), *COARSE, "--rayleigh", "4.5,2.25e-6", "-n", "200",
            "-o", str(out), "--plot", str(png), "--json"]
    assert cli_main(args) == 0
    summary = json.loads(capsys.readouterr().out)
    assert out.read_text().splitlines()[0] == "freq_hz,re,im"
    frd = read_frf(out)
    np.testing.assert_allclose(frd.frdata[0, 0], np.array(summary["re"]) + 1j * np.array(summary["im"]), rtol=1e-15)
    assert summary["check"]["magnitude_error"] < 5e-3
    assert np.min(np.abs(summary["peak"]["f_hz"] / np.array([95.87, 512.35, 1365.41]) - 1)) < 1e-2
    assert png.stat().st_size > 10_000


@pytest.mark.parametrize("extra, message", [(["--rayleigh", "4.5"], "--rayleigh"),
                                            (["--output", "nowhere"], "no output 'nowhere'"),
                                            (["--fmin", "3000"], "fmin")])
def test_frf_bad_options_fail_in_one_line(models_dir, tmp_path, extra, message):
    out = tmp_path / "frf.csv"
    proc = subprocess.run([sys.executable, "-m", "avc", "frf", str(models_dir / "thesis_plate.toml"), *COARSE,
                           "-o", str(out), *extra], capture_output=True, text=True)
    assert proc.returncode == 2
    assert message in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_frf_exact_and_fast_agree_through_the_cli(models_dir, tmp_path):
    """--method exact and --method fast write the same FRF within 0.5 % (the fast method's tolerance)."""
    paths = {}
    for method in ("exact", "fast"):
        paths[method] = tmp_path / f"{method}.csv"
        assert cli_main(["frf", str(models_dir / "thesis_plate.toml"), *COARSE, "--rayleigh", "4.5,2.25e-6",
                         "-n", "4", "--method", method, "-o", str(paths[method])]) == 0
    np.testing.assert_allclose(read_frf(paths["fast"]).frdata, read_frf(paths["exact"]).frdata, rtol=5e-3)
