"""Modal models of second-order systems: truncation, residual correction, fast FRF.

With the mass-normalised modes ``Phi`` of ``K phi = omega^2 M phi`` (algebraic
unknowns condensed inside the shift-invert solve, thesis eq. 2.58), the system
becomes ``eta'' + D_m eta' + Omega^2 eta = Phi^T B u`` with the modal damping
matrix ``D_m = Phi^T D Phi`` (diagonal only for a damping proportional to M and to
the condensed stiffness).  The truncated modes enter through the residual terms

    R_0 = K^-1 B - Phi Omega^-2 Phi^T B,
    R_1 = K^-1 M K^-1 B - Phi Omega^-4 Phi^T B,

so that ``q(i w) ~ Phi (Omega^2 - w^2 + i w D_m)^-1 Phi^T B + R_0 + w^2 R_1``: the
first two terms of the expansion of each truncated mode ``1/(w_t^2 - w^2)`` in
powers of ``(w/w_t)^2``.  The error of a truncated mode's term is then of relative
order ``(w/w_t)^4`` (and of its damping), which
:func:`avc.systems.frequency.frequency_response` checks against exact solves.

References
----------
Thesis eqs. 2.7 (free vibration), 2.60-2.61 (Rayleigh damping), 2.72;
Craig and Kurdila, *Fundamentals of Structural Dynamics* (2006), Sec. 11.4
(mode-acceleration and residual flexibility).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from avc.cuf.solvers import factorize, solve_modal
from avc.errors import InvalidRequestError


@dataclass
class ModalModel:
    """A modal model: frequencies, shapes, modal damping and residual terms.

    ``omega`` in rad/s; ``Phi`` (n, k) mass-normalised over all unknowns (algebraic
    ones included); ``D_m`` (k, k); ``B_m = Phi^T B``; ``C_d_m``, ``C_v_m`` the
    output matrices on the modes; ``R0``, ``R1`` the residual terms on the outputs
    (displacement part, velocity part) as (p, m) arrays.
    """

    omega: np.ndarray
    Phi: np.ndarray
    D_m: np.ndarray
    B_m: np.ndarray
    C_d_m: np.ndarray
    C_v_m: np.ndarray
    R0_d: np.ndarray
    R0_v: np.ndarray
    R1_d: np.ndarray
    R1_v: np.ndarray
    F: np.ndarray
    inputs: list
    outputs: list

    @property
    def frequencies_hz(self) -> np.ndarray:
        return self.omega / (2 * np.pi)

    @property
    def zeta(self) -> np.ndarray:
        """Modal damping ratios from the diagonal of D_m."""
        return np.diag(self.D_m) / (2 * self.omega)

    def response(self, w: np.ndarray, residual: bool = True) -> np.ndarray:
        """Transfer matrix (p, m, len(w)) at the angular frequencies ``w`` (rad/s)."""
        w = np.atleast_1d(np.asarray(w, float))
        k = len(self.omega)
        Z = (np.diag(self.omega ** 2)[None] - (w ** 2)[:, None, None] * np.eye(k)[None]
             + 1j * w[:, None, None] * self.D_m[None])
        eta = np.linalg.solve(Z, np.broadcast_to(self.B_m, (len(w),) + self.B_m.shape))
        iw = 1j * w[:, None, None]
        H = np.einsum("pk,wkm->wpm", self.C_d_m, eta) + iw * np.einsum("pk,wkm->wpm", self.C_v_m, eta)
        H = H + self.F[None]
        if residual:
            w2 = (w ** 2)[:, None, None]
            H = H + (self.R0_d[None] + w2 * self.R1_d[None]) + iw * (self.R0_v[None] + w2 * self.R1_v[None])
        return np.moveaxis(H, 0, -1)

    def to_statespace(self, static_correction: bool = True):
        """``control.StateSpace`` with states [eta, eta'] (2k states).

        With ``static_correction`` the truncated modes' static contribution to the
        displacement outputs (``R_0``) becomes the feedthrough, so that the reduced
        model is exact at s = 0.
        """
        import control
        k = len(self.omega)
        A = np.block([[np.zeros((k, k)), np.eye(k)], [-np.diag(self.omega ** 2), -self.D_m]])
        B = np.vstack([np.zeros_like(self.B_m), self.B_m])
        C = np.hstack([self.C_d_m, self.C_v_m])
        D = self.F + (self.R0_d if static_correction else 0.0)
        return control.ss(A, B, C, D, inputs=self.inputs, outputs=self.outputs)


def modal_model(sys, n_modes: int, sigma: float | None = None) -> ModalModel:
    """Solve the lowest ``n_modes`` modes of a SecondOrderSystem and project it on them."""
    massive = sys.massive
    if n_modes < 1 or n_modes >= len(massive):
        raise InvalidRequestError(f"n_modes = {n_modes}: expected 1 to {len(massive) - 1} for this model")
    freqs, Phi = solve_modal(sys.K, sys.M, np.arange(sys.n), massive, n_modes, sigma)
    omega = 2 * np.pi * freqs
    D_m = Phi.T @ (sys.D @ Phi)
    if sys.D_lowrank is not None:
        U, z = sys.D_lowrank
        UP = U.T @ Phi
        D_m = D_m + (UP.T * z) @ UP
    D_m = (D_m + D_m.T) / 2
    B_m = Phi.T @ sys.B
    lu = factorize(sys.K, "the stiffness matrix")
    X0 = lu.solve(sys.B)
    X1 = lu.solve(sys.M @ X0)
    Q0 = X0 - Phi @ (B_m / omega[:, None] ** 2)
    Q1 = X1 - Phi @ (B_m / omega[:, None] ** 4)
    return ModalModel(omega, Phi, D_m, B_m, sys.C_d @ Phi, sys.C_v @ Phi,
                      sys.C_d @ Q0, sys.C_v @ Q0, sys.C_d @ Q1, sys.C_v @ Q1, sys.F,
                      sys.inputs, sys.outputs)
