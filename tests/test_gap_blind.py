"""Blind suites of the gap diagnosis (issue 9): 20 single-effect, 12 two-effect and 2 noise-only cases.

Truth: the 1701-DOF thesis plate (Table 24 mesh 3: six B3 elements, three L9 per layer) with the hidden
effects, its first three bending and three torsion frequencies, 0.2 % relative noise.  Diagnosis: Chebyshev
surrogates (:mod:`avc.gap.surrogate`) of a 1215-DOF model (four B4 elements, two L9 per layer: a
model-form difference), never told the truth.  Single-effect cases are fitted on bending 1-2 and torsion
1-2 and checked on bending 3 and torsion 3; two-effect cases are fitted on all six modes.  The
piezoelectric-coupling scale is left out: it moves the open-circuit frequencies by < 0.5 % over its whole
box, invisible in modal tables at this noise (it shows in an FRF's zeros).
"""

import numpy as np
import pytest

from avc.gap.attribution import Measured
from avc.gap.blind import (
    EFFECTS,
    FIT,
    HOLD,
    MODES,
    SPLITS,
    THESIS_DIAGNOSIS,
    THESIS_REFINED,
    THESIS_TRUTH,
    BlindCase,
    Diagnosis,
    draw,
    model_form_sigma,
    plan,
    score,
    summary,
)
from avc.gap.predict import Predictor
from avc.gap.surrogate import SurrogatePredictor
from avc.gap.sweep import mapper, rank_parallel, run_blind

PLATE = "models/thesis_plate.toml"
COARSE, REFINED, TRUTH = THESIS_DIAGNOSIS, THESIS_REFINED, THESIS_TRUTH
NAMES = list(EFFECTS)
SEED = 2026
#: the suite of ``avc blind --cases 33 --seed 2026``: 20 single-effect, 12 two-effect, 1 noise-only case
SUITE = plan(20, 12, 1, SEED, NAMES)


@pytest.fixture(scope="module")
def coarse():
    return Predictor(PLATE, COARSE, modes=MODES)


@pytest.fixture(scope="module")
def surrogate(coarse):
    return SurrogatePredictor(coarse, NAMES, mapper=mapper(n_workers=2, progress=False))


@pytest.fixture(scope="module")
def truth():
    return Predictor(PLATE, TRUTH, modes=MODES)


def test_plan_cycles_effects_and_draws_reproducibly():
    specs = plan(14, 3, 1, SEED, NAMES)
    assert [s.names[0] for s in specs[:7]] == NAMES and len({s.names for s in specs[14:17]}) == 3
    assert specs[-1].kind == "noise" and len({s.index for s in specs}) == len(specs)

    class Linear:                       # a fast stand-in: each effect's unit value shifts the modes
        def predict(self, effects):
            from avc.gap.predict import ModalTable
            f = np.array([100.0, 500.0, 1400.0])
            for e, v in effects:
                f = f * (1 - 0.05 * e.params[0].to_unit(v[e.params[0].name]))
            return ModalTable(f, np.zeros(3), ["a", "b", "c"])
    a, b = draw(Linear(), specs[15]), draw(Linear(), specs[15])
    assert a.hidden == b.hidden and np.array_equal(a.measured.f_hz, b.measured.f_hz)
    assert a.visibility >= 3.0 and set(a.hidden) == set(specs[15].names)


def test_scores_follow_the_case_kind():
    meas = Measured(np.ones(3))
    diag = Diagnosis(["tip_mass", "bond_layer", "clamp_compliance", "patch_position"], ["tip_mass"], {}, 0.04, 0.01,
                     {"tip_mass": 0.01, "bond_layer": 0.03, "clamp_compliance": 0.04, "patch_position": 0.04})
    single = score(BlindCase({"tip_mass": {}}, meas, 5.0, "single"), diag)
    assert single["hit"] and single["shrink"] == pytest.approx(0.75)
    assert not score(BlindCase({"bond_layer": {}}, meas, 5.0, "single"), diag)["hit"]
    assert score(BlindCase({"clamp_compliance": {}, "tip_mass": {}}, meas, 5.0, "pair"), diag)["hit"]
    assert not score(BlindCase({"patch_position": {}, "tip_mass": {}}, meas, 5.0, "pair"), diag)["hit"]
    assert not score(BlindCase({}, meas, 0.0, "noise"), diag)["hit"]          # tip_mass claimed on noise


@pytest.mark.slow
def test_surrogate_accuracy(surrogate):
    """Interpolation error of the surrogates against the coarse FEM at two random points each: one-parameter
    interpolants (order 11) <= 0.05 %; the two-parameter bond layer (order 7 x 7) <= 1 % (0.63 % measured at
    seed 1: the accuracy cost of the surrogate, of the order of the 0.5 % uncertainty of the diagnosis)."""
    acc = surrogate.accuracy(n=2, seed=1)
    assert max(v for k, v in acc.items() if k != "bond_layer") < 5e-4, acc
    assert acc["bond_layer"] < 1e-2, acc


