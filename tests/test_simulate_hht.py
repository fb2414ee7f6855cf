"""HHT-alpha / Newmark against closed-form solutions (thesis Section 2.1.3.2, eqs. 2.11-2.15)."""

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp

from avc.errors import InvalidRequestError
from avc.simulate import HHTIntegrator, hht_parameters, integrate
from avc.simulate.hht import HHTState

W, ZETA = 2 * np.pi * 5.0, 0.02


def _oscillator(h, alpha, t_end=1.0):
    """Free decay of m = 1, k = w^2, d = 2 zeta w from x0 = 1 (closed form: Chopra eq. 2.2.4)."""
    n = int(round(t_end / h))
    y = integrate(sp.eye(1), sp.eye(1) * 2 * ZETA * W, sp.eye(1) * W ** 2, h, np.zeros((n + 1, 1)),
                  x0=1.0, alpha=alpha)[:, 0]
    t = np.arange(n + 1) * h
    wd = W * np.sqrt(1 - ZETA ** 2)
    exact = np.exp(-ZETA * W * t) * (np.cos(wd * t) + ZETA * W / wd * np.sin(wd * t))
    return np.max(np.abs(y - exact))


def _chain(n=5):
    """Fixed-free chain of unit masses and unit springs (mass-proportional damping 0.05)."""
    K = sp.diags([2 * np.ones(n), -np.ones(n - 1), -np.ones(n - 1)], [0, 1, -1]).tolil()
    K[n - 1, n - 1] = 1.0
    return sp.identity(n, format="csr"), 0.05 * sp.identity(n, format="csr"), K.tocsr()


def _chain_error(h, alpha, t_end=20.0):
    """Chain released from its static deflection under a tip load (closed form by modes)."""
    M, D, K = _chain()
    n = K.shape[0]
    x0 = np.linalg.solve(K.toarray(), np.eye(n)[-1])
    w2, Phi = sla.eigh(K.toarray(), M.toarray())
    w = np.sqrt(w2)
    zeta = 0.05 / (2 * w)
    wd = w * np.sqrt(1 - zeta ** 2)
    q0 = Phi.T @ x0
    steps = int(round(t_end / h))
    t = np.arange(steps + 1) * h
    q = np.exp(-zeta * w * t[:, None]) * (np.cos(wd * t[:, None]) + zeta * w / wd * np.sin(wd * t[:, None])) * q0
    y = integrate(M, D, K, h, np.zeros((steps + 1, n)), x0=x0, alpha=alpha)
    return np.max(np.abs(y - q @ Phi.T))


def _rate(err_fn, hs, alpha):
    e = np.array([err_fn(h, alpha) for h in hs])
    return np.polyfit(np.log(hs), np.log(e), 1)[0], e


@pytest.mark.parametrize("alpha", [0.0, 0.1, 1 / 3])
def test_second_order_convergence_oscillator(alpha):
    # Section 2.1.3.2: "at least second-order accurate"; fitted slope 2 +- 0.1
    slope, e = _rate(_oscillator, [2e-3, 1e-3, 5e-4, 2.5e-4], alpha)
    assert 1.9 < slope < 2.1, (slope, e)
    assert e[-1] < 1e-3


@pytest.mark.parametrize("alpha", [0.0, 0.2])
def test_second_order_convergence_chain(alpha):
    # 5-mass chain against its modal closed form; fitted slope 2 +- 0.1
    slope, e = _rate(_chain_error, [0.04, 0.02, 0.01], alpha)
    assert 1.9 < slope < 2.1, (slope, e)


def _amplification(omega_h, alpha, convention="hilber"):
    """Spectral radius of one undamped step (states x, v, a) at omega h, by stepping unit states."""
    h = 1.0
    hht = HHTIntegrator(sp.eye(1), sp.csr_matrix((1, 1)), sp.eye(1) * omega_h ** 2, h, alpha, convention)
    A = np.zeros((3, 3))
    for j in range(3):
        e = np.eye(3)[j]
        s = hht.step(HHTState(e[:1].copy(), e[1:2].copy(), e[2:].copy()), np.zeros(1))
        A[:, j] = [s.x[0], s.v[0], s.a[0]]
    return np.max(np.abs(np.linalg.eigvals(A)))


@pytest.mark.parametrize("alpha", [0.0, 0.05, 0.1, 0.2, 1 / 3])
def test_no_growth(alpha):
    # unconditional stability for alpha in [0, 1/3] (Hilber et al. 1977): spectral radius <= 1 for every
    # omega h, and a long undamped run never exceeds its initial amplitude (round-off 1e-9)
    for oh in [1e-2, 0.5, 2.0, 10.0, 1e3, 1e6]:
        assert _amplification(oh, alpha) <= 1 + 1e-9
    y = integrate(sp.eye(1), sp.csr_matrix((1, 1)), sp.eye(1) * 1e4, 0.05, np.zeros((5001, 1)), x0=1.0,
                  alpha=alpha)
    assert np.max(np.abs(y)) <= 1 + 1e-9


