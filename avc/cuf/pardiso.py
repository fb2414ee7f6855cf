"""Symmetric sparse LDL^T by MKL PARDISO (optional: ``pip install avc[mkl]``).

A thin binding to the documented C entry points ``pardiso`` and ``pardiso_getdiag`` of MKL's
single dynamic library ``mkl_rt`` (from the ``mkl`` wheel; another copy can be named with the
environment variable ``AVC_MKL_RT``).  It keeps the analysis and the factorisation between calls
and runs the phases separately: analysis (11) once, numerical factorisation (22) per matrix with
the same pattern, solve (33) per right-hand side.  Settings: METIS ordering, Bunch-Kaufman
pivoting with perturbation 1e-8, no scaling or matching (the caller scales symmetrically), no
automatic iterative refinement (perturbed pivots are reported instead, so the caller can check
or fall back), no matrix checker in the solve phase, zero-based indices, the diagonal of the factor
kept for a singularity check.

Why not a wrapper package: measured on the HHT step matrix of ``thesis_plate`` (4941 unknowns,
1.15 M factor entries), one solve takes 1.00 ms here, 1.30 ms through pypardiso's solver object with
the phases set explicitly (it converts both index arrays to 1-based ``int32`` at every call), and
1.29 ms through pydiso with its defaults (its matrix checker runs in every solve; pydiso also has
no wheel and needs MKL's development files and a compiler to install); SuperLU takes 1.72 ms.

References
----------
Intel oneAPI Math Kernel Library Developer Reference, "Intel oneMKL PARDISO - Parallel Direct
Sparse Solver Interface" (``pardiso``, ``pardiso_getdiag``, the ``iparm`` table).
"""

from __future__ import annotations

import ctypes
import glob
import os
import site
import sys

import numpy as np
import scipy.sparse as sp

from avc.errors import NumericalError, SingularMatrixError

_ERRORS = {-1: "input inconsistent", -2: "not enough memory", -3: "reordering problem",
           -4: "zero pivot, numerical factorisation or iterative refinement problem",
           -5: "unclassified internal error", -6: "reordering failed", -7: "diagonal matrix is singular",
           -8: "32-bit integer overflow", -9: "not enough memory for out-of-core"}

REAL_SYMMETRIC_INDEFINITE = -2
COMPLEX_SYMMETRIC = 6


def _find_library() -> str:
    custom = os.environ.get("AVC_MKL_RT")
    if custom:
        return custom
    for base in (sys.prefix, site.getuserbase()):
        found = sorted(glob.glob(os.path.join(base, "lib", "libmkl_rt.so*")), key=len)
        if found:
            return found[0]
    import ctypes.util
    name = ctypes.util.find_library("mkl_rt")
    if name is None:
        raise ImportError("MKL's libmkl_rt was not found (pip install avc[mkl], or set AVC_MKL_RT)")
    return name


def _load():
    lib = ctypes.CDLL(_find_library())
    P = ctypes.POINTER
    i32 = ctypes.c_int32
    lib.pardiso.argtypes = [P(ctypes.c_int64), P(i32), P(i32), P(i32), P(i32), P(i32), ctypes.c_void_p,
                            P(i32), P(i32), P(i32), P(i32), P(i32), P(i32), ctypes.c_void_p,
                            ctypes.c_void_p, P(i32)]
    lib.pardiso.restype = None
    lib.pardiso_getdiag.argtypes = [P(ctypes.c_int64), ctypes.c_void_p, ctypes.c_void_p, P(i32), P(i32)]
    lib.pardiso_getdiag.restype = None
    lib.mkl_get_max_threads()       # loads MKL's threading layer now, so that avc.threads sees its pool
    return lib


_LIB = _load()          # at import, so that the thread controller (avc.threads) sees MKL's pool


def upper_with_diagonal(A) -> sp.csr_matrix:
    """Upper triangle of ``A`` as sorted CSR with every diagonal entry stored (PARDISO needs them)."""
    C = sp.triu(A, format="coo")
    n = A.shape[0]
    idx = np.arange(n)
    U = sp.csr_matrix((np.concatenate([C.data, np.zeros(n, C.dtype)]),
                       (np.concatenate([C.row, idx]), np.concatenate([C.col, idx]))), shape=A.shape)
    U.sum_duplicates()
    U.sort_indices()
    return U


def _ref(value):
    return ctypes.byref(ctypes.c_int32(value))