@pytest.mark.slow
def test_blind_single_effect_suite(surrogate, truth):
    """20 seeded single-effect cases and one noise-only case: hidden effect first in >= 90 %, median held-out
    gap shrink >= 70 % (issue 9), nothing claimed on noise."""
    run = run_blind(surrogate, truth, [s for s in SUITE if s.kind != "pair"], FIT, HOLD, [(n,) for n in NAMES],
                    n_workers=2, progress=False)
    s = run.summary
    assert s["single"]["cases"] == 20 and s["single"]["hits"] >= 18, run.to_dict()["summary"]
    assert s["single"]["median_shrink"] >= 0.7, s
    assert s["noise"]["hits"] == 1
    # magnitudes from barely visible (3 x noise) to large
    vis = [c.visibility for c in run.cases if c.kind == "single"]
    assert min(vis) < 6 and max(vis) > 50


@pytest.fixture(scope="module")
def pair_run(surrogate, truth):
    """The 12 seeded two-effect cases (each effect visible alone), fitted on all six modes."""
    return run_blind(surrogate, truth, [s for s in SUITE if s.kind == "pair"], FIT, HOLD, [(n,) for n in NAMES],
                     splits=SPLITS, n_workers=2, progress=False)


def _pair_misses(run):
    return [(sorted(c.hidden), d.ranking[:3]) for c, d in zip(run.cases, run.diagnoses)
            if not score(c, d)["hit"]]


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="9 / 12 measured since the tip mass has its inset (drawn like every "
                   "parameter): a 1.0 g mass 8.8 mm from the end with a 1.08 mm substrate is diagnosed as PZT "
                   "stiffness + patch thickness + tip mass (docs/gap-blind.md)")
def test_blind_two_effect_suite(pair_run):
    """Acceptance (issue 9): both hidden effects among the first three of the diagnosis (forward selection,
    then the rest by what each adds) in >= 80 % of the two-effect cases."""
    assert pair_run.summary["pair"]["cases"] == 12
    assert pair_run.summary["pair"]["hits"] >= 10, _pair_misses(pair_run)


@pytest.mark.slow
def test_blind_two_effect_suite_does_not_fall_below_the_measured(pair_run):
    """The measured two-effect score (9 / 12, docs/gap-blind.md) holds while the acceptance above is not met:
    a regression fails here, not silently inside the expected failure."""
    assert pair_run.summary["pair"]["cases"] == 12
    assert pair_run.summary["pair"]["hits"] >= 9, _pair_misses(pair_run)


@pytest.mark.slow
def test_noise_only_on_the_fem_claims_nothing(coarse, truth):
    """No hidden effect, diagnosis on the coarse FEM itself (no surrogate) with a model-form sigma: the coarse
    model's discretisation error against a refinement of itself (1.0 %) combined with the 0.2 % noise."""
    sigma = model_form_sigma(coarse, Predictor(PLATE, REFINED, modes=MODES))
    assert 0.005 < sigma < 0.02
    rng = np.random.default_rng([SEED, 99])
    f = truth.predict([]).f_hz
    meas = Measured(f * (1 + 0.002 * rng.standard_normal(f.size)), sigma_f=sigma)
    base, ranked = rank_parallel(coarse, meas, [(n,) for n in NAMES], FIT, HOLD, n_workers=2, progress=False)
    assert len(ranked) == len(NAMES)
    assert not any(r.significant for r in ranked), [(r.candidate, r.chi2_fit, base.chi2_fit) for r in ranked]


def test_score_accepts_every_representative_of_a_hidden_effect():
    """A hidden effect represented by several candidates (the solid truth's partial clamp: the partial and the
    uniform clamp) is found when any of them ranks first; ``exact`` says whether its own-named one did."""
    case = BlindCase({"partial_clamp": {}}, None, 10.0, "single", expected=[("partial_clamp", "clamp_compliance")])
    diag = Diagnosis(["clamp_compliance", "soft_root"], ["clamp_compliance"], {}, 0.02, 0.001,
                     {"clamp_compliance": 0.001, "soft_root": 0.004})
    s = score(case, diag)
    assert s["hit"] and not s["exact"] and s["claim"] == "right" and s["shrink"] == pytest.approx(0.95)
    assert not score(case, Diagnosis(["soft_root", "clamp_compliance"], [], {}, 0.02, 0.02,
                                     {"clamp_compliance": 0.001, "soft_root": 0.004}))["hit"]
    pair = BlindCase({"partial_clamp": {}, "tip_mass": {}}, None, 10.0, "pair",
                     expected=[("partial_clamp", "clamp_compliance"), ("tip_mass",)])
    got = score(pair, Diagnosis(["tip_mass", "soft_root", "clamp_compliance"], ["tip_mass"], {}, 0.02, 0.01, {}))
    assert got["hit"] and not got["exact"]
    assert not score(pair, Diagnosis(["tip_mass", "soft_root", "bond_layer", "clamp_compliance"], [], {}, 0.02,
                                     0.02, {}))["hit"]


