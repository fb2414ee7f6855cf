"""Independent 3D solid reference for the thesis plate (test-only).

A layered cantilever plate is meshed with 27-node hexahedra (scikit-fem's
``ElementHex2``) on a structured grid whose element boundaries fall on every
layer interface and on every patch end, the face ``y = 0`` is clamped, and the
sparse generalised eigenproblem ``K u = omega^2 M u`` is solved by
shift-invert.  The piezoelectric patches enter only through their
short-circuit elastic constants c^E (no electric potential), so the model is
the short-circuited plate that ``avc modal --electrodes short`` must match.

The mesh is a tensor grid of axis-aligned boxes, so an element matrix depends
on the element only through its edge lengths: nine directional reference
matrices per material, integrated by scikit-fem on one element, give every
element by scaling, and are scattered with scikit-fem's global numbering
(``tests/test_solid_reference.py`` checks this against scikit-fem's own
assembly of every element).  The mesh is graded toward the clamp, the patch
ends and the free edges, where the 3D solution has boundary layers and edge
singularities.

Run ``python tests/solid_reference.py --converge`` to regenerate
``tests/data/solid_plate_reference.json`` (mesh-convergence study).

References
----------
Thesis (docs/references.md), Section 3, Figure 47 and Table 6; plate and
material data from ``[plate.geometry]`` and ``[materials]`` of
``tests/data/thesis_reference.toml``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.optimize import brentq

from avc.errors import NumericalError
from skfem import BilinearForm, CellBasis, ElementHex2, ElementVector, MeshHex
from skfem.helpers import dot

HERE = Path(__file__).resolve().parent
JSON_PATH = HERE / "data" / "solid_plate_reference.json"
QUADRATURE_ORDER = 4          # 3 x 3 x 3 Gauss points: full integration of Hex2
GRADING = 2.0                 # power of the mesh grading toward singular edges
N_MODES = 8
BOUNDARY_ZONE = 2e-3          # graded zones of +-2 mm (two plate thicknesses) around
                              # the clamp and the patch ends (shear-lag layers)


# --------------------------------------------------------------------------
# materials and layout
# --------------------------------------------------------------------------

def isotropic_voigt(E: float, nu: float) -> np.ndarray:
    """6x6 stiffness (Voigt order xx, yy, zz, yz, xz, xy) of an isotropic solid."""
    lam = E * nu / ((1 + nu) * (1 - 2 * nu))
    mu = E / (2 * (1 + nu))
    C = np.zeros((6, 6))
    C[:3, :3] = lam
    C[:3, :3] += 2 * mu * np.eye(3)
    C[3:, 3:] = mu * np.eye(3)
    return C


def transverse_voigt(c11, c12, c13, c33, c44, c66) -> np.ndarray:
    """6x6 stiffness of a solid transversely isotropic about z (c55 = c44)."""
    return np.array([
        [c11, c12, c13, 0, 0, 0],
        [c12, c11, c13, 0, 0, 0],
        [c13, c13, c33, 0, 0, 0],
        [0, 0, 0, c44, 0, 0],
        [0, 0, 0, 0, c44, 0],
        [0, 0, 0, 0, 0, c66],
    ], dtype=float)


@dataclass(frozen=True)
class Block:
    """A box of one material: ``y0 <= y <= y1``, ``z0 <= z <= z1`` over the full width."""

    y0: float
    y1: float
    z0: float
    z1: float
    material: str


@dataclass(frozen=True)
class Laminate:
    """A cantilever plate made of material blocks, clamped on the face ``y = 0``."""

    width: float
    length: float
    blocks: tuple[Block, ...]
    stiffness: dict          # material name -> 6x6 Voigt stiffness [Pa]
    density: dict            # material name -> density [kg/m3]
    refine_x: tuple = ()     # coordinates the mesh is graded toward (singular edges)
    refine_y: tuple = ()
    refine_z: tuple = ()
    zone: float = 0.0        # half-width of the boundary-layer zones around refine_y lines


def load_reference() -> dict:
    """The thesis reference table (shared copy if present, else the test copy)."""
    if str(HERE) not in sys.path:
        sys.path.insert(0, str(HERE))
    from conftest import load_reference as _load
    return _load()


def thesis_plate(ref: dict | None = None) -> Laminate:
    """The plate of thesis Figure 47: aluminium with PZT-5H patches on both faces.

    The patches use their short-circuit elastic constants c^E of
    ``[materials.pzt5h]``; reversed poling of the lower patch leaves c^E unchanged.
    """
    ref = load_reference() if ref is None else ref
    g, m = ref["plate"]["geometry"], ref["materials"]
    mm = 1e-3
    ts, tp = g["substrate_thickness_mm"] * mm, g["patch_thickness_mm"] * mm
    y0 = g["patch_offset_mm"] * mm
    y1 = y0 + g["patch_length_mm"] * mm
    L = g["length_mm"] * mm
    al, pz = m["aluminium"], m["pzt5h"]
    c = {k: pz[f"{k}_GPa"] * 1e9 for k in ("c11", "c12", "c13", "c33", "c44", "c66")}
    blocks = (
        Block(0.0, L, -ts / 2, ts / 2, "aluminium"),
        Block(y0, y1, ts / 2, ts / 2 + tp, "pzt5h"),
        Block(y0, y1, -ts / 2 - tp, -ts / 2, "pzt5h"),
    )
    return Laminate(
        width=g["width_mm"] * mm, length=L, blocks=blocks,
        stiffness={"aluminium": isotropic_voigt(al["E_GPa"] * 1e9, al["nu"]),
                   "pzt5h": transverse_voigt(**c)},
        density={"aluminium": al["rho_kg_m3"], "pzt5h": pz["rho_kg_m3"]},
        refine_x=(0.0, g["width_mm"] * mm), refine_y=(0.0, y0, y1),
        refine_z=(-ts / 2, ts / 2), zone=BOUNDARY_ZONE,
    )


def homogeneous_plate(width, length, thickness, E, nu, rho) -> Laminate:
    """A single-material cantilever plate (used by the closed-form sanity test)."""
    return Laminate(width, length,
                    (Block(0.0, length, -thickness / 2, thickness / 2, "solid"),),
                    {"solid": isotropic_voigt(E, nu)}, {"solid": rho},
                    refine_x=(0.0, width), refine_y=(0.0,))


# --------------------------------------------------------------------------
# mesh
# --------------------------------------------------------------------------

def _grading_map(s: np.ndarray, left: bool, right: bool, beta: float) -> np.ndarray:
    """Map uniform s in [0, 1] to points clustered as s**beta toward the flagged ends."""
    if left and right:
        return np.where(s < 0.5, 0.5 * (2 * s) ** beta, 1 - 0.5 * (2 * (1 - s)) ** beta)
    if left:
        return s ** beta
    if right:
        return 1 - (1 - s) ** beta
    return s


def _graded_axis(breaks, refine, cells, beta=None) -> np.ndarray:
    """Grid through every break point, graded toward the coordinates in ``refine``.

    Interval i of the sorted break points gets ``cells[i]`` cells; the cells of
    an interval whose end lies in ``refine`` shrink toward that end as
    ``s**beta`` (power grading, for the edge singularities of clamps and patch
    ends).
    """
    beta = GRADING if beta is None else beta
    breaks = np.unique(np.asarray(breaks, dtype=float))
    near = lambda c: any(abs(c - r) < 1e-12 for r in refine)  # noqa: E731
    pts = [breaks[:1]]
    for n, a, b in zip(cells, breaks[:-1], breaks[1:]):
        s = np.linspace(0.0, 1.0, n + 1)[1:]
        pts.append(a + (b - a) * _grading_map(s, near(a), near(b), beta))
    return np.concatenate(pts)


def _round(v: float) -> int:
    return max(1, math.floor(v + 0.5))


@dataclass(frozen=True)
class MeshSpec:
    """Refinement ``level`` of a base mesh: about ``level`` times the cells of every interval.

    The base mesh has ``max(min_cells, ceil(length / base_h))`` cells on every
    in-plane interval between break points and ``base_nz`` cells through each
    layer; a level multiplies every count (rounded to the nearest integer).
    ``half`` keeps only z >= 0 (mid-plane symmetry: the flexural modes);
    ``layer_cells`` fixes the cells per layer.
    """

    level: float
    base_h: float
    base_nz: int = 1
    half: bool = False
    min_cells: int = 1
    layer_cells: int = 0     # cells per layer if > 0 (instead of level * base_nz)

    def cells(self, breaks) -> list[int]:
        lengths = np.diff(np.unique(breaks))
        return [_round(self.level * max(self.min_cells, math.ceil(L / self.base_h - 1e-9)))
                for L in lengths]

    @property
    def h(self) -> float:
        return self.base_h / self.level

    @property
    def nz(self) -> int:
        return self.layer_cells or _round(self.level * self.base_nz)


def build_mesh(lam: Laminate, spec: MeshSpec):
    """Structured hexahedral mesh of ``lam``; returns the mesh and each element's material."""
    blocks = lam.blocks
    xb = [0.0, lam.width]
    yb = [0.0, lam.length] + [b.y0 for b in blocks] + [b.y1 for b in blocks]
    if lam.zone > 0:
        yb += [c + d for c in lam.refine_y for d in (-lam.zone, lam.zone)
               if 0.0 < c + d < lam.length]
    zb = np.unique([b.z0 for b in blocks] + [b.z1 for b in blocks] + [0.0])
    zb = zb[(zb >= min(b.z0 for b in blocks)) & (zb <= max(b.z1 for b in blocks))]
    if spec.half:
        zb = zb[zb >= 0]
    x = _graded_axis(xb, lam.refine_x, spec.cells(xb))
    y = _graded_axis(yb, lam.refine_y, spec.cells(yb))
    z = _graded_axis(zb, lam.refine_z, [spec.nz] * (len(zb) - 1))
    mesh = MeshHex.init_tensor(x, y, z)
    centre = mesh.p[:, mesh.t].mean(axis=1)
    material = np.full(mesh.nelements, "", dtype=object)
    for b in blocks:
        inside = ((centre[1] > b.y0) & (centre[1] < b.y1)
                  & (centre[2] > b.z0) & (centre[2] < b.z1))
        material[inside] = b.material
    keep = material != ""
    mesh = mesh.restrict(np.nonzero(keep)[0])
    return mesh, material[keep]


