"""The sampled loop (eqs. 3.15-3.17) against python-control, HHT-alpha's order, saturation, bad input."""

import control
import numpy as np
import pytest
import scipy.sparse as sp

from avc.errors import InvalidRequestError, UnstableError
from avc.simulate import (DiscretePD, Ports, SecondOrderPlant, StateSpacePlant, closed_loop_poles, lowpass_zoh,
                          simulate_loop)
from avc.systems.second_order import SecondOrderSystem

TS = 20e-6
PORTS = Ports(["actuator"], ["sensor", "tip"], {"sensor"})
# gains stable around the plant below at 20 us (closed-loop |z|max 0.99987 and 0.99989)
STABLE = {"backward": (1.0, 2e-4), "thesis": (0.5, 1e-4)}
W = 2 * np.pi * np.array([100.0, 500.0, 1400.0])
CM = np.vstack([0.03 * W ** 2, [1e-6, 2e-7, 1e-8]])
DS = np.array([[-0.01], [0.0]])


def _statespace():
    """Three collocated modes (100, 500, 1400 Hz, zeta 1 %), states [q, q'], a static-correction
    feedthrough on the sensor."""
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-np.diag(W ** 2), -np.diag(0.02 * W)]])
    return control.ss(A, np.r_[np.zeros(3), np.ones(3)][:, None], np.hstack([CM, np.zeros((2, 3))]), DS)


def _system():
    """The same plant as a SecondOrderSystem; the feedthrough is one algebraic unknown s = D_s w."""
    M = sp.diags([1.0, 1.0, 1.0, 0.0])
    D = sp.diags(np.r_[0.02 * W, 0.0])
    K = sp.diags(np.r_[W ** 2, 1.0])
    C = np.hstack([CM, [[1.0], [0.0]]])
    return SecondOrderSystem(M, D, K, np.r_[1.0, 1.0, 1.0, DS[0, 0]][:, None], C, inputs=["actuator"],
                             outputs=["sensor", "tip"])


def _plant(ts=TS):
    return StateSpacePlant.from_statespace(_statespace(), ts, PORTS)


def _control_reference(plant, pd, d):
    """Sensor, tip and actuator of the same sampled loop by python-control: y = P (d + u), u = K y."""
    K = control.ss(pd.transfer_function())
    # the loop samples the outputs before the new input acts: D sees the previous input (z^-1 D)
    delay = control.ss(control.TransferFunction([1.0], [1.0, 0.0], plant.ts))
    Ps, Pt = (control.ss(plant.Ad, plant.Bd, plant.C[[r]], 0 * plant.D[[r]], plant.ts)
              + plant.D[r, 0] * delay for r in (0, 1))
    T = np.arange(d.size) * plant.ts
    V = control.forced_response(control.feedback(control.ss([], [], [], [[1.0]], plant.ts), K * Ps, sign=+1),
                                T, d).outputs
    return (control.forced_response(Ps, T, V).outputs, control.forced_response(Pt, T, V).outputs, V)


def test_filter_of_eq_3_16():
    # eq. 3.16: ZOH of 4000 pi / (s + 4000 pi) at 20 us is 0.22 / (z - 0.78) (printed to 2 digits)
    a, b = lowpass_zoh(2000.0, 20e-6)
    assert a == pytest.approx(np.exp(-0.08 * np.pi), rel=1e-15)
    assert round(a, 2) == 0.78 and round(b, 2) == 0.22


@pytest.mark.parametrize("law", ["thesis", "backward"])
def test_loop_equals_python_control(law):
    # the hand-written loop (filter, PD law, delays) around the ZOH-exact plant equals python-control's
    # discrete closed loop of the same sampled system; tolerance 1e-6 relative to the peak
    plant = _plant()
    pd = DiscretePD(*STABLE[law], TS, law=law, rails=(-1e9, 1e9))
    n = 3000
    d = np.full(n + 1, 8.0)
    res = simulate_loop(plant, pd, n, disturbance=d)
    ys, yt, V = _control_reference(plant, pd, d)
    for mine, ref in ((res.output("sensor"), ys), (res.output("tip"), yt), (res.actuator, V)):
        assert np.max(np.abs(mine - ref)) < 1e-6 * np.max(np.abs(ref))
    assert np.max(np.abs(res.actuator - 8.0)) > 0.1     # the controller did act


