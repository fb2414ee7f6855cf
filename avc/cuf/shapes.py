"""Lagrange shape functions: beam elements B2-B4 and section elements L3-L16.

Every element type is a small declarative object with its natural node
coordinates and a ``shape(points)`` method returning values and natural
derivatives, so that assembly is generic over them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def lagrange_1d(nodes: np.ndarray, xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """1D Lagrange polynomials on ``nodes`` and their derivatives at ``xi``.

    Returns arrays of shape (len(xi), len(nodes)).
    """
    nodes = np.asarray(nodes, float)
    xi = np.atleast_1d(np.asarray(xi, float))
    n = len(nodes)
    val = np.ones((len(xi), n))
    der = np.zeros((len(xi), n))
    for i in range(n):
        others = [k for k in range(n) if k != i]
        denom = np.prod(nodes[i] - nodes[others])
        for k in others:
            val[:, i] *= xi - nodes[k]
        for m in others:
            term = np.ones_like(xi)
            for k in others:
                if k != m:
                    term = term * (xi - nodes[k])
            der[:, i] += term
        val[:, i] /= denom
        der[:, i] /= denom
    return val, der


@dataclass(frozen=True)
class BeamElementType:
    """A 1D Lagrange beam element with ``n_nodes`` equally spaced nodes on [-1, 1]."""

    name: str
    n_nodes: int

    @property
    def nodes(self) -> np.ndarray:
        return np.linspace(-1.0, 1.0, self.n_nodes)

    def shape(self, xi):
        """Values N (nq, n) and derivatives dN/dxi (nq, n) at ``xi``."""
        return lagrange_1d(self.nodes, xi)

    def gauss_points(self, integration: str = "full") -> int:
        """Points of the Gauss rule: ``n`` integrates every product N_i N_j and
        N_i' N_j' of a straight element exactly; ``reduced`` uses ``n - 1``."""
        if integration == "full":
            return self.n_nodes
        if integration == "reduced":
            return max(1, self.n_nodes - 1)
        raise ValueError(f"unknown integration {integration!r}")


BEAM_ELEMENTS = {name: BeamElementType(name, n) for name, n in (("B2", 2), ("B3", 3), ("B4", 4))}


@dataclass(frozen=True)
class SectionElementType:
    """A 2D Lagrange cross-section element (quadrilateral or triangle).

    ``order`` is the polynomial order per direction (quads) or total order
    (triangles); ``corners`` the indices of the vertex nodes, counter-clockwise.
    """

    name: str
    kind: str  # "quad" or "tri"
    order: int

    @property
    def n_nodes(self) -> int:
        p = self.order
        return (p + 1) ** 2 if self.kind == "quad" else (p + 1) * (p + 2) // 2

    @property
    def nodes(self) -> np.ndarray:
        """Natural coordinates of the nodes (n_nodes, 2)."""
        p = self.order
        if self.kind == "quad":
            t = np.linspace(-1.0, 1.0, p + 1)
            a, b = np.meshgrid(t, t, indexing="ij")
            return np.column_stack([a.ravel(), b.ravel()])
        pts = [(i / p, j / p) for j in range(p + 1) for i in range(p + 1 - j)]
        return np.array(pts, float)

    @property
    def corners(self) -> list[int]:
        nat = self.nodes
        if self.kind == "quad":
            targets = [(-1, -1), (1, -1), (1, 1), (-1, 1)]
        else:
            targets = [(0, 0), (1, 0), (0, 1)]
        return [int(np.argmin(np.hypot(*(nat - t).T))) for t in targets]

    def shape(self, points):
        """Values (nq, n) and natural derivatives (nq, n, 2) at ``points`` (nq, 2)."""
        points = np.atleast_2d(np.asarray(points, float))
        if self.kind == "quad":
            t = np.linspace(-1.0, 1.0, self.order + 1)
            va, da = lagrange_1d(t, points[:, 0])
            vb, db = lagrange_1d(t, points[:, 1])
            n1 = self.order + 1
            val = (va[:, :, None] * vb[:, None, :]).reshape(len(points), n1 * n1)
            dxa = (da[:, :, None] * vb[:, None, :]).reshape(len(points), n1 * n1)
            dxb = (va[:, :, None] * db[:, None, :]).reshape(len(points), n1 * n1)
            return val, np.stack([dxa, dxb], axis=-1)
        return _triangle_shape(self.order, points)

    def quadrature_points(self, degree: int) -> int:
        """Gauss points per direction to integrate a polynomial of ``degree``
        per direction (quads) or total ``degree`` (triangles) exactly."""
        if self.kind == "quad":
            return degree // 2 + 1
        return (degree + 2) // 2 + 1


def _triangle_shape(p: int, points: np.ndarray):
    """Lagrange shape functions of order ``p`` on the unit triangle (area coordinates)."""
    a, b = points[:, 0], points[:, 1]
    lam = [1.0 - a - b, a, b]
    dlam = [(-1.0, -1.0), (1.0, 0.0), (0.0, 1.0)]
    nodes = [(i, j) for j in range(p + 1) for i in range(p + 1 - j)]
    val = np.ones((len(points), len(nodes)))
    der = np.zeros((len(points), len(nodes), 2))
    for n, (i, j) in enumerate(nodes):
        counts = (p - i - j, i, j)
        factors, dfactors = [], []
        for lk, dk, m in zip(lam, dlam, counts):
            f, df = _triangle_factor(lk, m, p)
            factors.append(f)
            dfactors.append((df * dk[0], df * dk[1]))
        val[:, n] = factors[0] * factors[1] * factors[2]
        for d in range(2):
            der[:, n, d] = (dfactors[0][d] * factors[1] * factors[2]
                            + factors[0] * dfactors[1][d] * factors[2]
                            + factors[0] * factors[1] * dfactors[2][d])
    return val, der


def _triangle_factor(lam, m, p):
    """prod_{k<m} (p*lam - k)/(k+1) and its derivative with respect to lam."""
    f = np.ones_like(lam)
    df = np.zeros_like(lam)
    for k in range(m):
        g = (p * lam - k) / (k + 1)
        df = df * g + f * p / (k + 1)
        f = f * g
    return f, df


SECTION_ELEMENTS = {
    "L3": SectionElementType("L3", "tri", 1),
    "L6": SectionElementType("L6", "tri", 2),
    "L4": SectionElementType("L4", "quad", 1),
    "L9": SectionElementType("L9", "quad", 2),
    "L16": SectionElementType("L16", "quad", 3),
}
