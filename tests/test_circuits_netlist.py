"""Netlist data model, pure SPICE writer, security refusals, golden decks, E-series."""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest

from avc.circuits.eseries import E12, E24, E96, pot_value, snap, snap_pd
from avc.circuits.filters import rc_lowpass_netlist
from avc.circuits.loop import loop_netlist
from avc.circuits.netlist import Capacitor, Netlist, Resistor, VoltageSource, check_text
from avc.circuits.opamp import IdealOpAmp, VendorOpAmp, tl07x
from avc.circuits.pd import pd_netlist, pd_values
from avc.circuits.rlc import mode_table, rlc_design, rlc_netlist
from avc.circuits.spice import write_spice
from avc.errors import InvalidRequestError
from test_circuits_rom import rom_tf

GOLDEN = Path(__file__).parent / "data" / "circuits"
BAD = ["a\nb", "x.control", "n'1", 'n"1', "n`ls`", "a b", ".endc", ""]


# ---------------------------------------------------------------- component values

@pytest.mark.parametrize("table, ctrl", [("table15", "P"), ("table15", "PD"),
                                         ("table16", "P"), ("table16", "PD")])
def test_rp_from_kp(reference, table, ctrl):
    """Tables 15/16: R_p = K_P R_in with R_in = 10 kOhm (eq. 3.14); to the 0.1 kOhm printed."""
    row = reference["circuits"][table][ctrl]
    values = pd_values(kp=row["Kp"], kd=row.get("Kd", 0.0))
    assert values.r_p / 1e3 == pytest.approx(row["Rp_kohm"], abs=0.05)
    assert values.kp == pytest.approx(row["Kp"], rel=1e-12)


@pytest.mark.parametrize("table", ["table15", "table16"])
def test_rd_from_kd(reference, table):
    """Tables 15/16: R_d = K_D / C_d with C_d = 3.3 nF (eq. 3.14); 174.2 and 378.8 kOhm."""
    row = reference["circuits"][table]["D"]
    values = pd_values(kd=row["Kd"], c_d=reference["circuits"]["pd_Cd_F"])
    assert values.r_d / 1e3 == pytest.approx(row["Rd_kohm"], abs=0.05)
    assert values.r_p is None            # D-only: U1 dropped


def test_thesis_filter_constant(reference):
    """Section 3.6.1: with C_f = C_d = 3.3 nF, f_c = 1/(2 pi C_f R_d) = 4.82e7 / R_d (3 digits)."""
    for r_d in (174.2e3, 378.8e3):
        v = pd_values(kd=r_d * 3.3e-9, c_f=3.3e-9)
        assert v.filter_hz * v.r_d == pytest.approx(4.82e7, rel=1e-3)


def test_rlc_values_of_the_rom(reference):
    """Eqs. 3.5-3.6, C = 5, 1, 1, 1 uF, R_F = 1 kOhm, thesis variant (b_i only).

    Hand-computed from the pole quadratics s^2 + c1 s + c0 of eq. 3.4:
    L = 1/(C c0), R = c1 L (since 2 zeta w_n = c1), R_k = R_F / r with r from
    Table 13 (rows 2 and 3 swapped, see [rom.modes].derived_residue_e3).
    Tolerance 0.1 % (hand values to 4 digits; residues to 3 digits).
    """
    circ = reference["circuits"]
    design = rlc_design(rom_tf(reference), caps=circ["rlc_capacitors_F"],
                        r_f=circ["rlc_feedback_R_ohm"], numerator="constant")
    rows = mode_table(design)
    hand_L = [0.7737, 0.09960, 0.01544, 0.006313]          # H
    hand_R = [10.80, 3.967, 2.179, 2.566]                  # ohm
    hand_Rk = [148.6e3, 42.55e3, 37.45e3, 41.32e3]         # ohm, 1 kOhm / r_i
    for row, lh, rh in zip(rows, hand_L, hand_R):
        assert row["L_H"] == pytest.approx(lh, rel=1e-3)
        assert row["R_ohm"] == pytest.approx(rh, rel=1e-3)
    for row, rk, r in zip(rows, hand_Rk, reference["rom"]["modes"]["derived_residue_e3"]):
        assert row["R_k_c_ohm"] == pytest.approx(rk, rel=2e-3)
        assert row["residue"] * 1e3 == pytest.approx(r, rel=2e-3)      # Table 13
        assert row["g_a"] == 0.0