# --------------------------------------------------------------------------
# assembly
# --------------------------------------------------------------------------

def _tensor(C: np.ndarray) -> np.ndarray:
    """Full 3x3x3x3 stiffness tensor of a 6x6 Voigt matrix (engineering shear strains)."""
    v = np.array([[0, 5, 4], [5, 1, 3], [4, 3, 2]])
    return C[v[:, :, None, None], v[None, None, :, :]]


def directional_form(C: np.ndarray, a: int, b: int) -> BilinearForm:
    """Part of the elasticity form with derivatives d/dx_a on v and d/dx_b on u.

    Summed over a and b this is eps(v) : C : eps(u).
    """
    T = _tensor(C)
    terms = [(p, q, T[p, a, q, b]) for p in range(3) for q in range(3) if T[p, a, q, b] != 0]

    @BilinearForm
    def part(u, v, w):
        return sum(c * v.grad[p][a] * u.grad[q][b] for p, q, c in terms)

    return part


def elasticity_form(C: np.ndarray) -> BilinearForm:
    """Bilinear form eps(v) : C : eps(u) for a 6x6 Voigt stiffness ``C``."""
    T = _tensor(C)

    @BilinearForm
    def stiffness(u, v, w):
        return sum(T[p, a, q, b] * v.grad[p][a] * u.grad[q][b]
                   for p in range(3) for a in range(3) for q in range(3) for b in range(3)
                   if T[p, a, q, b] != 0)

    return stiffness


