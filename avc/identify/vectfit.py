"""Relaxed vector fitting: the initial poles of :func:`avc.identify.tfest`.

Pole relocation by Sanathanan-Koerner-type linearisation in the form of
Gustavsen and Semlyen's vector fitting, with the relaxed non-triviality
constraint of Gustavsen (2006), common poles for several responses, and
unstable poles flipped into the left half plane after each iteration.

References
----------
.. [1] B. Gustavsen, A. Semlyen, "Rational approximation of frequency domain
   responses by vector fitting", IEEE Trans. Power Delivery 14(3), 1999.
.. [2] B. Gustavsen, "Improving the pole relocating properties of vector
   fitting", IEEE Trans. Power Delivery 21(3), 2006.
.. [3] C. K. Sanathanan, J. Koerner, "Transfer function synthesis as a ratio
   of two complex polynomials", IEEE Trans. Automatic Control 8(1), 1963.
"""

from __future__ import annotations

import numpy as np

from avc.errors import ConvergenceError

from avc.identify.rational import qr_lstsq


def starting_poles(w_min, w_max, n_poles, log_spaced=True):
    """Lightly damped complex pairs ``-w/100 +- j w`` spread over the band (scaled units)."""
    n_pairs = n_poles // 2
    if log_spaced:
        beta = np.geomspace(w_min, w_max, n_pairs) if n_pairs else np.array([])
    else:
        beta = np.linspace(w_min, w_max, n_pairs) if n_pairs else np.array([])
    poles = list(-beta / 100 + 1j * beta)
    if n_poles % 2:
        poles.append(-np.sqrt(w_min * w_max) + 0j)
    return np.array(poles)


def _pole_basis(s, poles):
    """Real basis for the given poles (upper complex ones imply their conjugates).

    Returns the basis matrix (n_f, n) and the real state-space ``(A, b)`` of it.
    """
    cols, blocks = [], []
    for p in poles:
        if p.imag > 0:
            f1, f2 = 1 / (s - p), 1 / (s - np.conj(p))
            cols += [f1 + f2, 1j * (f1 - f2)]
            blocks.append((np.array([[p.real, p.imag], [-p.imag, p.real]]), np.array([2.0, 0.0])))
        else:
            cols.append(1 / (s - p.real))
            blocks.append((np.array([[p.real]]), np.array([1.0])))
    n = len(cols)
    a, b, i = np.zeros((n, n)), np.zeros(n), 0
    for blk, vec in blocks:
        k = len(vec)
        a[i:i + k, i:i + k], b[i:i + k] = blk, vec
        i += k
    return np.column_stack(cols), a, b


def _relocation_system(s, y, weight, phi, direct):
    """Real least-squares system of the relaxed pole relocation.

    Unknowns: the numerator coefficients of ``sigma(s) f_i(s)`` for every
    response, then the coefficients ``c`` and ``d`` of
    ``sigma(s) = sum c_k phi_k(s) + d``; the last row is the relaxation
    ``Re sum_k sigma(s_k) = n_f`` of Gustavsen (2006).
    """
    n_f, n_u = len(s), len(y)
    sigma_cols = np.hstack([phi, np.ones((n_f, 1))])
    own = sigma_cols if direct else phi
    n_own = own.shape[1]
    mat = np.zeros((n_u * n_f, n_own * n_u + sigma_cols.shape[1]), complex)
    for i, yi in enumerate(y):
        rows = slice(i * n_f, (i + 1) * n_f)
        mat[rows, i * n_own:(i + 1) * n_own] = own * weight[:, None]
        mat[rows, n_own * n_u:] = -(yi * weight)[:, None] * sigma_cols
    mat = np.vstack([mat.real, mat.imag])
    relax = np.zeros(mat.shape[1])
    relax[n_own * n_u:] = n_u * np.sum(sigma_cols.real, axis=0)
    scale = np.linalg.norm(mat) / len(mat)
    rhs = np.zeros(len(mat) + 1)
    rhs[-1] = scale * n_f * n_u
    return np.vstack([mat, scale * relax]), rhs, n_own * n_u


def relocate(s, y, weight, poles, direct):
    """One relaxed pole relocation; returns the new poles, flipped stable.

    ``y`` has shape (n_u, n_f); ``weight`` (n_f,) multiplies every row.  The
    new poles are the zeros of ``sigma(s)``, the eigenvalues of
    ``A - b c^T / d`` for the real realisation ``(A, b)`` of the basis.
    """
    phi, a, b = _pole_basis(s, poles)
    lhs, rhs, n_num = _relocation_system(s, y, weight, phi, direct)
    col_norm = np.linalg.norm(lhs, axis=0)
    col_norm[col_norm == 0] = 1.0
    x = qr_lstsq(lhs / col_norm, rhs) / col_norm
    c_sigma, d_sigma = x[n_num:-1], x[-1]
    if abs(d_sigma) < 1e-8:                       # near-singular relaxation: keep d away from 0
        d_sigma = 1e-8 if d_sigma >= 0 else -1e-8
    new = np.linalg.eigvals(a - np.outer(b, c_sigma) / d_sigma)
    return _canonical(-np.abs(new.real) + 1j * new.imag)


def _canonical(poles):
    """Keep real poles and the upper member of each conjugate pair, sorted by |p|."""
    tol = 1e-9 * np.maximum(np.abs(poles), 1e-300)
    real = poles[np.abs(poles.imag) <= tol].real + 0j
    upper = poles[poles.imag > tol]
    out = np.concatenate([upper, real])
    return out[np.argsort(np.abs(out))]


def vector_fit(s, y, weight, n_poles, n_zeros, max_iter=30, tol=1e-8, log_spaced=True):
    """Poles of a common-denominator rational fit to ``y`` by relaxed vector fitting.

    Parameters
    ----------
    s : ndarray (n_f,)
        Scaled complex frequencies ``j omega / omega_scale``.
    y : ndarray (n_u, n_f)
        Responses sharing the poles.
    weight : ndarray (n_f,)
        Row weights.
    n_poles, n_zeros : int
        Model order; ``n_zeros == n_poles`` adds a direct term.

    Returns
    -------
    poles : ndarray
        Upper members of complex pairs and real poles (all stable).
    iterations : int
    """
    w = np.abs(s.imag)
    poles = starting_poles(max(w.min(), w.max() * 1e-3), w.max(), n_poles, log_spaced)
    direct = n_zeros >= n_poles
    for it in range(1, max_iter + 1):
        new = relocate(s, y, weight, poles, direct)
        full_new, full_old = _expand(new), _expand(poles)
        if len(full_new) != len(full_old):
            raise ConvergenceError("vector fitting lost a pole while relocating")
        change = _max_relative_change(full_old, full_new)
        poles = new
        if change < tol:
            break
    return poles, it


def _expand(poles):
    return np.concatenate([poles, np.conj(poles[poles.imag > 0])])


def _max_relative_change(old, new):
    old = np.sort_complex(old)
    new = np.sort_complex(new)
    return float(np.max(np.abs(old - new) / np.maximum(np.abs(old), 1e-300)))
