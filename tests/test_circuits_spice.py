"""ngspice runs: RLC equivalent of the ROM, filters, PD stage, raw reader, broken decks."""

from __future__ import annotations

import numpy as np
import pytest

from avc.circuits.compare import nrmse, peak_relative_error, tf_response, tf_step
from avc.circuits.decks import prepare_user_deck
from avc.circuits.filters import rc_corner_hz, rc_lowpass_netlist, rc_lowpass_tf, rc_natural_hz
from avc.circuits.ngspice import AC, SpiceError, Tran, run_text, simulate
from avc.circuits.opamp import IdealOpAmp, VendorOpAmp, tl07x
from avc.circuits.pd import pd_netlist, pd_values
from avc.circuits.raw import read_raw, select_plot
from avc.circuits.rlc import rlc_design, rlc_netlist
from avc.circuits.spice import write_spice
from avc.errors import InvalidRequestError
from test_circuits_rom import rom_tf

BAND = AC(45.0, 2500.0, 200)          # Figure 64 / Section 3.4: 45 Hz - 2.5 kHz
STEP = Tran(5e-6, 0.25)               # T_max = 5 us, T_f = 0.25 s (Section 3.6.1)


@pytest.fixture(scope="module")
def rom(reference):
    return rom_tf(reference)


@pytest.fixture(scope="module")
def rom_run(rom, reference):
    design = rlc_design(rom, caps=reference["circuits"]["rlc_capacitors_F"])
    return simulate(rlc_netlist(design, IdealOpAmp(), "eq. 3.4"), [STEP, BAND])


def test_rom_rlc_ac_matches_transfer_function(rom, rom_run):
    """Eq. 3.4 vs its RLC equivalent in ngspice: complex AC within 1 % of the peak |G|
    at every frequency over 45 Hz-2.5 kHz (issue #7 tolerance)."""
    f, v = rom_run.ac("out")
    assert f[0] == pytest.approx(45.0) and f[-1] == pytest.approx(2500.0)
    err = peak_relative_error(tf_response(rom, f), v)
    print(f"ROM RLC, ideal-ish op-amp: AC error {err:.2e} of peak")
    assert err < 0.01


def test_rom_rlc_step_matches_transfer_function(rom, rom_run):
    """Figure 64: ngspice step response vs python-control step of eq. 3.4, NRMSE < 1 %,
    on a uniform 5 us grid."""
    t, y = rom_run.tran("out", step=5e-6)
    assert np.allclose(np.diff(t), 5e-6)
    err = nrmse(tf_step(rom, t), y)
    print(f"ROM RLC, ideal-ish op-amp: step NRMSE {err:.2e}")
    assert err < 0.01


def test_rom_rlc_with_tl07x_model(rom, reference):
    """Realistic op-amp (GBW 3 MHz, A0 2e5, Rout 100 ohm): the departure is reported and stays
    within the same 1 % bounds (measured 0.2 % AC, 0.04 % step)."""
    design = rlc_design(rom, caps=reference["circuits"]["rlc_capacitors_F"])
    run = simulate(rlc_netlist(design, tl07x()), [STEP, BAND])
    f, v = run.ac("out")
    t, y = run.tran("out", step=5e-6)
    ac, st = peak_relative_error(tf_response(rom, f), v), nrmse(tf_step(rom, t), y)
    print(f"ROM RLC, TL07x model: AC error {ac:.2e} of peak, step NRMSE {st:.2e}")
    assert ac < 0.01 and st < 0.01


def test_thesis_constant_numerator_error(rom, reference):
    """Thesis variant (b_i only, a_i s dropped): ngspice reproduces that variant's own transfer
    function (< 1e-3 of peak) but departs from eq. 3.4 by the dropped a_i s terms: the error is
    reported (measured 3.4 % of peak AC, 0.44 % step NRMSE) and must exceed 1 % of peak."""
    design = rlc_design(rom, caps=reference["circuits"]["rlc_capacitors_F"], numerator="constant")
    run = simulate(rlc_netlist(design, IdealOpAmp()), [STEP, BAND])
    f, v = run.ac("out")
    t, y = run.tran("out", step=5e-6)
    own = peak_relative_error(tf_response(design.transfer_function(), f), v)
    ac, st = peak_relative_error(tf_response(rom, f), v), nrmse(tf_step(rom, t), y)
    worst = np.max(np.abs(v - tf_response(rom, f)) / np.abs(tf_response(rom, f)))
    print(f"thesis variant: AC error {ac:.2%} of peak, worst pointwise {worst:.1%}, "
          f"step NRMSE {st:.2%}")
    assert own < 1e-3
    assert ac > 0.01


