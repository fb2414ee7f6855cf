"""Measured mode shapes in a manifest and MAC pairing in ``avc diagnose`` (issue 9, part 2).

The measured shapes are taken from the coarse plate itself (4 B4 beam elements, 2 L9 per layer;
bending 1 / torsion 1 / bending 2 at 95.8 / 460.1 / 510.9 Hz): the z displacement of bending 1,
bending 2 and torsion 1 at 12 points of the substrate's mid-plane, scaled, with a sign change and
1 % noise.  The table's frequencies are perturbed (470 Hz for bending 2, 500 Hz for torsion 1), so
that frequency alone pairs 470 Hz with torsion 1 and 500 Hz with bending 2; with the shapes the
right pairs come back with MAC > 0.99 (a sampled mode against itself with 1 % noise: MAC = 1 to
about 1e-4).
"""

import json
from pathlib import Path

import numpy as np
import pytest

from avc.cli import main
from avc.cuf.structure import load_structure
from avc.errors import DataFileError
from avc.gap.diagnose import diagnose
from avc.gap.localise import shape_pairs
from avc.gap.manifest import load_manifest
from avc.gap.report import write_report

ROOT = Path(__file__).resolve().parent.parent
PLATE = ROOT / "models" / "thesis_plate.toml"
COARSE = [("beam.breaks_mm", [0, 8, 38, 68, 108]), ("section.nx", 2), ("beam.element", "B4")]
COARSE_SET = ["--set", "beam.breaks_mm=[0, 8, 38, 68, 108]", "--set", "section.nx=2", "--set", "beam.element=B4"]
POINTS_MM = [(x, y, 0.0) for y in (30.0, 60.0, 85.0, 108.0) for x in (10.0, 30.0, 50.0)]
F_MEAS = [95.0, 470.0, 500.0]          # bending 1, bending 2, torsion 1 (shapes below)


@pytest.fixture(scope="module")
def shapes():
    """z displacement of bending 1, bending 2, torsion 1 of the coarse plate at POINTS_MM."""
    s = load_structure(PLATE, COARSE)
    r = s.modal(6)
    pick = [[i for i, k in enumerate(r.kinds) if k == kind][n] for kind, n in
            (("bending", 0), ("bending", 1), ("torsion", 0))]
    assert np.allclose(r.frequencies_hz[pick], [95.8, 510.9, 460.1], atol=0.1)   # tests/test_gap_diagnose.py
    N = np.vstack([s.interpolation(np.array(p) * 1e-3)[2].toarray() for p in POINTS_MM])
    S = N @ r.shapes[:, pick] * np.array([3.0, -0.5, 2.0])
    return S + 0.01 * np.abs(S).max(0) * np.random.default_rng(0).standard_normal(S.shape)


def _write(tmp_path, shapes, header="x_mm,y_mm,z_mm,dir,m1,m2,m3", dirs=None, points=POINTS_MM):
    dirs = dirs or ["z"] * len(points)
    rows = [",".join([f"{x:g}", f"{y:g}", f"{z:g}", d, *(f"{v:.9e}" for v in s)])
            for (x, y, z), d, s in zip(points, dirs, shapes)]
    (tmp_path / "shapes.csv").write_text("\n".join(["# synthetic", header, *rows]) + "\n")
    manifest = tmp_path / "m.toml"
    manifest.write_text('[[prototype]]\nname = "p"\n[[prototype.modal]]\nname = "t"\n'
                        f'f_hz = {F_MEAS}\nshapes = "shapes.csv"\n')
    return manifest


def test_manifest_reads_shapes(tmp_path, shapes):
    table, = load_manifest(_write(tmp_path, shapes)).prototypes[0].modal
    sh = table.shapes
    assert sh.values.shape == (12, 3) and np.allclose(sh.values, shapes, rtol=1e-8)
    assert np.allclose(sh.points_m[-1], [0.05, 0.108, 0.0]) and set(sh.dirs) == {2}
    assert sh.lines[0] == 3 and sh.key == "prototype.p.modal[0].shapes"


def test_frequency_alone_mispairs_mac_recovers(shapes):
    """Pairing on the sampled shapes: by frequency alone 470 Hz -> torsion 1 (460.1 Hz); with MAC the
    pairs of the construction, each with MAC > 0.99."""
    f_model = [95.8, 460.1, 510.9]
    out = shape_pairs(f_model, ["bending 1", "torsion 1", "bending 2"], shapes[:, [0, 2, 1]], F_MEAS, shapes)
    assert [p["by_frequency"] for p in out["pairs"]] == ["bending 1", "torsion 1", "bending 2"]
    assert [p["model_mode"] for p in out["pairs"]] == ["bending 1", "bending 2", "torsion 1"]
    assert all(p["mac"] > 0.99 and not p["low_mac"] for p in out["pairs"]) and out["unpaired"] == []


