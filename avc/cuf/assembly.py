"""Fundamental nuclei and vectorised sparse assembly.

For beam element ``b`` (shape functions N_i(y)) and a group of section cells
sharing the same expansion terms F_tau(x, z), the stiffness block is

    K^{tau s i j} = sum_{a, c in (x, y, z)} Q^{ac} (int_l N_j^(a) N_i^(c) dy) (int_A F_s^(a) F_tau^(c) dA)

where ``Q^{ac} = B_a^T H B_c`` is the constitutive matrix seen by the
derivative directions ``a`` and ``c`` (B_a picks the strain components that
d/da of each field feeds), ``N^(y) = dN/dy`` and ``N^(x) = N^(z) = N``,
``F^(x) = dF/dx``, ``F^(z) = dF/dz`` and ``F^(y) = F``.  This is the
fundamental nucleus of thesis eq. 2.27 (eq. 2.50 with the potential as a
fourth field): the same code serves 3 and 4 fields per node, and nuclei of
different sizes add up as eq. 2.52 shows because each block is scattered
only to the fields its cells carry.

No Python loop runs over matrix entries: the blocks of all beam elements and
cell groups are formed with tensor products and scattered in one COO -> CSR
conversion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from avc.cuf.dofmap import DofMap
from avc.cuf.expansions import LagrangeExpansion, TaylorExpansion
from avc.cuf.materials import Material
from avc.cuf.quadrature import gauss_1d
from avc.cuf.section import Section
from avc.cuf.shapes import BeamElementType


def derivative_selectors(n_fields: int) -> np.ndarray:
    """B_a (3, n_strain, n_fields): generalised strain = sum_a B_a d(u)/da.

    Strains in the thesis order (xx, yy, zz, xz, yz, xy) (eq. 2.25), then the
    potential gradient (x, y, z) for four fields (eq. 2.41).
    """
    ns = 9 if n_fields == 4 else 6
    B = np.zeros((3, ns, n_fields))
    for a, pairs in enumerate((((0, 0), (3, 2), (5, 1)),     # d/dx: eps_xx<-ux, g_xz<-uz, g_xy<-uy
                               ((1, 1), (4, 2), (5, 0)),     # d/dy: eps_yy<-uy, g_yz<-uz, g_xy<-ux
                               ((2, 2), (3, 0), (4, 1)))):   # d/dz: eps_zz<-uz, g_xz<-ux, g_yz<-uy
        for strain, fieldi in pairs:
            B[a, strain, fieldi] = 1.0
        if n_fields == 4:
            B[a, 6 + a, 3] = 1.0
    return B


def derivative_moduli(material: Material) -> np.ndarray:
    """Q^{ac} = B_a^T H B_c, shape (3, 3, f, f)."""
    B = derivative_selectors(material.n_fields)
    return np.einsum("aip,ij,cjq->acpq", B, material.generalized(), B)


@dataclass
class BeamMesh:
    """Beam elements along y: node coordinates, connectivity, section of each element."""

    etype: BeamElementType
    y: np.ndarray          # (n_beam_nodes,)
    conn: np.ndarray       # (n_elements, n_nodes_per_element)
    section: list[str]     # section name of each element

    @classmethod
    def from_breaks(cls, etype: BeamElementType, breaks, sections):
        breaks = np.asarray(breaks, float)
        n_el = len(breaks) - 1
        nb = etype.n_nodes
        ys = [breaks[0]]
        for e in range(n_el):
            ys.extend(np.linspace(breaks[e], breaks[e + 1], nb)[1:])
        conn = np.arange(n_el)[:, None] * (nb - 1) + np.arange(nb)[None, :]
        return cls(etype, np.array(ys), conn, list(sections))

    def integrals(self, integration: str = "full"):
        """L (B, 3, 3, nb, nb) with L[b, a, c, j, i] = int N_j^(a) N_i^(c) dy, and L0 = int N_j N_i dy."""
        xi, w = gauss_1d(self.etype.gauss_points(integration))
        N, dN = self.etype.shape(xi)
        ye = self.y[self.conn]
        J = (ye[:, -1] - ye[:, 0]) / 2.0
        nd = np.empty((len(J), 3) + N.shape)
        nd[:, 0] = N
        nd[:, 1] = dN[None] / J[:, None, None]
        nd[:, 2] = N
        L = np.einsum("q,b,baqj,bcqi->bacji", w, J, nd, nd)
        L0 = np.einsum("q,b,qj,qi->bji", w, J, N, N)
        return L, L0

    def locate(self, y: float, tol: float = 1e-12):
        """[(element, natural coordinate)] of the elements containing ``y`` (one or two)."""
        ye = self.y[self.conn]
        lo, hi = ye[:, 0], ye[:, -1]
        span = max(self.y.max() - self.y.min(), 1e-300)
        hits = np.flatnonzero((y >= lo - tol * span) & (y <= hi + tol * span))
        return [(int(b), float(np.clip(2 * (y - lo[b]) / (hi[b] - lo[b]) - 1, -1, 1))) for b in hits]


@dataclass
class CellGroups:
    """Section cells sharing expansion terms, stacked: pids (G, m), fields f, T (G,3,3,f,f,m,m), T0 (G,m,m)."""

    pids: np.ndarray
    n_fields: int
    T: np.ndarray
    T0: np.ndarray


class SectionPoints:
    """Registry of section points (Lagrange nodes, merged by coordinates) or Taylor terms."""

    def __init__(self, expansion, tol: float):
        self.expansion = expansion
        self.tol = tol
        self._index: dict[tuple[int, int], int] = {}
        self.coords: list[tuple[float, float]] = []

    def ids(self, coords: np.ndarray) -> np.ndarray:
        keys = np.round(np.asarray(coords) / self.tol).astype(np.int64)
        out = np.empty(len(keys), np.int64)
        for n, key in enumerate(map(tuple, keys)):
            pid = self._index.get(key)
            if pid is None:
                pid = self._index[key] = len(self.coords)
                self.coords.append(tuple(coords[n]))
            out[n] = pid
        return out

    @property
    def count(self) -> int:
        if isinstance(self.expansion, TaylorExpansion):
            return self.expansion.n_terms
        return len(self.coords)


def _cell_functions(cell, expansion, center, scale):
    """Quadrature weights and (F, Fx, Fz) of the expansion on one cell."""
    if isinstance(expansion, TaylorExpansion):
        pts, w = cell.quadrature(expansion.quadrature_degree())
        X, det, _Jinv, _N, _dN = cell.map(pts)
        F, Fx, Fz = expansion.evaluate(X[:, 0], X[:, 1], center, scale)
    else:
        pts, w = cell.quadrature(2 * cell.etype.order)
        _X, det, _Jinv, F, dNx = cell.map(pts)
        Fx, Fz = dNx[..., 0], dNx[..., 1]
    return w * det, F, Fx, Fz


def section_groups(section: Section, expansion, materials: dict, points: SectionPoints,
                   center, scale, count=None) -> list[CellGroups]:
    """Section integrals of every cell, combined with its material into cell groups.

    Taylor cells of equal field count share all terms and are summed into one
    group; Lagrange cells form one group each (stacked by node and field count).
    ``count``: a :class:`avc.progress.Counter` of the cells integrated.
    """
    entries = []
    for cell in section.cells:
        if count is not None:
            count.add()
        mat = materials[cell.material]
        wq, F, Fx, Fz = _cell_functions(cell, expansion, center, scale)
        fd = np.stack([Fx, F, Fz])                      # F^(a) for a = x, y, z
        S = np.einsum("q,aqs,cqt->acst", wq, fd, fd)
        S0 = np.einsum("q,qs,qt->st", wq, F, F)
        Q = derivative_moduli(mat)
        T = np.einsum("acpq,acst->acpqst", Q, S)
        if isinstance(expansion, TaylorExpansion):
            pids = np.arange(expansion.n_terms)
        else:
            pids = points.ids(cell.coords)
        entries.append((pids, mat.n_fields, T, mat.rho * S0))
    groups: dict[tuple, list] = {}
    for pids, f, T, T0 in entries:
        key = (f, len(pids)) if isinstance(expansion, LagrangeExpansion) else (f, "taylor")
        groups.setdefault(key, []).append((pids, T, T0))
    out = []
    for (f, kind), items in groups.items():
        if kind == "taylor":
            g = CellGroups(items[0][0][None], f, sum(i[1] for i in items)[None], sum(i[2] for i in items)[None])
        else:
            g = CellGroups(np.stack([i[0] for i in items]), f,
                           np.stack([i[1] for i in items]), np.stack([i[2] for i in items]))
        # exact zeros where the section's symmetry cancels the integrals; the threshold is relative
        # to each field pair's block (elastic and dielectric moduli differ by ~1e19)
        g.T[np.abs(g.T) < 1e-13 * np.abs(g.T).max(axis=(0, 1, 2, 5, 6), keepdims=True)] = 0.0
        g.T0[np.abs(g.T0) < 1e-13 * np.abs(g.T0).max()] = 0.0
        out.append(g)
    return out


@dataclass
class Assembly:
    """Assembled global matrices (all DOFs, potentials included) and the DOF map."""

    K: sp.csr_matrix
    M: sp.csr_matrix
    dofmap: DofMap
    section_center: np.ndarray
    section_scale: np.ndarray
    points: SectionPoints
    node_keys: np.ndarray      # sorted beam_node * points.count + section point id

    def nodes(self, beam_nodes, pids) -> np.ndarray:
        """Global node indices of (beam node, section point) pairs (broadcast)."""
        keys = np.asarray(beam_nodes) * self.points.count + np.asarray(pids)
        idx = np.searchsorted(self.node_keys, keys)
        if np.any(idx >= len(self.node_keys)) or np.any(self.node_keys[np.minimum(idx, len(self.node_keys) - 1)] != keys):
            raise KeyError("node not in the mesh")
        return idx

    def cell_pids(self, cell) -> np.ndarray:
        """Section point ids of a cell's expansion functions."""
        if isinstance(self.points.expansion, TaylorExpansion):
            return np.arange(self.points.expansion.n_terms)
        return self.points.ids(cell.coords)

    def cell_functions(self, cell, natural_points):
        """Physical points (nq, 2) and expansion values F (nq, m) of a cell at natural points."""
        X, _det, _Jinv, N, _dN = cell.map(natural_points)
        if isinstance(self.points.expansion, TaylorExpansion):
            F, _Fx, _Fz = self.points.expansion.evaluate(X[:, 0], X[:, 1], self.section_center,
                                                         self.section_scale)
            return X, F
        return X, N


