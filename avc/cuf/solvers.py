"""Sparse static and modal solvers with exact elimination of constrained DOFs.

Potentials that are neither constrained nor tied to a prescribed voltage are
condensed implicitly: every solve works on the sparse saddle-point matrix
``[[K_uu - s M, K_uphi], [K_phiu, K_phiphi]]`` so that K_cond = K_uu -
K_uphi K_phiphi^-1 K_phiu (thesis eq. 2.58) is never formed.
"""

from __future__ import annotations

import os
import warnings

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla

from avc.errors import ConvergenceError, InvalidRequestError, SingularMatrixError
from avc.threads import limited, single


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


#: Environment variable choosing the sparse solver: ``auto`` (PARDISO when MKL is installed, for
#: symmetric matrices), ``superlu`` or ``pardiso``.
SOLVER_ENV = "AVC_SOLVER"
SOLVERS = ("auto", "superlu", "pardiso")


def pardiso_available() -> bool:
    """Whether MKL PARDISO can be loaded (``pip install avc[mkl]``)."""
    try:
        import avc.cuf.pardiso  # noqa: F401
    except (ImportError, OSError):
        return False
    return True


def solver_name(requested: str | None = None, symmetric: bool = True) -> str:
    """The sparse solver to use: ``requested``, else ``AVC_SOLVER``, else ``auto``.

    ``auto`` takes PARDISO (symmetric indefinite LDL^T) for symmetric matrices when MKL is
    installed and SuperLU otherwise; unsymmetric matrices always go to SuperLU.
    """
    name = (requested or os.environ.get(SOLVER_ENV) or "auto").strip().lower()
    if name not in SOLVERS:
        raise InvalidRequestError(f"unknown sparse solver {name!r}; expected one of {', '.join(SOLVERS)}",
                                  key=SOLVER_ENV if requested is None else "solver")
    if not symmetric:
        return "superlu"
    if name == "auto":
        return "pardiso" if pardiso_available() else "superlu"
    if name == "pardiso" and not pardiso_available():
        raise InvalidRequestError("the PARDISO solver needs MKL: pip install avc[mkl]",
                                  key=SOLVER_ENV if requested is None else "solver")
    return name


def _is_symmetric(A) -> bool:
    scale = abs(A).max() if A.nnz else 0.0
    return scale == 0.0 or abs(A - A.T).max() <= 1e-13 * scale


class ScaledFactor:
    """Factorisation of the symmetrically scaled matrix D A D, D = |diag A|^-1/2, with a residual check.

    Displacement and potential unknowns differ by some twenty orders of magnitude in
    their stiffness scale (c ~ 1e11 Pa against eps ~ 1e-8 F/m); the scaling brings the
    condition number of the piezoelectric saddle-point matrix from ~1e20 to that of
    the physics, so that explicit and implicit condensation agree to round-off.

    Residual policy: the scaled residual ``|D (b - A x)| / |D b|`` is computed for the first
    three solves and then for every 32nd (one sparse product); a residual above ``1e-8`` is
    refined (up to three steps, each one solve) and from then on every solve is checked; one that
    stays above ``1e-6`` raises :class:`SingularMatrixError` (the limits of the frequency-response
    solves; a backward-stable solve of the scaled piezoelectric matrices, condition ~1e9, leaves
    residuals of 1e-10 to 1e-9).  A stable factorisation of a fixed
    matrix has a fixed backward error, so the sampled checks bound every solve; no solver runs
    automatic refinement of its own.

    Subclasses provide ``_factor(B)`` and ``_solve(y)`` for the scaled matrix ``B``.
    """

    backend = ""
    complex = False
    TOL, FAIL, FIRST, EVERY = 1e-8, 1e-6, 3, 32

    def __init__(self, A, what, pivot: bool = False):
        A = sp.csc_matrix(A)
        diag = np.abs(A.diagonal())
        if np.any(diag == 0) or not np.all(np.isfinite(diag)):
            raise SingularMatrixError(f"{what} has a zero diagonal entry (an unconnected DOF?)")
        self.A, self.what, self.pivot, self.shape = sp.csr_matrix(A), what, pivot, A.shape
        self.d = 1.0 / np.sqrt(diag)
        D = sp.diags(self.d)
        self._count, self._always = 0, False
        with limited():
            self._factor(sp.csc_matrix(D @ A @ D))

    def _raw(self, b):
        d = self.d if b.ndim == 1 else self.d[:, None]
        if np.iscomplexobj(b) and not self.complex:
            return d * (self._solve_real(d * b.real) + 1j * self._solve_real(d * b.imag))
        return d * self._solve_real(d * b)

    def _residual(self, b, x) -> float:
        d = self.d if b.ndim == 1 else self.d[:, None]
        den = np.linalg.norm(d * b)
        if den == 0:
            return 0.0
        r = np.linalg.norm(d * (b - self.A @ x)) / den
        return r if np.isfinite(r) else np.inf

    def solve(self, b):
        """``A^-1 b`` (vector or matrix of right-hand sides), residual-checked as described above."""
        b = np.asarray(b)
        with limited():
            x = self._raw(b)
            self._count += 1
            if self._always or self._count <= self.FIRST or self._count % self.EVERY == 0:
                x = self._refine(b, x)
        return x

    def solve_accurate(self, b, steps: int = 2):
        """``A^-1 b`` refined with residuals in extended precision: the forward error becomes that
        of the data rather than condition number x eps (thin piezo plates reach ~1e9).  For the few
        solves of a static analysis; a sparse product in long double costs some ten double ones."""
        b = np.asarray(b)
        x = self.solve(b)
        if np.iscomplexobj(b):
            return x
        A_ext, b_ext = self._extended(), b.astype(np.longdouble)
        with limited():
            for _ in range(steps):
                x = x + self._raw((b_ext - A_ext @ x.astype(np.longdouble)).astype(float))
        return x

    def _extended(self):
        if getattr(self, "_A_ext", None) is None:
            self._A_ext = self.A.astype(np.longdouble)
        return self._A_ext

    def _refine(self, b, x):
        r = self._residual(b, x)
        steps = 0
        while r > self.TOL and steps < 3:
            self._always = True
            x = x + self._raw(b - self.A @ x)
            r, steps = self._residual(b, x), steps + 1
        if r > self.FAIL:
            raise SingularMatrixError(f"{self.what} is ill-conditioned: relative residual {r:.1e} after "
                                      f"{steps} refinement steps ({self.backend})")
        return x


