"""The independent truth of the gap diagnosis: the piezoelectric 3D solid (tests/solid_truth.py) and its
stored cases (tests/data/solid_truth/cases.json, written by tests/make_solid_truth.py).

The solid is checked against the c^E-only solid of tests/solid_reference.py (same mesh, coupling off:
an identity), its FRF against a direct solve, its electromechanical coupling against the CUF model's
(two independent implementations of Section 2.2.6), and the stored cases against the generator's
seeded draws and documented ranges.
"""

import json
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

import make_solid_truth as mk
import solid_reference as sr
import solid_truth as st

DATA = Path(__file__).resolve().parent / "data" / "solid_truth" / "cases.json"


@pytest.fixture(scope="module")
def stored():
    return json.loads(DATA.read_text())


def test_without_coupling_the_solid_is_the_reference_solid(monkeypatch):
    """e = 0: the coupled solid's short-circuit modes equal tests/solid_reference.py's on the same mesh
    (both full thickness, 2 cells per layer).  Source: identity (the same element, quadrature and
    material data through two assembly codes); tolerance 1e-6 relative (the two codes factorise different
    matrices: 2e-7 is seen, the eigensolver's and the saddle factorisation's round-off)."""
    pzt = st._pzt

    def uncoupled(ref):
        m = pzt(ref)
        m["e"] = 0.0 * m["e"]
        return m
    monkeypatch.setattr(st, "_pzt", uncoupled)
    level = 0.5
    out = st.solve_case({}, st.Resolution(level), conditions=("short",), n_modes=5, shapes=False, with_frf=False)
    ref = sr.modal_analysis(sr.thesis_plate(), sr.MeshSpec(level, sr.BASE_H, half=False, min_cells=sr.MIN_CELLS,
                                                           layer_cells=2), n_modes=5)
    f_ref = [m["f_hz"] for m in ref["modes"]]
    assert np.allclose(out["conditions"]["short"]["f_hz"], f_ref, rtol=1e-6)


def test_frf_is_the_direct_solve():
    """Undamped actuator -> sensor FRF (as wired) by the modal sum and static remainder against a direct
    solve of the coupled system at 300 Hz (between bending 1 and torsion 1) on a coarse mesh.
    Tolerance 2e-3 (the quasi-static remainder of the truncated modes at 300 Hz)."""
    p = st.plate()
    mesh, material = st.build(p, st.Resolution(0.5))
    A = st.assemble(p, mesh, material)
    R = st.reduce(p, A)
    solver = st.SaddleSolver(R)
    f, vec = st.modes(R, solver, "as_wired", 12)
    H = st.frf(R, solver, f, vec, [300.0], rayleigh=(0.0, 0.0))[0]
    n, a = R.n_u, R.electrode["actuator"]
    w2 = (2 * np.pi * 300.0) ** 2
    Mfull = sp.block_diag([R.M, sp.csr_matrix((R.K.shape[0] - n, R.K.shape[0] - n))])
    D = (R.K - w2 * Mfull).tocsc()
    keep = np.setdiff1d(np.arange(D.shape[0]), [a])
    x = spla.spsolve(D[keep][:, keep], -D[keep][:, [a]].toarray().ravel())
    exact = x[int(np.searchsorted(keep, R.electrode["sensor"]))]
    assert H.real == pytest.approx(exact, rel=2e-3) and abs(H.imag) < 1e-12


