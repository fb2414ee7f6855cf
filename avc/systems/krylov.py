"""Second-order Krylov (moment-matching) reduction, beside the modal one.

The reduced model is the Galerkin projection of ``M q'' + D q' + K q = B u`` on a basis ``V`` of the
block Krylov spaces ``span{(K - s_j M)^-1 B, ((K - s_j M)^-1 M) (K - s_j M)^-1 B, ...}`` at real
expansion points ``s_j = w_j^2``.  The algebraic unknowns (the free potentials, without mass) are
condensed exactly: each basis vector keeps its differential part ``u`` (orthonormalised) and takes
the potentials that make its potential rows of ``K q`` vanish, ``p = -K_aa^-1 K_ad u``; the part of
the potentials driven by the inputs directly, ``K_aa^-1 B_a u``, becomes feedthrough.  Then

    M_r = U^T M U,  D_r = U^T D U,  K_r = U^T K_cond U,  B_r = U^T (B_d - K_da K_aa^-1 B_a),

with ``K_cond = K_dd - K_da K_aa^-1 K_ad`` (thesis eq. 2.58): symmetric positive definite for a
restrained structure, so the reduced model is stable.  With one point at 0 the static response
lies in the space and is exact, and the first moments about s = 0 are matched (Bai and Su, 2005);
more points move the accuracy up the band.  One factorisation per point and one solve per vector,
against the modal model's shift-invert Lanczos and residual solves.

References
----------
Thesis eq. 2.58 (condensation); Z. Bai and Y. Su, "Dimension reduction of large-scale second-order
dynamical systems via a second-order Arnoldi method", SIAM J. Sci. Comput. 26 (2005) 1692-1709;
A. C. Antoulas, *Approximation of Large-Scale Dynamical Systems* (SIAM, 2005), Ch. 11.
"""

from __future__ import annotations

import numpy as np

from avc.cuf.solvers import factorize
from avc.errors import InvalidRequestError
from avc.threads import single


def _orthonormalise(V, X, tol=1e-10):
    """Columns of X made orthonormal against V and each other (twice-iterated Gram-Schmidt);
    columns that vanish (dependent directions) are dropped."""
    out = []
    for x in X.T:
        norm0 = np.linalg.norm(x)
        for _ in range(2):
            if V.shape[1]:
                x = x - V @ (V.T @ x)
            for y in out:
                x = x - y * (y @ x)
        if np.linalg.norm(x) > tol * max(norm0, 1e-300):
            out.append(x / np.linalg.norm(x))
    return np.column_stack(out) if out else np.zeros((X.shape[0], 0))


@single
def krylov_basis(sys, n_vectors: int, points_hz=(0.0,)) -> np.ndarray:
    """Orthonormal differential parts (n_d, r <= n_vectors) of the block Krylov spaces at the
    expansion points (Hz), the vectors shared out over the points in turn."""
    if n_vectors < sys.B.shape[1]:
        raise InvalidRequestError(f"a Krylov model needs at least {sys.B.shape[1]} vectors (one per input)",
                                  key="n_vectors")
    points = [float(f) for f in np.atleast_1d(points_hz)]
    if not points or any(not np.isfinite(f) or f < 0 for f in points):
        raise InvalidRequestError(f"expansion points must be finite and >= 0 Hz, got {points}", key="points")
    d = sys.massive
    factors = [factorize(sys.K - (2 * np.pi * f) ** 2 * sys.M if f else sys.K,
                         f"the shifted stiffness matrix at {f:g} Hz") for f in points]
    Md = sys.M[d][:, d]
    U = np.zeros((len(d), 0))
    blocks = [f.solve(sys.B)[d] for f in factors]
    while U.shape[1] < n_vectors:
        grown = False
        for j, f in enumerate(factors):
            W = _orthonormalise(U, blocks[j])[:, :n_vectors - U.shape[1]]
            if W.shape[1]:
                U = np.hstack([U, W])
                rhs = np.zeros((sys.n, W.shape[1]))
                rhs[d] = Md @ W
                blocks[j] = f.solve(rhs)[d]
                grown = True
        if not grown:
            break                   # the Krylov spaces are exhausted (a small model)
    return U


@single
def krylov_model(sys, n_vectors: int, points_hz=(0.0,)):
    """The projected second-order system (dense, ``r`` unknowns, all with mass): see the module
    docstring.

    Returns
    -------
    avc.systems.SecondOrderSystem
    """
    import scipy.sparse as sp

    from avc.systems.second_order import SecondOrderSystem
    if sys.D_lowrank is not None:
        raise InvalidRequestError("the Krylov reduction takes sparse damping only (no modal low-rank term)",
                                  key="damping")
    d, a = sys.massive, sys.algebraic
    U = krylov_basis(sys, n_vectors, points_hz)
    V = np.zeros((sys.n, U.shape[1]))
    V[d] = U
    F, B = sys.F.copy(), sys.B.copy()
    if a.size:
        Kaa = factorize(sys.K[a][:, a], "the algebraic block of K")
        V[a] = -Kaa.solve(sys.K[a][:, d] @ U)
        part = np.zeros((sys.n, B.shape[1]))
        part[a] = Kaa.solve(sys.B[a])                 # potentials driven by the inputs directly
        F = F + sys.C_d @ part
        B = B - sys.K @ part                          # the rest of the load, on the differential rows
    if sys.D[a].nnz or sys.M[a].nnz:
        raise InvalidRequestError("the algebraic unknowns must carry neither mass nor damping", key="damping")

    def project(A):
        P = V.T @ (A @ V)
        return sp.csr_matrix((P + P.T) / 2)
    return SecondOrderSystem(project(sys.M), project(sys.D), project(sys.K), V.T @ B,
                             C_d=sys.C_d @ V, C_v=sys.C_v @ V, F=F, inputs=sys.inputs,
                             outputs=sys.outputs, damping_name=sys.damping_name)
