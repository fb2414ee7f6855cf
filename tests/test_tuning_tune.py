"""CasADi tune_pd: ROM with Ms <= 2 against scaled Ziegler-Nichols, robust tuning, gradients,
protection against modes above the ROM band (Section 3.6.2.2), infeasible limits."""

import control
import numpy as np
import pytest

from avc.analysis import LoopResponse
from avc.errors import InvalidRequestError
from avc.tuning import (PDController, PDTuningProblem, band_decay_rate, tune_pd,
                        ultimate_gain, verify_pd, ziegler_nichols)
from test_analysis_plants import rom, synthetic_plate, uncertainty_weight

BAND = (2000.0, 10000.0)      # the 2nd and 3rd modes (3169 and 8047 rad/s, Table 13)
DENSE = np.logspace(1, 6.5, 200_000)


def _ms(plant, pd, w=DENSE):
    h = pd.response(w) * LoopResponse(plant)(w)
    return float(np.max(1 / np.abs(1 + h)))


def _stable(plant, pd):
    from avc.tuning import closed_loop_matrices
    return bool(np.all(np.linalg.eigvals(closed_loop_matrices(plant, pd)[0]).real < 0))


@pytest.fixture(scope="module")
def G(reference):
    return rom(reference)


@pytest.fixture(scope="module")
def tuned(G):
    return tune_pd(G, ms_max=2.0, kp_bounds=(0, 1000), kd_bounds=(0, 0.1), band=BAND)


def _best_scaled_zn(G, ms_max=2.0):
    """Best k (fine log grid, no stop at the first violation) with Ms(k * ZN PD) <= ms_max."""
    u = ultimate_gain(G)
    zn = ziegler_nichols(u.Ku, u.Tu, "PD")
    best = (0.0, None)
    for k in np.logspace(-3, 2, 300):
        pd = PDController(k * zn.Kp, k * zn.Kd)
        if _stable(G, pd) and _ms(G, pd, DENSE[::10]) <= ms_max:
            rate = band_decay_rate(G, pd, BAND)
            if rate > best[0]:
                best = (rate, pd)
    return best


def _filtered_settling(G, pd):
    import scipy.signal as sg
    from avc.analysis import settling_time
    from avc.tuning import disturbance_response
    t = np.linspace(0, 0.1, 100_001)
    _, y, _ = disturbance_response(G, pd, t)
    yf = sg.sosfilt(sg.butter(6, 200, "highpass", fs=1 / (t[1] - t[0]), output="sos"), y)
    return settling_time(t, yf, band=0.02 * np.max(np.abs(yf)), final=0.0)


def test_tune_rom_ms2_beats_scaled_zn(G, tuned):
    """Ms <= 2 on an independent 200 000-point grid (tolerance 0.1 %), closed-loop stable, and
    the slowest 2nd/3rd-mode decay rate at least that of the best scaled ZN PD (k Kp, k Kd)
    meeting the same Ms limit (measured: 346 against 47.3 1/s, 7.3 times; high-pass filtered
    step response settling 15 against 29 ms)."""
    pd = tuned.controller
    assert _ms(G, pd) <= 2.0 * 1.001
    assert _stable(G, pd)
    assert all(c.ok for c in tuned.checks)
    zn_rate, zn_pd = _best_scaled_zn(G)
    assert zn_pd is not None
    assert tuned.decay_rate >= zn_rate
    # the same ordering in the time domain: 6th-order 200 Hz high-pass of the step response
    # (as Figure 85 shows modes 2-3), settling into 2 % of its own peak
    assert _filtered_settling(G, pd) <= _filtered_settling(G, zn_pd)
    print(f"\ntune_pd: Kp={pd.kp:.4g} Kd={pd.kd:.4g} decay {tuned.decay_rate:.1f} 1/s "
          f"(ts {1e3 * tuned.settling_time:.2f} ms); best scaled ZN: Kp={zn_pd.kp:.4g} "
          f"Kd={zn_pd.kd:.4g} decay {zn_rate:.1f} 1/s; ratio {tuned.decay_rate / zn_rate:.2f}")


def test_robust_tuning_three_perturbed_plants(G):
    """Three plants (gain -10 %/0/+10 %, poles and zeros -3 %/0/+3 % in frequency): one
    controller meeting Ms <= 2 and stability on each (independent dense check)."""
    plants = [1.1 * G, G, 0.9 * G]
    plants = [control.tf(p.num[0][0] * np.array([f ** -i for i in range(len(p.num[0][0]) - 1, -1, -1)]),
                         p.den[0][0] * np.array([f ** -i for i in range(len(p.den[0][0]) - 1, -1, -1)]))
              for p, f in zip(plants, (0.97, 1.0, 1.03))]
    r = tune_pd(plants, ms_max=2.0, kp_bounds=(0, 1000), kd_bounds=(0, 0.1), band=BAND,
                tau=(1e-6, 1e-3))
    for p in plants:
        assert _stable(p, r.controller)
        assert _ms(p, r.controller) <= 2.0 * 1.001


