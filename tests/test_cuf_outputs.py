"""Mode classification, orthotropic materials, CLI JSON, exports and the first main job."""

import json

import meshio
import numpy as np
import pytest

from avc.cli import main
from avc.cuf.materials import isotropic, orthotropic_stiffness, rotation_z
from avc.cuf.structure import load_structure

BOX = "models/box_beam.toml"


def test_box_beam_mode_kinds():
    """Square box: bending and lateral pairs at equal frequency, then torsion, later axial."""
    m = load_structure(BOX).modal(10)
    kinds = m.kinds
    assert sorted(kinds[:2]) == ["bending", "lateral"]
    assert np.isclose(m.frequencies_hz[0], m.frequencies_hz[1], rtol=1e-6)
    assert "torsion" in kinds and "axial" in kinds
    assert np.all(m.fractions.max(axis=1) > 0.9)
    assert len(m.first("bending", 3)) == 3


def test_orthotropic_reduces_to_isotropic_and_rotates():
    E, nu = 70e9, 0.3
    G = E / (2 * (1 + nu))
    C = orthotropic_stiffness(E, E, E, nu, nu, nu, G, G, G)
    assert np.allclose(C, isotropic("m", E, nu, 1.0).C, rtol=1e-12)
    C2 = orthotropic_stiffness(150e9, 10e9, 10e9, 0.3, 0.3, 0.4, 5e9, 5e9, 3.5e9)
    from avc.cuf.materials import Material
    R = Material("f", 1.0, C2).rotated(rotation_z(np.pi / 2)).C
    assert np.isclose(R[1, 1], C2[0, 0]) and np.isclose(R[0, 0], C2[1, 1])   # fibre from x to y


def test_orthotropic_fibre_direction_changes_cantilever_stiffness(tmp_path):
    body = """
[materials.ply]
type = "orthotropic"
E1_GPa = 150.0
E2_GPa = 10.0
E3_GPa = 10.0
nu12 = 0.3
nu13 = 0.3
nu23 = 0.4
G12_GPa = 5.0
G13_GPa = 5.0
G23_GPa = 3.5
rho = 1600.0
angle_deg = {angle}
[beam]
length = 0.5
elements = 6
[section]
expansion = "TE3"
[[section.regions]]
material = "ply"
x = [-0.01, 0.01]
z = [-0.005, 0.005]
[[bc]]
where = {{ y = 0.0 }}
"""
    f = {}
    for angle in (0, 90):
        p = tmp_path / f"ply{angle}.toml"
        p.write_text(body.format(angle=angle))
        f[angle] = load_structure(p).modal(3).first("bending", 1)[0]
    # fibres along the beam (angle 90: axis 1 -> y) make it much stiffer in bending
    assert f[90] / f[0] == pytest.approx(np.sqrt(150 / 10), rel=0.1)


def test_modal_json_and_exports(tmp_path, capsys):
    vtu, png = tmp_path / "m.vtu", tmp_path / "m.png"
    assert main(["modal", BOX, "--modes", "4", "--json", "--export", str(vtu), "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["nodes"] == 1488 and out["dofs"] == 4464 and len(out["modes"]) == 4
    assert set(out["modes"][0]) == {"f_hz", "kind"}
    mesh = meshio.read(vtu)
    assert "hexahedron" in mesh.cells_dict and "mode_4" in mesh.point_data
    assert mesh.point_data["mode_1"].shape == (len(mesh.points), 3)
    assert png.stat().st_size > 10_000


def test_static_json(capsys):
    assert main(["static", BOX, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["dofs"] == 4464 and len(out["probes"]["load_point"]) == 3


def test_failed_run_leaves_no_report(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[beam]\nlength = 1.0\n")
    out = tmp_path / "rep"
    out.mkdir()
    (out / "keep.txt").write_text("earlier results")
    assert main(["run", str(bad), "--out", str(out), "--quiet"]) == 2
    assert (out / "keep.txt").read_text() == "earlier results"


def test_stiff_spring_clamp_tends_to_the_fixed_clamp():
    """An elastic foundation on y = 0 lowers the frequencies, and tends to the fixed clamp as k grows."""
    fixed = load_structure("models/thesis_plate.toml").modal(6).first("bending", 3)
    prev = np.zeros(3)
    for k in (1e12, 1e14, 1e17):
        s = load_structure("models/thesis_plate.toml", [("bc.0.type", "spring"), ("bc.0.stiffness", k)])
        f = s.modal(6).first("bending", 3)
        assert np.all(f < fixed * (1 + 1e-9)) and np.all(f > prev)
        prev = f
    assert np.all(np.abs(prev / fixed - 1) < 1e-3)


def test_tip_mass_on_a_cantilever(tmp_path):
    """Euler-Bernoulli cantilever with a tip mass M = 2 m_beam: 1 + cos(bL) cosh(bL)
    + (M / m) bL (cos(bL) sinh(bL) - sin(bL) cosh(bL)) = 0 (Blevins); 1 % (shear, rotary inertia)."""
    from scipy.optimize import brentq
    import sys
    sys.path.insert(0, str(__import__("pathlib").Path(__file__).parent))
    from test_cuf_structure import cantilever
    from avc.cuf import classical
    path = cantilever(tmp_path, nu=0.0, elements=10)
    m_beam = 2700.0 * 0.05**2 * 1.0
    s = load_structure(path, [("masses", [{"at": [0.0, 1.0, 0.0], "mass": 2 * m_beam}])])
    props = classical.section_properties(next(iter(s.sections.values())), s.materials)
    ratio = 2.0
    g = lambda b: 1 + np.cos(b) * np.cosh(b) + ratio * b * (np.cos(b) * np.sinh(b) - np.sin(b) * np.cosh(b))
    bl = brentq(g, 0.3, 1.8)
    f_exact = bl**2 / (2 * np.pi) * np.sqrt(props.EI_x / props.rhoA)
    f = s.modal(4).first("bending", 1)[0]
    assert abs(f / f_exact - 1) < 0.01, (f, f_exact)


def test_ill_conditioned_model_is_reported_not_returned():
    """A 10 um stiff bond layer on 10 mm wide cells gives a negative Rayleigh quotient: the modal
    solver must raise instead of returning a zero frequency."""
    import dataclasses
    from avc.cuf.structure import build_structure
    from avc.errors import ConvergenceError
    from avc.gap.effects import REGISTRY, Param, apply_effects
    from avc.gap.predict import Predictor
    from avc.io.model import validate_model
    p = Predictor("models/thesis_plate.toml", [("beam.breaks_mm", [0, 8, 38, 68, 108]), ("section.nx", 2),
                                               ("beam.element", "B4")])
    wide = dataclasses.replace(REGISTRY["bond_layer"], params=(Param("thickness", 1e-6, 1e-3, 1e-5),
                                                               Param("E", 1e8, 1e11, 1e9)))
    raw = apply_effects(p.raw, [(wide, {"thickness": 0.0101e-3, "E": 9.9e9})])
    with pytest.raises(ConvergenceError, match="negative eigenvalues"):
        build_structure(validate_model(raw, file=p.path)).modal(6)