@pytest.mark.parametrize("alpha", [0.05, 0.1, 0.2, 0.3])
def test_high_frequency_damping(alpha):
    # Hilber-Hughes-Taylor 1977: spectral radius at omega h -> infinity (1 - alpha) / (1 + alpha) with the
    # thesis's sign of alpha; Newmark (alpha = 0) keeps 1; low frequencies are barely damped.  Tol 1e-4.
    assert _amplification(1e5, alpha) == pytest.approx((1 - alpha) / (1 + alpha), abs=1e-4)
    assert _amplification(1e5, 0.0) == pytest.approx(1.0, abs=1e-9)
    assert _amplification(0.01, alpha) > 1 - 1e-6


@pytest.mark.parametrize("alpha", [0.0, 0.25])
def test_algebraic_unknown(alpha):
    # x2 massless with k2 (x2 - c x1) = 0 in a 2-DOF saddle form: the condensed stiffness is w^2, so x1 is the
    # free decay of the single oscillator and x2 = c x1 at every step (closed form, tol 1e-12 / 1e-3)
    c, h, n = 3.0, 1e-4, 10000
    M = sp.diags([1.0, 0.0])
    D = sp.diags([2 * ZETA * W, 0.0])
    K = sp.csr_matrix(np.array([[W ** 2 + c * c, -c], [-c, 1.0]]))
    y = integrate(M, D, K, h, np.zeros((n + 1, 2)), x0=[1.0, 0.0], alpha=alpha)
    assert np.max(np.abs(y[:, 1] - c * y[:, 0])) < 1e-12
    t = np.arange(n + 1) * h
    wd = W * np.sqrt(1 - ZETA ** 2)
    exact = np.exp(-ZETA * W * t) * (np.cos(wd * t) + ZETA * W / wd * np.sin(wd * t))
    assert np.max(np.abs(y[:, 0] - exact)) < 1e-3


def test_printed_beta_is_conditionally_stable():
    # Section 2.1.3.2 prints beta = (1 - alpha)^2 / 4 with gamma = 1/2 + alpha: 2 beta < gamma breaks Newmark's
    # unconditional-stability condition (Hughes, The Finite Element Method, 2000, Section 9.1), so it grows for
    # large omega h, while Hilber's beta = (1 + alpha)^2 / 4 does not
    assert _amplification(10.0, 0.1, "printed") > 1.5
    assert _amplification(0.1, 0.1, "printed") <= 1 + 1e-9
    assert _amplification(10.0, 0.1, "hilber") <= 1.0


def test_parameters_and_bad_input():
    # Hilber et al. 1977 (thesis alpha = -theirs): beta = (1 + alpha)^2 / 4, gamma = 1/2 + alpha;
    # Section 2.1.3.2 as printed: beta = (1 - alpha)^2 / 4
    assert hht_parameters(0.0) == (0.25, 0.5)
    assert hht_parameters(0.2) == pytest.approx((0.36, 0.7))
    assert hht_parameters(0.2, "printed") == pytest.approx((0.16, 0.7))
    with pytest.raises(InvalidRequestError, match="alpha"):
        hht_parameters(0.4)
    with pytest.raises(InvalidRequestError, match="time step"):
        HHTIntegrator(sp.eye(1), sp.eye(1), sp.eye(1), -1.0)


def test_rayleigh_tuple_equals_matrix():
    # D = (alpha_M, beta_K) is alpha_M M + beta_K K_dd applied with two products: same steps to round-off (1e-12)
    c, W2 = 3.0, W ** 2
    M = sp.diags([1.0, 2.0, 0.0])
    K = sp.csr_matrix(np.array([[W2 + 1, -1.0, -c], [-1.0, 2.0, 0.5], [-c, 0.5, 1.0]]))
    D = 0.3 * M + 1e-3 * sp.csr_matrix(np.array([[W2 + 1, -1.0, 0], [-1.0, 2.0, 0], [0, 0, 0]]))
    loads = np.zeros((2001, 3))
    loads[:, 1] = 1.0
    for alpha in (0.0, 0.2):
        a = integrate(M, (0.3, 1e-3), K, 1e-3, loads, alpha=alpha)
        b = integrate(M, D, K, 1e-3, loads, alpha=alpha)
        assert np.max(np.abs(a - b)) < 1e-12 * np.max(np.abs(b))
