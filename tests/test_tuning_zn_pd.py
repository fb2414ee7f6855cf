"""Ziegler-Nichols (Table 2, Section 3.5), PD controllers and the disturbance loop (eq. 3.9)."""

import control
import numpy as np
import pytest

from avc.analysis import allmargin, mse, overshoot, settling_time, step_metrics
from avc.errors import InvalidRequestError
from avc.tuning import (PDController, closed_loop_matrices, dc_gain_change,
                        disturbance_response, ultimate_gain, ziegler_nichols)
from test_analysis_plants import rom


@pytest.fixture(scope="module")
def G(reference):
    return rom(reference)


def test_ultimate_gain_3deg_rule(G, reference):
    """[rom.ziegler_nichols]: Ku within 6 % of 16.52 printed; within 0.1 % of the fine-grid
    17.37; at Ku the smallest phase margin of Ku*G is 3 deg (+-1e-6)."""
    zn = reference["rom"]["ziegler_nichols"]
    u = ultimate_gain(G, 3.0)
    assert u.method == "phase-margin threshold"
    assert u.Ku == pytest.approx(zn["Ku"], rel=0.06)
    assert u.Ku == pytest.approx(zn["derived_Ku_at_3deg"], rel=1e-3)
    assert allmargin(u.Ku * G).pm == pytest.approx(3.0, abs=1e-6)
    assert allmargin(0.999 * u.Ku * G).pm > 3.0
    # Tu from our crossover (15501 rad/s); the thesis prints 348.2 us from 2872 Hz
    assert u.Tu == pytest.approx(2 * np.pi / u.w_u)


def test_minimum_pm_at_printed_ku(G, reference):
    """[rom.ziegler_nichols].derived: at K = 16.52 the smallest PM is 3.18 deg at 15357 rad/s."""
    m = allmargin(reference["rom"]["ziegler_nichols"]["Ku"] * G)
    i = int(np.argmin(m.phase_margins))
    assert m.phase_margins[i] == pytest.approx(3.18, abs=0.01)
    assert m.pm_frequencies[i] == pytest.approx(15357, rel=1e-3)


def test_table_2_with_printed_ku_tu(reference):
    """Table 2 / eq. 3.7 / Table 15 with the printed Ku = 16.52, Tu = 348.2 us:
    P: Kp = 8.26; PD: Kp = 13.22, Td = 43.5 us, Kd = Kp Tu/8 = 5.75e-4 (rounding, 0.2 %)."""
    zn = reference["rom"]["ziegler_nichols"]
    ku, tu = zn["Ku"], zn["Tu_us"] * 1e-6
    assert ziegler_nichols(ku, tu, "P").Kp == pytest.approx(zn["P"]["Kp"], rel=2e-3)
    pd = ziegler_nichols(ku, tu, "PD")
    assert pd.Kp == pytest.approx(zn["PD"]["Kp"], rel=2e-3)
    assert pd.Td == pytest.approx(zn["PD"]["Td_us"] * 1e-6, rel=2e-3)
    assert pd.Kd == pytest.approx(zn["PD"]["Kd"], rel=2e-3)
    pid = ziegler_nichols(ku, tu, "PID")
    assert pid.Ki == pytest.approx(0.6 * ku / (tu / 2)) and pid.Kd == pytest.approx(0.6 * ku * tu / 8)
    with pytest.raises(InvalidRequestError):
        ziegler_nichols(ku, tu, "PIDF")


def test_zn_from_our_ku(G):
    """Table 2 applied to our Ku, Tu: Kp(P) = Ku/2, Kp(PD) = 0.8 Ku, Kd = Kp Tu / 8."""
    u = ultimate_gain(G)
    pd = ziegler_nichols(u.Ku, u.Tu, "PD")
    assert pd.Kd == pytest.approx(0.8 * u.Ku * u.Tu / 8)
    assert ziegler_nichols(u.Ku, u.Tu, "P").Kp == pytest.approx(u.Ku / 2)


def test_finite_gain_margin_gives_ku():
    """Closed form: L = 1/(s+1)^3 has Ku = 8 at w = sqrt(3) rad/s."""
    u = ultimate_gain(control.tf([1], [1, 3, 3, 1]))
    assert u.method == "gain margin"
    assert u.Ku == pytest.approx(8.0, rel=1e-9) and u.w_u == pytest.approx(np.sqrt(3), rel=1e-9)


def test_pd_from_circuit_table_19():
    """Table 19: R_p = 10 kOhm -> Kp = 1; R_d = 100 kOhm, C_d = 6.6 nF -> Kd = 6.6e-4 (exact)."""
    pd = PDController.from_circuit(r_p=10e3, r_d=100e3, c_d=6.6e-9, c_f=0.1e-9)
    assert pd.kp == pytest.approx(1.0) and pd.kd == pytest.approx(6.6e-4)
    assert pd.tau == pytest.approx(1e-5)
    w = np.array([10.0, 1e4, 1e6])
    np.testing.assert_allclose(pd.response(w),
                               pd.transfer_function()(1j * w), rtol=1e-12)


