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


def _ordering(A) -> dict:
    """SuperLU ordering: minimum degree on A^T + A for sparse FE matrices (on a refined LE box
    section it factors 8x faster than the default COLAMD); COLAMD for the dense-block matrices of
    high Taylor orders (hundreds of entries per row), where minimum degree fills in more."""
    if A.nnz / max(A.shape[0], 1) > 300:
        return {"permc_spec": "COLAMD"}
    return {"permc_spec": "MMD_AT_PLUS_A", "options": {"SymmetricMode": True}}


def factorize(A: sp.spmatrix, what: str):
    """Sparse LU of ``A``; a singular matrix raises :class:`SingularMatrixError` naming ``what``."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", sla.MatrixRankWarning)
        try:
            lu = sla.splu(sp.csc_matrix(A), **_ordering(A))
        except (RuntimeError, sla.MatrixRankWarning) as exc:
            raise SingularMatrixError(f"{what} is singular ({exc}); is the structure restrained?") from None
    if not np.all(np.isfinite(lu.U.diagonal())) or np.min(np.abs(lu.U.diagonal())) == 0:
        raise SingularMatrixError(f"{what} is singular; is the structure restrained?")
    return lu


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
    # shift-invert operator on the displacement DOFs, potentials condensed inside the solve
    A = sp.bmat([[Kuu - sigma * Muu, K[fu][:, fp]], [K[fp][:, fu], K[fp][:, fp]]], format="csc") \
        if len(fp) else sp.csc_matrix(Kuu - sigma * Muu)
    lu = factorize(A, "the shifted stiffness matrix")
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
        lu_pp = factorize(K[fp][:, fp], "the potential block K_phiphi")
        shapes[fp] = -lu_pp.solve(np.asarray(K[fp][:, fu] @ V))
    norms = np.sqrt(np.einsum("ij,ij->j", V, Muu @ V))
    shapes /= norms
    freqs = np.sqrt(np.maximum(w, 0.0)) / (2 * np.pi)
    return freqs, shapes