def assemble(beam: BeamMesh, sections: dict[str, Section], expansion, materials: dict,
             integration: str = "full", tol: float = 1e-9) -> Assembly:
    """Assemble the global stiffness and mass matrices of a CUF beam structure.

    Progress (:class:`avc.progress.Counter`, shown inside a call that shows progress): the section
    cells integrated, then the beam elements assembled, then the sparse conversion.
    """
    from avc.progress import Counter
    used = {name: sections[name] for name in dict.fromkeys(beam.section)}
    with Counter("FEM assembly", total=sum(len(s.cells) for s in used.values()) + len(beam.section),
                 unit="element") as count:
        return _assemble(beam, used, expansion, materials, integration, tol, count)


def _assemble(beam, used, expansion, materials, integration, tol, count) -> Assembly:
    points = SectionPoints(expansion, tol)
    lo = np.min([s.bbox()[0] for s in used.values()], axis=0)
    hi = np.max([s.bbox()[1] for s in used.values()], axis=0)
    center, scale = (lo + hi) / 2, np.maximum((hi - lo) / 2, 1e-300)
    count.note("section integrals")
    groups = {name: section_groups(s, expansion, materials, points, center, scale, count)
              for name, s in used.items()}
    P = points.count
    nb = beam.etype.n_nodes
    sec_of_el = np.array(beam.section)

    # nodes: (beam node, section point) pairs, and which of them carry a potential
    keys, piezo_keys = [], []
    for name, glist in groups.items():
        els = np.flatnonzero(sec_of_el == name)
        bnodes = beam.conn[els].ravel()
        for g in glist:
            k = (bnodes[:, None] * P + g.pids.ravel()[None, :]).ravel()
            keys.append(k)
            if g.n_fields == 4:
                piezo_keys.append(k)
    node_keys = np.unique(np.concatenate(keys))
    has_phi = np.zeros(len(node_keys), bool)
    if piezo_keys:
        has_phi[np.searchsorted(node_keys, np.unique(np.concatenate(piezo_keys)))] = True
    nfields = np.where(has_phi, 4, 3)
    offset = np.concatenate([[0], np.cumsum(nfields)[:-1]])
    n_dofs = int(nfields.sum())

    node_beam = node_keys // P
    node_pid = node_keys % P
    xyz = np.full((len(node_keys), 3), np.nan)
    xyz[:, 1] = beam.y[node_beam]
    term = np.full((len(node_keys), 2), -1, np.int64)
    if isinstance(expansion, TaylorExpansion):
        term[:] = np.array(expansion.exponents)[node_pid]
    else:
        pc = np.array(points.coords)
        xyz[:, 0], xyz[:, 2] = pc[node_pid, 0], pc[node_pid, 1]
    dofmap = DofMap(node_beam, xyz, term, nfields, offset)

    L, L0 = beam.integrals(integration)
    count.note("beam elements")
    rows, cols, vals = [], [], []
    mrows, mcols, mvals = [], [], []
    for name, glist in groups.items():
        els = np.flatnonzero(sec_of_el == name)
        Lb, L0b = L[els], L0[els]
        conn = beam.conn[els]
        for g in glist:
            G, m = g.pids.shape
            f = g.n_fields
            nodes = np.searchsorted(node_keys, conn[:, None, :, None] * P + g.pids[None, :, None, :])
            dof = (offset[nodes][..., None] + np.arange(f)).astype(np.int32)    # (B, G, nb, m, f)
            B = len(els)
            nloc = nb * m * f
            dof = dof.reshape(B, G, nloc)
            # stiffness: K[B,G,j,s,x,i,t,y] = sum_ac T[G,a,c,x,y,s,t] L[B,a,c,j,i]
            Kl = np.tensordot(Lb.reshape(B, 9, nb * nb), g.T.reshape(G, 9, -1), axes=([1], [1]))
            Kl = Kl.reshape(B, nb, nb, G, f, f, m, m).transpose(0, 3, 1, 6, 4, 2, 7, 5)
            _scatter(rows, cols, vals, dof.reshape(B * G, nloc), Kl.reshape(-1))
            # mass on the three displacement fields
            Ml = np.einsum("Gst,Bji->BGjsit", g.T0, L0b)
            mdof = (offset[nodes][..., None] + np.arange(3)).astype(np.int32).reshape(B, G, nb, m, 3)
            mdof = np.moveaxis(mdof, -1, 2).reshape(B, G, 3, nb * m)
            nm = nb * m
            Mv = np.broadcast_to(Ml.reshape(B, G, 1, nm, nm), (B, G, 3, nm, nm))
            _scatter(mrows, mcols, mvals, mdof.reshape(B * G * 3, nm), Mv.reshape(-1))
        count.add(len(els))
    count.note(f"sparse K and M, {n_dofs} DOFs")
    K = _coo_to_csr(rows, cols, vals, n_dofs)
    M = _coo_to_csr(mrows, mcols, mvals, n_dofs)
    return Assembly(K, M, dofmap, center, scale, points, node_keys)


def _scatter(rows, cols, vals, dof, local):
    """Queue the non-zero entries of dense local blocks: ``local`` is the flattened
    (n_blocks, nloc, nloc) array and ``dof`` (n_blocks, nloc) the global indices."""
    nloc = dof.shape[1]
    blocks = local.reshape(-1, nloc, nloc)
    mask = blocks != 0
    rows.append(np.broadcast_to(dof[:, :, None], blocks.shape)[mask])
    cols.append(np.broadcast_to(dof[:, None, :], blocks.shape)[mask])
    vals.append(blocks[mask])


def _coo_to_csr(rows, cols, vals, n):
    r = np.concatenate(rows)
    c = np.concatenate(cols)
    v = np.concatenate(vals)
    A = sp.coo_matrix((v, (r, c)), shape=(n, n)).tocsr()
    A.sum_duplicates()
    return A
