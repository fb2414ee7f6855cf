"""A CUF beam structure built from a validated model specification.

:func:`load_structure` reads a model file (:mod:`avc.io.model`) and returns a
:class:`Structure`: sparse K and M over every DOF (potentials included), the
DOF map, the constraints, the load vector and the probes.
:meth:`Structure.static` and :meth:`Structure.modal` solve thesis eqs. 2.3
and 2.7 on the unconstrained DOFs.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from avc.cuf import materials as mt
from avc.cuf.assembly import Assembly, BeamMesh, assemble
from avc.cuf.dofmap import FIELDS, MECHANICAL
from avc.cuf.expansions import parse_expansion
from avc.cuf.section import Section, mesh_rectangle
from avc.cuf.size import check_model
from avc.cuf.shapes import BEAM_ELEMENTS
from avc.errors import InvalidRequestError, ModelFileError
from avc.io import limits
from avc.io.model import load_model

_POLING = {"+x": (1, 0, 0), "-x": (-1, 0, 0), "+y": (0, 1, 0), "-y": (0, -1, 0),
           "+z": (0, 0, 1), "-z": (0, 0, -1)}


def build_materials(spec) -> dict[str, mt.Material]:
    """The materials of a validated specification; a material that cannot be physical (stiffness
    or permittivity not positive definite) is refused with its key named."""
    out = {}
    for name, m in spec["materials"].items():
        out[name] = _material(name, m)
        why = mt.check_material(out[name])
        if why:
            raise ModelFileError(f"{why}; check its constants (e.g. the Poisson's ratios against the moduli)",
                                 file=spec.get("_file"), key=f"materials.{name}")
    return out


def _material(name, m) -> mt.Material:
    with np.errstate(all="ignore"):           # an orthotropic compliance may be singular
        if m["type"] == "isotropic":
            return mt.isotropic(name, m["E"], m["nu"], m["rho"])
        if m["type"] == "orthotropic":
            try:
                C = mt.orthotropic_stiffness(m["E1"], m["E2"], m["E3"], m["nu12"], m["nu13"], m["nu23"],
                                             m["G12"], m["G13"], m["G23"])
            except np.linalg.LinAlgError:
                C = np.full((6, 6), np.nan)
            return mt.Material(name, m["rho"], C).rotated(mt.rotation_z(m["angle"]))
        c = {k: m[k] for k in ("c11", "c12", "c13", "c33", "c44", "c22", "c23", "c55", "c66")
             if m[k] is not None}
        e = {k: m[k] for k in ("e31", "e33", "e15", "e32", "e24") if m[k] is not None}
        eps = {k: m[k] for k in ("eps11", "eps33", "eps22") if m[k] is not None}
        return mt.piezoelectric(name, m["rho"], c, e, eps, _POLING[m["poling"]])


def section_regions(spec) -> list[dict]:
    """Every region of the section: explicit ``[[section.regions]]`` then the layers, stacked in z."""
    sec = spec["section"]
    regions = []
    for i, r in enumerate(sec["regions"]):
        regions.append(dict(r, name=r["name"] or f"region{i}", element=r["element"] or sec["element"],
                            key=f"section.regions.{i}"))
    layers = spec["layers"]
    if layers:
        geo = spec["geometry"]
        z = np.concatenate([[0.0], np.cumsum([la["thickness"] for la in layers])])
        if geo["datum"]:
            k = [la["name"] for la in layers].index(geo["datum"])
            z = z - (z[k] + z[k + 1]) / 2
        for i, la in enumerate(layers):
            x = la["x"] or [geo["x0"], geo["x0"] + geo["width"]]
            regions.append(dict(name=la["name"], material=la["material"], x=x, z=[z[i], z[i + 1]],
                                y=la["y"], nx=la["nx"] or sec["nx"], nz=la["nz"],
                                element=la["element"] or sec["element"], key=f"layers.{i}",
                                nx_key=f"layers.{i}.nx" if la["nx"] else "section.nx"))
    return regions


def _beam_breaks(spec, regions, err):
    beam = spec["beam"]
    if beam["breaks"] is not None:
        breaks = np.asarray(beam["breaks"], float)
    else:
        breaks = np.linspace(0.0, beam["length"], beam["elements"] + 1)
    span = breaks[-1] - breaks[0]
    for r in regions:
        if r["y"] is None:
            continue
        for end in r["y"]:
            if end < breaks[0] - 1e-9 * span or end > breaks[-1] + 1e-9 * span:
                err(f"region {r['name']!r} extends to y = {end:g} m, outside the beam "
                    f"[{breaks[0]:g}, {breaks[-1]:g}] m", f"{r['key']}.y")
            if np.min(np.abs(breaks - end)) > 1e-9 * span:
                err(f"region {r['name']!r} ends at y = {end:g} m inside a beam element: "
                    "add that coordinate to beam.breaks", f"{r['key']}.y")
    return breaks


@dataclass
class StaticResult:
    """Static solution: full DOF vector, probe displacements [ux, uy, uz] (m), probe potentials (V),
    and each electrode's voltage (V) and charge (C)."""

    u: np.ndarray
    probes: dict = field(default_factory=dict)
    potentials: dict = field(default_factory=dict)
    electrodes: dict = field(default_factory=dict)


