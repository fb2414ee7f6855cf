"""Gap diagnosis on modal tables (first part of issue 9): effects, prediction, attribution.

Blind cases: "measurements" from the 1701-DOF thesis plate (Table 24 mesh 3) with a hidden effect and
0.2 % noise, diagnosed on a coarser 1215-DOF model (a model-form difference), fitted on bending
modes 1-2 and torsion 1, checked on bending 3 and torsion 2.
"""

import numpy as np
import pytest

from avc.errors import InvalidRequestError
from avc.gap.attribution import Measured, rank
from avc.gap.effects import REGISTRY, apply_effects
from avc.gap.predict import Predictor

PLATE = "models/thesis_plate.toml"
COARSE = [("beam.breaks_mm", [0, 8, 38, 68, 108]), ("section.nx", 2), ("beam.element", "B4")]
TRUTH = [("beam.breaks_mm", [0, 8, 28, 48, 68, 88, 108]), ("section.nx", 3)]
MODES = [("bending", 3), ("torsion", 2)]


def test_effect_bounds_are_enforced():
    with pytest.raises(InvalidRequestError, match="outside the physical bounds"):
        apply_effects({}, [(REGISTRY["bond_layer"], {"thickness": 1e-3, "E": 3e9})])


def test_bond_layer_moves_the_grounded_planes():
    p = Predictor(PLATE, COARSE, modes=MODES)
    raw = apply_effects(p.raw, [(REGISTRY["bond_layer"], {"thickness": 0.07e-3, "E": 3e9})])
    names = [la["name"] for la in raw["layers"]]
    assert names == ["sensor", "bond_bottom", "substrate", "bond_top", "actuator"]
    ground = next(bc for bc in raw["bc"] if bc.get("fields") == ["phi"])
    assert np.allclose(ground["where"]["z"], [-0.57e-3, 0.57e-3])
    stiff = p.predict([(REGISTRY["bond_layer"], {"thickness": 0.07e-3, "E": 10e9})]).f_hz
    soft = p.predict([(REGISTRY["bond_layer"], {"thickness": 0.07e-3, "E": 0.5e9})]).f_hz
    assert np.all(soft < stiff)              # a more compliant bond transmits less stiffness


@pytest.mark.slow
@pytest.mark.parametrize("effect,values", [("clamp_compliance", {"stiffness": 3e13}),
                                           ("tip_mass", {"mass": 1.5e-3})])
def test_blind_single_effect_is_found(effect, values):
    rng = np.random.default_rng(7)
    truth = Predictor(PLATE, TRUTH, modes=MODES).predict([(REGISTRY[effect], values)])
    meas = Measured(truth.f_hz * (1 + 0.002 * rng.standard_normal(truth.f_hz.size)))
    base, results = rank(Predictor(PLATE, COARSE, modes=MODES), meas, fit_idx=[0, 1, 3], hold_idx=[2, 4])
    best = results[0]
    assert best.candidate == (effect,) and best.significant
    assert best.f_error_hold < 0.3 * base.f_error_hold           # the held-out gap shrinks by > 70 %
    (name, value), = values.items()                                 # the tip mass's inset is fitted too
    assert abs(np.log(best.values[effect][name] / value)) < np.log(1.5)     # within a factor 1.5 of the hidden value


class AnalyticPredictor:
    """A fast stand-in with the Predictor interface: each effect shifts the modes its own way."""

    labels = ["m1", "m2", "m3", "m4", "m5"]
    f0 = np.array([100.0, 450.0, 520.0, 980.0, 1360.0])
    signatures = {"clamp_compliance": np.array([-0.30, -0.02, -0.08, -0.01, -0.05]),
                  "tip_mass": np.array([-0.10, -0.06, -0.07, -0.05, -0.06]),
                  "patch_position": np.array([0.03, -0.01, 0.02, 0.01, -0.04])}

    def predict(self, effects):
        from avc.gap.predict import ModalTable
        f = self.f0.copy()
        for e, v in effects:
            if e.name in self.signatures:
                p = e.params[0]
                u = p.to_unit(v[p.name])
                # zero effect at the parameter's nominal end, growing towards the other end
                u0 = p.to_unit(p.nominal)
                f = f * (1 + self.signatures[e.name] * abs(u - u0))
        w = 2 * np.pi * f
        return ModalTable(f, (4.5 / w + 2.25e-6 * w) / 2, self.labels)


def test_forward_selection_finds_two_hidden_effects():
    from avc.gap.attribution import forward_selection
    p = AnalyticPredictor()
    truth = p.predict([(REGISTRY["clamp_compliance"], {"stiffness": 1e14}), (REGISTRY["tip_mass"], {"mass": 1e-3})])
    rng = np.random.default_rng(3)
    meas = Measured(truth.f_hz * (1 + 0.001 * rng.standard_normal(5)))
    cands = [(n,) for n in AnalyticPredictor.signatures]
    path = forward_selection(p, meas, fit_idx=[0, 1, 2, 3], hold_idx=[4], candidates=cands)
    assert set(path[-1].candidate) == {"clamp_compliance", "tip_mass"}
    assert path[-1].f_error_hold < 0.2 * path[0].f_error_hold


def test_noise_only_claims_nothing():
    p = AnalyticPredictor()
    rng = np.random.default_rng(4)
    meas = Measured(p.f0 * (1 + 0.002 * rng.standard_normal(5)))
    _base, results = rank(p, meas, candidates=[(n,) for n in AnalyticPredictor.signatures], fit_idx=[0, 1, 2, 3],
                          hold_idx=[4])
    assert not any(r.significant for r in results)
