"""Robustness of ``avc diagnose`` to large effects (issue 15, part 6): a first mode halved, modes that
swap order and kind, modes missing from the table -- no crash, plots included, every per-mode row on its
own mode.

Measurements are the coarse plate's own modes (4 B4 beam elements, 2 L9 per layer) with a strong effect
(a soft root at 3 % of the substrate modulus: bending 1 falls from 95 to about 41 Hz; a 2 g tip mass:
bending 2 falls below torsion 1); the diagnosis runs on the same coarse model, without the model-form
estimate and with a few candidates, so that each case takes seconds.
"""

import json
from pathlib import Path

import pytest

from avc.cli import main
from avc.gap.effects import REGISTRY
from avc.gap.predict import Predictor

ROOT = Path(__file__).resolve().parent.parent
PLATE = ROOT / "models" / "thesis_plate.toml"
COARSE = [("beam.breaks_mm", [0, 8, 38, 68, 108]), ("section.nx", 2), ("beam.element", "B4")]
COARSE_SET = ["--set", "beam.breaks_mm=[0, 8, 38, 68, 108]", "--set", "section.nx=2", "--set", "beam.element=B4"]
LABELS = ["bending 1", "torsion 1", "bending 2", "torsion 2", "bending 3"]


def _manifest(tmp_path, effect, values, labels, state_modes=True):
    f = Predictor(PLATE, COARSE, modes=labels, electrodes="short").predict([(REGISTRY[effect], values)]).f_hz
    p = tmp_path / "m.toml"
    modes = f"modes = {json.dumps(labels)}\n" if state_modes else ""
    p.write_text(f'[[prototype]]\nname = "p"\n[[prototype.modal]]\nname = "t"\nelectrodes = "short"\n{modes}'
                 f'f_hz = [{", ".join(f"{x:.6f}" for x in f)}]\n')
    return p, f


def _run(tmp_path, manifest, holdout, candidates):
    out = tmp_path / "out"
    code = main(["diagnose", str(PLATE), "--measured", str(manifest), "--holdout", holdout, "--no-zeta",
                 "--no-model-form", "--candidates", candidates, "--max-effects", "1", "--out", str(out), *COARSE_SET])
    assert code == 0
    return json.loads((out / "report.json").read_text())["prototypes"][0], out


@pytest.mark.slow
def test_first_mode_halved_with_plots(tmp_path, capsys):
    """Soft root at 3 %: bending 1 at less than half its nominal; with plots, no crash; each row of the
    per-mode table is its own mode (measured and nominal frequencies by label, no shift); soft_root
    found, its held-out bending 3 error below 0.1 %."""
    manifest, f = _manifest(tmp_path, "soft_root", {"scale": 0.03}, LABELS)
    nominal = Predictor(PLATE, COARSE, modes=LABELS, electrodes="short").predict([]).f_hz
    assert f[0] < 0.5 * nominal[0]
    d, out = _run(tmp_path, manifest, "5", "soft_root,clamp_compliance,tip_mass")
    rows = d["modal"]["errors_nominal"]
    assert [r["label"] for r in rows] == LABELS
    assert [r["f_meas"] for r in rows] == pytest.approx(list(f), rel=1e-6)
    assert [r["f_model"] for r in rows] == pytest.approx(list(nominal), rel=1e-9)
    assert d["modal"]["claimed"] == ["soft_root"]
    assert d["modal"]["measures"]["selected"]["f_error_pct_hold"] < 0.1
    assert (out / "p_modes.png").stat().st_size > 1000 and (out / "p_gap_curve.png").stat().st_size > 1000
    md = (out / "report.md").read_text()
    assert "| bending 1 | " + f"{f[0]:.1f}" in md


@pytest.mark.slow
def test_modes_swapped_in_order_and_a_missing_mode(tmp_path):
    """A 2 g tip mass puts bending 2 below torsion 1; bending 2 and torsion 2 are left out of the table
    (missing modes).  The labelled table is compared mode by mode, the tip mass is found."""
    labels = ["bending 1", "torsion 1", "bending 3"]
    manifest, f = _manifest(tmp_path, "tip_mass", {"mass": 2e-3}, labels + ["bending 2"])
    full = Predictor(PLATE, COARSE, modes=["bending 2", "torsion 1"], electrodes="short").predict(
        [(REGISTRY["tip_mass"], {"mass": 2e-3})]).f_hz
    assert full[0] < full[1]                                   # the order of bending 2 and torsion 1 swapped
    text = manifest.read_text().replace(json.dumps(labels + ["bending 2"]), json.dumps(labels))
    text = text.replace(f", {f[3]:.6f}]", "]")
    manifest.write_text(text)
    d, _out = _run(tmp_path, manifest, "3", "tip_mass,clamp_compliance")
    assert [r["label"] for r in d["modal"]["errors_nominal"]] == labels
    assert d["modal"]["ranking"][0]["candidate"] == ["tip_mass"], [(r["candidate"], r["chi2_fit"], r["chi2_hold"],
                                                                    r["bic"], r["values"]) for r in d["modal"]["ranking"]]
    assert d["modal"]["ranking"][0]["values"]["tip_mass"]["mass"] == pytest.approx(2e-3, rel=0.02)


@pytest.mark.slow
def test_unlabelled_table_is_compared_as_bending_and_said_so(tmp_path):
    """Without ``modes`` and ``electrodes`` the rows are bending 1..n as wired: the report says both."""
    manifest, _f = _manifest(tmp_path, "tip_mass", {"mass": 0.5e-3}, ["bending 1", "bending 2", "bending 3"],
                             state_modes=False)
    manifest.write_text(manifest.read_text().replace('electrodes = "short"\n', ""))
    d, out = _run(tmp_path, manifest, "3", "tip_mass")
    assert any("gives no mode kinds" in n for n in d["notes"]) and any("states no electrical" in n for n in d["notes"])
    assert "gives no mode kinds" in (out / "report.md").read_text()