@dataclass
class ModalResult:
    """Natural frequencies (Hz), mass-normalised shapes over all DOFs, and mode kinds."""

    frequencies_hz: np.ndarray
    shapes: np.ndarray
    kinds: list
    fractions: np.ndarray | None = None

    def first(self, kind: str, n: int) -> np.ndarray:
        """Frequencies of the first ``n`` modes of ``kind`` (e.g. ``"bending"``)."""
        f = [fr for fr, k in zip(self.frequencies_hz, self.kinds) if k == kind][:n]
        return np.array(f)


class Structure:
    """A CUF beam structure: matrices, DOF map, constraints, loads and probes.

    Build it with :func:`load_structure` (from a file) or :func:`build_structure`
    (from a validated specification).
    """

    def __init__(self, spec: dict, assembly: Assembly, beam: BeamMesh, sections: dict,
                 expansion, materials: dict):
        self.spec = spec
        self.assembly = assembly
        self.beam = beam
        self.sections = sections
        self.expansion = expansion
        self.materials = materials
        self.K: sp.csr_matrix = assembly.K
        self.M: sp.csr_matrix = assembly.M
        self.dofmap = assembly.dofmap
        self.fixed = np.zeros(0, np.int64)
        self.fixed_values = np.zeros(0)
        self.F = np.zeros(self.dofmap.n_dofs)
        self.probes: dict[str, sp.csr_matrix] = {}
        self.regions: list[dict] = []
        self.electrodes: dict = {}

    # -- problem size ---------------------------------------------------------------------
    @property
    def n_nodes(self) -> int:
        return self.dofmap.n_nodes

    @property
    def n_dofs(self) -> int:
        return self.dofmap.n_dofs

    @property
    def free(self) -> np.ndarray:
        mask = np.ones(self.n_dofs, bool)
        mask[self.fixed] = False
        return np.flatnonzero(mask)

    # -- points ---------------------------------------------------------------------------
    def interpolation(self, point, key: str = "point") -> sp.csr_matrix:
        """Rows (ux, uy, uz, phi) mapping the DOF vector to the fields at ``point`` (x, y, z).

        The phi row is empty where the point is not in a piezoelectric element.
        """
        x, y, z = (float(v) for v in point)
        for b, xi in self.beam.locate(y):
            section = self.sections[self.beam.section[b]]
            hit = section.locate(x, z)
            if hit is None:
                continue
            ci, a = hit
            cell = section.cells[ci]
            Nb, _ = self.beam.etype.shape([xi])
            _X, F = self.assembly.cell_functions(cell, a[None, :])
            pids = self.assembly.cell_pids(cell)
            nodes = self.assembly.nodes(self.beam.conn[b][:, None], pids[None, :])
            w = (Nb[0][:, None] * F[0][None, :]).ravel()
            nodes = nodes.ravel()
            n_fields = 4 if self.materials[cell.material].piezoelectric else 3
            rows, cols, vals = [], [], []
            for fi in range(n_fields):
                d = self.dofmap.dofs(nodes, fi)
                rows.append(np.full(len(d), fi))
                cols.append(d)
                vals.append(w)
            r, c, v = (np.concatenate(t) for t in (rows, cols, vals))
            keep = np.abs(v) > 1e-14
            return sp.csr_matrix((v[keep], (r[keep], c[keep])), shape=(4, self.n_dofs))
        raise ModelFileError(f"point ({x:g}, {y:g}, {z:g}) m is outside the structure",
                             file=self.spec.get("_file"), key=key)

    # -- solutions ------------------------------------------------------------------------
    def electric(self, electrodes: str = "open", volts: dict | None = None):
        """The electrical setup (ties, grounds, driven electrodes); see :mod:`avc.cuf.electrodes`."""
        from avc.cuf.electrodes import electric_setup
        return electric_setup(self, electrodes, volts)

    def static(self, volts: dict | None = None, electrodes: str = "open") -> StaticResult:
        """Solve K u = F (thesis eq. 2.3) with the loads, the prescribed values and electrode voltages.

        ``volts`` maps electrode names to applied voltages (V); ``electrodes`` is the
        electrical condition of the other electrodes (``open``, ``short`` or ``thesis``).
        """
        from avc.cuf.solvers import solve_static
        setup = self.electric(electrodes, volts)
        Kr, Fr = setup.reduce(self.K), setup.T.T @ self.F
        ur = solve_static(Kr, Fr, setup.fixed, setup.values)
        u = setup.T @ ur
        disp, phi = self.probe_values(u)
        reaction = Kr @ ur - Fr
        elec = {}
        for name, k in setup.readout.items():
            dofs = [setup.electrode_dof[name]] if name in setup.electrode_dof else \
                np.unique((setup.T[self.electrodes[name].dofs] @ np.arange(setup.T.shape[1])).astype(int))
            elec[name] = {"V": float(ur[k]), "Q": float(-reaction[dofs].sum())}
        return StaticResult(u, disp, phi, elec)

    def probe_values(self, u):
        """Probe displacements {name: [ux, uy, uz]} and potentials {name: phi} (piezo probes only)."""
        disp, phi = {}, {}
        for name, P in self.probes.items():
            vals = P @ u
            disp[name] = [float(v) for v in vals[:3]]
            if P[3].nnz:
                phi[name] = float(vals[3])
        return disp, phi

    def modal(self, n_modes: int | None = None, electrodes: str = "open") -> ModalResult:
        """The first ``n_modes`` natural modes (thesis eq. 2.7) with their kinds.

        Free potentials are condensed implicitly (eq. 2.58) inside the
        shift-invert operator, so the matrices stay sparse; ``electrodes`` sets
        the electrical condition (``open``, ``short`` or ``thesis``).
        """
        from avc.cuf.modes import classify
        from avc.cuf.solvers import solve_modal
        n = n_modes or self.spec["modal"]["modes"]
        limits.check("modes", n, "the modal analysis", file=self.spec.get("_file"), key="modes")
        setup = self.electric(electrodes)
        Kr, Mr = setup.reduce(self.K), setup.reduce(self.M)
        mask = np.ones(Kr.shape[0], bool)
        mask[setup.fixed] = False
        mech = np.unique(setup.T[self.dofmap.mechanical].indices)
        n_free = len(np.intersect1d(mech, np.flatnonzero(mask)))
        if n >= n_free:
            raise InvalidRequestError(f"{n} modes asked, but the model has only {n_free} free "
                                      "displacement DOFs: ask for fewer", file=self.spec.get("_file"),
                                      key="modes")
        freqs, shapes_r = solve_modal(Kr, Mr, np.flatnonzero(mask), mech, n)
        shapes = setup.T @ shapes_r
        kinds, fractions, shapes = classify(self, shapes, freqs)
        return ModalResult(freqs, shapes, kinds, fractions)


