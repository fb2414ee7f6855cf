"""PiezoPlant of the thesis plate: Figure 53, implicit vs explicit, reduced models in python-control."""

from __future__ import annotations

import warnings

import control
import numpy as np
import pytest
from scipy.signal import argrelextrema

from avc.cuf.structure import load_structure
from avc.systems.frequency import exact_response
from avc.systems.plant import PiezoPlant

COARSE = [("beam.breaks_mm", [0, 8, 28, 48, 68, 88, 108]), ("section.nx", 3)]
RAYLEIGH = (4.5, 2.25e-6)          # Table 11, implementation values (alpha_M, beta_K)


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        yield


@pytest.fixture(scope="module")
def coarse(models_dir):
    return load_structure(models_dir / "thesis_plate.toml", COARSE)


@pytest.fixture(scope="module")
def full(models_dir):
    return load_structure(models_dir / "thesis_plate.toml")


def _agree(H, H_ref, mag=5e-3, deg=0.5):
    rel = np.abs(np.abs(H) - np.abs(H_ref)) / np.abs(H_ref)
    ph = np.abs(np.angle(H / H_ref, deg=True))
    assert rel.max() < mag and ph.max() < deg, (rel.max(), ph.max())
    return rel.max(), ph.max()


@pytest.mark.slow
def test_figure_53_fast_and_exact_agree(full):
    """thesis_plate actuator -> sensor, 45 Hz - 2 kHz, 2000 log points (Section 3.2.1, Figure 53), Rayleigh
    damping of Table 11 (K_uu reading, eq. 2.60): the |H| peaks lie within 0.1 % of the open-circuit bending
    frequencies of the same model (Structure.modal), one antiresonance lies between consecutive peaks, and the fast
    method agrees with the exact one within 0.5 % / 0.5 deg at 15 points, 9 of them within 1 % of a resonance."""
    plant = PiezoPlant(full, rayleigh=RAYLEIGH)
    sys = plant.select(["actuator"], ["sensor"])
    w = 2 * np.pi * np.geomspace(45.0, 2000.0, 2000)
    frd = sys.frequency_response(w, "fast")
    assert frd.check.magnitude_error < 5e-3 and frd.check.phase_error_deg < 0.5
    H = frd.frdata[0, 0]
    f = w / (2 * np.pi)
    peaks = f[argrelextrema(np.abs(H), np.greater)[0]]
    dips = f[argrelextrema(np.abs(H), np.less)[0]]
    modal = full.modal(6)
    bending = modal.first("bending", 3)
    assert len(peaks) == 3
    np.testing.assert_allclose(peaks, bending, rtol=1e-3)
    for lo, hi in zip(peaks[:-1], peaks[1:]):
        assert np.sum((dips > lo) & (dips < hi)) == 1
    check = np.concatenate([[45.0, 300.0, 1000.0, 1800.0, 2000.0, 700.0],
                            np.outer(bending, [0.99, 1.0, 1.01]).ravel()])
    wc = 2 * np.pi * check
    _agree(sys.modal(frd.check.n_modes).response(wc)[0, 0], exact_response(sys, wc)[0, 0])


@pytest.mark.slow
def test_implicit_and_explicit_plants_agree(coarse):
    """Uncondensed (potentials as algebraic unknowns, sparse) and condensed (dense K_cond, eq. 2.72) plants: same
    actuator -> sensor FRF within 1e-4 relative, for both Rayleigh readings; G_sel G_sen G_p G_act = G_g."""
    w = 2 * np.pi * np.array([45.0, 96.0, 300.0, 512.0, 1000.0, 1365.0, 2000.0])
    for stiffness in ("K_uu", "K_cond"):
        plant = PiezoPlant(coarse, rayleigh=RAYLEIGH, stiffness=stiffness)
        H_impl = plant.G_g(w).frdata[0, 0]
        H_expl = plant.condensed().frequency_response(w).frdata[0, 0]
        np.testing.assert_allclose(H_expl, H_impl, rtol=1e-4)
    # the thesis's blocks, eq. 2.72, evaluated densely at one frequency (K_cond reading: D = alpha M + beta K_cond)
    ex = plant.condensed()
    s = 2j * np.pi * 300.0
    Gp = np.linalg.inv((s * s * ex.M + s * ex.D + ex.K).toarray())
    Gg = plant.G_sel @ plant.G_sen @ Gp @ plant.G_act
    np.testing.assert_allclose(Gg[0, 0], H_impl[2], rtol=1e-6)


