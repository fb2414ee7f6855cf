"""``diagnose`` and ``avc diagnose`` (issue 9, parts 4-6): real data, a synthetic run, bad input.

Real data: the three prototypes of the thesis (Table 8 frequencies, [prototypes].measured_hz),
fitted on bending modes 1-2 and checked on mode 3, on the coarse 1100-DOF plate (4 B4 beam
elements, 2 L9 per layer; its nominal bending frequencies 95.8 / 510.9 / 1360.8 Hz are within
1.5 % of the 5278-DOF thesis_plate's 97.3 / 517.0 / 1357.7 Hz), ranked on
surrogates (interpolation error <= 0.11 %) with the leading candidate re-fitted on the FEM, the
coarse mesh's own form error in every residual (avc.gap.modelform), among five candidates (the
clamp, a tip mass, the substrate thickness, the patch position, Rayleigh damping: the full set is
run in docs/gap.md).
"""

import json
from pathlib import Path

import numpy as np
import pytest

from avc.cli import main
from avc.gap.diagnose import diagnose_all
from avc.gap.effects import REGISTRY
from avc.gap.predict import Predictor

ROOT = Path(__file__).resolve().parent.parent
PLATE = ROOT / "models" / "thesis_plate.toml"
THESIS = ROOT / "models" / "prototypes" / "thesis_prototypes.toml"
DATA = ROOT / "tests" / "data" / "gap"
COARSE = [("beam.breaks_mm", [0, 8, 38, 68, 108]), ("section.nx", 2), ("beam.element", "B4")]
COARSE_SET = ["--set", "beam.breaks_mm=[0, 8, 38, 68, 108]", "--set", "section.nx=2", "--set", "beam.element=B4"]


@pytest.fixture(scope="module")
def real():
    return diagnose_all(PLATE, THESIS, holdout=[3], overrides=COARSE, use_zeta=False, surrogate=True,
                        max_effects=2, refit=1, progress=None,
                        candidates=["clamp_compliance", "tip_mass", "substrate_thickness", "patch_position",
                                    "rayleigh_damping"])


@pytest.mark.slow
def test_nominal_model_misses_mode_1_by_13_to_31_percent(reference):
    """Issue 9: the nominal model misses mode 1 of the prototypes (Table 8) by 13-31 %
    (1 - f_measured / f_model with Table 6's 98.5 Hz). avc's thesis_plate gives 97.3 Hz (1.3 % below
    Table 6), hence 30.2 % and 12.2 %: checked to 1.5 percentage points."""
    f1 = Predictor(PLATE, modes=(("bending", 1),)).predict([]).f_hz[0]
    miss = 1 - np.array([m[0] for m in reference["prototypes"]["measured_hz"]]) / f1
    assert miss.max() == pytest.approx(0.31, abs=0.015) and miss.min() == pytest.approx(0.13, abs=0.015)


@pytest.mark.slow
def test_real_prototypes_clamp_compliance_ranks_first(real):
    """Prototypes 1 and 2: clamp_compliance ranks first and is claimed, with a physical stiffness that
    orders as the manufacturing quality (prototype 1 the softer; session 1: 8.1e12 / 2.2e13), and cuts
    the fitted modes' mean error by more than 70 % (coarse FEM: 22.7 -> 0.7 %, 9.1 -> 2.4 %).  Prototype 1's
    clamp explains part of its gap only (mode 3 stays 7 % off), and the summary says so.  Prototype 3:
    the clamp that fits modes 1-2 makes mode 3 worse (0.98 -> 4.7 %): it is not claimed, nothing is, and
    the reason is given."""
    k = []
    for d in real[:2]:
        top = d.modal["_top"]
        assert top.candidate == ("clamp_compliance",) and top.significant, d.prototype
        assert d.modal["claimed"] == ["clamp_compliance"]
        m = d.modal["measures"]
        assert m["top"]["f_error_pct_fit"] < 0.3 * m["nominal"]["f_error_pct_fit"]
        k.append(top.values["clamp_compliance"]["stiffness"])
    assert all(1e12 < x < 1e14 for x in k) and k[0] < k[1], k
    assert "explains part of the gap only" in real[0].modal["summary"]
    p3 = real[2].modal
    assert p3["claimed"] == [] and p3["summary"].startswith("nothing claimed")
    clamp = next(r for r in p3["ranking"] if r["candidate"] == ["clamp_compliance"])
    assert not clamp["significant"] and any("held-out modes worse" in v for v in clamp["verdict"])