def mass_form(rho: float) -> BilinearForm:
    """Bilinear form rho u . v."""
    @BilinearForm
    def mass(u, v, w):
        return rho * dot(u, v)
    return mass


def _sizes(mesh: MeshHex) -> np.ndarray:
    """Edge lengths (3, nelements) of the axis-aligned box elements."""
    p = mesh.p[:, mesh.t]
    return p.max(axis=1) - p.min(axis=1)


def reference_matrices(lam: Laminate, mesh: MeshHex, material, element):
    """Size-independent element matrices of each material.

    On a box element of edges d = (dx, dy, dz) and volume V the stiffness is
    sum_ab V / (d_a d_b) G_ab and the mass V * R, with G_ab and R integrated by
    scikit-fem on one element of that material and scaled back.
    """
    d = _sizes(mesh)
    out = {}
    for name in sorted(set(material)):
        e = int(np.nonzero(material == name)[0][0])
        basis = CellBasis(mesh, element, intorder=QUADRATURE_ORDER,
                          elements=np.array([e], dtype=np.int32))
        vol = np.prod(d[:, e])
        G = np.empty((3, 3) + (basis.Nbfun,) * 2)
        for a in range(3):
            for b in range(a, 3):
                form = directional_form(lam.stiffness[name], a, b)
                G[a, b] = form.elemental(basis).tolocal()[0] * d[a, e] * d[b, e] / vol
                G[b, a] = G[a, b].T
        R = mass_form(lam.density[name]).elemental(basis).tolocal()[0] / vol
        out[name] = (G, R)
    return out, basis


