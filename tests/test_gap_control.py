"""The control gap (issue 9): predicted P-control limits of the ROM, the ROM with candidates, the full model,
against the measured limits Kp = 2.5, 4, 2.5 ([experiment].real_stability_limit_Kp, Section 3.6.2.2)."""

import numpy as np
import pytest

from avc.gap.control import (
    FemPlant,
    Loop,
    delay,
    delay_for_limit,
    lowpass,
    p_limit,
    rom_plant,
    sampled,
    study,
)

PLATE = "models/thesis_plate.toml"


@pytest.fixture(scope="module")
def fem60():
    return FemPlant(PLATE, 60)


@pytest.fixture(scope="module")
def limits(reference, fem60):
    return {r.name.split(" (")[0] if r.name.startswith("ROM (") else r.name: r
            for r in study(reference, PLATE, fem=fem60)}


@pytest.fixture(scope="module")
def measured(reference):
    return reference["experiment"]["real_stability_limit_Kp"]


def _find(limits, start):
    (hit,) = [r for name, r in limits.items() if name.startswith(start)]
    return hit


def test_rom_has_no_finite_limit_and_its_3deg_gain_is_far_above_the_measured(reference, limits, measured):
    rom = limits["ROM"]
    # [rom.ziegler_nichols].derived_Ku_at_3deg = 17.37 (eq. 3.4 on a fine grid); tolerance 0.5 %
    assert rom.method.startswith("3 deg")
    assert rom.Kp == pytest.approx(reference["rom"]["ziegler_nichols"]["derived_Ku_at_3deg"], rel=5e-3)
    assert rom.Kp > 4 * max(measured)


def test_full_model_is_within_a_factor_4_of_the_measured_limit_while_the_rom_is_not(limits, measured):
    full = _find(limits, "full FEM (60 modes + static")
    assert full.method == "gain margin"
    assert max(measured) < full.Kp < 4 * min(measured)           # 9.3: 2.3-3.7 x the measured 2.5-4
    rom = limits["ROM"]
    assert rom.Kp > 4 * min(measured)
    # the modes above the fitted band, with the truncated ones' static part, carry it: 9.3 either way
    high = _find(limits, "ROM + FEM modes above the band")
    assert high.Kp == pytest.approx(full.Kp, rel=0.05)
    # op-amp poles and the sensing chain move the full model's limit by less than 1 %
    analog = _find(limits, "full FEM + op-amp")
    assert analog.Kp == pytest.approx(full.Kp, rel=0.01)


def test_the_sampled_loop_brings_the_limit_into_the_measured_range(limits, measured):
    rom_sampled = _find(limits, "ROM + sampled loop")
    assert min(measured) <= rom_sampled.Kp <= max(measured)        # 3.13
    simulated = _find(limits, "full FEM + sampled loop")
    # the time-domain loop of avc.simulate on thesis_plate went unstable near Kp = 1.0-1.13 (brief G2);
    # the continuous ZOH-equivalent here: 1.23, within 25 %
    assert 1.0 < simulated.Kp < 1.13 * 1.25


@pytest.mark.slow
def test_full_model_limit_converges_with_the_static_part_of_the_truncated_modes(fem60):
    # 60 against 100 modes: with the static part the limit moves < 10 % (9.33, 8.97); without it by a
    # factor 2.6 (29.2, 11.0)
    a, b = fem60, FemPlant(PLATE, 100)
    with_static = [p_limit(Loop(p.statespace(static=True))).Kp for p in (a, b)]
    without = [p_limit(Loop(p.statespace())).Kp for p in (a, b)]
    assert abs(with_static[0] / with_static[1] - 1) < 0.1
    assert without[0] / without[1] > 2


def test_zoh_equivalent_matches_the_exact_discrete_loop(reference):
    """ZOH + one-sample delay as a continuous factor against the exact sampled loop (eigenvalues of the
    ZOH-discretised ROM with u(k) = -Kp y(k-1)); Franklin, Powell & Workman (1998) Sec. 4.3.3: the
    equivalent neglects aliasing, which the ROM's -40 dB/decade roll-off keeps small; tolerance 3 %."""
    import control
    ts = reference["simulation"]["time_step_s"]
    G = rom_plant(reference["rom"])
    Gd = control.c2d(control.ss(G), ts, "zoh")
    A, B, C = np.asarray(Gd.A), np.asarray(Gd.B), np.asarray(Gd.C)
    n = A.shape[0]

    def unstable(kp):       # state [x, y(k-1)]: u(k) = -kp y(k-1)
        M = np.block([[A, -kp * B], [C, np.zeros((1, 1))]])
        return np.max(np.abs(np.linalg.eigvals(M))) >= 1
    lo, hi = 0.0, 50.0
    for _ in range(50):
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if unstable(mid) else (mid, hi)
    assert n == 8
    approx = p_limit(Loop(G, (sampled(ts),))).Kp
    assert approx == pytest.approx(hi, rel=0.03)


