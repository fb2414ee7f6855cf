"""The scripting API (issue 10 item 2): closed-form checks of its loop helpers and a scripted
variant of the main job (the patch pair moved along the plate)."""

from __future__ import annotations

import control
import numpy as np
import pytest

from avc import api
from avc.tuning import PDController

# coarse thesis plate with element breaks at both patch positions used below
COARSE = [("beam.breaks_mm", [0, 8, 38, 68, 98, 108]), ("section.nx", 2)]
MOVED = [("layers.0.y_mm", [38, 98]), ("layers.2.y_mm", [38, 98])]


def test_loop_plant_polarity():
    """loop_plant multiplies by the sign of the static gain: -2/(s+1) -> +2/(s+1) (exact)."""
    G = control.tf([-2.0], [1.0, 1.0])
    assert api.polarity(G) == -1
    assert control.dcgain(api.loop_plant(G)) == pytest.approx(2.0, rel=1e-12)


def test_margins_of_a_third_order_loop():
    """K/(s+1)^3 with K = 4: phase crossover at sqrt(3) rad/s, GM = 8/K = 2 (closed form; 1e-6)."""
    G = control.tf([4.0], np.polymul(np.polymul([1, 1], [1, 1]), [1, 1]))
    a = api.margins(G)
    assert a.margins.stable
    assert a.margins.gm == pytest.approx(2.0, rel=1e-6)
    assert a.margins.gm_frequencies[0] == pytest.approx(np.sqrt(3.0), rel=1e-6)


def test_step_response_first_order_closed_form():
    """G = 1/(s+1), C = 1 (tau 1e-9 s): y = G/(1+G) d = d/(s+2), so an 8 V step gives
    y(t) = 4 (1 - exp(-2t)) and u = -y (closed form; 1e-6 V)."""
    r = api.step_response(control.tf([1.0], [1.0, 1.0]), PDController(1.0, 0.0, tau=1e-9),
                          duration=3.0, amplitude=8.0, points=3001)
    np.testing.assert_allclose(r.y, 4 * (1 - np.exp(-2 * r.t)), atol=1e-6)
    np.testing.assert_allclose(r.u, -r.y, atol=1e-6)


def _design(overrides):
    """The variant script of docs/pipeline.md: build, FRF, 8-pole ROM, tuned PD."""
    model = api.build("models/thesis_plate.toml", COARSE + overrides)
    f1 = api.modes(model, 3).frequencies_hz[0]
    rom = api.fit(api.frf(model, freqs_hz=np.geomspace(45, 2000, 300)).frd, poles=8)
    G = api.loop_plant(rom.tf)
    return f1, rom, G, api.tune(G)


@pytest.mark.slow
def test_scripted_variant_patch_moved():
    """Moving both patches from 8-68 mm to 38-98 mm (their mass towards the free end) lowers f1
    (Rayleigh quotient: more tip mass, less root stiffening); both ROMs fit above 90 % (Table 12's
    8-pole level), the tuned gains differ, and each tuned loop is stable with Ms <= 2 on its ROM
    (tuning constraint, 0.1 %)."""
    f1_base, rom_base, G_base, t_base = _design([])
    f1_moved, rom_moved, G_moved, t_moved = _design(MOVED)
    assert f1_moved < 0.97 * f1_base
    assert rom_base.fit_percent > 90 and rom_moved.fit_percent > 90
    cb, cm = t_base.controller, t_moved.controller
    assert abs(cb.kd - cm.kd) > 0.01 * max(cb.kd, cm.kd) or abs(cb.kp - cm.kp) > 0.01 * max(cb.kp, cm.kp, 1e-12)
    for G, c in ((G_base, cb), (G_moved, cm)):
        a = api.margins(G, c)
        assert a.margins.stable and a.sensitivity.Ms <= 2.0 * 1.001