def test_rom_modes_match_table13(reference):
    """Table 13: w_n and zeta of the four modes of eq. 3.4, to the printed 4-5 digits."""
    rows = mode_table(rlc_design(rom_tf(reference)))
    modes = reference["rom"]["modes"]
    for row, wn, z in zip(rows, modes["wn_rad_s"], modes["zeta_e3"]):
        assert row["wn_rad_s"] == pytest.approx(wn, rel=2e-4)
        assert row["zeta"] * 1e3 == pytest.approx(z, rel=2e-3)


def test_full_numerator_weights_reproduce_the_rom(reference):
    """Closed form: sum of g_a (w^2 + 2 zeta w s) + g_c w^2 over the modes equals G_est exactly."""
    import numpy as np
    G = rom_tf(reference)
    design = rlc_design(G)
    s = 2j * np.pi * np.geomspace(10, 1e4, 300)
    H = design.transfer_function()
    err = np.max(np.abs(H(s) - G(s))) / np.max(np.abs(G(s)))
    assert err < 1e-9


# ---------------------------------------------------------------- E series

def test_series_tables():
    """IEC 60063: 12, 24 and 96 values; E96 is round(10^(k/96), 2 decimals)."""
    assert (len(E12), len(E24), len(E96)) == (12, 24, 96)
    assert all(abs(v - round(10 ** (k / 96), 2)) < 1e-9 for k, v in enumerate(E96))
    assert set(E12) <= set(E24)


def test_snap_is_nearest_in_log_scale():
    """By definition: 82.6k -> 82k (E24); 1.23k is nearer 1.2k than 1.3k in log (E24);
    the log midpoint of 3.0 and 3.3 is sqrt(9.9) = 3.146: 3.1 -> 3.0, 3.2 -> 3.3;
    E96 174.2k -> 174k."""
    assert snap(82.6e3, "E24") == 82e3
    assert snap(1.23e3, "E24") == 1.2e3
    assert snap(3.1, "E24") == 3.0 and snap(3.2, "E24") == 3.3
    assert snap(9.9, "E12") == 10.0
    assert snap(174.2e3, "E96") == 174e3
    assert pot_value(378.8e3) == 500e3 and pot_value(1.0) == 1.0
    with pytest.raises(InvalidRequestError):
        snap(1e3, "E7")


def test_snap_pd_reports_gain_errors(reference):
    """Table 15 PD with E24 parts: K_P error = 130k/132.2k - 1, K_D error = 180k/174.24k - 1."""
    row = reference["circuits"]["table15"]["PD"]
    values = pd_values(row["Kp"], row["Kd"])
    snapped, parts, errors = snap_pd(values, "E24")
    assert errors["kp"] == pytest.approx(130e3 / 132.2e3 - 1, rel=1e-9)
    assert errors["kd"] == pytest.approx(180e3 * 3.3e-9 / row["Kd"] - 1, rel=1e-9)
    by = {p.name: p for p in parts}
    assert by["r_p"].error == pytest.approx(errors["kp"], rel=1e-12)
    # filter corner 1/(2 pi R_d C_f): R_d and C_f both snapped
    assert errors["filter_hz"] == pytest.approx(
        values.r_d * values.c_f / (snapped.r_d * snapped.c_f) - 1, rel=1e-9)
    trimmed, parts, errors = snap_pd(values, "pot")
    assert errors["kp"] == 0.0 and errors["kd"] == 0.0
    assert {p.name: p.standard for p in parts}["r_d"] == 200e3


# ---------------------------------------------------------------- security

@pytest.mark.parametrize("bad", BAD)
def test_bad_names_refused(bad, tmp_path):
    """A name with a newline, '.control', a quote, a backtick or a space is refused."""
    with pytest.raises(InvalidRequestError):
        Resistor("R" + bad if bad else "", "a", "b", 1.0)
    with pytest.raises(InvalidRequestError):
        Resistor("R1", bad, "b", 1.0)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("path", ["/tmp/x\n.control", "/tmp/a'b.lib", '/tmp/a"b', "/tmp/`id`",
                                  "/tmp/x.control.lib"])