def _scatter(edofs: np.ndarray, weights: np.ndarray, mats: np.ndarray, N: int,
             chunk: int = 1000) -> sp.csr_matrix:
    """Sum element matrices sum_k weights[k, e] mats[k] into an N x N CSR matrix."""
    nloc = edofs.shape[0]
    flat = mats.reshape(len(mats), -1)
    out = sp.csr_matrix((N, N))
    for s in range(0, edofs.shape[1], chunk):
        d = edofs[:, s:s + chunk]
        rows = np.broadcast_to(d[:, None, :], (nloc, nloc, d.shape[1])).transpose(2, 0, 1)
        cols = np.broadcast_to(d[None, :, :], (nloc, nloc, d.shape[1])).transpose(2, 0, 1)
        data = weights[:, s:s + chunk].T @ flat
        out = out + sp.csr_matrix((data.ravel(), (rows.ravel(), cols.ravel())), shape=(N, N))
    return out


def assemble(lam: Laminate, mesh: MeshHex, material):
    """Stiffness K, mass M and a scikit-fem basis holding the DOF numbering and locations."""
    element = ElementVector(ElementHex2())
    ref, basis = reference_matrices(lam, mesh, material, element)
    edofs = basis.dofs.element_dofs
    d = _sizes(mesh)
    vol = np.prod(d, axis=0)
    N = basis.N
    K = sp.csr_matrix((N, N))
    M = sp.csr_matrix((N, N))
    for name, (G, R) in ref.items():
        idx = np.nonzero(material == name)[0]
        w = np.array([vol[idx] / (d[a, idx] * d[b, idx]) for a in range(3) for b in range(3)])
        K = K + _scatter(edofs[:, idx], w, G.reshape(9, *G.shape[2:]), N)
        M = M + _scatter(edofs[:, idx], vol[idx][None], R[None], N)
    return K, M, basis


