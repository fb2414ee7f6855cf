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


# -- issue 17: the design on the full model ---------------------------------------------------------
FAST = {"starts": 2, "scan": 64}


@pytest.fixture(scope="module")
def plate():
    """models/thesis_plate.toml: its full model as the design sees it (40 modes + static correction,
    loop polarity), and the model."""
    from avc import api
    model = api.build("models/thesis_plate.toml")
    return model, api.full_plant(model)


@pytest.fixture(scope="module")
def sampled(plate):
    from avc import api
    return api.sampled_plant(plate[0])


def _closed_zeta(plant, c, f_hz):
    """Damping of the closed-loop pole nearest to f_hz, by python-control (Pade 3 delay)."""
    import control
    import numpy as np
    num, den = control.pade(c.delay, 3)
    K = control.series(control.ss(*c.realisation()), control.ss(control.tf(num, den)))
    p = control.poles(control.feedback(control.ss(plant), K))
    p = p[p.imag > 0]
    p = p[np.argmin(np.abs(p.imag - 2 * np.pi * f_hz))]
    return -p.real / abs(p)


@pytest.mark.slow
def test_issue_17_figures_on_the_40_mode_plant(plate):
    """The issue's figures (40 modes + static correction, 20 us Pade delay): the PD avc run tuned before
    (Kp 0, Kd 1.21e-4 s, tau 32.4 us) gives zeta2 8.5e-3, zeta3 21.5e-3 and Ms 1.60; the issue's grid
    optimum (Kp -1, Kd 6.3e-4 s, tau 0.3 ms) min(zeta2, zeta3) 15.7e-3 at Ms <= 2 (tolerance 1 %, the
    issue's digits); python-control's closed-loop poles give the same damping (1e-6)."""
    from avc import api
    _, G = plate
    old = PDController(0.0, 1.21e-4, 32.4e-6, 20e-6, 2)
    grid = PDController(-1.0, 6.3e-4, 0.3e-3, 20e-6, 2)
    (a, b) = api.evaluate([G], old, names=["full model"]), api.evaluate([G], grid, names=["full model"])
    za, zb = a[0].target_zeta, b[0].target_zeta
    assert za[0] == pytest.approx(8.5e-3, rel=0.01) and za[1] == pytest.approx(21.5e-3, rel=0.01)
    assert a[0].Ms == pytest.approx(1.60, rel=0.01)
    assert min(zb) == pytest.approx(15.7e-3, rel=0.01) and b[0].Ms <= 2.0
    assert _closed_zeta(G, old, 517.0) == pytest.approx(za[0], rel=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["pd", "d", "ppf", "irc"])
def test_each_controller_on_the_full_model(plate, sampled, controller):
    """Each design on the full model (one plant, the 20 us sampled loop, the 8 V step and 12 V rails):
    Ms <= 2 on a python-control frequency response of 200 000 points (0.2 %), closed-loop poles stable by
    python-control, the target modes' damping python-control gives equals the design's (1e-6), and the
    sampled loop of avc.simulate's own ZOH modal plant is stable with the largest |z| of the design's
    sampled loop (1e-6)."""
    import control
    import numpy as np
    from avc import api
    _, G = plate
    r = api.design([G], names=["full model"], controller=controller, **FAST)
    c = r.controller
    w = np.logspace(1, 6.5, 200_000)
    g = control.frequency_response(G, w).complex.ravel()
    assert np.max(1 / np.abs(1 + c.response(w) * g)) <= 2.0 * 1.002
    check = r.checks[0]
    for m in check.modes:
        assert _closed_zeta(G, c, m.f) == pytest.approx(m.zeta, rel=1e-6)
    stab = api.sampled_stability(sampled, c)
    assert stab["stable"] and stab["max_abs_z"] == pytest.approx(check.radius, abs=1e-6)
    print(f"\n{controller}: {r.to_dict()['law']}: zeta {[round(1e3 * z, 2) for z in check.target_zeta]}e-3, "
          f"Ms {check.Ms:.3f}, {r.solve_time:.0f} s")


@pytest.mark.slow
def test_designed_pd_within_10_percent_of_a_global_grid_search(plate):
    """Acceptance (issue 17): on the full model's plant (modes + delay + the derivative filter, the
    sampled loop, the actuator limit), the designed PD's min(zeta2, zeta3) is within 10 % of the best PD
    of a lattice search under the same limits (26 x 24 x 16 points over Kp in [-4, 1], Kd in
    [3e-5, 3e-3] s, tau in [1e-5, 2e-3] s, refined twice around its 6 best points, the best verified)."""
    import numpy as np
    from avc import api
    from avc.threads import limited
    from avc.tuning.design import DesignProblem
    from avc.tuning.search import grid_search
    _, G = plate
    r = api.design([G], names=["full model"], controller="pd")
    with limited():
        prob = DesignProblem([G], names=["full model"], controller="pd")
        best = grid_search(prob, [np.linspace(-4, 1, 26), np.geomspace(3e-5, 3e-3, 24),
                                  np.geomspace(1e-5, 2e-3, 16)])
    assert best.controller is not None
    assert r.value >= 0.9 * best.value
    print(f"\ndesign {r.value:.5g} ({r.to_dict()['law']}) vs grid {best.value:.5g} "
          f"({best.controller}); {best.evaluated} points")


@pytest.mark.slow
def test_h2_design_on_the_full_model(plate, sampled):
    """The H2 sweep on the full model (its controller models the in-band modes only: spillover into the
    40-mode plant is checked): Ms <= 2 on 200 000 points (0.2 %), stable by python-control, the target
    damping python-control gives equals the design's (1e-6), and avc.simulate's sampled loop is stable."""
    import control
    import numpy as np
    from avc import api
    _, G = plate
    r = api.h2_design([G], names=["full model"])
    assert r is not None
    c = r.controller
    w = np.logspace(1, 6.5, 200_000)
    g = control.frequency_response(G, w).complex.ravel()
    assert np.max(1 / np.abs(1 + c.response(w) * g)) <= 2.0 * 1.002
    for m in r.checks[0].modes:
        assert _closed_zeta(G, c, m.f) == pytest.approx(m.zeta, rel=1e-6)
    assert api.sampled_stability(sampled, c)["stable"]
