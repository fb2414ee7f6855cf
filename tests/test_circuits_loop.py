"""Closed loop of Figure 73 in ngspice: RLC plant of eq. 3.4 + PD of Table 15 + disturbance."""

from __future__ import annotations

import numpy as np
import pytest

from avc.circuits.compare import nrmse, tf_step
from avc.circuits.loop import loop_netlist, loop_transfer_function
from avc.circuits.ngspice import Tran, simulate
from avc.circuits.opamp import IdealOpAmp, tl07x
from avc.circuits.pd import pd_values
from avc.circuits.rlc import rlc_design
from test_circuits_rom import rom_tf

STEP = Tran(5e-6, 0.25)          # Section 3.6.1: T_max = 5 us, T_f = 0.25 s


@pytest.fixture(scope="module")
def plant(reference):
    G = rom_tf(reference)
    return G, rlc_design(G, caps=reference["circuits"]["rlc_capacitors_F"])


def _gains(reference, ctrl):
    row = reference["circuits"]["table15"][ctrl]
    return row.get("Kp", 0.0), row.get("Kd", 0.0)


def _ideal_loop(G, kp, kd):
    import control
    return loop_transfer_function(G, control.tf([kd, kp], [1.0]))


def _loop_nrmse(plant, kp, kd, opamp, **pd_kw):
    G, design = plant
    run = simulate(loop_netlist(design, pd_values(kp, kd, **pd_kw), opamp), [STEP])
    t, y = run.tran("out", step=5e-6)
    return t, y, nrmse(tf_step(_ideal_loop(G, kp, kd), t), y)


@pytest.mark.parametrize("ctrl", ["P", "D", "PD"])
def test_closed_loop_matches_python_control(reference, plant, ctrl):
    """Table 15 controllers, ideal-ish op-amp: the ngspice disturbance-step response equals the
    python-control step of G/(1 + C G) (eq. 3.9, C = K_P + K_D s) within 2 % NRMSE
    (derivative filter at 20 kHz)."""
    kp, kd = _gains(reference, ctrl)
    _, _, err = _loop_nrmse(plant, kp, kd, IdealOpAmp())
    print(f"{ctrl}: ideal-ish op-amp, NRMSE {err:.2e}")
    assert err < 0.02


@pytest.mark.parametrize("ctrl", ["P", "D", "PD"])
def test_closed_loop_with_tl07x_model(reference, plant, ctrl):
    """Same with the TL07x-like behavioural op-amp; the departure is reported (measured
    0.35 % P, 0.05 % D, 0.08 % PD NRMSE) and bounded by the same 2 %."""
    kp, kd = _gains(reference, ctrl)
    _, y, err = _loop_nrmse(plant, kp, kd, tl07x())
    print(f"{ctrl}: TL07x model, NRMSE {err:.2e}, max |out| {np.max(np.abs(y)):.3f} V")
    assert err < 0.02


def _damping(sys):
    import control
    p = control.poles(sys)
    p = p[p.imag > 0]
    order = np.argsort(np.abs(p))
    return np.abs(p)[order], (-p.real / np.abs(p))[order]


