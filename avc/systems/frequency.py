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
from avc.threads import single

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


class _Pattern:
    """The upper triangle (with its diagonal) of the pattern of ``|K| + |M| + |D|``, scaled, and the
    values of each matrix on it: ``A(s)`` is then ``s^2 m + s d + k`` on a fixed pattern."""

    def __init__(self, sys, scale):
        from avc.cuf.pardiso import upper_with_diagonal
        S = sp.diags(scale)
        parts = [sp.csr_matrix(S @ X @ S) for X in (sys.M, sys.D, sys.K)]
        self.U = upper_with_diagonal(abs(parts[0]) + abs(parts[1]) + abs(parts[2]))
        n = self.U.shape[0]
        rows = np.repeat(np.arange(n), np.diff(self.U.indptr))
        key = rows.astype(np.int64) * n + self.U.indices
        self.values = []
        for X in parts:
            X = sp.triu(X, format="coo")
            v = np.zeros(self.U.nnz)
            np.add.at(v, np.searchsorted(key, X.row.astype(np.int64) * n + X.col), X.data)
            self.values.append(v)

    def matrix(self, s) -> sp.csr_matrix:
        m, d, k = self.values
        return sp.csr_matrix((s * s * m + s * d + k, self.U.indices, self.U.indptr), shape=self.U.shape)


class SweepSolver:
    """Solves ``(s^2 M + s D + K + s U diag(z) U^T) X = B`` for many ``s``.

    The symmetric scaling is computed once.  With PARDISO (:func:`avc.cuf.solvers.solver_name`;
    symmetric systems), the complex symmetric matrix is analysed once and only its numerical
    factorisation is repeated at each ``s`` (the pattern is fixed); with SuperLU, the fill-reducing
    ordering of the first ``s`` is reused.  A solve whose residual exceeds 1e-8 is redone by
    SuperLU with partial pivoting.
    """

    def __init__(self, sys, solver: str | None = None):
        from avc.cuf.solvers import solver_name
        self.sys = sys
        diag = np.abs(sys.K.diagonal())
        ok = np.isfinite(diag) & (diag > 0)
        self.d = np.where(ok, 1.0 / np.sqrt(np.where(ok, diag, 1.0)), 1.0)
        self.symmetric = all(_is_symmetric(A) for A in (sys.K, sys.M, sys.D))
        self.backend = solver_name(solver, self.symmetric)
        self.iperm = None
        self._pattern = self._ldl = None
        self.rhs = sys.B if sys.D_lowrank is None else np.hstack([sys.B, sys.D_lowrank[0]])

    def _pardiso(self, s):
        from avc.cuf.pardiso import COMPLEX_SYMMETRIC, PardisoLDL
        if self._pattern is None:
            self._pattern = _Pattern(self.sys, self.d)
        A = self._pattern.matrix(complex(s))
        if self._ldl is None:
            self._ldl = PardisoLDL(A, "the dynamic matrix", COMPLEX_SYMMETRIC)
        else:
            self._ldl.refactor_data(A.data)
        return self._ldl.solve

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
        if self.backend == "pardiso" and not robust:
            r = c = self.d
            solve = self._pardiso(s)
        else:
            A = self.sys.dynamic_matrix(s)
            if self.symmetric:
                r = c = self.d
            else:               # row then column equilibration of the (unsymmetric) pencil
                r = 1.0 / np.maximum(abs(A).max(axis=1).toarray().ravel(), 1e-300)
                c = 1.0 / np.maximum(abs(sp.diags(r) @ A).max(axis=0).toarray().ravel(), 1e-300)
            solve = self._factor(sp.csc_matrix(sp.diags(r) @ A @ sp.diags(c)), robust)
        y = (r[:, None] * self.rhs).astype(complex)
        X = c[:, None] * solve(y)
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


