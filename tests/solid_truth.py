"""Independent truth for the gap diagnosis: a piezoelectric 3D solid of the thesis plate with real effects.

A model of another class than the CUF beam that ``avc diagnose`` uses: the
plate of thesis Figure 47 meshed with 27-node hexahedra (scikit-fem's
``ElementHex2`` for every field) carrying the three displacements and, in the
PZT, the electric potential, with the full coupled constitutive law
(c^E, e, eps^S of ``[materials.pzt5h]``, stress-charge form)

    a((u, phi), (v, psi)) = int eps(v) : c^E : eps(u) + grad psi . e : eps(u)
                            + eps(v) : e^T . grad phi - grad psi . eps^S . grad phi,

so that an open electrode stiffens the plate through the coupling itself, not
through a beam-theory correction.  The bonded (inner) faces of the patches are
grounded, the outer faces are electrodes (an equipotential each: all their
potential DOFs tied into one unknown), and three electrical conditions are
solved: ``short`` (both electrodes at 0 V), ``as_wired`` (actuator held at
0 V by its voltage source, sensor floating: the measuring condition) and
``open`` (both floating).

Each effect a real plate shows is carried physically, not in the
parametrisation of the diagnosis's candidates (:data:`RANGES` documents the
ranges the case generator draws from):

* ``partial_clamp`` -- the face y = 0 held only in strips of half-width ``w``
  around the bolt lines x = 0, 15, 30, 45, 60 mm (the thesis's adjusted model
  fixes the nodes on those lines, Section 3.3.1);
* ``soft_root`` -- the first ``length`` of the substrate at a fraction
  ``scale`` of its modulus (a damaged, annealed or shimmed root);
* ``bond_layer`` -- an epoxy layer of its own elements between each patch and
  the substrate (thickness, modulus; Table 5 measured 0.06-0.08 mm);
* ``tip_mass`` -- a small body (10 x 5 x 2 mm on the top face at the centre of
  the free end, where the vibrometer's tape sits) of the given mass, glued (3 GPa):
  its rotary inertia and local stiffening are part of the effect;
* ``substrate_thickness``, ``patch_thickness``, ``patch_offset`` -- the
  dimensions C, E, F of Table 5;
* any combination of them.

The mesh is a tensor grid of boxes through every material boundary, graded
toward the clamp, the patch ends, the strip edges and the free edges
(:func:`build`).  Element matrices are integrated by scikit-fem on one
element per material (3x3x3 Gauss points) and scaled by the edge lengths
(the elements are axis-aligned boxes), as in ``tests/solid_reference.py``.
The condensed eigenproblem is solved by shift-invert on the quasi-definite
saddle-point matrix (positive definite mechanical block, negative definite
electric block: an LDL^T-type factorisation exists for any symmetric ordering,
Vanderbei 1995), Jacobi-scaled.

The actuator -> sensor FRF (as wired) is the modal sum of the computed modes,
Rayleigh-damped (2 zeta_i w_i = alpha + beta w_i^2, Table 11's implementation
values), plus the static remainder of the truncated modes from an exact
static solve.

References
----------
Thesis Sections 2.2.6 (piezoelectric formulation), 2.5 (prototypes, Tables 3-5),
3.1 (Figure 47), 3.3.1 (adjusted clamp); IEEE Std 176-1987 (stress-charge form);
R. J. Vanderbei, Symmetric quasidefinite matrices, SIAM J. Optim. 5 (1995).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

import solid_reference as sr
from avc.errors import NumericalError
from skfem import BilinearForm, CellBasis, ElementHex2, MeshHex

MM = 1e-3
#: bolt lines of the clamp (x, mm): the nodes the thesis's adjusted model fixes (Section 3.3.1)
BOLTS_MM = (0.0, 15.0, 30.0, 45.0, 60.0)
#: the tip body: footprint (x, y) and height (mm), on the top face at the centre of the free end
TIP_BODY_MM = (10.0, 5.0, 2.0)
EPOXY = {"nu": 0.35, "rho": 1150.0}           # Araldite-type epoxy (density and Poisson's ratio)
TIP_BODY = {"E": 3e9, "nu": 0.35}             # a glued lump (tape, wire, solder in epoxy): inertia, little stiffness
CONDITIONS = ("short", "as_wired", "open")
RAYLEIGH = (4.5, 2.25e-6)                     # Table 11, implementation row
N_MODES = 12

#: Documented ranges of the effects (SI).  Table 5: patch thickness C 0.48-0.53 mm, bond D
#: 0.06-0.08 mm, substrate E 1.03-1.04 mm, patch offset F 8.05-8.65 mm (nominal 0.5, -, 1.0, 8 mm);
#: the ranges are the nominal +- the largest deviation Table 5 shows.  Bonds 20-150 um and tip
#: masses 0.1-2 g as the issue states; epoxy modulus 1-4 GPa (structural epoxies, lower with
#: voids); clamp strips 0.5-5 mm around each bolt line (5 mm: two thirds of the width held); soft
#: root 1-3 mm at 5-70 % of the modulus.  ``log`` ranges are drawn log-uniformly.
RANGES = {
    "substrate_thickness": {"thickness": (0.96e-3, 1.04e-3)},
    "patch_thickness": {"thickness": (0.47e-3, 0.53e-3)},
    "patch_offset": {"offset": (7.35e-3, 8.65e-3)},
    "bond_layer": {"thickness": (20e-6, 150e-6), "E": (1e9, 4e9, "log")},
    "tip_mass": {"mass": (0.1e-3, 2e-3, "log")},
    "partial_clamp": {"half_width": (0.5e-3, 5e-3)},
    "soft_root": {"length": (1e-3, 3e-3), "scale": (0.05, 0.7, "log")},
}


@dataclass(frozen=True)
class Box:
    """An axis-aligned box of one material (m)."""

    x: tuple
    y: tuple
    z: tuple
    material: str

    def contains(self, c) -> np.ndarray:
        return ((c[0] > self.x[0]) & (c[0] < self.x[1]) & (c[1] > self.y[0]) & (c[1] < self.y[1])
                & (c[2] > self.z[0]) & (c[2] < self.z[1]))


@dataclass
class Plate:
    """The plate with its effects: boxes, materials, clamp, grounded faces and electrodes."""

    width: float
    length: float
    boxes: list
    materials: dict                       # name -> {"C": 6x6, "rho": float, "e": 3x6 | None, "eps": 3x3 | None}
    clamp_x: list | None                  # x intervals held on y = 0 (None: the whole face)
    ground_z: tuple                       # z of the grounded (bonded) patch faces
    electrode_z: dict                     # {"actuator": z top face, "sensor": z bottom face}
    patch_y: tuple
    refine_x: list = field(default_factory=list)
    refine_y: list = field(default_factory=list)
    refine_z: list = field(default_factory=list)
    effects: dict = field(default_factory=dict)


def _pzt(ref) -> dict:
    pz = ref["materials"]["pzt5h"]
    c = {k: pz[f"{k}_GPa"] * 1e9 for k in ("c11", "c12", "c13", "c33", "c44", "c66")}
    e31, e33, e15 = pz["e31_C_m2"], pz["e33_C_m2"], pz["e15_C_m2"]
    e = np.zeros((3, 6))
    e[2, :3] = e31, e31, e33          # poled +z (both patches, as the model file)
    e[0, 4] = e[1, 3] = e15           # x-xz and y-yz shear couplings
    eps = np.diag([pz["eps11_F_m"], pz["eps11_F_m"], pz["eps33_F_m"]])
    return {"C": sr.transverse_voigt(**c), "rho": pz["rho_kg_m3"], "e": e, "eps": eps}


def plate(effects: dict | None = None, ref: dict | None = None) -> Plate:
    """The thesis plate (Figure 47, Tables 3-5 materials of ``[materials]``) with ``effects``.

    ``effects`` maps effect names of :data:`RANGES` to their parameter dicts (SI).
    """
    effects = dict(effects or {})
    unknown = set(effects) - set(RANGES)
    if unknown:
        raise ValueError(f"unknown effects {sorted(unknown)}")
    ref = sr.load_reference() if ref is None else ref
    g, m = ref["plate"]["geometry"], ref["materials"]
    W, L = g["width_mm"] * MM, g["length_mm"] * MM
    ts = effects.get("substrate_thickness", {}).get("thickness", g["substrate_thickness_mm"] * MM)
    tp = effects.get("patch_thickness", {}).get("thickness", g["patch_thickness_mm"] * MM)
    y0 = effects.get("patch_offset", {}).get("offset", g["patch_offset_mm"] * MM)
    y1 = y0 + g["patch_length_mm"] * MM
    tb = effects.get("bond_layer", {}).get("thickness", 0.0)
    al = m["aluminium"]
    mats = {"aluminium": {"C": sr.isotropic_voigt(al["E_GPa"] * 1e9, al["nu"]), "rho": al["rho_kg_m3"]},
            "pzt5h": _pzt(ref)}
    boxes = []
    ry = [0.0, y0, y1]
    root = effects.get("soft_root")
    if root:
        lr = root["length"]
        mats["root"] = {"C": root["scale"] * mats["aluminium"]["C"], "rho": al["rho_kg_m3"]}
        boxes.append(Box((0, W), (0, lr), (-ts / 2, ts / 2), "root"))
        boxes.append(Box((0, W), (lr, L), (-ts / 2, ts / 2), "aluminium"))
        ry.append(lr)
    else:
        boxes.append(Box((0, W), (0, L), (-ts / 2, ts / 2), "aluminium"))
    zb = ts / 2 + tb
    if tb > 0:
        E = effects["bond_layer"]["E"]
        mats["epoxy"] = {"C": sr.isotropic_voigt(E, EPOXY["nu"]), "rho": EPOXY["rho"]}
        boxes += [Box((0, W), (y0, y1), (ts / 2, zb), "epoxy"), Box((0, W), (y0, y1), (-zb, -ts / 2), "epoxy")]
    boxes += [Box((0, W), (y0, y1), (zb, zb + tp), "pzt5h"), Box((0, W), (y0, y1), (-zb - tp, -zb), "pzt5h")]
    rx = [0.0, W]
    tip = effects.get("tip_mass")
    if tip:
        bx, by, bh = (v * MM for v in TIP_BODY_MM)
        rho = tip["mass"] / (bx * by * bh)
        mats["tip"] = {"C": sr.isotropic_voigt(TIP_BODY["E"], TIP_BODY["nu"]), "rho": rho}
        boxes.append(Box((W / 2 - bx / 2, W / 2 + bx / 2), (L - by, L), (ts / 2, ts / 2 + bh), "tip"))
    clamp_x = None
    pc = effects.get("partial_clamp")
    if pc:
        w = pc["half_width"]
        clamp_x = [(max(0.0, xb * MM - w), min(W, xb * MM + w)) for xb in BOLTS_MM]
        rx += [v for iv in clamp_x for v in iv]
    return Plate(W, L, boxes, mats, clamp_x, (zb, -zb), {"actuator": zb + tp, "sensor": -zb - tp}, (y0, y1),
                 refine_x=sorted(set(rx)), refine_y=sorted(set(ry)), refine_z=[-ts / 2, ts / 2], effects=effects)


# --------------------------------------------------------------------------
# mesh
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class Resolution:
    """Mesh density, as ``solid_reference.MeshSpec``: refinement ``level`` times
    ``max(min_cells, ceil(length / base_h))`` cells on every in-plane interval between break lines
    (intervals under 0.5 mm: ``level`` cells), ``zone``-wide graded bands beside the clamp and the
    patch ends, and ``nz`` cells through each kind of layer (the substrate counts per half)."""

    level: float = 2.0
    base_h: float = 12e-3
    min_cells: int = 2
    zone: float = 2e-3
    nz: dict = field(default_factory=lambda: {"aluminium": 2, "root": 2, "pzt5h": 2, "epoxy": 1, "tip": 2})


def _axis(breaks, refine, cells_of):
    breaks = np.unique(np.round(np.asarray(breaks, float), 12))
    cells = [cells_of(a, b) for a, b in zip(breaks[:-1], breaks[1:])]
    return sr._graded_axis(breaks, refine, cells)


def build(p: Plate, res: Resolution):
    """Tensor hexahedral mesh of the plate's boxes; returns the mesh and each element's material."""
    xb = [0.0, p.width] + [v for b in p.boxes for v in b.x] + list(p.refine_x)
    yb = [0.0, p.length] + [v for b in p.boxes for v in b.y]
    yb += [c + d for c in (0.0, *p.patch_y) for d in (-res.zone, res.zone) if 0.0 < c + d < p.length]
    zb = [v for b in p.boxes for v in b.z] + [0.0]

    def inplane(a, b):
        n = max(res.min_cells, math.ceil((b - a) / res.base_h - 1e-9)) if b - a > 0.5e-3 else 1
        return sr._round(res.level * n)

    def through(a, b):
        mid = (a + b) / 2
        return max([res.nz[bx.material] for bx in p.boxes if bx.z[0] < mid < bx.z[1]], default=1)
    x = _axis(xb, p.refine_x, inplane)
    y = _axis(yb, [0.0, *p.patch_y, *p.refine_y], inplane)
    z = _axis(zb, p.refine_z, through)
    mesh = MeshHex.init_tensor(x, y, z)
    c = mesh.p[:, mesh.t].mean(axis=1)
    material = np.full(mesh.nelements, "", dtype=object)
    for b in p.boxes:
        material[b.contains(c)] = b.material
    keep = np.flatnonzero(material != "")
    return mesh.restrict(keep), material[keep]


# --------------------------------------------------------------------------
# assembly
# --------------------------------------------------------------------------
def _scalar_reference(mesh, e):
    """S_ab = int dN_i/dx_a dN_j/dx_b and R = int N_i N_j on element ``e``, scaled to a unit box."""
    basis = CellBasis(mesh, ElementHex2(), intorder=sr.QUADRATURE_ORDER, elements=np.array([e], dtype=np.int32))
    d = sr._sizes(mesh)[:, e]
    vol = float(np.prod(d))
    S = np.empty((3, 3, 27, 27))
    for a in range(3):
        for b in range(3):
            form = BilinearForm(lambda u, v, w, a=a, b=b: v.grad[a] * u.grad[b])
            # tolocal() is indexed [trial, test]: transpose to [test i, trial j]
            S[a, b] = form.elemental(basis).tolocal()[0].T * d[a] * d[b] / vol
    R = BilinearForm(lambda u, v, w: u * v).elemental(basis).tolocal()[0] / vol
    return S, R


def _voigt3(e):
    """e_kpa = e_voigt[k, voigt(p, a)]: the coupling tensor of a 3x6 Voigt matrix."""
    v = np.array([[0, 5, 4], [5, 1, 3], [4, 3, 2]])
    return e[:, v]


def _material_blocks(mat, S):
    """The nine reference matrices G_ab of one material (u before phi, u ordered (node, component))."""
    T = sr._tensor(mat["C"])
    n = 27
    piezo = mat.get("e") is not None
    size = 4 * n if piezo else 3 * n
    G = np.zeros((3, 3, size, size))
    for a in range(3):
        for b in range(3):
            G[a, b, :3 * n, :3 * n] = np.einsum("pq,ij->ipjq", T[:, a, :, b], S[a, b]).reshape(3 * n, 3 * n)
            if piezo:
                e3 = _voigt3(mat["e"])
                up = np.einsum("p,ij->ipj", e3[b, :, a], S[a, b]).reshape(3 * n, n)     # grad_a v_p e grad_b phi
                G[a, b, :3 * n, 3 * n:] = up
                G[a, b, 3 * n:, :3 * n] += np.einsum("q,ij->ijq", e3[a, :, b], S[a, b]).reshape(n, 3 * n)
                G[a, b, 3 * n:, 3 * n:] = -mat["eps"][a, b] * S[a, b]
    return G


@dataclass
class Assembled:
    K: sp.csr_matrix          # over [u (3 N, node-major), phi (N)]
    M: sp.csr_matrix
    N: int                    # scalar DOFs (quadratic nodes)
    doflocs: np.ndarray       # (3, N)
    piezo_nodes: np.ndarray   # scalar DOFs touched by a piezoelectric element
    basis: CellBasis
    mesh: MeshHex
    material: np.ndarray


def assemble(p: Plate, mesh, material) -> Assembled:
    """K (coupled) and M over every node; the potential exists only on the piezo elements' nodes."""
    basis = CellBasis(mesh, ElementHex2(), intorder=sr.QUADRATURE_ORDER)
    N = basis.N
    edofs = basis.element_dofs
    d = sr._sizes(mesh)
    vol = np.prod(d, axis=0)
    S, R = _scalar_reference(mesh, 0)
    K = sp.csr_matrix((4 * N, 4 * N))
    M = sp.csr_matrix((4 * N, 4 * N))
    piezo_nodes = []
    for name in sorted(set(material)):
        mat = p.materials[name]
        idx = np.flatnonzero(material == name)
        G = _material_blocks(mat, S)
        u = (3 * edofs[:, idx][:, None, :] + np.arange(3)[None, :, None]).reshape(-1, idx.size)
        dofs = u if mat.get("e") is None else np.vstack([u, 3 * N + edofs[:, idx]])
        if mat.get("e") is not None:
            piezo_nodes.append(np.unique(edofs[:, idx]))
        w = np.array([vol[idx] / (d[a, idx] * d[b, idx]) for a in range(3) for b in range(3)])
        K = K + sr._scatter(dofs, w, G.reshape(9, *G.shape[2:]), 4 * N)
        Mu = mat["rho"] * np.kron(R, np.eye(3))
        M = M + sr._scatter(u, vol[idx][None], Mu[None], 4 * N)
    return Assembled(K.tocsr(), M.tocsr(), N, basis.doflocs, np.unique(np.concatenate(piezo_nodes)), basis, mesh,
                     material)