def test_pd_laws_differ_as_stated():
    # eq. 3.17 as printed: C(z) = Kp z^-1 - Kd (1 - z^-1) z^-1 / Ts; backward: Kp + Kd (1 - z^-1) / Ts
    # (the filter b / (z - a) of eq. 3.16 in front, sign -1 of e = -y); checked at z = e^{j w Ts}, tol 1e-12
    a, b = lowpass_zoh(2000.0, TS)
    z = np.exp(1j * 2 * np.pi * 700.0 * TS)
    kp, kd = 3.0, 2e-4
    gf = b / (z - a)
    for law, c in (("thesis", kp / z - kd / TS * (1 - 1 / z) / z), ("backward", kp + kd / TS * (1 - 1 / z))):
        tf = DiscretePD(kp, kd, TS, law=law).transfer_function()
        assert complex(tf(z)) == pytest.approx(-c * gf, rel=1e-12)


def test_hht_difference_is_second_order():
    # full-order HHT-alpha (static correction as algebraic unknowns) in the same loop against the ZOH-exact
    # loop: the difference shrinks at second order as the integrator step is halved (slope 2 +- 0.15)
    exact = simulate_loop(_plant(), DiscretePD(*STABLE["backward"], TS, "backward"), 2000).output("sensor")
    errs = []
    for sub in (1, 2, 4, 8):
        plant = SecondOrderPlant(_system(), TS, ["sensor"], alpha=0.1, substeps=sub)
        y = simulate_loop(plant, DiscretePD(*STABLE["backward"], TS, "backward"), 2000, check=False).output("sensor")
        errs.append(np.max(np.abs(y - exact)) / np.max(np.abs(exact)))
    slope = np.polyfit(np.log([1, 2, 4, 8]), np.log(errs), 1)[0]
    assert -2.15 < slope < -1.85, errs
    # the stability check of a full-order plant runs on its modal reduction: the same poles as the exact
    # state space of the same plant (2 of its 3 modes kept + static correction; tol 1e-6 on |z|max)
    full = SecondOrderPlant(_system(), TS, ["sensor"], check_modes=2)
    pd = DiscretePD(*STABLE["backward"], TS, "backward")
    assert np.max(np.abs(closed_loop_poles(full, pd))) == pytest.approx(
        np.max(np.abs(closed_loop_poles(_plant(), pd))), abs=1e-6)
    assert errs[0] < 0.05     # 2.1 % at 20 us with alpha = 0.1 (phase error at omega h = 0.18 over 56 cycles)


def test_saturation_keeps_the_loop_bounded():
    # a linearly unstable gain (P = 20, |z|max 1.03) with the +-12 V rails: the actuator never leaves the rails
    # and the sensor stays within the BIBO bound 12 V * l1-norm of the sampled plant's impulse response
    plant = _plant()
    pd = DiscretePD(20.0, 0.0, TS, "backward")
    with pytest.raises(UnstableError):
        simulate_loop(plant, pd, 100)
    res = simulate_loop(plant, pd, 20000, check=False)
    assert np.max(np.abs(res.actuator)) <= 12.0
    assert np.isclose(np.max(np.abs(res.actuator)), 12.0)        # saturation was active
    x, l1 = plant.Bd[:, 0].copy(), abs(plant.D[0, 0])
    for _ in range(60000):
        l1 += abs(plant.C[0] @ x)
        x = plant.Ad @ x
    assert np.max(np.abs(res.output("sensor"))) <= 12.0 * l1


def test_bad_input():
    plant = _plant()
    # filter corner above Nyquist: 2 kHz at 300 us (Nyquist 1.67 kHz)
    with pytest.raises(InvalidRequestError, match="too large for the 2000 Hz low-pass"):
        DiscretePD(1.0, 0.0, 300e-6)
    # a step too large for the sampled PD: stable at 20 us, unstable at 60 us (|z|max 1.0059)
    slow = _plant(60e-6)
    with pytest.raises(UnstableError, match="Ts = 6e-05"):
        simulate_loop(slow, DiscretePD(*STABLE["backward"], 60e-6, "backward"), 10)
    # a controller on an output that is not a sensor electrode, or on a missing actuator
    with pytest.raises(InvalidRequestError, match="not a sensor electrode"):
        simulate_loop(plant, DiscretePD(1.0, 0.0, TS), 10, sensor="tip")
    with pytest.raises(InvalidRequestError, match="no input"):
        simulate_loop(plant, DiscretePD(1.0, 0.0, TS), 10, actuator="sensor")
    with pytest.raises(InvalidRequestError, match="unknown PD law"):
        DiscretePD(1.0, 0.0, TS, law="forward")
    with pytest.raises(InvalidRequestError, match="sampled at"):
        simulate_loop(plant, DiscretePD(1.0, 0.0, 10e-6), 10)
    # a Rayleigh shortcut that does not match the system's damping (here 0.02 omega_i per mode)
    with pytest.raises(InvalidRequestError, match="not Rayleigh"):
        SecondOrderPlant(_system(), TS, ["sensor"], rayleigh=(1.0, 1e-6))