def test_closed_loop_matches_python_control_feedback(G):
    """Eq. 3.9: G/(1 + C G) from closed_loop_matrices equals control.feedback (1e-8)."""
    pd = PDController(12.0, 6e-4, tau=2e-5)
    A, B, C, D = closed_loop_matrices(G, pd)
    cl = control.ss(A, B, C[:1], D[:1])
    ref = control.feedback(control.ss(G), control.ss(pd.transfer_function()))
    w = np.logspace(2, 5, 200)
    np.testing.assert_allclose(cl(1j * w).ravel(), ref(1j * w).ravel(), rtol=1e-7)
    ideal = PDController(750, 0.085)
    A, B, C, D = closed_loop_matrices(G, ideal)
    ref = G / (1 + ideal.transfer_function() * G)
    np.testing.assert_allclose(control.ss(A, B, C[:1], D[:1])(1j * w).ravel(),
                               ref(1j * w).ravel(), rtol=1e-6)


def test_dc_gain_change_eq_2_82(G):
    """Eq. 2.82: ST_P / ST_u = 1/(1 + K_H Kp); eq. 2.84: a pure D leaves it unchanged."""
    kh = control.dcgain(G)
    assert dc_gain_change(G, PDController(750, 0.085)) == pytest.approx(1 / (1 + 750 * kh))
    assert dc_gain_change(G, PDController(0, 5.75e-4)) == 1.0
    t = np.linspace(0, 0.5, 20001)
    _, y, u = disturbance_response(G, PDController(8.26, 0.0, tau=1e-5), t)
    assert y[-1] == pytest.approx(kh / (1 + 8.26 * kh), rel=1e-3)


def test_hand_tuned_pd_on_rom(G, reference):
    """Section 3.5: ideal 750 + 0.085 s on the ROM: stable, Ms about 1 (within 1 %), disturbance
    DC gain ~1e-3 (Section 3.5: 'close to 1e-3'; here 1.3e-3), 2 % settling below 1 ms
    (here 0.45 ms; the open loop takes 222 ms)."""
    from avc.analysis import sensitivity_peaks
    hp = reference["rom"]["ziegler_nichols"]["hand_tuned_PD"]
    pd = PDController(hp["Kp"], hp["Kd"])
    L = control.series(pd.transfer_function(), G)
    assert allmargin(L).stable
    assert sensitivity_peaks(L).Ms == pytest.approx(1.0, rel=0.01)
    t = np.linspace(0, 0.01, 20001)
    _, y, u = disturbance_response(G, pd, t)
    assert y[-1] == pytest.approx(1.3e-3, rel=0.05)
    assert settling_time(t, y, percent=2) < 1e-3


def test_ideal_derivative_needs_relative_degree_two():
    with pytest.raises(InvalidRequestError, match="algebraic loop"):
        closed_loop_matrices(control.tf([1, 1], [1, 2, 10]), PDController(1, 1))
    with pytest.raises(InvalidRequestError, match="improper"):
        closed_loop_matrices(control.tf([1, 1, 1], [1, 2]), PDController(1, 1, tau=1e-3))


def test_time_metrics_closed_form():
    """First-order step 1 - exp(-t): 2 % settling at ln 50 (grid 1e-4); MSE of a constant is 0;
    underdamped overshoot exp(-pi zeta/sqrt(1-zeta^2)) (Ogata, eq. 5-21) within 0.1 %."""
    t = np.linspace(0, 10, 100_001)
    y = 1 - np.exp(-t)
    assert settling_time(t, y, percent=2, final=1.0) == pytest.approx(np.log(50), abs=2e-4)
    assert settling_time(t, y, band=0.02, final=1.0) == pytest.approx(np.log(50), abs=2e-4)
    assert mse(np.full(10, 3.0)) == 0.0
    zeta = 0.2
    wd = np.sqrt(1 - zeta ** 2)
    yy = 1 - np.exp(-zeta * t) / wd * np.sin(wd * t + np.arccos(zeta))
    assert overshoot(yy, final=1.0) == pytest.approx(
        100 * np.exp(-np.pi * zeta / np.sqrt(1 - zeta ** 2)), rel=1e-3)
    m = step_metrics(t, yy, u=-yy, percent=2, final=1.0)
    assert m["peak_actuator"] == pytest.approx(np.max(yy))
    with pytest.raises(InvalidRequestError):
        settling_time(t, y)


def test_response_plots_are_written(G, tmp_path):
    """Figures 70 and 71: the PNG files are written (atomically) and are non-trivial."""
    from avc.plots.control import plot_closed_loop_bode, plot_disturbance_response
    a = plot_disturbance_response(G, PDController(13.22, 5.75e-4, tau=1e-5), tmp_path / "a.png")
    b = plot_closed_loop_bode(G, {"P": PDController(8.26, 0.0), "PD": PDController(13.22, 5.75e-4)},
                              tmp_path / "b.png")
    assert a.stat().st_size > 10_000 and b.stat().st_size > 10_000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "b.png"]