def assemble_direct(lam: Laminate, mesh: MeshHex, material):
    """Plain scikit-fem assembly over every element (slow; for checking ``assemble``)."""
    element = ElementVector(ElementHex2())
    N = CellBasis(mesh, element, intorder=QUADRATURE_ORDER,
                  elements=np.array([0], dtype=np.int32)).N
    K = sp.csr_matrix((N, N))
    M = sp.csr_matrix((N, N))
    for name in set(material):
        idx = np.nonzero(material == name)[0]
        basis = CellBasis(mesh, element, intorder=QUADRATURE_ORDER, elements=idx)
        K = K + elasticity_form(lam.stiffness[name]).assemble(basis)
        M = M + mass_form(lam.density[name]).assemble(basis)
    return K, M


# --------------------------------------------------------------------------
# eigenproblem and mode classification
# --------------------------------------------------------------------------

def solve_modes(K, M, free: np.ndarray, n_modes: int):
    """Lowest ``n_modes`` natural frequencies [Hz] and modes (full length) of the clamped plate.

    Shift-invert about zero with a SuperLU factorisation of the (positive
    definite) free-free block of K.
    """
    Kf = K[free][:, free].tocsc()
    Mf = M[free][:, free].tocsr()
    lu = spla.splu(Kf, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                   options={"SymmetricMode": True})
    op = spla.LinearOperator(Kf.shape, matvec=lu.solve, dtype=float)
    lam, vec = spla.eigsh(Kf, k=n_modes, M=Mf, sigma=0.0, which="LM", OPinv=op)
    order = np.argsort(lam)
    if np.any(lam <= 0):
        raise NumericalError("non-positive eigenvalue: the plate is not clamped")
    modes = np.zeros((K.shape[0], n_modes))
    modes[free] = vec[:, order]
    return np.sqrt(lam[order]) / (2 * np.pi), modes


def _keys(points: np.ndarray) -> np.ndarray:
    """Integer keys of coordinates [m] rounded to 0.1 micrometre."""
    return np.round(points * 1e7).astype(np.int64)


class ModeClassifier:
    """Labels mode shapes as bending, torsion, lateral, axial or other.

    The label comes from the share of the modal kinetic energy carried by each
    displacement component (x: lateral, y: axial, z: out of plane).  An
    out-of-plane mode is split by the symmetry of u_z about the mid-width
    x = W/2: symmetric and beam-like (u_z nearly constant over x on every
    cross-section line) is ``bending``; antisymmetric and linear in x is
    ``torsion``; anything else (chordwise plate modes, mixed shapes) is ``other``.
    """

    DOMINANT = 0.6    # minimum energy share of the dominant component
    PARITY = 0.9      # minimum share of the symmetric (or antisymmetric) part
    FIT = 0.9         # minimum share of u_z explained by the beam / twist shape

    def __init__(self, basis, M, width: float):
        self.M = M
        self.comp = basis.split_indices()
        iz = self.comp[2]
        loc = basis.doflocs[:, iz]
        self.x = loc[0] - width / 2
        key = _keys(loc.T)
        mirror = _keys(np.column_stack([width - loc[0], loc[1], loc[2]]))
        lookup = {tuple(k): i for i, k in enumerate(key)}
        self.mirror = np.array([lookup[tuple(k)] for k in mirror])
        _, self.line = np.unique(key[:, 1:], axis=0, return_inverse=True)
        self.line = self.line.ravel()

    def _line_fit(self, uz, basis_cols):
        """Share of ||uz||^2 explained by a least-squares fit per (y, z) line."""
        A = np.column_stack(basis_cols)
        resid = 0.0
        order = np.argsort(self.line, kind="stable")
        bounds = np.flatnonzero(np.diff(self.line[order])) + 1
        for g in np.split(order, bounds):
            coef, *_ = np.linalg.lstsq(A[g], uz[g], rcond=None)
            resid += np.sum((uz[g] - A[g] @ coef) ** 2)
        return 1.0 - resid / np.sum(uz ** 2)

    def measures(self, u: np.ndarray) -> dict:
        """Energy shares, symmetry share and beam/twist fit of one mode shape."""
        e = np.array([u[i] @ (self.M[i][:, i] @ u[i]) for i in self.comp])
        e = e / e.sum()
        uz = u[self.comp[2]]
        sym = np.sum((uz + uz[self.mirror]) ** 2)
        anti = np.sum((uz - uz[self.mirror]) ** 2)
        s = sym / (sym + anti)
        one = np.ones_like(uz)
        fit = self._line_fit(uz, [one] if s >= 0.5 else [one, self.x])
        return {"energy_xyz": e.tolist(), "symmetric_share": float(s), "line_fit": float(fit)}

    def label(self, m: dict) -> str:
        """Label from the measures of ``measures``."""
        e = m["energy_xyz"]
        c = int(np.argmax(e))
        if e[c] < self.DOMINANT:
            return "other"
        if c == 0:
            return "lateral"
        if c == 1:
            return "axial"
        s, fit = m["symmetric_share"], m["line_fit"]
        if s >= self.PARITY and fit >= self.FIT:
            return "bending"
        if s <= 1 - self.PARITY and fit >= self.FIT:
            return "torsion"
        return "other"


