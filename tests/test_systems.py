"""Sparse second-order and descriptor systems on a spring-mass-damper chain (closed forms).

The chain: ground -k1- m1 -k2a- (massless node) -k2b- m2, a damper c1 from m1 to
ground and c2 between m1 and m2, force on m2, output the displacement of m2.  The
massless node is an algebraic unknown; the springs k2a, k2b in series act as
k2 = k2a k2b / (k2a + k2b), so that the closed form is that of the 2-DOF chain:

    x2/F = P1 / (P1 P2 - Q^2),  P1 = m1 s^2 + (c1 + c2) s + k1 + k2,
    P2 = m2 s^2 + c2 s + k2,  Q = c2 s + k2.
"""

from __future__ import annotations

import warnings

import control
import numpy as np
import pytest
import scipy.signal as sig
import scipy.sparse as sp

from avc.errors import InvalidRequestError
from avc.systems import DescriptorSystem, SecondOrderSystem, modal_damping, rayleigh

M1, M2, K1, K2A, K2B, C1, C2 = 1.0, 0.5, 1000.0, 3000.0, 1500.0, 0.8, 0.3
K2 = K2A * K2B / (K2A + K2B)


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        yield


def chain() -> SecondOrderSystem:
    K = np.array([[K1 + K2A, -K2A, 0], [-K2A, K2A + K2B, -K2B], [0, -K2B, K2B]])
    M = np.diag([M1, 0.0, M2])
    D = np.array([[C1 + C2, 0, -C2], [0, 0, 0], [-C2, 0, C2]])
    return SecondOrderSystem(sp.csr_matrix(M), sp.csr_matrix(D), sp.csr_matrix(K), [[0], [0], [1.0]],
                             C_d=[[0, 0, 1.0]])


def closed_form_polys():
    """Numerator and denominator of x2/F (highest power first)."""
    P1 = np.array([M1, C1 + C2, K1 + K2])
    P2 = np.array([M2, C2, K2])
    Q = np.array([C2, K2])
    return P1, np.polysub(np.polymul(P1, P2), np.polymul(Q, Q))


def closed_form(w):
    num, den = closed_form_polys()
    s = 1j * w
    return np.polyval(num, s) / np.polyval(den, s)


def closed_form_step(t):
    """Step response by partial fractions of the closed form: y = H(0) + sum r_i / p_i e^(p_i t)."""
    num, den = closed_form_polys()
    r, p, _k = sig.residue(num, den)
    return (np.polyval(num, 0) / np.polyval(den, 0) + np.real(np.exp(np.outer(t, p)) @ (r / p)))


W = np.linspace(1.0, 120.0, 40)


def test_chain_frequency_response_matches_closed_form():
    """SecondOrderSystem (exact sparse solve), DescriptorSystem and control.StateSpace: closed form, rel. 1e-10."""
    sos = chain()
    assert list(sos.algebraic) == [1]
    H = closed_form(W)
    for frd in (sos.frequency_response(W), sos.to_descriptor().frequency_response(W)):
        assert isinstance(frd, control.FrequencyResponseData)
        np.testing.assert_allclose(frd.frdata[0, 0], H, rtol=1e-10)
    ss = sos.to_statespace()
    assert ss.nstates == 4          # the massless node is eliminated (index-1 descriptor)
    np.testing.assert_allclose(ss(1j * W), H, rtol=1e-10)
    np.testing.assert_allclose(sos(1j * 30.0)[0, 0], closed_form(np.array([30.0]))[0], rtol=1e-10)


def test_chain_step_response_matches_closed_form():
    """Step responses of the exact StateSpace from both system kinds: partial-fraction closed form, 1e-8 abs."""
    t = np.linspace(0.0, 3.0, 600)
    ref = closed_form_step(t)
    for ss in (chain().to_statespace(), chain().to_descriptor().to_statespace()):
        y = control.step_response(ss, t).outputs
        np.testing.assert_allclose(y, ref, atol=1e-8 * np.max(np.abs(ref)))
        # final value: the static flexibility of the springs in series, 1/k1 + 1/k2
        assert control.dcgain(ss) == pytest.approx(1.0 / K1 + 1.0 / K2, rel=1e-10)


def test_descriptor_to_second_order_round_trip():
    """DescriptorSystem -> SecondOrderSystem (M = 0, D = E, K = -A) keeps the response: closed form, 1e-10."""
    back = chain().to_descriptor().to_second_order()
    np.testing.assert_allclose(back.frequency_response(W).frdata[0, 0], closed_form(W), rtol=1e-10)


def test_series_with_python_control_objects():
    """G * sys and sys * G (first-order lag G) give the product of the responses, rel. 1e-10."""
    lag = control.tf([1.0], [1e-2, 1.0])
    ref = closed_form(W) / (1e-2 * 1j * W + 1.0)
    for combo in (lag * chain(), chain() * lag, control.ss(lag) * chain().to_descriptor()):
        assert isinstance(combo, DescriptorSystem)
        np.testing.assert_allclose(combo.frequency_response(W).frdata[0, 0], ref, rtol=1e-10)
    np.testing.assert_allclose((2.0 * chain()).frequency_response(W).frdata[0, 0], 2 * closed_form(W), rtol=1e-12)
    with pytest.raises(InvalidRequestError, match="series connection"):
        control.ss(np.eye(2), np.eye(2), np.eye(2), np.zeros((2, 2))) * chain()


