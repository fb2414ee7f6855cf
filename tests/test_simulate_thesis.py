"""Table 25 study on the full ``thesis_plate`` (5733 DOFs): stability of the thesis's gains, PD damping.

Plant: open-circuit sensor read with its raw polarity, Rayleigh (4.5, 2.25e-6) of Table 11, the
sampled loop of eqs. 3.15-3.17 (printed PD law) at 20 us, 40 modes + static correction (the
full order is checked against it).  The thesis's gains are mapped to this model by the ratio of
the static plant gains, Table 24's tip displacement for 1 V over ours (docs/simulate.md).
"""

import numpy as np
import pytest

from avc.cuf.structure import load_structure
from avc.simulate import DiscretePD, StateSpacePlant, closed_loop_poles, loop_system, simulate_loop
from avc.simulate.piezo import static_gain
from avc.simulate.post import loop_metrics
from avc.systems.plant import PiezoPlant

TS = 20e-6
N = 10_000      # 0.2 s ([simulation] duration_s)


@pytest.fixture(scope="module")
def plate(models_dir, reference):
    structure = load_structure(models_dir / "thesis_plate.toml")
    ls = loop_system(PiezoPlant(structure, rayleigh=(4.5, 2.25e-6)))
    # Table 24, mesh 5 (5733 DOFs): u_e = -2.62e-7 m for 1 V; ours -1.170e-6 m
    scale = reference["plate"]["mesh_convergence"]["tip_displacement_1V_m"][-1] / static_gain(ls.system, 1)
    return ls, ls.modal_plant(TS, 40), scale


def _rho(modal, kp, kd, law="thesis"):
    z = closed_loop_poles(modal, DiscretePD(kp, kd, TS, law))
    return z[np.argmax(np.abs(z))]


def test_stability_of_the_thesis_gains(plate, reference):
    # raw polarity, printed law: the effective action is -Kp + Kd s, so P is positive feedback and its limit
    # is the DC one, Kp |G(0)| = 1 (closed form): |z|max < 1 at 0.99 / |G(0)|, a real pole > 1 at 1.01 / |G(0)|
    ls, modal, scale = plate
    g0 = static_gain(ls.system, 0)
    assert g0 == pytest.approx(-0.0738, rel=2e-3)       # docs/simulate.md
    assert abs(_rho(modal, 0.99 / abs(g0), 0.0)) < 1
    worst = _rho(modal, 1.01 / abs(g0), 0.0)
    assert abs(worst) > 1 and abs(np.angle(worst)) < 1e-9
    sim = reference["simulation"]
    # every eq. 3.18 gain is unstable as printed (P beyond the DC limit, D and PD at 2.8-4.2 kHz) ...
    for kp, kd in sim["designed"].values():
        assert abs(_rho(modal, kp, kd)) > 1
    # ... and stable mapped by the static gain ratio (0.224), except the pure D (Kd 2.8e-4 > limit 1.354e-4)
    assert scale == pytest.approx(0.2240, rel=1e-3)
    assert [abs(_rho(modal, scale * kp, scale * kd)) < 1 for kp, kd in sim["designed"].values()] == [True, False, True]
    # eq. 3.19: P (3) is stable as printed; D and PD only mapped
    assert [abs(_rho(modal, kp, kd)) < 1 for kp, kd in sim["experimental"].values()] == [True, False, False]
    assert all(abs(_rho(modal, scale * kp, scale * kd)) < 1 for kp, kd in sim["experimental"].values())


def _flipped(modal):
    """The same sampled plant with the sensor read with the positive polarity."""
    C, D = modal.C.copy(), modal.D.copy()
    C[0], D[0] = -C[0], -D[0]
    return StateSpacePlant(modal.Ad, modal.Bd, C, D, modal.ts, modal.ports)


@pytest.mark.parametrize("polarity, law, direction, limit", [
    ("raw", "thesis", (1, 0), 13.54), ("raw", "thesis", (0, 1), 1.354e-4), ("raw", "backward", (0, 1), 1.350e-4),
    ("positive", "thesis", (1, 0), 1.00), ("positive", "backward", (1, 0), 1.13),
    ("positive", "backward", (0, 1), 3.017e-4)])
