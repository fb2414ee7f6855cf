"""Residuals and closed-form Jacobian of the section-form output error (numpy).

The refinement (:mod:`avc.identify.refine`) minimises ``|r(z)|^2`` with

.. math::

    r = \\frac{W}{\\|W y\\|} \\big( y - G(j w) \\big)
        \\quad \\text{split into real and imaginary parts,}

the scaled weighted output error of eq. 2.74, in scaled parameters ``z``
(``x = scale * z``; ``scale * z^2`` for sigma and lam, so that the poles stay
stable).  The parameter vector ``p`` holds the scales and the data:
``p = [scale, w, W/|W y|, Re(W y)/|W y|, Im(W y)/|W y|]`` (the data per input
one after the other).  Every quantity is a whole array over the frequency
points, so an evaluation costs a few vectorised operations.

References
----------
.. [1] Thesis, Section 2.3.2, eqs. 2.74 and 2.75.
"""

from __future__ import annotations

import numpy as np

from avc.identify.rational import markov_constraints


def squared_mask(n_x, n_pairs, n_real):
    """1.0 for the parameters stored as squares (sigma and lam), 0.0 for the others."""
    mask = np.zeros(n_x)
    mask[:n_pairs] = 1.0
    mask[2 * n_pairs:2 * n_pairs + n_real] = 1.0
    return mask


def physical(z, scale, mask):
    """Physical parameters ``x`` from scaled ones ``z``, and ``dx/dz``.

    ``x = scale * z^2`` where ``mask`` is 1 (sigma and lam, kept >= 0: the
    stability constraint), ``x = scale * z`` where it is 0.
    """
    return scale * (mask * z * z + (1 - mask) * z), scale * (2 * mask * z + (1 - mask))