@pytest.mark.parametrize("stages", [[(1e3, 1e-6)], [(1e3, 1e-6), (10e3, 100e-9)]])
def test_rc_lowpass(stages):
    """Eq. 2.96 (first order, f_c = 1/(2 pi R C) = 159.2 Hz) and the exact two-stage H(s):
    ngspice AC within 1e-4 of peak, and |H(f_c)| = 1/sqrt(2) within 1e-3."""
    run = simulate(rc_lowpass_netlist(stages), [AC(10.0, 1e4, 100)])
    f, v = run.ac("out")
    tf = rc_lowpass_tf(stages)
    assert peak_relative_error(tf_response(tf, f), v) < 1e-4
    fc = rc_corner_hz(stages)
    assert abs(tf_response(tf, [fc])[0]) == pytest.approx(2 ** -0.5, rel=1e-3)
    if len(stages) == 1:
        assert fc == pytest.approx(1 / (2 * np.pi * 1e-3), rel=1e-12)
        assert rc_natural_hz(stages) == pytest.approx(fc, rel=1e-12)


def test_pd_deck_realises_controller(reference):
    """Figure 73, U1-U3, Table 15 PD: ngspice AC equals +C(s) = K_P + K_D s/(1 + s/w_f) within
    1e-3 of peak over 45 Hz-2.5 kHz (ideal-ish op-amp); the thesis's C_f = C_d puts the -3 dB
    corner of the derivative at 1/(2 pi R_d C_f) = 276.8 Hz (Section 3.6.1)."""
    row = reference["circuits"]["table15"]
    for values in (pd_values(row["PD"]["Kp"], row["PD"]["Kd"]),
                   pd_values(kd=row["D"]["Kd"], c_f=3.3e-9)):
        run = simulate(pd_netlist(values, IdealOpAmp()), [BAND])
        f, v = run.ac("out")
        assert peak_relative_error(tf_response(values.transfer_function(), f), v) < 1e-3
    thesis = pd_values(kd=row["D"]["Kd"], c_f=3.3e-9)
    assert thesis.filter_hz == pytest.approx(276.8, abs=0.1)
    ideal_at_fc = row["D"]["Kd"] * 2 * np.pi * thesis.filter_hz
    assert abs(np.interp(thesis.filter_hz, f, np.abs(v))) == pytest.approx(
        ideal_at_fc / np.sqrt(2), rel=1e-2)


def test_binary_and_ascii_raw_identical(rom, reference):
    """Same deck, binary and ASCII raw files: same plots, variables and values (ASCII prints
    16 significant digits: relative difference below 1e-14)."""
    deck = write_spice(rlc_netlist(rlc_design(rom), IdealOpAmp()), [Tran(20e-6, 0.01),
                                                                    AC(45, 2500, 20)])
    binary, ascii_ = run_text(deck), run_text(deck, ascii=True)
    assert [p.name for p in binary.plots] == [p.name for p in ascii_.plots] \
        == ["AC Analysis", "Transient Analysis"]
    for pb, pa in zip(binary.plots, ascii_.plots):
        assert pb.variables == pa.variables and pb.complex == pa.complex
        for var in pb.variables:
            np.testing.assert_allclose(pa[var], pb[var], rtol=1e-14, atol=1e-300)
    freq = binary.plot("AC").scale
    assert freq.dtype == float and freq[0] == pytest.approx(45.0)   # imaginary part dropped


def test_raw_reader_on_files(tmp_path, rom):
    """read_raw on a file written by ngspice; select_plot by name; unknown plot -> error."""
    import subprocess
    deck = write_spice(rlc_netlist(rlc_design(rom), IdealOpAmp()), [Tran(50e-6, 0.005)])
    (tmp_path / "d.cir").write_text(deck)
    subprocess.run(["ngspice", "-b", "-n", "-r", "o.raw", "d.cir"], cwd=tmp_path,
                   capture_output=True, check=True)
    plots = read_raw(tmp_path / "o.raw")
    tran = select_plot(plots, "transient")
    assert tran.scale[0] == 0.0 and tran.scale[-1] == pytest.approx(0.005)
    assert "v(out)" in tran.variables
    from avc.errors import DataFileError
    with pytest.raises(DataFileError):
        select_plot(plots, "AC")
    (tmp_path / "bad.raw").write_bytes((tmp_path / "o.raw").read_bytes()[:-100])
    with pytest.raises(DataFileError, match="truncated"):
        read_raw(tmp_path / "bad.raw")