def build_structure(spec: dict) -> Structure:
    """Assemble the structure described by a validated model specification."""
    file = spec.get("_file")

    def err(msg, key):
        raise ModelFileError(msg, file=file, key=key)

    materials = build_materials(spec)
    expansion = parse_expansion(spec["section"]["expansion"])
    regions = section_regions(spec)
    piezo = {name for name, m in materials.items() if m.piezoelectric}
    breaks = check_model(spec, regions, lambda: _beam_breaks(spec, regions, err), expansion, piezo, err)
    mids = (breaks[:-1] + breaks[1:]) / 2
    sections: dict[str, Section] = {}
    names = []
    for e, ym in enumerate(mids):
        active = [i for i, r in enumerate(regions) if r["y"] is None or r["y"][0] <= ym <= r["y"][1]]
        if not active:
            err(f"the section of beam element {e} (y = {breaks[e]:g} to {breaks[e + 1]:g} m) has no elements",
                "section.regions")
        name = "+".join(regions[i]["name"] for i in active)
        if name not in sections:
            cells = []
            for i in active:
                r = regions[i]
                cells.extend(mesh_rectangle(r["x"], r["z"], r["nx"], r["nz"], r["element"], r["material"],
                                            r["name"]))
            sections[name] = Section(name, cells)
            hang = sections[name].hanging_node() if expansion.name == "LE" else None
            if hang:
                (hx, hz), reg, other = hang
                err(f"non-conforming section mesh: a node of {other!r} at (x, z) = ({hx:g}, {hz:g}) m lies "
                    f"inside an edge of {reg!r}; give both regions matching divisions (nx, nz, element)",
                    "section.regions")
        names.append(name)
    beam = BeamMesh.from_breaks(BEAM_ELEMENTS[spec["beam"]["element"]], breaks, names)
    assembly = assemble(beam, sections, expansion, materials, spec["beam"]["integration"])
    structure = Structure(spec, assembly, beam, sections, expansion, materials)
    structure.regions = regions
    _apply_bcs(structure, err)
    _apply_masses(structure)
    _apply_loads(structure)
    from avc.cuf.electrodes import find_electrodes
    structure.electrodes = find_electrodes(structure, regions)
    for i, p in enumerate(spec["probes"]):
        structure.probes[p["name"]] = structure.interpolation(p["at"], key=f"probes.{i}.at")
    return structure


