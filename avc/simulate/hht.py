"""HHT-alpha (and Newmark) time integration of sparse second-order systems.

``M x'' + D x' + K x = f(t)`` with sparse ``M``, ``D``, ``K``.  Unknowns whose
rows of ``M`` and ``D`` are zero (the electric potentials of a piezo model kept
uncondensed) are algebraic: their equations ``K_a x = f_a`` are constraints that
hold at every step, and their velocities and accelerations are not used.

The step is eq. 2.11 with the Newmark relations 2.12-2.13 solved for the
displacement increment, which is eq. 2.14 multiplied by ``1 / (beta h^2)``: the
step matrix ``K_eff = M / (beta h^2) + (1 - alpha) gamma / (beta h) D +
(1 - alpha) K`` (``M_1 / (beta h^2)`` of eq. 2.15) is factorised once and
reused for every step.  With ``beta = (1 + alpha)^2 / 4`` and ``gamma = 1/2 +
alpha`` the method is second-order accurate and unconditionally stable for
``alpha`` in ``[0, 1/3]`` [2]; ``alpha = 0`` is the trapezoidal Newmark method.
Section 2.1.3.2 prints ``beta = (1 - alpha)^2 / 4``: Hilber's value with the sign
of ``alpha`` flipped only in ``beta`` (the thesis weights the old step by
``alpha``, Hilber by ``-alpha``).  That choice is available as
``convention="printed"``; it is conditionally stable for ``alpha > 0``.

References
----------
.. [1] Thesis, Section 2.1.3.2, eqs. 2.11-2.15.
.. [2] H. M. Hilber, T. J. R. Hughes, R. L. Taylor, "Improved numerical
   dissipation for time integration algorithms in structural dynamics",
   Earthquake Eng. Struct. Dyn. 5 (1977) 283-292.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from avc.cuf.solvers import factorize
from avc.errors import InvalidRequestError
from avc.threads import limited, single


def hht_parameters(alpha: float, convention: str = "hilber") -> tuple[float, float]:
    """Newmark ``(beta, gamma)`` of HHT-alpha.

    ``"hilber"``: ``((1 + alpha)^2 / 4, 1/2 + alpha)``, the values of Hilber et al. (their
    ``alpha`` is minus the thesis's), unconditionally stable for ``alpha`` in ``[0, 1/3]``.
    ``"printed"``: ``((1 - alpha)^2 / 4, 1/2 + alpha)`` as printed in Section 2.1.3.2; for
    ``alpha > 0`` it breaks Newmark's condition ``2 beta >= gamma`` and is only
    conditionally stable (it grows for ``omega h`` above a few units).
    """
    if not 0.0 <= alpha <= 1.0 / 3.0 + 1e-15:
        raise InvalidRequestError(f"HHT alpha must lie in [0, 1/3], got {alpha!r}", key="alpha")
    if convention not in ("hilber", "printed"):
        raise InvalidRequestError(f"unknown HHT convention {convention!r}; expected 'hilber' or 'printed'",
                                  key="convention")
    sign = 1.0 if convention == "hilber" else -1.0
    return (1.0 + sign * alpha) ** 2 / 4.0, 0.5 + alpha


@dataclass
class HHTState:
    """Displacements, velocities and accelerations at one instant."""

    x: np.ndarray
    v: np.ndarray
    a: np.ndarray


def _zero_rows(A) -> np.ndarray:
    return np.diff(sp.csr_matrix(A).indptr) == 0


def _restrict(A, keep):
    """``A`` with the rows and columns outside ``keep`` zeroed."""
    P = sp.diags(keep.astype(float))
    return sp.csr_matrix(P @ A @ P)


class HHTIntegrator:
    """Constant-step HHT-alpha over sparse ``M``, ``D``, ``K`` (one factorisation).

    Parameters
    ----------
    M, D, K : sparse (n, n)
        Mass, damping and stiffness; rows (and columns) of ``M`` and ``D`` that are
        zero mark algebraic unknowns.  ``D`` may be a tuple ``(alpha_M, beta_K)``:
        Rayleigh damping ``alpha_M M + beta_K K_dd`` on the differential unknowns
        (eq. 2.60), applied with one sparse product fewer per step.
    h : float
        Time step (s).
    alpha : float
        HHT parameter in ``[0, 1/3]``; 0 is Newmark's trapezoidal rule.
    convention : {"hilber", "printed"}
        ``beta`` of :func:`hht_parameters`.

    References
    ----------
    Thesis eqs. 2.11-2.15.
    """

    def __init__(self, M, D, K, h: float, alpha: float = 0.0, convention: str = "hilber"):
        if not (np.isfinite(h) and h > 0):
            raise InvalidRequestError(f"the time step must be positive, got {h!r}", key="dt")
        self.M, self.K = sp.csr_matrix(M, dtype=float), sp.csr_matrix(K, dtype=float)
        n = self.K.shape[0]
        self.rayleigh = tuple(float(c) for c in D) if isinstance(D, tuple) else None
        if self.rayleigh is not None:
            D = self.rayleigh[0] * self.M + self.rayleigh[1] * _restrict(self.K, ~_zero_rows(self.M))
        self.D = sp.csr_matrix(D, dtype=float)
        if self.M.shape != (n, n) or self.D.shape != (n, n):
            raise InvalidRequestError("M, D and K must be square matrices of the same size")
        self.h, self.alpha = float(h), float(alpha)
        self.beta, self.gamma = hht_parameters(alpha, convention)
        self.algebraic = _zero_rows(self.M) & _zero_rows(self.D)
        alg = np.flatnonzero(self.algebraic)
        if alg.size and (abs(self.M[:, alg]).sum() > 0 or abs(self.D[:, alg]).sum() > 0):
            raise InvalidRequestError("algebraic unknowns (zero rows of M and D) must also have zero "
                                      "columns in M and D")
        self.differential = np.flatnonzero(~self.algebraic)
        self._K_alg = self.K[alg]
        b, g, a = self.beta, self.gamma, self.alpha
        self.c_m = (1.0 / (b * h), 1.0 / (2 * b) - 1.0)              # M (c v + c' a)
        self.c_d = ((1 - a) * (1 - g / b) + a, (1 - a) * h * (1 - g / (2 * b)))  # D (c v + c' a)
        K_eff = self.M / (b * h * h) + (1 - a) * g / (b * h) * self.D + (1 - a) * self.K
        self.lu = factorize(K_eff, "the HHT-alpha step matrix")

    @property
    def n(self) -> int:
        return self.K.shape[0]

    def consistent(self, x0, v0, f0) -> HHTState:
        """State at t0: algebraic unknowns from their constraints, accelerations from eq. 2.14.

        ``x0`` and ``v0`` give the differential unknowns (their algebraic entries are
        replaced); ``f0`` is the load at t0.
        """
        x = np.array(np.broadcast_to(np.asarray(x0, float), (self.n,)))
        v = np.array(np.broadcast_to(np.asarray(v0, float), (self.n,)))
        f0 = np.asarray(f0, float)
        d, al = self.differential, np.flatnonzero(self.algebraic)
        if al.size:
            Kaa = self.K[al][:, al]
            x[al] = factorize(Kaa, "the algebraic block of K").solve(f0[al] - self.K[al][:, d] @ x[d])
            v[al] = 0.0
        # M may be singular (massless displacement DOFs, e.g. under reduced integration): the start
        # acceleration comes from eq. 2.14 with the step matrix, a0 = M_1^-1 (f0 - D v0 - K x0), whose
        # O(h) error enters the displacements at O(h^3) once
        a = self.lu.solve(f0 - self.K @ x - self.D @ v) / (self.beta * self.h ** 2)
        a[al] = 0.0
        return HHTState(x, v, a)

    def acceleration_jump(self, B) -> np.ndarray:
        """``M_1^-1 B`` (eq. 2.15): the change of acceleration for a unit jump of each load column.

        A load held over each step (ZOH) jumps at the step boundaries; adding
        ``M_1^-1 (f_new - f_old)`` to the acceleration there (as ``M^-1`` would do
        exactly, with an ``O(h)`` relative error that enters the displacements at
        ``O(h^3)``) keeps the method second order for piecewise-constant loads.
        """
        B = B.toarray() if sp.issparse(B) else np.asarray(B, float).reshape(self.n, -1)
        J = self.lu.solve(B) / (self.beta * self.h ** 2)
        J[self.algebraic] = 0.0
        return J

    def step(self, s: HHTState, f_new, f_old=None) -> HHTState:
        """Advance ``s`` by one step in place.

        ``f_new`` and ``f_old`` are the loads at the end and the start of the step
        (eq. 2.11); ``f_old=None`` takes ``f_new`` for both (a load held over the step).
        """
        with limited():
            return self._step(s, f_new, f_old)

    def _step(self, s, f_new, f_old):
        a_, h = self.alpha, self.h
        f = f_new if f_old is None or a_ == 0 else (1 - a_) * f_new + a_ * f_old
        w = self.c_d[0] * s.v + self.c_d[1] * s.a
        if self.rayleigh is None:
            rhs = f - self.K @ s.x + self.M @ (self.c_m[0] * s.v + self.c_m[1] * s.a) - self.D @ w
        else:
            # D w = a_M M w + b_K K_dd w, with K_dd w = K w less its algebraic rows (w is zero there):
            # two large products instead of three
            am, bk = self.rayleigh
            rhs = f - self.K @ (s.x + bk * w) + self.M @ (self.c_m[0] * s.v + self.c_m[1] * s.a - am * w)
            rhs[self.algebraic] += bk * (self._K_alg @ w)
        dx = self.lu.solve(rhs)
        b, g = self.beta, self.gamma
        a_next = dx / (b * h * h) - s.v / (b * h) - (1 / (2 * b) - 1) * s.a
        s.v += h * ((1 - g) * s.a + g * a_next)
        s.a = a_next
        s.x += dx
        if self.algebraic.any():
            s.v[self.algebraic] = 0.0
            s.a[self.algebraic] = 0.0
        return s


@single
def integrate(M, D, K, h, loads, x0=0.0, v0=0.0, alpha=0.0, outputs=None, convention="hilber"):
    """HHT-alpha response to point-sampled loads.

    Parameters
    ----------
    loads : array (n_steps + 1, n)
        Load at every instant ``t_k = k h``.
    outputs : sparse or array (p, n), optional
        Rows returned at every instant; default all states.

    Returns
    -------
    array (n_steps + 1, p)
    """
    loads = np.asarray(loads, float)
    hht = HHTIntegrator(M, D, K, h, alpha, convention)
    C = sp.identity(hht.n, format="csr") if outputs is None else sp.csr_matrix(outputs)
    s = hht.consistent(x0, v0, loads[0])
    out = np.empty((loads.shape[0], C.shape[0]))
    out[0] = C @ s.x
    for k in range(1, loads.shape[0]):
        hht.step(s, loads[k], loads[k - 1])
        out[k] = C @ s.x
    return out
