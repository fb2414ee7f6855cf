"""avc.identify.tfest: the thesis ROM (eq. 3.4, Table 13), synthetic modal FRFs, bad input."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from avc.errors import ConvergenceError, DataFileError, InvalidRequestError
from avc.identify import select_order, tfest
from avc.identify.synthetic import modal_tf, noisy_frd

ROM_GRID = 2 * np.pi * np.geomspace(45.0, 2500.0, 1000)        # issue 5: log grid 45 Hz-2.5 kHz


def rom_tf(reference):
    """Eq. 3.4: K prod(F_z) / prod(F_p) from [rom] of the reference table."""
    from avc.gap.control import rom_plant
    return rom_plant(reference["rom"])


def test_rom_without_noise_recovers_coefficients(reference):
    # Eq. 3.4 sampled exactly: numerator and denominator coefficients to 1e-6 relative (issue 5).
    truth = rom_tf(reference)
    res = tfest(control.frd(truth, ROM_GRID), 8)
    assert res.n_zeros == 6                                       # default n_p - 2 (Section 3.4.1)
    for got, want in ((res.tf.num[0][0], truth.num[0][0]), (res.tf.den[0][0], truth.den[0][0])):
        assert len(got) == len(want)
        assert np.max(np.abs(np.asarray(got) / want - 1)) < 1e-6
    assert res.gain == pytest.approx(reference["rom"]["gain"], rel=1e-6)
    assert res.fit_percent > 99.999


def test_rom_with_one_percent_noise(reference):
    # Eq. 3.4 with 1 % complex relative noise; Table 13 derived row (residue r = b / wn^2).
    # Tolerances from issue 5: wn 0.2 %, zeta 5 %, residue 3 %, Fit above 95 %.
    truth = rom_tf(reference)
    res = tfest(noisy_frd(truth, ROM_GRID, 0.01, seed=11), 8)
    modes = reference["rom"]["modes"]
    poles = reference["rom"]["poles"]
    wn_true = [math.sqrt(p[2]) for p in poles]
    zeta_true = [p[1] / (2 * math.sqrt(p[2])) for p in poles]
    assert len(res.modes) == 4
    for mode, wn, zeta, r_e3, wn_table in zip(res.modes, wn_true, zeta_true,
                                              modes["derived_residue_e3"], modes["wn_rad_s"]):
        assert mode.wn_rad_s == pytest.approx(wn, rel=2e-3)
        assert mode.wn_rad_s == pytest.approx(wn_table, rel=2e-3)   # Table 13 as printed
        assert mode.zeta == pytest.approx(zeta, rel=0.05)
        assert 1e3 * mode.residue == pytest.approx(r_e3, rel=0.03)
    for mode, z_e3 in zip(res.modes, modes["zeta_e3"]):
        assert 1e3 * mode.zeta == pytest.approx(z_e3, rel=0.05)     # Table 13 as printed
    assert res.fit_percent > 95.0
    assert np.all(res.poles.real < 0)


def test_modal_table_of_eq_3_4_reproduces_table_13(reference):
    # Partial fractions of eq. 3.4 itself (noise-free fit = exact): Table 13's derived residues
    # to the printed digits, allowing one unit in the last digit (the printed eq. 3.4 has four
    # significant figures: we get r1 = 6.723e-3 where Table 13 prints 6.73e-3).
    res = tfest(control.frd(rom_tf(reference), ROM_GRID), 8)
    derived = reference["rom"]["modes"]["derived_residue_e3"]
    for mode, r_e3 in zip(res.modes, derived):
        digits = 2 if r_e3 < 10 else 1
        assert abs(round(1e3 * mode.residue, digits) - r_e3) <= 1.01 * 10 ** -digits


CASES = {
    "3 modes": ([80.0, 500.0, 1300.0], [0.01, 0.005, 0.008], [1.0, -0.5, 0.3]),
    "close 4 %": ([200.0, 208.0, 600.0, 1500.0], [0.003, 0.004, 0.006, 0.01],
                  [1.0, 0.8, -0.4, 0.2]),
    "5 modes": ([70.0, 300.0, 312.0, 900.0, 2000.0], [0.02, 0.003, 0.005, 0.001, 0.01],
                [-1.0, 0.6, 0.6, -0.2, 0.3]),
    "6 modes": ([60.0, 150.0, 320.0, 333.0, 900.0, 1800.0],
                [0.003, 0.02, 0.005, 0.003, 0.01, 0.001], [1.0, -1.0, 0.5, -0.3, 0.2, -0.1]),
}


def _grid(kind):
    if kind == "log":
        return np.geomspace(30.0, 2500.0, 1000)
    if kind == "linear":
        return np.linspace(30.0, 2500.0, 1000)
    rng = np.random.default_rng(5)                       # non-uniform: sorted random points
    return np.sort(rng.uniform(30.0, 2500.0, 1000))


@pytest.mark.parametrize("grid", ["log", "linear", "random"])
@pytest.mark.parametrize("case", list(CASES))
def test_synthetic_modes_recovered(case, grid):
    # Modal sum in Table 13's residue form (closed form), noise-free: every mode to 1e-6 in wn
    # and 1e-4 in zeta and residue; the model is stable, real and has conjugate pairs.
    f, zeta, residue = (np.array(v) for v in CASES[case])
    truth = modal_tf(f, zeta, residue)
    res = tfest(control.frd(truth, 2 * np.pi * _grid(grid)), 2 * len(f))
    assert len(res.modes) == len(f)
    order = np.argsort(f)
    for mode, fi, zi, ri in zip(res.modes, f[order], zeta[order], residue[order]):
        assert mode.f_hz == pytest.approx(fi, rel=1e-6)
        assert mode.zeta == pytest.approx(zi, rel=1e-4)
        assert mode.residue == pytest.approx(ri, rel=1e-4)
    assert np.all(res.poles.real < 0)
    assert np.isrealobj(res.tf.num[0][0]) and np.isrealobj(res.tf.den[0][0])
    upper = np.sort_complex(res.poles[res.poles.imag > 0])
    lower = np.sort_complex(np.conj(res.poles[res.poles.imag < 0]))
    assert np.allclose(upper, lower, rtol=1e-12)


@pytest.mark.parametrize("grid", ["log", "linear"])
def test_synthetic_modes_with_noise(grid):
    # 0.5 % complex noise on the 6-mode case (zeta down to 0.1 %): every mode within 0.1 % in wn
    # and 10 % in zeta (noise-limited; the benchmark compares with scikit-rf and LSCF).
    f, zeta, residue = (np.array(v) for v in CASES["6 modes"])
    res = tfest(noisy_frd(modal_tf(f, zeta, residue), 2 * np.pi * _grid(grid), 0.005, seed=2),
                12)
    for mode, fi, zi in zip(res.modes, np.sort(f), zeta[np.argsort(f)]):
        assert mode.f_hz == pytest.approx(fi, rel=1e-3)
        assert mode.zeta == pytest.approx(zi, rel=0.1)
    assert res.fit_percent > 99.0


# --- over-modelled fits --------------------------------------------------------------------

THESIS_GRID = 2 * np.pi * np.geomspace(45.0, 2000.0, 1000)   # docs/examples/identification.py


def _assert_over_modelled(res, correct, f_true, zeta_true, rel_f, rel_zeta, omega):
    """A converged fit with too many poles, judged against the fit of the correct order.

    * Fit (eq. 2.76) at least the correct order's minus 0.5 points (Table 12: 10 poles fit
      real data as well as 8);
    * every true mode (closed form) in the modal table within ``rel_f`` / ``rel_zeta``;
    * every other row flagged redundant (the data do not need it);
    * every pole strictly stable and within 1000 times beyond the data band.
    """
    assert res.fit_percent >= correct.fit_percent - 0.5
    est_f = np.array([m.f_hz for m in res.modes])
    matched = set()
    for fi, zi in zip(f_true, zeta_true):
        k = int(np.argmin(np.abs(np.log(est_f / fi))))
        matched.add(k)
        assert res.modes[k].f_hz == pytest.approx(fi, rel=rel_f)
        assert res.modes[k].zeta == pytest.approx(zi, rel=rel_zeta)
        assert not res.modes[k].redundant
    assert all(m.redundant for k, m in enumerate(res.modes) if k not in matched)
    assert np.all(res.poles.real < 0)
    mag = np.abs(res.poles)
    assert mag.max() <= 1e3 * omega.max() and mag.min() >= omega.min() / 1e3


def test_over_modelled_thesis_rom_converges(reference):
    # The reproduction of docs/examples/identification.py: eq. 3.4 at 1000 log-spaced points
    # 45-2000 Hz with 1 % relative noise (seed 3) fitted with 10 poles and 8 zeros.  It must
    # converge, Fit at least the 8-pole one minus 0.5 (Table 12: np10 ~ np8), the four modes of
    # eq. 3.4 / Table 13 within wn 0.2 % and zeta 5 % (the tolerances of the 8-pole test above),
    # the spare pair reported as redundant.
    truth = rom_tf(reference)
    frd = noisy_frd(truth, THESIS_GRID, 0.01, seed=3)
    correct, res = tfest(frd, 8), tfest(frd, 10, 8)
    poles = reference["rom"]["poles"]
    f_true = [math.sqrt(p[2]) / (2 * math.pi) for p in poles]
    zeta_true = [p[1] / (2 * math.sqrt(p[2])) for p in poles]
    _assert_over_modelled(res, correct, f_true, zeta_true, 2e-3, 0.05, THESIS_GRID)
    assert abs(res.fit_percent - correct.fit_percent) < 0.5
    assert res.info["bounded"] and len(res.info["redundant_poles"]) >= 2
    assert res.n_poles == 10 and len(res.poles) == 10 and res.n_zeros == 8


OVER_MODELLED = [                  # (case, grid, relative noise, seed, poles)
    ("3 modes", "log", 0.01, 1, 8), ("3 modes", "log", 0.01, 1, 9), ("3 modes", "log", 0.01, 1, 10),
    ("3 modes", "log", 0.0, 0, 8), ("3 modes", "log", 0.0, 0, 10),
    ("close 4 %", "log", 0.005, 2, 10), ("close 4 %", "log", 0.005, 2, 12),
    ("5 modes", "log", 0.005, 2, 12), ("6 modes", "linear", 0.005, 2, 14)]


@pytest.mark.parametrize("case, grid, noise, seed, n_poles", OVER_MODELLED)
def test_too_high_an_order(case, grid, noise, seed, n_poles):
    # Modal sums (closed form, mixed-sign residues) fitted with 2 to 4 poles too many (an odd
    # order adds a real pole).  Before the bounded second solve most noisy cases stopped with
    # Maximum_Iterations_Exceeded or Error_In_Step_Computation, or returned poles at 1e26 rad/s.
    # Now: converged, true modes to 1e-6 (exact data) or 0.1 % in f and 5 % in zeta (noise),
    # spare rows flagged, poles within the limits.
    f, zeta, residue = (np.array(v) for v in CASES[case])
    truth, omega = modal_tf(f, zeta, residue), 2 * np.pi * _grid(grid)
    frd = noisy_frd(truth, omega, noise, seed=seed) if noise else control.frd(truth, omega)
    correct, res = tfest(frd, 2 * len(f)), tfest(frd, n_poles)
    order = np.argsort(f)
    tol_f, tol_zeta = (1e-3, 0.05) if noise else (1e-6, 1e-6)
    _assert_over_modelled(res, correct, f[order], zeta[order], tol_f, tol_zeta, omega)


def test_spare_pole_detection_and_bounded_start():
    # spare.redundant_groups: the 3-mode sum with 1 % noise modelled by its three modes plus a
    # pair at 700 Hz - removing that pair (numerators refitted) changes the objective by the
    # little noise it fitted, removing a true mode multiplies it by far more than 2.
    # spare.bounded_start pairs real poles into a section and brings poles beyond the limits
    # inside, at distinct places.
    from avc.identify import spare
    from avc.identify.rational import SectionModel, fit_numerators, model_poles
    f, zeta, residue = (np.array(v) for v in CASES["3 modes"])
    w = 2 * np.pi * _grid("log")
    scale = w.max()
    y = noisy_frd(modal_tf(f, zeta, residue), w, 0.01, seed=1).frdata[0]
    s, weight = 1j * w / scale, np.ones(len(w))
    wn = 2 * np.pi * np.r_[f, 700.0] / scale
    model = fit_numerators(s, y, weight, np.r_[zeta, 0.01] * wn, wn, np.array([]), 6)
    ratios = dict(spare.removal_ratios(model, s, y, weight))
    assert 1.0 <= ratios[("pair", 3)] < 1.01
    assert min(ratios[("pair", j)] for j in range(3)) > 100
    assert spare.redundant_groups(model, s, y, weight) == [("pair", 3)]
    limits = spare.Limits.of(w / scale)
    far = SectionModel(model.sigma[:3], model.omega[:3], np.array([1e30, 1e20, 1e-12]),
                       np.zeros((1, 9)), 7)
    start = spare.bounded_start(far, s, y, weight, limits)
    assert len(start.omega) == 4 and len(start.lam) == 1 and start.n_poles == 9
    assert not spare.outside(start, limits)
    poles = model_poles(start)
    assert len(np.unique(np.round(poles, 12))) == len(poles)   # no two poles coincide


def test_several_inputs_share_the_denominator():
    # Eq. 2.74 with two inputs: common poles, one numerator per input (closed-form data).
    w = 2 * np.pi * np.geomspace(30.0, 3000.0, 600)
    g1 = modal_tf([100.0, 700.0], [0.01, 0.02], [1.0, -0.5])
    g2 = modal_tf([100.0, 700.0], [0.01, 0.02], [0.3, 0.8])
    data = np.stack([control.frd(g, w).frdata[0, 0] for g in (g1, g2)])[None]
    res = tfest(control.FrequencyResponseData(data, w), 4)
    assert res.tf.ninputs == 2 and res.tf.noutputs == 1
    assert [m.f_hz for m in res.modes] == pytest.approx([100.0, 700.0], rel=1e-9)
    assert res.modes[0].residue == pytest.approx([1.0, 0.3], rel=1e-8)
    assert res.modes[1].residue == pytest.approx([-0.5, 0.8], rel=1e-8)
    assert np.array_equal(res.tf.den[0][0], res.tf.den[0][1])


def test_real_pole_and_direct_term():
    # Odd order (a real pole) with one zero, and n_zeros = n_poles (direct term): exact data.
    w = 2 * np.pi * np.geomspace(1.0, 3000.0, 400)
    g = control.tf([1e3, 1e6], [1.0, 50.0]) * control.tf([1.0], [1.0, 20.0, 4e6])
    res = tfest(control.frd(g, w), 3, 1)
    assert np.sort_complex(res.poles) == pytest.approx(np.sort_complex(g.poles()), rel=1e-9)
    g = modal_tf([100.0, 700.0], [0.01, 0.02], [1.0, -0.5]) + control.tf([0.1], [1.0])
    res = tfest(control.frd(g, w), 4, 4)
    assert res.tf.num[0][0] == pytest.approx(g.num[0][0] / g.den[0][0][0], rel=1e-8)


def test_metrics_follow_section_2_3_2(reference):
    # Eqs. 2.76-2.78 recomputed by hand from the residuals of a noisy fit.
    frd = noisy_frd(rom_tf(reference), ROM_GRID, 0.01, seed=4)
    res = tfest(frd, 8)
    y = frd.frdata[0, 0]
    e = y - res.tf(1j * frd.omega).ravel()
    n, n_p = len(y), 8 + 7
    assert res.n_free == n_p
    assert res.fit_percent == pytest.approx(
        100 * (1 - np.linalg.norm(e) / np.linalg.norm(y - y.mean())), rel=1e-9)
    mse = np.sum(np.abs(e) ** 2) / n
    assert res.mse == pytest.approx(mse, rel=1e-9)
    assert res.fpe == pytest.approx(mse * (1 + n_p / n) / (1 - n_p / n), rel=1e-9)
    assert res.aic == pytest.approx(n * math.log(mse) + 2 * n_p + n * (math.log(2 * math.pi) + 1),
                                    rel=1e-9)
    assert res.bic == pytest.approx(n * math.log(mse) + n_p * math.log(n)
                                    + n * (math.log(2 * math.pi) + 1), rel=1e-9)


def test_metric_limits():
    # Eq. 2.76: a perfect model scores 100 %, the data mean 0 %; an exact fit keeps AIC finite.
    from avc.identify import metrics
    y = np.array([1.0 + 2j, -0.5j, 3.0, 0.2 + 0.1j])
    assert metrics.fit_percent(y, y)[0] == 100.0
    assert metrics.fit_percent(y, np.full(4, y.mean()))[0] == pytest.approx(0.0, abs=1e-12)
    assert np.isfinite(metrics.aic(np.zeros(4), 2)) and metrics.fpe(np.ones(4), 4) == math.inf


@pytest.mark.slow
def test_order_selection_picks_the_true_order(reference):
    # Eq. 3.4 (8 poles) with 1 % relative noise: with the relative-error weight (white
    # residuals) both AIC and BIC pick 8 among 4..12.
    frd = noisy_frd(rom_tf(reference), ROM_GRID, 0.01, seed=3)
    best, table = select_order(frd, (4, 6, 8, 10, 12), criterion="bic", weight="inverse")
    assert best.n_poles == 8 and best.n_zeros == 6
    assert [row["n_poles"] for row in table] == [4, 6, 8, 10, 12]


def test_weighted_fit_eq_2_74(reference):
    # W = 1/|y| (relative error) on exact data still recovers eq. 3.4 (zero residual).
    truth = rom_tf(reference)
    res = tfest(control.frd(truth, ROM_GRID), 8, weight="inverse")
    assert res.tf.den[0][0] == pytest.approx(truth.den[0][0], rel=1e-6)


def test_gauss_newton_derivatives_match_finite_differences(reference):
    # The Jacobian IPOPT's Hessian is built from, checked by central differences; at a
    # zero-residual point 2 J^T J is the exact Hessian of the objective.
    from avc.identify.refine import problem_functions
    from avc.identify.estimate import _initial_model
    truth = modal_tf([100.0, 700.0], [0.01, 0.02], [1.0, -0.5])
    w = np.geomspace(100.0, 3000.0, 80) * 2 * np.pi
    y = control.frd(truth, w).frdata[0]
    scale = w.max()
    model, _ = _initial_model(1j * w / scale, y, np.ones(len(w)), 4, 2, 30)
    res, jac, hess, z0, p = problem_functions(model, w / scale, y, np.ones(len(w)))
    z = z0 * (1 + 0.01 * np.cos(np.arange(len(z0))))       # away from the optimum
    j = np.asarray(jac(z, p))
    for k in range(len(z)):
        h = 1e-6 * max(1.0, abs(z[k]))
        dz = np.zeros(len(z))
        dz[k] = h
        fd = (np.asarray(res(z + dz, p)) - np.asarray(res(z - dz, p))).ravel() / (2 * h)
        assert np.allclose(j[:, k], fd, rtol=1e-5, atol=1e-7 * np.abs(j).max())

    def objective(zz):
        return float(np.sum(np.asarray(res(zz, p)) ** 2))
    gn = np.asarray(hess(z0, p))
    h = 1e-5
    for a in range(len(z0)):
        for b in range(a, len(z0)):
            ea, eb = np.eye(len(z0))[a] * h, np.eye(len(z0))[b] * h
            fd = (objective(z0 + ea + eb) - objective(z0 + ea - eb) - objective(z0 - ea + eb)
                  + objective(z0 - ea - eb)) / (4 * h * h)
            assert fd == pytest.approx(gn[a, b], rel=1e-4, abs=1e-6 * np.abs(gn).max())


def test_pair_limit_jacobian_matches_finite_differences():
    # The damping and low-root rows of the bounded solve (OutputError.pair_limits), checked by
    # central differences, and their values against the closed form ln(zeta), ln(wn^2/(2 sigma)).
    from avc.identify.leastsq import OutputError
    err = OutputError(3, 1, 1, 7, 10)
    rng = np.random.default_rng(4)
    z = rng.uniform(0.5, 1.5, err.n_x)
    p = np.concatenate([rng.uniform(0.1, 1.0, err.n_x), rng.uniform(0.1, 1.0, err.n_p - err.n_x)])
    g, jac = err.pair_limits(z, p)
    sigma, omega = p[:3] * z[:3] ** 2, p[3:6] * z[3:6]
    assert g == pytest.approx(np.r_[np.log(sigma / omega), np.log(omega ** 2 / (2 * sigma))],
                              rel=1e-12)
    for k in range(err.n_x):
        dz = np.zeros(err.n_x)
        dz[k] = 1e-6
        fd = (err.pair_limits(z + dz, p)[0] - err.pair_limits(z - dz, p)[0]) / 2e-6
        assert np.allclose(jac[:, k], fd, rtol=1e-6, atol=1e-9 * np.abs(jac).max())


def test_markov_constraint_jacobian_matches_finite_differences():
    # The constraint Jacobian IPOPT is given (differentiated Markov recursion), checked by
    # central differences: two pairs and a real pole, two inputs, n_z = 1 (three Markov
    # parameters vanish, so the rows depend on sigma, omega and lam).
    from avc.identify.leastsq import OutputError
    err = OutputError(2, 1, 2, 5, 10)
    rng = np.random.default_rng(3)
    z = rng.uniform(0.5, 1.5, err.n_x)
    p = np.concatenate([rng.uniform(0.1, 1.0, err.n_x), rng.uniform(0.1, 1.0, err.n_p - err.n_x)])
    g, jac = err.constraints(z, p, 1)
    assert g.shape == (6,) and jac.shape == (6, err.n_x)
    for k in range(err.n_x):
        dz = np.zeros(err.n_x)
        dz[k] = 1e-6
        fd = (err.constraints(z + dz, p, 1)[0] - err.constraints(z - dz, p, 1)[0]) / 2e-6
        assert np.allclose(jac[:, k], fd, rtol=1e-6, atol=1e-9 * np.abs(jac).max())


def test_import_avc_identify_is_light():
    import subprocess
    import sys
    out = subprocess.run([sys.executable, "-c", "import avc.identify, avc.signals, sys; "
                          "print(sorted(m for m in ('casadi', 'matplotlib', 'dask') "
                          "if m in sys.modules))"], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


# --- bad input -----------------------------------------------------------------------------

def _frd(freq_hz, values=None):
    freq_hz = np.asarray(freq_hz, float)
    values = np.ones(len(freq_hz), complex) if values is None else values
    return control.FrequencyResponseData(values, 2 * np.pi * freq_hz)


def test_non_monotonic_and_duplicate_frequencies():
    with pytest.raises(DataFileError, match="frequencies must increase; point 3"):
        tfest(_frd([10.0, 30.0, 20.0, 40.0] * 1), 2, 0)
    with pytest.raises(DataFileError, match="duplicate frequency .* points 2 and 3"):
        tfest(_frd([10.0, 20.0, 20.0, 40.0]), 2, 0)


def test_nan_in_data():
    values = np.ones(50, complex)
    values[7] = np.nan
    with pytest.raises(DataFileError, match="point 8 is NaN"):
        tfest(_frd(np.linspace(10, 100, 50), values), 2)


def test_orders_checked():
    frd = _frd(np.linspace(10, 100, 50))
    with pytest.raises(InvalidRequestError, match="n_zeros = 9 exceeds n_poles = 8"):
        tfest(frd, 8, 9)
    with pytest.raises(InvalidRequestError, match="too few frequency points"):
        tfest(_frd([10.0, 20.0, 30.0, 40.0, 50.0]), 8)            # 15 parameters, 10 values
    with pytest.raises(InvalidRequestError, match="positive integer"):
        tfest(frd, 0)
    with pytest.raises(InvalidRequestError, match="weight"):
        tfest(_frd(np.linspace(10, 100, 50), np.exp(0.01j * np.arange(50))), 2, weight="relative")


def test_non_convergence_is_reported(reference):
    # One IPOPT iteration cannot reach the optimum of a noisy fit: ConvergenceError, no numbers,
    # for the correct order and for an over-modelled one (its bounded solve cannot help either).
    frd = noisy_frd(rom_tf(reference), ROM_GRID, 0.05, seed=1)
    for n_poles in (8, 10):
        with pytest.raises(ConvergenceError, match="did not converge.*Maximum_Iterations"):
            tfest(frd, n_poles, max_iter=1)


def test_undamped_data_is_refused_with_the_reason():
    """An undamped FRF is real at every frequency (poles on the imaginary axis): tfest says so
    instead of returning a failed refinement."""
    import control
    from avc.errors import InvalidRequestError
    from avc.identify import tfest
    w = np.linspace(100.0, 5000.0, 400)
    H = 1.0 / (3000.0 ** 2 - w ** 2) + 0.2 / (9000.0 ** 2 - w ** 2)
    with pytest.raises(InvalidRequestError, match="real at every frequency.*damping"):
        tfest(control.FrequencyResponseData(H.astype(complex), w), 4)
