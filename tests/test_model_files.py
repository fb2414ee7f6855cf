"""Model files: validation errors (one line, file and key, exit status 2), overrides, units, docs."""

import subprocess
import sys
import textwrap

import pytest

from avc.cli import main
from avc.io.model import load_model, markdown_reference_page

GOOD = """
[materials.al]
E_GPa = 70.0
nu = 0.3
rho = 2700.0

[geometry]
width_mm = 20.0

[beam]
length_mm = 100.0
elements = 4
element = "B3"

[section]
expansion = "LE"

[[layers]]
name = "core"
material = "al"
thickness_mm = 2.0

[[bc]]
where = { y = 0.0 }

[[loads]]
at_mm = [10.0, 100.0, 1.0]
force = [0.0, 0.0, 1.0]

[[probes]]
name = "tip"
at_mm = [10.0, 100.0, 1.0]
"""


def write(tmp_path, text):
    p = tmp_path / "model.toml"
    p.write_text(textwrap.dedent(text))
    return p


def test_units_and_defaults(tmp_path):
    spec = load_model(write(tmp_path, GOOD))
    assert spec["beam"]["length"] == pytest.approx(0.1)
    assert spec["layers"][0]["thickness"] == pytest.approx(0.002)
    assert spec["materials"]["al"]["E"] == pytest.approx(70e9)
    assert spec["beam"]["integration"] == "full" and spec["modal"]["modes"] == 10
    assert spec["model"]["name"] == "model"


def test_overrides_replace_any_unit_spelling(tmp_path):
    spec = load_model(write(tmp_path, GOOD), [("layers.0.thickness", 0.003), ("section.expansion", "TE3"),
                                              ("materials.al.E", 71e9)])
    assert spec["layers"][0]["thickness"] == pytest.approx(0.003)
    assert spec["section"]["expansion"] == "TE3"
    assert spec["materials"]["al"]["E"] == 71e9


BAD = [
    ("unknown key", GOOD.replace('element = "B3"', 'element = "B3"\ncolour = "red"'), "beam.colour", "unknown key"),
    ("wrong unit", GOOD.replace("length_mm = 100.0", "length_cm = 10.0"), "beam.length_cm", "unknown key"),
    ("negative thickness", GOOD.replace("thickness_mm = 2.0", "thickness_mm = -2.0"), "layers.0.thickness_mm",
     "must be > 0"),
    ("no elements", GOOD.replace('[[layers]]\nname = "core"\nmaterial = "al"\nthickness_mm = 2.0\n', ""),
     "section.regions", "no elements"),
    ("bc selects nothing", GOOD.replace("where = { y = 0.0 }", "where = { y = 0.051 }"), "bc.0.where",
     "selects no node"),
    ("unknown material", GOOD.replace('material = "al"', 'material = "steel"'), "layers.0.material",
     "unknown material"),
    ("bad toml", GOOD.replace("[beam]", "[beam"), "model.toml", "not valid TOML"),
    ("point outside", GOOD.replace("at_mm = [10.0, 100.0, 1.0]\nforce", "at_mm = [30.0, 100.0, 1.0]\nforce"),
     "loads.0.at", "outside the structure"),
    ("not a number", GOOD.replace("nu = 0.3", 'nu = "0.3"'), "materials.al.nu", "expected a number"),
    ("non-conforming section", GOOD.replace('thickness_mm = 2.0\n', 'thickness_mm = 2.0\nnx = 2\n') +
     '[[layers]]\nname = "skin"\nmaterial = "al"\nthickness_mm = 0.5\nnx = 3\n', "section.regions",
     "non-conforming section mesh"),
]


@pytest.mark.parametrize("label,text,key,message", BAD, ids=[b[0] for b in BAD])
def test_bad_model_gives_one_line_and_status_2(tmp_path, capsys, label, text, key, message):
    path = write(tmp_path, text)
    code = main(["static", str(path)])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1
    assert str(path) in err and key in err and message in err


def test_error_names_the_line(tmp_path, capsys):
    path = write(tmp_path, GOOD.replace("thickness_mm = 2.0", "thickness_mm = -2.0"))
    main(["static", str(path)])
    err = capsys.readouterr().err
    line = next(n for n, t in enumerate(path.read_text().splitlines(), 1) if "thickness_mm" in t)
    assert f"{path}:{line}:" in err


def test_bad_override_is_reported_as_such(tmp_path, capsys):
    assert main(["modal", str(write(tmp_path, GOOD)), "--set", "section.expansion=TE0"]) == 2
    assert "(from --set)" in capsys.readouterr().err
    assert main(["modal", str(write(tmp_path, GOOD)), "--set", "noequals"]) == 2


def test_cli_exit_status_in_a_subprocess(tmp_path):
    path = write(tmp_path, GOOD.replace("thickness_mm = 2.0", "thickness_mm = -2.0"))
    r = subprocess.run([sys.executable, "-m", "avc", "static", str(path)], capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_reference_page_is_current():
    from pathlib import Path
    page = Path(__file__).resolve().parent.parent / "docs" / "model-files.md"
    assert page.read_text() == markdown_reference_page(), "regenerate: python -m avc.io.model > docs/model-files.md"


def test_import_avc_is_light():
    code = "import sys, avc, avc.cuf, avc.io.model; print(any(m in sys.modules for m in ('matplotlib', 'casadi', 'dask')))"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == "False"
