"""Box beam of Table 1 (thesis Section 2.2.5; Carrera et al. 2014, p. 175): [box_beam] of the reference.

Clamped-clamped, 1 N at (0, 10, -0.5) m; the model file uses 10 B4 elements (31 beam nodes).
"""

import numpy as np
import pytest

from avc.cuf import classical
from avc.cuf.structure import load_structure

BOX = "models/box_beam.toml"


def uz(overrides=()):
    s = load_structure(BOX, list(overrides))
    return s.n_dofs, -s.static().probes["load_point"][2]


@pytest.mark.parametrize("expansion", ["TE4", "TE8", "TE11"])
def test_taylor_dofs_and_displacement(reference, expansion):
    ref = reference["box_beam"]
    dofs, u = uz([("section.expansion", expansion)])
    assert dofs == ref["dofs"][expansion]                                   # exact DOF count
    assert abs(u / (ref["uz_e8_m"][expansion] * 1e-8) - 1) < 0.025         # 2.5 % (issue 2)


def test_lagrange_8L9_dofs_and_displacement(reference):
    ref = reference["box_beam"]
    dofs, u = uz()
    assert dofs == ref["dofs"]["LE_8L9"] == 4464
    assert abs(u / (ref["uz_e8_m"]["LE_8L9"] * 1e-8) - 1) < 0.03            # 3 % (issue 2)


def test_euler_bernoulli_closed_form(reference):
    s = load_structure(BOX)
    props = classical.section_properties(next(iter(s.sections.values())), s.materials)
    assert np.isclose(props.EI_x, 75e9 * (1 - 0.8**4) / 12)
    u = classical.clamped_clamped_center_deflection(1.0, 20.0, props.EI_x)
    assert abs(u / (reference["box_beam"]["uz_e8_m"]["EBBT"] * 1e-8) - 1) < 0.001


def test_refined_lagrange_sections_approach_the_solid(reference):
    """9 L9 and 11 L9 (the bottom side split in 2 and 4) have the book's DOF counts; refining
    moves u_z monotonically up towards the solid value 1.375e-8 m, never past it."""
    ref = reference["box_beam"]
    solid = ref["uz_e8_m"]["solid"] * 1e-8
    d9, u9 = uz([("section.regions.1.nx", 2)])
    d11, u11 = uz([("section.regions.1.nx", 4)])
    assert (d9, d11) == (ref["dofs"]["LE_9L9"], ref["dofs"]["LE_11L9"])
    _, u8 = uz()
    assert u8 < u9 < u11 < solid
    assert abs(u9 / (ref["uz_e8_m"]["LE_9L9"] * 1e-8) - 1) < 0.03
    assert abs(u11 / (ref["uz_e8_m"]["LE_11L9"] * 1e-8) - 1) < 0.03


@pytest.mark.slow
def test_fine_lagrange_mesh_is_closer_to_the_solid(reference):
    solid = reference["box_beam"]["uz_e8_m"]["solid"] * 1e-8
    # sides 8 x 2, corners 2 x 2: a conforming refinement of every wall
    ov = [(f"section.regions.{i}.nx", 8) for i in (1, 5)] + [(f"section.regions.{i}.nz", 8) for i in (3, 7)] + \
         [(f"section.regions.{i}.nz", 2) for i in (1, 5)] + [(f"section.regions.{i}.nx", 2) for i in (3, 7)] + \
         [(f"section.regions.{i}.{d}", 2) for i in (0, 2, 4, 6) for d in ("nx", "nz")]
    _, u_fine = uz(ov)
    _, u11 = uz([("section.regions.1.nx", 4)])
    assert u11 < u_fine < solid
    assert abs(u_fine / solid - 1) < 0.05