def test_coupling_agrees_with_the_cuf_model(stored):
    """The sensor's open circuit stiffens bending 1-3 by the same factor in the solid (converged
    limits of the stored study) and in the CUF thesis_plate (97.281 / 96.563, 516.98 / 511.06,
    1357.72 / 1338.51 Hz: +0.74 / +1.16 / +1.43 %; issue 15 quotes +0.75 / +1.16 / +1.43 % from another
    solid).  Tolerance: 5 % of the rise."""
    lim = stored["convergence"]["limits"]
    cuf = np.array([97.281 / 96.563, 516.978 / 511.060, 1357.719 / 1338.509]) - 1
    solid = np.array([lim["as_wired"][f"bending {i}"]["limit"] / lim["short"][f"bending {i}"]["limit"] - 1
                      for i in (1, 2, 3)])
    assert np.allclose(solid, cuf, rtol=0.05), (solid, cuf)
    torsion = lim["as_wired"]["torsion 1"]["limit"] / lim["short"]["torsion 1"]["limit"] - 1
    assert abs(torsion) < 1e-7                      # eigensolver round-off of the extrapolated limits


def test_stored_cases_are_the_seeded_draws(stored):
    """Every stored case is the generator's draw (seeded sets, documented ranges), and its corrected
    frequencies are the raw ones times the nominal's per-mode convergence factor."""
    cases = {c["name"]: c for c in stored["cases"]}
    for s in mk.SETS:
        for c in mk.plan(s):
            got = cases[c["name"]]
            assert got["effects"] == c["effects"] and got["kind"] == c["kind"]
            for effect, values in c["effects"].items():
                for name, v in values.items():
                    lo, hi = st.RANGES[effect][name][:2]
                    assert lo <= v <= hi
    factors = stored["convergence"]["limits"]
    for c in stored["cases"]:
        for cond, entry in c["conditions"].items():
            labels = mk.labelled(entry)
            for lab, i in labels.items():
                k = factors[cond].get(lab, {}).get("factor", 1.0)
                assert entry["f_hz"][i] == pytest.approx(entry["f_raw_hz"][i] * k, rel=1e-7)
    singles = sum(c["kind"] == "single" for c in stored["cases"])
    pairs = sum(c["kind"] == "pair" for c in stored["cases"])
    assert singles >= 20 and pairs >= 10


def test_stored_accuracy(stored):
    """The convergence study's error estimate on the measured modes, bending 1-3 and torsion 1-3 (Richardson
    from levels 1.5, 2, 2.5, plus the change of the limit one level coarser), is below 0.5 %; the corrected
    level-1.5 truth of the accuracy cases agrees with the corrected level-2 solution to 0.1 % on those modes in
    every condition (measured: 0.07 % at most), except for the strip-held clamp (bending 1 0.65 %, torsion 1 and
    bending 3 0.12 %: the strips' edges are singular and converge slowly, so the partial-clamp cases are
    uncertain by about that much; docs/validation-solid.md)."""
    labels = ("bending 1", "torsion 1", "bending 2", "torsion 2", "bending 3", "torsion 3")
    lim = stored["convergence"]["limits"]
    for cond in st.CONDITIONS:
        for lab in labels:
            assert lim[cond][lab]["error"] / lim[cond][lab]["limit"] < 5e-3
    assert sorted(r["name"] for r in stored["accuracy"]) == ["dev03", "dev04", "dev05", "dev06"]
    for row in stored["accuracy"]:
        for key, v in row["rel_diff"].items():
            if key.endswith(labels):
                tol = 1e-3
                if "partial_clamp" in row["effects"]:
                    tol = 7e-3 if key.endswith("bending 1") else 1.5e-3
                assert abs(v) < tol, (row["name"], key, v)


@pytest.mark.slow
def test_nominal_case_reproduces(stored):
    """The stored development nominal re-solved at the stored level: raw frequencies to 1e-6."""
    case = next(c for c in stored["cases"] if c["name"] == "dev_nominal")
    out = st.solve_case({}, st.Resolution(stored["level"]), conditions=("as_wired",), shapes=False,
                        with_frf=False)
    n = len(case["conditions"]["as_wired"]["f_raw_hz"])
    assert np.allclose(out["conditions"]["as_wired"]["f_hz"][:n], case["conditions"]["as_wired"]["f_raw_hz"],
                       rtol=1e-6)


if __name__ == "__main__":
    sys.exit(pytest.main([__file__]))
