"""Observables of the gap diagnosis (issue 15, part 3): electrical condition, mode kinds, significance.

Fast checks of the manifest's ``electrodes`` and ``modes`` keys, of the labelled predictions in each
electrical condition, and of the significance rules (:func:`avc.gap.attribution.judge`) on an analytic
stand-in predictor whose answers are known.
"""

from pathlib import Path

import numpy as np
import pytest

from avc.errors import DataFileError, InvalidRequestError
from avc.gap.attribution import Measured, forward_selection, judge, nominal, rank
from avc.gap.effects import REGISTRY
from avc.gap.manifest import load_manifest
from avc.gap.predict import MissingModeError, Mode, Predictor, parse_modes, pick
from avc.gap.predict import ModalTable

PLATE = Path(__file__).resolve().parent.parent / "models" / "thesis_plate.toml"
COARSE = [("beam.breaks_mm", [0, 8, 38, 68, 108]), ("section.nx", 2), ("beam.element", "B4")]


def _manifest(tmp_path, body):
    p = tmp_path / "m.toml"
    p.write_text('[[prototype]]\nname = "p"\n[[prototype.modal]]\nname = "t"\n' + body)
    return p


def test_modes_and_electrodes_are_read(tmp_path):
    table, = load_manifest(_manifest(tmp_path, 'electrodes = "short"\nmodes = ["bending", "torsion 1", "bending"]\n'
                                               'f_hz = [95.0, 455.0, 510.0]\n')).prototypes[0].modal
    assert table.labels == ["bending 1", "torsion 1", "bending 2"] and table.electrodes == "short"
    assert table.stated == ("modes", "electrodes")
    assert table.measured().labels == table.labels and table.measured().electrodes == "short"


def test_defaults_are_bending_and_as_wired(tmp_path):
    table, = load_manifest(_manifest(tmp_path, "f_hz = [95.0, 510.0]\n")).prototypes[0].modal
    assert table.labels == ["bending 1", "bending 2"] and table.electrodes == "as_wired" and table.stated == ()


def test_missing_mode_and_any_order_across_kinds(tmp_path):
    """A mode left out of the table (bending 2) and kinds out of frequency order are accepted."""
    table, = load_manifest(_manifest(tmp_path, 'modes = ["bending 1", "bending 3", "torsion 1"]\n'
                                               'f_hz = [95.0, 1330.0, 455.0]\n')).prototypes[0].modal
    assert table.modes == [Mode("bending", 1), Mode("bending", 3), Mode("torsion", 1)]


@pytest.mark.parametrize("body,key,text", [
    ('modes = ["bending", "twisting"]\nf_hz = [95.0, 455.0]\n', "modes[1]", "mode kind 'twisting'"),
    ('modes = ["bending 1", "bending 1"]\nf_hz = [95.0, 455.0]\n', "modes[1]", "given twice"),
    ('modes = ["bending"]\nf_hz = [95.0, 455.0]\n', "modes", "expected 2 mode labels"),
    ('modes = ["bending 2", "bending 1"]\nf_hz = [95.0, 455.0]\n', "f_hz", "must increase with the mode's rank"),
    ('electrodes = "floating"\nf_hz = [95.0]\n', "electrodes", "expected one of short, open, as_wired"),
    ('kinds = ["bending"]\nf_hz = [95.0]\n', "kinds", "unknown key"),
])
def test_bad_labels_and_conditions_name_the_key(tmp_path, body, key, text):
    with pytest.raises(DataFileError, match=text) as err:
        load_manifest(_manifest(tmp_path, body))
    assert err.value.key.endswith(key), err.value.key


def test_a_voltage_frf_is_as_wired(tmp_path):
    p = tmp_path / "m.toml"
    p.write_text('[[prototype]]\nname = "p"\n[[prototype.frf]]\nname = "f"\nkind = "voltage"\nelectrodes = "short"\n'
                 'file = "x.csv"\n')
    with pytest.raises(DataFileError, match="as wired"):
        load_manifest(p)


def test_parse_modes_forms():
    assert parse_modes([("bending", 2), ("torsion", 1)]) == [Mode("bending", 1), Mode("bending", 2),
                                                              Mode("torsion", 1)]
    assert parse_modes([Mode("torsion", 2), "torsion"]) == [Mode("torsion", 2), Mode("torsion", 1)]
    with pytest.raises(InvalidRequestError):
        parse_modes(["bending 0"])
    assert pick(["bending", "torsion", "bending"], [Mode("bending", 2), Mode("torsion", 1)]).tolist() == [2, 1]
    assert pick(["bending"], [Mode("torsion", 1)]) is None


def test_predictions_follow_the_condition():
    """Coarse plate: the sensor's open circuit stiffens bending (the issue's solid: +0.75 / +1.16 / +1.43 %
    on bending 1-3 against short) and leaves torsion alone (no net charge by symmetry); both open
    stiffens bending further.  Checked: open > as wired > short on bending, torsion equal to 1e-9."""
    modes = ["bending 1", "torsion 1", "bending 2"]
    f = {c: Predictor(PLATE, COARSE, modes=modes, electrodes=c).predict([]).f_hz for c in ("short", "as_wired", "open")}
    assert np.all(f["open"][[0, 2]] > f["as_wired"][[0, 2]]) and np.all(f["as_wired"][[0, 2]] > f["short"][[0, 2]])
    assert abs(f["open"][1] / f["short"][1] - 1) < 1e-9
    rise = f["as_wired"][[0, 2]] / f["short"][[0, 2]] - 1
    assert np.all((rise > 0.004) & (rise < 0.02)), rise