def test_gradients_match_finite_differences(G):
    """CasADi Jacobian of every constraint (Ms grid, eigenvalue callbacks, actuator Tustin
    simulation) against central differences: relative error < 1e-5."""
    import casadi as ca
    prob = PDTuningProblem(G, ms_max=2.0, kp_bounds=(0, 100), kd_bounds=(0, 0.01), band=BAND,
                           tau=(1e-6, 1e-3), delay=1e-5, weight=uncertainty_weight(),
                           v_max=5.0, peak_steps=200)
    fg, x0 = prob.functions(start=[5.0, 1e-3, 3e-5])
    x = ca.MX.sym("x", x0.size)
    jac = ca.Function("j", [x], [ca.jacobian(fg(x)[1], x)])
    J = np.asarray(jac(x0))
    for i in range(x0.size):
        h = 1e-6 * max(1.0, abs(x0[i]))
        e = np.zeros_like(x0)
        e[i] = h
        fd = (np.asarray(fg(x0 + e)[1]) - np.asarray(fg(x0 - e)[1])).ravel() / (2 * h)
        scale = np.maximum(np.abs(fd), np.max(np.abs(fd)) * 1e-6 + 1e-12)
        assert np.max(np.abs(J[:, i] - fd) / scale) < 1e-5, i


def tune_protected(G):
    """tune_pd on the ROM with a 20 us delay, a tuned derivative filter and |W T| < 1."""
    return tune_pd(G, ms_max=2.0, kp_bounds=(0, 1000), kd_bounds=(0, 0.1), band=BAND,
                   tau=(1e-6, 1e-3), delay=20e-6, weight=uncertainty_weight())


def test_protection_against_modes_above_band(G, reference, tuned):
    """Section 3.6.2.2: gains that look perfect on the ROM fail on a plant with modes above
    its band.  The hand-tuned 750 + 0.085 s and the unprotected tune_pd result are stable
    on the ROM and unstable on the synthetic plate; tuned with a 20 us delay, a realisable
    derivative and |W T| < 1, the controller is stable with Ms <= 2 on the synthetic plate."""
    plate = synthetic_plate(reference)
    hand = PDController(750, 0.085, tau=1e-7)
    assert _stable(G, hand) and not _stable(plate, hand)
    fast = PDController(tuned.controller.kp, tuned.controller.kd, tau=1e-7)
    assert _stable(G, fast) and not _stable(plate, fast)
    r = tune_protected(G)
    check = verify_pd([plate], r.controller, ms_max=2.0)[0]
    assert check.stable_eigenvalues and check.stable_nyquist
    assert check.Ms <= 2.0 * 1.001
    assert r.decay_rate > band_decay_rate(G, PDController(0, 0, tau=1e-5), BAND)


def test_actuator_limit_and_crossover_limit(G):
    """A peak actuator limit of 0.5 V for a 1 V step (exact ZOH check within 1 %) and a
    crossover limit of 2e4 rad/s are met."""
    r = tune_pd(G, ms_max=2.0, kp_bounds=(0, 1000), kd_bounds=(0, 0.1), band=BAND,
                tau=(1e-5, 1e-3), v_max=0.5, wc_max=2e4)
    c = r.checks[0]
    assert c.peak_actuator <= 0.5 * 1.01
    assert c.max_L_above_wc <= 1.001


def test_infeasible_limit_names_the_constraint(G):
    with pytest.raises(InvalidRequestError, match="peak actuator"):
        tune_pd(G, ms_max=2.0, kp_bounds=(5, 10), kd_bounds=(0, 1e-3), band=BAND,
                tau=(1e-5, 1e-3), v_max=1e-3, x0=(5.0, 1e-6, 1e-4))


def test_bad_plants_are_rejected():
    with pytest.raises(InvalidRequestError, match="improper"):
        tune_pd(control.tf([1, 0, 1], [1, 1]))
    with pytest.raises(InvalidRequestError, match="stable plants"):
        tune_pd(control.tf([1], [1, -1, 4]))
    with pytest.raises(InvalidRequestError, match="Ms_max"):
        tune_pd(control.tf([1], [1, 1, 4]), ms_max=0.9)


@pytest.fixture(scope="module")
def rom_frd(G):
    w = np.logspace(np.log10(2 * np.pi * 10), np.log10(2 * np.pi * 5000), 3000)
    return control.FrequencyResponseData(G(1j * w), w)


def test_tune_on_measured_frd(G, rom_frd):
    """Tuning on frequency data (band-peak objective, Nyquist stability): the controller meets
    Ms <= 2 on the exact ROM (200 000 points, 0.5 % for the spline between data points) and is
    stable on the ROM (closed-loop eigenvalues, which the tuner never saw)."""
    opts = dict(ms_max=2.0, kp_bounds=(0, 1000), kd_bounds=(0, 0.1), band=BAND,
                tau=(1e-5, 1e-3), delay=20e-6)
    r = tune_pd(rom_frd, **opts)
    assert r.decay_rate is None and r.checks[0].stable_eigenvalues is None
    assert r.checks[0].stable_nyquist
    assert _ms(G, r.controller) <= 2.0 * 1.005
    assert _stable(G, r.controller)
    assert any("end of the data" in a or "Ms" in a for a in r.active)


def test_peak_objective_unprotected_goes_to_the_gain_bounds(G, reference):
    """Like the hand-tuned 750 + 0.085 s (Section 3.5): minimising the band peak of y/d with an
    ideal derivative drives both gains to their bounds, Ms stays about 1 on the ROM - and the
    same gains are unstable on the synthetic plate."""
    r = tune_pd(G, ms_max=2.0, kp_bounds=(0, 1000), kd_bounds=(0, 0.1), band=BAND,
                objective="peak")
    assert r.controller.kp == pytest.approx(1000) and r.controller.kd == pytest.approx(0.1)
    assert r.checks[0].Ms == pytest.approx(1.0, abs=0.02)
    plate = synthetic_plate(reference)
    assert not _stable(plate, PDController(r.controller.kp, r.controller.kd, tau=1e-7))


def test_measured_plants_refuse_actuator_limit(rom_frd):
    with pytest.raises(InvalidRequestError, match="time simulation"):
        tune_pd(rom_frd, v_max=1.0)