# --------------------------------------------------------------------------
# electrical conditions and solution
# --------------------------------------------------------------------------
@dataclass
class Reduced:
    """Free displacements and potentials with both electrodes floating (one equipotential each)."""

    K: sp.csc_matrix          # [[K_uu, K_up], [K_pu, K_pp]] on [u_free; p]
    M: sp.csr_matrix          # mechanical block
    u_free: np.ndarray        # full indices of the free displacements
    n_u: int
    electrode: dict           # electrode -> its index among the reduced unknowns


def _face(A: Assembled, nodes, z, y):
    loc = A.doflocs[:, nodes]
    return nodes[(np.abs(loc[2] - z) < 1e-10) & (loc[1] >= y[0] - 1e-10) & (loc[1] <= y[1] + 1e-10)]


def reduce(p: Plate, A: Assembled) -> Reduced:
    """Clamp the plate, ground the bonded faces and tie each electrode into one unknown."""
    loc = A.doflocs
    on_root = np.abs(loc[1]) < 1e-12
    if p.clamp_x is not None:
        held = np.zeros(A.N, bool)
        for a, b in p.clamp_x:
            held |= (loc[0] >= a - 1e-12) & (loc[0] <= b + 1e-12)
        on_root &= held
    fixed_u = (3 * np.flatnonzero(on_root)[:, None] + np.arange(3)).ravel()
    u_free = np.setdiff1d(np.arange(3 * A.N), fixed_u)
    pn = A.piezo_nodes
    ground = np.concatenate([_face(A, pn, z, p.patch_y) for z in p.ground_z])
    faces = {name: _face(A, pn, z, p.patch_y) for name, z in p.electrode_z.items()}
    inner = np.setdiff1d(pn, np.concatenate([ground, *faces.values()]))
    rows, cols = list(inner), list(range(inner.size))
    col = {}
    for name in ("actuator", "sensor"):
        col[name] = inner.size + len(col)
        rows += list(faces[name])
        cols += [col[name]] * faces[name].size
    n_p = inner.size + 2
    T = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(A.N, n_p))
    nu = u_free.size
    Pu = sp.csr_matrix((np.ones(nu), (u_free, np.arange(nu))), shape=(4 * A.N, nu))
    P = sp.hstack([Pu, sp.vstack([sp.csr_matrix((3 * A.N, n_p)), T])]).tocsr()
    K = (P.T @ A.K @ P).tocsc()
    M = (Pu.T @ A.M @ Pu).tocsr()
    return Reduced(K, M, u_free, nu, {k: nu + v for k, v in col.items()})


