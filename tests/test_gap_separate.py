"""Identifiability (issue 15, part 3): candidates the data cannot separate are reported with the
measurement that would separate them (avc.gap.separate), never picked silently.

On the coarse plate (4 B4 beam elements, 2 L9 per layer), a soft root at 70 % of the substrate's
modulus (bending 1 about 3 % low) measured on bending 1-3 only, 1 % uncertainty, bending 3 held out:
the uniform clamp foundation fits the two fitted residuals as well, and the two predict bending 3
within its uncertainty -- confounded.  The measurements that separate them are among the modes the
table lacks (torsion, the other electrical conditions).
"""

from pathlib import Path

import pytest

from avc.gap.diagnose import diagnose
from avc.gap.effects import REGISTRY
from avc.gap.predict import Predictor

ROOT = Path(__file__).resolve().parent.parent
PLATE = ROOT / "models" / "thesis_plate.toml"
COARSE = [("beam.breaks_mm", [0, 8, 38, 68, 108]), ("section.nx", 2), ("beam.element", "B4")]


@pytest.mark.slow
def test_confounded_pair_is_reported_with_a_separating_measurement(tmp_path):
    labels = ["bending 1", "bending 2", "bending 3"]
    f = Predictor(PLATE, COARSE, modes=labels).predict([(REGISTRY["soft_root"], {"scale": 0.7})]).f_hz
    m = tmp_path / "m.toml"
    m.write_text('[[prototype]]\nname = "p"\n[[prototype.modal]]\nname = "t"\nelectrodes = "as_wired"\n'
                 f'modes = {labels!r}\nsigma = [0.01, 0.01, 0.01]\nf_hz = [{", ".join(f"{x:.6f}" for x in f)}]\n'
                 .replace("'", '"'))
    d = diagnose(PLATE, m, holdout=[3], overrides=COARSE, use_zeta=False, max_effects=1,
                 candidates=["soft_root", "clamp_compliance"], model_form=False, progress=None)
    conf = d.modal["confounded"]
    assert {tuple(c["a"] + c["b"]) for c in conf} & {("soft_root", "clamp_compliance"),
                                                      ("clamp_compliance", "soft_root")}
    seps = conf[0]["separating"]
    assert seps and abs(seps[0]["difference"]) > 1e-3       # 0.39 % at torsion 3, the best one here
    # the best separating measurement is one the table has not got
    assert (seps[0]["electrodes"], seps[0]["mode"]) not in {("as_wired", lab) for lab in labels}
    assert all(a["z"] >= b["z"] for a, b in zip(seps, seps[1:]))
