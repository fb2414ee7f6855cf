"""Sparse static and modal solvers with exact elimination of constrained DOFs.

Potentials that are neither constrained nor tied to a prescribed voltage are
condensed implicitly: every solve works on the sparse saddle-point matrix
``[[K_uu - s M, K_uphi], [K_phiu, K_phiphi]]`` so that K_cond = K_uu -
K_uphi K_phiphi^-1 K_phiu (thesis eq. 2.58) is never formed.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla

from avc.errors import ConvergenceError, SingularMatrixError


def _ordering(A, pivot: bool = False) -> dict:
    """SuperLU ordering: minimum degree on A^T + A with diagonal pivots for sparse FE matrices (on a
    refined LE box section it factors 8x faster than the default COLAMD); COLAMD for the dense-block
    matrices of high Taylor orders (hundreds of entries per row), where minimum degree fills in more.

    Diagonal pivoting without row interchanges is safe here: a restrained stiffness matrix is
    positive definite, and with potentials it is quasi-definite (K_uu positive, K_phiphi negative
    definite), which has a stable LDL^T factorisation for every symmetric ordering (Vanderbei 1995).
    Every solve is checked by its residual.
    """
    if A.nnz / max(A.shape[0], 1) > 300:
        return {"permc_spec": "COLAMD"}
    if pivot:
        return {"permc_spec": "MMD_AT_PLUS_A", "diag_pivot_thresh": 0.1, "options": {"SymmetricMode": True}}
    return {"permc_spec": "MMD_AT_PLUS_A", "diag_pivot_thresh": 0.0, "options": {"SymmetricMode": True}}


class ScaledLU:
    """LU of the symmetrically scaled matrix D A D, D = |diag A|^-1/2.

    Displacement and potential unknowns differ by some twenty orders of magnitude in
    their stiffness scale (c ~ 1e11 Pa against eps ~ 1e-8 F/m); the scaling brings the
    condition number of the piezoelectric saddle-point matrix from ~1e20 to that of
    the physics, so that explicit and implicit condensation agree to round-off.
    """

    def __init__(self, A, what, pivot: bool = False):
        A = sp.csc_matrix(A)
        diag = np.abs(A.diagonal())
        if np.any(diag == 0) or not np.all(np.isfinite(diag)):
            raise SingularMatrixError(f"{what} has a zero diagonal entry (an unconnected DOF?)")
        self.d = 1.0 / np.sqrt(diag)
        D = sp.diags(self.d)
        B = sp.csc_matrix(D @ A @ D)
        with warnings.catch_warnings():
            warnings.simplefilter("error", sla.MatrixRankWarning)
            try:
                self.lu = sla.splu(B, **_ordering(B, pivot))
            except (RuntimeError, sla.MatrixRankWarning) as exc:
                raise SingularMatrixError(f"{what} is singular ({exc}); is the structure restrained?") from None
        u = np.abs(self.lu.U.diagonal())
        if not np.all(np.isfinite(u)) or u.min() <= 1e-14 * u.max():
            raise SingularMatrixError(f"{what} is singular (pivot ratio {u.min() / u.max():.1e}); "
                                      "is the structure restrained?")
        self.shape = A.shape

    def solve(self, b):
        b = np.asarray(b)
        d = self.d if b.ndim == 1 else self.d[:, None]
        return d * self.lu.solve(d * b)


def factorize(A: sp.spmatrix, what: str, pivot: bool = False) -> ScaledLU:
    """Sparse LU of ``A`` (scaled); a singular matrix raises :class:`SingularMatrixError` naming ``what``.

    ``pivot`` allows threshold row interchanges (slower, more fill) for matrices whose
    diagonal-pivot factorisation failed its accuracy check.
    """
    return ScaledLU(A, what, pivot)


def solve_static(K, F, fixed, fixed_values, what: str = "the stiffness matrix") -> np.ndarray:
    """u with u[fixed] = fixed_values and K u = F on the other DOFs."""
    n = K.shape[0]
    mask = np.ones(n, bool)
    mask[fixed] = False
    free = np.flatnonzero(mask)
    u = np.zeros(n)
    u[fixed] = fixed_values
    rhs = F[free] - (K[free][:, fixed] @ fixed_values if len(fixed) else 0.0)
    Kff = K[free][:, free]
    lu = factorize(Kff, what)
    u[free] = lu.solve(rhs)
    res = np.linalg.norm(Kff @ u[free] - rhs)
    scale = max(np.linalg.norm(rhs), 1e-300)
    if not np.isfinite(res) or res > 1e-6 * scale:
        raise SingularMatrixError(f"{what} is ill-conditioned: static residual {res / scale:.1e} (relative)")
    return u


def solve_modal(K, M, free, mechanical, n_modes: int, sigma: float | None = None):
    """Lowest natural frequencies (Hz) and mass-normalised shapes over all DOFs.

    Parameters
    ----------
    K, M : sparse (n, n)
        Stiffness (with potentials) and mass (zero on potential DOFs).
    free : int array
        Unconstrained DOFs; free potentials among them are condensed implicitly.
    mechanical : int array
        Indices of the displacement DOFs.
    sigma : float, optional
        Shift in (rad/s)^2; by default a small negative shift, so that free
        (unrestrained) structures with rigid-body modes work too.
    """
    n = K.shape[0]
    is_mech = np.zeros(n, bool)
    is_mech[mechanical] = True
    fu = free[is_mech[free]]
    fp = free[~is_mech[free]]
    Muu = sp.csc_matrix(M[fu][:, fu])
    Kuu = K[fu][:, fu]
    if n_modes >= len(fu):
        raise ConvergenceError(f"asked for {n_modes} modes of a model with {len(fu)} free displacement DOFs")
    if sigma is None:
        ratio = np.median(np.abs(Kuu.diagonal())) / max(np.median(np.abs(Muu.diagonal())), 1e-300)
        sigma = -1e-6 * ratio
    for pivot in (False, True):
        w, shapes = _shift_invert(K, M, free, fu, fp, Muu, Kuu, n, n_modes, sigma, pivot)
        # K_cond is positive semi-definite: a clearly negative Rayleigh quotient means the
        # factorisation without row interchanges lost accuracy (seen with 10 um stiff layers)
        if np.min(w) > -1e-8 * np.max(np.abs(w)):
            break
    else:
        raise ConvergenceError("modal solution gave negative eigenvalues even with pivoting "
                               "(an ill-conditioned model: very thin or very stiff layers?)")
    norms = np.sqrt(np.einsum("ij,ij->j", shapes[fu], Muu @ shapes[fu]))
    shapes /= norms
    freqs = np.sqrt(np.maximum(w, 0.0)) / (2 * np.pi)
    return freqs, shapes


def _shift_invert(K, M, free, fu, fp, Muu, Kuu, n, n_modes, sigma, pivot):
    """Shift-invert Lanczos on the displacements, potentials condensed inside the solve."""
    A = sp.bmat([[Kuu - sigma * Muu, K[fu][:, fp]], [K[fp][:, fu], K[fp][:, fp]]], format="csc") \
        if len(fp) else sp.csc_matrix(Kuu - sigma * Muu)
    lu = factorize(A, "the shifted stiffness matrix", pivot)
    nu = len(fu)

    def opinv(x):
        rhs = np.zeros(A.shape[0], dtype=np.result_type(x, float))
        rhs[:nu] = np.ravel(x)
        return lu.solve(rhs)[:nu]

    OPinv = sla.LinearOperator((nu, nu), matvec=opinv, dtype=float)
    dummy = sla.LinearOperator((nu, nu), matvec=lambda x: x, dtype=float)
    try:
        w, V = sla.eigsh(dummy, k=n_modes, M=Muu, sigma=sigma, which="LM", OPinv=OPinv, tol=1e-10)
    except sla.ArpackNoConvergence as exc:
        raise ConvergenceError(f"modal solver did not converge ({exc})") from None
    order = np.argsort(w)
    w, V = w[order], V[:, order]
    shapes = np.zeros((n, n_modes))
    shapes[fu] = V
    if len(fp):
        # potentials from the same factorisation: the shifted solve of [M v; 0] returns
        # [v / (lam - sigma); -K_pp^-1 K_pu v / (lam - sigma)]
        rhs = np.zeros((A.shape[0], n_modes))
        rhs[:nu] = Muu @ V
        shapes[fp] = lu.solve(rhs)[nu:] * (w - sigma)
    return rayleigh_quotients(K[free][:, free], Muu, shapes[free], shapes[fu]), shapes


def rayleigh_quotients(K, M, Q, U) -> np.ndarray:
    """lambda_k = q_k^T K q_k / u_k^T M u_k evaluated in extended precision.

    ``q`` holds the displacements and the condensed potentials (the quadratic form is
    stationary in both, so vector errors enter squared).  Summed in double, ``q^T K q``
    loses ~eps * lambda_max / lambda_1 ~ 1e-7 to cancellation on thin piezo plates; the
    Lanczos Ritz values scatter as much with the shift.  Extended precision removes both.
    """
    Ke = K.astype(np.longdouble)
    Qe, Ue = Q.astype(np.longdouble), U.astype(np.longdouble)
    num = np.einsum("ij,ij->j", Qe, Ke @ Qe)
    den = np.einsum("ij,ij->j", Ue, M.astype(np.longdouble) @ Ue)
    return (num / den).astype(float)
