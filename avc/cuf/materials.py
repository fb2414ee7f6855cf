"""Materials: isotropic, orthotropic and piezoelectric, with a rotated frame.

Tensors are kept in the standard Voigt order ``(xx, yy, zz, yz, xz, xy)`` in
the global frame; :meth:`Material.generalized` returns the matrix the
fundamental nucleus uses, in the thesis's strain order
``(xx, yy, zz, xz, yz, xy)`` (eq. 2.17), extended with the potential
gradient for piezoelectric materials.

References
----------
Thesis eqs. 2.17-2.18 (isotropic Hooke's law), 2.43-2.48 (piezoelectric
constitutive law).  The symmetric form used here follows from the electric
enthalpy: with E = -grad(phi), sigma = C^E eps + e^T grad(phi) and
D = e eps - eps^S grad(phi), so that the generalised matrix
[[C^E, e^T], [e, -eps^S]] multiplies (strain, grad phi) and is symmetric.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: From standard Voigt (xx, yy, zz, yz, xz, xy) to the thesis order (xx, yy, zz, xz, yz, xy).
THESIS_ORDER = np.array([0, 1, 2, 4, 3, 5])
_VOIGT_PAIRS = [(0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1)]


def bond_matrix(R: np.ndarray) -> np.ndarray:
    """Stress transformation in Voigt notation: sigma_global = M sigma_local.

    ``R`` maps local axes to global ones (its columns are the local axes
    expressed in the global frame).
    """
    M = np.zeros((6, 6))
    for I, (i, j) in enumerate(_VOIGT_PAIRS):
        for J, (k, l) in enumerate(_VOIGT_PAIRS):
            M[I, J] = R[i, k] * R[j, l] + (R[i, l] * R[j, k] if k != l else 0.0)
    return M


def rotation_to(direction) -> np.ndarray:
    """A proper rotation whose third column is the unit vector ``direction``."""
    d = np.asarray(direction, float)
    d = d / np.linalg.norm(d)
    z = np.array([0.0, 0.0, 1.0])
    c = float(z @ d)
    if c > 1 - 1e-12:
        return np.eye(3)
    if c < -1 + 1e-12:
        return np.diag([1.0, -1.0, -1.0])  # half turn about x
    v = np.cross(z, d)
    s = np.linalg.norm(v)
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx * ((1 - c) / s**2)


def rotation_z(angle_rad: float) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def isotropic_stiffness(E: float, nu: float) -> np.ndarray:
    """Voigt stiffness of an isotropic solid (thesis eq. 2.18)."""
    lam = nu * E / ((1 + nu) * (1 - 2 * nu))
    G = E / (2 * (1 + nu))
    C = np.zeros((6, 6))
    C[:3, :3] = lam
    C[np.arange(3), np.arange(3)] = lam + 2 * G
    C[np.arange(3, 6), np.arange(3, 6)] = G
    return C


def orthotropic_stiffness(E1, E2, E3, nu12, nu13, nu23, G12, G13, G23) -> np.ndarray:
    """Voigt stiffness from engineering constants (nu_ij = -eps_j / eps_i under sigma_i)."""
    S = np.zeros((6, 6))
    S[0, 0], S[1, 1], S[2, 2] = 1 / E1, 1 / E2, 1 / E3
    S[0, 1] = S[1, 0] = -nu12 / E1
    S[0, 2] = S[2, 0] = -nu13 / E1
    S[1, 2] = S[2, 1] = -nu23 / E2
    S[3, 3], S[4, 4], S[5, 5] = 1 / G23, 1 / G13, 1 / G12
    return np.linalg.inv(S)


@dataclass
class Material:
    """A linear (piezo)elastic material in the global frame.

    Parameters
    ----------
    name : str
    rho : float
        Density, kg/m^3.
    C : (6, 6) array
        Stiffness (at constant electric field for piezoelectrics), Pa, Voigt order.
    e : (3, 6) array, optional
        Piezoelectric stress constants, C/m^2 (None for a purely elastic material).
    eps : (3, 3) array, optional
        Permittivity at constant strain, F/m.
    """

    name: str
    rho: float
    C: np.ndarray
    e: np.ndarray | None = None
    eps: np.ndarray | None = None
    meta: dict = field(default_factory=dict)

    @property
    def piezoelectric(self) -> bool:
        return self.e is not None

    @property
    def n_fields(self) -> int:
        """Fields per node of an element of this material: 3 (u) or 4 (u, phi)."""
        return 4 if self.piezoelectric else 3

    def rotated(self, R: np.ndarray) -> "Material":
        """The same material with its local axes mapped to the global frame by ``R``."""
        M = bond_matrix(R)
        C = M @ self.C @ M.T
        e = None if self.e is None else R @ self.e @ M.T
        eps = None if self.eps is None else R @ self.eps @ R.T
        return Material(self.name, self.rho, C, e, eps, dict(self.meta))

    def generalized(self) -> np.ndarray:
        """Generalised constitutive matrix in the thesis strain order.

        (6, 6) for elastic materials; (9, 9) ``[[C, e^T], [e, -eps]]`` acting on
        ``(eps_xx, eps_yy, eps_zz, g_xz, g_yz, g_xy, dphi/dx, dphi/dy, dphi/dz)``
        for piezoelectric ones.
        """
        P = THESIS_ORDER
        C = self.C[np.ix_(P, P)]
        if not self.piezoelectric:
            return C
        e = self.e[:, P]
        H = np.zeros((9, 9))
        H[:6, :6] = C
        H[:6, 6:] = e.T
        H[6:, :6] = e
        H[6:, 6:] = -self.eps
        return H


def isotropic(name, E, nu, rho) -> Material:
    return Material(name, rho, isotropic_stiffness(E, nu), meta={"E": E, "nu": nu})


def piezoelectric(name, rho, c: dict, e: dict, eps: dict, poling=(0.0, 0.0, 1.0)) -> Material:
    """A piezoelectric material from its constants in the material frame (3 = poling axis).

    ``c`` has c11, c12, c13, c33, c44 (Pa) and optionally c22 (= c11), c23 (= c13),
    c55 (= c44), c66 (= (c11 - c12)/2); ``e`` has e31, e33, e15 and optionally
    e32 (= e31), e24 (= e15) (C/m^2); ``eps`` has eps11, eps33 and optionally
    eps22 (= eps11) (F/m).  ``poling`` is the global direction of the material
    3-axis; a reversed poling is the opposite direction.
    """
    C = np.zeros((6, 6))
    c11, c12, c13, c33 = c["c11"], c["c12"], c["c13"], c["c33"]
    c22, c23 = c.get("c22", c11), c.get("c23", c13)
    C[0, 0], C[1, 1], C[2, 2] = c11, c22, c33
    C[0, 1] = C[1, 0] = c12
    C[0, 2] = C[2, 0] = c13
    C[1, 2] = C[2, 1] = c23
    C[3, 3] = c["c44"]
    C[4, 4] = c.get("c55", c["c44"])
    C[5, 5] = c.get("c66", (c11 - c12) / 2)
    E = np.zeros((3, 6))
    E[2, 0], E[2, 1], E[2, 2] = e["e31"], e.get("e32", e["e31"]), e["e33"]
    E[0, 4] = e["e15"]
    E[1, 3] = e.get("e24", e["e15"])
    P = np.diag([eps["eps11"], eps.get("eps22", eps["eps11"]), eps["eps33"]])
    mat = Material(name, rho, C, E, P)
    return mat.rotated(rotation_to(poling))


def smallest_eigenvalue(A: np.ndarray) -> float:
    """Smallest eigenvalue of the symmetric part of ``A`` relative to its largest magnitude
    (negative or about zero: not positive definite); ``-inf`` if it has a non-finite entry."""
    A = np.asarray(A, float)
    if not np.all(np.isfinite(A)):
        return -np.inf
    scale = np.abs(A).max()
    if scale == 0:
        return 0.0
    return float(np.linalg.eigvalsh((A + A.T) / (2 * scale)).min())


def check_material(mat: Material) -> str:
    """Why ``mat`` cannot be physical (``""`` if it can): its stiffness, and for a piezoelectric
    its permittivity, must be positive definite (a strain or a field of any shape stores
    positive energy), and every entry finite.

    References
    ----------
    Thesis eqs. 2.43-2.48 (the electric enthalpy is positive for positive definite C^E, eps^S).
    """
    if smallest_eigenvalue(mat.C) <= 1e-12:
        return "its elastic stiffness matrix is not positive definite (a strain would release energy)"
    if mat.piezoelectric:
        if not np.all(np.isfinite(mat.e)):
            return "its piezoelectric constants are not finite"
        if smallest_eigenvalue(mat.eps) <= 1e-12:
            return "its permittivity matrix is not positive definite"
    return ""
