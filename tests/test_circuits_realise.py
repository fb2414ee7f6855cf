"""Op-amp realisations of PPF, IRC, D feedback, signed PD and any stable C(s), checked three ways:
the section formulas against python-control, the nodal analysis of the generated netlist against
the formulas, and ngspice (AC and step) against python-control."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import control

from avc.circuits.compare import nrmse, peak_relative_error, tf_response
from avc.circuits.eseries import E12, E24, E96
from avc.circuits.netlist import Step
from avc.circuits.ngspice import AC, Tran, simulate
from avc.circuits.nodal import nodal_response
from avc.circuits.opamp import IdealOpAmp, tl07x
from avc.circuits.realise import (C_RANGE, R_RANGE, irc, partial_fractions, ppf, realise,
                                  velocity_feedback)
from avc.circuits.standard import standard_parts
from avc.errors import InvalidRequestError, NumericalError

W2, W3 = 2 * np.pi * 517.0, 2 * np.pi * 1358.0          # modes 2 and 3 of thesis_plate (Table 25)
F = np.geomspace(45.0, 2000.0, 400)                        # the thesis band (Section 3.3)


def _target(r, f):
    return tf_response(r.target, f) if isinstance(r.target, control.TransferFunction) else \
        np.array([r.target(2j * np.pi * x) for x in f]).ravel()


def _step(system, t):
    return np.asarray(control.step_response(system, T=t).outputs, float).ravel()


CASES = {
    "PPF, modes 2 and 3": lambda: ppf([(0.5, W2, 0.1), (0.3, W3, 0.05)]),
    "IRC with feedthrough": lambda: irc(2000.0, 50.0, -0.5),
    "D feedback with filter": lambda: velocity_feedback(1.2e-4, 3.4e-5),
    "PD, Kp = -1": lambda: realise(control.tf([-1 * 3e-4 + 6.3e-4, -1.0], [3e-4, 1.0]), "PD"),
    "PD, Kp = +1": lambda: realise(control.tf([1 * 3e-4 + 6.3e-4, 1.0], [3e-4, 1.0]), "PD"),
    "lead-lag": lambda: realise(control.tf([1.0, 2 * np.pi * 200], [1.0, 2 * np.pi * 2000]) * 3.0),
}


@pytest.mark.parametrize("name", list(CASES))
def test_formulas_and_netlist_realise_c_exactly(name):
    """Ideal op-amps: the section formulas (values -> C) give the controller asked for to
    1e-12 of its peak over 45-2000 Hz (closed form), and the modified nodal analysis of the
    generated netlist (an independent derivation) agrees with the formulas to 1e-10; parts
    within 1 kOhm-1 MOhm and 100 pF-10 uF."""
    r = CASES[name]()
    exact = _target(r, F)
    assert peak_relative_error(exact, r.frequency_response(F)) < 1e-12
    assert peak_relative_error(r.frequency_response(F), nodal_response(r.netlist(IdealOpAmp()), F)) < 1e-10
    assert r.out_of_range() == []


@pytest.mark.parametrize("name", list(CASES))
def test_ngspice_ac_and_step_against_python_control(name):
    """ngspice with the ideal-ish op-amp (gain 1e6): AC within 1e-3 of the peak |C| over
    45-2000 Hz, unit-step NRMSE below 1e-3 over 20 ms (grid 2 us, first sample dropped: the
    deck's step has a 1 ns ramp at t = 0, python-control's is at 0-)."""
    r = CASES[name]()
    run = simulate(r.netlist(IdealOpAmp()), [AC(45.0, 2000.0, 100), Tran(2e-6, 0.02)])
    f, v = run.ac("out")
    t, y = run.tran("out", 2e-6)
    ac = peak_relative_error(_target(r, f), v)
    step = nrmse(_step(r.target, t)[1:], y[1:])
    print(f"{name}: {r.opamps()} op-amps, AC {ac:.2e}, step NRMSE {step:.2e}")
    assert ac < 1e-3 and step < 1e-3


def test_tl07x_with_compensation():
    """TL07x model (GBW 3 MHz, A0 2e5, Rout 100 ohm), PPF at modes 2 and 3: the nodal analysis with
    the same linear op-amp model reproduces ngspice to 1e-8; the Tow-Thomas loop's phase lag
    (about 4 w_n / w_t, the Q enhancement) costs 2.2 % of the peak uncompensated, and the lead
    capacitor with w_n predistortion (gbw_hz) brings it below 0.5 % (measured 0.21 %)."""
    errors = {}
    for gbw in (None, 3e6):
        r = ppf([(0.5, W2, 0.1), (0.3, W3, 0.05)], gbw_hz=gbw)
        net = r.netlist(tl07x())
        f, v = simulate(net, [AC(45.0, 2000.0, 100)]).ac("out")
        assert peak_relative_error(nodal_response(net, f, opamp="netlist"), v) < 1e-8
        errors[gbw] = peak_relative_error(_target(r, f), v)
    print(f"TL07x, PPF: uncompensated {errors[None]:.2e}, compensated {errors[3e6]:.2e}")
    assert errors[None] > 0.01 and errors[3e6] < 0.005


def test_tl07x_step_within_the_rails():
    """TL07x model, IRC with DC gain 40: a 0.1 V step keeps every op-amp inside its +-10.5 V
    rails and follows python-control within 1 % NRMSE over 50 ms (slew and rails inactive)."""
    r = irc(2000.0, 50.0, -0.5)
    run = simulate(r.netlist(tl07x(), wave=Step(0.1)), [Tran(5e-6, 0.05)])
    t, y = run.tran("out", 5e-6)
    err = nrmse(0.1 * _step(r.target, t)[1:], y[1:])
    assert np.max(np.abs(y)) < 10.5
    print(f"IRC, TL07x, 0.1 V step: NRMSE {err:.2e}")
    assert err < 0.01


def _random_system(seed, n_pairs, n_real, feedthrough):
    """A stable modal state space: pairs at 50 Hz-5 kHz with zeta 0.01-0.5, real poles, a D."""
    from scipy.linalg import block_diag
    rng = np.random.default_rng(seed)
    blocks, b, c = [], [], []
    for _ in range(n_pairs):
        wn = 2 * np.pi * 10 ** rng.uniform(np.log10(50), np.log10(5000))
        z = 10 ** rng.uniform(-2, np.log10(0.5))
        blocks.append([[0, 1], [-wn * wn, -2 * z * wn]])
        b += [0, 1]
        c += list(rng.normal(size=2) * [wn * wn, wn])
    for _ in range(n_real):
        p = 2 * np.pi * 10 ** rng.uniform(np.log10(50), np.log10(5000))
        blocks.append([[-p]])
        b.append(1)
        c.append(rng.normal() * p)
    return control.ss(block_diag(*blocks), np.array(b, float)[:, None], np.array(c)[None, :],
                      [[feedthrough * rng.normal()]])


@settings(max_examples=60, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2 ** 31), n_pairs=st.integers(0, 5), n_real=st.integers(0, 3),
       feedthrough=st.sampled_from([0.0, 1.0]), as_tf=st.booleans())
def test_random_stable_controllers_formulas(seed, n_pairs, n_real, feedthrough, as_tf):
    """Random stable C(s) of order 1-13, as a state space or a transfer function: the
    realisation's formulas reproduce C(j w) to 1e-8 of its peak over two decades around its
    poles (the TF path goes through polynomial roots: looser than the eigenvector path)."""
    if n_pairs + n_real == 0:
        n_real = 1
    sys = _random_system(seed, n_pairs, n_real, feedthrough)
    r = realise(control.ss2tf(sys) if as_tf else sys)
    w = r.omega(200)
    exact = np.array([sys(1j * x) for x in w]).ravel()
    assert peak_relative_error(exact, r.response(1j * w)) < 1e-8
    assert r.opamps() == 3 * n_pairs + n_real + 1 + any(wt > 0 for _, wt in r.summer.weights())


@settings(max_examples=6, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2 ** 31), n_pairs=st.integers(1, 4), n_real=st.integers(0, 2))
def test_random_stable_controllers_in_ngspice(seed, n_pairs, n_real):
    """Random stable C(s) (orders 2-10) in ngspice with ideal-ish op-amps: AC within 1e-3 of the
    peak over 20 Hz-20 kHz, unit-step NRMSE within 1e-3 over 20 ms, against python-control.
    ngspice's internal step is held to 0.5 us: at 2 us its trapezoidal rule alone costs 1.1e-3
    NRMSE on a 3.4 kHz pair (8e-5 at 0.5 us)."""
    sys = _random_system(seed, n_pairs, n_real, 1.0)
    r = realise(sys)
    run = simulate(r.netlist(IdealOpAmp()), [AC(20.0, 20e3, 50), Tran(2e-6, 0.02, 5e-7)])
    f, v = run.ac("out")
    t, y = run.tran("out", 2e-6)
    exact = np.array([sys(2j * np.pi * x) for x in f]).ravel()
    assert peak_relative_error(exact, v) < 1e-3
    assert nrmse(_step(sys, t)[1:], y[1:]) < 1e-3


def test_order_20_controller():
    """An H2/LQG-sized controller: 10 pairs, through its eigenvectors, 32 op-amps; ngspice AC
    within 1e-3 of the peak over 20 Hz-20 kHz and step NRMSE below 1e-3 (ideal-ish op-amps); the
    transfer-function path (roots of a degree-20 polynomial) gives the same circuit to 1e-6."""
    sys = _random_system(2026, 10, 0, 1.0)
    r = realise(sys)
    assert r.opamps() == 32 and len(r.sections) == 10
    run = simulate(r.netlist(IdealOpAmp()), [AC(20.0, 20e3, 50), Tran(2e-6, 0.02)])
    f, v = run.ac("out")
    t, y = run.tran("out", 2e-6)
    ac = peak_relative_error(np.array([sys(2j * np.pi * x) for x in f]).ravel(), v)
    step = nrmse(_step(sys, t)[1:], y[1:])
    print(f"order 20: AC {ac:.2e}, step {step:.2e}, cancellation {r.cancellation():.3g}")
    assert ac < 1e-3 and step < 1e-3
    r_tf = realise(control.ss2tf(sys))
    w = r.omega(200)
    assert peak_relative_error(r.response(1j * w), r_tf.response(1j * w)) < 1e-6


@pytest.mark.parametrize("series, mantissas", [("E12", E12), ("E24", E24), ("E96", E96)])
def test_standard_parts(series, mantissas):
    """Standard parts of the PPF: every resistor in ``series``, every capacitor in E12, each
    part's error is its standard value over the value it needed; the reported peak error is
    the formulas' (ideal op-amps), and ngspice on the standard-part deck agrees with those
    formulas to 1e-3 (so the report is what the circuit does).  Measured peak errors (ideal
    op-amps): E12 31 %, E24 5.8 %, E96 1.0 %; w_n shifts within 2 %, 0.3 %, 0.05 %."""
    r = ppf([(0.5, W2, 0.1), (0.3, W3, 0.05)])
    sp = standard_parts(r, series)

    def mantissa(x):
        return round(x / 10 ** np.floor(np.log10(x)), 2)
    for c in sp.choices:
        allowed = E12 if c.name.startswith("C") else mantissas
        assert mantissa(c.standard) in allowed, c
        assert c.error == pytest.approx(c.standard / c.ideal - 1)
    assert set(sp.realisation.parts().values()) <= {c.standard for c in sp.choices}
    w = r.omega()
    peak = np.max(np.abs(sp.realisation.response(1j * w) - r.response(1j * w))) / \
        np.max(np.abs(r.response(1j * w)))
    assert sp.peak_error == pytest.approx(peak)
    ss = sp.realisation.statespace()                   # the standard-part circuit as a model
    assert np.allclose(np.asarray(ss(1j * w)).ravel(), sp.realisation.response(1j * w), rtol=1e-9)
    f, v = simulate(sp.realisation.netlist(IdealOpAmp()), [AC(45.0, 5000.0, 100)]).ac("out")
    assert peak_relative_error(sp.realisation.frequency_response(f), v) < 1e-3
    shifts = max(abs(s["wn_error"]) for s in sp.sections)
    print(f"{series}: peak error {sp.peak_error:.2%}, largest w_n shift {shifts:.3%}, "
          f"zeta {[round(s['zeta_error'], 4) for s in sp.sections]}")
    assert shifts < {"E12": 0.03, "E24": 0.005, "E96": 0.001}[series]
    assert sp.peak_error < {"E12": 0.5, "E24": 0.1, "E96": 0.02}[series]


def test_standard_first_order_sections():
    """IRC and D feedback with E24 resistors and E12 capacitors: the pole 1/(R_b C_b) lies on the
    products' grid (about 10 % steps), so within half a step, 5 % (measured 0 % for the IRC's
    7.96 Hz, -2.0 % for tau = 34 us); peak error within 5 % (measured 2.0 %, 1.0 %)."""
    for r in (irc(2000.0, 50.0, -0.5), velocity_feedback(1.2e-4, 3.4e-5)):
        sp = standard_parts(r, "E24")
        print(f"{r.implements}: pole {sp.sections[0]['wn_error']:+.2%}, peak {sp.peak_error:.2%}")
        assert abs(sp.sections[0]["wn_error"]) < 0.05 and sp.sections[0]["zeta_error"] is None
        assert sp.peak_error < 0.05


def test_partial_fractions_state_space_matches_transfer_function():
    """Eigenvector and root paths give the same modes (1e-9) for an 8th-order system."""
    sys = _random_system(7, 3, 2, 1.0)
    a, d1 = partial_fractions(sys)
    b, d2 = partial_fractions(control.ss2tf(sys))
    assert d1 == pytest.approx(d2, rel=1e-9)
    for m1, m2 in zip(a, b):
        assert m1.wn == pytest.approx(m2.wn, rel=1e-9)
        assert m1.b == pytest.approx(m2.b, rel=1e-6, abs=1e-9 * abs(m1.b) + 1e-12)


def test_ppf_equal_filters_and_controller_objects():
    """Two equal PPF filters are allowed (no decomposition); an object with to_tf() and a loop
    delay is realised without the delay, which the deck states."""
    r = ppf([(0.5, W2, 0.1), (0.5, W2, 0.1)])
    assert np.allclose(r.frequency_response(F), 2 * tf_response(
        control.tf([0.5 * W2 ** 2], [1, 0.2 * W2, W2 ** 2]), F), rtol=1e-12)

    class Controller:
        delay = 20e-6

        def to_tf(self):
            return control.tf([1.0], [1e-3, 1.0])
    r = realise(Controller())
    assert "20 us loop delay is not part of the circuit" in r.implements


@pytest.mark.parametrize("system, error, words", [
    (control.tf([1.0], [1.0, -1.0]), InvalidRequestError, "left half-plane"),
    (control.tf([1.0], [1.0, 0.0]), InvalidRequestError, "left half-plane"),
    (control.tf([1.0, 0.0], [1.0]), InvalidRequestError, "improper"),
    (control.tf([1.0], [1.0, 1.0], 1e-3), InvalidRequestError, "discrete-time"),
    (control.tf([0.0], [1.0]), InvalidRequestError, "zero"),
    (control.tf([1.0], [1.0, 2.0, 1.0]), NumericalError, "repeated"),
    ("C(s)", InvalidRequestError, "cannot realise"),
])
def test_refusals(system, error, words):
    """Unstable, integrating, improper, discrete-time, zero, repeated-pole and non-system
    controllers are refused with a message that says why."""
    with pytest.raises(error, match=words):
        realise(system)


def test_parts_out_of_range_are_reported():
    """A 5 mHz filter needs more than 10 uF or 1 MOhm (1/(2 pi 5e-3 x 10e-6) = 3.2 MOhm): the
    parts are built and reported."""
    r = ppf([(1.0, 2 * np.pi * 0.005, 0.5)])
    bad = r.out_of_range()
    assert bad and all(not (R_RANGE[0] <= v <= R_RANGE[1]) if n.startswith("R")
                       else not (C_RANGE[0] <= v <= C_RANGE[1]) for n, v, _ in bad)
