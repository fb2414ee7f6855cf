"""Modal models of second-order systems: truncation, residual correction, fast FRF.

With the mass-normalised modes ``Phi`` of ``K phi = omega^2 M phi`` (algebraic
unknowns condensed inside the shift-invert solve, thesis eq. 2.58), the system
becomes ``eta'' + D_m eta' + Omega^2 eta = Phi^T B u`` with the modal damping
matrix ``D_m = Phi^T D Phi`` (diagonal only for a damping proportional to M and to
the condensed stiffness).  The truncated modes ``t`` enter quasi-statically through the residual
flexibility ``R = K^-1 - Phi Omega^-2 Phi^T`` (one factorisation of K):

    Phi_t eta_t ~ Q_0 - i w W eta + w^2 K^-1 M Q_0 - i w R D Q_0,
    Q_0 = R B,  W = R D Phi,

and, put back into the kept modes' equations,

    (Omega^2 - w^2 + i w D_m + w^2 Phi^T D W) eta = Phi^T B - i w Phi^T D Q_0.

``W`` and ``Phi^T D W`` vanish for damping proportional to M and K (the ``K_cond``
reading of :mod:`avc.systems.damping`); for ``alpha M + beta K_uu`` they carry the
coupling of the kept modes to the truncated ones through the damping.  The error
left is of relative order ``(w/w_t)^4``, ``(w/w_t)^2 zeta_t`` and ``zeta_t^2`` for
each truncated mode's contribution, which
:func:`avc.systems.frequency.frequency_response` checks against exact solves.

References
----------
Thesis eqs. 2.7 (free vibration), 2.60-2.61 (Rayleigh damping), 2.72;
Craig and Kurdila, *Fundamentals of Structural Dynamics* (2006), Sec. 11.4
(mode-acceleration and residual flexibility).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from avc.cuf.solvers import factorize, solve_modal
from avc.errors import InvalidRequestError
from avc.threads import single


@dataclass
class ModalModel:
    """A modal model: frequencies, shapes, modal damping and residual terms.

    ``omega`` in rad/s; ``Phi`` (n, k) mass-normalised over all unknowns (algebraic
    ones included); ``D_m = Phi^T D Phi`` (k, k); ``B_m = Phi^T B``; ``S = Phi^T D W``
    and ``B_c = Phi^T D Q_0`` the damping coupling to the truncated modes; ``C_d``,
    ``C_v`` the output matrices, ``Phi``, ``W`` and the residual vectors ``Q0``,
    ``Q1 = K^-1 M Q0``, ``QD = R D Q0`` are kept through them (``*_d``, ``*_v``).
    """

    omega: np.ndarray
    Phi: np.ndarray
    D_m: np.ndarray
    B_m: np.ndarray
    S: np.ndarray
    B_c: np.ndarray
    out: dict
    F: np.ndarray
    inputs: list
    outputs: list
    vectors: dict | None = field(default=None, repr=False)
    stiffness: object = field(default=None, repr=False)

    @property
    def frequencies_hz(self) -> np.ndarray:
        return self.omega / (2 * np.pi)

    @property
    def zeta(self) -> np.ndarray:
        """Modal damping ratios from the diagonal of D_m."""
        return np.diag(self.D_m) / (2 * self.omega)

    def response(self, w: np.ndarray, residual: bool = True) -> np.ndarray:
        """Transfer matrix (p, m, len(w)) at the angular frequencies ``w`` (rad/s).

        ``residual=False``: plain modal superposition of the kept modes.
        """
        w = np.atleast_1d(np.asarray(w, float))
        k = len(self.omega)
        iw = 1j * w[:, None, None]
        w2 = (w ** 2)[:, None, None]
        Z = np.diag(self.omega ** 2)[None] - w2 * np.eye(k)[None] + iw * self.D_m[None]
        Bw = np.broadcast_to(self.B_m, (len(w),) + self.B_m.shape)
        o = self.out
        if residual:
            Z = Z + w2 * self.S[None]
            Bw = Bw - iw * self.B_c[None]
        eta = np.linalg.solve(Z, Bw)
        H = self.F[None] + np.zeros((len(w),) + self.F.shape, complex)
        for part, factor in (("d", 1.0), ("v", iw)):
            Cq = o[f"Phi_{part}"][None] - (iw * o[f"W_{part}"][None] if residual else 0.0)
            H = H + factor * (Cq @ eta)
            if residual:
                H = H + factor * (o[f"Q0_{part}"][None] + w2 * o[f"Q1_{part}"][None] - iw * o[f"QD_{part}"][None])
        return np.moveaxis(H, 0, -1)

    def state(self, w: float) -> np.ndarray:
        """The modal approximation of the full state ``X(i w)`` (n, m), residual terms included:
        ``Phi eta + Q_0 + w^2 K^-1 M Q_0 - i w (W eta + R D Q_0)`` (see the module docstring)."""
        v = self.vectors
        k = len(self.omega)
        Z = np.diag(self.omega ** 2) - w * w * np.eye(k) + 1j * w * self.D_m + w * w * self.S
        eta = np.linalg.solve(Z, self.B_m - 1j * w * self.B_c)
        return v["Phi"] @ eta + v["Q0"] + w * w * v["Q1"] - 1j * w * (v["W"] @ eta + v["QD"])

    def approximate_inverse(self, w: float):
        """``r -> (Phi Z^-1 Phi^T + K^-1 - Phi Omega^-2 Phi^T) r``, ``Z = Omega^2 - w^2 + i w D_m``: the
        dynamic stiffness inverted on the kept modes and statically on the others (one solve with
        the stiffness factorisation already made); a preconditioner for ``(K - w^2 M + i w D)^-1``."""
        Phi, lu = self.vectors["Phi"], self.stiffness
        k = len(self.omega)
        Zinv = np.linalg.inv(np.diag(self.omega ** 2) - w * w * np.eye(k) + 1j * w * self.D_m)
        static = np.diag(1.0 / self.omega ** 2)

        def apply(r):
            pr = Phi.T @ r
            return lu.solve(r) + Phi @ ((Zinv - static) @ pr)
        return apply

    def to_statespace(self, static_correction: bool = True):
        """``control.StateSpace`` with states [eta, eta'] (2k states).

        With ``static_correction`` the truncated modes' static contribution to the
        displacement outputs (``C_d Q_0``) becomes the feedthrough, so that the
        reduced model is exact at s = 0.
        """
        import control
        k = len(self.omega)
        A = np.block([[np.zeros((k, k)), np.eye(k)], [-np.diag(self.omega ** 2), -self.D_m]])
        B = np.vstack([np.zeros_like(self.B_m), self.B_m])
        C = np.hstack([self.out["Phi_d"], self.out["Phi_v"]])
        D = self.F + (self.out["Q0_d"] if static_correction else 0.0)
        return control.ss(A, B, C, D, inputs=self.inputs, outputs=self.outputs)


def _apply_D(sys, X):
    DX = sys.D @ X
    if sys.D_lowrank is not None:
        U, z = sys.D_lowrank
        DX = DX + (U * z) @ (U.T @ X)
    return DX


@single
def modal_model(sys, n_modes: int, sigma: float | None = None) -> ModalModel:
    """Solve the lowest ``n_modes`` modes of a SecondOrderSystem and project it on them."""
    massive = sys.massive
    if n_modes < 1 or n_modes >= len(massive):
        raise InvalidRequestError(f"n_modes = {n_modes}: expected 1 to {len(massive) - 1} for this model")
    lu = factorize(sys.K, "the stiffness matrix")
    freqs, Phi = solve_modal(sys.K, sys.M, np.arange(sys.n), massive, n_modes, sigma, factor=lu)
    omega = 2 * np.pi * freqs
    DPhi = _apply_D(sys, Phi)
    D_m = Phi.T @ DPhi
    D_m = (D_m + D_m.T) / 2
    B_m = Phi.T @ sys.B

    def residual(V):                      # R V = K^-1 V - Phi Omega^-2 Phi^T V
        return lu.solve(V) - Phi @ ((Phi.T @ V) / omega[:, None] ** 2)

    Q0 = residual(sys.B)
    W = residual(DPhi)
    DQ0 = _apply_D(sys, Q0)
    vecs = dict(Phi=Phi, W=W, Q0=Q0, Q1=lu.solve(sys.M @ Q0), QD=residual(DQ0))
    out = {f"{name}_{part}": C @ V for name, V in vecs.items() for part, C in (("d", sys.C_d), ("v", sys.C_v))}
    return ModalModel(omega, Phi, D_m, B_m, DPhi.T @ W, Phi.T @ DQ0, out, sys.F, sys.inputs, sys.outputs,
                      vecs, lu)