def test_base_acceleration_input_column():
    # a constant base acceleration a_g on a damped 4-mass chain, entering as the input column -M r (relative
    # coordinates, r = 1): the loop settles on the static relative displacement K^-1 (-M r a_g) (closed form,
    # tol 1e-6 relative), for the full-order and the ZOH modal paths alike
    n = 4
    K = sp.diags([2 * np.ones(n), -np.ones(n - 1), -np.ones(n - 1)], [0, 1, -1]).tolil()
    K[n - 1, n - 1] = 1.0
    K = 1e6 * K.tocsr()
    M = sp.identity(n, format="csr")
    sys = SecondOrderSystem(M, 0.002 * K + 10 * M, K, np.column_stack([np.eye(n)[:, 0], -M @ np.ones(n)]),
                            np.eye(n)[[0, n - 1]], inputs=["actuator", "base"], outputs=["sensor", "tip"])
    static = np.linalg.solve(K.toarray(), -np.ones(n) * 9.81)[n - 1]
    for plant in (SecondOrderPlant(sys, 1e-4, ["sensor"]), StateSpacePlant.from_system(sys, 1e-4, 3, ["sensor"])):
        res = simulate_loop(plant, None, 5000, disturbance=0.0, inputs={"base": 9.81})
        assert res.output("tip")[-1] == pytest.approx(static, rel=1e-6)
    # the Rayleigh shortcut (D = 10 M + 0.002 K applied with two products) gives the same steps (tol 1e-12)
    plain, short = (simulate_loop(SecondOrderPlant(sys, 1e-4, ["sensor"], rayleigh=r), None, 500,
                                  inputs={"base": 9.81}).output("tip") for r in (None, (10.0, 0.002)))
    assert np.max(np.abs(plain - short)) <= 1e-12 * np.max(np.abs(plain))
    with pytest.raises(InvalidRequestError, match="not outputs of the system"):
        SecondOrderPlant(sys, 1e-4, ["base"])


def test_plant_from_python_control_statespace():
    # a continuous control.StateSpace discretised by ZOH (our expm) against control.c2d of the same system and
    # the SecondOrderSystem's own exact conversion (algebraic unknown eliminated): tol 1e-9 of the peak;
    # a discrete model at another rate is refused
    a = _plant()
    b = StateSpacePlant.from_statespace(_system().to_statespace(), TS, PORTS)
    c = StateSpacePlant.from_statespace(control.c2d(_statespace(), TS, "zoh"), TS, PORTS)
    pd = DiscretePD(*STABLE["thesis"], TS)
    ya, yb, yc = (simulate_loop(p, pd, 500).output("sensor") for p in (a, b, c))
    assert np.max(np.abs(ya - yb)) <= 1e-9 * np.max(np.abs(ya))
    assert np.max(np.abs(ya - yc)) <= 1e-9 * np.max(np.abs(ya))
    with pytest.raises(InvalidRequestError, match="sampled at"):
        StateSpacePlant.from_statespace(control.c2d(_statespace(), 2 * TS), TS, PORTS)


def test_progress_hook_sees_every_percent_and_can_stop():
    """``progress(k, n)`` is called at each 1 % of the samples and at the end; raising from it
    stops the run (a user's interrupt)."""
    calls = []
    res = simulate_loop(_plant(), DiscretePD(*STABLE["backward"], TS, "backward"), 999,
                        progress=lambda k, n: calls.append((k, n)))
    assert calls[0] == (10, 1000) and calls[-1] == (1000, 1000) and len(calls) == 100
    assert res.t.size == 1000

    def stop(k, n):
        raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        simulate_loop(_plant(), None, 500, progress=stop)