BROKEN = {
    "missing value": ("VIN in 0 DC 0 PWL(0 0 1n 1)\nR1 in out\nC1 out 0 1u\n", "r1"),
    "floating node": ("VIN in 0 DC 0 PWL(0 0 1n 1)\nR1 in out 1k\nC1 out 0 1u\n"
                      "C2 out fl 1u\nC3 fl fl2 1u\n", "singular matrix"),
    "unknown model": ("VIN in 0 DC 0 PWL(0 0 1n 1)\nR1 in out 1k\nX1 out 0 nosuch\n",
                      "unknown subckt"),
    "unknown device model": ("VIN in 0 DC 0\nR1 in out 1k\nD1 out 0 nomodel\n", "nomodel"),
}


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_broken_decks_fail_with_ngspice_message(case):
    """ngspice exits 0 for broken decks; avc reports them as failed, quoting ngspice."""
    body, expected = BROKEN[case]
    with pytest.raises(SpiceError) as info:
        run_text(f"* {case}\n{body}.tran 10u 1m\n.end\n")
    assert expected in str(info.value).lower()
    assert info.value.messages


def test_user_deck_control_block_refused(tmp_path):
    """A user deck with .control (shell commands) or *ng_script is refused before running."""
    marker = tmp_path / "pwned"
    for text in (f"* t\nR1 a 0 1\n.control\nshell touch {marker}\n.endc\n.end\n",
                 f"*ng_script\nshell touch {marker}\n", "* t\nR1 a 0 `ls`\n.end\n"):
        deck = tmp_path / "evil.cir"
        deck.write_text(text)
        with pytest.raises(InvalidRequestError):
            prepare_user_deck(text, deck, [Tran(1e-6, 1e-3)])
    assert not marker.exists()


def test_vendor_model_include(tmp_path):
    """A user vendor model (pins inp inn vcc vee out) is included by absolute path, supplies
    added; our stand-in vendor file is a gain-1e5 amplifier, so the P-only deck (K_P = 2)
    gives 2 within 1e-4."""
    lib = tmp_path / "my_opamp.lib"
    lib.write_text(".subckt MYOP 1 2 3 4 5\nE1 5 0 1 2 1e5\nR1 3 4 1e6\n.ends MYOP\n")
    op = VendorOpAmp(str(lib), "MYOP", supply=12.0)
    deck = write_spice(pd_netlist(pd_values(kp=2.0), op), [AC(100, 1000, 5)])
    assert f'.include "{lib}"' in deck and "VCC vcc 0 DC 12" in deck
    f, v = run_text(deck).ac("out")
    assert np.allclose(v, 2.0, rtol=1e-4)


def test_snapped_rlc_deck_realises_its_design(rom, reference):
    """The E96 deck realises the transfer function of its own standard parts (1e-3 of peak,
    ideal-ish op-amps): the per-mode errors reported by snap_rlc are those of the circuit."""
    from avc.circuits.eseries import snap_rlc
    design, _ = snap_rlc(rlc_design(rom, caps=reference["circuits"]["rlc_capacitors_F"]), "E96")
    f, v = simulate(rlc_netlist(design, IdealOpAmp()), [BAND]).ac("out")
    assert peak_relative_error(tf_response(design.transfer_function(), f), v) < 1e-3


def _follower_deck(opamp, wave, analyses):
    from avc.circuits.netlist import Netlist, VoltageSource
    from avc.circuits.stages import follower
    vin = VoltageSource("VIN", "in", "0", dc=0.0, ac=1.0, wave=wave)
    net = Netlist("follower", "VIN", "out", (vin,) + follower("U1", "in", "out"), opamp=opamp)
    return simulate(net, analyses)


def test_behavioural_opamp_limits():
    """TL07x-like model on +-12 V: a 5 V step on a follower slews at the 13 V/us limit
    (measured slope within 5 %), a 15 V input saturates at the rail 12 - 1.5 = 10.5 V
    (within 10 mV), and an inverting amplifier of gain 100 has its -3 dB point at the
    single-pole closed form GBW / (1 + 100) = 29.7 kHz (within 3 %)."""
    from avc.circuits.netlist import Netlist, Step, VoltageSource
    from avc.circuits.stages import inverting_amplifier
    op = tl07x()
    run = _follower_deck(op, Step(5.0, delay=1e-6, rise=1e-9), [Tran(1e-8, 3e-6)])
    t, v = run.tran("out")
    rising = (v > 1.0) & (v < 4.0)
    slope = np.polyfit(t[rising], v[rising], 1)[0]
    assert slope == pytest.approx(13e6, rel=0.05)
    run = _follower_deck(op, Step(15.0, delay=1e-6, rise=1e-6), [Tran(1e-7, 2e-5)])
    assert run.tran("out")[1][-1] == pytest.approx(10.5, abs=0.01)
    vin = VoltageSource("VIN", "in", "0", dc=0.0, ac=1.0)
    net = Netlist("gain 100", "VIN", "out",
                  (vin,) + inverting_amplifier("U1", "in", "out", 1e3, 100e3), opamp=op)
    f, v = simulate(net, [AC(1e3, 1e6, 200)]).ac("out")
    f3db = np.interp(3.0, -20 * np.log10(np.abs(v) / np.abs(v[0])), f)
    assert f3db == pytest.approx(3e6 / 101, rel=0.03)