def _apply_bcs(structure: Structure, err):
    dm = structure.dofmap
    fixed, values = [], []
    for i, bc in enumerate(structure.spec["bc"]):
        w = bc["where"]
        if bc["type"] == "spring":
            _add_spring(structure, bc, i, err)
            continue
        if dm.taylor and (w["x"] is not None or w["z"] is not None):
            err("a Taylor expansion has no section nodes: select whole planes (y only), "
                "or use section.expansion = 'LE' for point sets", f"bc.{i}.where")
        nodes = dm.select_nodes(w["x"], w["y"], w["z"], tol=bc["tol"])
        if len(nodes) == 0:
            sel = ", ".join(f"{a} = {w[a]}" for a in "xyz" if w[a] is not None)
            err(f"selects no node ({sel} m)", f"bc.{i}.where")
        for name in bc["fields"]:
            d = dm.dofs(nodes, FIELDS.index(name))
            if name == "phi":
                d = d[d >= 0]
                if len(d) == 0:
                    err("the selected nodes carry no potential (no piezoelectric element)", f"bc.{i}.fields")
            fixed.append(d)
            values.append(np.full(len(d), bc["value"] if bc["type"] == "prescribed" else 0.0))
    if fixed:
        all_fixed = np.concatenate(fixed)
        all_vals = np.concatenate(values)
        order = np.argsort(all_fixed, kind="stable")
        uniq, first = np.unique(all_fixed[order], return_index=True)
        structure.fixed = uniq
        structure.fixed_values = all_vals[order][first]


def _add_spring(structure: Structure, bc, i, err):
    """K += k int_A F_s F_tau dA on the selected fields at the beam node of the plane y = bc.where.y."""
    beam, asm, dm = structure.beam, structure.assembly, structure.dofmap
    y0 = bc["where"]["y"]
    k_node = np.flatnonzero(np.abs(beam.y - y0) <= bc["tol"])
    if len(k_node) == 0:
        err(f"no beam node at y = {y0:g} m: a spring needs a cross-section plane of the mesh", f"bc.{i}.where")
    b = int(np.flatnonzero((beam.conn == k_node[0]).any(axis=1))[0])
    rows, cols, vals = [], [], []
    for cell in structure.sections[beam.section[b]].cells:
        pts, w = cell.quadrature(2 * max(cell.etype.order, getattr(structure.expansion, "order", 0)))
        _X, det, *_ = cell.map(pts)
        _Xp, F = asm.cell_functions(cell, pts)
        S0 = np.einsum("q,qs,qt->st", w * det, F, F) * bc["stiffness"]
        nodes = asm.nodes(np.full(F.shape[1], k_node[0]), asm.cell_pids(cell))
        for name in bc["fields"]:
            d = dm.dofs(nodes, FIELDS.index(name))
            rows.append(np.repeat(d, len(d)))
            cols.append(np.tile(d, len(d)))
            vals.append(S0.ravel())
    n = structure.n_dofs
    structure.K = (structure.K + sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                                               shape=(n, n))).tocsr()


def _apply_masses(structure: Structure):
    for i, m in enumerate(structure.spec["masses"]):
        P = structure.interpolation(m["at"], key=f"masses.{i}.at")[list(MECHANICAL)]
        structure.M = (structure.M + m["mass"] * (P.T @ P)).tocsr()


def _apply_loads(structure: Structure):
    for i, load in enumerate(structure.spec["loads"]):
        P = structure.interpolation(load["at"], key=f"loads.{i}.at")
        structure.F += P[list(MECHANICAL)].T @ np.asarray(load["force"], float)


def load_structure(path, overrides=()) -> Structure:
    """Read a model file and build its structure (``overrides`` as in :func:`avc.io.model.load_model`)."""
    return build_structure(load_model(path, overrides))
