"""``avc fit``: JSON layout, output files, plot, errors and exit codes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from avc.cli import main
from avc.identify.synthetic import noisy_frd
from avc.io.frf import write_frf
from avc.io.tfjson import read_tf_json
from tests.test_identify import ROM_GRID, rom_tf


@pytest.fixture
def rom_csv(tmp_path, reference):
    return write_frf(tmp_path / "rom.csv", noisy_frd(rom_tf(reference), ROM_GRID[::2], 0.01,
                                                      seed=6))


def test_fit_json_layout(rom_csv, reference, capsys):
    # Issue 5: num, den, poles as [re, im], modes with wn_rad_s / zeta / residue, metrics.
    assert main(["fit", str(rom_csv), "--poles", "8", "--zeros", "6", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert len(doc["num"]) == 7 and len(doc["den"]) == 9 and doc["den"][0] == 1.0
    assert len(doc["poles"]) == 8 and all(len(p) == 2 and p[0] < 0 for p in doc["poles"])
    wn_table = reference["rom"]["modes"]["wn_rad_s"]                   # Table 13
    assert [m["wn_rad_s"] for m in doc["modes"]] == pytest.approx(wn_table, rel=2e-3)
    assert [1e3 * m["residue"] for m in doc["modes"]] == pytest.approx(
        reference["rom"]["modes"]["derived_residue_e3"], rel=0.03)
    assert {"zeta", "residue", "wn_rad_s"} <= set(doc["modes"][0])
    assert doc["fit_percent"] > 95 and doc["mse"] > 0 and doc["fpe"] > doc["mse"]


def test_fit_output_file_and_plot(rom_csv, tmp_path, capsys):
    out, png = tmp_path / "FIT.json", tmp_path / "fit.png"
    assert main(["fit", str(rom_csv), "--set", "poles=8", "-o", str(out), "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "8 poles, 6 zeros" in text and "Fit" in text
    doc = json.loads(out.read_text())
    tf = read_tf_json(out)                                    # readable by avc netlist/margins
    assert np.allclose(tf.den[0][0], doc["den"]) and {"poles", "modes", "fpe"} <= set(doc)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_fit_reads_uff(tmp_path, reference, capsys):
    path = write_frf(tmp_path / "rom.uff", noisy_frd(rom_tf(reference), ROM_GRID[::4]))
    assert main(["fit", str(path), "--poles", "8", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["fit_percent"] > 99.99


def test_bad_file_is_one_line_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("freq_hz,re,im\n10,1,0\n10,2,0\n")
    out = tmp_path / "FIT.json"
    assert main(["fit", str(bad), "--poles", "2", "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and f"{bad}:3" in err and "duplicate" in err
    assert not out.exists()


def test_bad_orders_exit_2(rom_csv, capsys):
    assert main(["fit", str(rom_csv), "--poles", "6", "--zeros", "7"]) == 2
    assert "n_zeros = 7 exceeds n_poles = 6" in capsys.readouterr().err


def test_non_convergence_exit_3(tmp_path, reference, capsys):
    path = write_frf(tmp_path / "noisy.csv", noisy_frd(rom_tf(reference), ROM_GRID, 0.05, seed=1))
    out = tmp_path / "FIT.json"
    assert main(["fit", str(path), "--poles", "8", "--max-iter", "1", "-o", str(out)]) == 3
    assert "did not converge" in capsys.readouterr().err
    assert not out.exists()
