"""Controller sections, their realisations, the sampled loop and the closed-loop mode identification,
each against an independent truth (closed forms, python-control, the time simulation of
avc.simulate)."""

import control
import numpy as np
import pytest

from avc.errors import InvalidRequestError
from avc.tuning import PDController
from avc.tuning.controllers import (Param, family, realisation, section_response, sections_tf)
from avc.tuning.evaluate import evaluate
from avc.tuning.loops import Loops, ModalPlant, sampled_matrix, tustin
from avc.tuning.sampled import SampledController, sampled_radius

W = np.logspace(1, 6, 400)


def _ss_response(A, B, C, D, w):
    return np.array([(C @ np.linalg.solve(1j * x * np.eye(A.shape[0]) - A, B))[0, 0] + D[0, 0] for x in w])


@pytest.mark.parametrize("name, values", [("pd", [-1.3, 4e-4, 2e-4]), ("d", [2e-4, 5e-5]),
                                          ("ppf", [0.4, 3300.0, 0.1, 0.3, 8700.0, 0.12]),
                                          ("irc", [5000.0, 0.8])])
def test_sections_realisation_and_tf_agree(name, values):
    """The three forms of C(s) (sections in closed form, the block-diagonal realisation, the
    python-control transfer function) agree to 1e-9 relative (exact algebra; rounding only)."""
    fam = family(name, targets_w=[3248.0, 8530.0])
    c = fam.controller(values)
    secs = c.sections()
    ref = section_response(secs, W)
    np.testing.assert_allclose(_ss_response(*realisation(secs), W), ref, rtol=1e-9)
    tf = control.frequency_response(sections_tf(secs), W).complex.ravel()
    np.testing.assert_allclose(tf, ref, rtol=1e-9)


def test_pd_sections_are_the_pd_law():
    """PDController.sections: Kp + Kd s / (tau s + 1) at every frequency (closed form; 1e-12)."""
    pd = PDController(-1.5, 6e-4, 2e-4)
    s = 1j * W
    np.testing.assert_allclose(section_response(pd.sections(), W), -1.5 + 6e-4 * s / (2e-4 * s + 1), rtol=1e-12)


def test_ppf_and_irc_signs_follow_the_stated_convention():
    """Module convention: PPF with g > 0 is -g w^2/(s^2 + ...) (negative static gain, positive position
    feedback around u = -C y), IRC -Gamma/(s + Gamma d) has static gain -1/d (closed forms, 1e-12)."""
    ppf = family("ppf", [1000.0]).controller([0.5, 1000.0, 0.2])
    assert section_response(ppf.sections(), [1e-6])[0].real == pytest.approx(-0.5, rel=1e-12)
    irc = family("irc").controller([2000.0, 0.25])
    assert section_response(irc.sections(), [1e-9])[0].real == pytest.approx(-4.0, rel=1e-9)


def test_param_scaling_and_sampling_stay_in_bounds():
    for p in (Param("kp", -1e3, 1e3, ref=1.0), Param("tau", 1e-5, 1e-2, ref=1e-4, log=True),
              Param("g", 0.0, 50.0, ref=1.0)):
        for u in np.linspace(0, 1, 11):
            v = p.sample(u)
            assert p.lo <= v <= p.hi
            assert p.from_z(p.to_z(v)) == pytest.approx(v, rel=1e-12)


def test_family_errors_name_the_key():
    with pytest.raises(InvalidRequestError, match="unknown controller 'lead'"):
        family("lead")
    with pytest.raises(InvalidRequestError, match="has no parameter zeta"):
        family("pd", bounds={"zeta": (0, 1)})
    with pytest.raises(InvalidRequestError, match="empty range"):
        family("pd", bounds={"kp": (1.0, -1.0)})


def test_tustin_matches_python_control():
    """loops.tustin against control.c2d(method="tustin") of the same realisation (1e-10)."""
    c = family("ppf", [3000.0]).controller([0.4, 3000.0, 0.1])
    K = c.realisation()
    Ad, Bd, Cd, Dd = tustin(K, 20e-6)
    ref = control.c2d(control.ss(*K), 20e-6, method="tustin")
    z = np.exp(1j * W[::20] * 20e-6)
    mine = [(Cd @ np.linalg.solve(x * np.eye(2) - Ad, Bd))[0, 0] + Dd[0, 0] for x in z]
    theirs = [complex(ref(x)) for x in z]
    np.testing.assert_allclose(mine, theirs, rtol=1e-10)


def _collocated(modes=((600.0, 0.01, 1.0), (2500.0, 0.01, 0.6)), feedthrough=-0.05):
    s = control.tf("s")
    G = sum(r * w ** 2 / (s ** 2 + 2 * z * w * s + w ** 2) for w, z, r in modes) + feedthrough
    return control.ss(G)


