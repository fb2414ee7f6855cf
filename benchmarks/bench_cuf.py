"""Assembly and modal-solve times of the CUF FEM (issue 2), against a per-entry Python assembly.

The baseline is the straightforward implementation of thesis eq. 2.27: loops over beam
elements, section cells, expansion terms tau, s and beam nodes i, j, each 3x3 nucleus
computed from Gauss sums (numpy dot products) and written entry by entry into a
dict-of-keys matrix.
It is timed on the first section cell of the first beam element and scaled by the
number of (element, cell) pairs (it is linear in them); its block is checked against the
vectorised assembly of the same pair.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from benchmarks._report import best_time, table, write_section
from avc.cuf.assembly import assemble, derivative_moduli
from avc.cuf.expansions import TaylorExpansion
from avc.cuf.quadrature import gauss_1d
from avc.cuf.structure import load_structure

CASES = [("box beam TE11 (Table 1)", "models/box_beam.toml", [("section.expansion", "TE11")]),
         ("box beam LE 8 L9", "models/box_beam.toml", []),
         ("aluminium plate LE 12 L9 x 11 B3", "models/aluminium_plate.toml", [])]


def naive_first_cell(beam, cell, material, expansion, asm):
    """Per-entry assembly of one (beam element, section cell) pair into the numbering of ``asm``
    (the vectorised assembly of that pair alone): returns (seconds, matrix)."""
    t0 = time.perf_counter()
    n = asm.dofmap.n_dofs
    K = sp.dok_matrix((n, n))
    b = 0
    xi, wq = gauss_1d(beam.etype.n_nodes)
    N, dN = beam.etype.shape(xi)
    ye = beam.y[beam.conn[b]]
    J = (ye[-1] - ye[0]) / 2
    Q = derivative_moduli(material)
    degree = expansion.quadrature_degree() if isinstance(expansion, TaylorExpansion) else 2 * cell.etype.order
    pts, wc = cell.quadrature(degree)
    X, det, _Ji, Nc, dNc = cell.map(pts)
    _X, F = asm.cell_functions(cell, pts)
    if isinstance(expansion, TaylorExpansion):
        _F, Fx, Fz = expansion.evaluate(X[:, 0], X[:, 1], asm.section_center, asm.section_scale)
    else:
        Fx, Fz = dNc[..., 0], dNc[..., 1]
    pids = asm.cell_pids(cell)
    m = len(pids)
    wd = wc * det
    nd = [(N[:, j], dN[:, j] / J, N[:, j]) for j in range(beam.etype.n_nodes)]
    for s_ in range(m):
        for t in range(m):
            fs = (Fx[:, s_], F[:, s_], Fz[:, s_])
            ft = (Fx[:, t], F[:, t], Fz[:, t])
            S = [[float(np.dot(wd * fs[a], ft[c])) for c in range(3)] for a in range(3)]
            for j in range(beam.etype.n_nodes):
                for i in range(beam.etype.n_nodes):
                    L = [[float(np.dot(wq * J * nd[j][a], nd[i][c])) for c in range(3)] for a in range(3)]
                    nj = asm.nodes(beam.conn[b][j], pids[s_])
                    ni = asm.nodes(beam.conn[b][i], pids[t])
                    for x in range(3):
                        for y in range(3):
                            v = sum(Q[a, c, x, y] * L[a][c] * S[a][c] for a in range(3) for c in range(3))
                            if v != 0.0:
                                K[asm.dofmap.node_offset[nj] + x, asm.dofmap.node_offset[ni] + y] += v
    return time.perf_counter() - t0, K.tocsr()


def main():
    rows = []
    for label, path, ov in CASES:
        s = load_structure(path, ov)
        spec, sec, beam = s.spec, s.sections, s.beam
        t_asm = best_time(lambda: assemble(beam, sec, s.expansion, s.materials, spec["beam"]["integration"]), repeat=3)
        t_modal = best_time(lambda: s.modal(10), repeat=2)
        # the baseline on one (element, cell) pair, against the vectorised assembly of that pair
        one = type(beam)(beam.etype, beam.y, beam.conn[:1], beam.section[:1])
        name = beam.section[0]
        cell = sec[name].cells[0]
        sub = assemble(one, {name: type(sec[name])(name, [cell])}, s.expansion, s.materials,
                       spec["beam"]["integration"])
        t_naive1, K1 = naive_first_cell(one, cell, s.materials[cell.material], s.expansion, sub)
        t_naive = t_naive1 * sum(len(sec[nm].cells) for nm in beam.section)
        diff = abs(K1 - sub.K).max() / abs(sub.K).max()
        assert diff < 1e-10, diff
        rows.append([label, s.n_dofs, f"{s.K.nnz:,}", f"{t_asm:.3f}", f"{t_modal:.3f}", f"{t_naive:.1f}",
                     f"{t_naive / t_asm:.0f}x", f"{diff:.0e}"])
        print(rows[-1], flush=True)
    body = ("Assembly of K and M (all DOFs) and the first 10 modes by sparse shift-invert. The baseline is "
            "a per-entry Python assembly of eq. 2.27 (loops over cells, terms and nodes, Gauss sums by dot "
            "products, dict-of-keys matrix), timed on one (beam element, section cell) pair and scaled by "
            "the number of pairs; its block agrees with the vectorised one to the relative difference shown.\n\n" +
            table(["model", "DOFs", "nnz(K)", "assembly (s)", "10 modes (s)", "per-entry baseline (s)",
                   "speed-up", "block diff"], rows))
    write_section("bench_cuf", "CUF FEM assembly and modal solve (issue 2)", body)


if __name__ == "__main__":
    main()
