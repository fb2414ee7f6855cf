"""The damping design (avc.tuning.design) for each controller type on the thesis ROM, robust over
several plants, on plants that are not in the repository, and its bad input. Every result is
checked outside the design's own code: |S| on a 200 000-point grid with the exact delay, closed-loop
poles by python-control, the sampled loop by avc.simulate's time simulation."""

import control
import numpy as np
import pytest

from avc.errors import InvalidRequestError
from avc.tuning.design import DesignProblem, design
from test_analysis_plants import modal_loop, rom

DENSE = np.logspace(1, 6.5, 200_000)
FAST = {"starts": 2, "scan": 48}


def _ms(plant, c, w=DENSE):
    """Ms of C G e^{-j w T} on the dense grid (python-control frequency response of G)."""
    g = control.frequency_response(plant, w).complex.ravel()
    return float(np.max(1 / np.abs(1 + c.response(w) * g)))


def _closed_loop_poles(plant, c, pade_order=3):
    """Poles of the loop by python-control: the controller with a Pade delay, negative feedback."""
    num, den = control.pade(c.delay, pade_order)
    K = control.series(control.ss(*c.realisation()), control.ss(control.tf(num, den)))
    return control.poles(control.feedback(control.ss(plant), K))


def _zeta_near(poles, s):
    p = poles[np.argmin(np.abs(poles - s))]
    return -p.real / abs(p)


def _open_zeta(plant, f_hz):
    p = control.poles(plant)
    p = p[np.argmin(np.abs(np.abs(p.imag) - 2 * np.pi * f_hz))]
    return -p.real / abs(p)


@pytest.fixture(scope="module")
def G(reference):
    return rom(reference)


@pytest.mark.parametrize("controller", ["pd", "d", "ppf", "irc"])
def test_each_controller_on_the_rom(G, controller):
    """Eq. 3.4 with the 20 us loop: every design meets Ms <= 2 on an independent 200 000-point grid
    (0.2 %: the design's verification tolerance is 0.1 % plus grid effects), its closed loop is stable
    by python-control (Pade 3), the damping python-control gives at the poles the design reports is the
    design's (1e-6), and each target mode (modes 2 and 3, Table 13: 504 and 1281 Hz) is damped beyond
    its open-loop damping."""
    r = design(G, controller=controller, **FAST)
    c = r.controller
    assert _ms(G, c) <= 2.0 * 1.002
    poles = _closed_loop_poles(G, c)
    assert np.all(poles.real < 0)
    check = r.checks[0]
    for m in check.modes:
        s = -m.zeta * 2 * np.pi * m.f / np.sqrt(1 - m.zeta ** 2) + 2j * np.pi * m.f
        assert _zeta_near(poles, s) == pytest.approx(m.zeta, rel=1e-6)
        assert m.zeta > 1.5 * m.zeta_open
    assert check.stable_sampled and r.value == pytest.approx(min(check.target_zeta + check.controller_zeta))
    print(f"\n{controller}: {r.to_dict()['law']}: zeta {[round(1e3 * z, 2) for z in check.target_zeta]}e-3, "
          f"Ms {check.Ms:.3f}")


def test_gain_signs_are_free_unless_bounded(G):
    """Free signs: the PD designed on eq. 3.4 has Kp < 0 (positive position feedback, as the thesis's
    printed law acts); bounded to Kp >= 0 it stays in the bound. The bounded set is inside the free one;
    the local optima the design finds differ by a few % (the free one at least 95 % of the bounded one:
    the damping objective is not differentiable where closed-loop poles meet, docs/control.md)."""
    # three starts from 128 points: from two of 48 the free design can end at the local optimum near Kp = 0
    opts = {"starts": 3, "scan": 128}
    free = design(G, controller="pd", **opts)
    bounded = design(G, controller="pd", bounds={"kp": (0.0, 1e3)}, **opts)
    assert free.controller.kp < 0 <= bounded.controller.kp
    assert free.value >= 0.95 * bounded.value
    print(f"\nfree {free.to_dict()['law']} {free.value:.4g}; Kp >= 0: {bounded.to_dict()['law']} {bounded.value:.4g}")


def test_robust_design_over_perturbed_roms(G):
    """Three plants (gain -10/0/+10 %, frequencies -3/0/+3 %): one PPF meeting Ms <= 2 on each
    (independent grid) and the worst-case damping is the smallest over the plants."""
    plants = []
    for k, f in ((1.1, 0.97), (1.0, 1.0), (0.9, 1.03)):
        num, den = np.asarray(G.num[0][0], float), np.asarray(G.den[0][0], float)
        plants.append(control.tf(k * num * f ** -np.arange(num.size - 1, -1, -1.0),
                                 den * f ** -np.arange(den.size - 1, -1, -1.0)))
    r = design(plants, names=["low", "nominal", "high"], controller="ppf", **FAST)
    assert [c.name for c in r.checks] == ["low", "nominal", "high"]
    for p in plants:
        assert _ms(p, r.controller) <= 2.0 * 1.002
        assert np.all(_closed_loop_poles(p, r.controller).real < 0)
    assert r.value == pytest.approx(min(min(c.target_zeta + c.controller_zeta) for c in r.checks))


def test_peak_objective_attenuates_more_than_the_damping_objective(G):
    """The 'peak' design's worst target peak (closed over open-loop |y/d|, dense grid) is at most the
    'damping' design's, and below the open loop's by more than 6 dB."""
    peak = design(G, controller="pd", objective="peak", **FAST)
    damp = design(G, controller="pd", **FAST)
    worst = [max(c.modes[i].peak_dB for c in r.checks for i in c.targets) for r in (peak, damp)]
    assert worst[0] <= worst[1] + 0.05 and worst[0] < -6


