"""Evaluate the displacement field at points of the structure.

A *sampling* is a set of points, one block per (beam element, section cell),
at given natural coordinates, with the sparse matrix that maps the DOF
vector to (ux, uy, uz) at every point.  Mode classification uses Gauss
points (with their mass weights); exports and pictures use lattices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from avc.cuf.quadrature import gauss_1d, gauss_square, gauss_triangle


@dataclass
class Sampling:
    xyz: np.ndarray            # (npts, 3)
    weight: np.ndarray         # (npts,) rho * dV at Gauss points (zeros for lattices)
    slice_id: np.ndarray       # (npts,) beam element * n_beam_points + beam point
    interp: sp.csr_matrix      # (3 * npts, n_dofs): rows p*3 + field
    blocks: list               # (first point, n_beam_points, cell kind, points per cell direction)

    def displacements(self, u: np.ndarray) -> np.ndarray:
        """(npts, 3) displacements for a DOF vector ``u`` (or (npts, 3, k) for k vectors)."""
        out = self.interp @ u
        return out.reshape(len(self.xyz), 3, *np.shape(u)[1:])


def _cell_rule(cell, kind, n):
    if kind == "gauss":
        return gauss_square(n) if cell.etype.kind == "quad" else gauss_triangle(n)
    t = np.linspace(-1, 1, n) if cell.etype.kind == "quad" else np.linspace(0, 1, n)
    a, b = np.meshgrid(t, t, indexing="ij")
    pts = np.column_stack([a.ravel(), b.ravel()])
    if cell.etype.kind == "tri":
        pts[:, 0] *= 1 - pts[:, 1]  # collapsed lattice
    return pts, np.zeros(len(pts))


def sample(structure, kind: str = "gauss", n_beam: int = 2, n_cell: int = 2) -> Sampling:
    """Sample the structure at Gauss points (``kind='gauss'``) or lattice points (``'lattice'``)."""
    asm, beam, dm = structure.assembly, structure.beam, structure.dofmap
    if kind == "gauss":
        xi, wb = gauss_1d(n_beam)
    else:
        xi, wb = np.linspace(-1, 1, n_beam), np.zeros(n_beam)
    Nb, _ = beam.etype.shape(xi)
    ye = beam.y[beam.conn]
    Jb = (ye[:, -1] - ye[:, 0]) / 2
    sec_of_el = np.array(beam.section)
    xyz, weight, slice_id, rows, cols, vals, blocks = [], [], [], [], [], [], []
    start = 0
    for name, section in structure.sections.items():
        els = np.flatnonzero(sec_of_el == name)
        if len(els) == 0:
            continue
        for cell in section.cells:
            pts, wc = _cell_rule(cell, kind, n_cell)
            X, det, _Jinv, _N, _dN = cell.map(pts)
            _X, F = asm.cell_functions(cell, pts)
            pids = asm.cell_pids(cell)
            nodes = asm.nodes(beam.conn[els][:, :, None], pids[None, None, :])   # (B, nb, m)
            B, ng, nq = len(els), len(xi), len(pts)
            yg = Nb @ ye[els].T                                                   # (ng, B)
            p = start + np.arange(B * ng * nq).reshape(B, ng, nq)
            xyz.append(np.column_stack([np.broadcast_to(X[None, None, :, 0], (B, ng, nq)).ravel(),
                                        np.broadcast_to(yg.T[:, :, None], (B, ng, nq)).ravel(),
                                        np.broadcast_to(X[None, None, :, 1], (B, ng, nq)).ravel()]))
            rho = structure.materials[cell.material].rho
            weight.append((rho * Jb[els][:, None, None] * wb[None, :, None] * (wc * det)[None, None, :]).ravel())
            slice_id.append(np.broadcast_to((els[:, None] * ng + np.arange(ng)[None, :])[:, :, None],
                                            (B, ng, nq)).ravel())
            W = Nb[None, :, None, :, None] * F[None, None, :, None, :]            # (1, ng, nq, nb, m)
            for f in range(3):
                d = dm.dofs(nodes, f)                                              # (B, nb, m)
                rows.append(np.broadcast_to((p * 3 + f)[:, :, :, None, None], (B, ng, nq) + d.shape[1:]).ravel())
                cols.append(np.broadcast_to(d[:, None, None, :, :], (B, ng, nq) + d.shape[1:]).ravel())
                vals.append(np.broadcast_to(W, (B, ng, nq) + d.shape[1:]).ravel())
            blocks.append((start, B, ng, cell.etype.kind, n_cell))
            start += B * ng * nq
    interp = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                           shape=(3 * start, dm.n_dofs))
    return Sampling(np.vstack(xyz), np.concatenate(weight), np.concatenate(slice_id), interp, blocks)