def test_thesis_differentiator_filter(reference, plant):
    """Section 3.6.1 used C_f = C_d = 3.3 nF.  With R_d = 174.2 kOhm the controller becomes

        C_D(s) = K_D s / (1 + R_d C_f s) = 5.75e-4 s / (1 + 5.75e-4 s)

    (R_d C_f = R_d C_d = K_D numerically): a corner at 1/(2 pi K_D) = 276.8 Hz, and a gain of
    C_d/C_f = 1 above it.  In the band of modes 2-3 (504 and 1281 Hz) only 23 % and 4.5 % of
    the ideal derivative action (Im C) remain.  First-order perturbation of a lightly damped
    mode says the added damping scales with Im C(j w_i); checked within 20 % on the closed-loop
    poles of python-control.  The ngspice loop with that filter follows the filtered model
    (NRMSE < 2 %) and departs from the ideal-D one."""
    G, design = plant
    kd = reference["circuits"]["table15"]["D"]["Kd"]
    thesis = pd_values(kd=kd, c_f=reference["circuits"]["pd_Cd_F"])
    C = thesis.transfer_function()
    num, den = np.array(C.num[0][0]), np.array(C.den[0][0])
    np.testing.assert_allclose(num / den[-1], [kd, 0.0], rtol=1e-3)
    np.testing.assert_allclose(den / den[-1], [kd, 1.0], rtol=1e-3)
    assert thesis.filter_hz == pytest.approx(276.8, abs=0.1)

    w_open, z_open = _damping(G)
    _, z_ideal = _damping(_ideal_loop(G, 0.0, kd))
    _, z_thesis = _damping(loop_transfer_function(G, C))
    for i in (1, 2):                                 # modes 2 and 3
        w = w_open[i]
        remaining = np.imag(C(1j * w)) / (kd * w)
        measured = (z_thesis[i] - z_open[i]) / (z_ideal[i] - z_open[i])
        print(f"mode {i + 1}: zeta open {z_open[i]:.4f}, ideal D {z_ideal[i]:.4f}, "
              f"thesis D {z_thesis[i]:.4f}; Im C left {remaining:.3f}, added damping "
              f"left {measured:.3f}")
        assert measured == pytest.approx(remaining, rel=0.2)
        assert measured < 0.3

    run = simulate(loop_netlist(design, thesis, IdealOpAmp()), [STEP])
    t, y = run.tran("out", step=5e-6)
    assert nrmse(tf_step(loop_transfer_function(G, C), t), y) < 0.02
    departure = nrmse(tf_step(_ideal_loop(G, 0.0, kd), t), y)
    print(f"thesis C_f: NRMSE vs ideal-D loop {departure:.2%}")
    assert departure > nrmse(tf_step(loop_transfer_function(G, C), t), y)


def _error_growth(plant, kp, opamp):
    """Error e = ngspice - ideal loop: envelope ratio (30-40 ms over 10-20 ms), envelope after
    30 ms relative to the range of the ideal response, dominant frequency after 20 ms."""
    import control
    G, design = plant
    run = simulate(loop_netlist(design, pd_values(kp, 0.0), opamp), [Tran(2e-6, 0.04)])
    t, y = run.tran("out", step=2e-6)
    ref = tf_step(loop_transfer_function(G, control.tf(kp, 1)), t)
    e = y - ref
    size = np.abs(e[t > 0.03]).max() / np.ptp(ref)
    growth = np.abs(e[t > 0.03]).max() / np.abs(e[(t > 0.01) & (t < 0.02)]).max()
    tail = e[t > 0.02]
    spectrum = np.abs(np.fft.rfft(tail * np.hanning(tail.size)))
    return growth, size, np.fft.rfftfreq(tail.size, 2e-6)[np.argmax(spectrum)]


@pytest.mark.slow
def test_high_gain_destabilises_the_realistic_circuit(reference, plant):
    """Section 3.6.1 / Table 16: the ROM has an infinite gain margin, yet the electronic loop
    became unstable in LTSpice at K_u = 36.53 (T_u = 342.4 us).  With the ideal-ish op-amp the
    ngspice P loop at K_P = K_u follows python-control (2 % NRMSE, stable); with the TL07x-like
    model the phase lag of the op-amps makes it oscillate: the error decays at K_P = 22, while
    at K_P = 30 and at K_u it grows into a limit cycle larger than half the ideal response's
    range, near 2.6-3 kHz (measured: limit K_P about 25, 2.65 kHz)."""
    ku = reference["circuits"]["table16"]["Ku"]
    _, _, err = _loop_nrmse(plant, ku, 0.0, IdealOpAmp())
    assert err < 0.02
    for kp, unstable in ((22.0, False), (30.0, True), (ku, True)):
        growth, size, f_osc = _error_growth(plant, kp, tl07x())
        print(f"TL07x model, K_P = {kp}: error growth x{growth:.2f} per 20 ms, "
              f"{size:.2f} of the response range, at {f_osc:.0f} Hz")
        if unstable:
            assert size > 0.5 and 2.4e3 < f_osc < 3.2e3     # thesis: 1 / 342.4 us = 2.92 kHz
        else:
            assert growth < 1.0 and size < 0.5