def test_sampled_loop_matches_the_time_simulation():
    """The sampled closed loop of avc.tuning (sampled_matrix) against avc.simulate.simulate_loop
    running SampledController: the simulated actuator voltage equals the linear model's to 1e-9 of
    its peak, and an unstable loop grows at the rate of its largest |z| (1e-3)."""
    from avc.simulate import Ports, StateSpacePlant, simulate_loop
    ts = 20e-6
    plant = StateSpacePlant.from_statespace(_collocated(), ts, Ports(["actuator"], ["sensor"], {"sensor"}))
    Pd = (plant.Ad, plant.Bd, plant.C, float(plant.D[0, 0]))
    for pd, expect_stable in ((PDController(-0.3, 3e-4, 5e-5), True), (PDController(0.0, 1e-3, 2e-5), False)):
        ctl = SampledController(pd, ts, rails=(-1e300, 1e300))
        radius, _ = sampled_radius(plant.Ad, plant.Bd, plant.C, plant.D[0, 0], pd, ts)
        assert (radius < 1) == expect_stable
        n = 600 if expect_stable else 150
        r = simulate_loop(plant, ctl, n, disturbance=1.0, check=False)
        M = sampled_matrix(Pd, tustin(pd.realisation(), ts))
        x, b = np.zeros(M.shape[0]), np.zeros(M.shape[0])
        b[:4], b[4] = plant.Bd[:, 0], 1.0
        lin = []
        for _ in range(n + 1):
            lin.append(x[-1] + 1.0)
            x = M @ x + b
        np.testing.assert_allclose(r.actuator, lin, atol=1e-9 * np.max(np.abs(lin)))
        if not expect_stable:
            a = np.abs(r.actuator)
            assert (a[-1] / a[-51]) ** (1 / 50) == pytest.approx(radius, rel=1e-3)


def test_closed_loop_damping_of_one_mode_with_velocity_feedback():
    """One mode G = r w^2/(s^2 + 2 z w s + w^2) under D feedback Kd s/(tau s + 1) (no delay): the
    closed-loop pole the design attributes to the mode equals the root of the characteristic
    polynomial (numpy.roots, independent), and for a fast filter the textbook z + r w Kd / 2 (1 %)."""
    w, z, r = 3000.0, 0.005, 0.08
    G = control.ss(control.tf([r * w ** 2], [1, 2 * z * w, w ** 2]))
    kd, tau = 1e-3, 1e-7
    pd = PDController(0.0, kd, tau)
    check = evaluate([G], pd, modes=[1], targets=[1], delay=0.0, ts=None)[0]
    # (s^2 + 2 z w s + w^2)(tau s + 1) + r w^2 kd s = 0
    poly = np.polyadd(np.polymul([1, 2 * z * w, w ** 2], [tau, 1]), [r * w ** 2 * kd, 0])
    roots = np.roots(poly)
    osc = roots[np.argmax(roots.imag)]
    assert check.modes[0].zeta == pytest.approx(-osc.real / abs(osc), rel=1e-9)
    assert check.modes[0].zeta == pytest.approx(z + r * w * kd / 2, rel=0.01)


def test_ppf_pair_is_attributed_to_the_mode_and_the_filter():
    """PPF tuned to a mode splits it into two poles; the plant block and the filter block each get
    one, distinct (assignment by participation), and both are roots of 1 + C G = 0 (numpy.roots)."""
    w, z, r = 3000.0, 0.005, 0.08
    G = control.tf([r * w ** 2], [1, 2 * z * w, w ** 2])
    c = family("ppf", [w]).controller([1.5, 1.05 * w, 0.15])
    check = evaluate([control.ss(G)], c, modes=[1], targets=[1], delay=0.0, ts=None)[0]
    num = np.polymul(G.num[0][0], c.tf.num[0][0])
    den = np.polymul(G.den[0][0], c.tf.den[0][0])
    roots = np.roots(np.polyadd(den, num))
    upper = roots[roots.imag > 0]
    zetas = sorted(-x.real / abs(x) for x in upper)
    mine = sorted([check.modes[0].zeta] + check.controller_zeta)
    np.testing.assert_allclose(mine, zetas, rtol=1e-8)


