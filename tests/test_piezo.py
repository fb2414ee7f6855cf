"""Piezoelectric CUF (issue 3): node-dependent kinematics, electrodes, condensation, the thesis plate."""

import json
import textwrap
from pathlib import Path

import numpy as np
import pytest

from avc.cli import main
from avc.cuf.structure import load_structure
from avc.systems.condensation import ExplicitCondensation, ImplicitCondensation, partition

PLATE = "models/thesis_plate.toml"
COARSE = [("beam.breaks_mm", [0, 8, 28, 48, 68, 88, 108]), ("section.nx", 3)]   # 1701 DOFs (Table 24 mesh 3)
DATA = Path(__file__).resolve().parent / "data"


@pytest.fixture(scope="module")
def plate():
    return load_structure(PLATE)


def test_thesis_plate_size(plate, reference):
    """Section 3.1: 1573 nodes and 5733 DOFs (3 per node + 1 potential per node of a piezo element)."""
    assert plate.n_nodes == reference["plate"]["fem_mesh"]["nodes"] == 1573
    assert plate.n_dofs == reference["plate"]["fem_mesh"]["dofs"] == 5733
    assert len(plate.dofmap.electric) == 5733 - 3 * 1573


def test_short_circuit_matches_3d_solid(plate):
    """Short-circuited patches against the converged 3D solid (27-node hexahedra, c^E): within 2 %."""
    solid = [m["f_hz"] for m in json.loads((DATA / "solid_plate_reference.json").read_text())["bending"]]
    f = plate.modal(10, electrodes="short").first("bending", 3)
    assert np.all(np.abs(f / solid - 1) < 0.02), (f, solid)


def test_thesis_electrical_conditions_match_table_6(plate, reference):
    """Every potential free but the grounded planes: Table 6 (98.53, 526.5, 1430.6 Hz) within 3 %."""
    f = plate.modal(10, electrodes="thesis").first("bending", 3)
    ref = np.array(reference["plate"]["modal"]["bending_hz"])
    assert np.all(np.abs(f / ref - 1) < 0.03), f


def test_electrical_conditions_order_the_frequencies(plate):
    """Short < open (floating sensor) < thesis (no equipotential faces) for every bending mode."""
    fs, fo, ft = (plate.modal(10, electrodes=m).first("bending", 3) for m in ("short", "open", "thesis"))
    assert np.all(fs < fo) and np.all(fo < ft)


def test_adjusted_boundary_lowers_the_first_mode(reference):
    """Table 8: fixing only the nodes near the bolts lowers f1 most (82.3, 511.8, 1362.3 Hz); 5 %."""
    s = load_structure("models/thesis_plate_adjusted.toml")
    f = s.modal(10, electrodes="thesis").first("bending", 3)
    ref = np.array(reference["prototypes"]["adjusted_model_hz"])
    assert np.all(np.abs(f / ref - 1) < 0.05), f
    ideal = load_structure(PLATE).modal(10, electrodes="thesis").first("bending", 3)
    drop = 1 - f / ideal
    assert drop[0] > drop[1] and drop[0] > drop[2] and drop[0] > 0.15


def test_tip_displacement_for_one_volt_is_mesh_converged(plate):
    """1 V on the top electrode drives a field against the +z poling: the top patch extends (d31 < 0)
    and the tip moves down (-z).  The value on the thesis mesh is within 3 % of a mesh with twice the
    beam elements (Table 24 prints -2.62e-7 m: see docs/cuf.md for the difference)."""
    tip = plate.static({"actuator": 1.0}).probes["tip"][2]
    fine = load_structure(PLATE, [("beam.breaks_mm", [0, 4, 8] + list(range(13, 109, 5)))])
    tip_fine = fine.static({"actuator": 1.0}).probes["tip"][2]
    assert tip < 0 and tip_fine < 0
    assert abs(tip / tip_fine - 1) < 0.03


