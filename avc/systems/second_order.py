"""Sparse second-order systems ``M q'' + D q' + K q = B u``, ``y = C_d q + C_v q' + F u``.

:class:`SecondOrderSystem` plays the part of MATLAB's ``mechss``: the matrices stay
sparse, and unknowns without mass (the free electric potentials of a piezoelectric
model) may stay in the system uncondensed as algebraic unknowns.  It converts to a
:class:`~avc.systems.descriptor.DescriptorSystem` exactly, to a modal model
(:meth:`SecondOrderSystem.modal`) and to a ``control.StateSpace``
(:meth:`SecondOrderSystem.to_statespace`).

References
----------
Thesis eqs. 2.1 (governing equation), 2.9-2.10 (state-space form), 2.69-2.72
(frequency response of the condensed plant).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from avc.errors import InvalidRequestError


def _sparse(A, shape, what):
    A = sp.csr_matrix(A if A is not None else shape, dtype=float)
    if A.shape != shape:
        raise InvalidRequestError(f"{what} has shape {A.shape}, expected {shape}")
    return A


def _dense(A, shape, what):
    A = np.zeros(shape) if A is None else np.atleast_2d(np.asarray(A.toarray() if sp.issparse(A) else A, float))
    if A.shape != shape:
        raise InvalidRequestError(f"{what} has shape {A.shape}, expected {shape}")
    return A


class SecondOrderSystem:
    """``M q'' + D q' + K q = B u``, ``y = C_d q + C_v q' + F u`` with sparse M, D, K.

    Parameters
    ----------
    M, D, K : sparse (n, n)
        Mass, damping and stiffness.  ``D`` may be ``None`` (undamped).  Rows and
        columns of M that are zero mark algebraic (massless) unknowns.
    B : (n, m) array or sparse
        Input matrix.
    C_d, C_v : (p, n) array or sparse, optional
        Displacement and velocity output matrices (at least one).
    F : (p, m) array, optional
        Direct feedthrough.
    D_lowrank : tuple (U, z), optional
        An extra damping term ``U diag(z) U^T`` kept in factored form (modal damping
        of a large model, :func:`avc.systems.damping.modal_damping`).
    inputs, outputs : list of str, optional
        Signal names.
    """

    __array_ufunc__ = None     # numpy arrays defer ``array * sys`` to __rmul__

    def __init__(self, M, D, K, B, C_d=None, C_v=None, F=None, D_lowrank=None,
                 inputs=None, outputs=None, damping_name=None):
        K = sp.csr_matrix(K, dtype=float)
        n = K.shape[0]
        self.K = _sparse(K, (n, n), "K")
        self.M = _sparse(M, (n, n), "M")
        self.D = _sparse(D, (n, n), "D")
        B = B.toarray() if sp.issparse(B) else np.asarray(B, float)
        self.B = B.reshape(n, -1)
        m = self.B.shape[1]
        if C_d is None and C_v is None:
            raise InvalidRequestError("a second-order system needs C_d or C_v (its outputs)")
        C_d, C_v = (None if C is None else sp.csr_matrix(np.atleast_2d(C) if not sp.issparse(C) else C, dtype=float)
                    for C in (C_d, C_v))
        p = (C_d if C_d is not None else C_v).shape[0]
        self.C_d = _sparse(C_d, (p, n), "C_d")
        self.C_v = _sparse(C_v, (p, n), "C_v")
        self.F = _dense(F, (p, m), "F")
        self.D_lowrank = D_lowrank
        self.inputs = list(inputs) if inputs is not None else [f"u{i}" for i in range(m)]
        self.outputs = list(outputs) if outputs is not None else [f"y{i}" for i in range(p)]
        self.damping_name = damping_name or ("undamped" if D is None and D_lowrank is None else "given")

    # -- sizes ---------------------------------------------------------------------------
    @property
    def n(self) -> int:
        return self.K.shape[0]

    @property
    def shape(self) -> tuple[int, int]:
        """(number of outputs, number of inputs)."""
        return self.C_d.shape[0], self.B.shape[1]

    @property
    def algebraic(self) -> np.ndarray:
        """Unknowns without mass (zero row of M): algebraic in the descriptor form."""
        row_mass = np.asarray(abs(self.M).sum(axis=1)).ravel()
        return np.flatnonzero(row_mass == 0)

    @property
    def massive(self) -> np.ndarray:
        """Unknowns with mass (the differential part)."""
        return np.setdiff1d(np.arange(self.n), self.algebraic)

    def damping_dense(self) -> sp.spmatrix | np.ndarray:
        """D including its low-rank part (dense if there is one): for small models."""
        if self.D_lowrank is None:
            return self.D
        U, z = self.D_lowrank
        return self.D.toarray() + (U * z) @ U.T

    def with_damping(self, D, D_lowrank=None, name="custom") -> "SecondOrderSystem":
        """The same system with another damping matrix."""
        return SecondOrderSystem(self.M, D, self.K, self.B, self.C_d, self.C_v, self.F, D_lowrank,
                                 self.inputs, self.outputs, name)

    # -- evaluation ----------------------------------------------------------------------
    def dynamic_matrix(self, s: complex) -> sp.csc_matrix:
        """``s^2 M + s D + K`` (sparse; without the low-rank damping term)."""
        return sp.csc_matrix(s * s * self.M + s * self.D + self.K)

    def __call__(self, s: complex) -> np.ndarray:
        """Transfer matrix G(s) by one sparse solve (see :mod:`avc.systems.frequency`)."""
        from avc.systems.frequency import SweepSolver
        return SweepSolver(self).response(complex(s))

    # -- conversions ---------------------------------------------------------------------
    def to_descriptor(self):
        """The exact first-order form ``E x' = A x + B u`` (see :mod:`avc.systems.descriptor`)."""
        from avc.systems.descriptor import from_second_order
        return from_second_order(self)

    def modal(self, n_modes: int, sigma: float | None = None):
        """The lowest ``n_modes`` modes with this system's damping projected on them.

        Returns
        -------
        avc.systems.modal.ModalModel
        """
        from avc.systems.modal import modal_model
        return modal_model(self, n_modes, sigma)

    def to_statespace(self, n_modes: int | None = None, static_correction: bool = True,
                      reduction: str = "modal", points_hz=(0.0,)):
        """A ``control.StateSpace``: exact (``n_modes=None``, small models) or reduced.

        Parameters
        ----------
        n_modes : int, optional
            Size of the reduced model: modes (``reduction="modal"``) or Krylov vectors
            (``"krylov"``), ``2 n_modes`` states.  Without it the conversion is exact: the algebraic
            unknowns are eliminated densely, so only models of up to
            :data:`avc.systems.descriptor.MAX_EXACT_STATES` states are accepted.
        static_correction : bool
            Modal reduction: add the truncated modes' static contribution as feedthrough, so that
            the reduced model is exact at s = 0 (the Krylov model is exact there by construction).
        reduction : ``"modal"`` or ``"krylov"``
            Modal truncation (:mod:`avc.systems.modal`) or second-order moment matching at the
            expansion points ``points_hz`` (:mod:`avc.systems.krylov`).
        """
        if n_modes is None:
            return self.to_descriptor().to_statespace()
        if reduction == "krylov":
            from avc.systems.krylov import krylov_model
            return krylov_model(self, n_modes, points_hz).to_statespace()
        if reduction != "modal":
            raise InvalidRequestError(f"reduction {reduction!r}: expected 'modal' or 'krylov'", key="reduction")
        return self.modal(n_modes).to_statespace(static_correction)

    def frequency_response(self, omega, method: str = "exact", **kw):
        """``control.FrequencyResponseData`` at ``omega`` (rad/s); see :mod:`avc.systems.frequency`."""
        from avc.systems.frequency import frequency_response
        return frequency_response(self, omega, method, **kw)

    # -- connections ---------------------------------------------------------------------
    def __mul__(self, other):
        return self.to_descriptor() * other

    def __rmul__(self, other):
        return self.to_descriptor().__rmul__(other)

    def __repr__(self):
        p, m = self.shape
        return (f"SecondOrderSystem(n={self.n}, algebraic={len(self.algebraic)}, inputs={m}, outputs={p}, "
                f"damping={self.damping_name!r})")
