"""Cross-section meshes: rectangular regions meshed into Lagrange cells.

A section is a list of :class:`SectionCell`; each cell has one material
(thesis Section 2.2.6 requires one material per section element).  For a
Lagrange expansion the cells are the LE elements; for a Taylor expansion
they are the integration domains of the section integrals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from avc.cuf.quadrature import gauss_square, gauss_triangle
from avc.cuf.shapes import SECTION_ELEMENTS, SectionElementType


@dataclass
class SectionCell:
    """One section element: its type, node coordinates (n, 2) as (x, z), material, region."""

    etype: SectionElementType
    coords: np.ndarray
    material: str
    region: str

    def is_affine(self) -> bool:
        """True when the geometric map is affine (a straight-sided parallelogram or triangle)."""
        c = self.coords[self.etype.corners]
        if self.etype.kind == "tri":
            verts = c
            lin = _affine_nodes(self.etype, verts)
        else:
            if not np.allclose(c[0] + c[2], c[1] + c[3], atol=1e-12 * np.ptp(c)):
                return False
            lin = _affine_nodes(self.etype, c)
        return np.allclose(lin, self.coords, atol=1e-12 * max(np.ptp(c), 1e-300))

    def quadrature(self, degree: int):
        """Gauss points (natural), weights for a per-direction polynomial ``degree``.

        One more point per direction is used on non-affine cells.
        """
        n = self.etype.quadrature_points(degree)
        if not self.is_affine():
            n += 1
        return gauss_square(n) if self.etype.kind == "quad" else gauss_triangle(n)

    def map(self, points):
        """Physical points (nq, 2), Jacobian determinants (nq,), inverse Jacobians (nq, 2, 2),
        shape values (nq, n) and physical derivatives (nq, n, 2) at natural ``points``."""
        N, dN = self.etype.shape(points)
        X = N @ self.coords
        J = np.einsum("qna,nc->qca", dN, self.coords)  # J[q, c, a] = d x_c / d alpha_a
        det = J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0]
        if np.any(det <= 0):
            raise ValueError("section cell is inverted or degenerate (non-positive Jacobian)")
        Jinv = np.linalg.inv(J)
        dNx = np.einsum("qna,qac->qnc", dN, Jinv)
        return X, det, Jinv, N, dNx

    def contains(self, x: float, z: float, tol: float = 1e-9) -> np.ndarray | None:
        """Natural coordinates of (x, z) if the point lies in the cell (Newton), else None."""
        a = np.zeros(2) if self.etype.kind == "quad" else np.array([1 / 3, 1 / 3])
        target = np.array([x, z], float)
        scale = max(np.ptp(self.coords[:, 0]), np.ptp(self.coords[:, 1]))
        for _ in range(30):
            X, _det, Jinv, _N, _dN = self.map(a[None, :])
            r = target - X[0]
            a = a + Jinv[0] @ r
            if np.linalg.norm(r) < 1e-13 * scale:
                break
        eps = tol / scale
        if self.etype.kind == "quad":
            ok = np.all(np.abs(a) <= 1 + eps)
        else:
            ok = a[0] >= -eps and a[1] >= -eps and a[0] + a[1] <= 1 + eps
        return a if ok else None


def _affine_nodes(etype: SectionElementType, corners: np.ndarray) -> np.ndarray:
    nat = etype.nodes
    if etype.kind == "tri":
        return corners[0] + nat[:, :1] * (corners[1] - corners[0]) + nat[:, 1:] * (corners[2] - corners[0])
    a, b = nat[:, :1], nat[:, 1:]
    return (corners[0] * (1 - a) * (1 - b) + corners[1] * (1 + a) * (1 - b)
            + corners[2] * (1 + a) * (1 + b) + corners[3] * (1 - a) * (1 + b)) / 4


def mesh_rectangle(x, z, nx, nz, element, material, region) -> list[SectionCell]:
    """Mesh the rectangle ``x[0]..x[1]`` by ``z[0]..z[1]`` into ``nx`` by ``nz`` cells.

    Quadrilateral element types give ``nx * nz`` cells; triangles (L3, L6)
    split each quadrilateral along its diagonal into two.
    """
    etype = SECTION_ELEMENTS[element]
    xs = np.linspace(x[0], x[1], nx + 1)
    zs = np.linspace(z[0], z[1], nz + 1)
    cells = []
    for i in range(nx):
        for k in range(nz):
            c = np.array([[xs[i], zs[k]], [xs[i + 1], zs[k]], [xs[i + 1], zs[k + 1]], [xs[i], zs[k + 1]]])
            if etype.kind == "quad":
                cells.append(SectionCell(etype, _affine_nodes(etype, c), material, region))
            else:
                for tri in (c[[0, 1, 2]], c[[0, 2, 3]]):
                    cells.append(SectionCell(etype, _affine_nodes(etype, tri), material, region))
    return cells


def quad_cell(corners, element, material, region) -> SectionCell:
    """A single cell from four corners (counter-clockwise); higher-order nodes placed affinely."""
    etype = SECTION_ELEMENTS[element]
    if etype.kind != "quad":
        raise ValueError("quad_cell needs a quadrilateral element type")
    return SectionCell(etype, _affine_nodes(etype, np.asarray(corners, float)), material, region)


@dataclass
class Section:
    """A cross-section: its cells (one material each)."""

    name: str
    cells: list[SectionCell]

    def bbox(self) -> tuple[np.ndarray, np.ndarray]:
        pts = np.vstack([c.coords for c in self.cells])
        return pts.min(axis=0), pts.max(axis=0)

    def hanging_node(self, tol: float = 1e-9):
        """A node of one cell lying inside an edge of another cell without being one of its nodes
        (a non-conforming Lagrange mesh), as ((x, z), cell region, other region), or None."""
        pts = np.unique(np.round(np.vstack([c.coords for c in self.cells]) / tol).astype(np.int64), axis=0) * tol
        for cell in self.cells:
            corners = cell.coords[cell.etype.corners]
            own = cell.coords
            for a, b in zip(corners, np.roll(corners, -1, axis=0)):
                d = b - a
                length = np.hypot(*d)
                t = (pts - a) @ d / length**2
                dist = np.abs((pts[:, 0] - a[0]) * d[1] - (pts[:, 1] - a[1]) * d[0]) / length
                on_edge = (dist < tol) & (t > tol / length) & (t < 1 - tol / length)
                for p in pts[on_edge]:
                    if np.min(np.hypot(*(own - p).T)) > tol:
                        other = next(c.region for c in self.cells
                                     if np.min(np.hypot(*(c.coords - p).T)) <= tol)
                        return tuple(p), cell.region, other
        return None

    def locate(self, x: float, z: float):
        """(cell index, natural coordinates) of the first cell containing (x, z), or None."""
        for i, cell in enumerate(self.cells):
            lo, hi = cell.coords.min(axis=0), cell.coords.max(axis=0)
            span = max(hi[0] - lo[0], hi[1] - lo[1])
            if x < lo[0] - 1e-9 * span or x > hi[0] + 1e-9 * span or z < lo[1] - 1e-9 * span or z > hi[1] + 1e-9 * span:
                continue
            a = cell.contains(x, z)
            if a is not None:
                return i, a
        return None
