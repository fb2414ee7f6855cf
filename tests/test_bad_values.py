"""Values (issue 16, items 9-11): a value that cannot be used is refused with its key named.

The fixed cases are the issue's (each was a traceback or a silent wrong answer); the generated
ones put extreme values (1e-300, 1e300, NaN, infinities, huge integers, strings, lists) into
every numeric key of a small model and into the options of the commands: the result is a model
or a one-line user error, never another exception.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from avc.cli import main
from avc.cuf.structure import build_structure
from avc.errors import ModelFileError, UserError
from avc.io.model import validate_model

ROOT = Path(__file__).resolve().parent.parent
PLATE = str(ROOT / "models" / "thesis_plate.toml")

SMALL = {
    "materials": {"al": {"E_GPa": 70.0, "nu": 0.3, "rho": 2700.0}},
    "beam": {"length_mm": 100.0, "elements": 2, "element": "B3"},
    "section": {"expansion": "LE", "element": "L9"},
    "layers": [{"name": "plate", "material": "al", "thickness_mm": 1.0, "x_mm": [0.0, 20.0]}],
    "bc": [{"where": {"y": 0.0}}],
    "probes": [{"name": "tip", "at_mm": [10.0, 100.0, 0.0]}],
}


def _avc(args, cwd):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "avc", *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=120)


def _build(raw, overrides=()):
    return build_structure(validate_model(raw, file="m.toml", overrides=overrides))


ORTHO = {"type": "orthotropic", "E1_GPa": 150, "E2_GPa": 10, "E3_GPa": 10, "G12_GPa": 5, "G13_GPa": 5,
         "G23_GPa": 3.5, "nu12": 0.3, "nu13": 0.3, "nu23": 0.4, "rho": 1600}
PIEZO = {"type": "piezoelectric", "c11_GPa": 127.2, "c12_GPa": 80.2, "c13_GPa": 84.7, "c33_GPa": 117.4,
         "c44_GPa": 23.0, "e31_C_m2": -6.62, "e33_C_m2": 23.24, "e15_C_m2": 17.03, "eps11_F_m": 1.503e-8,
         "eps33_F_m": 1.3e-8, "rho": 7500.0}


@pytest.mark.parametrize("change,key", [
    ({"layers": [dict(SMALL["layers"][0], thickness=1e-300)]}, "layers.0.thickness"),
    ({"materials": {"al": {"E_GPa": 1e300, "nu": 0.3, "rho": 2700.0}}}, "materials.al.E_GPa"),
    ({"materials": {"al": {"E": 1e-300, "nu": 0.3, "rho": 2700.0}}}, "materials.al.E"),
    ({"materials": {"al": dict(ORTHO, nu12=4.0)}}, "materials.al"),     # nu12^2 > E1/E2
    ({"materials": {"al": dict(PIEZO, c12_GPa=200.0)}}, "materials.al"),
    ({"materials": {"al": dict(PIEZO, c13_GPa=500.0)}}, "materials.al"),
    ({"beam": {"length_mm": 100.0, "elements": 2, "element": "B3"},
      "bc": [{"where": {"y": 0.0}, "type": "spring", "stiffness": 1e300}]}, "bc.0.stiffness"),
])
def test_values_that_cannot_be_physical_are_refused(change, key):
    """Item 10: a thickness of 1e-300 m, E overflowing after conversion, an orthotropic compliance
    and piezoelectric stiffnesses that are not positive definite, a spring of 1e300 N/m^3."""
    raw = {**SMALL, **change}
    with pytest.raises(ModelFileError) as info:
        _build(raw)
    assert key in str(info.value)


def test_overlapping_and_unconnected_regions_are_refused():
    """Item 10: two regions sharing area (the material would be counted twice), a region touching
    nothing (its elements would float free); regions meeting along an edge are accepted."""
    base = {k: v for k, v in SMALL.items() if k != "layers"}
    region = {"material": "al", "x_mm": [0.0, 20.0], "z_mm": [0.0, 1.0], "nx": 2}
    ok = dict(base, section={**SMALL["section"], "regions": [region, dict(region, z_mm=[1.0, 2.0])]})
    assert _build(ok).n_dofs > 0
    overlap = dict(base, section={**SMALL["section"], "regions": [region, dict(region, z_mm=[0.5, 1.5])]})
    with pytest.raises(ModelFileError, match="overlaps .* counted twice"):
        _build(overlap)
    loose = dict(base, section={**SMALL["section"], "regions": [region, dict(region, z_mm=[3.0, 4.0])]})
    with pytest.raises(ModelFileError, match="shares no edge") as info:
        _build(loose)
    assert "section.regions.1" in str(info.value)
    taylor = dict(loose, section={**loose["section"], "expansion": "TE2"})       # one field over the section
    assert _build(taylor).n_dofs > 0


FIXED = [
    (["margins", "one.csv"], "needs at least 8"),
    (["margins", "fit.json", "--open-loop-unstable-poles", "-1"], "--open-loop-unstable-poles"),
    (["margins", "fit.json", "--kp", "nan"], "--kp"),
    (["margins", "fit.json", "--set", "gain=abc"], "--set gain"),
    (["tune", "fit.json", "--set", "gain=abc"], "--set gain"),
    (["margins", "huge.json"], "den[0]"),
    (["margins", "scaled.csv"], "check the units"),
    (["netlist", "rlc", "const.json", "-o", "r.cir"], "at least one mode"),
    (["netlist", "pd", "--kp", "1e300", "-o", "p.cir"], "outside"),
    (["netlist", "pd", "--cd", "-1e-9", "--kd", "1e-3", "-o", "p.cir"], "--cd"),
    (["netlist", "pd", "--cd", "0", "--kd", "1e-3", "-o", "p.cir"], "--cd"),
    (["spice", "d.cir", "--tran", "-1e-6,1e-3"], "tran step"),
    (["modal", "latin1.toml"], "not UTF-8"),
    (["modal", PLATE, "--export", "m.xyz"], "--export"),
    (["static", PLATE, "--volts", "actuator=inf"], "--volts"),
    (["simulate", PLATE, "--kp", "-1e99"], "--kp"),
]


@pytest.mark.parametrize("args,expected", FIXED, ids=[" ".join(a[:2]) + " " + e for a, e in FIXED])
def test_the_issues_tracebacks_are_one_line_user_errors(args, expected, tmp_path):
    """Items 9 and 11: each was a traceback (exit 1) or a wrong answer; now status 2 with one line
    naming the value, and negative numbers in exponent form are taken as values."""
    (tmp_path / "one.csv").write_text("freq_hz,re,im\n100,1,0\n")
    f = np.geomspace(10, 1000, 50)
    (tmp_path / "scaled.csv").write_text("freq_hz,re,im\n" + "".join(f"{x},{1e300 / x},0\n" for x in f))
    (tmp_path / "fit.json").write_text('{"num": [1], "den": [1, 2, 100]}')
    (tmp_path / "huge.json").write_text('{"num": [1e308], "den": [1, 1e308, 1]}')
    (tmp_path / "const.json").write_text('{"num": [2], "den": [1]}')
    (tmp_path / "d.cir").write_text("* rc\n* output: out\nV1 in 0 DC 1\nR1 in out 1k\nC1 out 0 1u\n.end\n")
    (tmp_path / "latin1.toml").write_bytes(b"[model]\nname = 'caf\xe9'\n")
    r = _avc(args, tmp_path)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0], r.stderr
    assert "expected one argument" not in lines[0]


def test_negative_numbers_in_exponent_form_are_values(capsys):
    """Item 11: ``--tran -1e-6,1e-3`` and ``--kp -1e-3`` reach the command (which judges them)."""
    from avc.cli import build_parser
    parser = build_parser()
    args = parser.parse_args(["spice", "d.cir", "--tran", "-1e-6,1e-3"])
    assert args.tran == "-1e-6,1e-3"
    args = parser.parse_args(["netlist", "pd", "--kp", "-1e-3", "-o", "x.cir"])
    assert args.kp == -1e-3
    args = parser.parse_args(["simulate", "m.toml", "--kd", "-1E+2", "--kp", "-.5"])
    assert args.kd == -100.0 and args.kp == -0.5


_EXTREME = st.one_of(st.sampled_from([1e-300, -1e-300, 1e300, -1e300, 0.0, -0.0, 1e308, 5e-324]),
                     st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**30, 10**30),
                     st.sampled_from(["abc", "", [], [1.0], [1e300, 1e300], {"a": 1}, True]))
_KEYS = ["materials.al.E_GPa", "materials.al.nu", "materials.al.rho", "beam.length_mm", "beam.elements",
         "layers.0.thickness_mm", "layers.0.x_mm", "layers.0.nx", "layers.0.nz", "section.nx",
         "bc.0.where.y", "probes.0.at_mm", "modal.modes", "beam.breaks_mm", "bc.0.stiffness",
         "bc.0.tol"]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(overrides=st.lists(st.tuples(st.sampled_from(_KEYS), _EXTREME), min_size=1, max_size=3))
def test_extreme_values_give_a_model_or_a_user_error(overrides):
    """Property: any extreme values in any numeric keys of a small model give a structure with
    finite matrices, or a UserError naming a key; never another exception."""
    try:
        s = _build(SMALL, overrides)
    except UserError as exc:
        assert str(exc)
        return
    assert np.all(np.isfinite(s.K.data)) and np.all(np.isfinite(s.M.data))


_OPTION_VALUES = st.one_of(st.sampled_from(["nan", "inf", "-inf", "1e308", "-1e-300", "0", "-0", "abc", "",
                                            "1e-9", "-1e-9", "3", "1,2", "1e999"]),
                           st.floats(allow_nan=True).map(repr))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(option=st.sampled_from(["--kp", "--kd", "--rin", "--cd", "--cf", "--tau", "--supply"]),
       value=_OPTION_VALUES)
def test_netlist_options_give_a_deck_or_status_two(option, value, tmp_path, capsys, monkeypatch):
    """Property: any value of a numeric option of ``avc netlist pd`` writes a deck (status 0) or
    is refused with status 2 and one line, never a traceback."""
    monkeypatch.chdir(tmp_path)
    try:
        code = main(["netlist", "pd", "--kp", "2", "--kd", "1e-4", option, value, "-o", "p.cir"])
    except SystemExit as exc:                 # argparse's own refusal of the value
        code = exc.code
    err = capsys.readouterr().err.strip().splitlines()
    assert code in (0, 2)
    if code:
        assert len(err) == 1
    else:
        assert math.isfinite(float(value))