def test_general_transfer_function():
    """A proper H with a direct term, a real pole, a negative residue and a complex pair:
    H = 0.5 - 2/(s + 300) + (40 s + 2e5)/(s^2 + 60 s + 4e6).  Closed form of the partial
    fractions; ngspice AC equals H within 1e-4 of peak (ideal-ish op-amps), so the real-pole
    R-C, the sign stage SB and the direct term are right."""
    import control
    s = control.tf("s")
    H = 0.5 - 2 / (s + 300) + (40 * s + 2e5) / (s ** 2 + 60 * s + 4e6)
    design = rlc_design(H, caps=(1e-6, 1e-6))
    real, pair = design.modes
    assert real.mode.real and real.mode.wn == pytest.approx(300) and \
        real.mode.b == pytest.approx(-2)
    assert (pair.mode.a, pair.mode.b) == pytest.approx((40, 2e5))
    assert design.direct == pytest.approx(0.5)
    assert real.r == pytest.approx(1 / (300 * 1e-6))            # R C = 1/p
    f, v = simulate(rlc_netlist(design, IdealOpAmp()), [AC(1.0, 1e4, 50)]).ac("out")
    assert peak_relative_error(tf_response(H, f), v) < 1e-4


def test_unrealisable_transfer_functions_refused():
    """Right-half-plane poles, improper functions and repeated poles cannot be RLC modes."""
    import control
    from avc.errors import NumericalError
    s = control.tf("s")
    with pytest.raises(InvalidRequestError, match="left"):
        rlc_design(1 / (s ** 2 - s + 100))
    with pytest.raises(InvalidRequestError, match="improper"):
        rlc_design((s ** 2 + 1) / (s + 1))
    with pytest.raises(NumericalError, match="repeated"):
        rlc_design(1 / (s + 1) ** 2)


def test_sine_pwl_and_subcircuit_instances():
    """Data-model pieces not used by the generators: a user Subcircuit (a 1:1 divider,
    gain 1/2) instanced with X, driven by a sine at the corner of an RC low-pass
    (f_c = 1/(2 pi R C), eq. 2.96): steady-state amplitude 0.5/sqrt(2) within 1 %; a PWL
    source is reproduced at its breakpoints."""
    from avc.circuits.netlist import (VCVS, Capacitor, Instance, Netlist, Pwl, Resistor, Sine,
                                      Subcircuit, VoltageSource)
    fc = 1 / (2 * np.pi * 1e3 * 1e-6)
    divider = Subcircuit("half", ("a", "b"), (Resistor("R1", "a", "b", 1e3),
                                              Resistor("R2", "b", "0", 1e3)))
    pwl = Pwl((0.0, 1e-3, 2e-3), (0.0, 2.0, -1.0))
    elements = (VoltageSource("VIN", "in", "0", wave=Sine(0.0, 1.0, fc)),
                Instance("X1", ("in", "mid"), "half"),
                VCVS("EB", "buf", "0", "mid", "0", 1.0),      # buffer: the RC does not load it
                Resistor("R3", "buf", "out", 1e3), Capacitor("C3", "out", "0", 1e-6),
                VoltageSource("VP", "p", "0", wave=pwl), Resistor("RP", "p", "0", 1e3))
    net = Netlist("sine test", "VIN", "out", elements, subcircuits=(divider,))
    run = simulate(net, [Tran(1e-5, 0.05)])
    t, v = run.tran("out", step=1e-5)
    amplitude = 0.5 * np.ptp(v[t > 0.03])
    assert amplitude == pytest.approx(0.5 / np.sqrt(2), rel=0.01)
    tp, vp = run.tran("p")
    assert np.interp([1e-3, 2e-3], tp, vp) == pytest.approx([2.0, -1.0], abs=1e-9)
