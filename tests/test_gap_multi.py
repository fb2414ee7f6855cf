"""Several prototypes in one fit (issue 9): shared PZT stiffness scale, a clamp per prototype.

Synthetic: three prototypes from the 1701-DOF plate (Table 24 mesh 3) with one shared PZT stiffness scale and
three clamp stiffnesses, 0.2 % noise; fitted on surrogates of the 1215-DOF model (the model-form difference of
tests/test_gap_blind.py).  Real: the three prototypes of Table 8, fitted on modes 1-2, mode 3 held out, on
the same surrogates bias-corrected to the 5733-DOF thesis_plate's nominal frequencies.
"""

import numpy as np
import pytest

from avc.errors import InvalidRequestError
from avc.gap.attribution import Measured
from avc.gap.effects import REGISTRY
from avc.gap.multi import fit_multi
from avc.gap.predict import Predictor
from avc.gap.surrogate import SurrogatePredictor

PLATE = "models/thesis_plate.toml"
COARSE = [("beam.breaks_mm", [0, 8, 38, 68, 108]), ("section.nx", 2), ("beam.element", "B4")]
TRUTH = [("beam.breaks_mm", [0, 8, 28, 48, 68, 88, 108]), ("section.nx", 3)]
MODES = [("bending", 3)]
CLAMPS = [3e12, 1.5e13, 8e13]          # N/m^3: prototypes from very soft to nearly rigid clamps
SCALE = 0.85                           # shared PZT stiffness scale


@pytest.fixture(scope="module")
def surrogate():
    return SurrogatePredictor(Predictor(PLATE, COARSE, modes=MODES), ["clamp_compliance", "pzt_stiffness"],
                              reference=Predictor(PLATE, (), modes=MODES))


@pytest.fixture(scope="module")
def synthetic():
    truth = Predictor(PLATE, TRUTH, modes=MODES)
    rng = np.random.default_rng(11)
    out = []
    for k in CLAMPS:
        f = truth.predict([(REGISTRY["pzt_stiffness"], {"scale": SCALE}),
                           (REGISTRY["clamp_compliance"], {"stiffness": k})]).f_hz
        out.append(Measured(f * (1 + 0.002 * rng.standard_normal(f.size))))
    return out


@pytest.mark.slow
def test_shared_value_is_recovered_from_three_synthetic_prototypes(surrogate, synthetic):
    r = fit_multi(surrogate, synthetic, shared=("pzt_stiffness",), per_prototype=("clamp_compliance",))
    # the known shared scale 0.85 within 0.05 (model-form difference between the meshes plus noise)
    assert r.shared["pzt_stiffness"]["scale"] == pytest.approx(SCALE, abs=0.05)
    fitted = [v["clamp_compliance"]["stiffness"] for v in r.per_prototype]
    assert np.all(np.abs(np.log(np.array(fitted) / CLAMPS)) < np.log(2.0)), fitted     # each within a factor 2
    assert r.k == 4 and r.n == 9
    # fit error <= 1 %: the surrogate's nominal is the 5733-DOF model's, the truth the 1701-DOF mesh (0.7 % apart)
    assert max(r.f_error_fit) < 0.01 and min(r.nominal_fit) > 0.05
    # one shared scale explains the data as well as three separate ones (BIC), and much better than none
    separate = fit_multi(surrogate, synthetic, per_prototype=("clamp_compliance", "pzt_stiffness"))
    clamp_only = fit_multi(surrogate, synthetic, per_prototype=("clamp_compliance",))
    assert r.bic < separate.bic and r.bic < clamp_only.bic


@pytest.mark.slow
def test_three_real_prototypes(surrogate, reference):
    """Table 8: the nominal model misses mode 1 by 13-31 %; a clamp per prototype and a shared PZT stiffness
    scale, fitted on modes 1-2, bring the fitted modes within 2 % (the prototypes' mode-2 spread is 5 %); mode
    3 held out (its errors are reported in docs/gap-blind.md)."""
    meas = [Measured(np.array(f)) for f in reference["prototypes"]["measured_hz"]]
    r = fit_multi(surrogate, meas, shared=("pzt_stiffness",), per_prototype=("clamp_compliance",), fit_idx=[0, 1],
                  hold_idx=[2])
    f1 = np.array(reference["prototypes"]["measured_hz"])[:, 0]
    miss = surrogate.predict([]).f_hz[0] / f1 - 1
    assert 0.13 < miss.min() and miss.max() < 0.45                                       # 14-43 % (97.3 Hz)
    assert max(r.f_error_fit) < 0.02 < min(r.nominal_fit)
    k = [v["clamp_compliance"]["stiffness"] for v in r.per_prototype]
    assert k[0] < k[1] < k[2]          # the softest clamp on prototype 1 (67.9 Hz), the stiffest on 3 (85.4 Hz)
    assert 0.6 <= r.shared["pzt_stiffness"]["scale"] <= 1.4


def test_bad_splits_are_user_errors(reference):
    class Flat:
        def predict(self, effects):
            from avc.gap.predict import ModalTable
            return ModalTable(np.array([1.0, 2.0]), np.zeros(2), ["a", "b"])
    meas = [Measured(np.array([1.0, 2.0]))] * 2
    with pytest.raises(InvalidRequestError, match="both shared and per prototype"):
        fit_multi(Flat(), meas, shared=("tip_mass",), per_prototype=("tip_mass",))
    with pytest.raises(InvalidRequestError, match="unknown effect"):
        fit_multi(Flat(), meas, shared=("glue",))
    with pytest.raises(InvalidRequestError, match="2 measured tables for 3 predictors"):
        fit_multi([Flat()] * 3, meas, shared=("tip_mass",))