def test_descriptor_form_of_the_plant(coarse):
    """The plant's exact descriptor form (x = [q, v_m], potentials algebraic) gives the second-order FRF, 1e-6."""
    plant = PiezoPlant(coarse, rayleigh=RAYLEIGH)
    sys = plant.select(["actuator"], ["sensor", "tip_uz"])
    w = 2 * np.pi * np.array([60.0, 500.0, 1500.0])
    np.testing.assert_allclose(sys.to_descriptor().frequency_response(w).frdata,
                               sys.frequency_response(w).frdata, rtol=1e-6)


def test_base_motion_input(coarse):
    """Base acceleration in z: at low frequency the tip moves like a quasi-static cantilever under its own inertia
    (real, negative, the static deflection under -M r a: the exact static solve, 1e-3) and the velocity output is
    i w times the displacement output (exact identity, 1e-10)."""
    plant = PiezoPlant(coarse, base="z", rayleigh=RAYLEIGH)
    sys = plant.select(["base_az"], ["tip_uz", "tip_vz"])
    w = 2 * np.pi * np.array([1.0, 200.0])
    H = sys.frequency_response(w).frdata
    np.testing.assert_allclose(H[1, 0], 1j * w * H[0, 0], rtol=1e-10)
    from avc.cuf.solvers import factorize
    static = sys.C_d[0] @ factorize(sys.K, "K").solve(sys.B)
    assert static[0] < 0
    assert H[0, 0, 0].real == pytest.approx(static[0], rel=1e-3)


def test_reduced_statespace_in_python_control(coarse):
    """to_statespace(n_modes=12) (static correction): works in control.feedback, step_response and bode_plot, and
    matches the full model within 2 % in magnitude and 2 deg in band (45 Hz - 1.5 kHz, away from antiresonances)."""
    plant = PiezoPlant(coarse, rayleigh=RAYLEIGH, stiffness="K_cond")
    sys = plant.select(["actuator"], ["sensor"])
    G = sys.to_statespace(n_modes=12)
    assert isinstance(G, control.StateSpace) and G.nstates == 24
    w = 2 * np.pi * np.array([45.0, 96.0, 200.0, 450.0, 512.0, 900.0, 1365.0, 1500.0])
    _agree(G(1j * w), exact_response(sys, w)[0, 0], mag=0.02, deg=2.0)
    np.testing.assert_allclose(control.dcgain(G), exact_response(sys, [0.0])[0, 0, 0].real, rtol=1e-8)
    loop = control.feedback(G, 0.5)
    assert np.all(loop.poles().real < 0)
    resp = control.step_response(loop, np.linspace(0, 0.05, 500))
    assert np.all(np.isfinite(resp.outputs))
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    control.bode_plot(G, omega=w, plot=True)
    plt.close("all")


def test_two_rayleigh_readings_on_the_modes(coarse):
    """Projected on the (open-circuit) modes: alpha M + beta K_cond is diagonal with alpha + beta w_i^2 (eq. 2.61,
    1e-8), alpha M + beta K_uu (eq. 2.60) is not (off-diagonal terms > 1e-3 of the diagonal) and damps every mode
    at most as much (K_cond - K_uu = -K_up K_pp^-1 K_pu is positive semi-definite, K_pp being negative definite)."""
    alpha, beta = RAYLEIGH
    cond = PiezoPlant(coarse, rayleigh=RAYLEIGH, stiffness="K_cond").system.modal(8)
    np.testing.assert_allclose(np.diag(cond.D_m), alpha + beta * cond.omega ** 2, rtol=1e-8)
    off = cond.D_m - np.diag(np.diag(cond.D_m))
    assert np.max(np.abs(off)) < 1e-8 * np.max(np.diag(cond.D_m))
    uu = PiezoPlant(coarse, rayleigh=RAYLEIGH, stiffness="K_uu").system.modal(8)
    np.testing.assert_allclose(uu.omega, cond.omega, rtol=1e-9)      # same modes (eigensolver tolerance)
    off = uu.D_m - np.diag(np.diag(uu.D_m))
    assert np.max(np.abs(off)) > 1e-3 * np.max(np.abs(np.diag(uu.D_m))[:4])
    assert np.all(np.diag(uu.D_m) <= np.diag(cond.D_m) * (1 + 1e-10))
