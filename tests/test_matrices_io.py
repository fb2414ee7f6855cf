"""Matrix import and export (MatrixMarket, npz, MUL2-style triplets) and imported systems."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

from avc.cuf.structure import load_structure
from avc.errors import DataFileError
from avc.io.matrices import LARGE, read_matrices, write_matrices
from avc.systems.imported import structure_matrices, system_from_matrices
from avc.systems.second_order import SecondOrderSystem

COARSE = [("beam.breaks_mm", [0, 8, 28, 48, 68, 88, 108]), ("section.nx", 3)]


@pytest.fixture(scope="module")
def plate(models_dir):
    s = load_structure(models_dir / "thesis_plate.toml", COARSE)
    tip = int(s.dofmap.dofs(s.dofmap.select_nodes(x=0.03, y=0.108, z=0.0), 2)[0])
    F = np.zeros(s.n_dofs)
    F[tip] = 1.0
    mset, fixed = structure_matrices(s, F)
    return s, mset, fixed, tip


def _same(a, b, rtol=1e-15):
    assert abs(a - b).max() <= rtol * abs(b).max()


@pytest.mark.parametrize("fmt", ["mtx", "npz"])
def test_round_trip_exact_formats(plate, tmp_path, fmt):
    """MatrixMarket and npz: K, M, F and the connectivity read back as written (17 digits: round-off, 1e-15)."""
    _s, mset, _fixed, _tip = plate
    path = write_matrices(tmp_path / ("set.npz" if fmt == "npz" else "set"), mset, fmt)
    back = read_matrices(path)
    _same(back.K, mset.K)
    _same(back.M, mset.M)
    np.testing.assert_array_equal(back.F, mset.F)
    np.testing.assert_array_equal(back.dof_node, mset.dof_node)
    np.testing.assert_array_equal(back.dof_field, mset.dof_field)
    np.testing.assert_allclose(back.node_xyz, mset.node_xyz, rtol=1e-15)
    assert len(back.constrained) == 0


def test_mul2_constrained_dofs_detected_and_removed(plate, mul2_folder):
    """MUL2 triplets with the clamp and the grounded potentials as a 1e20 diagonal (Section 2.4.1): exactly those
    DOFs are detected and removed (Section 2.4.2), leaving K, M, F of the free DOFs (1e-15)."""
    s, mset, fixed, _tip = plate
    path = mul2_folder
    assert f" {LARGE:.17g}" in (path / "K.txt").read_text()
    back = read_matrices(path)
    np.testing.assert_array_equal(back.constrained, fixed)
    free = s.free
    _same(back.K, mset.K[free][:, free])
    _same(back.M, mset.M[free][:, free])
    np.testing.assert_array_equal(back.F, mset.F[free])


def test_imported_matrices_give_the_same_system(plate, mul2_folder):
    """An imported MUL2 set becomes a SecondOrderSystem (potentials algebraic) with the FRF of the system built
    from the structure's own free DOFs (tip force -> tip uz, Rayleigh Table 11), relative 1e-9."""
    s, mset, fixed, tip = plate
    back = read_matrices(mul2_folder)
    imported = system_from_matrices(back, {"tip_uz": tip}, damping=(4.5, 2.25e-6))
    assert len(imported.algebraic) == np.sum(s.dofmap.dof_field[s.free] == 3)
    free = s.free
    C = sp.csr_matrix(([1.0], ([0], [int(np.searchsorted(free, tip))])), shape=(1, len(free)))
    from avc.systems.damping import rayleigh
    direct = rayleigh(SecondOrderSystem(s.M[free][:, free], None, s.K[free][:, free], mset.F[free][:, None], C_d=C),
                      4.5, 2.25e-6)
    w = 2 * np.pi * np.array([50.0, 500.0, 1500.0])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        np.testing.assert_allclose(imported.frequency_response(w).frdata, direct.frequency_response(w).frdata,
                                   rtol=1e-9)


@pytest.fixture(scope="module")
def mul2_folder(plate, tmp_path_factory):
    _s, mset, fixed, _tip = plate
    return write_matrices(tmp_path_factory.mktemp("mul2") / "good", mset, "mul2", constrained=fixed)


def _mul2(tmp_path, folder):
    import shutil
    return Path(shutil.copytree(folder, tmp_path / "bad"))


def _edit(path, name, fn):
    lines = (path / name).read_text().splitlines(keepends=True)
    (path / name).write_text("".join(fn(lines)))


@pytest.mark.parametrize("name, edit, message, line", [
    ("K.txt", lambda L: L[:4] + ["3 4 abc\n"] + L[4:], "non-numeric", 5),
    ("M.txt", lambda L: L[:2] + ["99999 1 1.0\n"] + L[2:], "outside the", 3),
    ("M.txt", lambda L: L + ["1 2 5.0\n"], "not symmetric", None),
    ("F.txt", lambda L: L[:-1], "load values", None),
    ("K.txt", lambda L: L[:1] + ["1 2\n"] + L[1:], "expected 3 columns", 2),
])
def test_corrupt_mul2_files_fail_with_line_and_reason(mul2_folder, tmp_path, name, edit, message, line):
    path = _mul2(tmp_path, mul2_folder)
    _edit(path, name, edit)
    with pytest.raises(DataFileError, match=message) as err:
        read_matrices(path)
    assert name in str(err.value)
    if line is not None:
        assert err.value.line == line


def test_asymmetric_mass_names_its_line(mul2_folder, tmp_path):
    """The asymmetric entry is reported at the line that wrote it."""
    path = _mul2(tmp_path, mul2_folder)
    n_lines = len((path / "M.txt").read_text().splitlines())
    _edit(path, "M.txt", lambda L: L + ["1 2 5.0\n"])
    with pytest.raises(DataFileError, match="not symmetric") as err:
        read_matrices(path)
    assert err.value.file.endswith("M.txt") and err.value.line == n_lines + 1


def test_missing_or_inconsistent_connectivity(plate, mul2_folder, tmp_path):
    path = _mul2(tmp_path, mul2_folder)
    (path / "connectivity.txt").unlink()
    with pytest.raises(DataFileError, match="not found") as err:
        read_matrices(path, "mul2")
    assert "connectivity.txt" in str(err.value)
    _s, mset, _fixed, _tip = plate
    folder = write_matrices(tmp_path / "mtx", mset, "mtx")
    _edit(folder, "connectivity.txt", lambda L: L[:-3])
    with pytest.raises(DataFileError, match="connectivity lists"):
        read_matrices(folder)
    bad = tmp_path / "x.npz"
    np.savez(bad, n=3)
    with pytest.raises(DataFileError, match="missing arrays"):
        read_matrices(bad)
