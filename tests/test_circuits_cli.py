"""``avc netlist pd|rlc|loop`` and ``avc spice``."""

from __future__ import annotations

import json

import numpy as np
import pytest

import avc.cli
from avc.circuits.opamp import tl07x
from avc.circuits.rlc import rlc_design, rlc_netlist
from avc.circuits.spice import write_spice
from avc.io.tfjson import write_tf_json
from test_circuits_rom import rom_tf


@pytest.fixture
def avc_main(monkeypatch):
    monkeypatch.setattr(avc.cli, "COMMAND_MODULES", ("avc.commands.circuits",))
    return avc.cli.main


@pytest.fixture
def fit_json(tmp_path, reference):
    path = tmp_path / "rom.json"
    write_tf_json(path, rom_tf(reference))
    return path


def test_netlist_pd_table15(avc_main, tmp_path, reference, capsys):
    """Table 15 P: R_p = 82.6 kOhm in the deck; BOM written beside it."""
    out = tmp_path / "p.cir"
    assert avc_main(["netlist", "pd", "--kp", "8.26", "-o", str(out)]) == 0
    deck = out.read_text()
    assert "RU1_f U1_n vpro 82600" in deck and "XU2" not in deck
    assert out.with_suffix(".bom.csv").read_text().startswith("part,kind,value")


def test_netlist_pd_series_report(avc_main, tmp_path, reference, capsys):
    """--series E24 on Table 15 PD: K_P error 130/132.2 - 1 = -1.664 %, K_D error
    180/174.24 - 1 = +3.304 %, each part's error in the BOM."""
    out = tmp_path / "pd.cir"
    code = avc_main(["netlist", "pd", "--kp", "13.22", "--kd", "5.75e-4", "--series", "E24",
                     "-o", str(out), "--json"])
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["kp_error"] == "-1.664%" and summary["kd_error"] == "+3.304%"
    bom = out.with_suffix(".bom.csv").read_text()
    assert "RU1_f,Resistor,130000,ohm,130000 (E24),-1.66%" in bom
    assert "RU2_d,Resistor,180000,ohm,180000 (E24),+3.30%" in bom


def test_netlist_rlc_from_fit(avc_main, tmp_path, fit_json, reference):
    """avc netlist rlc FIT.json writes the same deck as the library (thesis caps by default)."""
    out = tmp_path / "plant.cir"
    assert avc_main(["netlist", "rlc", str(fit_json), "-o", str(out)]) == 0
    expected = write_spice(rlc_netlist(rlc_design(rom_tf(reference)), tl07x(), "rom.json"))
    assert out.read_text() == expected
    assert "CM1 m1c 0 5e-06" in expected


def test_netlist_loop_and_spice(avc_main, tmp_path, fit_json, capsys):
    """avc netlist loop then avc spice --tran: JSON summary, CSV on the uniform STEP grid, PNG."""
    deck, csv = tmp_path / "loop.cir", tmp_path / "loop.csv"
    assert avc_main(["netlist", "loop", str(fit_json), "--kp", "13.22", "--kd", "5.75e-4",
                     "--opamp", "ideal", "-o", str(deck)]) == 0
    capsys.readouterr()
    png = tmp_path / "loop.png"
    assert avc_main(["spice", str(deck), "--tran", "1e-5,0.02", "--json", "-o", str(csv),
                     "--plot", str(png)]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"
    summary = json.loads(capsys.readouterr().out)
    assert summary["node"] == "out" and summary["plots"][0]["name"] == "Transient Analysis"
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert np.allclose(np.diff(data[:, 0]), 1e-5) and data[-1, 0] == pytest.approx(0.02)
    assert data[-1, 1] == pytest.approx(summary["plots"][0]["stats"]["final"], rel=1e-3)


def test_netlist_refuses_bad_path_before_writing(avc_main, tmp_path, capsys):
    """A vendor model path with a backtick: exit 2, one-line error, no deck or BOM written."""
    out = tmp_path / "x.cir"
    code = avc_main(["netlist", "pd", "--kp", "1", "--vendor-model", "/tmp/a`id`.lib",
                     "--vendor-subckt", "TL072", "-o", str(out)])
    assert code == 2
    assert "refused" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_netlist_refuses_unstable_fit(avc_main, tmp_path):
    """A fit with a right-half-plane pole cannot be an RLC circuit: exit 2, nothing written."""
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"num": [1.0], "den": [1.0, -1.0, 100.0]}))
    assert avc_main(["netlist", "rlc", str(bad), "-o", str(tmp_path / "p.cir")]) == 2
    assert not (tmp_path / "p.cir").exists()


