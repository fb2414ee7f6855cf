"""Localisation and FRF-level candidates (issue 9, parts 2-3).

Synthetic cases with known answers on the coarse 1100-DOF plate (4 beam elements B4, 2 L9 per
layer): measurements = the model's FRF with one effect applied (plus noise where stated).
"""

import numpy as np
import pytest

from avc.gap.attribution import forward_selection, rank
from avc.gap.effects import REGISTRY
from avc.gap.frf import FrfMeasured, FrfPredictor, band_indices, log_spectral_distance
from avc.gap.localise import chain_trend, classify, frf_errors, frf_features, pair_modes

PLATE = "models/thesis_plate.toml"
COARSE = [("beam.breaks_mm", [0, 8, 38, 68, 108]), ("section.nx", 2), ("beam.element", "B4")]
F = np.geomspace(45, 2000, 800)


@pytest.fixture(scope="module")
def coarse():
    return FrfPredictor(PLATE, F, COARSE)


def _rom(freq_hz, rom):
    s = 2j * np.pi * freq_hz
    return rom["gain"] * np.prod([a * s ** 2 + b * s + c for a, b, c in rom["zeros"]], axis=0) / \
        np.prod([a * s ** 2 + b * s + c for a, b, c in rom["poles"]], axis=0)


def test_features_of_eq_3_4(reference):
    """Peak/valley picking on the ROM of eq. 3.4 ([rom]) recovers its poles sqrt(c)/(2 pi) to 0.5 %
    and zeros to 1.5 % (damping and the close pole-zero pair of mode 1 shift the extrema), and for the
    well-separated modes 2 and 3 the damping ratios of Table 13 ([rom.modes].zeta_e3) and residues
    ([rom.modes].derived_residue_e3) to 5 %."""
    rom = reference["rom"]
    f = np.geomspace(45, 2000, 4000)
    ft = frf_features(f, _rom(f, rom))
    poles = np.sqrt([c for _, _, c in rom["poles"]]) / (2 * np.pi)
    zeros = np.sqrt([c for _, _, c in rom["zeros"]]) / (2 * np.pi)
    assert ft.f_r.size == 3                                   # the 4th pole (2003 Hz) is above the band
    assert np.allclose(ft.f_r, poles[:3], rtol=5e-3)
    assert np.allclose(ft.f_a, zeros, rtol=1.5e-2)
    zeta = np.array(rom["modes"]["zeta_e3"]) * 1e-3
    assert np.allclose(ft.zeta[1:], zeta[1:3], rtol=0.05)
    assert np.allclose(ft.residue[1:], np.array(rom["modes"]["derived_residue_e3"][1:3]) * 1e-3, rtol=0.05)
    assert np.allclose(ft.k2, (ft.f_a ** 2 - ft.f_r ** 2) / ft.f_a ** 2)


def test_pairing_uses_mac_when_shapes_are_given():
    """Two modes 2 % apart whose shapes say they are swapped: frequency alone pairs them in order,
    MAC pairs them by shape."""
    f_model, f_meas = [500.0, 510.0], [505.0, 512.0]
    shapes_model = np.eye(3)[:, :2]
    shapes_meas = np.eye(3)[:, [1, 0]] + 0.05
    assert pair_modes(f_model, f_meas) == [(0, 0), (1, 1)]
    assert pair_modes(f_model, f_meas, shapes_model, shapes_meas) == [(0, 1), (1, 0)]


def test_frf_predictor_matches_the_exact_response(coarse):
    """The modal FRF with residual terms equals the exact sparse solve of the plant with Rayleigh
    damping on the condensed stiffness (same damping, Table 11's implementation values) to 1e-3, and
    the blocked capacitance is eps33^S A / t of [materials.pzt5h] (60 x 60 x 0.5 mm: 93.6 nF) to 1e-9."""
    from avc.cuf.structure import load_structure
    from avc.systems.plant import PiezoPlant
    plant = PiezoPlant(load_structure(PLATE, COARSE), rayleigh=(4.5, 2.25e-6), stiffness="K_cond")
    idx = np.arange(0, F.size, 133)
    exact = np.asarray(plant.select(["actuator"], ["sensor"]).frequency_response(2 * np.pi * F[idx]).frdata)[0, 0]
    assert np.max(np.abs(coarse.predict([]).H[idx] / exact - 1)) < 1e-3
    assert coarse._modal([])["C_p"] == pytest.approx(1.3e-8 * 0.06 * 0.06 / 0.5e-3, rel=1e-9)