def test_a_mode_the_model_lacks_is_a_missing_mode_error():
    """A mode not among the model's first MAX_MODES (48) modes: searched for, then refused by name."""
    with pytest.raises(MissingModeError, match="axial 40"):
        Predictor(PLATE, COARSE, modes=["axial 40"], n_modes=6).predict([])


class Analytic:
    """Stand-in predictor: each effect shifts the modes its own way, linearly in its unit parameter."""

    labels = ["m1", "m2", "m3", "m4", "m5"]
    f0 = np.array([100.0, 450.0, 520.0, 980.0, 1360.0])
    signatures = {"clamp_compliance": np.array([-0.30, -0.02, -0.08, -0.01, -0.05]),
                  "tip_mass": np.array([-0.10, -0.06, -0.07, -0.05, -0.06]),
                  "substrate_thickness": np.array([0.03, 0.031, 0.029, 0.03, 0.03])}

    def predict(self, effects):
        f = self.f0.copy()
        for e, v in effects:
            p = e.params[0]
            f = f * (1 + self.signatures[e.name] * abs(p.to_unit(v[p.name]) - p.to_unit(p.nominal)))
        w = 2 * np.pi * f
        return ModalTable(f, (4.5 / w + 2.25e-6 * w) / 2, self.labels)


CANDS = [(n,) for n in Analytic.signatures]


def test_model_form_error_keeps_a_model_class_difference_from_being_claimed():
    """A 1 % bias on every mode (a model-class difference, no effect): with 0.2 % measurement sigma alone
    the substrate thickness (which moves every mode by about the same factor) is claimed; with a 1 %
    model-form sigma per mode nothing is (the nominal's misfit is within the total uncertainty)."""
    p = Analytic()
    f = p.f0 * 1.01
    without = Measured(f, sigma_f=0.002)
    _b, ranked = rank(p, without, CANDS, fit_idx=[0, 1, 2, 3], hold_idx=[4])
    assert ranked[0].candidate == ("substrate_thickness",) and ranked[0].significant
    with_mf = Measured(f, sigma_f=0.002, sigma_model=np.full(5, 0.01))
    _b, ranked = rank(p, with_mf, CANDS, fit_idx=[0, 1, 2, 3], hold_idx=[4])
    assert not any(r.significant for r in ranked)
    assert "within the measurement and model-form uncertainty" in ranked[0].verdict[0]


def test_a_candidate_that_worsens_the_held_out_modes_is_not_the_cause():
    """A clamp-like shift on the fit modes but the opposite on the held-out mode: the clamp fits the fit
    modes, makes the held-out one worse, and is not claimed."""
    p = Analytic()
    f = p.f0 * (1 + 0.5 * Analytic.signatures["clamp_compliance"])
    f[4] = p.f0[4] * 1.05
    meas = Measured(f, sigma_f=0.002)
    base = nominal(p, meas, np.arange(4), np.array([4]))
    _b, ranked = rank(p, meas, CANDS, fit_idx=[0, 1, 2, 3], hold_idx=[4])
    clamp = next(r for r in ranked if r.candidate == ("clamp_compliance",))
    assert clamp.chi2_fit < 0.01 * base.chi2_fit and not clamp.significant
    assert any("held-out modes worse" in v for v in clamp.verdict)


def test_pairs_need_residuals_and_the_path_says_so():
    """Two hidden effects with two fitted modes: a pair cannot be selected (k = n), and the path says why."""
    p = Analytic()
    f = p.f0 * (1 + 0.5 * Analytic.signatures["clamp_compliance"] + 0.5 * Analytic.signatures["tip_mass"])
    meas = Measured(f, sigma_f=0.002)
    path = forward_selection(p, meas, fit_idx=[0, 2], hold_idx=[4], candidates=CANDS)
    assert len(path) == 2 and "no degree of freedom" in path.stopped
    path = forward_selection(p, meas, fit_idx=[0, 1, 2, 3], hold_idx=[4], candidates=CANDS)
    assert {"clamp_compliance", "tip_mass"} == set(path[-1].candidate)


def test_judge_flags_adequacy():
    p = Analytic()
    meas = Measured(p.f0 * (1 + 0.5 * Analytic.signatures["tip_mass"]), sigma_f=0.002)
    base = nominal(p, meas, np.arange(4), np.array([4]))
    _b, ranked = rank(p, meas, CANDS, fit_idx=[0, 1, 2, 3], hold_idx=[4])
    assert ranked[0].candidate == ("tip_mass",) and ranked[0].significant and ranked[0].adequate
    clamp = judge(base, next(r for r in ranked if r.candidate == ("clamp_compliance",)))
    assert not clamp.adequate