def test_spice_refuses_control_block(avc_main, tmp_path, capsys):
    """avc spice on a deck with a .control block: exit 2, the shell command never runs."""
    marker = tmp_path / "pwned"
    deck = tmp_path / "evil.cir"
    deck.write_text(f"* x\nV1 a 0 1\nR1 a 0 1k\n.control\nshell touch {marker}\n.endc\n.end\n")
    assert avc_main(["spice", str(deck), "--tran", "1e-6,1e-3"]) == 2
    assert ".control" in capsys.readouterr().err and not marker.exists()


def test_spice_broken_deck_fails(avc_main, tmp_path, capsys):
    """A deck with an unknown subcircuit: exit 3 with ngspice's own message."""
    deck = tmp_path / "broken.cir"
    deck.write_text("* output: out\nVIN in 0 DC 1\nR1 in out 1k\nX1 out 0 nosuch\n.end\n")
    assert avc_main(["spice", str(deck), "--tran", "1e-6,1e-3"]) == 3
    assert "unknown subckt" in capsys.readouterr().err.lower()


def test_netlist_rlc_series(avc_main, tmp_path, fit_json, capsys):
    """--series E24 on the RLC plant: per-mode w_n error in the summary (mode 1: +0.188 %,
    see test_snap_rlc_mode_errors), inductors and capacitors listed as E12 parts."""
    out = tmp_path / "p.cir"
    assert avc_main(["netlist", "rlc", str(fit_json), "--series", "E24", "-o", str(out),
                     "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["mode1"]["wn_error"] == "+0.188%"
    bom = out.with_suffix(".bom.csv").read_text()
    assert "LM1,Inductor,0.82,H,0.82 (E12),+5.98%" in bom
    # potentiometers are for the PD only (--set bypasses argparse's choices, so checked again)
    assert avc_main(["netlist", "rlc", str(fit_json), "--set", "series=pot", "-o", str(out)]) == 2


def test_netlist_ppf_series_and_check(avc_main, tmp_path, capsys):
    """avc netlist ppf, two filters at modes 2 and 3 (517, 1358 Hz), compensated for the TL07x
    model, E24 parts: deck + BOM with every part's standard value; the ngspice check of the
    written (standard-part) deck against the exact C(s) is reported (measured 6.2 %, of which
    the E24 snapping is 5.8 %)."""
    out = tmp_path / "ppf.cir"
    assert avc_main(["netlist", "ppf", "--filter", "0.5,517,0.1", "--filter", "0.3,1358,0.05",
                     "--gbw-hz", "3e6", "--series", "E24", "--check", "-o", str(out),
                     "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["opamps"] == 7 and set(summary["sections"]) == {"S1", "S2"}
    assert summary["out_of_range"] == [] and "compensated" in summary["implements"]
    check = float(summary["check"]["ac_peak_relative_error"])
    peak = float(summary["standard"]["peak_error"].rstrip("%")) / 100
    assert check < 0.1 and abs(check - peak) < 0.01
    bom = out.with_suffix(".bom.csv").read_text().splitlines()
    assert all("(E24)" in row or "(E12)" in row or row.startswith(("part", "7 op-amps"))
               for row in bom)


def test_netlist_irc_and_tf(avc_main, tmp_path, capsys):
    """avc netlist irc (a lossy integrator, 2 op-amps, with its schematic) and avc netlist tf on
    a JSON C(s); a controller with a pole at the origin is refused (exit 2, no deck)."""
    png = tmp_path / "irc.png"
    assert avc_main(["netlist", "irc", "--gamma", "2000", "--beta", "50", "--feedthrough",
                     "-0.5", "-o", str(tmp_path / "irc.cir"), "--schematic", str(png), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["opamps"] == 2
    assert png.read_bytes()[:4] == b"\x89PNG"
    c = tmp_path / "c.json"
    c.write_text(json.dumps({"num": [1.2e-4, 0.0], "den": [3.4e-5, 1.0]}))
    assert avc_main(["netlist", "tf", str(c), "--opamp", "ideal", "--check",
                     "-o", str(tmp_path / "c.cir"), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert float(summary["check"]["ac_peak_relative_error"]) < 1e-4
    assert "differentiator" in summary["sections"]["S1"]
    bad = tmp_path / "integrator.json"
    bad.write_text(json.dumps({"num": [1.0], "den": [1.0, 0.0]}))
    assert avc_main(["netlist", "tf", str(bad), "-o", str(tmp_path / "i.cir")]) == 2
    assert "left half-plane" in capsys.readouterr().err and not (tmp_path / "i.cir").exists()
    assert avc_main(["netlist", "ppf", "--filter", "1,500", "-o", str(tmp_path / "p.cir")]) == 2