def long_chain(n=8):
    """n equal masses on equal springs, clamped at one end: force and output at the free end."""
    k, m = 1e4, 0.1
    K = sp.diags([np.r_[np.full(n - 1, 2 * k), k], np.full(n - 1, -k), np.full(n - 1, -k)], [0, 1, -1])
    B = np.zeros((n, 1))
    B[-1] = 1.0
    return SecondOrderSystem(m * sp.identity(n), None, K, B, C_d=B.T)


def test_rayleigh_is_proportional_on_modes():
    """alpha M + beta K: modal damping 2 zeta_i w_i = alpha + beta w_i^2 (thesis eq. 2.61), diagonal, 1e-10."""
    sys = rayleigh(long_chain(), 4.5, 2.25e-6)
    model = sys.modal(5)
    np.testing.assert_allclose(np.diag(model.D_m), 4.5 + 2.25e-6 * model.omega ** 2, rtol=1e-10)
    off = model.D_m - np.diag(np.diag(model.D_m))
    assert np.max(np.abs(off)) < 1e-10 * np.max(np.abs(model.D_m))


def test_modal_damping_low_rank_is_used_by_every_method():
    """Modal damping zeta = 2 %: modal zeta recovered (1e-10); the exact sweep (Woodbury) equals a dense solve
    with D formed explicitly (1e-9), and the fast method with 7 of 8 modes (band below 300 rad/s, the undamped
    8th mode at 620 rad/s) passes its self-check and agrees within 0.5 %."""
    sys = modal_damping(long_chain(), 0.02, 7)
    np.testing.assert_allclose(sys.modal(7).zeta, 0.02, rtol=1e-10)
    w = np.linspace(5.0, 300.0, 25)
    exact = sys.frequency_response(w).frdata[0, 0]
    D = sys.damping_dense()
    Kd, Md, B = sys.K.toarray(), sys.M.toarray(), sys.B
    dense = np.array([(B.T @ np.linalg.solve(Kd - x * x * Md + 1j * x * D, B))[0, 0] for x in w])
    np.testing.assert_allclose(exact, dense, rtol=1e-9)
    fast = sys.frequency_response(w, "fast", n_modes=7).frdata[0, 0]
    np.testing.assert_allclose(fast, exact, rtol=5e-3)


def test_bad_requests():
    with pytest.raises(InvalidRequestError, match="method"):
        chain().frequency_response(W, "magic")
    with pytest.raises(InvalidRequestError, match="increasing"):
        chain().frequency_response(W[::-1])
    with pytest.raises(InvalidRequestError, match="Rayleigh stiffness"):
        rayleigh(chain(), 1.0, 1e-6, "K_xx")
    with pytest.raises(InvalidRequestError, match="C_d or C_v"):
        SecondOrderSystem(sp.identity(2), None, sp.identity(2), np.ones((2, 1)))


def test_exact_sweep_in_parallel_matches_serial():
    """The exact sweep split over 2 dask workers (avc.parallel.sweep) returns the serial result (1e-12)."""
    sys = rayleigh(long_chain(), 4.5, 2.25e-6)
    w = np.linspace(5.0, 900.0, 16)
    np.testing.assert_allclose(sys.frequency_response(w, workers=2).frdata, sys.frequency_response(w).frdata,
                               rtol=1e-12)


def test_evaluation_at_complex_s():
    """G(s) at a complex s off the imaginary axis (s = -3 + 40i): closed form, 1e-10, for both system kinds."""
    s = -3.0 + 40.0j
    num, den = closed_form_polys()
    ref = np.polyval(num, s) / np.polyval(den, s)
    assert chain()(s)[0, 0] == pytest.approx(ref, rel=1e-10)
    assert chain().to_descriptor()(s)[0, 0] == pytest.approx(ref, rel=1e-10)


def test_chain_step_response_of_the_second_order_system_itself():
    """The SecondOrderSystem's own matrices (massless node kept) integrated by Newmark's average acceleration
    (avc.simulate, HHT alpha = 0, h = 2e-4 s): closed-form step response within 2e-4 of its peak (observed 5.7e-5,
    the method's O((w h)^2) error: 1.4e-3 at h = 1e-3 s)."""
    from avc.simulate.hht import integrate
    sos = chain()
    h, n = 2e-4, 15000
    t = h * np.arange(n + 1)
    loads = np.outer(np.ones(n + 1), sos.B[:, 0])
    y = integrate(sos.M, sos.D, sos.K, h, loads, outputs=sos.C_d)[:, 0]
    ref = closed_form_step(t)
    assert np.max(np.abs(y - ref)) < 2e-4 * np.max(np.abs(ref))