#: electrodes held at 0 V in each condition (the others float: zero net charge)
HELD = {"short": ("actuator", "sensor"), "as_wired": ("actuator",), "open": ()}


class SaddleSolver:
    """One factorisation of the Jacobi-scaled quasi-definite matrix (both electrodes floating);
    the other conditions hold electrode unknowns at 0 V by a bordered (Schur complement) correction:
    x = K^-1 b - Z S^-1 (E^T K^-1 b), Z = K^-1 E, S = E^T Z."""

    def __init__(self, R: Reduced):
        self.R = R
        diag = np.abs(R.K.diagonal())
        if np.any(diag == 0):
            raise NumericalError("zero diagonal in the coupled solid matrix (an unconstrained potential?)")
        self.s = 1 / np.sqrt(diag)
        Ks = sp.diags(self.s) @ R.K @ sp.diags(self.s)
        self.lu = spla.splu(Ks.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                            options={"SymmetricMode": True})
        self._border = {}

    def _solve(self, rhs):
        return self.s * self.lu.solve(self.s * rhs)

    def solve(self, rhs, condition="open"):
        """K^-1 rhs with the electrodes of ``condition`` held at 0 V."""
        held = [self.R.electrode[name] for name in HELD[condition]]
        x = self._solve(rhs)
        if held:
            if condition not in self._border:
                E = np.zeros((self.R.K.shape[0], len(held)))
                E[held, range(len(held))] = 1.0
                Z = np.column_stack([self._solve(c) for c in E.T])
                self._border[condition] = (Z, np.linalg.inv(Z[held]))
            Z, Sinv = self._border[condition]
            x = x - Z @ (Sinv @ x[held])
        return x

    def operator(self, condition):
        """K_cond^-1 on the free displacements (potentials condensed) as a LinearOperator."""
        n = self.R.n_u
        rhs = np.zeros(self.R.K.shape[0])

        def apply(b):
            rhs[:n] = np.ravel(b)
            return self.solve(rhs, condition)[:n]
        return spla.LinearOperator((n, n), matvec=apply, dtype=float)


