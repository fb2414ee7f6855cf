"""Frequency response of sparse systems to ``control.FrequencyResponseData``.

Two methods, both using the system's own damping:

``exact``
    One sparse complex LU of ``-w^2 M + i w D + K`` per frequency (thesis eq. 2.72
    without condensing).  The matrix is scaled symmetrically by ``|diag K|^-1/2``
    (displacement and potential unknowns differ by ~20 orders of magnitude in
    stiffness; an unsymmetric pencil, e.g. a descriptor system's, is equilibrated by
    rows and columns instead); its fill-reducing ordering (minimum degree on A + A^T) is computed
    once, at the first frequency, and reused with diagonal pivots: scipy's SuperLU
    cannot reuse the symbolic factorisation itself, so each later frequency is
    factorised in the fixed order (the numeric factorisation, which dominates, is
    repeated).  A solve whose residual exceeds 1e-8 is redone with partial
    pivoting.  A low-rank damping term is added
    through the Woodbury identity.  Every solve is checked by its residual.
``fast``
    Modal superposition with residual flexibility and inertia of the truncated
    modes (:mod:`avc.systems.modal`).  Modes are kept up to ``cutoff`` times the
    highest frequency; the result checks itself against exact solves at ``check``
    frequencies (by default the top of the band and the point next to the highest
    resonance in the band) and adds modes until they agree within ``tol``.

References
----------
Thesis eqs. 2.66 and 2.69-2.72; Craig and Kurdila (2006), Sec. 11.4.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla

from avc.errors import ConvergenceError, InvalidRequestError, SingularMatrixError

METHODS = ("exact", "fast")


@dataclass
class FastCheck:
    """Self-check of the fast method: frequencies (rad/s), worst relative magnitude error,
    worst phase error (deg), number of modes used."""

    omega: np.ndarray
    magnitude_error: float
    phase_error_deg: float
    n_modes: int


def _is_symmetric(A) -> bool:
    scale = abs(A).max() if A.nnz else 0.0
    return scale == 0.0 or abs(A - A.T).max() <= 1e-12 * scale


def _second_order(sys):
    from avc.systems.descriptor import DescriptorSystem
    return sys.to_second_order() if isinstance(sys, DescriptorSystem) else sys


class SweepSolver:
    """Solves ``(s^2 M + s D + K + s U diag(z) U^T) X = B`` for many ``s``.

    The symmetric scaling and the fill-reducing ordering are computed once.
    """

    def __init__(self, sys):
        self.sys = sys
        diag = np.abs(sys.K.diagonal())
        ok = np.isfinite(diag) & (diag > 0)
        self.d = np.where(ok, 1.0 / np.sqrt(np.where(ok, diag, 1.0)), 1.0)
        self.symmetric = all(_is_symmetric(A) for A in (sys.K, sys.M, sys.D))
        self.iperm = None
        self.rhs = sys.B if sys.D_lowrank is None else np.hstack([sys.B, sys.D_lowrank[0]])

    def _factor(self, A, robust: bool):
        """A solve function for the scaled matrix A: diagonal pivots in the reused
        symmetric ordering, or (``robust``) partial pivoting with a fresh COLAMD ordering."""
        with warnings.catch_warnings():
            warnings.simplefilter("error", sla.MatrixRankWarning)
            try:
                if robust or not self.symmetric:
                    return sla.splu(A, permc_spec="COLAMD").solve
                opts = dict(diag_pivot_thresh=0.0, options={"SymmetricMode": True})
                if self.iperm is None:
                    lu = sla.splu(A, permc_spec="MMD_AT_PLUS_A", **opts)
                    self.iperm = np.argsort(lu.perm_c)
                    return lu.solve
                q = self.iperm
                lu = sla.splu(sp.csc_matrix(A[q][:, q]), permc_spec="NATURAL", **opts)
            except (RuntimeError, sla.MatrixRankWarning) as exc:
                raise SingularMatrixError(f"the dynamic matrix is singular ({exc})") from None

        def solve(y):
            x = np.empty_like(y)
            x[q] = lu.solve(y[q])
            return x
        return solve

    def _solve_once(self, s, robust):
        A = self.sys.dynamic_matrix(s)
        if self.symmetric:
            r = c = self.d
        else:               # row then column equilibration of the (unsymmetric) pencil
            r = 1.0 / np.maximum(abs(A).max(axis=1).toarray().ravel(), 1e-300)
            c = 1.0 / np.maximum(abs(sp.diags(r) @ A).max(axis=0).toarray().ravel(), 1e-300)
        A = sp.csc_matrix(sp.diags(r) @ A @ sp.diags(c))
        y = (r[:, None] * self.rhs).astype(complex)
        X = c[:, None] * self._factor(A, robust)(y)
        sys = self.sys
        if sys.D_lowrank is not None:
            m = sys.B.shape[1]
            U, z = sys.D_lowrank
            XB, XU = X[:, :m], X[:, m:]
            C = s * z
            small = np.eye(len(z)) + C[:, None] * (U.T @ XU)
            X = XB - XU @ np.linalg.solve(small, C[:, None] * (U.T @ XB))
        return X

    def _residual(self, s, X):
        sys = self.sys
        res = sys.dynamic_matrix(s) @ X - sys.B
        if sys.D_lowrank is not None:
            U, z = sys.D_lowrank
            res = res + s * (U * z) @ (U.T @ X)
        r = np.linalg.norm(self.d[:, None] * res) / (np.linalg.norm(self.d[:, None] * sys.B) + 1e-300)
        return r if np.all(np.isfinite(X)) else np.inf

    def solve(self, s: complex) -> np.ndarray:
        """X(s), checked by its (scaled) residual; diagonal pivoting falls back to partial pivoting."""
        X = self._solve_once(s, robust=False)
        r = self._residual(s, X)
        if r > 1e-8:
            X = self._solve_once(s, robust=True)
            r = self._residual(s, X)
        if r > 1e-6:
            raise SingularMatrixError(f"frequency-response solve at s = {s:.4g} is inaccurate "
                                      f"(relative residual {r:.1e})")
        return X

    def response(self, s: complex) -> np.ndarray:
        sys = self.sys
        X = self.solve(s)
        return sys.C_d @ X + s * (sys.C_v @ X) + sys.F


def exact_response(sys, omega, workers: int = 0, scheduler: str | None = None) -> np.ndarray:
    """Transfer matrix (p, m, len(omega)) by one sparse complex solve per frequency.

    With ``workers`` > 0 (or a dask ``scheduler`` address) the frequencies are split
    into chunks solved in parallel through :func:`avc.parallel.sweep`, each chunk with
    its own solver (ordering computed once per chunk).
    """
    omega = np.atleast_1d(np.asarray(omega, float))
    if workers or scheduler:
        from avc.parallel import sweep
        chunks = [c for c in np.array_split(omega, 4 * max(workers, 1)) if len(c)]
        parts = sweep(_exact_chunk, [(sys, c) for c in chunks], scheduler=scheduler, n_workers=workers or None,
                      desc="exact FRF")
        return np.concatenate(parts, axis=-1)
    solver = SweepSolver(_second_order(sys))
    return np.stack([solver.response(1j * w) for w in omega], axis=-1)


def _exact_chunk(item):
    sys, w = item
    return exact_response(sys, w)


def _errors(H, H_ref):
    mag = np.max(np.abs(np.abs(H) - np.abs(H_ref)) / np.abs(H_ref))
    ph = np.max(np.abs(np.degrees(np.angle(H / H_ref))))
    return float(mag), float(ph)


def check_frequencies(model, omega) -> np.ndarray:
    """Top of the band and the band point nearest 1 % above the highest in-band resonance."""
    w = np.sort(np.atleast_1d(omega))
    pts = [w[-1]]
    inband = model.omega[(model.omega >= w[0]) & (model.omega <= w[-1])]
    if len(inband):
        pts.append(w[np.argmin(np.abs(w - 1.01 * inband[-1]))])
    return np.unique(pts)


def fast_response(sys, omega, n_modes=None, cutoff: float = 3.0, check: bool = True, tol: float = 5e-3):
    """Modal response with residual terms; returns (H, model, FastCheck or None)."""
    sys = _second_order(sys)
    omega = np.atleast_1d(np.asarray(omega, float))
    n = min(n_modes or 20, len(sys.massive) - 1)
    n_max = min(len(sys.massive) - 1, 8 * n)
    for _attempt in range(6):
        model = sys.modal(n)
        if n_modes is None and model.omega[-1] < cutoff * omega.max() and n < n_max:
            n = min(2 * n, n_max)
            continue
        H = model.response(omega)
        if not check:
            return H, model, None
        wc = check_frequencies(model, omega)
        mag, ph = _errors(model.response(wc), exact_response(sys, wc))
        result = FastCheck(wc, mag, ph, n)
        if (mag <= tol and ph <= np.degrees(tol)) or n >= n_max:
            break
        n = min(2 * n, n_max)
    else:
        raise ConvergenceError(f"modal frequency response does not reach {tol:.1e} with {n} modes")
    if mag > tol or ph > np.degrees(tol):
        raise ConvergenceError(f"modal frequency response differs from the exact one by {mag:.1e} "
                               f"(magnitude) with all {n} modes")
    return H, model, result


def frequency_response(sys, omega, method: str = "exact", **kw):
    """``control.FrequencyResponseData`` of ``sys`` at ``omega`` (rad/s).

    Parameters
    ----------
    sys : SecondOrderSystem or DescriptorSystem
    omega : array of rad/s
    method : ``"exact"`` or ``"fast"``
    **kw : for ``fast``: ``n_modes``, ``cutoff``, ``check``, ``tol`` (see :func:`fast_response`);
        for ``exact``: ``workers``, ``scheduler`` (see :func:`exact_response`).

    Returns
    -------
    control.FrequencyResponseData
        With the fast method, its attribute ``check`` holds the :class:`FastCheck`.
    """
    import control
    omega = np.atleast_1d(np.asarray(omega, float))
    if method not in METHODS:
        raise InvalidRequestError(f"method {method!r}: expected one of {', '.join(METHODS)}", key="method")
    if np.any(omega < 0) or np.any(np.diff(omega) <= 0):
        raise InvalidRequestError("frequencies must be non-negative and strictly increasing")
    check = None
    if method == "exact":
        unknown = set(kw) - {"workers", "scheduler"}
        if unknown:
            raise InvalidRequestError(f"the exact method takes workers and scheduler only ({', '.join(unknown)})")
        H = exact_response(sys, omega, **kw)
    else:
        H, _model, check = fast_response(sys, omega, **kw)
    frd = control.frd(H, omega, inputs=sys.inputs, outputs=sys.outputs)
    frd.check = check
    return frd