@single
def exact_response(sys, omega, workers: int = 0, scheduler: str | None = None, progress=None) -> np.ndarray:
    """Transfer matrix (p, m, len(omega)) by one sparse complex solve per frequency.

    With ``workers`` > 0 (or a dask ``scheduler`` address) the frequencies are split
    into chunks solved in parallel through :func:`avc.parallel.sweep`, each chunk with
    its own solver (ordering computed once per chunk).  ``progress``: a bar over the
    frequencies (or chunks) on stderr, by the rule of :mod:`avc.progress`.
    """
    from avc.progress import bar, resolve
    omega = np.atleast_1d(np.asarray(omega, float))
    if workers or scheduler:
        from avc.parallel import sweep
        chunks = [c for c in np.array_split(omega, 4 * max(workers, 1)) if len(c)]
        parts = sweep(_exact_chunk, [(sys, c) for c in chunks], scheduler=scheduler, n_workers=workers or None,
                      desc="exact FRF", progress=resolve(progress))
        return np.concatenate(parts, axis=-1)
    solver = SweepSolver(_second_order(sys))
    points = bar(omega, desc="exact FRF", unit="freq", progress=progress, leave=False)
    return np.stack([solver.response(1j * w) for w in points], axis=-1)


def _exact_chunk(item):
    sys, w = item
    return exact_response(sys, w, progress=False)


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


#: Relative scaled residual that makes a refined solve of the check "exact".
REFINE_TOL = 1e-10


def _gmres(A, F, b, x0, tol=REFINE_TOL, maxiter=40):
    """Right-preconditioned GMRES for one right-hand side from ``x0``: (x, relative residual)."""
    bnorm = np.linalg.norm(b)
    r0 = b - A(x0)
    beta = np.linalg.norm(r0)
    if bnorm == 0 or beta <= tol * bnorm:
        return x0, beta / max(bnorm, 1e-300)
    V = np.zeros((maxiter + 1, b.size), complex)
    H = np.zeros((maxiter + 1, maxiter), complex)
    Z = []
    V[0] = r0 / beta
    for j in range(maxiter):
        Z.append(F(V[j]))
        w = A(Z[j])
        for i in range(j + 1):                      # modified Gram-Schmidt
            H[i, j] = np.vdot(V[i], w)
            w = w - H[i, j] * V[i]
        H[j + 1, j] = np.linalg.norm(w)
        e1 = np.zeros(j + 2, complex)
        e1[0] = beta
        y = np.linalg.lstsq(H[:j + 2, :j + 1], e1, rcond=None)[0]
        if np.linalg.norm(e1 - H[:j + 2, :j + 1] @ y) <= tol * bnorm or H[j + 1, j] == 0:
            break
        V[j + 1] = w / H[j + 1, j]
    x = x0 + np.column_stack(Z) @ y
    return x, np.linalg.norm(b - A(x)) / bnorm


def refined_state(sys, model, w: float):
    """``X(i w)`` of ``sys`` by GMRES in the scaled unknowns, started from the modal approximation
    (:meth:`ModalModel.state`) and preconditioned by the modal dynamic-stiffness inverse
    (:meth:`ModalModel.approximate_inverse`, one solve with the stiffness factorisation of the modal
    solve): no new factorisation.  Returns ``(X, worst relative residual)``."""
    s = 1j * w
    d = np.abs(sys.K.diagonal())
    d = np.where(d > 0, 1.0 / np.sqrt(np.where(d > 0, d, 1.0)), 1.0)
    Amat = sys.dynamic_matrix(s)
    lowrank = sys.D_lowrank

    def A(y):                                   # D A D y
        x = d * y
        out = Amat @ x
        if lowrank is not None:
            U, z = lowrank
            out = out + s * (U * z) @ (U.T @ x)
        return d * out

    Finv = model.approximate_inverse(w)

    def F(y):                                   # ~ (D A D)^-1 y = D^-1 A^-1 D^-1 y
        return Finv(y / d) / d

    X0 = model.state(w)
    cols, worst = [], 0.0
    for j in range(sys.B.shape[1]):
        y, res = _gmres(A, F, d * sys.B[:, j], X0[:, j] / d)
        cols.append(d * y)
        worst = max(worst, res)
    return np.column_stack(cols), worst


def _check_reference(sys, model, wc, how):
    """Exact responses at the check frequencies: refined from the modal solution (``"refine"``;
    a point whose GMRES does not reach :data:`REFINE_TOL` is solved directly) or direct solves."""
    if how == "exact":
        return exact_response(sys, wc)
    out = []
    for w in wc:
        X, res = refined_state(sys, model, w)
        if res > REFINE_TOL:
            out.append(exact_response(sys, [w])[..., 0])
            continue
        out.append(sys.C_d @ X + 1j * w * (sys.C_v @ X) + sys.F)
    return np.stack(out, axis=-1)