@pytest.mark.parametrize("name,values,expected", [
    ("actuator_gain", {"gain": 1.5}, "chain"),
    ("chain_delay", {"delay": 2e-5}, "chain"),
    ("sensing_chain", {"R": 1e4}, "chain"),
    ("clamp_compliance", {"stiffness": 3e13}, "pole"),
    ("tip_mass", {"mass": 1e-3}, "pole"),
    ("bond_layer", {"thickness": 0.1e-3, "E": 1e9}, "zero"),
])
def test_signature_classification(coarse, name, values, expected):
    """A pure gain, delay or high-pass is a chain signature with no pole score; a clamp change or an
    added mass a pole shift; a soft bond layer moves the zeros (k_eff^2) more than the poles."""
    H0 = coarse.predict([]).H
    H = coarse.predict([(REGISTRY[name], values)]).H
    f0, f1 = frf_features(F, H0), frf_features(F, H)
    sig = classify(frf_errors(f0, f1), chain_trend(F, H0, H, [f0, f1]))
    assert sig.primary == expected, sig.scores
    if expected == "chain":
        assert sig.scores["pole"] < 0.1 and sig.scores["zero"] < 0.1


def test_chain_effects_are_found_on_the_frf(coarse):
    """Hidden actuator gain 1.3 and sensing high-pass (R = 20 kOhm with C_p = 93.6 nF: corner 85 Hz),
    0.5 % complex noise: forward selection on the FRF residual finds both, the fitted gain within 3 %
    and R within 10 %, and the held-out (mode-3 band) log-spectral distance falls by > 90 %."""
    rng = np.random.default_rng(11)
    truth = coarse.predict([(REGISTRY["actuator_gain"], {"gain": 1.3}), (REGISTRY["sensing_chain"], {"R": 2e4})]).H
    H = truth * (1 + 0.005 * (rng.standard_normal(F.size) + 1j * rng.standard_normal(F.size)))
    meas = FrfMeasured(F, H, 0.005, 0.005, kinds=("chain",))
    fit, hold = band_indices(F, frf_features(F, H).f_r, [3])
    path = forward_selection(coarse, meas, fit, hold)
    best = path[-1]
    assert set(best.candidate) == {"actuator_gain", "sensing_chain"}
    assert best.values["actuator_gain"]["gain"] == pytest.approx(1.3, rel=0.03)
    assert best.values["sensing_chain"]["R"] == pytest.approx(2e4, rel=0.10)
    assert best.f_error_hold < 0.1 * path[0].f_error_hold


def test_noise_only_frf_claims_no_chain_effect(coarse):
    """The nominal FRF with 1 % noise (sigma = 1 %): no chain candidate is significant."""
    rng = np.random.default_rng(5)
    H0 = coarse.predict([]).H
    H = H0 * (1 + 0.01 * (rng.standard_normal(F.size) + 1j * rng.standard_normal(F.size)) / np.sqrt(2))
    meas = FrfMeasured(F, H, 0.01, 0.01, kinds=("chain",))
    fit, hold = band_indices(F, frf_features(F, H0).f_r, [3])
    _base, results = rank(coarse, meas, fit_idx=fit, hold_idx=hold)
    assert not any(r.significant for r in results), [(r.candidate, r.chi2_fit, _base.chi2_fit) for r in results]
    assert log_spectral_distance(H0, H) < 0.02


def test_base_to_tip_transmissibility():
    """Base -> tip FRF: the absolute transmissibility tends to 1 (rigid motion with the base) at low
    frequency (1 Hz: |T - 1| < 1e-3, the quasi-static (f/f_1)^2 ~ 1e-4 term) and peaks at the
    same bending resonances as the voltage FRF (to 0.1 %)."""
    f = np.concatenate([[1.0], F])
    T = FrfPredictor(PLATE, f, COARSE, kind="displacement", input="base_z", output="tip_uz").predict([]).H
    assert abs(T[0] - 1) < 1e-3
    V = FrfPredictor(PLATE, F, COARSE).predict([]).H
    assert np.allclose(frf_features(F, T[1:]).f_r, frf_features(F, V).f_r, rtol=1e-3)