# --------------------------------------------------------------------------
# one run and the convergence study
# --------------------------------------------------------------------------

def fixed_dofs(basis, half: bool) -> np.ndarray:
    """Clamp (every component on y = 0) and, for a half model, u_x = u_y = 0 on z = 0."""
    loc = basis.doflocs
    fixed = np.abs(loc[1]) < 1e-12
    if half:
        for c in (0, 1):
            idx = basis.split_indices()[c]
            fixed[idx[np.abs(loc[2, idx]) < 1e-12]] = True
    return fixed


def modal_analysis(lam: Laminate, spec: MeshSpec, n_modes: int = N_MODES) -> dict:
    """Mesh, assemble, fix, solve and classify; returns a JSON-ready record."""
    t0 = time.perf_counter()
    mesh, material = build_mesh(lam, spec)
    K, M, basis = assemble(lam, mesh, material)
    t1 = time.perf_counter()
    free = np.nonzero(~fixed_dofs(basis, spec.half))[0]
    freq, modes = solve_modes(K, M, free, n_modes)
    t2 = time.perf_counter()
    cl = ModeClassifier(basis, M, lam.width)
    shapes = []
    for f, u in zip(freq, modes.T):
        m = cl.measures(u)
        shapes.append({"f_hz": float(f), "label": cl.label(m), **m})
    bending = [s["f_hz"] for s in shapes if s["label"] == "bending"]
    return {
        "level": spec.level, "h_mm": spec.h * 1e3, "nz_per_layer": spec.nz,
        "half_model": spec.half, "elements": int(mesh.nelements),
        "dofs": int(len(free)), "nnz": int(K.nnz),
        "assembly_s": round(t1 - t0, 2), "solve_s": round(t2 - t1, 2),
        "modes": shapes, "bending_hz": bending[:3],
    }


def richardson(h, f) -> dict:
    """Observed rate p and limit of f = f0 + C h**p from three meshes (coarse to fine).

    The error estimate of the limit is the size of the correction applied to the
    finest value.  Without monotone convergence no rate is fitted and the last
    change is returned as the estimate.
    """
    h, f = np.asarray(h, float), np.asarray(f, float)
    d1, d2 = f[0] - f[1], f[1] - f[2]
    if d1 * d2 <= 0:
        return {"rate": None, "limit": float(f[2]), "correction": float(abs(d2))}
    g = lambda p: (h[0] ** p - h[1] ** p) / (h[1] ** p - h[2] ** p) - d1 / d2  # noqa: E731
    if g(0.05) * g(12.0) > 0:
        return {"rate": None, "limit": float(f[2]), "correction": float(abs(d2))}
    p = brentq(g, 0.05, 12.0)
    corr = d2 * h[2] ** p / (h[1] ** p - h[2] ** p)
    return {"rate": float(p), "limit": float(f[2] - corr), "correction": float(abs(corr))}


