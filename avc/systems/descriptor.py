"""Sparse descriptor systems ``E x' = A x + B u``, ``y = C x + D u`` (like MATLAB's ``sparss``).

A :class:`DescriptorSystem` keeps E and A sparse; E may be singular (algebraic
equations, e.g. uncondensed electric potentials).  It is built exactly from a
:class:`~avc.systems.second_order.SecondOrderSystem` by :func:`from_second_order`,
converts to a dense ``control.StateSpace`` by eliminating its algebraic part
(index-1 systems), and connects in series with python-control objects through
``*`` (python-control's convention: ``G2 * G1`` feeds G1's output into G2).

References
----------
Thesis eqs. 2.9-2.10 (state-space form of eq. 2.1); Dai, *Singular Control
Systems* (1989), ch. 1 (index-1 descriptor systems and their slow subsystem).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from avc.errors import InvalidRequestError, SingularMatrixError

#: Largest number of states accepted by an exact (dense) conversion to control.StateSpace.
MAX_EXACT_STATES = 3000


class DescriptorSystem:
    """``E x' = A x + B u``, ``y = C x + D u`` with sparse E, A.

    Parameters
    ----------
    E, A : sparse (n, n)
    B : (n, m) array;  C : (p, n) array or sparse;  D : (p, m) array, optional
    inputs, outputs : list of str, optional
    """

    __array_ufunc__ = None     # numpy arrays defer ``array * sys`` to __rmul__

    def __init__(self, E, A, B, C, D=None, inputs=None, outputs=None):
        self.A = sp.csr_matrix(A, dtype=float)
        n = self.A.shape[0]
        self.E = sp.csr_matrix(E, dtype=float)
        self.B = np.asarray(B.toarray() if sp.issparse(B) else B, float).reshape(n, -1)
        self.C = sp.csr_matrix(C, dtype=float)
        p, m = self.C.shape[0], self.B.shape[1]
        self.D = np.zeros((p, m)) if D is None else np.asarray(D, float).reshape(p, m)
        if self.E.shape != (n, n) or self.C.shape[1] != n:
            raise InvalidRequestError(f"inconsistent descriptor matrices: E {self.E.shape}, A {self.A.shape}, "
                                      f"C {self.C.shape}")
        self.inputs = list(inputs) if inputs is not None else [f"u{i}" for i in range(m)]
        self.outputs = list(outputs) if outputs is not None else [f"y{i}" for i in range(p)]

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def shape(self) -> tuple[int, int]:
        return self.D.shape

    def __call__(self, s: complex) -> np.ndarray:
        """G(s) = C (sE - A)^-1 B + D by one sparse solve."""
        from avc.systems.frequency import SweepSolver
        return SweepSolver(self.to_second_order()).response(complex(s))

    # -- conversions ---------------------------------------------------------------------
    def to_second_order(self):
        """The same system as a (massless) second-order one: M = 0, D = E, K = -A.

        Exact: ``s E - A`` is the dynamic matrix of both forms.
        """
        from avc.systems.second_order import SecondOrderSystem
        return SecondOrderSystem(sp.csr_matrix((self.n, self.n)), self.E, -self.A, self.B, C_d=self.C,
                                 F=self.D, inputs=self.inputs, outputs=self.outputs, damping_name="first-order")

    def to_statespace(self):
        """Exact dense ``control.StateSpace`` (index-1 systems up to MAX_EXACT_STATES states).

        With ``E = U diag(s) V^T`` (SVD), the coordinates ``z = V^T x`` split into
        differential (``s > 0``) and algebraic parts; the algebraic part is solved
        from its equations, which requires index 1 (a nonsingular A22).
        """
        import control
        import scipy.linalg as sla
        if self.n > MAX_EXACT_STATES:
            raise InvalidRequestError(f"exact conversion of {self.n} states to a dense StateSpace; "
                                      f"use to_statespace(n_modes=...) on the second-order system")
        E, A = self.E.toarray(), self.A.toarray()
        U, sv, Vt = sla.svd(E)
        r = int(np.sum(sv > 1e-12 * max(sv[0], 1e-300))) if len(sv) else 0
        At, Bt, Ct = U.T @ A @ Vt.T, U.T @ self.B, self.C.toarray() @ Vt.T
        A11, A12, A21, A22 = At[:r, :r], At[:r, r:], At[r:, :r], At[r:, r:]
        B1, B2, C1, C2 = Bt[:r], Bt[r:], Ct[:, :r], Ct[:, r:]
        if r < self.n:
            try:
                lu = sla.lu_factor(A22, check_finite=True)
            except (ValueError, sla.LinAlgError):
                raise SingularMatrixError("the algebraic part of the descriptor system is singular") from None
            piv = np.abs(np.diag(lu[0]))
            if piv.min() <= 1e-13 * piv.max():
                raise SingularMatrixError("descriptor system of index > 1: its algebraic block is singular")
            X, Y = sla.lu_solve(lu, A21), sla.lu_solve(lu, B2)
            A11, B1 = A11 - A12 @ X, B1 - A12 @ Y
            C1, Dd = C1 - C2 @ X, self.D - C2 @ Y
        else:
            Dd = self.D
        Si = 1.0 / sv[:r]
        return control.ss(Si[:, None] * A11, Si[:, None] * B1, C1, Dd,
                          inputs=self.inputs, outputs=self.outputs)

    def frequency_response(self, omega, **kw):
        """Exact ``control.FrequencyResponseData`` at ``omega`` (rad/s)."""
        from avc.systems.frequency import frequency_response
        return frequency_response(self, omega, "exact", **kw)

    # -- connections ---------------------------------------------------------------------
    def __mul__(self, other):
        """``self * other``: ``other`` first, then ``self`` (series connection)."""
        if np.isscalar(other) or isinstance(other, np.ndarray):
            K = np.atleast_2d(np.asarray(other, float))
            K = K * np.eye(self.shape[1]) if K.size == 1 else K
            return DescriptorSystem(self.E, self.A, self.B @ K, self.C, self.D @ K, outputs=self.outputs)
        return series(as_descriptor(other), self)

    def __rmul__(self, other):
        """``other * self``: ``self`` first, then ``other``."""
        if np.isscalar(other) or isinstance(other, np.ndarray):
            K = np.atleast_2d(np.asarray(other, float))
            K = K * np.eye(self.shape[0]) if K.size == 1 else K
            return DescriptorSystem(self.E, self.A, self.B, sp.csr_matrix(K @ self.C), K @ self.D,
                                    inputs=self.inputs)
        return series(self, as_descriptor(other))

    def __neg__(self):
        return self.__rmul__(-1.0)

    def __repr__(self):
        p, m = self.shape
        return f"DescriptorSystem(n={self.n}, inputs={m}, outputs={p})"


def as_descriptor(sys) -> DescriptorSystem:
    """A DescriptorSystem from a DescriptorSystem, SecondOrderSystem or continuous python-control LTI."""
    import control
    from avc.systems.second_order import SecondOrderSystem
    if isinstance(sys, DescriptorSystem):
        return sys
    if isinstance(sys, SecondOrderSystem):
        return sys.to_descriptor()
    if isinstance(sys, (control.StateSpace, control.TransferFunction)):
        ss = control.ss(sys)
        if not ss.isctime():
            raise InvalidRequestError("only continuous-time systems connect to a descriptor system")
        return DescriptorSystem(sp.identity(ss.nstates), ss.A, ss.B, ss.C, ss.D)
    raise InvalidRequestError(f"cannot connect a {type(sys).__name__} to a descriptor system")


def series(first: DescriptorSystem, second: DescriptorSystem) -> DescriptorSystem:
    """``second`` driven by the output of ``first``: x = [x1, x2]."""
    if first.shape[0] != second.shape[1]:
        raise InvalidRequestError(f"series connection of a system with {first.shape[0]} outputs into one "
                                  f"with {second.shape[1]} inputs")
    B2C1 = sp.csr_matrix(second.B) @ first.C
    E = sp.block_diag([first.E, second.E])
    A = sp.bmat([[first.A, None], [B2C1, second.A]])
    B = np.vstack([first.B, second.B @ first.D])
    C = sp.hstack([sp.csr_matrix(second.D) @ first.C, second.C])
    return DescriptorSystem(E, A, B, C, second.D @ first.D, inputs=first.inputs, outputs=second.outputs)


def from_second_order(sys) -> DescriptorSystem:
    """Exact first-order form of ``M q'' + D q' + K q = B u`` with x = [q, v_m].

    ``v_m`` are the velocities of the unknowns with mass (``m``); an algebraic
    unknown ``a`` has no velocity state, and its equations keep their damping terms:

        q_m' = v_m
        M_mm v_m' + D_ma q_a' = -K q - D_mm v_m + B_m u
        D_aa q_a'             = -K_a q - D_am v_m + B_a u

    so that ``s E - A`` condensed on q is ``s^2 M + s D + K`` (with D_aa = 0 the
    last rows are algebraic).
    """
    m, a = sys.massive, sys.algebraic
    n, nm = sys.n, len(m)
    Dfull = sp.csr_matrix(sys.damping_dense())
    P = sp.csr_matrix((np.ones(nm), (np.arange(nm), m)), shape=(nm, n))     # selects q_m
    Z = sp.csr_matrix
    # rows: [q_m' = v_m] then the n equations of motion (in q order)
    E = sp.bmat([[P, Z((nm, nm))],
                 [Dfull[:, a] @ sp.csr_matrix((np.ones(len(a)), (np.arange(len(a)), a)), shape=(len(a), n)),
                  sys.M[:, m]]])
    A = sp.bmat([[Z((nm, n)), sp.identity(nm)],
                 [-sys.K, -Dfull[:, m]]])
    B = np.vstack([np.zeros((nm, sys.B.shape[1])), sys.B])
    if sys.C_v[:, a].nnz:
        raise InvalidRequestError("velocity outputs of algebraic (massless) unknowns are not supported")
    C = sp.hstack([sys.C_d, sys.C_v[:, m]])
    return DescriptorSystem(E, A, B, C, sys.F, inputs=sys.inputs, outputs=sys.outputs)