class OutputError:
    """Residual vector ``r(z; p)`` and its Jacobian for one problem structure.

    Parameters
    ----------
    n_pairs, n_real : int
        Complex pole pairs and real poles.
    n_u : int
        Inputs (they share the poles).
    n_basis : int
        Numerator parameters per input (``n_poles``, plus one with a direct term).
    n_f : int
        Frequency points.

    Notes
    -----
    For a pair, ``T = (b + j a w) / D`` with ``D = omega^2 - w^2 + 2 j sigma w``:
    ``dT/da = j w / D``, ``dT/db = 1 / D``, ``dT/dsigma = -2 j w T / D`` and
    ``dT/domega = -2 omega T / D``; for a real pole ``T = c / (j w + lam)``:
    ``dT/dc = 1 / (j w + lam)``, ``dT/dlam = -T / (j w + lam)``.  The last
    evaluation is kept, since IPOPT asks for the residual, its gradient and
    the Gauss-Newton Hessian at the same point.
    """

    def __init__(self, n_pairs, n_real, n_u, n_basis, n_f):
        self.n_pairs, self.n_real, self.n_u, self.n_basis, self.n_f = \
            n_pairs, n_real, n_u, n_basis, n_f
        self.n_poles = 2 * n_pairs + n_real
        self.n_x = self.n_poles + n_u * n_basis
        self.n_p = self.n_x + (2 + 2 * n_u) * n_f
        self.mask = squared_mask(self.n_x, n_pairs, n_real)
        self._last = self._last_constraints = None

    def _unpack(self, p):
        n_x, n_f, n_u = self.n_x, self.n_f, self.n_u
        data = p[n_x:].reshape(2 + 2 * n_u, n_f)
        return p[:n_x], data[0], data[1], data[2:2 + n_u] + 1j * data[2 + n_u:]

    def evaluate(self, z, p, jacobian=True):
        """``(r, J)``: residuals (2 n_u n_f,) and ``dr/dz`` (2 n_u n_f, n_x) or None.

        Rows: real parts of every input, then imaginary parts.
        """
        last = self._last
        if last is not None and (last[3] is not None or not jacobian) \
                and np.array_equal(last[0], z) and np.array_equal(last[1], p):
            return last[2], last[3]
        scale, w, factor, wy = self._unpack(p)
        x, dxdz = physical(z, scale, self.mask)
        phi, terms = self._basis(x, w)
        theta = x[self.n_poles:].reshape(self.n_u, self.n_basis)
        err = wy - factor * (theta @ phi.T)
        r = np.concatenate([err.real.ravel(), err.imag.ravel()])
        jac = self._jacobian(theta, phi, terms, factor, dxdz) if jacobian else None
        self._last = (z.copy(), p.copy(), r, jac)
        return r, jac

    def _basis(self, x, w):
        """Basis (n_f, n_basis) at ``j w`` and the pieces the derivatives reuse."""
        n_pairs, n_poles = self.n_pairs, self.n_poles
        sigma, omega = x[:n_pairs], x[n_pairs:2 * n_pairs]
        s = 1j * w[:, None]
        inv_d = 1.0 / (omega * omega + s * s + 2 * sigma * s)              # 1 / D (n_f, n_pairs)
        inv_l = 1.0 / (s + x[2 * n_pairs:n_poles])                        # 1 / (j w + lam)
        cols = np.empty((self.n_f, self.n_basis), complex)
        cols[:, 0:2 * n_pairs:2] = s * inv_d
        cols[:, 1:2 * n_pairs:2] = inv_d
        cols[:, 2 * n_pairs:n_poles] = inv_l
        if self.n_basis > n_poles:
            cols[:, -1] = 1.0
        return cols, (s, omega, inv_d, inv_l)

    def _jacobian(self, theta, phi, terms, factor, dxdz):
        s, omega, inv_d, inv_l = terms
        n_pairs, n_poles, n_basis = self.n_pairs, self.n_poles, self.n_basis
        d = np.zeros((self.n_u, self.n_f, self.n_x), complex)
        for i, th in enumerate(theta):
            t_over_d = (th[1:2 * n_pairs:2] + s * th[0:2 * n_pairs:2]) * inv_d * inv_d
            d[i, :, :n_pairs] = -2 * s * t_over_d
            d[i, :, n_pairs:2 * n_pairs] = -2 * omega * t_over_d
            d[i, :, 2 * n_pairs:n_poles] = -th[2 * n_pairs:n_poles] * inv_l * inv_l
            d[i, :, n_poles + i * n_basis:n_poles + (i + 1) * n_basis] = phi
        d *= (-factor)[None, :, None] * dxdz[None, None, :]
        d = d.reshape(self.n_u * self.n_f, self.n_x)
        return np.vstack([d.real, d.imag])

    def pair_limits(self, z, p):
        """Logarithmic damping and low-root limits of every pair, and their Jacobian by ``z``.

        Rows ``ln(sigma_j / omega_j)`` (the damping ratio ``zeta_j``) and
        ``ln(omega_j^2 / (2 sigma_j))``, a lower bound of the smaller root of an
        overdamped section ``s^2 + 2 sigma s + omega^2`` (its roots multiply to
        ``omega^2`` and the larger one is below ``2 sigma``).  The bounded
        refinement of :mod:`avc.identify.refine` keeps the first above
        ``ln zeta_min`` and the second above the lowest pole magnitude.  The
        logarithms make the rows independent of the units; the variable bounds
        of that refinement keep ``sigma`` positive (``omega`` enters as ``|omega|``).
        """
        n_pairs = self.n_pairs
        q, z_om = z[:n_pairs], z[n_pairs:2 * n_pairs]
        scale = p[:self.n_x]
        log_sigma = np.log(scale[:n_pairs] * q * q)
        log_omega = np.log(np.abs(scale[n_pairs:2 * n_pairs] * z_om))
        rows = np.concatenate([log_sigma - log_omega, 2 * log_omega - log_sigma - np.log(2.0)])
        jac = np.zeros((2 * n_pairs, self.n_x))
        j = np.arange(n_pairs)
        jac[j, j], jac[j, n_pairs + j] = 2 / q, -1 / z_om
        jac[n_pairs + j, j], jac[n_pairs + j, n_pairs + j] = -2 / q, 2 / z_om
        return rows, jac

    def constraints(self, z, p, n_zeros):
        """Markov-parameter equalities ``C(x) theta_i = 0`` and their Jacobian by ``z``.

        Rows: every constraint of input 1, then of input 2, ...  The last
        evaluation is kept (IPOPT asks for ``g`` and its Jacobian at one point).
        """
        last, scale = self._last_constraints, p[:self.n_x]
        if last is not None and np.array_equal(last[0], z) and np.array_equal(last[1], scale):
            return last[2]
        n_pairs, n_poles = self.n_pairs, self.n_poles
        x, dxdz = physical(z, scale, self.mask)
        c, dc = markov_constraints(x[:n_pairs], x[n_pairs:2 * n_pairs], x[2 * n_pairs:n_poles],
                                   n_poles, n_zeros, self.n_basis > n_poles, derivatives=True)
        n_con = c.shape[0]
        theta = x[n_poles:].reshape(self.n_u, self.n_basis)
        jac = np.zeros((self.n_u * n_con, self.n_x))
        for i, th in enumerate(theta):
            rows = slice(i * n_con, (i + 1) * n_con)
            jac[rows, :n_poles] = np.einsum("mkq,k->mq", dc, th)
            jac[rows, n_poles + i * self.n_basis:n_poles + (i + 1) * self.n_basis] = c
        out = (theta @ c.T).ravel(), jac * dxdz
        self._last_constraints = (z.copy(), scale.copy(), out)
        return out
