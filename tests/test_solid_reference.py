"""Tests of the independent 3D solid reference of the thesis plate (tests/solid_reference.py).

The stored reference (tests/data/solid_plate_reference.json) is what the CUF
model with ``--electrodes short`` is compared with; these tests check the
solid model itself against closed forms and its own assembly, and check that
the stored figures are reproducible and consistent with their convergence
study.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.linalg

import solid_reference as sr

# Aluminium of [materials.aluminium] (thesis Table 4), thesis plate footprint.
E_AL, RHO_AL = 69.489e9, 2520.110
LENGTH, WIDTH, THICK = 0.108, 0.060, 1.0e-3


@pytest.fixture(scope="module")
def stored():
    return json.loads(sr.JSON_PATH.read_text())


def test_assembly_matches_scikit_fem(reference):
    """The per-material scaled element matrices equal scikit-fem's own assembly of every element.

    Source: exact identity (box elements, exact 3x3x3 Gauss integration); tolerance 1e-12
    relative, round-off.
    """
    lam = sr.thesis_plate(reference)
    mesh, material = sr.build_mesh(lam, sr.MeshSpec(1, 20e-3, half=True))
    K, M, _ = sr.assemble(lam, mesh, material)
    K_ref, M_ref = sr.assemble_direct(lam, mesh, material)
    assert abs(K - K_ref).max() <= 1e-12 * abs(K_ref).max()
    assert abs(M - M_ref).max() <= 1e-12 * abs(M_ref).max()
    # total mass: aluminium 108 x 60 x 1 mm plus two PZT patches 60 x 60 x 0.5 mm, half model
    mass = 0.5 * (0.108 * 0.06 * 1e-3 * 2520.110 + 2 * 0.06 * 0.06 * 0.5e-3 * 7511.0)
    assert M.sum() / 3 == pytest.approx(mass, rel=1e-12)


def test_stiffness_tensor_of_pzt5h(reference):
    """Voigt -> tensor mapping of the c^E of [materials.pzt5h] (poling z).

    Source: the definition sigma_ij = C_ijkl eps_kl with Voigt order xx, yy, zz,
    yz, xz, xy (IEEE Std 176-1987); exact.  Also the thin-layer in-plane
    plane-stress modulus c11 - c13^2 / c33, about 66 GPa (issue 3).
    """
    pz = reference["materials"]["pzt5h"]
    c = {k: pz[f"{k}_GPa"] * 1e9 for k in ("c11", "c12", "c13", "c33", "c44", "c66")}
    T = sr._tensor(sr.transverse_voigt(**c))
    assert T[2, 2, 2, 2] == c["c33"] and T[0, 0, 2, 2] == c["c13"] == T[2, 2, 1, 1]
    assert T[0, 0, 1, 1] == c["c12"] and T[1, 1, 1, 1] == c["c11"]
    assert T[1, 2, 2, 1] == c["c44"] == T[0, 2, 0, 2] and T[0, 1, 1, 0] == c["c66"]
    assert np.allclose(T, T.transpose(1, 0, 2, 3)) and np.allclose(T, T.transpose(2, 3, 0, 1))
    assert (c["c11"] - c["c13"] ** 2 / c["c33"]) / 1e9 == pytest.approx(66.09, abs=0.01)


def test_homogeneous_cantilever_matches_euler_bernoulli():
    """Isotropic plate with nu = 0: first two bending modes against Euler-Bernoulli.

    With nu = 0 the cylindrical bending of a free-edged plate is exactly a beam
    (Kirchhoff plate: M_xx and the edge shear vanish identically), so the 3D
    solution differs from f_n = lambda_n^2 / (2 pi L^2) sqrt(E t^2 / (12 rho))
    (lambda_1 = 1.875104, lambda_2 = 4.694091; Blevins, Formulas for Natural
    Frequency and Mode Shape, Table 8-1) only by shear and rotary inertia,
    O((t/L)^2) ~ 1e-4, and by discretisation.  Tolerances 0.2 % (mode 1) and
    0.8 % (mode 2) at this mesh.  Conforming elements with exact integration
    give upper bounds (Rayleigh-Ritz), so the nested refinement must lower
    every frequency.
    """
    lam = sr.homogeneous_plate(WIDTH, LENGTH, THICK, E_AL, 0.0, RHO_AL)
    coarse = sr.modal_analysis(lam, sr.MeshSpec(1, 13.5e-3, half=True), n_modes=4)
    fine = sr.modal_analysis(lam, sr.MeshSpec(2, 13.5e-3, half=True), n_modes=4)
    beam = math.sqrt(E_AL * THICK ** 2 / (12 * RHO_AL)) / (2 * math.pi * LENGTH ** 2)
    f1, f2 = (lam_n ** 2 * beam for lam_n in (1.875104069, 4.694091133))
    assert [m["label"] for m in fine["modes"]] == ["bending", "torsion", "bending", "torsion"]
    b1, b2 = fine["bending_hz"][:2]
    assert b1 == pytest.approx(f1, rel=2e-3)
    assert b2 == pytest.approx(f2, rel=8e-3)
    assert b1 > f1 * (1 - 1e-3)          # upper bound up to the O((t/L)^2) shear correction
    assert np.all(np.array([m["f_hz"] for m in fine["modes"]])
                  < np.array([m["f_hz"] for m in coarse["modes"]]))


def test_half_model_equals_full_model_for_flexural_modes(reference):
    """Mid-plane symmetry: the half model reproduces the full model's flexural modes.

    Source: exact symmetry of the laminate about z = 0 (same c^E above and below);
    the half model uses the same cells, so tolerance 1e-7 relative (round-off of
    the shift-invert solve of a stiffness with condition ~1e10).
    """
    lam = sr.thesis_plate(reference)
    half = sr.modal_analysis(lam, sr.MeshSpec(1, 20e-3, half=True), n_modes=4)
    full = sr.modal_analysis(lam, sr.MeshSpec(1, 20e-3, half=False), n_modes=4)
    assert [m["f_hz"] for m in half["modes"]] == pytest.approx(
        [m["f_hz"] for m in full["modes"]], rel=1e-7)
    assert [m["label"] for m in half["modes"]] == [m["label"] for m in full["modes"]]


def test_richardson_recovers_a_known_rate():
    """Richardson extrapolation of f = 3 + 2 h^1.7 on h = 3, 2, 1.5: exact rate and limit.

    Source: the model itself; tolerance 1e-9.
    """
    h = np.array([3.0, 2.0, 1.5])
    r = sr.richardson(h, 3 + 2 * h ** 1.7)
    assert r["rate"] == pytest.approx(1.7, rel=1e-9)
    assert r["limit"] == pytest.approx(3.0, rel=1e-9)


def test_stored_reference_is_consistent(stored):
    """The stored study: monotone convergence from above, a small error estimate, mode families.

    Conforming elements with exact integration give upper bounds of the exact
    frequencies (Rayleigh-Ritz), so every mesh lies above the extrapolated
    limit.  The error estimate must be below 0.5 %, a quarter of the 2 %
    tolerance the CUF model is checked with (issue 3).
    """
    runs = stored["runs"]
    assert len(runs) >= 3
    for k, b in enumerate(stored["bending"]):
        series = [r["bending_hz"][k] for r in runs]
        assert np.all(np.diff(series) < 0)
        assert b["f_hz"] < series[-1]
        assert b["rel_error"] < 5e-3
        assert b["rate_fine"] is not None and b["rate_fine"] > 0.5
    labels = [m["label"] for m in runs[-1]["modes"]]
    assert labels[:5] == ["bending", "torsion", "bending", "torsion", "bending"]
    # the full-thickness model: no in-plane mode among the first eight, the
    # first lateral (in-plane bending) one above them
    full = [m["label"] for m in stored["full_model"]["modes"]]
    assert not {"lateral", "axial"} & set(full[:8])
    assert "lateral" in full[8:]


def _stepped_beam_hz(lam, modulus, n=216, count=3):
    """Euler-Bernoulli frequencies of the stepped cantilever (Hermite beam elements).

    ``modulus(C)`` turns a 6x6 stiffness into the bending modulus of a layer.
    """
    width, length = lam.width, lam.length
    blocks = lam.blocks
    h = length / n
    K = np.zeros((2 * n + 2,) * 2)
    M = np.zeros_like(K)
    for e in range(n):
        yc = (e + 0.5) * h
        here = [b for b in blocks if b.y0 < yc < b.y1]
        EI = sum(modulus(lam.stiffness[b.material]) * width * (b.z1 ** 3 - b.z0 ** 3) / 3
                 for b in here)
        rA = sum(lam.density[b.material] * width * (b.z1 - b.z0) for b in here)
        k = np.array([[12, 6 * h, -12, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                      [-12, -6 * h, 12, -6 * h], [6 * h, 2 * h * h, -6 * h, 4 * h * h]])
        m = np.array([[156, 22 * h, 54, -13 * h], [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                      [54, 13 * h, 156, -22 * h], [-13 * h, -3 * h * h, -22 * h, 4 * h * h]])
        i = slice(2 * e, 2 * e + 4)
        K[i, i] += EI / h ** 3 * k
        M[i, i] += rA * h / 420 * m
    w = scipy.linalg.eigh(K[2:, 2:], M[2:, 2:], eigvals_only=True)[:count]
    return np.sqrt(w) / (2 * np.pi)


def test_stored_bending_lies_between_beam_and_plate_bounds(stored, reference):
    """The converged 3D bending frequencies lie between two Euler-Bernoulli estimates.

    Source: laminated Euler-Bernoulli beam of the stepped section (Hermite
    elements, converged), with each layer's bending modulus taken (a) in
    uniaxial stress, 1/s_yy (the narrow-beam limit, softer), and (b) in
    cylindrical bending, Q_yy = (C - C_:z C_z: / C_zz)_yy with eps_xx = 0 (the
    wide-plate limit, stiffer).  A 60 mm wide plate lies between them (the
    homogeneous test plate with nu = 0.307 sits 56 % of the way).  Shear
    deformation only lowers the 3D values, so the lower bound is checked with
    a 2 % allowance for modes 2 and 3 (shear correction ~ (mode * t / L)^2 * E/G).
    """
    lam = sr.thesis_plate(reference)

    def uniaxial(C):
        return 1.0 / np.linalg.inv(C)[1, 1]

    def cylindrical(C):
        return C[1, 1] - C[1, 2] ** 2 / C[2, 2]

    soft, stiff = _stepped_beam_hz(lam, uniaxial), _stepped_beam_hz(lam, cylindrical)
    solid = np.array([b["f_hz"] for b in stored["bending"]])
    assert solid[0] > soft[0] and np.all(solid[1:] > 0.98 * soft[1:])
    assert np.all(solid < stiff)


@pytest.mark.slow
def test_moderate_mesh_reproduces_stored_study(stored, reference):
    """Recompute the moderate mesh of the study: same numbers, within the stated error.

    Source: tests/data/solid_plate_reference.json (this code); the rerun must
    reproduce the stored frequencies to 1e-6 relative (deterministic solver),
    and the converged first three bending frequencies must lie below it by at
    most its own distance to the limit plus the limit's error estimate.
    """
    lam = sr.thesis_plate(reference)
    row = next(r for r in stored["runs"] if r["level"] == sr.MODERATE_LEVEL)
    spec = sr.MeshSpec(sr.MODERATE_LEVEL, stored["base_h_mm"] * 1e-3, half=True,
                       min_cells=stored["min_cells"], layer_cells=stored["layer_cells"])
    run = sr.modal_analysis(lam, spec)
    assert run["dofs"] == row["dofs"]
    assert [m["f_hz"] for m in run["modes"]] == pytest.approx(
        [m["f_hz"] for m in row["modes"]], rel=1e-6)
    assert [m["label"] for m in run["modes"]] == [m["label"] for m in row["modes"]]
    for f, b in zip(run["bending_hz"], stored["bending"]):
        assert b["f_hz"] - b["error_hz"] < f
