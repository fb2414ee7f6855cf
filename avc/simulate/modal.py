"""Modal reduction with static correction, and exact (ZOH) discretisation.

For ``M x'' + D x' + K x = B w``, ``y = C x`` (algebraic unknowns allowed: zero
rows of ``M``), the lowest ``r`` modes ``K phi = omega^2 M phi`` (shift-invert
Lanczos, algebraic unknowns condensed inside the solve) give

    q'' + Phi^T D Phi q' + Omega^2 q = Phi^T B w,
    y = C Phi q + D_s w,   D_s = C K^-1 B - C Phi Omega^-2 Phi^T B,

where the feedthrough ``D_s`` is the static correction: the quasi-static
response of the truncated modes, so that the reduced model is exact at zero
frequency.  For a piezo model ``Phi`` carries the potentials of each mode
(``G_sen phi_u``, eq. 2.59) and ``Phi^T B`` is the modal force of the actuator
voltage with the potentials condensed (eq. 3.1).

References
----------
.. [1] Thesis, Section 2.1.3.1 (eqs. 2.9-2.10), Section 2.2.9 (modal
   superposition), eqs. 2.58-2.59 (condensation).
.. [2] R. R. Craig, A. J. Kurdila, Fundamentals of Structural Dynamics, 2nd
   ed., 2006, Section 14.4 (mode-acceleration / static correction).
.. [3] C. F. Van Loan, "Computing integrals involving the matrix
   exponential", IEEE Trans. Autom. Control 23 (1978) 395-404 (ZOH).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from avc.cuf.solvers import factorize, solve_modal
from avc.errors import InvalidRequestError


def zoh(A, B, ts):
    """Exact ZOH discretisation ``(Ad, Bd)`` from the exponential of ``[[A, B], [0, 0]] ts``."""
    from scipy.linalg import expm
    n, m = A.shape[0], B.shape[1]
    aug = np.zeros((n + m, n + m))
    aug[:n, :n], aug[:n, n:] = A, B
    E = expm(aug * ts)
    return E[:n, :n], E[:n, n:]


@dataclass
class ModalModel:
    """Second-order modal model ``q'' + Z q' + Omega^2 q = Bm w``, ``y = Cm q + Ds w``."""

    omega: np.ndarray
    damping: np.ndarray
    Bm: np.ndarray
    Cm: np.ndarray
    Ds: np.ndarray
    shapes: np.ndarray | None = None    # (n, r) mass-normalised mode shapes, when reduced from matrices

    @property
    def n_modes(self) -> int:
        return self.omega.size

    def state_matrices(self):
        """Continuous ``(A, B, C, D)`` with states ``[q, q']`` (eqs. 2.9-2.10)."""
        r = self.n_modes
        A = np.block([[np.zeros((r, r)), np.eye(r)], [-np.diag(self.omega ** 2), -self.damping]])
        B = np.vstack([np.zeros_like(self.Bm), self.Bm])
        C = np.hstack([self.Cm, np.zeros_like(self.Cm)])
        return A, B, C, self.Ds.copy()

    def statespace(self):
        """The continuous model as a ``control.StateSpace``."""
        import control
        return control.StateSpace(*self.state_matrices())

    def second_order(self):
        """Sparse ``(M, D, K, B, C)`` of the modal equations for the HHT-alpha integrator.

        The feedthrough ``Ds`` becomes one algebraic unknown per output (``s = Ds w``, a
        zero row of ``M`` and ``D``), so that ``y = Cm q + s``.
        """
        r, p = self.n_modes, self.Cm.shape[0]
        zero = sp.csr_matrix((p, p))
        M = sp.block_diag([sp.identity(r), zero], format="csr")
        D = sp.block_diag([sp.csr_matrix(self.damping), zero], format="csr")
        K = sp.block_diag([sp.diags(self.omega ** 2), sp.identity(p)], format="csr")
        B = np.vstack([self.Bm, self.Ds])
        C = np.hstack([self.Cm, np.eye(p)])
        return M, D, K, B, C


def modal_reduction(M, D, K, B, C, n_modes: int, static_correction: bool = True) -> ModalModel:
    """Reduce ``M x'' + D x' + K x = B w``, ``y = C x`` to its lowest ``n_modes`` modes.

    Parameters
    ----------
    M, D, K : sparse (n, n)
        Zero rows of ``M`` mark algebraic unknowns (condensed inside the eigensolver).
    B : array or sparse (n, m)
    C : array or sparse (p, n)
    n_modes : int
    static_correction : bool
        Add the feedthrough of the truncated modes' static response.

    Returns
    -------
    ModalModel
    """
    K = sp.csr_matrix(K)
    M = sp.csr_matrix(M)
    n = K.shape[0]
    if not 0 < n_modes:
        raise InvalidRequestError(f"the number of modes must be positive, got {n_modes}", key="n_modes")
    B = B.toarray() if sp.issparse(B) else np.asarray(B, float).reshape(n, -1)
    C = sp.csr_matrix(C)
    mech = np.flatnonzero(np.diff(M.indptr) > 0)
    freqs, Phi = solve_modal(K, M, np.arange(n), mech, n_modes)
    omega = 2 * np.pi * freqs
    Bm = Phi.T @ B
    Cm = np.asarray(C @ Phi)
    Z = Phi.T @ (sp.csr_matrix(D) @ Phi)
    Ds = np.zeros((C.shape[0], B.shape[1]))
    if static_correction:
        static = factorize(K, "the stiffness matrix").solve(B)
        Ds = np.asarray(C @ static) - Cm @ (Bm / omega[:, None] ** 2)
    return ModalModel(omega, Z, Bm, Cm, Ds, Phi)