class ScaledLU(ScaledFactor):
    """SuperLU of the scaled matrix: minimum degree on A^T + A with diagonal pivots (see :func:`_ordering`)."""

    backend = "superlu"

    def _factor(self, B):
        with warnings.catch_warnings():
            warnings.simplefilter("error", sla.MatrixRankWarning)
            try:
                self.lu = sla.splu(B, **_ordering(B, self.pivot))
            except (RuntimeError, sla.MatrixRankWarning) as exc:
                raise SingularMatrixError(f"{self.what} is singular ({exc}); is the structure restrained?") from None
        u = np.abs(self.lu.U.diagonal())
        _check_pivots(u, self.what)

    def _solve_real(self, y):
        return self.lu.solve(y)


class ScaledLDL(ScaledFactor):
    """MKL PARDISO LDL^T (symmetric indefinite, Bunch-Kaufman) of the scaled matrix (:mod:`avc.cuf.pardiso`).

    Perturbed pivots (PARDISO's replacement of a tiny pivot by 1e-8) make the factorisation
    inexact; then every solve is checked and refined.
    """

    backend = "pardiso"

    def _factor(self, B):
        from avc.cuf.pardiso import PardisoLDL
        self.lu = PardisoLDL(B, self.what)
        if self.lu.perturbed_pivots:        # a zero pivot was replaced: singular, or checked from now on
            _check_pivots(np.abs(self.lu.diagonal()), self.what)
            self._always = True

    def _solve_real(self, y):
        return self.lu.solve(y)


def _check_pivots(u, what):
    if not np.all(np.isfinite(u)) or u.min() <= 1e-14 * u.max():
        raise SingularMatrixError(f"{what} is singular (pivot ratio {u.min() / u.max():.1e}); "
                                  "is the structure restrained?")


def factorize(A: sp.spmatrix, what: str, pivot: bool = False, solver: str | None = None) -> ScaledFactor:
    """Sparse factorisation of ``A`` (scaled); a singular matrix raises :class:`SingularMatrixError` naming ``what``.

    ``solver``: see :func:`solver_name` (PARDISO for symmetric matrices when MKL is installed,
    else SuperLU).  ``pivot`` allows threshold row interchanges in SuperLU (slower, more fill) for
    matrices whose diagonal-pivot factorisation failed its accuracy check; it selects SuperLU.
    """
    A = sp.csc_matrix(A)
    name = "superlu" if pivot else solver_name(solver, _is_symmetric(A))
    return (ScaledLDL if name == "pardiso" else ScaledLU)(A, what, pivot)


