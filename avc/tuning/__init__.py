"""Controller design: Ziegler-Nichols, PD controllers, CasADi PD tuning, and the damping design of
PD, D, PPF, IRC and H2 controllers on several plants (``avc.tuning.design``, ``docs/control.md``).

``import avc.tuning`` does not import CasADi: :func:`tune_pd` and :func:`design` load it when called.
"""

from avc.tuning.controllers import SectionController, family
from avc.tuning.design import DesignProblem, DesignResult, design
from avc.tuning.pd import (PDController, closed_loop_matrices, dc_gain_change,
                           disturbance_response)
from avc.tuning.tune import PDTuningProblem, TuneResult, tune_pd
from avc.tuning.verify import PlantCheck, band_decay_rate, verify_pd
from avc.tuning.ziegler_nichols import UltimateGain, ultimate_gain, ziegler_nichols

__all__ = ["SectionController", "family", "DesignProblem", "DesignResult", "design", "PDController", "closed_loop_matrices", "dc_gain_change", "disturbance_response",
           "PDTuningProblem", "TuneResult", "tune_pd", "PlantCheck", "band_decay_rate",
           "verify_pd", "UltimateGain", "ultimate_gain", "ziegler_nichols"]