class PardisoLDL:
    """LDL^T of a symmetric sparse matrix (real: ``mtype = -2``; complex symmetric: ``6``).

    Parameters
    ----------
    A : sparse (n, n)
        Symmetric (its upper triangle is used), already scaled by the caller.
    what : str
        Named in error messages.
    """

    def __init__(self, A, what: str, mtype: int = REAL_SYMMETRIC_INDEFINITE):
        U = upper_with_diagonal(A)
        n = U.shape[0]
        self.what, self.mtype, self.n = what, int(mtype), n
        self.dtype = np.dtype(complex if mtype == COMPLEX_SYMMETRIC else float)
        self.indptr = np.ascontiguousarray(U.indptr, dtype=np.int32)
        self.indices = np.ascontiguousarray(U.indices, dtype=np.int32)
        self._pattern = (U.indptr.copy(), U.indices.copy())
        self.data = np.ascontiguousarray(U.data, dtype=self.dtype)
        self.pt = np.zeros(64, dtype=np.int64)
        self.iparm = np.zeros(64, dtype=np.int32)
        p = self.iparm
        p[0] = 1        # iparm supplied
        p[1] = 2        # METIS nested dissection
        p[7] = 0        # no iterative refinement unless pivots were perturbed (then checked by the caller)
        p[9] = 8        # pivot perturbation 1e-8
        p[10] = 0       # no scaling (the caller scales)
        p[12] = 0       # no weighted matching
        p[17] = -1      # report the factor's non-zeros
        p[20] = 1       # Bunch-Kaufman pivoting
        p[26] = 0       # no matrix checker
        p[34] = 1       # zero-based indices
        p[55] = 1       # keep the diagonal for pardiso_getdiag
        self._perm = np.zeros(n, dtype=np.int32)
        self._dummy = np.zeros(1, dtype=self.dtype)
        self._alive = False
        self._call(11)
        self._alive = True
        self.refactor(None)

    # -- low level ---------------------------------------------------------------------------
    def _call(self, phase, b=None, x=None, nrhs=1):
        err = ctypes.c_int32(0)
        b = self._dummy if b is None else b
        x = self._dummy if x is None else x
        _LIB.pardiso(self.pt.ctypes.data_as(ctypes.POINTER(ctypes.c_int64)), _ref(1), _ref(1), _ref(self.mtype),
                     _ref(phase), _ref(self.n), self.data.ctypes.data,
                     self.indptr.ctypes.data_as(ctypes.POINTER(ctypes.c_int32)),
                     self.indices.ctypes.data_as(ctypes.POINTER(ctypes.c_int32)),
                     self._perm.ctypes.data_as(ctypes.POINTER(ctypes.c_int32)), _ref(nrhs),
                     self.iparm.ctypes.data_as(ctypes.POINTER(ctypes.c_int32)), _ref(0),
                     b.ctypes.data, x.ctypes.data, ctypes.byref(err))
        if err.value:
            message = _ERRORS.get(err.value, f"error {err.value}")
            if err.value in (-4, -7):
                raise SingularMatrixError(f"{self.what} is singular (PARDISO: {message})")
            raise NumericalError(f"PARDISO failed on {self.what}: {message}")

    # -- public ------------------------------------------------------------------------------
    @property
    def factor_entries(self) -> int:
        """Non-zeros of the factor L (iparm[17])."""
        return int(self.iparm[17])

    @property
    def perturbed_pivots(self) -> int:
        return int(self.iparm[13])

    @property
    def inertia(self) -> tuple[int, int]:
        """(positive, negative) pivots of a real factorisation."""
        return int(self.iparm[21]), int(self.iparm[22])

    def refactor(self, A):
        """Numerical factorisation of ``A`` (same pattern as at construction; ``None``: the current data)."""
        if A is not None:
            U = upper_with_diagonal(A)
            if U.nnz != self.data.size or not (np.array_equal(U.indptr, self._pattern[0])
                                               and np.array_equal(U.indices, self._pattern[1])):
                raise ValueError("refactor needs the pattern of the first matrix")
            self.data[:] = U.data
        self._call(22)

    def refactor_data(self, data):
        """Numerical factorisation with new values on the stored upper-triangle pattern."""
        self.data[:] = data
        self._call(22)

    def diagonal(self) -> np.ndarray:
        """Diagonal of the factor D (complex values as complex)."""
        df = np.zeros(self.n, dtype=self.dtype)
        da = np.zeros(self.n, dtype=self.dtype)
        err = ctypes.c_int32(0)
        _LIB.pardiso_getdiag(self.pt.ctypes.data_as(ctypes.POINTER(ctypes.c_int64)), df.ctypes.data,
                             da.ctypes.data, _ref(1), ctypes.byref(err))
        if err.value:
            raise NumericalError(f"PARDISO could not return the factor's diagonal ({err.value})")
        return df

    def solve(self, b) -> np.ndarray:
        """``A^-1 b`` for a vector or a matrix of right-hand sides (the factor's dtype)."""
        b = np.asarray(b)
        one = b.ndim == 1
        B = np.asfortranarray(b.reshape(self.n, -1), dtype=self.dtype)
        X = np.empty_like(B, order="F")
        self._call(33, B, X, B.shape[1])
        return X[:, 0] if one else np.ascontiguousarray(X)

    def __del__(self):
        if getattr(self, "_alive", False):
            self._alive = False
            try:
                self._call(-1)
            except Exception:       # interpreter shutdown: the library may be gone
                pass