def modes(R: Reduced, solver: SaddleSolver, condition: str, n_modes: int = N_MODES):
    """Lowest natural frequencies (Hz) and mass-normalised shapes (free displacements) of ``condition``."""
    op = solver.operator(condition)
    lam, vec = spla.eigsh(op, k=n_modes, M=R.M, sigma=0.0, which="LM", OPinv=op)
    order = np.argsort(lam)
    lam, vec = lam[order], vec[:, order]
    if np.any(lam <= 0):
        raise NumericalError("non-positive eigenvalue: the solid is not restrained")
    vec = vec / np.sqrt(np.einsum("ij,ij->j", vec, R.M @ vec))
    return np.sqrt(lam) / (2 * np.pi), vec


def frf(R: Reduced, solver: SaddleSolver, f_modes, vec, freq_hz, rayleigh=RAYLEIGH) -> np.ndarray:
    """Actuator -> sensor voltage FRF as wired (sensor floating): modal sum of the as-wired modes,
    Rayleigh-damped, plus the static remainder of the others (exact at 0 Hz).

    With the actuator's potential a prescribed (1 V) and the free potentials p condensed, the modal
    force is ``b = Phi^T (r_u - K_up p_r)`` with ``r = -K[:, a]`` and ``p_r = K_pp^-1 r_p`` (the
    potentials with the displacements held), and the sensor reads ``d + c q`` with ``d`` the sensor
    entry of ``p_r`` and ``c = -(K_pp^-1 K_pu Phi)_sensor``.
    """
    n, a = R.n_u, R.electrode["actuator"]
    keep = np.setdiff1d(np.arange(R.K.shape[0]), [a])
    s = int(np.searchsorted(keep, R.electrode["sensor"])) - n
    e_a = np.zeros(R.K.shape[0])
    e_a[a] = 1.0
    z = solver.solve(e_a)                            # a charge on the actuator only: sensor floating
    H0 = z[R.electrode["sensor"]] / z[a]             # exact static response to 1 V
    r = -R.K[keep][:, [a]].toarray().ravel()
    Kpp = R.K[keep][:, keep][n:, n:].tocsc()
    pp = spla.splu(Kpp, permc_spec="MMD_AT_PLUS_A")
    p_r = pp.solve(r[n:])
    b = vec.T @ (r[:n] - R.K[:n][:, keep[n:]] @ p_r)
    c = -pp.solve(np.asarray(R.K[keep[n:]][:, :n] @ vec))[s]
    d = p_r[s]
    wi = 2 * np.pi * np.asarray(f_modes)
    r0 = H0 - d - np.sum(c * b / wi ** 2)
    alpha, beta = rayleigh
    zeta = (alpha / wi + beta * wi) / 2
    w = 2 * np.pi * np.asarray(freq_hz)[:, None]
    return d + r0 + np.sum(c * b / (wi ** 2 - w ** 2 + 2j * zeta * wi * w), axis=1)