def test_open_circuit_stiffening_of_a_thin_patch(tmp_path, reference):
    """A thin PZT-5H patch with no electrode in uniform strain (eps_xx = 0, sigma_zz = 0): the axial modulus
    rises from c11 - c13^2/c33 (short) by e31*^2/eps33* (open), ~66 to ~97 GPa ([materials.pzt5h])."""
    m = reference["materials"]["pzt5h"]
    c11, c13, c33 = (m[k] * 1e9 for k in ("c11_GPa", "c13_GPa", "c33_GPa"))
    e31, e33, eps33 = m["e31_C_m2"], m["e33_C_m2"], m["eps33_F_m"]
    short = c11 - c13**2 / c33
    e31s, eps33s = e31 - e33 * c13 / c33, eps33 + e33**2 / c33
    open_ = short + e31s**2 / eps33s
    assert abs(short / 1e9 - 66.1) < 0.1 and abs(open_ / 1e9 - 97.2) < 0.2
    body = PATCH.format(**{k: m[k] for k in m if k != "poling"})
    path = tmp_path / "patch.toml"
    for case, extra, expected in (("short", GROUND_BOTH, short), ("open", GROUND_POINT, open_)):
        path.write_text(textwrap.dedent(body + extra))
        s = load_structure(path)
        r = s.static()
        L, A, du = 0.01, 0.01 * 0.5e-3, 1e-6
        end = s.dofmap.dofs(s.dofmap.select_nodes(y=L), 1)
        force = (s.K @ r.u)[end].sum()
        assert abs(force / A / (du / L) / expected - 1) < 2e-3, (case, force / A / (du / L) / 1e9)


PATCH = """
[materials.pzt]
type = "piezoelectric"
c11_GPa = {c11_GPa}
c12_GPa = {c12_GPa}
c13_GPa = {c13_GPa}
c33_GPa = {c33_GPa}
c44_GPa = {c44_GPa}
c66_GPa = {c66_GPa}
e31_C_m2 = {e31_C_m2}
e33_C_m2 = {e33_C_m2}
e15_C_m2 = {e15_C_m2}
eps11_F_m = {eps11_F_m}
eps33_F_m = {eps33_F_m}
rho = {rho_kg_m3}
[geometry]
width_mm = 10.0
[beam]
length_mm = 10.0
elements = 2
element = "B2"
[section]
nx = 2
[[layers]]
name = "patch"
material = "pzt"
thickness_mm = 0.5
[[bc]]                       # eps_xx = 0 everywhere
fields = ["ux"]
where = {{ y = [0.0, 0.0025, 0.005, 0.0075, 0.01] }}
[[bc]]
fields = ["uy"]
where = {{ y = 0.0 }}
[[bc]]
type = "prescribed"
fields = ["uy"]
value = 1e-6
where = {{ y = 0.01 }}
[[bc]]                       # no rigid motion in z
fields = ["uz"]
where = {{ x = 0.0, y = 0.0, z = 0.0 }}
"""
GROUND_BOTH = """
[[bc]]
fields = ["phi"]
where = { z = [0.0, 0.0005] }
"""
GROUND_POINT = """
[[bc]]
fields = ["phi"]
where = { x = 0.0, y = 0.0, z = 0.0 }
"""


def test_bimorph_tip_deflection(reference):
    """PVDF bimorph, 1 V across (series): (3/2) d31 V (L/h)^2 = 3.30e-7 m within 8 %."""
    s = load_structure("models/pvdf_bimorph.toml")
    tip = s.static({"top": 1.0}).probes["tip"][2]
    assert abs(tip / reference["bimorph"]["tip_deflection_1V_m"] - 1) < 0.08


def test_bimorph_open_circuit_is_stiffer():
    s = load_structure("models/pvdf_bimorph.toml", [("electrodes.0.role", "sensor")])
    fs = s.modal(4, electrodes="short").first("bending", 2)
    fo = s.modal(4, electrodes="open").first("bending", 2)
    assert np.all(fo > fs)


