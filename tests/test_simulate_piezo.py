"""The sampled loop on the coarse thesis plate (1701 DOFs): full order against modal, damping, polarity.

Plant: ``models/thesis_plate.toml`` with 6 beam elements and 3 section elements per layer,
open-circuit sensor read with its raw polarity, Rayleigh damping (4.5, 2.25e-6) of Table 11,
8 V actuator step, 20 us.
"""

import numpy as np
import pytest

from avc.cuf.structure import load_structure
from avc.errors import InvalidRequestError
from avc.simulate import DiscretePD, loop_system, simulate_loop
from avc.simulate.post import loop_metrics
from avc.systems.condensation import ExplicitCondensation
from avc.systems.plant import PiezoPlant

TS = 20e-6
COARSE = [("beam.breaks_mm", [0, 8, 28, 48, 68, 88, 108]), ("section.nx", 3)]


@pytest.fixture(scope="module")
def plate(models_dir):
    structure = load_structure(models_dir / "thesis_plate.toml", COARSE)
    piezo = PiezoPlant(structure, rayleigh=(4.5, 2.25e-6))
    ls = loop_system(piezo)
    return piezo, ls, ls.system.modal(40)


def _nrmse(a, b):
    return np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b ** 2))


def test_sensor_polarity_is_explicit(plate, reference):
    # the uncondensed saddle-point system against the dense condensation of eqs. 2.58-2.59 (another code
    # path): sensor potential and tip deflection for 1 V, tolerance 1e-6 relative; "raw" reads the potential
    # as it is (negative static gain on this model), "positive" flips the sensor row only, to the sign of the
    # thesis's reduced model (reference [rom]: positive gain)
    from avc.simulate.piezo import static_gain
    piezo, raw, _ = plate
    pos = loop_system(piezo, polarity="positive")
    part = piezo.part
    _, p = ExplicitCondensation(part).static(np.array([1.0]))
    assert static_gain(raw.system, 0) == pytest.approx(p[part.outputs["sensor"]], rel=1e-6)
    assert raw.sign == 1.0 and static_gain(raw.system, 0) < 0
    assert pos.sign == -1.0 and static_gain(pos.system, 0) == pytest.approx(-static_gain(raw.system, 0), rel=1e-12)
    assert reference["rom"]["gain"] > 0
    assert static_gain(pos.system, 1) == static_gain(raw.system, 1) < 0      # the tip is not flipped
    with pytest.raises(InvalidRequestError, match="polarity"):
        loop_system(piezo, polarity="flipped")
    with pytest.raises(InvalidRequestError, match="not a sensor electrode"):
        loop_system(piezo, sensor="actuator")


@pytest.mark.slow
def test_full_and_modal_paths_agree(plate):
    # open loop and a stable sampled PD (eq. 3.17 law, Kp 0.2, Kd 5e-5): full order (HHT, 4 substeps of 5 us)
    # against 40 modes + static correction (ZOH exact); NRMSE < 1 % on sensor voltage and tip (issue 8)
    _, ls, _ = plate
    modal = ls.modal_plant(TS, 40)
    full = ls.plant(TS, substeps=4, check_modes=40)
    for pd in (None, DiscretePD(0.2, 5e-5, TS, "thesis")):
        a = simulate_loop(modal, pd, 2500)
        b = simulate_loop(full, pd, 2500)
        for name in ("sensor", "tip"):
            assert _nrmse(a.output(name), b.output(name)) < 0.01, name
        if pd is not None:      # the control voltage u = V - 8 V (mostly the derivative of the sensor's
            # high-frequency content, where the 40 modes are truncated): measured 1.9 % NRMSE, tol 3 %
            assert _nrmse(a.actuator - 8.0, b.actuator - 8.0) < 0.03


def test_fft_damping_of_modes_2_and_3(plate):
    # Table 25's quantity (half-power damping of the FFT peaks) from a 1 s open-loop modal-path record equals
    # the modal damping of the Rayleigh model: phi^T D phi / (2 omega), tol 2 % (512 Hz) and 5 % (1365 Hz)
    _, ls, model = plate
    res = simulate_loop(ls.modal_plant(TS, 40), None, 50000)
    peaks = loop_metrics(res, signals=("sensor",))["sensor"]["peaks"]
    zeta, f = model.zeta, model.frequencies_hz
    for peak, tol in zip(peaks, (0.02, 0.05)):
        k = np.argmin(np.abs(f - peak["f_hz"]))
        assert peak["f_hz"] == pytest.approx(f[k], rel=2e-3)
        assert peak["zeta"] == pytest.approx(zeta[k], rel=tol)


def test_free_vibration_from_a_mode_shape(plate):
    # free-vibration control start (Section 4.2 item 3): released from the 512 Hz mode shape, the full-order
    # tip follows tip0 exp(-zeta w t) (cos wd t + zeta w / wd sin wd t) (closed form, NRMSE < 3 %)
    _, ls, model = plate
    k = int(np.argmin(np.abs(model.frequencies_hz - 512.0)))
    res = simulate_loop(ls.plant(TS, substeps=2), None, 1500, disturbance=0.0, x0=model.Phi[:, k])
    w, z = model.omega[k], model.zeta[k]
    wd = w * np.sqrt(1 - z * z)
    t = res.t
    tip = res.output("tip")
    exact = tip[0] * np.exp(-z * w * t) * (np.cos(wd * t) + z * w / wd * np.sin(wd * t))
    assert _nrmse(tip, exact) < 0.03