@pytest.mark.slow
def test_real_prototypes_held_out_mode_3(real):
    """Held-out mode 3 (Table 8) under what is claimed: prototypes 1 and 2 shrink by more than half
    (16.9 -> 7.0 %, 4.08 -> 0.96 %); prototype 3 gets no correction, so its mode 3 does not get worse
    (0.98 %: the claimed-nothing model is the nominal)."""
    before = [d.modal["measures"]["nominal"]["f_error_pct_hold"] for d in real]
    after = [d.modal["measures"]["selected"]["f_error_pct_hold"] for d in real]
    assert after[0] < 0.5 * before[0] and after[1] < 0.5 * before[1], (before, after)
    assert after[2] == pytest.approx(before[2]), (before, after)


@pytest.mark.slow
def test_real_frf_of_prototype_3_localises(real):
    """Prototype 3's FRF (eq. 3.4): the nominal model's departure is a pole shift (mode 1 of the model
    18 % above the FRF's 80.6 Hz peak), the FRF has the opposite sign to the model, the pole and zero
    correction is the clamp compliance (k ~ 2e13 N/m^3: the FRF's 80.6 Hz, not Table 8's 85.4 Hz), and the
    log-spectral distance falls on fit and held-out data by more than 40 % with it (docs/gap.md: 0.94 ->
    0.46 and 1.22 -> 0.43) and does not rise on the fit band afterwards; the chain candidates are judged
    against the corrected model's misfit (Birge ratio above 1), and the report says so."""
    frf = real[2].frf
    assert frf["nominal"]["signature"].primary == "pole"
    assert frf["polarity"] == -1
    assert frf["poles"]["path"][1]["candidate"] == ["clamp_compliance"]
    assert 1e13 < frf["poles"]["path"][1]["values"]["clamp_compliance"]["stiffness"] < 3e13
    first = frf["nominal"]["errors"][0]
    assert first.f_meas == pytest.approx(80.6, abs=0.5) and first.df > 0.15
    curve = frf["curve"]
    assert curve[1]["lsd_fit"] < 0.6 * curve[0]["lsd_fit"] and curve[1]["lsd_hold"] < 0.6 * curve[0]["lsd_hold"]
    assert curve[-1]["lsd_fit"] <= curve[1]["lsd_fit"]
    assert frf["sigma_scale"] > 1 and any("misses the FRF by" in n for n in real[2].notes)


@pytest.mark.slow
def test_cli_diagnose_synthetic(tmp_path, capsys):
    """A measured table made from the coarse model with a clamp of 3e13 N/m^3: ``avc diagnose`` finds
    the clamp (fitted stiffness within 10 %), the held-out mode-3 error falls below 0.1 %, and the
    report (Markdown, JSON, plots) is written."""
    truth = Predictor(PLATE, COARSE, modes=(("bending", 3),)).predict(
        [(REGISTRY["clamp_compliance"], {"stiffness": 3e13})])
    manifest = tmp_path / "m.toml"
    manifest.write_text(f'[[prototype]]\nname = "synthetic"\n[[prototype.modal]]\nname = "t"\n'
                        f'f_hz = [{", ".join(f"{x:.6f}" for x in truth.f_hz)}]\n')
    out = tmp_path / "report"
    code = main(["diagnose", str(PLATE), "--measured", str(manifest), "--holdout", "3", "--no-zeta",
                 "--candidates", "clamp_compliance,tip_mass", "--max-effects", "1", "--out", str(out), "--json",
                 *COARSE_SET])
    assert code == 0
    data = json.loads((out / "report.json").read_text())
    assert json.loads(capsys.readouterr().out) == data
    top = data["prototypes"][0]["modal"]["ranking"][0]
    assert top["candidate"] == ["clamp_compliance"]
    assert top["values"]["clamp_compliance"]["stiffness"] == pytest.approx(3e13, rel=0.1)
    assert data["prototypes"][0]["modal"]["measures"]["top"]["f_error_pct_hold"] < 0.1
    assert "clamp_compliance" in (out / "report.md").read_text()
    assert (out / "synthetic_modes.png").stat().st_size > 1000