BASE_H = 12e-3                 # base mesh: 5 cells across, at most 12 mm along, 1 per layer
MIN_CELLS = 2                  # base cells of every interval (2 per boundary zone)
LAYER_CELLS = 3                # cells per layer of the in-plane study
THICKNESS_LEVEL = 2            # in-plane level of the through-thickness study
THICKNESS_CELLS = (1, 2, 3, 4)
LEVELS = (1, 1.5, 2, 2.5, 3)   # refinement levels of the convergence study (half model)
MODERATE_LEVEL = 2             # level recomputed by the slow test
FULL_LEVEL = 2                 # full-thickness run listing every mode family
FULL_MODES = 12


def convergence_study(lam: Laminate, log=print) -> dict:
    """In-plane and through-thickness refinement, with Richardson extrapolation.

    The half model (mid-plane symmetry) carries every flexural mode: bending,
    torsion and chordwise.  In-plane: each level multiplies the cells of every
    in-plane interval by the level number at ``LAYER_CELLS`` cells per layer;
    through the thickness: 1 to 4 cells per layer at ``THICKNESS_LEVEL``.  The
    two error parts are taken as additive (``extrapolate``).  A full-thickness
    run lists the first modes of every family (lateral and axial included).
    """
    def run(spec, n_modes=N_MODES):
        r = modal_analysis(lam, spec, n_modes)
        log(f"level {spec.level} (nz = {spec.nz}, half = {spec.half}): {r['dofs']} dofs, "
            f"bending {[round(f, 3) for f in r['bending_hz']]}, "
            f"{r['assembly_s']} s + {r['solve_s']} s")
        return r

    def spec(level, nz, half=True):
        return MeshSpec(level, BASE_H, half=half, min_cells=MIN_CELLS, layer_cells=nz)

    runs = [run(spec(m, LAYER_CELLS)) for m in LEVELS]
    thick = [next(r for r in runs if r["level"] == THICKNESS_LEVEL and r["nz_per_layer"] == n)
             if n == LAYER_CELLS else run(spec(THICKNESS_LEVEL, n)) for n in THICKNESS_CELLS]
    full = run(spec(FULL_LEVEL, LAYER_CELLS, half=False), FULL_MODES)
    out = {"material_note": "PZT-5H short circuit: c^E of [materials.pzt5h], no potentials",
           "element": "ElementVector(ElementHex2) 27-node, 3x3x3 Gauss",
           "base_h_mm": BASE_H * 1e3, "min_cells": MIN_CELLS, "layer_cells": LAYER_CELLS,
           "grading_power": GRADING, "boundary_zone_mm": BOUNDARY_ZONE * 1e3,
           "runs": runs, "thickness_runs": thick, "full_model": full}
    for label, count in (("bending", 3), ("torsion", 2)):
        out[label] = extrapolate(runs, thick, label, count)
    return out


def _frequencies(runs, label, count):
    return np.array([[m["f_hz"] for m in r["modes"] if m["label"] == label][:count]
                     for r in runs])


