"""Condensation of the electric potentials (thesis eqs. 2.54-2.59, 3.1).

With the displacements ``u`` (free), the free potentials ``p`` and the driven
electrode DOFs ``a`` (one per voltage input), the static equations are

    [K_uu K_up] [u]   [F - K_ua V]
    [K_pu K_pp] [p] = [  - K_pa V]

so that ``K_cond = K_uu - K_up K_pp^-1 K_pu`` (eq. 2.58),
``p = G_sen u + G_feed V`` with ``G_sen = -K_pp^-1 K_pu`` (eq. 2.59) and
``G_feed = -K_pp^-1 K_pa``, and the actuator gain (forces for 1 V on each
input, eq. 3.1) ``G_act = -(K_ua - K_up K_pp^-1 K_pa)``.

:class:`ExplicitCondensation` forms these blocks as dense arrays (small models
only); :class:`ImplicitCondensation` keeps the sparse saddle-point matrix and
applies them by sparse solves, so that large models stay sparse.  Both give
the same results to round-off.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from avc.cuf.solvers import factorize
from avc.errors import InvalidRequestError


@dataclass
class PiezoPartition:
    """Blocks of a structure's reduced matrices for an electrical setup.

    ``u``, ``p`` and ``a`` are reduced DOF indices; ``inputs`` names the driven
    electrodes (columns of ``a``) and ``outputs`` maps sensor names to rows of ``p``.
    """

    K: sp.csr_matrix
    M: sp.csr_matrix
    F: np.ndarray
    u: np.ndarray
    p: np.ndarray
    a: np.ndarray
    inputs: list
    outputs: dict
    setup: object
    input_columns: list

    def block(self, A, rows, cols):
        return A[rows][:, cols]


def partition(structure, inputs=None, electrodes: str = "open") -> PiezoPartition:
    """Partition ``structure`` with the electrodes ``inputs`` driven (default: the actuators)."""
    if inputs is None:
        inputs = [n for n, e in structure.electrodes.items() if e.role == "actuator"]
    setup = structure.electric(electrodes, {name: 1.0 for name in inputs})
    K, M = setup.reduce(structure.K), setup.reduce(structure.M)
    F = setup.T.T @ structure.F
    n = K.shape[0]
    fixed = np.zeros(n, bool)
    fixed[setup.fixed] = True
    is_mech = np.zeros(n, bool)
    is_mech[np.unique(setup.T[structure.dofmap.mechanical].indices)] = True
    u = np.flatnonzero(is_mech & ~fixed)
    p = np.flatnonzero(~is_mech & ~fixed)
    if setup.mode == "thesis":
        # a driven face is many prescribed DOFs: one input column sums them (all at the same voltage)
        a_cols = [np.flatnonzero(np.isin(np.arange(n), np.unique(setup.T[structure.electrodes[nm].dofs].indices)))
                  for nm in inputs]
    else:
        a_cols = [np.array([setup.electrode_dof[nm]]) for nm in inputs]
    a = np.concatenate(a_cols) if a_cols else np.zeros(0, int)
    outputs = {}
    for name, k in setup.readout.items():
        if name in inputs:
            continue
        pos = np.searchsorted(p, k)
        if pos < len(p) and p[pos] == k:
            outputs[name] = int(pos)
    return PiezoPartition(K, M, F, u, p, a, list(inputs), outputs, setup, a_cols)


def _input_matrix(part, rows):
    """K[rows, a] summed over the DOFs of each input: (len(rows), n_inputs)."""
    cols = [np.asarray(part.K[rows][:, c].sum(axis=1)).ravel() for c in part.input_columns]
    return np.column_stack(cols) if cols else np.zeros((len(rows), 0))


def _refined_solve(A, B):
    """A^-1 B (dense) refined twice with residuals in extended precision; returned in extended precision."""
    if A.shape[0] == 0:
        return np.zeros((0, B.shape[1]), np.longdouble)
    import scipy.linalg as sla
    lu = sla.lu_factor(A)
    X = sla.lu_solve(lu, B).astype(np.longdouble)
    A_ext, B_ext = A.astype(np.longdouble), B.astype(np.longdouble)
    for _ in range(2):
        X = X + sla.lu_solve(lu, (B_ext - A_ext @ X).astype(float))
    return X


class ExplicitCondensation:
    """Dense K_cond, G_act, G_sen and G_feed (small models only)."""

    MAX_DOFS = 6000

    def __init__(self, part: PiezoPartition):
        if len(part.u) > self.MAX_DOFS:
            raise InvalidRequestError(f"explicit condensation forms dense {len(part.u)} x {len(part.u)} blocks; "
                                      "use ImplicitCondensation for models of this size")
        self.part = part
        # blocks of the Jacobi-scaled matrix D K D (D = |diag K|^-1/2), unscaled at the end:
        # the dense algebra then runs on a matrix of condition ~1e9 instead of ~1e20
        K = part.K
        d = 1.0 / np.sqrt(np.abs(K.diagonal()))
        du, dp = d[part.u], d[part.p]
        Kuu = K[part.u][:, part.u].toarray() * np.outer(du, du)
        Kup = K[part.u][:, part.p].toarray() * np.outer(du, dp)
        Kpp = K[part.p][:, part.p].toarray() * np.outer(dp, dp)
        Kua = _input_matrix(part, part.u) * du[:, None]
        Kpa = _input_matrix(part, part.p) * dp[:, None]
        X = _refined_solve(Kpp, np.hstack([Kup.T, Kpa]))
        Xu, Xa = X[:, :len(part.u)], X[:, len(part.u):]
        Kup_ext = Kup.astype(np.longdouble)
        self._K_cond_ext = (Kuu - Kup_ext @ Xu) / np.outer(du, du)
        self.K_cond = self._K_cond_ext.astype(float)
        self.G_act = (-(Kua - Kup_ext @ Xa) / du[:, None]).astype(float)
        Xu, Xa = Xu.astype(float), Xa.astype(float)
        self.G_sen = -Xu * dp[:, None] / du[None, :]
        self.G_feed = -Xa * dp[:, None]
        self.M = part.M[part.u][:, part.u].toarray()

    def static(self, volts: np.ndarray, F: np.ndarray | None = None):
        """Displacements u and free potentials p for input voltages (and mechanical loads)."""
        import scipy.linalg as sla
        rhs = self.G_act @ np.asarray(volts, float) + (self.part.F[self.part.u] if F is None else F)
        lu = sla.lu_factor(self.K_cond)
        u = sla.lu_solve(lu, rhs)
        # K_cond of a thin plate has a condition number ~1e9: refine with residuals in extended precision
        K_ext, rhs_ext = self.K_cond.astype(np.longdouble), rhs.astype(np.longdouble)
        for _ in range(2):
            u = u + sla.lu_solve(lu, (rhs_ext - K_ext @ u.astype(np.longdouble)).astype(float))
        return u, self.G_sen @ u + self.G_feed @ np.asarray(volts, float)

    def modes(self, n: int):
        """Lowest ``n`` eigenvalues omega^2 and shapes of K_cond u = omega^2 M u.

        Dense shift-invert Lanczos on the Jacobi-scaled pencil for the vectors, then Rayleigh
        quotients with K_cond kept in extended precision (see
        :func:`avc.cuf.solvers.rayleigh_quotients`).
        """
        import scipy.sparse.linalg as ssla
        d = 1.0 / np.sqrt(np.abs(np.diag(self.K_cond)))        # Jacobi scaling, as for the solves
        _w, V = ssla.eigsh(self.K_cond * np.outer(d, d), k=n, M=self.M * np.outer(d, d), sigma=0.0,
                           which="LM", tol=1e-10)
        V = V * d[:, None]
        Ve = V.astype(np.longdouble)
        w = (np.einsum("ij,ij->j", Ve, self._K_cond_ext @ Ve) /
             np.einsum("ij,ij->j", Ve, self.M.astype(np.longdouble) @ Ve)).astype(float)
        return w, V


class ImplicitCondensation:
    """The same operators through one sparse factorisation of [[K_uu, K_up], [K_pu, K_pp]]."""

    def __init__(self, part: PiezoPartition):
        self.part = part
        K = part.K
        idx = np.concatenate([part.u, part.p])
        self.nu = len(part.u)
        self.A = sp.csc_matrix(K[idx][:, idx])
        self.lu = factorize(self.A, "the stiffness matrix with potentials")
        self.Ka = np.vstack([_input_matrix(part, part.u), _input_matrix(part, part.p)])
        self.G_act = self._g_act()

    def _g_act(self):
        """G_act = -(K_ua - K_up K_pp^-1 K_pa), from a sparse solve with K_pp alone."""
        part = self.part
        Kpp = self.A[self.nu:, self.nu:]
        Kup = self.A[:self.nu, self.nu:]
        Kua, Kpa = self.Ka[:self.nu], self.Ka[self.nu:]
        if len(part.p) == 0:
            self.G_feed = np.zeros((0, Kua.shape[1]))
            return -Kua
        self.lu_pp = factorize(Kpp, "the potential block K_phiphi")
        Xa = self.lu_pp.solve(Kpa) if Kpa.shape[1] else np.zeros((len(part.p), 0))
        self.G_feed = -Xa
        return -(Kua - Kup @ Xa)

    def sensor(self, u: np.ndarray, volts: np.ndarray) -> np.ndarray:
        """Free potentials p = G_sen u + G_feed V (eq. 2.59), by a sparse solve."""
        Kpu = self.A[self.nu:, :self.nu]
        return -self.lu_pp.solve(Kpu @ u) + self.G_feed @ np.asarray(volts, float)

    def static(self, volts: np.ndarray, F: np.ndarray | None = None):
        """Displacements u and free potentials p for input voltages (and mechanical loads)."""
        rhs = np.zeros(self.A.shape[0])
        rhs[:self.nu] = self.part.F[self.part.u] if F is None else F
        rhs -= self.Ka @ np.asarray(volts, float)
        x = self.lu.solve_accurate(rhs)
        return x[:self.nu], x[self.nu:]

    def apply_K_cond(self, x: np.ndarray) -> np.ndarray:
        """K_cond x without forming K_cond."""
        Kuu = self.A[:self.nu, :self.nu]
        Kup = self.A[:self.nu, self.nu:]
        Kpu = self.A[self.nu:, :self.nu]
        return Kuu @ x - Kup @ self.lu_pp.solve(Kpu @ x)
