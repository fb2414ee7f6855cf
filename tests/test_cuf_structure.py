"""Mechanical CUF FEM: matrix properties, rigid-body modes, patch test, closed forms, convergence."""

import textwrap

import numpy as np
import pytest

from avc.cuf import classical
from avc.cuf.assembly import BeamMesh, assemble
from avc.cuf.expansions import LagrangeExpansion, TaylorExpansion
from avc.cuf.materials import isotropic
from avc.cuf.section import Section, quad_cell
from avc.cuf.shapes import BEAM_ELEMENTS
from avc.cuf.structure import load_structure

E, NU, RHO = 70e9, 0.3, 2700.0


def write_model(tmp_path, body, name="m.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(body))
    return path


def cantilever(tmp_path, expansion="LE", element="B4", elements=8, nu=NU, nx=2, nz=2, length=1.0, side=0.05,
               sec_element="L9"):
    return write_model(tmp_path, f"""
        [materials.m]
        E = {E}
        nu = {nu}
        rho = {RHO}
        [beam]
        length = {length}
        elements = {elements}
        element = "{element}"
        [section]
        expansion = "{expansion}"
        [[section.regions]]
        material = "m"
        x = [{-side / 2}, {side / 2}]
        z = [{-side / 2}, {side / 2}]
        nx = {nx}
        nz = {nz}
        element = "{sec_element}"
        [[bc]]
        where = {{ y = 0.0 }}
        [[loads]]
        at = [0.0, {length}, 0.0]
        force = [0.0, 0.0, 1.0]
        [[probes]]
        name = "tip"
        at = [0.0, {length}, 0.0]
        """, name=f"cant_{expansion}_{element}_{elements}_{nx}.toml")


def distorted_section():
    """Four L9 cells meeting at an off-centre point: non-affine quadrilaterals."""
    p = {"a": (-0.5, -0.5), "b": (0.5, -0.5), "c": (0.5, 0.5), "d": (-0.5, 0.5), "m": (0.13, -0.08),
         "ab": (0.0, -0.5), "bc": (0.5, 0.1), "cd": (-0.05, 0.5), "da": (-0.5, 0.0)}
    quads = [("a", "ab", "m", "da"), ("ab", "b", "bc", "m"), ("m", "bc", "c", "cd"), ("da", "m", "cd", "d")]
    return Section("distorted", [quad_cell([p[k] for k in q], "L9", "m", "r") for q in quads])


@pytest.mark.parametrize("expansion", [TaylorExpansion(3), LagrangeExpansion()])
def test_matrices_symmetric_and_free_beam_has_six_rigid_modes(expansion):
    mats = {"m": isotropic("m", E, NU, RHO)}
    beam = BeamMesh.from_breaks(BEAM_ELEMENTS["B3"], [0.0, 0.3, 1.0, 1.2], ["s"] * 3)
    asm = assemble(beam, {"s": distorted_section()}, expansion, mats)
    K, M = asm.K, asm.M
    for A in (K, M):
        assert abs(A - A.T).max() <= 1e-12 * abs(A).max()
    # free-free: six zero eigenvalues (rigid-body motions), the seventh clearly positive
    w = np.sort(np.linalg.eigvalsh(np.linalg.solve(np.linalg.cholesky(M.toarray()),
                                                   np.linalg.solve(np.linalg.cholesky(M.toarray()), K.toarray()).T)))
    assert np.all(np.abs(w[:6]) < 1e-8 * w[6])
    assert w[6] > 0


@pytest.mark.parametrize("expansion", [TaylorExpansion(2), LagrangeExpansion()])
def test_patch_test_linear_field_is_exact(expansion):
    """A linear field of uniaxial stress (plus a rigid motion) on a distorted mesh needs forces only
    at the loaded ends: K u vanishes at every other DOF (patch test)."""
    mats = {"m": isotropic("m", E, NU, RHO)}
    beam = BeamMesh.from_breaks(BEAM_ELEMENTS["B3"], [0.0, 0.3, 1.0, 1.2], ["s"] * 3)
    asm = assemble(beam, {"s": distorted_section()}, expansion, mats)
    dm = asm.dofmap
    eps, W = 1e-3, np.array([[0, 2e-3, -1e-3], [-2e-3, 0, 0.5e-3], [1e-3, -0.5e-3, 0]])
    G = np.diag([-NU * eps, eps, -NU * eps]) + W       # grad u: uniaxial strain + rotation
    c = np.array([1e-4, -2e-4, 3e-4])
    u = np.zeros(dm.n_dofs)
    y = dm.node_xyz[:, 1]
    for f in range(3):
        d = dm.dofs(np.arange(dm.n_nodes), f)
        if isinstance(expansion, TaylorExpansion):
            # coefficients of 1, x, z in the centred, scaled Taylor basis
            xc, zc = asm.section_center
            hx, hz = asm.section_scale
            p, q = dm.node_term[:, 0], dm.node_term[:, 1]
            val = np.where((p == 0) & (q == 0), c[f] + G[f, 1] * y + G[f, 0] * xc + G[f, 2] * zc, 0.0)
            val += np.where((p == 1) & (q == 0), G[f, 0] * hx, 0.0) + np.where((p == 0) & (q == 1), G[f, 2] * hz, 0.0)
        else:
            x, zz = dm.node_xyz[:, 0], dm.node_xyz[:, 2]
            val = c[f] + G[f, 0] * x + G[f, 1] * y + G[f, 2] * zz
        u[d] = val
    r = asm.K @ u
    interior = (y > 1e-9) & (y < 1.2 - 1e-9)
    idx = np.concatenate([dm.dofs(np.flatnonzero(interior), f) for f in range(3)])
    assert np.abs(r[idx]).max() <= 1e-9 * np.abs(r).max()
    assert np.abs(r).max() > 0


def test_cantilever_matches_timoshenko_and_euler_bernoulli(tmp_path):
    """Slender cantilever (L/h = 20, nu = 0): tip deflection and frequencies against closed forms."""
    s = load_structure(cantilever(tmp_path, nu=0.0, elements=10))
    props = classical.section_properties(next(iter(s.sections.values())), s.materials)
    tip = s.static().probes["tip"][2]
    eb = classical.cantilever_tip_deflection(1.0, 1.0, props.EI_x)
    tb = classical.cantilever_tip_deflection(1.0, 1.0, props.EI_x, kGA=5 / 6 * props.GA)
    assert abs(tip - tb) / tb < 0.01                     # Timoshenko (k = 5/6), 1 %
    assert 0 < (tip - eb) / eb < 0.02                    # shear adds < 2 % at L/h = 20
    f_eb = classical.cantilever_frequencies(3, 1.0, props.EI_x, props.rhoA)
    f = s.modal(8).first("bending", 3)
    assert np.allclose(f, f_eb, rtol=0.03)               # shear and rotary inertia lower them slightly
    assert np.all(f < f_eb)


@pytest.mark.parametrize("element,integration,n_el,rate", [
    ("B2", "reduced", [4, 8, 16, 32], 2.0),     # linear elements: O(h^2)
    ("B2", "full", [16, 32, 64], 2.0),          # shear locking delays the asymptotic rate
    ("B3", "reduced", [2, 4, 8, 16], 4.0),      # quadratic: O(h^4) for the eigenvalue
    ("B3", "full", [8, 16, 32], 4.0),
])
def test_cantilever_convergence_rate_in_beam_elements(tmp_path, element, integration, n_el, rate):
    """Error of the first bending frequency against a B4 x 32 reference falls as h^p: fit p on the finest
    meshes and compare it with the element's theoretical rate (within 15 %)."""
    ref = load_structure(cantilever(tmp_path, expansion="TE2", element="B4", elements=32, nu=0.0))
    f_ref = ref.modal(3).first("bending", 1)[0]
    f1 = [load_structure(cantilever(tmp_path, expansion="TE2", element=element, elements=n, nu=0.0),
                         [("beam.integration", integration)]).modal(3).first("bending", 1)[0] for n in n_el]
    err = np.abs(np.array(f1) - f_ref)
    observed = -np.polyfit(np.log(n_el[-3:]), np.log(err[-3:]), 1)[0]
    assert abs(observed - rate) < 0.15 * rate, (f1, observed)


def test_taylor_and_lagrange_converge_to_the_same_cantilever(tmp_path):
    """TE of increasing order and LE with refined sections approach the same tip deflection."""
    vals = {}
    for exp in ("TE1", "TE2", "TE3", "TE4"):
        vals[exp] = load_structure(cantilever(tmp_path, expansion=exp, nx=1, nz=1)).static().probes["tip"][2]
    le = load_structure(cantilever(tmp_path, nx=4, nz=4)).static().probes["tip"][2]
    errs = [abs(vals[e] - le) / le for e in ("TE1", "TE2", "TE3", "TE4")]
    assert errs[0] > 0.1          # TE1 with the 3D law is stiff (Poisson locking)
    assert errs[1] < 0.01 and errs[3] < 0.002
    assert errs[3] <= errs[1]
