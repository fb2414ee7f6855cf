"""Real rational models in second-order-section form.

A model with common poles for ``n_u`` inputs is

.. math::

    G_i(s) = \\sum_j \\frac{a_{ij} s + b_{ij}}{s^2 + 2\\sigma_j s + \\omega_j^2}
             + \\sum_k \\frac{c_{ik}}{s + \\lambda_k} + d_i ,

which keeps conjugate pole pairs together and every coefficient real.  The
number of zeros is set by linear constraints on the Markov parameters
(the coefficients of :math:`s^{-m}` at infinity): ``n_zeros = n_poles - 1 - m``
when the first ``m`` Markov parameters vanish, and ``n_zeros = n_poles`` adds
the direct term ``d``.

All arrays here are in scaled frequency ``s / omega_scale``; the scaling is
undone only when coefficients are returned (:func:`to_polynomials`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class SectionModel:
    """Poles and numerator parameters of a section-form model (scaled units).

    Attributes
    ----------
    sigma, omega : ndarray, shape (n_pairs,)
        Pair ``j`` has denominator ``s^2 + 2 sigma_j s + omega_j^2``.
    lam : ndarray, shape (n_real,)
        Real poles at ``-lam``.
    theta : ndarray, shape (n_u, n_basis)
        Numerator parameters per input, ordered ``[a_1, b_1, ..., c_1, ..., d]``.
    n_zeros : int
        Numerator degree of every input.
    """

    sigma: np.ndarray
    omega: np.ndarray
    lam: np.ndarray
    theta: np.ndarray
    n_zeros: int

    @property
    def n_poles(self) -> int:
        return 2 * len(self.omega) + len(self.lam)

    @property
    def has_direct(self) -> bool:
        return self.n_zeros == self.n_poles


def basis(s, sigma, omega, lam, direct):
    """Basis functions at complex points ``s``: shape (n_points, n_basis)."""
    cols = []
    for sg, om in zip(sigma, omega):
        den = s * s + 2 * sg * s + om * om
        cols += [s / den, 1 / den]
    cols += [1 / (s + lm) for lm in lam]
    if direct:
        cols.append(np.ones_like(s))
    return np.column_stack(cols) if cols else np.zeros((len(s), 0), complex)


def markov_constraints(sigma, omega, lam, n_poles, n_zeros, direct, derivatives=False):
    """Rows ``C`` with ``C @ theta = 0`` making the numerator degree ``n_zeros``.

    Markov parameter ``h_m`` of ``(a s + b)/(s^2 + a1 s + a0)`` follows
    ``h_1 = a, h_2 = b - a1 a, h_m = -a1 h_{m-1} - a0 h_{m-2}``; of
    ``c/(s + lam)`` it is ``c (-lam)^(m-1)``.

    Returns
    -------
    C : ndarray (n_con, n_basis)
    dC : ndarray (n_con, n_basis, n_poles)
        Only with ``derivatives``: ``dC / d[sigma, omega, lam]``, by
        differentiating the recursion (``a1 = 2 sigma``, ``a0 = omega^2``).
    """
    n_con = max(n_poles - 1 - n_zeros, 0)
    n_pairs, n_real = len(omega), len(lam)
    rows = np.zeros((n_con, 2 * n_pairs + n_real + int(direct)))
    d_rows = np.zeros(rows.shape + (n_poles,))
    for j, (sg, om) in enumerate(zip(sigma, omega)):
        a1, a0 = 2 * sg, om * om
        for col, h_prev, h, d_h in ((2 * j, 1.0, -a1, (-1.0, 0.0)), (2 * j + 1, 0.0, 1.0, (0, 0))):
            d_prev = (0.0, 0.0)                                   # (d/da1, d/da0) of h_prev
            for m in range(n_con):
                rows[m, col] = h_prev
                d_rows[m, col, j], d_rows[m, col, n_pairs + j] = 2 * d_prev[0], 2 * om * d_prev[1]
                d_next = (-h - a1 * d_h[0] - a0 * d_prev[0], -h_prev - a1 * d_h[1] - a0 * d_prev[1])
                h_prev, h, d_prev, d_h = h, -a1 * h - a0 * h_prev, d_h, d_next
    for k, lm in enumerate(lam):
        powers = (-lm) ** np.arange(n_con)
        rows[:, 2 * n_pairs + k] = powers
        d_rows[1:, 2 * n_pairs + k, 2 * n_pairs + k] = -np.arange(1, n_con) * powers[:-1]
    return (rows, d_rows) if derivatives else rows


def evaluate(model: SectionModel, s):
    """Response of every input at scaled points ``s``: shape (n_u, n_points)."""
    phi = basis(s, model.sigma, model.omega, model.lam, model.has_direct)
    return model.theta @ phi.T


def fit_numerators(s, y, weight, sigma, omega, lam, n_zeros):
    """Least-squares numerator parameters for fixed poles under the degree constraints.

    Parameters
    ----------
    s : ndarray (n_f,)
        Scaled complex frequencies.
    y : ndarray (n_u, n_f)
        Responses.
    weight : ndarray (n_f,)
        Real weights ``W(omega_k)`` of eq. 2.74.

    Returns
    -------
    SectionModel
    """
    n_poles = 2 * len(omega) + len(lam)
    direct = n_zeros == n_poles
    phi = basis(s, sigma, omega, lam, direct) * weight[:, None]
    a = np.vstack([phi.real, phi.imag])
    con = markov_constraints(sigma, omega, lam, n_poles, n_zeros, direct)
    null = _null_space(con, a.shape[1])
    theta = []
    for yi in np.atleast_2d(y):
        rhs = np.concatenate([(weight * yi).real, (weight * yi).imag])
        z = qr_lstsq(a @ null, rhs)
        theta.append(null @ z)
    return SectionModel(np.asarray(sigma, float), np.asarray(omega, float),
                        np.asarray(lam, float), np.array(theta), n_zeros)


def qr_lstsq(a, b):
    """Least-squares solution of a tall full-column-rank system by Householder QR."""
    from scipy.linalg import solve_triangular
    n = a.shape[1]
    r = np.linalg.qr(np.column_stack([a, b]), mode="r")
    return solve_triangular(r[:n, :n], r[:n, n])


def _null_space(con, n):
    if con.shape[0] == 0:
        return np.eye(n)
    _u, sv, vt = np.linalg.svd(con)
    rank = int(np.sum(sv > sv[0] * 1e-13)) if sv.size else 0
    return vt[rank:].T


def model_poles(model: SectionModel):
    """Every pole of the model from its sections and real factors (no polynomial roots).

    A section ``s^2 + 2 sigma s + omega^2`` has the poles ``-sigma +- j sqrt(omega^2 - sigma^2)``
    (``sigma < omega``), or the real ``-(sigma + sqrt(sigma^2 - omega^2))`` and
    ``omega^2`` over it (the product of the roots, free of cancellation).
    """
    sigma, omega = np.asarray(model.sigma, float), np.abs(np.asarray(model.omega, float))
    under = sigma < omega
    with np.errstate(invalid="ignore", divide="ignore"):
        im = np.sqrt(np.where(under, omega * omega - sigma * sigma, 0.0))
        big = -(sigma + np.sqrt(np.where(under, 0.0, sigma * sigma - omega * omega)))
        small = np.where(big != 0, omega * omega / big, 0.0)
    first = np.where(under, -sigma + 1j * im, big)
    second = np.where(under, -sigma - 1j * im, small)
    return np.concatenate([np.column_stack([first, second]).ravel(),
                           -np.asarray(model.lam, float)]).astype(complex)


def from_poles(poles):
    """Split poles into section parameters: ``(sigma, omega, lam)``.

    Complex poles with positive imaginary part define pairs; the conjugates
    are implied.  Real poles (imaginary part below ``1e-9 |p|``) give ``lam``.
    """
    poles = np.asarray(poles, complex)
    tol = 1e-9 * np.maximum(np.abs(poles), 1e-300)
    real = poles[np.abs(poles.imag) <= tol].real
    upper = poles[poles.imag > tol]
    return -upper.real, np.abs(upper), -real


def to_polynomials(model: SectionModel, omega_scale: float):
    """Numerator and denominator coefficients in physical ``s`` (highest power first).

    Returns
    -------
    nums : list of ndarray
        One numerator per input, of degree ``model.n_zeros`` exactly.
    den : ndarray
        Monic denominator of degree ``model.n_poles``.
    """
    factors = [np.array([1.0, 2 * sg, om * om]) for sg, om in zip(model.sigma, model.omega)]
    factors += [np.array([1.0, lm]) for lm in model.lam]
    den = _product(factors)
    nums = []
    for theta in model.theta:
        num = np.zeros(model.n_poles + 1)
        terms = [np.array(theta[2 * j:2 * j + 2]) for j in range(len(model.omega))]
        terms += [np.array([theta[2 * len(model.omega) + k]]) for k in range(len(model.lam))]
        for j, term in enumerate(terms):
            part = np.convolve(term, _product(factors[:j] + factors[j + 1:]))
            num[-len(part):] += part
        if model.has_direct:
            num += theta[-1] * den
        nums.append(_unscale(num[len(num) - model.n_zeros - 1:], omega_scale,
                             model.n_poles))
    return nums, _unscale(den, omega_scale, model.n_poles)


def _product(factors):
    out = np.array([1.0])
    for f in factors:
        out = np.convolve(out, f)
    return out


def _unscale(coeffs, omega_scale, den_degree):
    """Coefficients of ``P(s / w)`` times ``w^den_degree`` (keeps the ratio, monic den)."""
    deg = len(coeffs) - 1
    powers = omega_scale ** (den_degree - np.arange(deg, -1, -1))
    return coeffs * powers