@pytest.mark.slow
def test_non_collocated_plant_of_another_class():
    """A 30-mode non-collocated beam-like loop (modal sum, sensor and actuator at different points,
    residues of both signs; made positive at DC): the PD design meets its limits on it, checked by the
    independent grid and python-control, and damps its 2nd and 3rd modes."""
    L = modal_loop(n=30, zeta=0.005, gain=0.02)
    L = np.sign(control.dcgain(L)) * L
    r = design(L, controller="pd", delay=0.0, ts=None, rails=None, **FAST)
    assert _ms(L, r.controller) <= 2.0 * 1.002
    assert np.all(_closed_loop_poles(L, r.controller).real < 0)
    assert all(m.zeta > m.zeta_open for m in r.checks[0].modes)


def test_bad_requests_name_the_problem(G):
    with pytest.raises(InvalidRequestError, match="Ms_max must exceed 1"):
        DesignProblem(G, ms_max=1.0)
    with pytest.raises(InvalidRequestError, match="target modes \\[7\\]"):
        DesignProblem(G, target_modes=(7,))
    with pytest.raises(InvalidRequestError, match="unknown design option"):
        DesignProblem(G, colour=3)
    with pytest.raises(InvalidRequestError, match="not stable"):
        DesignProblem(control.tf([1.0], [1.0, -2.0, 5.0]))
    with pytest.raises(InvalidRequestError, match="no start meets the limits"):
        design(G, ms_max=1.0001, **FAST)


@pytest.mark.slow
def test_design_on_a_plate_that_is_not_in_the_repository():
    """The thesis plate with both patches moved to 38-98 mm (coarse mesh; not a model of the repository):
    its full model (40 modes + static correction) gets a PD and a PPF meeting the limits (independent
    grid, python-control poles), and the sampled loop of avc.simulate (its own ZOH modal plant) runs
    the PD: stable (largest |z| < 1) and the 200 Hz high-passed sensor settles, as the design says."""
    from avc import api
    model = api.build("models/thesis_plate.toml", [("beam.breaks_mm", [0, 8, 38, 68, 98, 108]),
                                                   ("section.nx", 2), ("layers.0.y_mm", [38, 98]),
                                                   ("layers.2.y_mm", [38, 98])])
    G = api.full_plant(model)
    for controller in ("pd", "ppf"):
        r = api.design([G], names=["moved patches"], controller=controller, **FAST)
        assert _ms(G, r.controller) <= 2.0 * 1.002
        assert np.all(_closed_loop_poles(G, r.controller).real < 0)
        assert all(m.zeta > m.zeta_open for m in r.checks[0].modes)
        if controller == "pd":
            sampled = api.sampled_plant(model)
            stab = api.sampled_stability(sampled, r.controller)
            assert stab["stable"] and stab["max_abs_z"] == pytest.approx(r.checks[0].radius, abs=1e-6)
            sim = api.simulate(sampled, r.controller, n_steps=5000, step_volts=1.0)
            assert sim.metrics["sensor"]["settling_s"] < 0.1


def test_lqg_controller_obeys_the_separation_principle():
    """The H2 (LQG) controller of avc.tuning.lqg around its own model (two modes, no delay): the
    closed-loop poles are those of A - B K and A - L C (the separation principle; python-control's lqr
    and lqe give K and L independently; 1e-6 relative)."""
    from avc.tuning.loops import ModalPlant
    from avc.tuning.lqg import lqg, modal_model
    s = control.tf("s")
    G = control.ss(0.08 * 3000 ** 2 / (s ** 2 + 30 * s + 3000 ** 2) + 0.03 * 8000 ** 2 / (s ** 2 + 80 * s + 8000 ** 2))
    p = ModalPlant(G)
    model = modal_model(p, 2000.0, 0.0, 2)
    A, B, C, D, slices = model
    c = lqg(model, [1], 1e-3, 1e-4)
    K = control.ss(*c.realisation())
    loop = control.feedback(control.ss(A, B, C, D), K)
    Q = np.zeros_like(A)
    a, b = slices[1]
    Q[a:b, a:b] = np.eye(b - a)
    Kr, _, _ = control.lqr(A, B, Q, 1e-3)
    assert abs(D) < 1e-12                       # no feedthrough: the two noises are uncorrelated
    L, _, _ = control.lqe(A, B, C, 1.0, 1e-4)
    expect = np.concatenate([np.linalg.eigvals(A - B @ Kr), np.linalg.eigvals(A - L @ C)])
    got = control.poles(loop)
    for e in expect:
        assert np.min(np.abs(got - e)) < 1e-6 * abs(e)


def test_h2_design_on_the_rom_meets_the_limits(G):
    """The H2 sweep on eq. 3.4: its best design meets Ms <= 2 on the independent grid, its closed loop is
    stable by python-control, and it damps both target modes beyond the open loop."""
    from avc import api
    r = api.h2_design([G], names=["ROM"])
    assert r is not None and r.family == "H2 (LQG)"
    assert _ms(G, r.controller) <= 2.0 * 1.002
    assert np.all(_closed_loop_poles(G, r.controller).real < 0)
    assert all(m.zeta > 1.5 * m.zeta_open for m in r.checks[0].modes)