def extrapolate(runs, thick, label: str, count: int) -> list[dict]:
    """Converged frequencies of the first ``count`` modes labelled ``label``.

    In-plane part: h = 1 / level, limit and observed rate from the three
    finest levels; through-thickness part: h = 1 / cells per layer, from the
    three thickness runs, added as the shift of its limit from the run at
    ``LAYER_CELLS``.  The error estimate adds the magnitudes of both
    corrections and the change of the in-plane limit when its triple moves one
    level coarser.
    """
    h = 1.0 / np.array([r["level"] for r in runs], float)
    hz = 1.0 / np.array([r["nz_per_layer"] for r in thick], float)
    f, fz = _frequencies(runs, label, count), _frequencies(thick, label, count)
    at = [r["nz_per_layer"] for r in thick].index(LAYER_CELLS)
    out = []
    for k in range(count):
        fine = richardson(h[-3:], f[-3:, k])
        coarse = richardson(h[-4:-1], f[-4:-1, k])
        z = richardson(hz[-3:], fz[-3:, k])
        shift = z["limit"] - fz[at, k]
        limit = fine["limit"] + shift
        error = fine["correction"] + abs(fine["limit"] - coarse["limit"]) + abs(shift)
        out.append({"mode": k + 1, "f_hz": limit, "error_hz": error,
                    "rel_error": error / limit, "rate_fine": fine["rate"],
                    "rate_coarse": coarse["rate"], "thickness_rate": z["rate"],
                    "thickness_shift_hz": shift, "finest_hz": float(f[-1, k])})
    return out


def _table_rows(runs) -> list[str]:
    rows = []
    for r in runs:
        b = [m["f_hz"] for m in r["modes"] if m["label"] == "bending"]
        t = [m["f_hz"] for m in r["modes"] if m["label"] == "torsion"]
        rows.append(f"| {r['level']} | {r['nz_per_layer']} | {r['dofs']} | {b[0]:.3f} | "
                    f"{t[0]:.3f} | {b[1]:.3f} | {t[1]:.3f} | {b[2]:.3f} | {r['solve_s']} |")
    return rows


def markdown_table(study: dict) -> str:
    """Convergence tables (markdown) of a stored study, for docs/validation-solid.md."""
    head = ("| level | cells/layer | DOFs | bending 1 | torsion 1 | bending 2 | torsion 2 "
            "| bending 3 | solve [s] |\n|---|---|---|---|---|---|---|---|---|\n")
    fmt = {k: [f"{c['f_hz']:.2f} ± {c['error_hz']:.2f}" for c in study[k]]
           for k in ("bending", "torsion")}
    rate = {k: [f"{c['rate_fine']:.2f}" if c["rate_fine"] else "-" for c in study[k]]
            for k in ("bending", "torsion")}
    shift = {k: [f"{c['thickness_shift_hz']:+.3f}" for c in study[k]]
             for k in ("bending", "torsion")}

    def line(name, v):
        return (f"| {name} | | | {v['bending'][0]} | {v['torsion'][0]} | {v['bending'][1]} "
                f"| {v['torsion'][1]} | {v['bending'][2]} | |")

    plane = _table_rows(study["runs"]) + [line("observed in-plane rate", rate)]
    thick = _table_rows(study["thickness_runs"]) + [line("thickness shift [Hz]", shift)]
    return (f"In-plane refinement ({study['layer_cells']} cells per layer), frequencies in Hz:"
            f"\n\n{head}" + "\n".join(plane) + "\n\nThrough-thickness refinement:\n\n"
            + head + "\n".join(thick) + "\n\nConverged (limit ± error estimate):\n\n"
            + head + line("limit", fmt) + "\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--converge", action="store_true",
                    help=f"run the convergence study and write {JSON_PATH.name}")
    ap.add_argument("--table", action="store_true",
                    help=f"print the convergence table of the stored {JSON_PATH.name}")
    ap.add_argument("--level", type=float, default=MODERATE_LEVEL)
    ap.add_argument("--full", action="store_true", help="full thickness (default: half model)")
    args = ap.parse_args(argv)
    if args.table:
        print(markdown_table(json.loads(JSON_PATH.read_text())), end="")
        return 0
    lam = thesis_plate()
    if not args.converge:
        spec = MeshSpec(args.level, BASE_H, half=not args.full, min_cells=MIN_CELLS,
                        layer_cells=LAYER_CELLS)
        print(json.dumps(modal_analysis(lam, spec), indent=1))
        return 0
    study = convergence_study(lam)
    JSON_PATH.write_text(json.dumps(study, indent=1) + "\n")
    print(json.dumps({k: study[k] for k in ("bending", "torsion")}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