@pytest.mark.parametrize("args,text", [
    (["--measured", str(DATA / "nowhere.toml")], "manifest not found"),
    (["--measured", str(DATA / "manifest_missing.toml")], "not found"),
    (["--measured", str(DATA / "manifest_shape.toml")], "expected 2 columns"),
    (["--measured", str(DATA / "manifest_channel.toml")], "strain_gauge"),
    (["--measured", str(THESIS), "--holdout", "7"], "held-out modes"),
    (["--measured", str(THESIS), "--prototype", "prot9"], "no prototype"),
    (["--measured", str(THESIS), "--candidates", "gremlins"], "no candidate effect"),
])
def test_cli_bad_input_exits_2(tmp_path, capsys, args, text):
    out = tmp_path / "out"
    assert main(["diagnose", str(PLATE), *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert text in err.strip().splitlines()[-1] and "Traceback" not in err
    assert not (out / "report.json").exists()


def test_cli_diagnose_hostile_names_stay_text(tmp_path):
    """Issue 16: a prototype, table and source named with Markdown/HTML (``<script>``, ``|``, a
    ``javascript:`` link, ``$`` for matplotlib's mathtext) are written as literal text: no raw tag, every
    table row keeps its cells, plot files are named ``prototype1_*`` (the name is not a plain file name)
    and stay in the folder, which is written whole (avc's marker) and moved into place at the end."""
    manifest = tmp_path / "m.toml"
    manifest.write_text('[[prototype]]\nname = "<script>alert(1)</script>|$x^$../../x"\n[[prototype.modal]]\n'
                        'name = "t|<b>"\nsource = "*bold* [l](javascript:alert(1)) `x`"\n'
                        'f_hz = [95.0, 505.0, 1350.0]\n')
    out = tmp_path / "report"
    assert main(["diagnose", str(PLATE), "--measured", str(manifest), "--holdout", "3", "--no-zeta",
                 "--candidates", "tip_mass", "--max-effects", "1", "--out", str(out), *COARSE_SET]) == 0
    md = (out / "report.md").read_text()
    from markdown_it import MarkdownIt
    tokens = MarkdownIt("commonmark", {"html": True}).enable("table").parse(md)     # a renderer that allows HTML
    flat = [t for tok in tokens for t in [tok, *(tok.children or [])]]
    assert not [t for t in flat if t.type in ("html_inline", "html_block", "link_open")]
    assert "\\<script\\>alert(1)\\</script\\>\\|" in md
    for row in (line for line in md.splitlines() if line.startswith("| ")):
        cells = [c for c in row.replace("\\|", "").split("|")[1:-1]]
        assert len(cells) in (4, 5, 8, 10, 14), row            # the tables' widths
    assert sorted(p.name for p in out.iterdir()) == [".avc-folder.json", "prototype1_gap_curve.png",
                                                      "prototype1_modes.png", "report.json", "report.md"]
    assert not list(tmp_path.glob("x*")) and not list(tmp_path.parent.glob("x_modes.png"))


def test_cli_diagnose_refuses_a_folder_it_did_not_write(tmp_path, capsys):
    """``--out`` naming a folder of the user's (not written by avc diagnose) is refused before any work,
    and nothing in it is touched."""
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("keep")
    assert main(["diagnose", str(PLATE), "--measured", str(THESIS), "--out", str(mine)]) == 2
    assert "not a folder avc wrote" in capsys.readouterr().err
    assert sorted(p.name for p in mine.iterdir()) == ["thesis.tex"]


def test_cli_diagnose_confines_manifest_paths(tmp_path, capsys):
    """A manifest naming a data file outside its folder is refused (exit 2, the key named) unless
    ``--allow-outside`` is given; then it is read."""
    (tmp_path / "modes.csv").write_text("f_hz\n95.0\n505.0\n1350.0\n")
    sub = tmp_path / "data"
    sub.mkdir()
    (sub / "m.toml").write_text('[[prototype]]\nname = "p"\n[[prototype.modal]]\nfile = "../modes.csv"\n')
    out = tmp_path / "out"
    argv = ["diagnose", str(PLATE), "--measured", str(sub / "m.toml"), "--holdout", "9", "--out", str(out)]
    assert main(argv) == 2
    assert "prototype.p.modal[0].file" in capsys.readouterr().err and not out.exists()
    assert main([*argv, "--allow-outside"]) == 2                    # now read: the bad --holdout is what fails
    assert "held-out modes" in capsys.readouterr().err and not out.exists()


def test_plot_files_get_plain_unique_names():
    """A prototype's plot files carry its name only when it is a plain, unique file name; otherwise
    ``prototype<N>``, never the same stem twice (a plain name may equal a generated one)."""
    from avc.gap.report import _stems
    stems = _stems(["prot1", "../x", "prototype2", "a b", "prot1"[:4], "x" * 80])
    assert stems[0] == "prot1" and stems[2] == "prototype2" and stems[4] == "prot"
    assert len(set(stems)) == len(stems) and all(s.startswith("prototype") for s in (stems[1], stems[3], stems[5]))
