"""Export of the mesh and mode shapes to VTK (ParaView) or gmsh through meshio."""

from __future__ import annotations

import numpy as np

from avc.cuf.sampling import sample
from avc.io.files import atomic_path


def lattice_mesh(structure, n_cell: int | None = None):
    """Points, hexahedral/wedge cells and the sampling of a visualisation lattice.

    Each (beam element, section cell) block is sampled on a lattice of the
    beam element's nodes times ``n_cell`` points per section direction
    (default: the section element's nodes, or 5 for Taylor expansions).
    """
    if n_cell is None:
        n_cell = 5 if structure.dofmap.taylor else max(c.etype.order for s in structure.sections.values()
                                                       for c in s.cells) + 1
    nb = structure.beam.etype.n_nodes
    smp = sample(structure, "lattice", n_beam=nb, n_cell=n_cell)
    hexes, wedges = [], []
    for start, B, ng, kind, n in smp.blocks:
        idx = start + np.arange(B * ng * n * n).reshape(B, ng, n, n)
        a = idx[:, :-1, :-1, :-1]
        b = idx[:, :-1, 1:, :-1]
        c = idx[:, :-1, 1:, 1:]
        d = idx[:, :-1, :-1, 1:]
        a2, b2, c2, d2 = (v + (idx[:, 1:2, 0, 0] - idx[:, 0:1, 0, 0])[:, :, None, None] for v in (a, b, c, d))
        if kind == "quad":
            hexes.append(np.stack([a, b, c, d, a2, b2, c2, d2], axis=-1).reshape(-1, 8))
        else:  # collapsed lattice of a triangle: keep the non-degenerate half as wedges
            wedges.append(np.stack([a, b, d, a2, b2, d2], axis=-1).reshape(-1, 6))
    cells = []
    if hexes:
        cells.append(("hexahedron", np.vstack(hexes)))
    if wedges:
        cells.append(("wedge", np.vstack(wedges)))
    return smp.xyz, cells, smp


def write_mesh(structure, path, shapes=None, names=None, frequencies=None):
    """Write the structure (and mode shapes as point vectors) to ``path`` (.vtu, .vtk, .msh, ...)."""
    import meshio
    points, cells, smp = lattice_mesh(structure)
    point_data = {}
    if shapes is not None:
        U = smp.displacements(np.asarray(shapes).reshape(structure.n_dofs, -1))
        for k in range(U.shape[2]):
            label = names[k] if names else f"mode_{k + 1}"
            point_data[label] = U[:, :, k]
    mesh = meshio.Mesh(points, cells, point_data=point_data)
    with atomic_path(path) as tmp:
        meshio.write(str(tmp), mesh, file_format=_format(path))
    return path


def _format(path) -> str:
    suffix = str(path).rsplit(".", 1)[-1].lower()
    return {"vtu": "vtu", "vtk": "vtk", "msh": "gmsh", "xdmf": "xdmf"}.get(suffix, "vtu")