def test_electrode_charge_is_capacitance_times_voltage():
    """Mechanically blocked bimorph: Q = C V with C = eps33^S A / h for the two layers in series."""
    s = load_structure("models/pvdf_bimorph.toml", [("bc.0.where", {"y": list(np.linspace(0, 0.1, 31))})])
    r = s.static({"top": 2.0})
    eps33, A, h = 1.026770e-10, 0.1 * 0.005, 1e-3
    assert abs(r.electrodes["top"]["Q"] / (eps33 * A / h * 2.0) - 1) < 1e-6
    assert abs(r.electrodes["bottom"]["Q"] + r.electrodes["top"]["Q"]) < 1e-9 * r.electrodes["top"]["Q"]


@pytest.mark.parametrize("mode", ["open", "short", "thesis"])
def test_explicit_and_implicit_condensation_agree(mode):
    """Static response to 1 V and the first modes: dense K_cond against the sparse saddle system, 1e-8."""
    s = load_structure(PLATE, COARSE)
    assert s.n_dofs == 1701
    part = partition(s, electrodes=mode)
    E, I = ExplicitCondensation(part), ImplicitCondensation(part)
    ue, pe = E.static([1.0])
    ui, pi = I.static([1.0])
    assert np.abs(ue - ui).max() <= 1e-8 * np.abs(ui).max()
    assert np.abs(pe - pi).max() <= 1e-8 * np.abs(pi).max()
    assert np.allclose(I.sensor(ui, [1.0]), pi, rtol=0, atol=1e-8 * np.abs(pi).max())
    assert np.abs(E.G_act - I.G_act).max() <= 1e-10 * np.abs(I.G_act).max()
    # the same static answer through Structure.static (sparse, tied electrodes)
    r = s.static({"actuator": 1.0}, electrodes=mode)
    for name, row in part.outputs.items():
        assert abs(r.electrodes[name]["V"] - pi[row]) <= 1e-8 * abs(pi[row])
    w, _ = ExplicitCondensation(partition(s, inputs=[], electrodes=mode)).modes(4)
    f = s.modal(4, electrodes=mode).frequencies_hz
    assert np.abs(np.sqrt(w) / (2 * np.pi) / f - 1).max() < 1e-8


BAD_PIEZO = [
    ("missing constant", lambda t: t.replace("e33_C_m2 = 23.24\n", ""), "materials.pzt5h.e33", "missing required key"),
    ("electrode on elastic layer", lambda t: t.replace('layer = "sensor"', 'layer = "substrate"'),
     "electrodes.1.layer", "not piezoelectric"),
    ("electrodes sharing nodes", lambda t: t + '\n[[electrodes]]\nname = "again"\nlayer = "actuator"\nface = "top"\n',
     "electrodes.2.layer", "share nodes"),
]


@pytest.mark.parametrize("label,edit,key,message", BAD_PIEZO, ids=[b[0] for b in BAD_PIEZO])
def test_bad_piezo_input(tmp_path, capsys, label, edit, key, message):
    path = tmp_path / "plate.toml"
    path.write_text(edit(Path(PLATE).read_text()))
    assert main(["static", str(path), "--volts", "actuator=1"]) == 2
    err = capsys.readouterr().err
    assert key in err and message in err and len(err.strip().splitlines()) == 1


def test_voltage_on_unknown_electrode(capsys):
    assert main(["static", PLATE, "--volts", "nowhere=1"]) == 2
    assert "unknown electrode 'nowhere'" in capsys.readouterr().err
    assert main(["static", PLATE, "--volts", "actuator=abc"]) == 2


def test_static_cli_json(capsys):
    assert main(["static", PLATE, "--volts", "actuator=1", "--json", "--electrodes", "open"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["nodes"] == 1573 and out["dofs"] == 5733
    assert out["electrodes"]["actuator"]["V"] == 1.0 and out["probes"]["tip"][2] < 0
    assert abs(out["electrodes"]["sensor"]["Q"]) < 1e-12 * out["electrodes"]["actuator"]["Q"]