@pytest.mark.slow
def test_diagnose_pairs_by_mac_and_reports(tmp_path, shapes):
    """The whole diagnosis with shapes: the model's 12 modes sampled at the points, paired by MAC,
    MAC > 0.99 for the right pairs; the table states no kinds, so its rows are labelled by their MAC
    partners (the third row is torsion 1, not bending 3) and the report says so."""
    d = diagnose(PLATE, _write(tmp_path, shapes), overrides=COARSE, use_zeta=False, candidates=["tip_mass"],
                 max_effects=1, progress=None)
    sh = d.modal["shapes"]
    assert [p["model_mode"] for p in sh["pairs"]] == ["bending 1", "bending 2", "torsion 1"]
    assert [p["by_frequency"] for p in sh["pairs"]] == ["bending 1", "torsion 1", "bending 2"]
    assert min(p["mac"] for p in sh["pairs"]) > 0.99 and sh["points"] == 12
    assert d.modal["labels"] == ["bending 1", "bending 2", "torsion 1"]
    assert any("labelled by their MAC partners" in n for n in d.notes)
    data = write_report(d, tmp_path / "out", plots=False)
    assert json.loads((tmp_path / "out" / "report.json").read_text()) == data
    assert data["prototypes"][0]["modal"]["shapes"]["pairs"][2]["mac"] > 0.99
    md = (tmp_path / "out" / "report.md").read_text()
    assert "| 3 | 500.0 | torsion 1 | 460.1 |" in md and "MAC < 0.8" not in md


@pytest.mark.slow
def test_low_mac_is_flagged(tmp_path, shapes):
    """Measured 'torsion 1' replaced by a shape no model mode resembles (alternating signs along the
    points): its pair is flagged in the JSON and the Markdown."""
    bad = shapes.copy()
    bad[:, 2] = np.where(np.arange(12) % 2, 1.0, -1.0) * np.arange(1, 13)
    d = diagnose(PLATE, _write(tmp_path, bad), overrides=COARSE, use_zeta=False, candidates=["tip_mass"],
                 max_effects=1, progress=None)
    low = [p for p in d.modal["shapes"]["pairs"] if p["low_mac"]]
    assert [p["mode"] for p in low] == [3] and low[0]["mac"] < 0.8
    write_report(d, tmp_path / "out", plots=False)
    assert "**MAC < 0.8**" in (tmp_path / "out" / "report.md").read_text()


@pytest.mark.parametrize("change,text,line", [
    ({"missing": True}, "not found", None),
    ({"header": "x_mm,y_mm,z_mm,dir,m1,m2"}, "expected 3 mode columns", 2),
    ({"header": "x,y,z,dir,m1,m2,m3"}, "expected header x_mm,y_mm,z_mm,dir", 2),
    ({"dirs": ["z"] * 4 + ["w"] + ["z"] * 7}, "dir 'w': expected one of x, y, z", 7),
])
def test_bad_shapes_file(tmp_path, shapes, change, text, line):
    manifest = _write(tmp_path, shapes, header=change.get("header", "x_mm,y_mm,z_mm,dir,m1,m2,m3"),
                      dirs=change.get("dirs"))
    if change.get("missing"):
        (tmp_path / "shapes.csv").unlink()
    with pytest.raises(DataFileError) as exc:
        load_manifest(manifest)
    e = exc.value
    assert e.key == "prototype.p.modal[0].shapes" and text in e.message and e.line == line


def test_point_outside_model_names_file_and_line(tmp_path, shapes):
    points = POINTS_MM[:5] + [(30.0, 120.0, 0.0)] + POINTS_MM[6:]          # 12 mm beyond the tip
    with pytest.raises(DataFileError) as exc:
        diagnose(PLATE, _write(tmp_path, shapes, points=points), overrides=COARSE, use_zeta=False,
                 candidates=["tip_mass"], max_effects=1, progress=None)
    e = exc.value
    assert e.file == str(tmp_path / "shapes.csv") and e.line == 8 and e.key == "prototype.p.modal[0].shapes"
    assert "(30, 120, 0) mm is outside the model" in e.message


@pytest.mark.parametrize("case,text", [
    ("columns", "prototype.p.modal[0].shapes: expected 3 mode columns"),
    ("outside", "prototype.p.modal[0].shapes: point (30, 120, 0) mm is outside the model"),
])
def test_cli_bad_shapes_exit_2(tmp_path, capsys, shapes, case, text):
    if case == "columns":
        manifest = _write(tmp_path, shapes[:, :2], header="x_mm,y_mm,z_mm,dir,m1,m2")
    else:
        manifest = _write(tmp_path, shapes, points=POINTS_MM[:5] + [(30.0, 120.0, 0.0)] + POINTS_MM[6:])
    out = tmp_path / "out"
    code = main(["diagnose", str(PLATE), "--measured", str(manifest), "--no-zeta", "--candidates", "tip_mass",
                 "--max-effects", "1", "--no-plots", "--out", str(out), *COARSE_SET])
    err = capsys.readouterr().err
    assert code == 2 and text in err.strip().splitlines()[-1] and "Traceback" not in err
    assert "shapes.csv:" in err.strip().splitlines()[-1] and not (out / "report.json").exists()


@pytest.mark.slow
def test_shapes_enter_the_ranking(tmp_path, shapes):
    """With measured shapes the likelihood has one shape residual per fitted mode beside its frequency
    (the relative shape error after the best scale, over sigma_shape = 3 %): n doubles.  The coarse
    plate's own shapes (1 % noise) cost the nominal model less than 1 per mode."""
    d = diagnose(PLATE, _write(tmp_path, shapes), overrides=COARSE, use_zeta=False, candidates=["tip_mass"],
                 max_effects=1, progress=None, model_form=False)
    row = d.modal["ranking"][0]
    assert row["n"] == 2 * 3
    from avc.gap.attribution import shape_error
    errs = [shape_error(shapes[:, j], shapes[:, j] * 1.5) for j in range(3)]
    assert max(errs) < 1e-12                   # a scale (and sign) is not a shape error