def test_summary_counts():
    cases = [BlindCase({"a": {}}, None, 1.0, "single"), BlindCase({"a": {}}, None, 1.0, "single"),
             BlindCase({}, None, 0.0, "noise")]
    s = summary(cases, [{"hit": True, "shrink": 0.9, "claim": "right"}, {"hit": False, "shrink": 0.0, "claim": "none"},
                        {"hit": True, "shrink": None, "claim": "none"}])
    assert s["single"] == {"cases": 2, "hits": 1, "hit_rate": 0.5, "median_shrink": pytest.approx(0.45),
                           "claims": {"right": 1, "confounded": 0, "wrong": 0, "none": 1}, "first_or_confounded": 1,
                           "exact": 1}
    assert s["noise"]["hits"] == 1


@pytest.mark.parametrize("argv,message", [
    (["--cases", "0"], "--cases must be 1-1000"),
    (["--cases", "3", "--seed", "-1"], "--seed must be >= 0"),
    (["--cases", "3", "--workers", "-2"], "--workers must be >= 0"),
    (["missing.toml", "--cases", "3"], "missing.toml: model file not found"),
    (["--cases", "3", "--model", "missing.toml"], "missing.toml: model file not found"),
    (["m.toml", "--cases", "3", "--model", "missing.toml"], "give the model once"),
    (["--cases", "3", "--noise", "0.5"], "--noise must be in"),
])
def test_blind_cli_bad_input_exits_2_without_output(tmp_path, capsys, argv, message):
    from avc.cli import main
    out = tmp_path / "out"
    args = ["blind", "--seed", "1", "--out", str(out)] + argv
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_blind_cli_refuses_a_file_as_output(tmp_path, capsys):
    from avc.cli import main
    f = tmp_path / "taken"
    f.write_text("keep")
    assert main(["blind", "--cases", "3", "--seed", "1", "--out", str(f)]) == 2
    assert f.read_text() == "keep" and "is not a folder" in capsys.readouterr().err


def test_blind_report_lists_every_case():
    from avc.commands.blind import report, split_cases
    assert split_cases(33) == (20, 12, 1) and split_cases(1) == (1, 0, 0)
    result = {"setting": {"seed": 3, "model": "m.toml", "truth_mesh": [], "diagnosis_mesh": [], "modes": ["b1"],
                          "noise": 0.002},
              "summary": {"single": {"cases": 1, "hits": 1, "hit_rate": 1.0, "median_shrink": 0.9}},
              "cases": [{"index": 0, "kind": "single", "truth": {"tip_mass": {"mass": 1e-3}}, "visibility": 12.0,
                         "diagnosis": {"ranking": ["tip_mass", "bond_layer"], "claimed": ["tip_mass"]},
                         "score": {"hit": True, "shrink": 0.9}}]}
    text = report(result)
    assert "| single | 1 | 1 | 100% | 0.90 |" in text
    assert "| 0 | single | tip_mass (mass = 0.001) | - | tip_mass, bond_layer | tip_mass | yes | 0.90 |" in text


@pytest.mark.slow
def test_blind_cli_takes_the_model_as_its_first_argument(tmp_path, capfd):
    """``avc blind MODEL`` like every other command (issue 18); ``--model MODEL`` still works, with a
    deprecation warning on stderr, and gives the same suite.  The folder is written whole (with avc's
    marker) and replaced only when avc blind wrote it."""
    import json

    from avc.cli import main
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["blind", PLATE, "--cases", "1", "--seed", "3", "--workers", "0", "--out", str(a)]) == 0
    assert "deprecated" not in capfd.readouterr().err
    assert main(["blind", "--model", PLATE, "--cases", "1", "--seed", "3", "--workers", "0", "--out", str(b)]) == 0
    err = capfd.readouterr().err
    assert "avc blind: warning: --model is deprecated" in err
    ra, rb = (json.loads((d / "results.json").read_text()) for d in (a, b))
    assert ra["cases"] == rb["cases"] and ra["summary"]["single"]["cases"] == 1
    assert (a / ".avc-folder.json").is_file() and "| single | 1 |" in (a / "report.md").read_text()
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    assert main(["blind", PLATE, "--cases", "1", "--seed", "3", "--out", str(mine)]) == 2
    assert (mine / "notes.txt").read_text() == "keep" and "not a folder avc wrote" in capfd.readouterr().err