def test_stability_limits(plate, polarity, law, direction, limit):
    # the limits of docs/simulate.md (bisection, 40-mode model): stable at 0.98 x, unstable at 1.02 x
    _, modal, _ = plate
    plant = modal if polarity == "raw" else _flipped(modal)
    kp, kd = limit * np.asarray(direction, float)
    assert abs(_rho(plant, 0.98 * kp, 0.98 * kd, law)) < 1 < abs(_rho(plant, 1.02 * kp, 1.02 * kd, law))


def _peaks(result, signal="sensor"):
    return loop_metrics(result, signals=(signal,))[signal]["peaks"]


def _nrmse(a, b):
    return np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b ** 2))


def test_table25_pd_damps_modes_2_and_3(plate, reference):
    # Table 25 (unit step, eq. 3.18 PD) and Table 26 (8 V step, eq. 3.19 PD), both gains mapped: the PD raises
    # the FFT damping of modes 2 and 3 on the sensor voltage; the designed PD lowers mode 2 (thesis 510 -> 475 Hz)
    _, modal, scale = plate
    sim = reference["simulation"]
    rows = {}
    for name, gains, step in (("design", sim["designed"]["PD"], 1.0), ("exper", sim["experimental"]["PD"],
                                                                       sim["disturbance_step_V"])):
        pd = DiscretePD(scale * gains[0], scale * gains[1], TS)
        opened, closed = (simulate_loop(modal, c, N, disturbance=step) for c in (None, pd))
        assert np.max(np.abs(closed.actuator)) < 12.0             # linear: the rails are not reached
        rows[name] = (_peaks(opened), _peaks(closed))
    # with the thesis's 8 V step the designed PD saturates (static actuator voltage 8 / (1 - Kp |G(0)|) =
    # 15.5 V > 12 V): the loop stays bounded on the rail and adds no damping at mode 2
    pd = DiscretePD(scale * sim["designed"]["PD"][0], scale * sim["designed"]["PD"][1], TS)
    railed = simulate_loop(modal, pd, N, disturbance=sim["disturbance_step_V"])
    assert np.max(np.abs(railed.actuator)) == 12.0 and np.all(np.isfinite(railed.outputs))
    assert _peaks(railed)[0]["zeta"] < 1.1 * rows["exper"][0][0]["zeta"]      # 8 V open loop, same record
    (o2, o3), (c2, c3) = rows["design"]
    # measured (docs/simulate.md): zeta 5.37e-3 -> 71.3e-3 (mode 2), 9.48e-3 -> 91.1e-3 (mode 3); Table 25:
    # 9.80 -> 52.6 and 11.1 -> 82.4 (1e-3); a factor of at least 4 asserted for both
    assert c2["zeta"] > 4 * o2["zeta"] and c3["zeta"] > 4 * o3["zeta"]
    assert o2["f_hz"] - c2["f_hz"] > 20.0                        # 517.0 -> 481.6 Hz measured
    assert c2["magnitude_db"] < o2["magnitude_db"] - 10          # -15.3 dB measured (Table 25: -13.7 dB)
    (o2, o3), (c2, c3) = rows["exper"]
    # measured: 5.37 -> 9.84 and 9.48 -> 17.9 (1e-3); Table 26: 9.80 -> 9.80 (one FFT bin) and 11.1 -> 20.1
    assert c2["zeta"] > 1.5 * o2["zeta"] and c3["zeta"] > 1.5 * o3["zeta"]


@pytest.mark.slow
def test_full_order_agrees_with_the_modal_path(plate, reference):
    # the mapped eq. 3.18 PD, unit step, 0.2 s: full order (Newmark, 20 us, 4941 unknowns) against 40 modes +
    # static correction; NRMSE < 1 % on the sensor voltage and the tip displacement (issue 8)
    ls, modal, scale = plate
    kp, kd = reference["simulation"]["designed"]["PD"]
    pd = DiscretePD(scale * kp, scale * kd, TS)
    a = simulate_loop(modal, pd, N, disturbance=1.0)
    b = simulate_loop(ls.plant(TS), pd, N, disturbance=1.0, check=modal)
    for name in ("sensor", "tip"):
        assert _nrmse(a.output(name), b.output(name)) < 0.01, name