CHECKS = (True, False, "refine", "exact")


@single
def fast_response(sys, omega, n_modes=None, cutoff: float = 3.0, check=True, tol: float = 5e-3):
    """Modal response with residual terms; returns (H, model, FastCheck or None).

    ``check``: ``True``/``"refine"`` compares with exact responses obtained by refining the modal
    solution with GMRES (no new factorisation); ``"exact"`` with direct complex solves (the method
    before the refined check, kept as a reference); ``False`` skips the check.
    """
    if check not in CHECKS:
        raise InvalidRequestError(f"check must be one of {CHECKS}, got {check!r}", key="check")
    how = "exact" if check == "exact" else "refine"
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
        mag, ph = _errors(model.response(wc), _check_reference(sys, model, wc, how))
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


@dataclass
class ResponseData:
    """A computed frequency response before it becomes a ``control.FrequencyResponseData``:
    ``frdata`` (p, m, n), ``omega`` (rad/s), the signal names, the fast method's check and the
    system's name (python-control's ``name``; ``None``: python-control's generic ``sys[k]``).
    The readers and writers of :mod:`avc.io.frf` take it as they take an FRD; :meth:`to_control`
    makes the python-control object (importing python-control costs some 2.5 s on this machine:
    it imports scipy.signal, scipy.stats and matplotlib.pyplot, so the command line avoids it);
    :meth:`at` evaluates it at other frequencies (:func:`interpolate`)."""

    frdata: np.ndarray
    omega: np.ndarray
    inputs: list
    outputs: list
    check: FastCheck | None = None
    name: str | None = None

    def to_control(self):
        import control
        frd = control.frd(self.frdata, self.omega, inputs=self.inputs, outputs=self.outputs, name=self.name)
        frd.check = self.check
        return frd

    def at(self, omega) -> "ResponseData":
        """The response at ``omega`` (rad/s) inside the data's band (:func:`interpolate`)."""
        return interpolate(self, omega)


def response_data(sys, omega, method: str = "exact", **kw) -> ResponseData:
    """The response of :func:`frequency_response` as a :class:`ResponseData`."""
    omega = np.atleast_1d(np.asarray(omega, float))
    if method not in METHODS:
        raise InvalidRequestError(f"method {method!r}: expected one of {', '.join(METHODS)}", key="method")
    if np.any(omega < 0) or np.any(np.diff(omega) <= 0):
        raise InvalidRequestError("frequencies must be non-negative and strictly increasing")
    check = None
    if method == "exact":
        unknown = set(kw) - {"workers", "scheduler", "progress"}
        if unknown:
            raise InvalidRequestError(f"the exact method takes workers, scheduler and progress only "
                                      f"({', '.join(unknown)})")
        H = exact_response(sys, omega, **kw)
    else:
        H, _model, check = fast_response(sys, omega, **kw)
    return ResponseData(H, omega, list(sys.inputs), list(sys.outputs), check)


def _frd_parts(frd):
    """``(frdata (p, m, n), omega, inputs, outputs, name)`` of a ResponseData or a python-control FRD."""
    if isinstance(frd, ResponseData):
        return frd.frdata, frd.omega, frd.inputs, frd.outputs, frd.name
    return (np.asarray(frd.frdata), np.asarray(frd.omega, float), list(frd.input_labels),
            list(frd.output_labels), frd.name)


