"""The size of a model before it is meshed, and the checks of its section regions.

:func:`check_model` runs on a validated specification, before any section is meshed or any
matrix allocated:

* the beam's element count, then the section elements, then the DOFs and the values the
  assembly holds (element blocks and section integrals, :func:`estimate`) are compared with
  the limits of :mod:`avc.io.limits` (``AVC_MAX_DOFS``, ``AVC_MAX_SECTION_CELLS``,
  ``AVC_MAX_MATRIX_ENTRIES``);
* regions that overlap in the cross-section (their material would be counted twice) are
  refused, and so is, for a Lagrange expansion, a region that touches no other region of
  the model (its elements would float free, a singular stiffness).

References
----------
Thesis Sections 2.2.3-2.2.6 (the CUF beam element: beam nodes times section points, the
fundamental nucleus per pair of expansion terms and beam nodes); ``docs/limits.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from avc.cuf.expansions import TaylorExpansion
from avc.cuf.shapes import BEAM_ELEMENTS, SECTION_ELEMENTS
from avc.io import limits


@dataclass
class SizeEstimate:
    """DOFs, section elements and assembly values (the arrays of :func:`avc.cuf.assembly.assemble`)."""

    dofs: int
    cells: int
    entries: int


def beam_elements(spec) -> int:
    """Number of beam elements, from ``breaks`` or ``elements``."""
    beam = spec["beam"]
    return len(beam["breaks"]) - 1 if beam["breaks"] is not None else int(beam["elements"])


def active_regions(regions, breaks) -> np.ndarray:
    """(n_regions, n_elements) boolean: region present in the section of beam element e."""
    mids = (np.asarray(breaks[:-1]) + np.asarray(breaks[1:])) / 2
    act = np.ones((len(regions), len(mids)), bool)
    for i, r in enumerate(regions):
        if r["y"] is not None:
            act[i] = (r["y"][0] <= mids) & (mids <= r["y"][1])
    return act


def _cells(r) -> int:
    return r["nx"] * r["nz"] * (2 if SECTION_ELEMENTS[r["element"]].kind == "tri" else 1)


def _lattice(r) -> np.ndarray:
    """The section nodes of a meshed region (integer keys of rounded coordinates)."""
    p = SECTION_ELEMENTS[r["element"]].order
    xs = np.linspace(r["x"][0], r["x"][1], p * r["nx"] + 1)
    zs = np.linspace(r["z"][0], r["z"][1], p * r["nz"] + 1)
    X, Z = np.meshgrid(xs, zs, indexing="ij")
    return np.column_stack([X.ravel(), Z.ravel()])


def estimate(spec, regions, breaks, expansion, piezo: set) -> SizeEstimate:
    """DOFs and assembly values of the structure, without meshing it.

    For each distinct section (set of active regions) used by ``B`` beam elements of ``nb``
    nodes, a cell of ``m`` expansion functions and ``f`` fields per node gives a dense block
    of ``(nb m f)^2`` stiffness and ``3 (nb m)^2`` mass values per beam element, and a section
    integral of ``9 f^2 m^2`` values (a Taylor expansion sums its cells into one block per
    field count).  Shared section nodes are counted once.
    """
    nb = BEAM_ELEMENTS[spec["beam"]["element"]].n_nodes
    act = active_regions(regions, breaks)
    sets, inverse, counts = np.unique(act.T, axis=0, return_inverse=True, return_counts=True)
    taylor = isinstance(expansion, TaylorExpansion)
    dofs_per_node, entries, cells = [], 0, 0
    for S, B in zip(sets, counts):
        members = [regions[i] for i in np.flatnonzero(S)]
        fields = [4 if r["material"] in piezo else 3 for r in members]
        n_cells = sum(_cells(r) for r in members)
        cells += n_cells
        if taylor:
            m = expansion.n_terms
            groups = set(fields)
            entries += B * sum((nb * m * f) ** 2 + 3 * (nb * m) ** 2 for f in groups)
            entries += sum(_cells(r) * 9 * f * f * m * m for r, f in zip(members, fields))
            dofs_per_node.append(m * max(fields))
        else:
            for r, f in zip(members, fields):
                m = SECTION_ELEMENTS[r["element"]].n_nodes
                entries += _cells(r) * (B * ((nb * m * f) ** 2 + 3 * (nb * m) ** 2) + 9 * f * f * m * m)
            lattices = [_lattice(r) for r in members]
            pts = np.vstack(lattices)
            tol = 1e-9 * max(np.ptp(pts[:, 0]), np.ptp(pts[:, 1]), 1e-300)
            _keys, where = np.unique(np.round(pts / tol).astype(np.int64), axis=0, return_inverse=True)
            is_piezo = np.repeat([f == 4 for f in fields], [len(p) for p in lattices])
            with_phi = np.bincount(where.ravel(), weights=is_piezo) > 0
            dofs_per_node.append(3 * len(with_phi) + int(with_phi.sum()))
    per_element = np.asarray(dofs_per_node)[inverse.ravel()]
    dofs = int(per_element.sum() * (nb - 1) + per_element[0])
    return SizeEstimate(dofs, cells, int(entries))


def check_model(spec, regions, breaks_fn, expansion, piezo: set, err) -> np.ndarray:
    """Check the size of the model and its regions before meshing; returns the beam breaks.

    ``breaks_fn()`` computes the element boundaries (only once their number is known to be
    within the limits).  Errors go through ``err(message, key)``; a size above a limit is a
    :class:`~avc.io.limits.ResourceLimitError` naming the key that asked for it.
    """
    file = spec.get("_file")
    nb = BEAM_ELEMENTS[spec["beam"]["element"]].n_nodes
    n_el = beam_elements(spec)
    limits.check("dofs", 3 * (n_el * (nb - 1) + 1), "the beam mesh", file=file,
                 key="beam.elements" if spec["beam"]["breaks"] is None else "beam.breaks")
    cells = sum(_cells(r) for r in regions)
    limits.check("cells", cells, "the cross-section", file=file, key=_largest(regions))
    breaks = breaks_fn()
    act = active_regions(regions, breaks)
    _check_overlaps(regions, act, err)
    if not isinstance(expansion, TaylorExpansion):
        _check_connected(regions, act, err)
    size = estimate(spec, regions, breaks, expansion, piezo)
    key = "section.expansion" if isinstance(expansion, TaylorExpansion) else _largest(regions)
    limits.check("cells", size.cells, "the sections of the model", file=file, key=key)
    limits.check("dofs", size.dofs, "the model", file=file, key=key)
    limits.check("entries", size.entries, f"assembling the model ({size.dofs:,} DOFs)", file=file,
                 key=key)
    return breaks


def _largest(regions) -> str:
    """The key of the region with the most section elements (the likeliest cause of a big mesh)."""
    r = max(regions, key=_cells)
    return r.get("nx_key", f"{r['key']}.nx") if r["nx"] >= r["nz"] else f"{r['key']}.nz"


def _boxes(regions):
    box = np.array([[r["x"][0], r["x"][1], r["z"][0], r["z"][1]] for r in regions], float)
    scale = max(np.ptp(box[:, :2]), np.ptp(box[:, 2:]), 1e-300)
    return box, 1e-9 * scale


def _check_overlaps(regions, act, err):
    """Two regions present in one beam element may not share area in the cross-section."""
    box, tol = _boxes(regions)
    ox = np.minimum(box[:, None, 1], box[None, :, 1]) - np.maximum(box[:, None, 0], box[None, :, 0])
    oz = np.minimum(box[:, None, 3], box[None, :, 3]) - np.maximum(box[:, None, 2], box[None, :, 2])
    together = (act.astype(np.int32) @ act.T.astype(np.int32)) > 0
    clash = (ox > tol) & (oz > tol) & together
    np.fill_diagonal(clash, False)
    if clash.any():
        i, j = (int(v) for v in np.argwhere(clash)[0])
        err(f"region {regions[j]['name']!r} overlaps {regions[i]['name']!r} ({regions[i]['key']}) in the "
            f"cross-section over x = {max(box[i, 0], box[j, 0]):g} to {min(box[i, 1], box[j, 1]):g} m, "
            f"z = {max(box[i, 2], box[j, 2]):g} to {min(box[i, 3], box[j, 3]):g} m: the material there "
            "would be counted twice", regions[j]["key"])


def _check_connected(regions, act, err):
    """With Lagrange sections every region must be joined to the others along an edge."""
    if len(regions) < 2:
        return
    box, tol = _boxes(regions)
    ox = np.minimum(box[:, None, 1], box[None, :, 1]) - np.maximum(box[:, None, 0], box[None, :, 0])
    oz = np.minimum(box[:, None, 3], box[None, :, 3]) - np.maximum(box[:, None, 2], box[None, :, 2])
    edge = ((ox > tol) & (np.abs(oz) <= tol)) | ((oz > tol) & (np.abs(ox) <= tol))
    # regions touch along the beam too where one ends and the next begins at the same node: there
    # they share an edge or the area both cover (a region continued by another material)
    together = (act.astype(np.int32) @ act.T.astype(np.int32)) > 0
    adjacent = (act[:, :-1].astype(np.int32) @ act[:, 1:].T.astype(np.int32)) > 0
    joined = (edge & together) | ((edge | ((ox > tol) & (oz > tol))) & (adjacent | adjacent.T))
    parent = list(range(len(regions)))

    def root(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i, j in np.argwhere(joined):
        parent[root(int(i))] = root(int(j))
    roots = [root(i) for i in range(len(regions))]
    main = max(set(roots), key=roots.count)
    loose = [i for i, r in enumerate(roots) if r != main]
    if loose:
        r = regions[loose[0]]
        err(f"region {r['name']!r} (x = {r['x'][0]:g} to {r['x'][1]:g} m, z = {r['z'][0]:g} to "
            f"{r['z'][1]:g} m) shares no edge with the rest of the cross-section: its elements would "
            "not be connected to the model", r["key"])