@single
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
    u[free] = lu.solve_accurate(rhs)
    res = np.linalg.norm(Kff @ u[free] - rhs)
    scale = max(np.linalg.norm(rhs), 1e-300)
    if not np.isfinite(res) or res > 1e-6 * scale:
        raise SingularMatrixError(f"{what} is ill-conditioned: static residual {res / scale:.1e} (relative)")
    return u


@single
def solve_modal(K, M, free, mechanical, n_modes: int, sigma: float | None = None, factor=None):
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
    factor : ScaledFactor, optional
        A factorisation of ``K[free][:, free]`` (a restrained structure): used as the shift-invert
        operator with ``sigma = 0``, so that a caller that needs ``K^-1`` anyway factorises once.

    Progress (:class:`avc.progress.Counter`, shown inside a call that shows progress): the
    factorisation, then the Lanczos iterations counted by their shifted solves.
    """
    from avc.progress import Counter
    with Counter("modal solve", unit="solve") as count:
        return _solve_modal(K, M, free, mechanical, n_modes, sigma, factor, count)


def _solve_modal(K, M, free, mechanical, n_modes, sigma, factor, count):
    n = K.shape[0]
    is_mech = np.zeros(n, bool)
    is_mech[mechanical] = True
    fu = free[is_mech[free]]
    fp = free[~is_mech[free]]
    Muu = sp.csc_matrix(M[fu][:, fu])
    Kuu = K[fu][:, fu]
    if n_modes >= len(fu):
        raise ConvergenceError(f"asked for {n_modes} modes of a model with {len(fu)} free displacement DOFs")
    shifted = sigma
    if sigma is None:
        ratio = np.median(np.abs(Kuu.diagonal())) / max(np.median(np.abs(Muu.diagonal())), 1e-300)
        shifted = -1e-6 * ratio
    for pivot in (False, True):
        given = factor if (factor is not None and sigma is None and not pivot) else None
        w, shapes = _shift_invert(K, M, free, fu, fp, Muu, Kuu, n, n_modes, 0.0 if given else shifted,
                                  pivot, given, count)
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


def _shift_invert(K, M, free, fu, fp, Muu, Kuu, n, n_modes, sigma, pivot, factor, count):
    """Shift-invert Lanczos on the displacements, potentials condensed inside the solve (``count``:
    a :class:`avc.progress.Counter` of the solves)."""
    nu = len(fu)
    if factor is None:
        count.note(f"factorising, {nu + len(fp)} unknowns" + (" with pivoting" if pivot else ""))
        A = sp.bmat([[Kuu - sigma * Muu, K[fu][:, fp]], [K[fp][:, fu], K[fp][:, fp]]], format="csc") \
            if len(fp) else sp.csc_matrix(Kuu - sigma * Muu)
        lu = factorize(A, "the shifted stiffness matrix", pivot)
        iu, ip = np.arange(nu), np.arange(nu, A.shape[0])
    else:                                   # K[free][:, free] in the order of ``free``
        lu = factor
        where = np.empty(n, int)
        where[free] = np.arange(len(free))
        iu, ip = where[fu], where[fp]
    size = nu + len(fp)

    def opinv(x):
        count.add()
        rhs = np.zeros(size, dtype=np.result_type(x, float))
        rhs[iu] = np.ravel(x)
        return lu.solve(rhs)[iu]

    OPinv = sla.LinearOperator((nu, nu), matvec=opinv, dtype=float)
    dummy = sla.LinearOperator((nu, nu), matvec=lambda x: x, dtype=float)
    try:
        # a fixed start vector: the same model gives the same modes to the last digit in every run
        v0 = np.random.default_rng(20261217).uniform(0.5, 1.5, nu)
        count.note(f"Lanczos, {n_modes} modes")
        w, V = sla.eigsh(dummy, k=n_modes, M=Muu, sigma=sigma, which="LM", OPinv=OPinv, tol=1e-10, v0=v0)
    except sla.ArpackNoConvergence as exc:
        raise ConvergenceError(f"modal solver did not converge ({exc})") from None
    order = np.argsort(w)
    w, V = w[order], V[:, order]
    shapes = np.zeros((n, n_modes))
    shapes[fu] = V
    if len(fp):
        # potentials from the same factorisation: the shifted solve of [M v; 0] returns
        # [v / (lam - sigma); -K_pp^-1 K_pu v / (lam - sigma)]
        rhs = np.zeros((size, n_modes))
        rhs[iu] = Muu @ V
        shapes[fp] = lu.solve(rhs)[ip] * (w - sigma)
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
