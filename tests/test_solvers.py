"""Sparse solver backends (SuperLU, MKL PARDISO), their residual policy, and the fast-FRF self-check.

References: the direct solves are checked against dense numpy solves (LAPACK) and against each other;
the fast method's check against exact solves (the thesis's eq. 2.72 evaluated without modal truncation).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from avc.cuf.solvers import factorize, pardiso_available, solver_name
from avc.errors import ConvergenceError, InvalidRequestError, SingularMatrixError
from avc.systems import SecondOrderSystem, rayleigh
from avc.systems.frequency import SweepSolver, exact_response, fast_response, refined_state

BACKENDS = ["superlu", "pardiso"]


def test_pardiso_is_installed_for_the_tests():
    # the test extra installs MKL: every PARDISO test below runs, none is skipped
    assert pardiso_available()
    assert solver_name("auto") == "pardiso" and solver_name("auto", symmetric=False) == "superlu"


def _quasi_definite(n=300, n_pot=40, seed=0):
    """Random sparse symmetric quasi-definite matrix [[K, C], [C^T, -P]] (K, P positive definite),
    with stiffness and 'potential' blocks twenty orders apart, like a piezoelectric saddle matrix."""
    rng = np.random.default_rng(seed)
    R = sp.random(n, n, density=0.02, random_state=rng)
    K = R @ R.T + sp.identity(n) * 1.0
    P = sp.identity(n_pot) * 1e-8 + sp.diags(rng.uniform(0, 1e-9, n_pot))
    C = sp.random(n, n_pot, density=0.05, random_state=rng) * 1e-4
    return sp.csr_matrix(sp.bmat([[K * 1e11, C], [C.T, -P]]))


@pytest.mark.parametrize("backend", BACKENDS)
def test_solve_matches_dense_lapack(backend):
    """Scaled factorisation of a quasi-definite saddle matrix: the same solution as numpy.linalg.solve, 1e-8."""
    A = _quasi_definite()
    b = np.random.default_rng(1).standard_normal((A.shape[0], 3))
    f = factorize(A, "the test matrix", solver=backend)
    assert f.backend == backend
    x = f.solve(b)
    ref = np.linalg.solve(A.toarray(), b)
    assert np.max(np.abs(x - ref)) <= 1e-8 * np.max(np.abs(ref))
    # complex right-hand side with a real factor: real and imaginary parts solved separately
    xc = f.solve(b[:, 0] + 2j * b[:, 1])
    assert np.max(np.abs(xc - (ref[:, 0] + 2j * ref[:, 1]))) <= 1e-8 * np.max(np.abs(ref))


@pytest.mark.parametrize("backend", BACKENDS)
def test_singular_matrix_is_reported(backend):
    """A free (unrestrained) spring chain is singular: SingularMatrixError naming the matrix."""
    n = 20
    K = sp.diags([np.r_[1.0, np.full(n - 2, 2.0), 1.0], -np.ones(n - 1), -np.ones(n - 1)], [0, 1, -1])
    with pytest.raises(SingularMatrixError, match="the chain"):
        f = factorize(K, "the chain", solver=backend)
        f.solve(np.ones(n))


@pytest.mark.parametrize("backend", BACKENDS)
def test_residual_check_refines_and_then_checks_every_solve(backend):
    """A factorisation made inexact on purpose (of a matrix 1e-5 away from the one solved): the sampled
    residual check finds it, refines to the true solution (1e-10), and checks every later solve."""
    n = 200
    rng = np.random.default_rng(3)
    R = sp.random(n, n, density=0.03, random_state=rng)
    A = sp.csr_matrix(R @ R.T + 5 * sp.identity(n))
    f = factorize(A, "the test matrix", solver=backend)
    f.A = sp.csr_matrix(A + 1e-5 * sp.diags(rng.uniform(1, 2, n)))
    b = rng.standard_normal(n)
    x = f.solve(b)
    assert f._always
    ref = np.linalg.solve(f.A.toarray(), b)
    assert np.max(np.abs(x - ref)) <= 1e-10 * np.max(np.abs(ref))


def test_unknown_solver_is_refused(monkeypatch):
    monkeypatch.setenv("AVC_SOLVER", "umfpack")
    with pytest.raises(InvalidRequestError, match="AVC_SOLVER"):
        solver_name()


def _plate_system():
    from avc.cuf.structure import load_structure
    from avc.systems.plant import PiezoPlant
    coarse = [("beam.breaks_mm", [0, 8, 28, 48, 68, 88, 108]), ("section.nx", 3)]
    s = load_structure("models/thesis_plate.toml", coarse)
    return PiezoPlant(s, rayleigh=(4.5, 2.25e-6)).select(["actuator"], ["sensor"])


@pytest.fixture(scope="module")
def plate():
    return _plate_system()


@pytest.mark.parametrize("backend", BACKENDS)
def test_exact_sweep_backends_agree(plate, backend, monkeypatch):
    """Exact FRF of the coarse plate (1701 DOFs, Rayleigh on K_uu) by PARDISO (one analysis, a
    numerical factorisation per frequency) and by SuperLU: the same response within 1e-7, and 1e-5 at
    the first resonance (97 Hz, zeta 0.37 %), where each solve is accurate to ~1e-6 only (the scaled
    piezoelectric matrix has a condition number ~1e9, times the resonance's 1/zeta; measured against
    a solve refined with residuals in extended precision)."""
    monkeypatch.setenv("AVC_SOLVER", backend)
    w = 2 * np.pi * np.array([50.0, 97.0, 600.0, 1500.0, 2000.0])
    solver = SweepSolver(plate)
    assert solver.backend == backend
    H = np.stack([solver.response(1j * x) for x in w], axis=-1)
    monkeypatch.setenv("AVC_SOLVER", "superlu")
    err = (np.abs(H - exact_response(plate, w)) / np.abs(H))[0, 0]
    assert err[1] < 1e-5 and np.max(np.delete(err, 1)) < 1e-7


def test_refined_check_equals_direct_solves(plate):
    """The fast method's check: GMRES from the modal solution, preconditioned by the modal inverse, gives
    the exact response at the check points and inside the band: against direct complex solves within
    1e-7, and 1e-5 beside a resonance (see the test above for the accuracy of the direct solves there)."""
    model = plate.modal(20)
    for f, tol in ((60.0, 1e-7), (97.0, 1e-5), (520.0, 1e-6), (1400.0, 1e-7), (2000.0, 1e-7)):
        w = 2 * np.pi * f
        X, res = refined_state(plate, model, w)
        assert res <= 1e-10
        H = plate.C_d @ X
        ref = exact_response(plate, [w])[..., 0]
        assert np.max(np.abs(H - ref)) <= tol * np.max(np.abs(ref)), f


def _chain(n=12):
    k, m = 1e4, 0.1
    K = sp.diags([np.r_[np.full(n - 1, 2 * k), k], np.full(n - 1, -k), np.full(n - 1, -k)], [0, 1, -1])
    B = np.zeros((n, 1))
    B[-1] = 1.0
    return rayleigh(SecondOrderSystem(m * sp.identity(n), None, K, B, C_d=B.T), 2.0, 1e-5)


@pytest.mark.parametrize("check", ["refine", "exact"])
def test_check_catches_a_truncation_that_misses_the_tolerance(check):
    """12-mass chain, band up to the 6th mode, 3 modes asked for: without the check the response is off by
    more than the tolerance; the check sees it and adds modes until it agrees (0.5 %); an unreachable
    tolerance raises ConvergenceError. Both references (refined, direct) catch it."""
    sys = _chain()
    wn = np.sort(np.sqrt(np.linalg.eigvalsh(sys.K.toarray() / 0.1)))
    w = np.linspace(0.2 * wn[0], 1.05 * wn[5], 300)
    exact = exact_response(sys, w)[0, 0]
    H0, _m, none = fast_response(sys, w, n_modes=3, check=False)
    assert none is None
    assert np.max(np.abs(H0[0, 0] - exact) / np.abs(exact)) > 5e-3
    H, _m, result = fast_response(sys, w, n_modes=3, check=check)
    assert result.n_modes > 3 and result.magnitude_error <= 5e-3
    assert np.max(np.abs(H[0, 0] - exact) / np.abs(exact)) < 5e-3
    with pytest.raises(ConvergenceError):
        fast_response(sys, w, n_modes=3, check=check, tol=1e-15)


def test_krylov_reduction_keeps_the_modal_accuracy(plate):
    """Coarse plate, actuator -> sensor and tip: a 20-vector Krylov model at s = 0 is stable, exact at
    s = 0 (against the sparse static solve refined in extended precision, 1e-7: the Krylov vectors come
    from double-precision solves of a matrix with condition ~1e9), and over 45-2000 Hz at least as accurate as the
    20-mode modal model with static correction (median relative error against exact solves; both
    below 1 % for the sensor voltage, 0.1 % for the tip)."""
    import control

    from avc.analysis import LoopResponse
    from avc.cuf.structure import load_structure
    from avc.systems.plant import PiezoPlant
    coarse = [("beam.breaks_mm", [0, 8, 28, 48, 68, 88, 108]), ("section.nx", 3)]
    sys = PiezoPlant(load_structure("models/thesis_plate.toml", coarse),
                     rayleigh=(4.5, 2.25e-6)).select(["actuator"], ["sensor", "tip_uz"])
    w = 2 * np.pi * np.geomspace(45.0, 2000.0, 40)
    H = exact_response(sys, w)
    G_k = sys.to_statespace(20, reduction="krylov")
    G_m = sys.to_statespace(20)
    assert G_k.nstates == 40 and np.all(np.real(control.poles(G_k)) < 0)
    static = sys.C_d @ factorize(sys.K, "K").solve_accurate(sys.B[:, 0])
    np.testing.assert_allclose(control.dcgain(G_k).ravel(), static.ravel(), rtol=1e-7)
    for out, limit in ((0, 1e-2), (1, 1e-3)):
        err = {name: np.median(np.abs(LoopResponse(G[out, 0])(w) - H[out, 0]) / np.abs(H[out, 0]))
               for name, G in (("krylov", G_k), ("modal", G_m))}
        assert err["krylov"] <= err["modal"] * 1.05 and err["krylov"] < limit, err