class _Comp:
    """The adapter :class:`solid_reference.ModeClassifier` needs: component indices and locations."""

    def __init__(self, A: Assembled):
        self.N = A.N
        self.doflocs = np.repeat(A.doflocs, 3, axis=1)

    def split_indices(self):
        return [np.arange(self.N) * 3 + c for c in range(3)]


def classify(A: Assembled, p: Plate, R: Reduced, vec) -> list:
    """Mode kinds by the energy shares and symmetry of each shape (bending, torsion, lateral, ...)."""
    M3 = A.M[:3 * A.N][:, :3 * A.N]
    cl = sr.ModeClassifier(_Comp(A), M3, p.width)
    out = []
    for k in range(vec.shape[1]):
        u = np.zeros(3 * A.N)
        u[R.u_free] = vec[:, k]
        m = cl.measures(u)
        out.append(cl.label(m))
    return out


def sample_uz(A: Assembled, R: Reduced, vec, points) -> np.ndarray:
    """u_z of each mode at ``points`` (n, 3), m: interpolated with the quadratic hexahedra."""
    P = A.basis.probes(np.asarray(points, float).T).tocsr()     # (n_points, N) on scalar DOFs
    full = np.zeros((3 * A.N, vec.shape[1]))
    full[R.u_free] = vec
    return P @ full[2::3]


