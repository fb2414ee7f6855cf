"""Control design against the full model (issue 6, now that avc.systems exists): gains that look
perfect on the ROM (eq. 3.4) fail on the thesis_plate's modal model, which keeps the modes above the
ROM's band; the protected tune_pd result stays stable with Ms <= 2 on it."""

import pytest

from avc.cuf.structure import load_structure
from avc.systems.plant import PiezoPlant
from avc.tuning import PDController, verify_pd
from test_analysis_plants import rom
from test_tuning_tune import _stable, tune_protected


@pytest.fixture(scope="module")
def full_plant():
    """-G of models/thesis_plate.toml (60 modes, no static correction: strictly proper; Rayleigh 4.5,
    2.25e-6): the model's sensor voltage has
    the opposite static sign to the ROM's."""
    plant = PiezoPlant(load_structure("models/thesis_plate.toml"), rayleigh=(4.5, 2.25e-6))
    return -plant.select(plant.part.inputs, plant.sensors).to_statespace(n_modes=60, static_correction=False)


@pytest.mark.slow
def test_rom_gains_fail_on_the_full_model_and_protection_holds(reference, full_plant):
    G = rom(reference)
    hand = PDController(750, 0.085, tau=1e-7)              # the thesis's hand-tuned PD (Section 3.5)
    assert _stable(G, hand) and not _stable(full_plant, hand)
    r = tune_protected(G)
    check = verify_pd([full_plant], r.controller, ms_max=2.0)[0]
    assert check.stable_eigenvalues and check.stable_nyquist
    assert check.Ms <= 2.0 * 1.001