def test_modal_plant_sees_only_observable_modes():
    """A mode with zero residue (a torsion mode of the plate) is not 'seen' and is never a target."""
    s = control.tf("s")
    G = control.ss(0.05 * 600 ** 2 / (s ** 2 + 6 * s + 600 ** 2) + 0 * s / (s ** 2 + 8 * s + 900 ** 2)
                   + 0.02 * 1500 ** 2 / (s ** 2 + 15 * s + 1500 ** 2))
    G = control.ss(np.block([[np.asarray(G.A), np.zeros((G.A.shape[0], 2))],
                             [np.zeros((2, G.A.shape[0])), np.array([[0, 1], [-900.0 ** 2, -8.0]])]]),
                   np.vstack([G.B, [[0.0], [1.0]]]), np.hstack([G.C, [[0.0, 0.0]]]), G.D)
    p = ModalPlant(G)
    assert len(p.blocks) == 2 and len(p.seen_modes()) == 2
    np.testing.assert_allclose(p.wn[p.targets([1, 2])], [600.0, 1500.0], rtol=1e-9)
    with pytest.raises(InvalidRequestError, match="2 modes the actuator-sensor pair sees"):
        p.targets([3])
    # the decoupled mode is left out exactly: python-control's closed loop of the whole plant has the
    # reduced loop's poles and the decoupled mode's own (the delay as a Pade approximant, tol 1e-6)
    pole = -4.0 + 1j * np.sqrt(900.0 ** 2 - 16.0)
    assert len(p.decoupled) == 1 and abs(p.decoupled[0] - pole) < 1e-6 * 900
    c = PDController(2.0, 3e-4, 1e-4, 20e-6, 2)
    whole = np.sort_complex(control.poles(control.feedback(control.series(c.pade(), G), c.tf)))
    reduced = np.linalg.eigvals(Loops(p, 20e-6, 2, None, None).matrix(c.realisation()))
    reduced = np.sort_complex(np.concatenate([reduced, [pole, np.conj(pole)]]))
    np.testing.assert_allclose(reduced, whole, rtol=1e-6)


def test_loops_of_an_unstable_plant_are_refused():
    with pytest.raises(InvalidRequestError, match="not stable"):
        ModalPlant(control.ss(control.tf([1.0], [1.0, -1.0])), "bad")


# --- python-control operators (issue 18): every controller is a python-control transfer function ---

def _controllers():
    """A PD, a D, a PPF, an IRC and an LQG-like section controller, each with the 20 us loop delay."""
    fams = {name: family(name, targets_w=[3248.0, 8530.0])
            for name in ("pd", "d", "ppf", "irc")}
    values = {"pd": [-1.3, 4e-4, 2e-4], "d": [2e-4, 5e-5], "ppf": [0.4, 3300.0, 0.1, 0.3, 8700.0, 0.12],
              "irc": [5000.0, 0.8]}
    out = {name: fams[name].controller(values[name], 20e-6, 2) for name in fams}
    from avc.tuning.controllers import SectionController
    out["lqg"] = SectionController("LQG", (("rho", 1e-4),), 0.0, ((-30.0, 2000.0),),
                                   ((0.0, 50.0, 4e4, 3000.0, 0.3),), 20e-6, 2)
    return out


@pytest.mark.parametrize("name", ["pd", "d", "ppf", "irc", "lqg"])
def test_controllers_work_with_python_control_operators(name):
    """C * G, G * C and control.feedback(G, C) on a state-space plant give state-space systems; the
    products' responses are C(jw) P(jw) G(jw) with P the Pade approximant of the delay of order
    pade_order (python-control's pade; 1e-8), the closed loop's poles are avc's own closed-loop
    matrix's (avc.tuning.loops, another implementation; 1e-6 relative) and its static gain is
    G(0) / (1 + C(0) G(0)) (closed form; 1e-9)."""
    c = _controllers()[name]
    s = control.tf("s")
    G = control.ss(0.05 * 600 ** 2 / (s ** 2 + 6 * s + 600 ** 2) + 0.02 * 3000 ** 2 / (s ** 2 + 15 * s + 3000 ** 2))
    assert isinstance(c, control.TransferFunction) and c.name == c.law_name()
    pade = control.frequency_response(control.tf(*control.pade(20e-6, 2)), W).complex.ravel()
    g = control.frequency_response(G, W).complex.ravel()
    expect = section_response(c.sections(), W) * pade * g
    for product in (c * G, G * c):
        assert isinstance(product, control.StateSpace)
        np.testing.assert_allclose(control.frequency_response(product, W).complex.ravel(), expect, rtol=1e-8)
    loop = control.feedback(G, c)
    assert isinstance(loop, control.StateSpace)
    mine = np.linalg.eigvals(Loops(ModalPlant(G), 20e-6, 2, None, None).matrix(c.realisation()))
    np.testing.assert_allclose(np.sort_complex(control.poles(loop)), np.sort_complex(mine), rtol=1e-6)
    g0, c0 = float(control.dcgain(G)), float(section_response(c.sections(), [0.0])[0].real)
    assert float(control.dcgain(loop)) == pytest.approx(g0 / (1 + c0 * g0), rel=1e-9)
    # the exact delay stays in the controller's own response
    np.testing.assert_allclose(c.response(W), section_response(c.sections(), W) * np.exp(-2e-5j * W), rtol=1e-12)


def test_ideal_pd_is_an_improper_transfer_function():
    """The ideal PD (no filter) is Kd s + Kp in python-control (times its Pade delay); state space is
    refused with python-control's ValueError, not a TypeError."""
    c = PDController(2.0, 1e-3)
    np.testing.assert_allclose(c(1j * 100.0), 2.0 + 0.1j, rtol=1e-12)
    G = control.ss(control.tf([1e6], [1, 10, 1e6]))
    with pytest.raises(ValueError, match="non-proper"):
        control.feedback(G, c)
