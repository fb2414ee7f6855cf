"""Second-order matrices of a piezo structure with the potentials kept as unknowns.

From a :class:`~avc.systems.condensation.PiezoPartition` (free displacements
``u``, free potentials ``p``, driven electrode DOFs ``a``): unknowns ``x = [u,
p]``, ``K = K[x, x]`` (saddle point, not condensed), ``M`` with zero potential
rows, Rayleigh damping ``D = alpha_M M + beta_K K_uu`` on the displacements
(eq. 2.60), input columns ``B = -K[x, a] 1`` (one per driven electrode, 1 V on
all its DOFs) and output rows: each sensor electrode's potential and a probe
displacement component.  Each sensor is read with the polarity that makes its
static gain from the first actuator positive, as in the thesis's reduced model
(the electrode's raw potential may have either sign, depending on poling).

References
----------
.. [1] Thesis eqs. 2.54-2.60; Table 11 (final Rayleigh coefficients 4.5 and
   2.25e-6); Section 2.4.2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from avc.cuf.solvers import factorize
from avc.errors import InvalidRequestError
from avc.simulate.plants import Ports, SecondOrderPlant, StateSpacePlant
from avc.simulate.modal import modal_reduction

RAYLEIGH_TABLE_11 = (4.5, 2.25e-6)


@dataclass
class SecondOrderMatrices:
    """``M x'' + D x' + K x = B w``, ``y = C x`` with named inputs and outputs."""

    M: sp.csr_matrix
    D: sp.csr_matrix
    K: sp.csr_matrix
    B: np.ndarray
    C: sp.csr_matrix
    ports: Ports

    rayleigh: tuple | None = None

    def plant(self, ts, alpha=0.0, substeps=1, check_modes=20) -> SecondOrderPlant:
        """Full-order HHT-alpha plant sampled at ``ts``."""
        D = self.D if self.rayleigh is None else self.rayleigh
        return SecondOrderPlant(self.M, D, self.K, self.B, self.C, ts, self.ports, alpha, substeps,
                                check_modes)

    def with_input(self, name, column) -> "SecondOrderMatrices":
        """The same system with one more named input column (e.g. ``-M r`` for a base acceleration
        ``a_g(t)`` along the rigid-body influence vector ``r``, relative coordinates)."""
        column = np.asarray(column, float).reshape(-1, 1)
        if column.shape[0] != self.K.shape[0]:
            raise InvalidRequestError(f"input column {name!r} has {column.shape[0]} rows, expected "
                                      f"{self.K.shape[0]}", key="inputs")
        if name in self.ports.inputs:
            raise InvalidRequestError(f"the system already has an input {name!r}", key="inputs")
        ports = Ports(self.ports.inputs + [name], list(self.ports.outputs), set(self.ports.sensors))
        return SecondOrderMatrices(self.M, self.D, self.K, np.hstack([self.B, column]), self.C, ports,
                                   self.rayleigh)

    def modal(self, n_modes, static_correction=True):
        return modal_reduction(self.M, self.D, self.K, self.B, self.C, n_modes, static_correction)

    def modal_plant(self, ts, n_modes=20) -> StateSpacePlant:
        """The fast path: ZOH-exact sampled modal reduction with static correction."""
        return StateSpacePlant.from_modal(self.modal(n_modes), ts, self.ports)


def piezo_matrices(structure, part, rayleigh=RAYLEIGH_TABLE_11, probes=(("tip", 2),)) -> SecondOrderMatrices:
    """Uncondensed piezo matrices of ``part`` (from ``partition(structure, ...)``).

    Parameters
    ----------
    rayleigh : (float, float)
        ``(alpha_M, beta_K)``; default Table 11's final values.
    probes : sequence of (name, component)
        Probe outputs: ``structure.probes[name]`` row ``component`` (0, 1, 2 = x, y, z).
    """
    idx = np.concatenate([part.u, part.p])
    nu = len(part.u)
    K = sp.csr_matrix(part.K[idx][:, idx])
    M = sp.csr_matrix(part.M[idx][:, idx])
    Kuu = sp.bmat([[K[:nu, :nu], None], [None, sp.csr_matrix((len(part.p), len(part.p)))]], format="csr")
    D = sp.csr_matrix(rayleigh[0] * M + rayleigh[1] * Kuu)
    B = np.column_stack([-np.asarray(part.K[idx][:, c].sum(axis=1)).ravel() for c in part.input_columns])
    rows, names = [], []
    for name, k in part.outputs.items():
        rows.append(sp.csr_matrix(([1.0], ([0], [nu + k])), shape=(1, len(idx))))
        names.append(name)
    for name, comp in probes:
        if name not in structure.probes:
            raise InvalidRequestError(f"the model has no probe {name!r}; probes: {sorted(structure.probes)}",
                                      key="probes")
        P = sp.csr_matrix(structure.probes[name] @ part.setup.T)
        rows.append(P[comp][:, idx])
        names.append(name)
    C = sp.vstack(rows, format="csr")
    if part.outputs and B.shape[1]:
        # polarity: the thesis's reduced model (reference [rom]) has a positive static gain from the
        # actuator to the sensor voltage; read each sensor with the sign that gives the same
        dc = C[:len(part.outputs)] @ factorize(K, "the stiffness matrix").solve(B[:, 0])
        C = sp.diags(np.r_[np.where(dc < 0, -1.0, 1.0), np.ones(len(probes))]) @ C
    ports = Ports(list(part.inputs), names, set(part.outputs))
    return SecondOrderMatrices(M, D, K, B, sp.csr_matrix(C), ports, tuple(rayleigh))