# --------------------------------------------------------------------------
# one case
# --------------------------------------------------------------------------
#: measurement points (mm): three lines along the plate (centre and near both free edges), mid-plane
SHAPE_POINTS_MM = [(x, y, 0.0) for x in (5.0, 30.0, 55.0) for y in (20.0, 40.0, 60.0, 80.0, 100.0, 107.0)]
FRF_HZ = (45.0, 2000.0, 1000)


def solve_case(effects: dict | None = None, res: Resolution | None = None, conditions=CONDITIONS,
               n_modes: int = N_MODES, ref=None, shapes=True, with_frf=True, log=None) -> dict:
    """Every observable of one plate: per condition the modes (Hz, kinds, shapes at
    :data:`SHAPE_POINTS_MM`) and, as wired, the actuator -> sensor FRF over 45-2000 Hz."""
    res = res or Resolution()
    t0 = time.perf_counter()
    p = plate(effects, ref)
    mesh, material = build(p, res)
    A = assemble(p, mesh, material)
    R = reduce(p, A)
    solver = SaddleSolver(R)
    out = {"effects": effects or {}, "elements": int(mesh.nelements), "unknowns": int(R.K.shape[0]),
           "factor_s": round(time.perf_counter() - t0, 2), "conditions": {}}
    for cond in conditions:
        t1 = time.perf_counter()
        f, vec = modes(R, solver, cond, n_modes)
        kinds = classify(A, p, R, vec)
        entry = {"f_hz": f.tolist(), "kinds": kinds}
        if shapes:
            entry["uz"] = sample_uz(A, R, vec, np.array(SHAPE_POINTS_MM) * MM).tolist()
        if with_frf and cond == "as_wired":
            fr = np.geomspace(*FRF_HZ)
            H = frf(R, solver, f, vec, fr)
            entry["frf"] = {"freq_hz": fr.tolist(), "re": H.real.tolist(), "im": H.imag.tolist()}
        entry["solve_s"] = round(time.perf_counter() - t1, 2)
        out["conditions"][cond] = entry
        if log:
            log(f"  {cond}: "
                f"{', '.join(f'{x:.2f} {k[0]}' for x, k in zip(f[:6], kinds))} ({entry['solve_s']} s)")
    out["total_s"] = round(time.perf_counter() - t0, 2)
    return out