def test_bad_include_paths_refused(path, tmp_path):
    """A model path with a newline, quote, backtick or '.control' is refused."""
    with pytest.raises(InvalidRequestError):
        VendorOpAmp(path, "TL072")
    with pytest.raises(InvalidRequestError):
        check_text(path, "include path")


def test_vendor_file_with_control_block_refused(tmp_path):
    """An included file may not itself hold a .control block (it would run commands)."""
    lib = tmp_path / "evil.lib"
    lib.write_text(".subckt TL072 1 2 3 4 5\n.ends\n.control\nshell touch pwned\n.endc\n")
    with pytest.raises(InvalidRequestError, match="control"):
        VendorOpAmp(str(lib), "TL072")


def test_values_must_be_numbers():
    for bad in ("1k", float("nan"), float("inf"), -1.0, 0.0, True, None):
        with pytest.raises(InvalidRequestError):
            Capacitor("C1", "a", "0", bad)


def test_netlist_checks_its_interface():
    els = (VoltageSource("VIN", "in", "0", dc=0), Resistor("R1", "in", "out", 1e3))
    with pytest.raises(InvalidRequestError, match="output node"):
        Netlist("x", "VIN", "nowhere", els)
    with pytest.raises(InvalidRequestError, match="twice"):
        Netlist("x", "VIN", "out", els + (Resistor("r1", "out", "0", 1.0),))
    with pytest.raises(InvalidRequestError):
        Netlist("x\n.control", "VIN", "out", els)


# ---------------------------------------------------------------- writer and golden decks

def _golden_decks(reference):
    G = rom_tf(reference)
    t15 = reference["circuits"]["table15"]["PD"]
    design = rlc_design(G, caps=reference["circuits"]["rlc_capacitors_F"])
    pd = pd_values(t15["Kp"], t15["Kd"])
    return {
        "pd_table15.cir": pd_netlist(pd, tl07x()),
        "pd_table15_thesis_cf.cir": pd_netlist(pd_values(t15["Kp"], t15["Kd"], c_f=3.3e-9),
                                               IdealOpAmp()),
        "rom_rlc.cir": rlc_netlist(design, IdealOpAmp(), "eq. 3.4"),
        "loop_table15_pd.cir": loop_netlist(design, pd, tl07x(), "eq. 3.4"),
        "rc2.cir": rc_lowpass_netlist([(1e3, 1e-6), (10e3, 100e-9)]),
    }


@pytest.mark.parametrize("name", ["pd_table15.cir", "pd_table15_thesis_cf.cir", "rom_rlc.cir",
                                  "loop_table15_pd.cir", "rc2.cir"])
def test_golden_decks(reference, name):
    """Generated decks equal the stored files (set AVC_UPDATE_GOLDEN=1 to rewrite them)."""
    text = write_spice(_golden_decks(reference)[name])
    path = GOLDEN / name
    if os.environ.get("AVC_UPDATE_GOLDEN"):
        path.write_text(text)
    assert text == path.read_text()


def test_deck_header_and_no_control(reference):
    """Every deck starts with '* implements:', '* input: VIN', '* output: out'; no .control."""
    for net in _golden_decks(reference).values():
        lines = write_spice(net).splitlines()
        assert lines[0].startswith("* implements: ")
        assert lines[1:3] == ["* input: VIN", "* output: out"]
        assert lines[-1] == ".end"
        assert not any(".control" in l.lower() for l in lines)


def test_pd_variants_drop_stages():
    """P-only has no U2, D-only has no U1 (Figure 73 with one path)."""
    p = write_spice(pd_netlist(pd_values(kp=8.26), IdealOpAmp()))
    d = write_spice(pd_netlist(pd_values(kd=5.75e-4), IdealOpAmp()))
    assert "XU1 " in p and "XU2 " not in p
    assert "XU2 " in d and "XU1 " not in d
    with pytest.raises(InvalidRequestError):
        pd_values(0.0, 0.0)
    assert math.isinf(pd_values(kd=1e-3, filter_hz=None).filter_hz)