@pytest.mark.slow
def test_delay_needed_for_the_measured_limit(fem60):
    """The analog loop would need 8.6-18 us of extra delay on the full model to reach Kp = 4-2.5 (checked by
    re-evaluating the limit at that delay; tolerance 1 %), against ~0.5 us of op-amp lag."""
    full = Loop(fem60.statespace(static=True))
    t = delay_for_limit(full, 2.5)
    assert 5e-6 < t < 30e-6
    assert p_limit(full.with_factors(delay(t))).Kp == pytest.approx(2.5, rel=0.01)


def test_lowpass_adds_lag_and_lowers_the_limit(reference):
    G = rom_plant(reference["rom"])
    with_filter = p_limit(Loop(G, (sampled(20e-6), lowpass(2e3)))).Kp
    assert with_filter < p_limit(Loop(G, (sampled(20e-6),))).Kp


@pytest.mark.slow
def test_the_fitted_clamps_do_not_explain_the_control_gap(fem60):
    """The clamps fitted to prototypes 1 and 3 (docs/gap-blind.md: 7.3e12 and 2.48e13 N/m^3, mode 1 at 66.6 and
    84.2 Hz) move the full model's limit from 9.33 up to 10.1-10.3: away from the measured 2.5, not towards it."""
    from avc.gap.effects import REGISTRY
    ideal = p_limit(Loop(fem60.statespace(static=True))).Kp
    for k, f1 in ((7.3e12, 66.6), (2.48e13, 84.2)):
        clamped = FemPlant(PLATE, 60, effects=[(REGISTRY["clamp_compliance"], {"stiffness": k})])
        assert clamped.f_hz[0] == pytest.approx(f1, abs=0.1)
        assert ideal < p_limit(Loop(clamped.statespace(static=True))).Kp < 1.15 * ideal


@pytest.mark.slow
def test_analog_chain_candidates_need_implausible_values(reference, fem60):
    """Each analog-chain candidate (issue 15, part 8) swept until the analog loop's P limit (full FEM with the
    static part, TL074 stages of Figure 73) reaches the measured 2.5 and 4 ([experiment]):

    * U4 driving the actuator's 93.6 nF through its open-loop output resistance: 3.6-4.7 kOhm needed (the
      behavioural TL07x of avc.circuits assumes 100 Ohm; docs/circuits.md) -- not plausible;
    * a shared ground lead carrying the actuator's current: 23-81 Ohm needed against 0.86 Ohm (1 m of the
      34 AWG wire of Section 2.5.2) -- not plausible;
    * the sensor's loading by the controller's input resistance and the in-phase capacitive cross-talk of
      the leads only raise the limit: no value reaches the measured ones.
    At the parts' values the limit stays within 2 % of the analog loop's 9.3 (checked to 3 %)."""
    from avc.gap.control import chain_candidates
    rows = {r.parameter.split()[-1]: r for r in chain_candidates(reference, fem=fem60)}
    assert set(rows) == {"R_o", "R_in", "C_x", "R_g"}
    for r in rows.values():
        assert r.limit_at_nominal == pytest.approx(9.3, rel=0.03)
        assert r.plausible_verdict != "plausible"
    assert all(1e3 < v < 1e4 for v in rows["R_o"].needed.values())
    assert all(10 < v < 200 for v in rows["R_g"].needed.values())
    assert all(np.isinf(v) for v in rows["R_in"].needed.values()) and all(np.isinf(v) for v in rows["C_x"].needed.values())


@pytest.mark.slow
def test_modes_above_the_model_converge_far_from_the_measured_limit():
    """More modes (with the static part of the rest): 8.41 / 9.24 / 8.89 / 8.89 with 30 / 60 / 100 / 150 modes;
    converged within 0.1 % from 100 to 150 modes, a factor 2.2-3.6 above the measured 2.5-4."""
    from avc.gap.control import mode_convergence
    limits = [r.Kp for r in mode_convergence(PLATE, (100, 150))]
    assert abs(limits[0] / limits[1] - 1) < 1e-3 and 8.5 < limits[1] < 9.3