def interpolate(frd, omega):
    """``frd`` at the angular frequencies ``omega`` (rad/s), e.g. a reduced model's, for an overlay.

    Between the data's frequencies each channel is interpolated in log-frequency: a cubic spline
    (not-a-knot) of ``log |H|`` and one of the unwrapped phase, through every data point (a
    channel with an exact zero: its real and imaginary parts, piecewise linearly).  Frequencies
    outside the data's band are refused: an FRD says nothing there.

    Parameters
    ----------
    frd : ResponseData or control.FrequencyResponseData
    omega : float or array
        Finite, strictly increasing, within ``[frd.omega[0], frd.omega[-1]]`` (``0`` only where
        the data have ``0``; below the data's lowest non-zero frequency otherwise refused).

    Returns
    -------
    ResponseData or control.FrequencyResponseData
        The same kind as ``frd``, with its signal names and name.

    Raises
    ------
    InvalidRequestError
        A frequency outside the band, not finite or not increasing; data of one frequency.

    Notes
    -----
    python-control's own interpolation (``control.frd(..., smooth=True)``) fits splines of the
    real and imaginary parts in linear frequency and extrapolates outside the data without a word
    (a 45 Hz - 2 kHz FRF of the thesis plate "evaluated" at 3 kHz gave 1.2e4 V/V for a response of
    0.31 V/V): avc does not use it.  Measured on that FRF (Rayleigh damping of Table 11; 2000
    log-spaced points interpolated to 4000, against the 4000-point response computed directly):
    largest relative error 1.4e-3 for this method, 5.0e-3 for python-control's smooth FRD
    (``tests/test_api_conventions.py``).  The error sits at the lightly damped peaks:
    interpolation cannot resolve a peak narrower than the data's spacing.

    References
    ----------
    Thesis Section 3.4.1 (Figure 62: the ROM overlaid on the FRF it was fitted to).
    """
    from scipy.interpolate import CubicSpline
    data, w_data, inputs, outputs, name = _frd_parts(frd)
    w = np.array(omega, float, ndmin=1).ravel()
    wq = _check_targets(w, w_data)
    out = np.empty(data.shape[:2] + (w.size,), complex)
    at_zero = w == 0
    if np.any(at_zero):
        out[:, :, at_zero] = data[:, :, :1]
    pos = w_data > 0
    x, xq = np.log(w_data[pos]), np.log(wq[~at_zero])
    for i in range(data.shape[0]):
        for j in range(data.shape[1]):
            h = data[i, j, pos].astype(complex)
            if np.all(h != 0):
                mag = CubicSpline(x, np.log(np.abs(h)))(xq)
                phase = CubicSpline(x, np.unwrap(np.angle(h)))(xq)
                out[i, j, ~at_zero] = np.exp(mag + 1j * phase)
            else:
                out[i, j, ~at_zero] = np.interp(xq, x, h.real) + 1j * np.interp(xq, x, h.imag)
    result = ResponseData(out, w, list(inputs), list(outputs), None, name)
    return result if isinstance(frd, ResponseData) else result.to_control()


def _check_targets(w, w_data):
    """The requested frequencies checked (finite, increasing, inside the data's band) and clipped
    to the band (a frequency at its edge may differ from it by rounding)."""
    if np.count_nonzero(w_data > 0) < 2:
        raise InvalidRequestError("interpolation needs data at two non-zero frequencies at least; the FRD "
                                  f"has {w_data.size} frequencies", key="omega")
    if not np.all(np.isfinite(w)):
        k = int(np.flatnonzero(~np.isfinite(w))[0])
        raise InvalidRequestError(f"frequency {k + 1} is {w[k]}; expected a finite number (rad/s)", key="omega")
    if np.any(np.diff(w) <= 0):
        k = int(np.flatnonzero(np.diff(w) <= 0)[0])
        raise InvalidRequestError(f"frequencies must increase: point {k + 2} ({w[k + 1]:.6g} rad/s) is not "
                                  f"above point {k + 1} ({w[k]:.6g} rad/s)", key="omega")
    lo, hi = float(w_data[w_data > 0][0]), float(w_data[-1])
    ok = ((w >= lo * (1 - 1e-12)) & (w <= hi * (1 + 1e-12))) | ((w == 0) & (w_data[0] == 0))
    if not np.all(ok):
        k = int(np.flatnonzero(~ok)[0])
        raise InvalidRequestError(
            f"frequency {w[k]:.6g} rad/s ({w[k] / (2 * np.pi):.6g} Hz) is outside the data's band "
            f"{lo:.6g}-{hi:.6g} rad/s ({lo / (2 * np.pi):.6g}-{hi / (2 * np.pi):.6g} Hz): an FRD is not "
            "extrapolated; evaluate the model there instead", key="omega")
    return np.where(w > 0, np.clip(w, lo, hi), 0.0)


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
    return response_data(sys, omega, method, **kw).to_control()