def test_snap_rlc_mode_errors(reference):
    """E24 parts for the ROM's RLC (C_1 = 5 uF -> 4.7 uF E12, L_1 = 0.7737 H -> 0.82 H E12):
    w_1' = 1/sqrt(0.82 * 4.7e-6) = 509.38 rad/s, i.e. +0.188 % against 508.43 (eq. 2.89);
    zeta_1' = (11/2) sqrt(4.7e-6/0.82) with R_1 = 10.80 -> 11 ohm.  The realised weights are
    R_F / R_k with standard R_k (eq. 3.6)."""
    from avc.circuits.eseries import snap_rlc
    design = rlc_design(rom_tf(reference), caps=reference["circuits"]["rlc_capacitors_F"])
    snapped, report = snap_rlc(design, "E24")
    m1 = snapped.modes[0]
    assert (m1.c, m1.l, m1.r) == (4.7e-6, 0.82, 11.0)
    assert report[0]["wn_error"] == pytest.approx(509.38 / 508.43 - 1, abs=2e-5)
    assert m1.mode.zeta == pytest.approx(5.5 * math.sqrt(4.7e-6 / 0.82), rel=1e-12)
    for mc in snapped.modes:
        for g in (mc.g_a, mc.g_c):
            assert snap(1e3 / abs(g), "E24") == pytest.approx(1e3 / abs(g), rel=1e-12)


def test_pd_values_and_tuning_controller_agree():
    """PDValues.controller() is avc.tuning's PDController of the same stages; pd_values_for
    inverts it (C_f = tau / R_d), so the round trip keeps K_P, K_D and tau (1e-12)."""
    from avc.circuits.pd import pd_values_for
    from avc.tuning.pd import PDController
    ctrl = PDController(13.22, 5.75e-4, tau=5.75e-4)          # the thesis's C_f = C_d case
    values = pd_values_for(ctrl)
    assert values.c_f == pytest.approx(3.3e-9, rel=1e-12)
    back = values.controller()
    assert (back.kp, back.kd, back.tau) == pytest.approx((13.22, 5.75e-4, 5.75e-4), rel=1e-12)
    with pytest.raises(InvalidRequestError):
        pd_values_for(PDController(1.0, 1e-3, tau=1e-5, delay=1e-4))


@pytest.mark.parametrize("kp, kd", [(-1.0, 6.3e-4), (1.0, -6.3e-4), (-2.0, -1e-4)])
def test_pd_with_negative_gains(kp, kd):
    """K_P or K_D < 0 (the issue's grid optimum has K_P = -1): the stage keeps R_p = |K_P| R_in,
    R_d = |K_D| / C_d and a unity inverter (U1b, U2b) flips its path; ngspice AC (ideal-ish
    op-amp) equals C(s) = K_P + K_D s / (1 + s / w_f) within 1e-4 of its peak, 45 Hz-2 kHz."""
    import numpy as np

    from avc.circuits.compare import peak_relative_error, tf_response
    from avc.circuits.ngspice import AC, simulate
    v = pd_values(kp, kd, filter_hz=5e3)
    assert v.kp == pytest.approx(kp) and v.kd == pytest.approx(kd)
    assert v.r_p == pytest.approx(abs(kp) * 10e3) and v.r_d == pytest.approx(abs(kd) / 3.3e-9)
    net = pd_netlist(v, IdealOpAmp())
    assert ("XU1b" in net.names()) == (kp < 0) and ("XU2b" in net.names()) == (kd < 0)
    f, out = simulate(net, [AC(45.0, 2000.0, 50)]).ac("out")
    import control
    exact = control.tf([kp / (2 * np.pi * 5e3) + kd, kp], [1 / (2 * np.pi * 5e3), 1.0])
    assert peak_relative_error(tf_response(exact, f), out) < 1e-4
    snapped, _, errors = snap_pd(v, "E24")
    assert np.sign(snapped.kp) == np.sign(kp) and abs(errors["kd"]) < 0.05
